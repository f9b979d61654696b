use super::*;
use crate::error::Error;
use crate::model::law::{self, BondForce};
use crate::model::spec::Scene;
use crate::result::{Convergence, Stop};
use std::collections::HashMap;
use std::collections::{BTreeSet, HashSet};
use std::os::unix::process::ExitStatusExt;
use std::time::{Duration, Instant};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/liggghts")
}

fn fixture(name: &str) -> String {
    std::fs::read_to_string(fixtures().join(name)).unwrap()
}

/// The beam of the real LIGGGHTS output kept in tests/fixtures/liggghts.
fn tiny() -> Model {
    Model::from_scene(&Scene::load(&fixtures().join("tiny.toml")).unwrap()).unwrap()
}

fn beam(nx: usize, ny: usize, nz: usize, bond: &str) -> Model {
    crate::testkit::Beam::paper("central", nx, ny, nz)
        .bond_toml(bond)
        .model()
}

fn opts(pairs: &[(&str, &str)]) -> RunOptions {
    RunOptions {
        settings: pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        ..Default::default()
    }
}

fn plan(model: &Model, pairs: &[(&str, &str)]) -> Plan {
    Plan::of(
        model,
        &Settings::for_engine(ENGINE_NAME, &opts(pairs)).unwrap(),
    )
    .unwrap()
}

/// Section `name` of a LAMMPS data file: its non-empty lines up to the next section.
fn section<'a>(text: &'a str, name: &str) -> Vec<&'a str> {
    let mut lines = text.lines().skip_while(|l| l.trim() != name).skip(1);
    let mut out = Vec::new();
    for l in lines.by_ref() {
        let t = l.trim();
        if t.is_empty() {
            if out.is_empty() {
                continue;
            }
            break;
        }
        out.push(t);
    }
    out
}

#[test]
fn data_file_gives_liggghts_the_model_to_the_last_bit() {
    let m = beam(7, 2, 3, "model = \"central\"\ndiagonal_ratio = 0.7");
    let types = Types::of(&m);
    let text = data_file(&m, &types);
    let header = |what: &str| -> usize {
        text.lines()
            .find(|l| {
                l.trim().ends_with(what)
                    && l.split_whitespace().count() == what.split(' ').count() + 1
            })
            .and_then(|l| l.split_whitespace().next()?.parse().ok())
            .unwrap()
    };
    assert_eq!(header("atoms"), m.particles.len());
    assert_eq!(header("bonds"), m.bonds.len());
    assert_eq!(header("atom types"), types.atom_kinds.len());
    assert_eq!(header("bond types"), types.bond_coeffs.len());
    let coeffs: Vec<(f64, f64)> = section(&text, "Bond Coeffs")
        .iter()
        .map(|l| {
            let w: Vec<f64> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
            (w[1], w[2])
        })
        .collect();
    let masses: Vec<f64> = section(&text, "Masses")
        .iter()
        .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect();
    let atoms = section(&text, "Atoms");
    assert_eq!(atoms.len(), m.particles.len());
    let mut atom_type = vec![0usize; m.particles.len()];
    for l in atoms {
        let w: Vec<&str> = l.split_whitespace().collect();
        let id: usize = w[0].parse().unwrap();
        let p = &m.particles[id - 1];
        assert_eq!(w[1], "1", "molecule id");
        atom_type[id - 1] = w[2].parse().unwrap();
        for a in 0..3 {
            let x: f64 = w[3 + a].parse().unwrap();
            assert_eq!(x.to_bits(), p.position_m[a].to_bits(), "atom {id}");
        }
        assert_eq!(masses[atom_type[id - 1] - 1].to_bits(), p.mass_kg.to_bits());
    }
    let bonds = section(&text, "Bonds");
    assert_eq!(bonds.len(), m.bonds.len());
    for (k, l) in bonds.iter().enumerate() {
        let w: Vec<usize> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
        let b = &m.bonds[k];
        assert_eq!((w[0], w[2], w[3]), (k + 1, b.i + 1, b.j + 1));
        let (kk, r0) = coeffs[w[1] - 1];
        // harmonic: E = K (r - r0)^2, force 2 K (r - r0) = kn (r - r0).
        assert_eq!((2.0 * kk).to_bits(), b.stiffness.kn_n_per_m.to_bits());
        assert_eq!(r0.to_bits(), b.rest_length_m.to_bits());
    }
}

