//! The ESyS engine without ESyS: what it carries of a model (tags, groups, walls, derived by
//! hand for the three-ball scene), the parser on hand-written output, the removal of the soft
//! supports' rigid motion, and each error path through fake `mpirun` / `esysparticle` scripts
//! (tests/fixtures/esys/), one per failure mode.

use bbr_dem::engine::esys::{self, Esys};
use bbr_dem::engine::{self as engines, Engine, RunOptions};
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::testkit::Beam;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn three_balls() -> Model {
    let s = Scene::load(&fixtures().join("yade/three_balls/scene.toml")).unwrap();
    Model::from_scene(&s).unwrap()
}

// ---- what ESyS carries -----------------------------------------------------------------------

#[test]
fn three_balls_are_tagged_walled_and_grouped_as_derived_by_hand() {
    let m = three_balls();
    let c = esys::carry(&m).unwrap();
    // Ball 0: left support (z) and the pins in x and y; ball 1: the load; ball 2: right support
    // (z) and the pin in y (the lattice's layout: supports at both ends, pins (0,x) (0,y) (2,y)).
    assert_eq!(c.tags, vec![1 | 2 | 4, 8, 1 | 4]);
    assert_eq!(c.load_ids, vec![1]);
    assert_eq!(c.load_per_ball_n, 1.0);
    // Both bonds alike: one group; ESyS's bendingK is twice KB (its law applies half of it).
    assert_eq!(c.groups.len(), 1);
    let st = &m.bonds[0].stiffness;
    let g = c.groups[0];
    assert_eq!(g.normal_k, st.kn_n_per_m);
    assert_eq!(g.shear_k, st.ks_n_per_m);
    assert_eq!(g.torsion_k, st.kt_nm_per_rad);
    assert_eq!(g.bending_k, 2.0 * st.kb_nm_per_rad);
    assert_eq!(c.bond_group, vec![0, 0]);
    assert!(!c.rotations_by_symmetry);

    let settings = esys::Settings::default();
    let plan = esys::Plan::of(&m, &settings, &RunOptions::default()).unwrap();
    let d = esys::driver_settings(&m, &c, &settings, &plan, 2);
    let names: Vec<&str> = d.walls.iter().map(|w| w.name.as_str()).collect();
    assert_eq!(names, ["pin_x", "pin_y", "support_z", "load"]);
    let load = d.walls.last().unwrap();
    // 1 N on one ball from a spring 1000 m long: 1e-3 N/m.
    assert_eq!(load.stiffness_n_per_m, 1.0 / 1000.0);
    assert_eq!(load.normal, [0.0, 0.0, 1.0]);
    // Support and pin springs: 10 x kn by default where each support is one ball (here).
    assert_eq!(settings.wall_stiffness_factor, None);
    assert_eq!(plan.wall_stiffness_factor, 10.0);
    assert_eq!(d.walls[0].stiffness_n_per_m, 10.0 * st.kn_n_per_m);
    // Critical damping of the first mode: c = 2 omega_1, the decay rate omega_1.
    assert!(
        (plan.viscosity_per_s - 2.0 * plan.decay_rate_per_s).abs() <= 1e-12 * plan.viscosity_per_s
    );
    // The time step leaves each wall spring inside the stability bound, on the mass ESyS gives
    // its ball (a walled ball may be made heavier, never lighter): 2 / omega_max >= dt.
    for (p, &tag) in c.tags.iter().enumerate() {
        let mass = plan.ball_mass_kg[p];
        assert!(mass >= m.particles[p].mass_kg);
        if tag & 7 != 0 {
            assert!(plan.dt_s <= 0.9 * 2.0 / (10.0 * st.kn_n_per_m / mass).sqrt());
        }
    }
    assert_eq!(d.ball_mass_kg, plan.ball_mass_kg);
    assert_eq!(d.workers, 2);
}

