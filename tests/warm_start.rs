//! Warm starts (`RunOptions::warm_start`, `--warm-from`): the refusals, the inputs each outside
//! code is given, native-explicit from native-newton's answer; behind `--features crosscheck`,
//! every outside code started at native-newton's answer and at a deliberately wrong one
//! (docs/WARM_START.md).

use bbr_dem::engine::external::lammps_family::{self as family, Plan, Settings, Types};
use bbr_dem::engine::{self, esys, lammps, liggghts, yade, RunOptions, WarmStart, ENGINES};
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::result::{ParallelLaw, RunResult};
use bbr_dem::testkit::Beam;
use std::path::Path;

fn central(nx: usize, ny: usize, nz: usize) -> Model {
    Beam::paper("central", nx, ny, nz).model()
}

fn parallel(nx: usize, ny: usize, nz: usize) -> Model {
    Beam::paper("parallel-bond", nx, ny, nz).model()
}

/// A start whose every value names its ball, zero on the model's held components:
/// u = (p, -2p, -3p) x 1e-9 m (and r = (p, 2p, -p) x 1e-9 rad with rotations).
fn labelled(m: &Model) -> WarmStart {
    let held = |p: usize, a: usize, v: f64| if m.fixed[p][a] { 0.0 } else { v };
    let n = m.particles.len();
    let rot = m.bond_model == bbr_dem::model::BondModel::ParallelBond;
    WarmStart {
        displacement_m: (0..n)
            .map(|p| {
                let f = p as f64 * 1e-9;
                [held(p, 0, f), held(p, 1, -2.0 * f), held(p, 2, -3.0 * f)]
            })
            .collect(),
        rotation_rad: rot.then(|| {
            (0..n)
                .map(|p| {
                    let f = p as f64 * 1e-9;
                    [held(p, 3, f), held(p, 4, 2.0 * f), held(p, 5, -f)]
                })
                .collect()
        }),
        from_engine: "native-newton".into(),
    }
}

fn warm(w: WarmStart) -> RunOptions {
    RunOptions {
        warm_start: Some(w),
        ..Default::default()
    }
}

fn solve_newton(m: &Model) -> RunResult {
    let e = engine::by_name("native-newton").unwrap();
    engine::run(e.as_ref(), m, &RunOptions::default()).unwrap()
}