#[test]
fn bond_types_are_the_distinct_coefficient_pairs() {
    let mut m = beam(9, 3, 4, "model = \"central\"\ndiagonal_ratio = 0.5");
    let distinct = |m: &Model| -> usize {
        m.bonds
            .iter()
            .map(|b| (b.stiffness.kn_n_per_m.to_bits(), b.rest_length_m.to_bits()))
            .collect::<BTreeSet<_>>()
            .len()
    };
    let before = Types::of(&m).bond_coeffs.len();
    assert_eq!(before, distinct(&m));
    // Per-bond stiffness that differs by bond: three bonds with a new k give one new type
    // each only where (k, r0) is new.
    let r0 = m.bonds[0].rest_length_m;
    let same_r0: Vec<usize> = (0..m.bonds.len())
        .filter(|&k| m.bonds[k].rest_length_m == r0)
        .take(3)
        .collect();
    for &k in &same_r0 {
        m.bonds[k].stiffness.kn_n_per_m *= 3.0;
    }
    m.bonds[same_r0[2]].stiffness.kn_n_per_m *= 2.0;
    let types = Types::of(&m);
    assert_eq!(types.bond_coeffs.len(), distinct(&m));
    assert_eq!(types.bond_coeffs.len(), before + 2);
    for (k, b) in m.bonds.iter().enumerate() {
        let (kk, r0) = types.bond_coeffs[types.bond_type[k]];
        assert_eq!(2.0 * kk, b.stiffness.kn_n_per_m);
        assert_eq!(r0, b.rest_length_m);
    }
}

/// Atom ids (0-based) of the groups file's `group NAME type ...` line.
fn group_members(groups: &str, name: &str, types: &Types) -> HashSet<usize> {
    let line = groups
        .lines()
        .find(|l| l.starts_with(&format!("group {name} type ")))
        .unwrap_or_else(|| panic!("no group {name}"));
    let listed: HashSet<usize> = line
        .split_whitespace()
        .skip(3)
        .map(|t| t.parse::<usize>().unwrap() - 1)
        .collect();
    (0..types.atom_type.len())
        .filter(|p| listed.contains(&types.atom_type[*p]))
        .collect()
}

#[test]
fn groups_hold_the_supports_and_carry_the_load() {
    for nx in [8, 9] {
        let m = beam(nx, 3, 3, "model = \"central\"");
        let types = Types::of(&m);
        let groups = groups_file(&types, false);
        let with = |pattern: [bool; 3]| -> HashSet<usize> {
            (0..m.particles.len())
                .filter(|&p| m.fixed[p][..3] == pattern)
                .collect()
        };
        assert_eq!(
            group_members(&groups, "held_z", &types),
            with([false, false, true])
        );
        assert_eq!(
            group_members(&groups, "held_yz", &types),
            with([false, true, true])
        );
        assert_eq!(
            group_members(&groups, "held_xyz", &types),
            with([true, true, true])
        );
        assert!(groups.contains("fix hold_z held_z setforce NULL NULL 0.0"));
        assert!(groups.contains("fix hold_yz held_yz setforce NULL 0.0 0.0"));
        let deflection = group_members(&groups, "deflection", &types);
        assert_eq!(
            deflection,
            m.groups.deflection.iter().copied().collect::<HashSet<_>>()
        );
        // The addforce lines, applied to their groups, sum to the total load.
        let mut total = 0.0;
        for line in groups.lines().filter(|l| l.contains(" addforce ")) {
            let w: Vec<&str> = line.split_whitespace().collect();
            let fz: f64 = w[6].parse().unwrap();
            total += fz * group_members(&groups, w[2], &types).len() as f64;
        }
        assert!((total + m.total_load_n).abs() < 1e-15 * m.total_load_n);
        assert!(!groups.contains("energy yes"));
        assert!(groups_file(&types, true).contains("fix_modify load_1 energy yes"));
    }
}

#[test]
fn deck_fills_every_placeholder_for_both_methods() {
    let m = beam(10, 2, 3, "model = \"central\"");
    let types = Types::of(&m);
    for method in ["relax", "minimize"] {
        let p = plan(&m, &[("method", method)]);
        let text = deck(&m, &p, &types).unwrap();
        assert!(!text.contains("{{") && !text.contains("}}"), "{text}");
        assert!(text.contains(&format!("read_data       {DATA_FILE}")));
        assert!(text.contains(&format!("include         {GROUPS_FILE}")));
        assert!(text.contains("format \"%d %.17g %.17g %.17g\""));
        assert!(text.contains("bond/local dist force"));
        if method == "relax" {
            assert!(text.contains("fix             bbr_damping all viscous "));
            assert!(text.contains("pre no post no"));
            assert!(!text.contains("minimize "));
        } else {
            assert!(text.contains("min_style       cg"));
            assert!(text.contains("min_modify      line quadratic dmax "));
            assert!(text.contains("compute         thermo_pe all pe"));
            assert!(!text.contains("viscous"));
        }
    }
}

