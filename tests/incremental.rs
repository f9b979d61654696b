//! native-incremental, the quasi-static path of the incremental parallel bond, against answers
//! it does not compute itself: the first order of its increments (from the levels' own
//! deflections), native-explicit loaded ever more slowly (physical masses, critical damping,
//! residual 1e-11: the quasi-static limit of the law it steps), the exact small-strain solve at
//! vanishing load, and native-newton on the central lattice (a law without state).

use bbr_dem::engine::{self, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::result::RunResult;

fn beam(nx: usize, ny: usize, nz: usize, spacing_m: f64, bond: &str, force_n: f64) -> Model {
    let s = Scene::from_toml(
        &format!(
            "[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = {spacing_m}\n[material]\n\
             youngs_modulus_pa = 250e6\ndensity_kg_m3 = 1030.0\n[bond]\n{bond}\n[load]\n\
             total_force_n = {force_n}\n"
        ),
        "test",
    )
    .unwrap();
    Model::from_scene(&s).unwrap()
}

fn parallel(alpha: f64, shear_ratio: f64) -> String {
    format!("model = \"parallel-bond\"\nalpha = {alpha}\nparallel_shear_ratio = {shear_ratio}")
}

fn run(model: &Model, engine: &str, settings: &[(&str, &str)]) -> RunResult {
    let mut o = RunOptions::default();
    for (k, v) in settings {
        o.settings.insert(k.to_string(), v.to_string());
    }
    let e = engine::by_name(engine).unwrap();
    let r = engine::run(e.as_ref(), model, &o).unwrap();
    assert!(
        r.convergence.converged,
        "{engine}: {}",
        r.convergence.criterion
    );
    r
}

/// (deflection, sigma11 bottom, sigma11 top) of a run.
fn measures(model: &Model, r: &RunResult) -> [f64; 3] {
    let m = Measures::of(model, r);
    [m.deflection_m, m.sigma11_bottom_pa, m.sigma11_top_pa]
}

fn rel(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| (a[k] - b[k]) / b[k])
}

#[test]
fn the_increment_error_is_first_order() {
    // Four levels of 4, 8, 16 and 32 increments (the target is out of reach, so all run): the
    // successive differences of the deflection halve.
    let m = beam(31, 2, 5, 0.00037, &parallel(0.3, 0.5), 0.37);
    let mut o = RunOptions::default();
    for (k, v) in [
        ("first_increments", "4"),
        ("max_increments", "32"),
        ("error_target", "1e-14"),
    ] {
        o.settings.insert(k.into(), v.into());
    }
    let e = engine::by_name("native-incremental").unwrap();
    let r = engine::run(e.as_ref(), &m, &o).unwrap();
    let levels = r.info["path"]["levels"].as_array().unwrap();
    let d: Vec<f64> = levels.iter().map(|l| l[1].as_f64().unwrap()).collect();
    assert_eq!(d.len(), 4, "{levels:?}");
    for k in 0..2 {
        let ratio = (d[k] - d[k + 1]) / (d[k + 1] - d[k + 2]);
        assert!(
            (ratio.log2() - 1.0).abs() < 0.1,
            "order {} from levels {d:?}",
            ratio.log2()
        );
    }
    // The target was not met: the run says so.
    assert!(!r.convergence.converged);
}

#[test]
fn it_is_the_limit_of_ever_slower_explicit_loading() {
    // native-explicit with physical masses and critical viscous damping, the load ramped over
    // 3, 10 and 30 periods of the first mode, stopped at 1e-11: its answer approaches the
    // quasi-static path as the ramp slows, by a gap that falls as 1/T (measured: x 1/3.1 from 10
    // to 30 periods), whose extrapolation to an infinitely slow ramp is the path within 2e-9.
    // The gap to the total law (native-newton) is 10-1000 times larger: the test can tell the two
    // laws apart.
    for m in [
        beam(40, 5, 4, 0.0005, &parallel(1.0941, 0.75), 0.1),
        beam(31, 2, 5, 0.00037, &parallel(0.3, 0.5), 0.1),
    ] {
        let reference = measures(&m, &run(&m, "native-incremental", &[]));
        let total = measures(&m, &run(&m, "native-newton", &[]));
        let law_gap = rel(total, reference);
        let mut last = [f64::INFINITY; 3];
        let (mut ten, mut thirty) = ([0.0; 3], [0.0; 3]);
        for periods in ["3", "10", "30"] {
            let r = run(
                &m,
                "native-explicit",
                &[
                    ("damping", "viscous"),
                    ("mass_scaling", "false"),
                    ("tolerance", "1e-11"),
                    ("ramp_periods", periods),
                ],
            );
            let err = rel(measures(&m, &r), reference);
            for k in 0..3 {
                assert!(
                    err[k].abs() < 0.7 * last[k],
                    "ramp {periods}: measure {k} moved {:e} from the path, {:e} at the slower ramp \
                     before",
                    err[k],
                    last[k]
                );
            }
            ten = thirty;
            thirty = err;
            last = err.map(f64::abs);
        }
        for k in 0..3 {
            // Richardson in 1/T from 10 and 30 periods.
            let limit = (30.0 * thirty[k] - 10.0 * ten[k]) / 20.0;
            assert!(
                limit.abs() < 2e-9,
                "measure {k}: {limit:e} from the path at an infinitely slow ramp ({:e} at 10 \
                 periods, {:e} at 30)",
                ten[k],
                thirty[k]
            );
            assert!(
                law_gap[k].abs() > 10.0 * last[k],
                "measure {k}: the law gap {:e} does not stand out of {:e}",
                law_gap[k],
                last[k]
            );
        }
    }
}

#[test]
fn at_vanishing_load_it_is_the_small_strain_solve() {
    // Its gap to the exact small-strain solve is the beam's geometric nonlinearity: linear in the
    // load (measured 5.2e-3 x the load scale in the deflection of the first beam), so it vanishes
    // with the load. From 1e-4 to 1e-6 of the load the gap per unit load stays the same to 1e-3
    // (a gap from the increments or the solver's tolerance would not scale so).
    for m in [
        beam(31, 2, 5, 0.00037, &parallel(0.3, 0.5), 0.37),
        beam(24, 3, 4, 0.0005, &parallel(2.0, 1.0), 0.2),
    ] {
        let gap = |scale: f64| {
            let small = m.with_load_scale(scale);
            let a = measures(&small, &run(&small, "native-incremental", &[]));
            let b = measures(&small, &run(&small, "native-implicit", &[]));
            rel(a, b).map(|e| e / scale)
        };
        let (at4, at6) = (gap(1e-4), gap(1e-6));
        for k in 0..3 {
            assert!(
                at6[k].abs() < 1e-2,
                "measure {k}: {:e} per unit load",
                at6[k]
            );
            assert!(
                (at6[k] - at4[k]).abs() < 1e-3 * at4[k].abs() + 2e-4,
                "measure {k}: {:e} per unit load at 1e-4 of it, {:e} at 1e-6",
                at4[k],
                at6[k]
            );
        }
    }
}

#[test]
fn on_the_central_lattice_it_is_native_newton() {
    let m = beam(31, 3, 4, 0.0005, "model = \"central\"", 0.1);
    let a = measures(
        &m,
        &run(&m, "native-incremental", &[("first_increments", "3")]),
    );
    let b = measures(&m, &run(&m, "native-newton", &[]));
    for (k, e) in rel(a, b).iter().enumerate() {
        assert!(e.abs() < 1e-10, "measure {k}: {e:e}");
    }
}