fn read_rows(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

// ---- refusals ------------------------------------------------------------------------------

#[test]
fn an_engine_without_the_capability_refuses_naming_warm_start() {
    let m = central(8, 2, 3);
    let opts = warm(labelled(&m));
    let refusing: Vec<_> = ENGINES.iter().filter(|c| !c.warm_start).collect();
    // The static solves take no start.
    for name in ["native-implicit", "native-newton", "native-incremental"] {
        assert!(refusing.iter().any(|c| c.name == name), "{name}");
    }
    for c in refusing {
        let e = engine::run((c.make)().as_ref(), &m, &opts).unwrap_err();
        assert_eq!(e.field(), Some("warm_start"), "{}: {e}", c.name);
        // The message names the engines that can.
        assert!(e.to_string().contains("liggghts"), "{e}");
    }
}

#[test]
fn the_incremental_parallel_bond_and_failure_scenes_are_refused() {
    let m = parallel(8, 2, 3);
    let opts = warm(labelled(&m));
    let incremental: Vec<_> = ENGINES
        .iter()
        .filter(|c| c.warm_start && c.parallel_law == Some(ParallelLaw::Incremental))
        .collect();
    // native-explicit and YADE run the incremental law.
    assert!(incremental.len() >= 2);
    for c in incremental {
        let e = engine::run((c.make)().as_ref(), &m, &opts).unwrap_err();
        assert_eq!(e.field(), Some("warm_start"), "{}: {e}", c.name);
        assert!(e.to_string().contains("incremental"), "{e}");
    }
    // The same engines take the central lattice's start (refused for another reason only).
    let failure = Model::from_scene(
        &Scene::load(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("compare/scenes/crosscheck_failure_central.toml"),
        )
        .unwrap(),
    )
    .unwrap();
    let e = engine::refuse_warm_start(&engine::native::EXPLICIT, &failure).unwrap_err();
    assert_eq!(e.field(), Some("warm_start"));
    assert!(e.to_string().contains("bond strengths"), "{e}");
    assert!(engine::refuse_warm_start(&engine::native::EXPLICIT, &central(8, 2, 3)).is_ok());
}

#[test]
fn esys_refuses_the_parallel_bonds_rotations_before_it_starts() {
    // Stand-ins for the executables: the refusal comes before anything runs.
    let e = esys::Esys {
        executable: Some("/bin/true".into()),
        mpirun: Some("/bin/true".into()),
    };
    let m = parallel(8, 1, 3);
    let err = engine::run(&e, &m, &warm(labelled(&m))).unwrap_err();
    assert_eq!(err.field(), Some("warm_start"), "{err}");
    assert!(err.to_string().contains("orientation"), "{err}");
}

#[test]
fn a_ramp_is_refused_with_a_warm_start() {
    let m = central(8, 2, 3);
    let mut opts = warm(labelled(&m));
    opts.settings
        .insert("ramp_periods".to_string(), "1".to_string());
    let e = engine::run(&engine::native::Explicit, &m, &opts).unwrap_err();
    assert_eq!(e.field(), Some("ramp_periods"), "{e}");
}

// ---- the inputs each code is given ---------------------------------------------------------

#[test]
fn the_lammps_familys_data_file_puts_the_atoms_at_the_start_and_keeps_r0() {
    let m = central(7, 2, 3);
    let w = labelled(&m);
    for units in [lammps::units_of(&m).unwrap(), family::Units::SI] {
        let types = Types::in_units(&m, units);
        let cold = family::data_file(&m, &types);
        let warm = family::data_file_from(&m, &types, Some(&w.displacement_m));
        let section = |text: &str, name: &str| -> Vec<String> {
            text.lines()
                .skip_while(|l| l.trim() != name)
                .skip(2)
                .take_while(|l| !l.trim().is_empty())
                .map(str::to_string)
                .collect()
        };
        // Masses, bond coefficients (K, r0 per type) and bonds: the same lines as cold.
        for name in ["Masses", "Bond Coeffs", "Bonds"] {
            assert_eq!(section(&cold, name), section(&warm, name), "{name}");
        }
        let atoms = section(&warm, "Atoms");
        assert_eq!(atoms.len(), m.particles.len());
        for line in atoms {
            let w_: Vec<&str> = line.split_whitespace().collect();
            let p: usize = w_[0].parse::<usize>().unwrap() - 1;
            for a in 0..3 {
                let x: f64 = w_[3 + a].parse::<f64>().unwrap() * units.length_m;
                // Scaled by a power of two: the sum x0 + u to the last bit.
                let want = m.particles[p].position_m[a] + w.displacement_m[p][a];
                assert_eq!(x.to_bits(), want.to_bits(), "atom {} axis {a}", p + 1);
            }
        }
    }
}

#[test]
fn the_decks_add_the_starts_deflection_back_and_print_the_start_residual() {
    let m = central(7, 2, 3);
    let w = labelled(&m);
    // The deflection group's mean -u_z, by hand: u_z = -3p x 1e-9 on its balls.
    let g = &m.groups.deflection;
    let by_hand = g.iter().map(|&p| 3.0 * p as f64 * 1e-9).sum::<f64>() / g.len() as f64;
    assert!((w.watched_m(&m) - by_hand).abs() <= 1e-15 * by_hand);
    let opts = RunOptions::default();
    let mut plan = Plan::of(&m, &Settings::for_engine("lammps", &opts).unwrap()).unwrap();
    plan.start_deflection_m = by_hand;
    let u = lammps::units_of(&m).unwrap();
    for (deck, length) in [
        (
            lammps::deck(&m, &plan, &Types::in_units(&m, u)).unwrap(),
            u.length_m,
        ),
        (liggghts::deck(&m, &plan, &Types::of(&m)).unwrap(), 1.0),
    ] {
        let line = deck
            .lines()
            .find(|l| l.starts_with("variable        deflection equal"))
            .unwrap();
        let offset: f64 = line
            .split("-c_bbr_uz+(")
            .nth(1)
            .unwrap()
            .trim_end_matches(')')
            .parse()
            .unwrap();
        assert_eq!(offset * length, by_hand, "{line}");
        let run0 = deck
            .find("run             0\n")
            .expect("run 0 before the loop");
        let start = deck.find("BBR-START ${residual}").unwrap();
        let loop_ = deck.find("label           chunk_loop").unwrap();
        assert!(run0 < start && start < loop_);
    }
}

#[test]
fn yade_is_given_start_csv_beside_the_undeformed_balls() {
    let m = central(6, 2, 3);
    let w = labelled(&m);
    let dir = tempfile::tempdir().unwrap();
    let settings = yade::Settings::default();
    let step = yade::Step::physical(&m, 1e-7);
    yade::export_from(
        &m,
        &settings,
        &step,
        0.0,
        Some(&w.displacement_m),
        dir.path(),
    )
    .unwrap();
    let balls = std::fs::read_to_string(dir.path().join("balls.csv")).unwrap();
    for (line, p) in balls.lines().skip(1).zip(&m.particles) {
        let x: Vec<f64> = line
            .split(',')
            .skip(1)
            .take(3)
            .map(|v| v.parse().unwrap())
            .collect();
        // The undeformed geometry: the interactions are made there.
        assert_eq!(x, p.position_m.to_vec());
    }
    let start = read_rows(&dir.path().join("start.csv"));
    assert_eq!(start.len(), m.particles.len());
    for (k, row) in start.iter().enumerate() {
        assert_eq!(row[0], k as f64);
        assert_eq!(row[1..4], w.displacement_m[k]);
    }
    let s: yade::DriverSettings =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("settings.json")).unwrap())
            .unwrap();
    assert!(s.warm_start);
    // Cold: no start, and settings.json says so.
    let cold = tempfile::tempdir().unwrap();
    yade::export(&m, &settings, &step, 0.0, cold.path()).unwrap();
    assert!(!cold.path().join("start.csv").exists());
    let s: yade::DriverSettings =
        serde_json::from_str(&std::fs::read_to_string(cold.path().join("settings.json")).unwrap())
            .unwrap();
    assert!(!s.warm_start);
}