#[test]
fn settings_are_validated_and_name_the_key() {
    let bad = [
        (vec![("bogus", "1")], "bogus"),
        (vec![("method", "cg")], "method"),
        (vec![("tolerance", "0")], "tolerance"),
        (vec![("tolerance", "abc")], "tolerance"),
        (vec![("residual", "2")], "residual"),
        (vec![("damping", "-1")], "damping"),
        (vec![("dt_factor", "1.5")], "dt_factor"),
        (vec![("chunk", "2.5")], "chunk"),
        (vec![("max_steps", "0")], "max_steps"),
        (vec![("method", "minimize"), ("damping", "0.9")], "damping"),
        (vec![("method", "relax"), ("dmax_m", "1e-6")], "dmax_m"),
    ];
    for (pairs, key) in bad {
        let e = Settings::for_engine(ENGINE_NAME, &opts(&pairs)).unwrap_err();
        assert_eq!(e.field(), Some(key), "{e}");
    }
    let s = Settings::for_engine(
        ENGINE_NAME,
        &opts(&[("method", "minimize"), ("chunk", "50"), ("dmax_m", "1e-7")]),
    )
    .unwrap();
    assert_eq!(s.method, Method::Minimize);
    assert_eq!(s.chunk, Some(50));
    assert_eq!(s.dmax_m, Some(1e-7));
}

#[test]
fn parallel_bond_scene_is_refused_not_run_as_another_model() {
    let m = beam(6, 2, 2, "model = \"parallel-bond\"\nalpha = 1.0");
    let engine = Liggghts {
        executable: Some(fixtures().join("fake_liggghts_ok.sh")),
        mpirun: None,
    };
    let e = crate::engine::run(&engine, &m, &RunOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("rotational") && msg.contains("parallel-bond"),
        "{msg}"
    );
    assert!(matches!(e, Error::Engine { run_dir: None, .. }));
    // A central model carrying shear stiffness is refused as well.
    let mut c = beam(6, 2, 2, "model = \"central\"");
    c.bonds[3].stiffness.ks_n_per_m = 1.0;
    assert!(engine.supports(&c).unwrap_err().contains("bond 3"));
}

/// Eigenvalues of M^-1/2 K M^-1/2 on the free DOFs, from the assembled bond matrices, and
/// the frequency of the mode that carries most of the static deflection under the load (the
/// first vertical bending mode; lateral and torsional modes, lower on a narrow beam, are not
/// excited by the symmetric load).
fn dense_modes(m: &Model) -> (Vec<f64>, f64) {
    let free: Vec<(usize, usize)> = (0..m.particles.len())
        .flat_map(|p| (0..3).map(move |a| (p, a)))
        .filter(|&(p, a)| !m.fixed[p][a])
        .collect();
    let index: HashMap<(usize, usize), usize> =
        free.iter().enumerate().map(|(k, &pa)| (pa, k)).collect();
    let n = free.len();
    let mut k = nalgebra::DMatrix::<f64>::zeros(n, n);
    for b in &m.bonds {
        let kb = law::bond_stiffness_matrix(m, b, 3);
        let dofs: Vec<(usize, usize)> = (0..3)
            .map(|a| (b.i, a))
            .chain((0..3).map(|a| (b.j, a)))
            .collect();
        for (r, dr) in dofs.iter().enumerate() {
            for (c, dc) in dofs.iter().enumerate() {
                if let (Some(&ir), Some(&ic)) = (index.get(dr), index.get(dc)) {
                    let s = 1.0 / (m.particles[dr.0].mass_kg * m.particles[dc.0].mass_kg).sqrt();
                    k[(ir, ic)] += kb[r][c] * s;
                }
            }
        }
    }
    let mut f = nalgebra::DVector::<f64>::zeros(n);
    for &(p, load) in &m.loads {
        for a in 0..3 {
            if let Some(&i) = index.get(&(p, a)) {
                f[i] += load[a] / m.particles[p].mass_kg.sqrt();
            }
        }
    }
    let eig = k.symmetric_eigen();
    let carrier = (0..n)
        .max_by(|&a, &b| {
            let share = |i: usize| eig.eigenvectors.column(i).dot(&f).powi(2) / eig.eigenvalues[i];
            share(a).total_cmp(&share(b))
        })
        .unwrap();
    let bending = eig.eigenvalues[carrier].sqrt();
    let mut w: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    w.sort_by(f64::total_cmp);
    (w, bending)
}

