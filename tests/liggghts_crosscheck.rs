//! LIGGGHTS-PUBLIC 3.8.0 against the exact small-strain solve, on small central-force beams.
//! Needs `liggghts` and `mpirun` (apt-get install liggghts): run with
//! `cargo test --features crosscheck --test liggghts_crosscheck`.
#![cfg(feature = "crosscheck")]

use bbr_dem::engine::liggghts::Liggghts;
use bbr_dem::engine::{self, Engine, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::Model;
use bbr_dem::result::RunResult;
use bbr_dem::solver::implicit;
use bbr_dem::testkit::Beam;

/// Load factor of the comparisons: LIGGGHTS is geometrically exact, and on these stubby beams
/// its deflection grows by about 1.6 % of the load scale over the linear answer (1.6e-7 here),
/// well inside the 1e-5 tolerance, while the residual stays above the double-precision floor
/// of absolute coordinates (~1e-6 relative at this load).
const LOAD_SCALE: f64 = 1e-5;
const TOLERANCE: f64 = 1e-5;

fn beam(nx: usize, ny: usize, nz: usize, diagonal_ratio: f64) -> Model {
    Beam::paper("central", nx, ny, nz)
        .name(&format!("b{nx}x{ny}x{nz}"))
        .density_kg_m3(1030.0)
        .bond_toml(&format!(
            "model = \"central\"\ndiagonal_ratio = {diagonal_ratio}"
        ))
        .file("crosscheck")
        .model()
        .with_load_scale(LOAD_SCALE)
}

/// An even-nx beam with isotropic springs and an odd-nx one with softer diagonals.
fn beams() -> Vec<Model> {
    vec![beam(20, 3, 4, 1.0), beam(21, 2, 5, 0.5)]
}

fn run(model: &Model, settings: &[(&str, &str)], ranks: usize) -> RunResult {
    let opts = RunOptions {
        mpi_ranks: ranks,
        time_limit_s: 120.0,
        settings: settings
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        ..Default::default()
    };
    engine::run(&Liggghts::default(), model, &opts).unwrap()
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn against_exact(method: &str) {
    for model in beams() {
        let exact = implicit::solve(&model).unwrap();
        let r = run(&model, &[("method", method)], 1);
        assert!(r.convergence.converged);
        let (me, mx) = (Measures::of(&model, &r), Measures::of(&model, &exact));
        let dd = relative(me.deflection_m, mx.deflection_m);
        let outside = r.outside.as_ref().unwrap();
        let ds = relative(me.sigma11_bottom_pa, mx.sigma11_bottom_pa);
        eprintln!(
            "{} {method}: {} steps, residual {:.2e}, last change {:.2e}, {:.1} ns/bond/step, \
             LIGGGHTS {:.2} s: deflection {dd:.2e}, sigma11 bottom {ds:.2e} relative to the exact solve",
            model.name,
            r.convergence.steps.unwrap(),
            r.convergence.residual.unwrap(),
            outside.last_relative_change.unwrap(),
            outside.ns_per_bond_step.unwrap(),
            outside.process_wall_s,
        );
        assert!(dd < TOLERANCE, "{}: deflection off by {dd:e}", model.name);
        assert!(
            ds < TOLERANCE,
            "{}: sigma11 bottom off by {ds:e}",
            model.name
        );
        assert!(r.convergence.residual.unwrap() < 1e-5);
    }
}

#[test]
fn damped_relaxation_converges_to_the_exact_solve() {
    against_exact("relax");
}

#[test]
fn conjugate_gradients_converge_to_the_exact_solve() {
    against_exact("minimize");
}

#[test]
fn two_mpi_ranks_give_the_one_process_answer() {
    let model = beam(20, 3, 4, 1.0);
    for method in ["relax", "minimize"] {
        let one = run(&model, &[("method", method)], 1);
        let two = run(&model, &[("method", method)], 2);
        assert_eq!(two.provenance.as_ref().unwrap().mpi_ranks, 2);
        let umax = one
            .displacement_m
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let du = one
            .displacement_m
            .iter()
            .flatten()
            .zip(two.displacement_m.iter().flatten())
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let (m1, m2) = (Measures::of(&model, &one), Measures::of(&model, &two));
        eprintln!(
            "{method}: 2 ranks vs 1: displacement {:.1e}, deflection {:.1e}, sigma11 {:.1e}",
            du / umax,
            relative(m2.deflection_m, m1.deflection_m),
            relative(m2.sigma11_bottom_pa, m1.sigma11_bottom_pa)
        );
        assert!(du <= 1e-9 * umax);
        assert!(relative(m2.deflection_m, m1.deflection_m) <= 1e-9);
        assert!(relative(m2.sigma11_bottom_pa, m1.sigma11_bottom_pa) <= 1e-9);
    }
}

#[test]
fn time_limit_stops_liggghts_under_mpirun() {
    let model = beam(20, 3, 4, 1.0);
    let opts = RunOptions {
        mpi_ranks: 2,
        time_limit_s: 0.05,
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let e = Liggghts::default().run(&model, &opts).unwrap_err();
    assert!(start.elapsed().as_secs_f64() < 10.0);
    match e {
        bbr_dem::Error::Engine {
            message,
            run_dir: Some(dir),
            ..
        } => {
            assert!(message.contains("time limit of 0.05 s"), "{message}");
            std::fs::remove_dir_all(dir).unwrap();
        }
        other => panic!("{other}"),
    }
}

#[test]
fn cli_run_with_liggghts_writes_the_result_files() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("beam.toml");
    std::fs::write(
        &scene,
        "[lattice]\nnx = 12\nny = 2\nnz = 3\nspacing_m = 0.0005\n[material]\nyoungs_modulus_pa = 192.8e6\n\
         [bond]\nmodel = \"central\"\n[load]\ntotal_force_n = 0.98\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .args([
            "run",
            scene.to_str().unwrap(),
            "--engine",
            "liggghts",
            "--load-scale",
            "1e-5",
        ])
        .args(["--set", "method=minimize", "--out", out.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(status.success());
    for f in ["result.json", "particles.csv", "bonds.csv", "beam.vtk"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(json["engine"], "liggghts");
    assert_eq!(json["kinematics"], "geometrically-exact");
    assert_eq!(json["convergence"]["converged"], true);
    assert!(json["deflection_m"].as_f64().unwrap() > 0.0);
}