#[test]
fn esys_is_given_start_csv_and_walls_on_the_undeformed_beam() {
    let m = central(8, 2, 3);
    let w = labelled(&m);
    let opts = RunOptions::default();
    let settings = esys::Settings::from_options(&opts).unwrap();
    let carry = esys::carry(&m).unwrap();
    let plan = esys::Plan::of(&m, &settings, &opts).unwrap();
    let driver = esys::driver_settings(&m, &carry, &settings, &plan, 1);
    let dir = tempfile::tempdir().unwrap();
    esys::export_from(&m, &carry, &driver, Some(&w.displacement_m), dir.path()).unwrap();
    let written: esys::DriverSettings =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("settings.json")).unwrap())
            .unwrap();
    assert!(written.warm_start);
    // The walls where the cold run has them: on the undeformed supports and load balls.
    assert_eq!(written.walls, driver.walls);
    let start = read_rows(&dir.path().join("start.csv"));
    for (k, row) in start.iter().enumerate() {
        assert_eq!(row[1..4], w.displacement_m[k]);
    }
}

// ---- native-explicit from native-newton's answer ------------------------------------------------

#[test]
fn native_explicit_from_newtons_answer_ends_at_its_cold_answer_in_fewer_steps() {
    let m = central(16, 2, 3);
    let reference = solve_newton(&m);
    let mut opts = RunOptions::default();
    opts.settings
        .insert("tolerance".to_string(), "1e-9".to_string());
    let e = engine::native::Explicit;
    let cold = engine::run(&e, &m, &opts).unwrap();
    opts.warm_start = Some(WarmStart::of(&reference));
    let hot = engine::run(&e, &m, &opts).unwrap();
    opts.warm_start = Some(WarmStart::of(&reference).scaled(1.01));
    let off = engine::run(&e, &m, &opts).unwrap();
    let size = WarmStart::of(&reference).largest_displacement_m();
    for r in [&cold, &hot, &off] {
        assert!(r.convergence.converged);
        // Each ends at native-newton's answer (a second method) to its tolerance's reach.
        let gap = WarmStart::of(&reference)
            .moved_from_start(&r.displacement_m)
            .unwrap();
        assert!(gap < 1e-6, "{gap} of {size} m");
    }
    let (sc, sh, so) = (
        cold.convergence.steps.unwrap(),
        hot.convergence.steps.unwrap(),
        off.convergence.steps.unwrap(),
    );
    assert!(sh * 10 < sc, "warm {sh} steps, cold {sc}");
    assert!(so < sc, "1 % off {so} steps, cold {sc}");
}