#[test]
fn mode_estimates_against_the_exact_spectrum() {
    let m = beam(20, 3, 4, "model = \"central\"");
    let (w, bending) = dense_modes(&m);
    let highest = w[w.len() - 1].sqrt();
    let est = highest_mode_rad_s(&m);
    // Power iteration approaches the top from below.
    assert!(
        est <= highest * (1.0 + 1e-9) && est > 0.97 * highest,
        "{est} vs {highest}"
    );
    // The beam-theory first mode is an estimate; this stubby beam is softer than theory.
    let first = first_bending_mode_rad_s(&m);
    eprintln!("first bending mode: estimate {first:.5e}, exact {bending:.5e} rad/s");
    assert!(
        first > 0.8 * bending && first < 1.5 * bending,
        "{first} vs {bending}"
    );
}

#[test]
fn verlet_step_limit_with_and_without_drag() {
    // Undamped velocity Verlet is stable up to omega dt = 2 exactly.
    assert!(verlet_amplification(1.999, 0.0) <= 1.0 + 1e-9);
    assert!(verlet_amplification(2.001, 0.0) > 1.0 + 1e-6);
    assert!((critical_time_step_s(1.0e6, 0.0) - 2.0e-6).abs() < 1e-18);
    // Drag on the half-step velocity shortens the stable step; check it against the
    // recurrence itself, iterated: bounded just below the limit, growing just above.
    let (omega, c) = (1.0e6, 3.0e5);
    let dt = critical_time_step_s(omega, c);
    assert!(dt < 2.0 / omega);
    let grow = |dt: f64| {
        let (w, g) = (omega * dt, c * dt);
        let (mut x, mut v, mut a) = (1.0f64, 0.0f64, -w * w);
        for _ in 0..20_000 {
            let vh = v + 0.5 * a;
            x += vh;
            a = -w * w * x - g * vh;
            v = vh + 0.5 * a;
        }
        x.abs() + v.abs()
    };
    assert!(grow(0.99 * dt) < 10.0, "{}", grow(0.99 * dt));
    // Above the limit the amplitude explodes (to inf or NaN within 20,000 steps).
    let above = grow(1.02 * dt);
    assert!(!above.is_finite() || above > 1e3, "{above}");
}

#[test]
fn real_screen_output_is_read() {
    let s = Screen::parse(&fixture("tiny.screen.txt"));
    let m = tiny();
    assert_eq!(s.atoms, Some(m.particles.len()));
    assert_eq!(s.bonds, Some(m.bonds.len()));
    assert!(s.version.as_deref().unwrap().contains("3.8.0"));
    assert!(s.errors.is_empty() && s.ended);
    let (stop, step) = s.done.unwrap();
    assert_eq!(stop, Stop::Converged);
    // Every step LIGGGHTS timed belongs to a chunk: the loop-time sum is the final step.
    assert_eq!(s.loop_steps, step);
    let last = *s.chunks.last().unwrap();
    assert_eq!(last.step, step);
    assert!(last.change < 1e-9 && last.residual < 1e-5);
    // Steps strictly increase chunk by chunk.
    assert!(s.chunks.windows(2).all(|w| w[1].step > w[0].step));
}

fn parse_fixture(m: &Model) -> std::result::Result<Vec<BondForce>, String> {
    let x = parse_positions(&fixture("tiny.positions.dump"), m)?;
    parse_bond_forces(&fixture("tiny.bonds.dump"), m, &Types::of(m), &x)
}

