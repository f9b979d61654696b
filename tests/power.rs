//! What a PASS rules out, checked against the verdict itself: a fake LIGGGHTS returns the exact
//! answer (native-newton's) moved by a fault of twice the stated threshold, and by a tenth of
//! it; the first must FAIL and the second PASS. Two faults: the whole answer scaled (the load
//! term: every measure moves with it, threshold = the smallest tolerance) and the answer of the
//! beam with its axis springs stiffened (the axis family's threshold, from the adjoint
//! sensitivities). Needs only /bin/sh.

use bbr_dem::crosscheck::compare::Verdict;
use bbr_dem::crosscheck::record::RunRecord;
use bbr_dem::crosscheck::suite::{Case, Suite};
use bbr_dem::crosscheck::{self, CaseReport};
use bbr_dem::engine::liggghts::{self, Liggghts};
use bbr_dem::engine::{self, RunOptions};
use bbr_dem::measure::power::{with_term_scaled, Term};
use bbr_dem::model::{law, Model};
use bbr_dem::result::RunResult;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

const SUITE: &str = r#"
name = "power"
[[case]]
id = "central"
scene = "scenes/mutation_central.toml"
engines = ["native-newton", "liggghts"]
regime = "full"
tolerance = { deflection = 1e-6, sigma11_bottom = 1e-6, sigma11_top = 1e-6, stiffness_eq14 = 1e-6 }
full_model = true
"#;

fn case() -> Case {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("compare");
    Suite::from_toml(SUITE, "power.toml", &dir).unwrap().cases[0].clone()
}

fn newton(model: &Model) -> RunResult {
    let eng = engine::by_name("native-newton").unwrap();
    engine::run(eng.as_ref(), model, &RunOptions::default()).unwrap()
}