// ---- every outside code, against native-newton's answer -------------------------------------

#[cfg(feature = "crosscheck")]
mod outside {
    use super::*;

    fn scene(name: &str) -> Model {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("compare/scenes")
            .join(name);
        Model::from_scene(&Scene::load(&path).unwrap()).unwrap()
    }

    /// max |a - b| over the balls / max |b|.
    fn gap(a: &RunResult, b: &RunResult) -> f64 {
        WarmStart::of(a)
            .moved_from_start(&b.displacement_m)
            .unwrap()
    }

    /// `engine` on `model` cold, from native-newton's answer, and from that answer x 1.01: each
    /// converged; the warm runs at the cold run's state to the code's own convergence (the cold
    /// run's distance from native-newton, an independent solve of the same law); the warm run
    /// in under `steps_share` of the cold run's steps; its start residual small (native-newton's
    /// answer is nearly in equilibrium for the code), the wrong start's near 1e-2 (the law is
    /// nearly linear at this load: 1.01 u leaves 0.01 of the load unbalanced).
    fn warm_and_cold(engine_name: &str, model: &Model, steps_share: f64) {
        let reference = solve_newton(model);
        let e = engine::by_name(engine_name).unwrap();
        let run = |w: Option<WarmStart>| {
            let opts = RunOptions {
                warm_start: w,
                time_limit_s: 600.0,
                ..Default::default()
            };
            let r = engine::run(e.as_ref(), model, &opts).unwrap();
            assert!(
                r.convergence.converged,
                "{engine_name}: {:?}",
                r.convergence
            );
            r
        };
        let cold = run(None);
        let hot = run(Some(WarmStart::of(&reference)));
        let off = run(Some(WarmStart::of(&reference).scaled(1.01)));
        let steps = |r: &RunResult| r.convergence.steps.unwrap();
        let reach = gap(&cold, &reference);
        let o = |r: &RunResult| r.outside.clone().unwrap();
        eprintln!(
            "{engine_name}: cold {} steps, warm {} (start residual {:?}, moved {:?}), 1 % off {} \
             (start residual {:?}); cold-newton {reach:.3e}, warm-cold {:.3e}, off-cold {:.3e}",
            steps(&cold),
            steps(&hot),
            o(&hot).start_residual,
            o(&hot).moved_from_start,
            steps(&off),
            o(&off).start_residual,
            gap(&hot, &cold),
            gap(&off, &cold),
        );
        assert!(o(&cold).start_residual.is_none() && o(&cold).moved_from_start.is_none());
        for (what, r) in [("warm", &hot), ("1 % off", &off)] {
            let g = gap(r, &cold);
            assert!(
                g <= 2.0 * reach + 1e-9,
                "{engine_name} {what}: {g:e} from the cold run, which is {reach:e} from native-newton"
            );
        }
        assert!(
            (steps(&hot) as f64) < steps_share * steps(&cold) as f64,
            "{engine_name}: warm {} steps, cold {}",
            steps(&hot),
            steps(&cold)
        );
        let start = o(&hot)
            .start_residual
            .expect("the warm run's start residual");
        assert!(start < 1e-6, "{engine_name}: start residual {start:e}");
        let wrong = o(&off).start_residual.expect("the wrong start's residual");
        assert!(
            (3e-3..3e-2).contains(&wrong),
            "{engine_name}: 1 % off, start residual {wrong:e}"
        );
        // It moved about 1/101 of the answer back.
        let moved = o(&off).moved_from_start.unwrap();
        assert!(
            (0.5e-2..2e-2).contains(&moved),
            "{engine_name}: moved {moved:e}"
        );
    }

