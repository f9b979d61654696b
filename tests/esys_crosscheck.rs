//! Real ESyS-Particle: a Python exception inside `esysparticle` under `mpirun` (which would leave
//! mpirun hanging, measured) ends within seconds as a named error with the traceback and the run
//! directory kept. Needs `esysparticle` and `mpirun`:
//! `cargo test --features crosscheck --test esys_crosscheck`.
#![cfg(feature = "crosscheck")]

use bbr_dem::engine::esys::Esys;
use bbr_dem::engine::{Engine, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::Model;
use bbr_dem::testkit::Beam;
use std::path::PathBuf;

#[test]
fn a_script_exception_in_real_esys_ends_within_seconds() {
    let tmp = tempfile::tempdir().unwrap();
    // The real esysparticle, on a groups.csv whose stiffness is not a number: the driver's
    // float() raises ValueError inside ESyS, under the real mpirun.
    let wrapper: PathBuf = tmp.path().join("esysparticle");
    std::fs::write(
        &wrapper,
        "#!/bin/sh\nsed -i '2s/^0,[^,]*/0,not-a-number/' groups.csv\nexec /usr/bin/esysparticle \"$@\"\n",
    )
    .unwrap();
    std::process::Command::new("chmod")
        .arg("+x")
        .arg(&wrapper)
        .status()
        .unwrap();
    let engine = Esys {
        executable: Some(wrapper),
        mpirun: None,
    };
    let model = Beam::paper("parallel-bond", 8, 2, 2).model();
    let opts = RunOptions {
        time_limit_s: 120.0,
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let e = engine.run(&model, &opts).unwrap_err().to_string();
    let took = start.elapsed().as_secs_f64();
    assert!(e.contains("Python exception"), "{e}");
    assert!(e.contains("ValueError"), "{e}");
    assert!(e.contains("run directory kept"), "{e}");
    assert!(took < 30.0, "took {took} s");
    eprintln!("ended in {took:.1} s: {e}");
    assert!(kept_dir(&e).join("stderr.log").is_file(), "{e}");
    std::fs::remove_dir_all(kept_dir(&e)).unwrap();
}

/// ESyS's answer with the load reversed, in the sign of the forward load: the mean of the two is
/// its linear part (the geometric effect is odd in P).
fn linear_part(model: &Model, opts: &RunOptions) -> (Measures, Measures, Measures) {
    let forward = bbr_dem::engine::run(&Esys::default(), model, opts).unwrap();
    let mut back_model = model.clone();
    for (_, f) in &mut back_model.loads {
        f[2] = -f[2];
    }
    let back = bbr_dem::engine::run(&Esys::default(), &back_model, opts).unwrap();
    let said = |r: &bbr_dem::result::RunResult| {
        format!(
            "{} steps, residual {:?}, converged {}",
            r.convergence.steps.unwrap_or(0),
            r.convergence.residual,
            r.convergence.converged
        )
    };
    eprintln!("+P: {}; -P: {}", said(&forward), said(&back));
    assert!(
        forward.convergence.converged && back.convergence.converged,
        "+P: {}; -P: {}",
        said(&forward),
        said(&back)
    );
    let mf = Measures::of(model, &forward);
    let mb = Measures::of(&back_model, &back);
    let mean = |a: f64, b: f64| 0.5 * (a - b);
    let mut m = mf.clone();
    m.deflection_m = mean(mf.deflection_m, mb.deflection_m);
    m.sigma11_bottom_pa = mean(mf.sigma11_bottom_pa, mb.sigma11_bottom_pa);
    m.sigma11_top_pa = mean(mf.sigma11_top_pa, mb.sigma11_top_pa);
    (m, mf, mb)
}

#[test]
fn parallel_bond_row_matches_the_exact_small_strain_solve_by_the_mean_of_plus_and_minus_p() {
    let model = Beam::paper("parallel-bond", 20, 3, 3).force_n(0.01).model();
    let exact = Measures::of(&model, &bbr_dem::solver::implicit::solve(&model).unwrap());
    let opts = RunOptions {
        time_limit_s: 600.0,
        ..Default::default()
    };
    let (lin, plus, minus) = linear_part(&model, &opts);
    let rel = |a: f64, b: f64| a / b - 1.0;
    let errs = [
        rel(lin.deflection_m, exact.deflection_m),
        rel(lin.sigma11_bottom_pa, exact.sigma11_bottom_pa),
        rel(lin.sigma11_top_pa, exact.sigma11_top_pa),
    ];
    eprintln!(
        "+P {:e} m, -P {:e} m, exact {:e} m; mean vs exact (deflection, sigma11 bottom, top): {errs:?}",
        plus.deflection_m, minus.deflection_m, exact.deflection_m
    );
    for e in errs {
        assert!(e.abs() <= 1e-5, "{errs:?}");
    }
}

/// The quick suite's 40 x 5 x 4 parallel-bond beam (its plane row), at `scale` of its 0.1 N.
fn small_parallel(scale: f64) -> Model {
    let scene =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/small_parallel.toml");
    let mut scene = bbr_dem::model::spec::Scene::load(&scene).unwrap();
    scene.load.total_force_n *= scale;
    Model::from_scene(&scene).unwrap()
}

fn relative(a: &Measures, b: &Measures) -> [f64; 3] {
    let rel = |x: f64, y: f64| x / y - 1.0;
    [
        rel(a.deflection_m, b.deflection_m),
        rel(a.sigma11_bottom_pa, b.sigma11_bottom_pa),
        rel(a.sigma11_top_pa, b.sigma11_top_pa),
    ]
}

/// Held to the exact answer of ESyS's own law (native-esys-law, as the suites hold it), with the
/// total law's (native-newton) shown: the two laws differ by -6.4e-8 / -6.7e-6 / +7.6e-6 here
/// (docs/ENGINES.md), most of 1e-5, and ESyS's own floor on its law spans +-4.5e-6 in sigma11
/// top (measured: +2.1e-6 at the old time step, -4.5e-6 at the step of each row's own bound).
#[test]
fn parallel_bond_40x5x4_at_full_load_matches_the_geometrically_exact_static_solve() {
    let model = small_parallel(1.0);
    let opts = RunOptions {
        time_limit_s: 1200.0,
        ..Default::default()
    };
    let esys = Measures::of(
        &model,
        &bbr_dem::engine::run(&Esys::default(), &model, &opts).unwrap(),
    );
    let exact_of = |name: &str| {
        let engine = bbr_dem::engine::by_name(name).unwrap();
        Measures::of(
            &model,
            &bbr_dem::engine::run(engine.as_ref(), &model, &RunOptions::default()).unwrap(),
        )
    };
    let own = exact_of("native-esys-law");
    let total = exact_of("native-newton");
    eprintln!(
        "40x5x4 at 0.1 N (deflection, sigma11 bottom, top) vs native-esys-law: {:?}; vs \
         native-newton: {:?}",
        relative(&esys, &own),
        relative(&esys, &total)
    );
    let errs = relative(&esys, &own);
    for e in errs {
        assert!(e.abs() <= 1e-5, "{errs:?}");
    }
    assert_reactions(&model, &esys);
}

#[test]
fn parallel_bond_40x5x4_linear_part_matches_the_exact_small_strain_solve() {
    // 0.03 N: the mean of +P and -P leaves the geometric effect's even part (the load on the top
    // face, the supports on the bottom one), measured 1.3e-5 at 0.1 N and growing as P^2; at 0.03 N
    // it is ~1e-6, and the rotations stay large enough for ESyS's acos angles.
    let model = small_parallel(0.3);
    let exact = Measures::of(&model, &bbr_dem::solver::implicit::solve(&model).unwrap());
    let mut opts = RunOptions {
        time_limit_s: 1200.0,
        ..Default::default()
    };
    // A stop at 3e-6 of the displacement: at 0.03 N ESyS's acos angles make the displacements
    // wander by ~6e-7 of themselves once at rest (measured on the -P run, whose distance to rest
    // then stalled between 1e-6 and 3e-6 with some damping and wall settings and fell below 1e-6
    // with others).
    opts.settings
        .insert("tolerance".to_string(), "3e-6".to_string());
    let (lin, plus, minus) = linear_part(&model, &opts);
    let errs = relative(&lin, &exact);
    eprintln!(
        "40x5x4 at 0.03 N: +P {:e} m, -P {:e} m, exact {:e} m; mean vs exact (deflection, sigma11 bottom, top): {errs:?}",
        plus.deflection_m, minus.deflection_m, exact.deflection_m
    );
    // Deflection to 1e-5 (measured -7.5e-7 to -1.2e-6 over four damping, wall and stop
    // settings). sigma11 is a difference of neighbouring balls' motion, and in the mean of +P and
    // -P that noise does not cancel: measured from -7.1e-6 to +4.2e-5 over the same four settings
    // (bottom layer; top -4.2e-6 to +3.8e-5). At the full 0.1 N (the test above) it is 8e-6.
    assert!(errs[0].abs() <= 1e-5, "{errs:?}");
    for e in &errs[1..] {
        assert!(e.abs() <= 1e-4, "{errs:?}");
    }
}

/// ESyS rebuilds its neighbour table when a ball has moved half the Verlet distance, and drops
/// the bonded walls (supports, load) when it does: measured on the R = 1 mm paper row, whose load
/// wall carried 0 N after the midspan passed 0.2 mm (Verlet distance then 0.4 mm). With the
/// Verlet distance at 5 % of the beam's extent the row carries its load to the end and meets the
/// geometrically exact static solve (measured: deflection 2e-8, sigma11 +3.3e-6 / -4.2e-6,
/// reactions +1.1e-4 of P/2). Its nx is odd, so the bonds read for sigma11 turn
/// (kappa d/2): the small-strain law on ESyS's motion, used before, put sigma11 1.2e-4 and the
/// reactions 90 % off; the total law has no such error (docs/ENGINES.md).
#[test]
fn the_r1mm_paper_row_keeps_its_load_wall_past_the_old_verlet_distance() {
    let scene =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/paper_r1mm.toml");
    let model = Model::from_scene(&bbr_dem::model::spec::Scene::load(&scene).unwrap()).unwrap();
    let opts = RunOptions {
        time_limit_s: 900.0,
        ..Default::default()
    };
    let r = bbr_dem::engine::run(&Esys::default(), &model, &opts).unwrap();
    let esys = Measures::of(&model, &r);
    let newton = bbr_dem::engine::by_name("native-newton").unwrap();
    let exact = Measures::of(
        &model,
        &bbr_dem::engine::run(newton.as_ref(), &model, &RunOptions::default()).unwrap(),
    );
    // Past the old rebuild point (0.2 mm) by far.
    assert!(exact.deflection_m > 3e-4, "{}", exact.deflection_m);
    let errs = relative(&esys, &exact);
    eprintln!("r1mm vs native-newton (deflection, sigma11 bottom, top): {errs:?}");
    for e in errs {
        assert!(e.abs() <= 1e-5, "{errs:?}");
    }
    assert_reactions(&model, &esys);
}

/// Each support carries half the load: the reactions from the bond forces on ESyS's motion, to
/// 3e-4 of P/2. ESyS's rotational bond is another total law than the one the forces are read
/// with, and the supports turn by ~1e-2 rad: measured on the R = 1 mm row from -1.1e-4 to
/// +1.1e-4 over wall springs of 10 and 100 kn and stops at 1e-6 and 1e-8 (the same with both),
/// on the 40 x 5 x 4 row -2.7e-5; the small-strain law had them 11 % and 90 % off.
fn assert_reactions(model: &Model, m: &Measures) {
    let half: f64 = 0.5 * model.loads.iter().map(|(_, f)| -f[2]).sum::<f64>();
    let errs = [
        m.reaction_left_n / half - 1.0,
        m.reaction_right_n / half - 1.0,
    ];
    eprintln!("reactions vs P/2 (left, right): {errs:?}");
    for e in errs {
        assert!(e.abs() <= 3e-4, "{errs:?}");
    }
}

/// A scene that moves too far for that Verlet distance ends named, not with a wrong answer: the
/// 40 x 5 x 4 row at 20 times its load bends about 0.8 mm, past 0.45 of 5 % of its 20 mm.
#[test]
fn a_ball_near_half_the_verlet_distance_stops_the_run_named() {
    let model = small_parallel(20.0);
    let opts = RunOptions {
        time_limit_s: 300.0,
        ..Default::default()
    };
    let e = bbr_dem::engine::run(&Esys::default(), &model, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("Verlet distance"), "{e}");
    assert!(kept_dir(&e).join("status.json").is_file(), "{e}");
    std::fs::remove_dir_all(kept_dir(&e)).unwrap();
}

/// The run directory an engine error says it kept.
fn kept_dir(e: &str) -> PathBuf {
    e.split("run directory kept: ")
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .map(PathBuf::from)
        .unwrap_or_else(|| panic!("no kept run directory named: {e}"))
}