#[test]
fn real_dumps_give_an_equilibrium_with_the_bond_law_convention() {
    let m = tiny();
    let x = parse_positions(&fixture("tiny.positions.dump"), &m).unwrap();
    let forces = parse_fixture(&m).unwrap();
    let u: Vec<[f64; 3]> = x
        .iter()
        .zip(&m.particles)
        .map(|(x, p)| law::sub(*x, p.position_m))
        .collect();
    // Statics: the bond forces balance the loads on every free DOF.
    let r = crate::model::law::relative_residual(&m, false, &forces);
    assert!(r < 1e-8, "residual {r}");
    let fmax = forces
        .iter()
        .map(|f| law::dot(f.force_on_i_n, f.force_on_i_n).sqrt())
        .fold(0.0, f64::max);
    for (b, f) in m.bonds.iter().zip(&forces) {
        // Harmonic spring on the current length, pulling i toward j in tension.
        let rij = law::sub(x[b.j], x[b.i]);
        let len = law::dot(rij, rij).sqrt();
        let tension = b.stiffness.kn_n_per_m * (len - b.rest_length_m);
        let expected = law::scale(rij, tension / len);
        for a in 0..3 {
            assert!((f.force_on_i_n[a] - expected[a]).abs() < 1e-9 * fmax);
        }
    }
    let result = RunResult {
        engine: ENGINE_NAME.into(),
        kinematics: Kinematics::GeometricallyExact,
        displacement_m: u,
        rotation_rad: None,
        bond_forces: forces,
        convergence: Convergence::default(),
        timings_s: Vec::new(),
        info: Default::default(),
        reduction: None,
        outside: None,
        provenance: None,
    };
    let me = crate::measure::Measures::of(&m, &result);
    assert!((me.reaction_left_n + me.reaction_right_n - m.total_load_n).abs() < 1e-8);
    assert!(me.sigma11_bottom_pa > 0.0 && me.sigma11_top_pa < 0.0);
    assert!(me.deflection_m > 0.0);
}

#[test]
fn broken_dumps_are_refused_each_with_its_own_message() {
    let m = tiny();
    let pos = fixture("tiny.positions.dump");
    let bonds = fixture("tiny.bonds.dump");
    let x = parse_positions(&pos, &m).unwrap();
    let types = Types::of(&m);
    let drop_last = |t: &str, n: usize| {
        let lines: Vec<&str> = t.lines().collect();
        lines[..lines.len() - n].join("\n")
    };
    let e = parse_positions(&drop_last(&pos, 3), &m).unwrap_err();
    assert!(e.contains("truncated") && e.contains("13 of 16"), "{e}");
    let e = parse_positions(&pos.replace("ITEM: ATOMS", "ITEM: NOTHING"), &m).unwrap_err();
    assert!(e.contains("truncated or malformed"), "{e}");
    let other = beam(5, 2, 2, "model = \"central\"");
    let e = parse_positions(&pos, &other).unwrap_err();
    assert!(e.contains("atom count differs") && e.contains("20"), "{e}");
    let row = pos.lines().find(|l| l.starts_with("7 ")).unwrap();
    let nan_row = format!(
        "7 nan {}",
        row.split_whitespace().skip(2).collect::<Vec<_>>().join(" ")
    );
    let e = parse_positions(&pos.replace(row, &nan_row), &m).unwrap_err();
    assert!(e.contains("non-finite") && e.contains("particle 6"), "{e}");

    let e = parse_bond_forces(&drop_last(&bonds, 1), &m, &types, &x).unwrap_err();
    assert!(e.contains("truncated") && e.contains("59 of 60"), "{e}");
    let e = parse_bond_forces(
        &bonds.replace("NUMBER OF ENTRIES\n60", "NUMBER OF ENTRIES\n59"),
        &m,
        &types,
        &x,
    )
    .unwrap_err();
    assert!(e.contains("bond count differs"), "{e}");
    let first = bonds
        .lines()
        .find(|l| l.starts_with("1 5 1 "))
        .unwrap()
        .to_string();
    let e = parse_bond_forces(
        &bonds.replace(&first, &first.replacen("1 5 1 ", "1 5 2 ", 1)),
        &m,
        &types,
        &x,
    )
    .unwrap_err();
    assert!(e.contains("type 2 in the dump"), "{e}");
    let e = parse_bond_forces(
        &bonds.replace(&first, &first.replacen("1 5 1 ", "1 16 1 ", 1)),
        &m,
        &types,
        &x,
    )
    .unwrap_err();
    assert!(e.contains("does not"), "{e}");
    let w: Vec<&str> = first.split_whitespace().collect();
    let e = parse_bond_forces(
        &bonds.replace(&first, &format!("1 5 1 {} -nan", w[3])),
        &m,
        &types,
        &x,
    )
    .unwrap_err();
    assert!(e.contains("non-finite"), "{e}");
}

/// Screen errors and runs of fake LIGGGHTS executables.
mod runs;