    #[test]
    fn liggghts_from_newtons_answer_ends_where_it_ends_from_rest() {
        warm_and_cold("liggghts", &scene("small_central.toml"), 0.3);
    }

    #[test]
    fn lammps_from_newtons_answer_ends_where_it_ends_from_rest() {
        warm_and_cold("lammps", &scene("small_central.toml"), 0.3);
    }

    #[test]
    fn yade_from_newtons_answer_ends_where_it_ends_from_rest() {
        warm_and_cold("yade", &scene("small_central_20x3x3.toml"), 0.3);
    }

    #[test]
    fn esys_from_newtons_answer_ends_where_it_ends_from_rest() {
        warm_and_cold("esys", &scene("small_central_20x3x3.toml"), 0.7);
    }
}

/// An axial pull has no midspan deflection to watch (it is round-off there): the decks' stop
/// rule watches the loaded column's mean u_x instead, added back from a warm start by hand, and
/// its group is the loaded balls; three-point bending keeps the midspan -u_z.
#[test]
fn the_decks_watch_the_loaded_column_along_the_pull() {
    let m = Model::from_scene(
        &Scene::from_toml(
            "[lattice]\nnx = 9\nny = 2\nnz = 3\nspacing_m = 0.001\n[material]\n\
             youngs_modulus_pa = 1e8\n[bond]\nmodel = \"central\"\n[load]\n\
             case = \"axial-pull\"\ntotal_force_n = 0.01\n",
            "pull",
        )
        .unwrap(),
    )
    .unwrap();
    let w = labelled(&m);
    // The loaded balls are the last column's, pulled along +x: mean u_x = p x 1e-9 over them.
    let loaded: Vec<usize> = m.loads.iter().map(|(p, _)| *p).collect();
    assert!(loaded
        .iter()
        .all(|&p| m.particles[p].grid[0] == m.lattice.nx - 1));
    let by_hand = loaded.iter().map(|&p| p as f64 * 1e-9).sum::<f64>() / loaded.len() as f64;
    assert!((w.watched_m(&m) - by_hand).abs() <= 1e-15 * by_hand);
    let opts = RunOptions::default();
    let mut plan = Plan::of(&m, &Settings::for_engine("lammps", &opts).unwrap()).unwrap();
    plan.start_deflection_m = by_hand;
    let deck = liggghts::deck(&m, &plan, &Types::of(&m)).unwrap();
    assert!(
        deck.contains("reduce ave c_bbr_displacement[1]\n"),
        "{deck}"
    );
    let line = deck
        .lines()
        .find(|l| l.starts_with("variable        deflection equal"))
        .unwrap();
    let offset: f64 = line
        .split("equal c_bbr_uz+(")
        .nth(1)
        .unwrap()
        .trim_end_matches(')')
        .parse()
        .unwrap();
    assert_eq!(offset, by_hand, "{line}");
    let groups = family::groups_file(&Types::of(&m), false);
    let types = Types::of(&m);
    let watched: Vec<usize> = (0..m.particles.len())
        .filter(|&p| types.atom_kinds[types.atom_type[p]].deflection)
        .collect();
    let mut want = loaded.clone();
    want.sort();
    assert_eq!(watched, want, "{groups}");
    // Three-point bending: the midspan deflection, as before.
    let m = central(7, 2, 3);
    let plan = Plan::of(&m, &Settings::for_engine("lammps", &opts).unwrap()).unwrap();
    let deck = liggghts::deck(&m, &plan, &Types::of(&m)).unwrap();
    assert!(
        deck.contains("reduce ave c_bbr_displacement[3]\n") && deck.contains("equal -c_bbr_uz+(")
    );
}