#[test]
fn damping_is_critical_on_the_first_mode_found_by_inverse_iteration() {
    // The R = 1 mm paper row (51 x 6 x 3): Timoshenko with the section's EI_d, GA_d and the balls'
    // masses gives 1,137.8 rad/s (solver::modes's test); the Ritz bound is far above it.
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/paper_r1mm.toml");
    let full = Model::from_scene(&Scene::load(&scene).unwrap()).unwrap();
    let row = engines::plane::RowModel::of(&full).unwrap();
    let plan = esys::Plan::of(
        &row.model,
        &esys::Settings::default(),
        &RunOptions::default(),
    )
    .unwrap();
    assert_eq!(plan.first_mode_method, "inverse iteration");
    assert!(
        (plan.first_mode_rad_s / 1137.8 - 1.0).abs() < 3e-3,
        "{plan:?}"
    );
    assert!(
        plan.ritz_first_mode_rad_s > 1.5 * plan.first_mode_rad_s,
        "{plan:?}"
    );
    // Critical: c = 2 omega_1, and the decay rate is omega_1.
    assert!((plan.viscosity_per_s / (2.0 * plan.first_mode_rad_s) - 1.0).abs() < 1e-12);
    assert!((plan.decay_rate_per_s / plan.first_mode_rad_s - 1.0).abs() < 1e-12);
}

#[test]
fn wall_springs_are_stiff_where_a_support_holds_several_balls() {
    // The 3-D 20 x 3 x 3 central beam: three balls per support, whose uneven settlement the
    // rigid-motion correction cannot remove: 100 kn. Its plane-row counterpart has one: 10 kn.
    let full = Beam::paper("central", 20, 3, 3).model();
    let plan = esys::Plan::of(&full, &esys::Settings::default(), &RunOptions::default()).unwrap();
    assert_eq!(plan.wall_stiffness_factor, esys::WALL_FACTOR);
    let kn = full
        .bonds
        .iter()
        .map(|b| b.stiffness.kn_n_per_m)
        .fold(0.0, f64::max);
    assert_eq!(plan.wall_stiffness_n_per_m, 100.0 * kn);
    let row =
        engines::plane::RowModel::of(&Beam::paper("parallel-bond", 20, 3, 3).model()).unwrap();
    let plan = esys::Plan::of(
        &row.model,
        &esys::Settings::default(),
        &RunOptions::default(),
    )
    .unwrap();
    assert_eq!(plan.wall_stiffness_factor, esys::SINGLE_BALL_WALL_FACTOR);
    // A value set is taken as set.
    let mut opts = RunOptions::default();
    opts.settings
        .insert("wall_stiffness_factor".into(), "37".into());
    let s = esys::Settings::from_options(&opts).unwrap();
    let plan = esys::Plan::of(&row.model, &s, &opts).unwrap();
    assert_eq!(
        (
            plan.wall_stiffness_factor,
            plan.wall_stiffness_choice.as_str()
        ),
        (37.0, "set")
    );
}

#[test]
fn a_model_the_exact_solver_cannot_factor_is_planned_on_the_ritz_bound_and_says_so() {
    // Three balls in a chain are free to twist about their axis: no factorization.
    let m = three_balls();
    let plan = esys::Plan::of(&m, &esys::Settings::default(), &RunOptions::default()).unwrap();
    assert!(
        plan.first_mode_method
            .starts_with("Ritz bound (inverse iteration failed: "),
        "{}",
        plan.first_mode_method
    );
    assert_eq!(plan.first_mode_rad_s, plan.ritz_first_mode_rad_s);
}

#[test]
fn the_plane_row_is_carried_with_its_rotations_held_by_symmetry() {
    let full = Beam::paper("parallel-bond", 12, 3, 3).model();
    let row = engines::plane::RowModel::of(&full).unwrap();
    let c = esys::carry(&row.model).unwrap();
    assert!(c.rotations_by_symmetry);
    // uy is held on every ball of the row: each carries the y wall's tag.
    assert!(c.tags.iter().all(|t| t & 4 != 0));
}