/// A fake LIGGGHTS in `dir` that copies dumps of `answer` (displacements x `scale`, bond
/// forces x `scale`) into the run directory and reports a converged run, as the deck would.
fn fake(dir: &Path, model: &Model, answer: &RunResult, scale: f64) -> PathBuf {
    let src = dir.join("answer");
    std::fs::create_dir_all(&src).unwrap();
    let x: Vec<[f64; 3]> = model
        .particles
        .iter()
        .zip(&answer.displacement_m)
        .map(|(p, u)| law::add(p.position_m, law::scale(*u, scale)))
        .collect();
    let mut pos = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS mm mm mm\n0 1\n0 1\n0 1\n\
         ITEM: ATOMS id x y z\n",
        x.len()
    );
    for (k, p) in x.iter().enumerate() {
        pos += &format!("{} {:e} {:e} {:e}\n", k + 1, p[0], p[1], p[2]);
    }
    std::fs::write(src.join(liggghts::POSITIONS_FILE), pos).unwrap();
    let types = liggghts::Types::of(model);
    let mut bonds = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n{}\nITEM: BOX BOUNDS mm mm mm\n0 1\n0 1\n0 1\n\
         ITEM: ENTRIES c_b[1] c_b[2] c_b[3] c_d[1] c_d[2]\n",
        model.bonds.len()
    );
    for (k, b) in model.bonds.iter().enumerate() {
        let rij = law::sub(x[b.j], x[b.i]);
        let len = law::dot(rij, rij).sqrt();
        // The dump's force is -dE/dr, negative in tension; the tension is the force on i along
        // the bond.
        let tension = scale * law::dot(answer.bond_forces[k].force_on_i_n, rij) / len;
        bonds += &format!(
            "{} {} {} {len:e} {:e}\n",
            b.i + 1,
            b.j + 1,
            types.bond_type[k] + 1,
            -tension
        );
    }
    std::fs::write(src.join(liggghts::BONDS_FILE), bonds).unwrap();
    let exe = dir.join("fake-liggghts");
    std::fs::write(
        &exe,
        format!(
            "#!/bin/sh\ncp '{0}/{p}' {p}\ncp '{0}/{b}' {b}\necho 'LIGGGHTS (Version fake)'\n\
             echo '  {n} atoms'\necho '  {m} bonds'\necho 'BBR-CHUNK 100 1e-4 1e-12 1e-12'\n\
             echo 'BBR-CHUNK 200 1e-4 1e-12 1e-12'\necho 'BBR-DONE converged 200'\n\
             echo 'BBR-END'\n",
            src.display(),
            p = liggghts::POSITIONS_FILE,
            b = liggghts::BONDS_FILE,
            n = model.particles.len(),
            m = model.bonds.len()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    exe
}

/// The case's report with native-newton's run and the fake's, as the CLI builds it.
fn report(case: &Case, model: &Model, reference: &RunRecord, exe: &Path) -> CaseReport {
    let eng = Liggghts {
        executable: Some(exe.to_path_buf()),
        mpirun: None,
    };
    let opts = RunOptions {
        time_limit_s: 60.0,
        full_model: true,
        ..RunOptions::default()
    };
    let result = engine::run(&eng, model, &opts).unwrap();
    let mut cr = crosscheck::case_report(case, model);
    cr.records = vec![
        reference.clone(),
        RunRecord::ran(&case.id, model, &result, 0.0),
    ];
    cr.complete = true;
    cr.rows = crosscheck::case_rows(&cr);
    crosscheck::power::refresh(&mut cr);
    cr
}

fn verdict(cr: &CaseReport) -> Verdict {
    let mine: Vec<_> = cr.rows.iter().filter(|r| r.a == "liggghts").collect();
    assert!(!mine.is_empty(), "liggghts has rows");
    if mine.iter().any(|r| r.verdict == Verdict::Fail) {
        Verdict::Fail
    } else {
        Verdict::Pass
    }
}

fn threshold(cr: &CaseReport, term: Term) -> f64 {
    let p = cr.power.as_ref().expect("the case's power");
    let e = p
        .engines
        .iter()
        .find(|e| e.engine == "liggghts")
        .expect("liggghts is held");
    e.terms
        .iter()
        .find(|t| t.term == term)
        .and_then(|t| t.threshold)
        .unwrap_or_else(|| panic!("{term:?} has a threshold: {e:?}"))
}

#[test]
fn a_fault_of_twice_the_threshold_fails_and_a_tenth_of_it_passes() {
    let case = case();
    let model = crosscheck::case_model(&case).unwrap();
    let exact = newton(&model);
    let reference = RunRecord::ran(&case.id, &model, &exact, 0.0);
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, answer: &RunResult, scale: f64| {
        let dir = tmp.path().join(name);
        std::fs::create_dir_all(&dir).unwrap();
        report(
            &case,
            &model,
            &reference,
            &fake(&dir, &model, answer, scale),
        )
    };
    let untouched = run("exact", &exact, 1.0);
    assert_eq!(verdict(&untouched), Verdict::Pass, "{:#?}", untouched.rows);

    // The load: every measure moves by the same relative amount as the whole answer, so the
    // threshold is the smallest tolerance, 1e-6.
    let load = threshold(&untouched, Term::Load);
    assert!((load - 1e-6).abs() < 1e-18, "load threshold {load:e}");
    assert_eq!(
        verdict(&run("load-above", &exact, 1.0 + 2.0 * load)),
        Verdict::Fail
    );
    assert_eq!(
        verdict(&run("load-below", &exact, 1.0 + load / 10.0)),
        Verdict::Pass
    );

    // The axis springs: the exact answer of the beam whose axis springs are stiffer by twice
    // and by a tenth of the threshold the report states.
    let axis = threshold(&untouched, Term::Axis);
    assert!(axis > 1e-7 && axis < 1e-4, "axis threshold {axis:e}");
    for (name, e, want) in [
        ("axis-above", 2.0 * axis, Verdict::Fail),
        ("axis-below", axis / 10.0, Verdict::Pass),
    ] {
        let faulty = newton(&with_term_scaled(&model, Term::Axis, 1.0 + e));
        let cr = run(name, &faulty, 1.0);
        assert_eq!(verdict(&cr), want, "{name}: {:#?}", cr.rows);
    }
    // Every stated figure is in the report's own words.
    let md = bbr_dem::crosscheck::summary::power_lines(&untouched).join("\n");
    assert!(md.contains("this PASS of liggghts rules out"), "{md}");
}
