//! The LAMMPS engine on real LAMMPS (Debian's `lammps`, `lmp`): both static methods against the
//! geometrically exact static solve (native-newton, a second method) at full load, two MPI ranks
//! against one, and the time limit under mpirun. Needs `lmp` and `mpirun`
//! (apt-get install lammps): `cargo test --features crosscheck --test lammps_crosscheck`.
#![cfg(feature = "crosscheck")]

use bbr_dem::engine::lammps::Lammps;
use bbr_dem::engine::{self, Engine, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::result::RunResult;
use std::path::Path;

/// The quick suite's central beam, 40 x 5 x 4 balls at its full 0.1 N.
fn small_central() -> Model {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/small_central.toml");
    Model::from_scene(&Scene::load(&scene).unwrap()).unwrap()
}

fn lammps(model: &Model, method: &str, ranks: usize) -> RunResult {
    let opts = RunOptions {
        mpi_ranks: ranks,
        time_limit_s: 600.0,
        settings: [("method".to_string(), method.to_string())]
            .into_iter()
            .collect(),
        ..Default::default()
    };
    let r = engine::run(&Lammps::default(), model, &opts).unwrap();
    assert!(r.convergence.converged, "{method}: {:?}", r.convergence);
    r
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn both_methods_meet_the_static_solve_to_1e_6() {
    let m = small_central();
    let newton = engine::by_name("native-newton").unwrap();
    let exact = engine::run(newton.as_ref(), &m, &RunOptions::default()).unwrap();
    let e = Measures::of(&m, &exact);
    for method in ["relax", "minimize"] {
        let r = lammps(&m, method, 1);
        let l = Measures::of(&m, &r);
        let d = [
            rel(l.deflection_m, e.deflection_m),
            rel(l.sigma11_bottom_pa, e.sigma11_bottom_pa),
            rel(l.sigma11_top_pa, e.sigma11_top_pa),
        ];
        eprintln!(
            "{method}: deflection {:.2e}, sigma11 bottom {:.2e}, top {:.2e}; {} steps, {:.2} s",
            d[0],
            d[1],
            d[2],
            r.convergence.steps.unwrap(),
            r.outside.as_ref().unwrap().process_wall_s
        );
        assert!(d.iter().all(|&v| v <= 1e-6), "{method}: {d:?}");
    }
}

#[test]
fn two_mpi_ranks_give_the_one_rank_answer_to_1e_9() {
    let m = small_central();
    for method in ["relax", "minimize"] {
        let (one, two) = (lammps(&m, method, 1), lammps(&m, method, 2));
        assert_eq!(two.provenance.as_ref().unwrap().mpi_ranks, 2);
        let umax = one
            .displacement_m
            .iter()
            .flatten()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        let du = one
            .displacement_m
            .iter()
            .flatten()
            .zip(two.displacement_m.iter().flatten())
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        let (m1, m2) = (Measures::of(&m, &one), Measures::of(&m, &two));
        eprintln!(
            "{method}: 2 ranks vs 1: displacement {:.1e}, deflection {:.1e}",
            du / umax,
            rel(m2.deflection_m, m1.deflection_m)
        );
        assert!(du <= 1e-9 * umax, "{method}: {}", du / umax);
        assert!(rel(m2.sigma11_bottom_pa, m1.sigma11_bottom_pa) <= 1e-9);
    }
}

#[test]
fn the_time_limit_stops_lammps_under_mpirun() {
    let opts = RunOptions {
        mpi_ranks: 2,
        time_limit_s: 0.05,
        full_model: true,
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let e = Lammps::default().run(&small_central(), &opts).unwrap_err();
    assert!(start.elapsed().as_secs_f64() < 10.0);
    let bbr_dem::Error::Engine {
        message,
        run_dir: Some(dir),
        ..
    } = e
    else {
        panic!("expected an engine error keeping its run directory, got {e}");
    };
    assert!(message.contains("time limit of 0.05 s"), "{message}");
    std::fs::remove_dir_all(dir).unwrap();
}