#[test]
fn a_model_esys_cannot_carry_is_refused_with_the_reason() {
    // A held rotation on one ball of a 3-D beam.
    let mut m = Beam::paper("parallel-bond", 8, 2, 2).model();
    m.fixed[3][4] = true;
    let why = Esys::default().supports(&m).unwrap_err();
    assert!(why.contains("held rotation") && why.contains("ry"), "{why}");
    // Loads that differ from ball to ball.
    let mut m = Beam::paper("parallel-bond", 8, 2, 2).model();
    m.loads[0].1[2] *= 2.0;
    let why = Esys::default().supports(&m).unwrap_err();
    assert!(why.contains("same force"), "{why}");
    // Balls that do not touch: the rotational bond rests at R1 + R2.
    let mut m = Beam::paper("parallel-bond", 8, 2, 2).model();
    for p in &mut m.particles {
        p.radius_m *= 0.9;
    }
    let why = Esys::default().supports(&m).unwrap_err();
    assert!(why.contains("must touch"), "{why}");
    // Through `engine::run`: refused before any work, as a named engine error.
    let e = engines::run(&Esys::default(), &m, &RunOptions::default()).unwrap_err();
    assert!(e.to_string().contains("cannot run this scene"), "{e}");
    // The central lattice's shorter-than-touching diagonals are fine (initial rest length).
    assert!(Esys::default()
        .supports(&Beam::paper("central", 8, 2, 2).model())
        .is_ok());
}

// ---- the parser --------------------------------------------------------------------------------

fn write_output(dir: &Path, m: &Model, wall_fz: f64, rows: &str) {
    let status = serde_json::json!({
        "format": 1, "outcome": "converged", "converged": true, "steps": 100,
        "residual": 1e-7, "particles": m.particles.len(), "bonds": m.bonds.len(), "workers": 1,
        "dt_s": 1e-7, "load_wall_force_n": [0.0, 0.0, wall_fz], "history": [[100, 1e-6]],
        "setup_time_s": 0.1, "relax_time_s": 0.2, "wall_time_s": 0.4
    });
    std::fs::write(dir.join("status.json"), status.to_string()).unwrap();
    std::fs::write(
        dir.join("displacements.csv"),
        format!("id,ux_m,uy_m,uz_m,rx_rad,ry_rad,rz_rad\n{rows}"),
    )
    .unwrap();
}

const ROWS: &str =
    "0,0.0,0.0,-1e-8,0.0,0.001,0.0\n1,0.0,0.0,-2e-6,0.0,0.0,0.0\n2,0.0,0.0,-1e-8,0.0,-0.001,0.0\n";

#[test]
fn parser_reads_displacements_and_checks_the_load() {
    let m = three_balls();
    let dir = tempfile::tempdir().unwrap();
    write_output(dir.path(), &m, -1.0, ROWS);
    let out = esys::read_output(&m, dir.path()).unwrap();
    assert_eq!(out.displacement_m[1], [0.0, 0.0, -2e-6]);
    assert_eq!(out.rotation_rad[2], [0.0, -0.001, 0.0]);
    assert_eq!(out.load_error, 0.0);
    // A load wall that carried 1e-6 less than the load: refused.
    write_output(dir.path(), &m, -(1.0 - 1e-6), ROWS);
    let e = esys::read_output(&m, dir.path()).unwrap_err().to_string();
    assert!(e.contains("load wall carried"), "{e}");
    // Truncated: a row missing.
    write_output(dir.path(), &m, -1.0, &ROWS[..ROWS.rfind("2,").unwrap()]);
    let e = esys::read_output(&m, dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("truncated output") && e.contains("2 rows, expected 3"),
        "{e}"
    );
    // A ball near half the Verlet distance: named, whatever the load wall says.
    write_output(dir.path(), &m, -1.0, ROWS);
    let path = dir.path().join("status.json");
    let mut st: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    st["outcome"] = "verlet-exceeded".into();
    st["converged"] = false.into();
    st["largest_displacement_m"] = 2.5e-3.into();
    std::fs::write(&path, st.to_string()).unwrap();
    let e = esys::read_output(&m, dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("2.5e-3 m") && e.contains("Verlet distance"),
        "{e}"
    );
    // Stopped before its first window: no distance to rest, and it says so (not "diverged").
    write_output(dir.path(), &m, -1.0, ROWS);
    let mut st: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    st["outcome"] = "not-converged".into();
    st["converged"] = false.into();
    st["residual"] = serde_json::Value::Null;
    std::fs::write(&path, st.to_string()).unwrap();
    let e = esys::read_output(&m, dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("before its distance to rest could be measured")
            && e.contains("max_steps")
            && !e.contains("diverged"),
        "{e}"
    );
    // A non-finite value names the ball.
    write_output(dir.path(), &m, -1.0, &ROWS.replace("-2e-6", "nan"));
    let e = esys::read_output(&m, dir.path()).unwrap_err().to_string();
    assert!(e.contains("non-finite"), "{e}");
}

