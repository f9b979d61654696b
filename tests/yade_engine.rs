//! The YADE engine without YADE: the exporter, the parser on the fixture files of
//! tests/fixtures/yade/, and each error path (fake YADE packages stand in for the failures;
//! they need only python3).

use bbr_dem::engine::yade::{self, Settings, Yade};
use bbr_dem::engine::{Engine, RunOptions};
use bbr_dem::model::law::BondForce;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::testkit::Beam;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/yade")
}

fn three_balls() -> Model {
    let s = Scene::load(&fixtures().join("three_balls/scene.toml")).unwrap();
    Model::from_scene(&s).unwrap()
}

fn beam(model: &str, nx: usize, ny: usize, nz: usize) -> Model {
    Beam::paper(model, nx, ny, nz).model()
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

fn num(s: &str) -> f64 {
    s.parse().unwrap()
}

// ---- exporter ------------------------------------------------------------------------------

#[test]
fn exporter_writes_every_ball_bond_and_load_exactly() {
    for kind in ["parallel-bond", "central"] {
        let m = beam(kind, 5, 2, 3);
        let dir = tempfile::tempdir().unwrap();
        let settings = Settings::default();
        yade::export(
            &m,
            &settings,
            &yade::Step::physical(&m, 1.5e-7),
            0.0,
            dir.path(),
        )
        .unwrap();

        let (h, balls) = read_csv(&dir.path().join("balls.csv"));
        assert_eq!(h[0], "id");
        assert_eq!(balls.len(), m.particles.len());
        for (k, (row, p)) in balls.iter().zip(&m.particles).enumerate() {
            assert_eq!(num(&row[0]), k as f64);
            // Bit-exact round trip of every number.
            assert_eq!(num(&row[1]), p.position_m[0]);
            assert_eq!(num(&row[2]), p.position_m[1]);
            assert_eq!(num(&row[3]), p.position_m[2]);
            assert_eq!(num(&row[4]), p.radius_m);
            assert_eq!(num(&row[5]), p.mass_kg);
            assert_eq!(num(&row[6]), p.inertia_kg_m2);
        }
        // The supports of model.rs, by lattice index: (0,0,0) holds x y z, (nx-1,0,0) holds
        // y z, the other bottom balls of the end columns hold z; the central model holds every
        // rotation.
        let rot = if kind == "central" { "XYZ" } else { "" };
        let blocked = |ix: usize, iy: usize, iz: usize| -> String {
            let id = (ix * 2 + iy) * 3 + iz;
            balls[id][7].clone()
        };
        assert_eq!(blocked(0, 0, 0), format!("xyz{rot}"));
        assert_eq!(blocked(4, 0, 0), format!("yz{rot}"));
        assert_eq!(blocked(0, 1, 0), format!("z{rot}"));
        assert_eq!(blocked(4, 1, 0), format!("z{rot}"));
        assert_eq!(blocked(2, 1, 2), rot.to_string());
        assert_eq!(blocked(0, 0, 1), rot.to_string());

        let (_, bonds) = read_csv(&dir.path().join("bonds.csv"));
        assert_eq!(bonds.len(), m.bonds.len());
        for (k, (row, b)) in bonds.iter().zip(&m.bonds).enumerate() {
            assert_eq!(num(&row[0]), k as f64);
            assert_eq!((num(&row[1]) as usize, num(&row[2]) as usize), (b.i, b.j));
            assert_eq!(num(&row[3]), b.stiffness.kn_n_per_m);
            if kind == "central" {
                for v in &row[4..7] {
                    assert_eq!(num(v), 0.0, "central bonds are normal springs only");
                }
            } else {
                assert_eq!(num(&row[4]), b.stiffness.ks_n_per_m);
                assert_eq!(num(&row[5]), b.stiffness.kb_nm_per_rad);
                assert_eq!(num(&row[6]), b.stiffness.kt_nm_per_rad);
            }
        }
        if kind == "central" {
            // Axis and face-diagonal pairs, all of them.
            assert!(m.bonds.iter().any(|b| b.rest_length_m > 0.0006));
        }

        let (_, loads) = read_csv(&dir.path().join("loads.csv"));
        assert_eq!(loads.len(), m.loads.len());
        let total: f64 = loads.iter().map(|r| num(&r[3])).sum();
        assert!((total + 0.98).abs() < 1e-15);
        for (row, (id, f)) in loads.iter().zip(&m.loads) {
            assert_eq!(num(&row[0]) as usize, *id);
            assert_eq!([num(&row[1]), num(&row[2]), num(&row[3])], *f);
        }

        let s: yade::DriverSettings = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("settings.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(s.model, kind);
        assert_eq!((s.particles, s.bonds), (m.particles.len(), m.bonds.len()));
        assert_eq!(s.dt_s, 1.5e-7);
        assert_eq!(s.damping, settings.damping);
        assert_eq!(s.deflection_ids, m.groups.deflection);
        assert!(dir.path().join(yade::DRIVER_FILE).is_file());
    }
}

// ---- parser ----------------------------------------------------------------------------------

/// A copy of the good fixture run directory with `broken` laid over `name`.
fn fixture_run(overlay: Option<(&str, &str)>) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for f in ["status.json", "displacements.csv", "bond_forces.csv"] {
        std::fs::copy(fixtures().join("three_balls").join(f), dir.path().join(f)).unwrap();
    }
    if let Some((broken, name)) = overlay {
        std::fs::copy(fixtures().join(broken), dir.path().join(name)).unwrap();
    }
    dir
}

#[test]
fn parser_converts_yade_signs_to_the_bond_law_convention() {
    let m = three_balls();
    let dir = fixture_run(None);
    let out = yade::read_output(&m, dir.path()).unwrap();
    // Expected values derived by hand in tests/fixtures/yade/README.md.
    assert_eq!(
        out.bond_forces[0],
        BondForce {
            force_on_i_n: [2.0, 0.25, 0.0],
            moment_on_i_nm: [-0.125, -0.5, 0.0],
        }
    );
    assert_eq!(
        out.bond_forces[1],
        BondForce {
            force_on_i_n: [3.0, 0.0, 0.5],
            moment_on_i_nm: [-0.0625, 0.0, 0.75],
        }
    );
    // Tension of both bonds, read with the bond law's own normal.
    assert_eq!(out.bond_forces[0].normal_n(m.bond_normal(&m.bonds[0])), 2.0);
    assert_eq!(out.bond_forces[1].normal_n(m.bond_normal(&m.bonds[1])), 3.0);
    assert_eq!(out.displacement_m[1], [1.25e-7, -3e-9, -2e-6]);
    assert_eq!(out.rotation_rad[2], [0.0, 0.001, 0.0]);
    assert_eq!(out.status.steps, 1200);
    assert_eq!(out.status.residual, Some(5e-9));
    assert_eq!(out.status.history.len(), 2);
}

fn parse_error(overlay: (&str, &str)) -> String {
    let dir = fixture_run(Some(overlay));
    yade::read_output(&three_balls(), dir.path())
        .unwrap_err()
        .to_string()
}

#[test]
fn parser_refuses_a_truncated_bond_file() {
    let e = parse_error(("bond_forces_truncated.csv", "bond_forces.csv"));
    assert!(e.contains("truncated"), "{e}");
    assert!(e.contains("bond_forces.csv"), "{e}");
}

#[test]
fn parser_refuses_non_finite_values_naming_the_particle() {
    let e = parse_error(("displacements_nan.csv", "displacements.csv"));
    assert!(e.contains("non-finite"), "{e}");
    assert!(e.contains("particle 1"), "{e}");
}

#[test]
fn parser_refuses_a_wrong_interaction_count() {
    let e = parse_error(("status_interaction_count.json", "status.json"));
    assert!(e.contains("interaction count"), "{e}");
    assert!(e.contains("1 at the end"), "{e}");
}

#[test]
fn parser_refuses_a_truncated_status_file() {
    let e = parse_error(("status_truncated.json", "status.json"));
    assert!(e.contains("truncated"), "{e}");
}

#[test]
fn parser_reports_missing_output() {
    let dir = fixture_run(None);
    std::fs::remove_file(dir.path().join("status.json")).unwrap();
    let e = yade::read_output(&three_balls(), dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing output"), "{e}");
    let dir = fixture_run(None);
    std::fs::remove_file(dir.path().join("displacements.csv")).unwrap();
    let e = yade::read_output(&three_balls(), dir.path())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("missing output") && e.contains("displacements.csv"),
        "{e}"
    );
}

#[test]
fn parser_refuses_output_of_another_model() {
    let dir = fixture_run(None);
    let e = yade::read_output(&beam("parallel-bond", 4, 1, 1), dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 particles"), "{e}");
}

// ---- error paths of a run (python3 and fake YADE packages, no YADE) --------------------------

fn scene_file(dir: &Path) -> PathBuf {
    let p = dir.join("scene.toml");
    std::fs::copy(fixtures().join("three_balls/scene.toml"), &p).unwrap();
    p
}

/// Runs `bbr-dem run` on the three-ball scene with the given environment; returns (status, stderr).
fn cli_run(env: &[(&str, &Path)], extra: &[&str]) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_file(dir.path());
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bbr-dem"));
    cmd.arg("run")
        .arg(&scene)
        .args(["--engine", "yade", "--no-fields", "--out"])
        .arg(dir.path().join("out"))
        // The three-ball fixture is one ball wide: no first mode to time the default ramp by.
        .args(["--set", "ramp_periods=0"])
        .args(extra);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The run directory an error message names, removed after the checks.
fn kept_dir(stderr: &str) -> PathBuf {
    let start = stderr
        .find("run directory kept: ")
        .unwrap_or_else(|| panic!("no kept run directory in: {stderr}"))
        + "run directory kept: ".len();
    let end = stderr[start..].find(')').unwrap() + start;
    PathBuf::from(&stderr[start..end])
}

fn fake_lib(name: &str) -> PathBuf {
    fixtures().join("fake_lib").join(name)
}

#[test]
fn missing_yade_says_how_to_install_it() {
    let nowhere = Path::new("/nonexistent/yade-double/py");
    let (code, err) = cli_run(&[(yade::LIB_ENV, nowhere)], &[]);
    assert_eq!(code, 2);
    assert!(err.contains("YADE is not installed"), "{err}");
    assert!(err.contains("apt-get install yade"), "{err}");
    assert!(err.contains("/nonexistent/yade-double/py"), "{err}");

    let (code, err) = cli_run(
        &[(yade::PYTHON_ENV, Path::new("/nonexistent/python3"))],
        &[],
    );
    assert_eq!(code, 2);
    assert!(err.contains("apt-get install yade"), "{err}");
    assert!(err.contains("/nonexistent/python3"), "{err}");
}

#[test]
fn unimportable_yade_says_how_to_install_it() {
    let (code, err) = cli_run(&[(yade::LIB_ENV, &fake_lib("import_error"))], &[]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot import"), "{err}");
    assert!(err.contains("apt-get install yade"), "{err}");
    let dir = kept_dir(&err);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn python_exception_shows_the_traceback_and_keeps_the_run_directory() {
    let (code, err) = cli_run(&[(yade::LIB_ENV, &fake_lib("raises"))], &[]);
    assert_eq!(code, 2);
    assert!(err.contains("Python exception"), "{err}");
    assert!(err.contains("RuntimeError: fake YADE: boom"), "{err}");
    let dir = kept_dir(&err);
    for f in [
        "balls.csv",
        "bonds.csv",
        "loads.csv",
        "settings.json",
        "stderr.log",
    ] {
        assert!(dir.join(f).is_file(), "{f} kept in {}", dir.display());
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn time_limit_stops_the_run() {
    let start = std::time::Instant::now();
    let (code, err) = cli_run(
        &[(yade::LIB_ENV, &fake_lib("sleeps"))],
        &["--time-limit", "1"],
    );
    assert_eq!(code, 2);
    assert!(err.contains("time limit of 1 s"), "{err}");
    // The fake sleeps 60 s: only the limit can have ended it this early.
    assert!(start.elapsed().as_secs_f64() < 30.0);
    std::fs::remove_dir_all(kept_dir(&err)).unwrap();
}

#[test]
fn a_driver_that_writes_nothing_is_missing_output() {
    let (code, err) = cli_run(&[(yade::LIB_ENV, &fake_lib("exits_silently"))], &[]);
    assert_eq!(code, 2);
    assert!(err.contains("missing output"), "{err}");
    std::fs::remove_dir_all(kept_dir(&err)).unwrap();
}

#[test]
fn settings_are_validated_before_anything_runs() {
    let m = three_balls();
    let engine = Yade::from_env();
    let run = |k: &str, v: &str| {
        let mut opts = RunOptions::default();
        opts.settings.insert(k.into(), v.into());
        engine.run(&m, &opts).unwrap_err()
    };
    let e = run("tolerence", "1e-8");
    assert_eq!(e.field(), Some("tolerence"));
    assert!(e.to_string().contains("accepted: "), "{e}");
    assert!(e.to_string().contains(" tolerance,"), "{e}");
    for (k, v) in [
        ("scheme", "fire"),
        ("mass_scaling", "maybe"),
        ("tolerance", "0"),
        ("damping", "1.5"),
        ("dt_safety", "-1"),
        ("max_steps", "2.5"),
        ("check_interval", "0"),
        ("threads", "x"),
    ] {
        let e = run(k, v);
        assert_eq!(e.field(), Some(k), "{e}");
        assert!(e.to_string().contains("accepted"), "{e}");
    }
}

#[test]
fn a_finished_run_names_the_code_that_produced_it() {
    // A fake interpreter that "runs" the driver by copying the hand-written three-ball run.
    let engine = Yade {
        python: fixtures().join("fake_python_ok"),
        lib_dir: fake_lib("sleeps"),
    };
    // One ball wide: no first mode to time the parallel bond's default load ramp by.
    let mut opts = RunOptions::default();
    opts.settings.insert("ramp_periods".into(), "0".into());
    let r = engine.run(&three_balls(), &opts).unwrap();
    assert!(r.convergence.converged);
    assert_eq!(r.convergence.steps, Some(1200));
    let p = r.provenance.as_ref().unwrap();
    // status.json's yade_version; the interpreter that ran; no Debian package holds the fakes.
    assert_eq!(p.code, "YADE");
    assert_eq!(p.version, "2023.02a");
    assert_eq!(Path::new(&p.executable), fixtures().join("fake_python_ok"));
    assert_eq!(
        (p.threads, p.mpi_ranks, p.package_version.as_deref()),
        (1, 1, None)
    );
    // YADE's own time per interaction update: relax_time_s 0.5 s over 1200 steps x 2 bonds.
    let o = r.outside.as_ref().unwrap();
    let ns = o.ns_per_bond_step.unwrap();
    assert!((ns / (0.5e9 / 2400.0) - 1.0).abs() < 1e-12, "{ns}");
    assert_eq!(o.stop, bbr_dem::result::Stop::Converged);
    assert!(r.run_dir().is_none());
}