#[test]
fn the_soft_supports_rigid_motion_is_removed_exactly() {
    let m = Beam::paper("parallel-bond", 10, 2, 3).model();
    // A rigid motion: translation (0, 0, -3e-9) and a rotation phi = 2e-7 about y.
    let phi = 2e-7;
    let mut u: Vec<[f64; 3]> = m
        .particles
        .iter()
        .map(|p| [phi * p.position_m[2], 0.0, -3e-9 - phi * p.position_m[0]])
        .collect();
    let mut r = vec![[0.0, phi, 0.0]; m.particles.len()];
    let (sl, sr) = esys::remove_support_motion(&m, &mut u, Some(&mut r));
    let span = m.beam.span_m;
    assert!((sr - sl + phi * span).abs() < 1e-20, "{sl} {sr}");
    // What is left is the rigid motion about the left support row: at most round-off.
    let left_z = m.particles[m.groups.supports[0]].position_m[2];
    for (p, v) in u.iter().enumerate() {
        let ux_expected = phi * left_z; // a translation along x of the rotation about the left row
        assert!(
            (v[0] - ux_expected).abs() < 1e-18 && v[2].abs() < 1e-18,
            "{p}: {v:?}"
        );
    }
    assert!(r.iter().all(|x| x[1].abs() < 1e-22));
}

#[test]
fn progress_lines_are_parsed_and_others_ignored() {
    let p = esys::parse_progress(
        "bbr-esys progress step=500 max_steps=9 residual=1.5e-3 deflection_m=2e-6 force_residual=nan",
    )
    .unwrap();
    assert_eq!((p.step, p.residual, p.deflection_m), (500, 1.5e-3, 2e-6));
    assert!(esys::parse_progress("bbr-yade progress step=1 residual=1 deflection_m=1").is_none());
}

// ---- error paths of a run (fake mpirun and esysparticle) ----------------------------------------

/// Runs `bbr-dem run` on the three-ball scene with the fakes in `mode`; returns (status, stderr).
fn cli_run(mode: &str, env: &[(&str, &Path)], extra: &[&str]) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::copy(fixtures().join("yade/three_balls/scene.toml"), &scene).unwrap();
    let fakes = fixtures().join("esys");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bbr-dem"));
    cmd.arg("run")
        .arg(&scene)
        .args(["--engine", "esys", "--no-fields", "--out"])
        .arg(dir.path().join("out"))
        .args(extra)
        .env(esys::EXECUTABLE_ENV, fakes.join("fake_esysparticle"))
        .env(esys::MPIRUN_ENV, fakes.join("fake_mpirun"))
        .env("BBR_FAKE_ESYS_MODE", mode);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The run directory an error message names (removed by the caller after its checks).
fn kept_dir(stderr: &str) -> PathBuf {
    let key = "run directory kept: ";
    let start = stderr
        .find(key)
        .unwrap_or_else(|| panic!("no kept run directory in: {stderr}"))
        + key.len();
    let end = stderr[start..].find(')').unwrap() + start;
    PathBuf::from(&stderr[start..end])
}

#[test]
fn not_installed_says_how_to_install_it() {
    let nowhere = Path::new("/nonexistent/esysparticle");
    let (code, err) = cli_run("silent", &[(esys::EXECUTABLE_ENV, nowhere)], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("ESyS-Particle is not installed"), "{err}");
    assert!(err.contains("apt-get install esys-particle"), "{err}");
    assert!(err.contains("/nonexistent/esysparticle"), "{err}");
    // Its python package missing (the driver's own exit status for a failed import).
    let (code, err) = cli_run("no_esys", &[], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("esys.lsm cannot be imported"), "{err}");
    std::fs::remove_dir_all(kept_dir(&err)).unwrap();
}

#[test]
fn script_exception_shows_the_traceback_and_keeps_the_run_directory() {
    let (code, err) = cli_run("raise", &[], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("Python exception"), "{err}");
    assert!(err.contains("RuntimeError: fake ESyS: boom"), "{err}");
    let dir = kept_dir(&err);
    for f in [
        "balls.csv",
        "bonds.csv",
        "groups.csv",
        "settings.json",
        "stderr.log",
        esys::DRIVER_FILE,
    ] {
        assert!(dir.join(f).is_file(), "{f} kept in {}", dir.display());
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_killed_run_is_named() {
    let (code, err) = cli_run("killed", &[], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("killed or crashed") && err.contains("signal 9"),
        "{err}"
    );
    std::fs::remove_dir_all(kept_dir(&err)).unwrap();
}

#[test]
fn the_time_limit_stops_the_run() {
    let start = std::time::Instant::now();
    let (code, err) = cli_run("sleeps", &[], &["--time-limit", "1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("time limit of 1 s"), "{err}");
    // The fake sleeps 60 s: only the limit can have ended it this early.
    assert!(start.elapsed().as_secs_f64() < 30.0);
    std::fs::remove_dir_all(kept_dir(&err)).unwrap();
}

#[test]
fn truncated_or_missing_output_is_named() {
    let (code, err) = cli_run("truncated", &[], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("truncated or malformed output"), "{err}");
    std::fs::remove_dir_all(kept_dir(&err)).unwrap();
    let (code, err) = cli_run("silent", &[], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing output"), "{err}");
    std::fs::remove_dir_all(kept_dir(&err)).unwrap();
}

#[test]
fn settings_are_validated_before_anything_runs() {
    let (code, err) = cli_run("silent", &[], &["--set", "damping_ratio=50"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("damping_ratio"), "{err}");
    assert!(!err.contains("run directory kept"), "{err}");
}

#[test]
fn a_finished_run_names_the_code_that_produced_it() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::copy(fixtures().join("yade/three_balls/scene.toml"), &scene).unwrap();
    let fakes = fixtures().join("esys");
    let out = Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .arg("run")
        .arg(&scene)
        .args(["--engine", "esys", "--no-fields", "--out"])
        .arg(dir.path().join("out"))
        .env(esys::EXECUTABLE_ENV, fakes.join("fake_esysparticle"))
        .env(esys::MPIRUN_ENV, fakes.join("fake_mpirun"))
        .env("BBR_FAKE_ESYS_MODE", "ok")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/result.json")).unwrap())
            .unwrap();
    assert_eq!(r["convergence"]["steps"], 100);
    let p = &r["provenance"];
    assert_eq!(p["code"], "ESyS-Particle");
    assert_eq!(p["version"], "2.3.5 (fake)");
    assert_eq!(
        p["executable"].as_str().map(PathBuf::from),
        Some(fakes.join("fake_esysparticle"))
    );
    // One worker and its master: two ranks.
    assert_eq!(p["mpi_ranks"], 2);
    // ESyS's own time per bond update: relax_time_s 0.2 s over 100 steps x 2 bonds.
    let ns = r["outside"]["ns_per_bond_step"].as_f64().unwrap();
    assert!((ns / 1e6 - 1.0).abs() < 1e-12, "{ns}");
    assert_eq!(r["outside"]["stop"], "converged");
    // The soft supports' settlement (1e-8 m at both ends) is removed: the midspan deflection
    // is the middle ball's 2e-6 m less that.
    let d = r["deflection_m"].as_f64().unwrap();
    assert!((d - 1.99e-6).abs() < 1e-18, "{d}");
    // No null anywhere (a value the run does not have is left out, never written as null).
    fn nulls(v: &serde_json::Value, at: &str, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Null => out.push(at.to_string()),
            serde_json::Value::Array(a) => a
                .iter()
                .enumerate()
                .for_each(|(k, x)| nulls(x, &format!("{at}[{k}]"), out)),
            serde_json::Value::Object(o) => o
                .iter()
                .for_each(|(k, x)| nulls(x, &format!("{at}.{k}"), out)),
            _ => {}
        }
    }
    let mut found = Vec::new();
    nulls(&r, "", &mut found);
    assert!(found.is_empty(), "nulls in result.json: {found:?}");
}
