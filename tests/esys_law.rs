//! native-esys-law, the static answer of ESyS-Particle's rotational bond, against answers it
//! does not compute itself: the exact small-strain solve at vanishing load, native-incremental's
//! extrapolated quasi-static path on plane problems (where the two laws coincide: in a plane,
//! ESyS's shear ks r0 (phi - (theta_1 + theta_2)/2) is what the incremental law integrates, and
//! both bend on the relative rotation), and, with `--features crosscheck`, real ESyS on two
//! parallel-bond beams: `cargo test --release --features crosscheck --test esys_law`.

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

/// The 31 x 2 x 5 beam of issue 26 (0.37 mm spacing, 250 MPa, alpha 0.3, shear ratio 0.5).
fn issue_beam(force_n: f64) -> Model {
    beam(31, 2, 5, 0.00037, &parallel(0.3, 0.5), force_n)
}

fn run_with(model: &Model, engine: &str, settings: &[(&str, &str)], full: bool) -> RunResult {
    let mut o = RunOptions {
        full_model: full,
        time_limit_s: 600.0,
        ..Default::default()
    };
    for (k, v) in settings {
        o.settings.insert(k.to_string(), v.to_string());
    }
    let e = engine::by_name(engine).unwrap();
    let r = engine::run(e.as_ref(), model, &o).unwrap_or_else(|e| panic!("{engine}: {e}"));
    assert!(
        r.convergence.converged,
        "{engine}: {}",
        r.convergence.criterion
    );
    r
}

fn run(model: &Model, engine: &str) -> RunResult {
    run_with(model, engine, &[], false)
}

/// (deflection, sigma11 bottom, sigma11 top) of a run.
fn measures(model: &Model, r: &RunResult) -> [f64; 3] {
    let m = Measures::of(model, r);
    [m.deflection_m, m.sigma11_bottom_pa, m.sigma11_top_pa]
}

fn rel(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| (a[k] - b[k]) / b[k])
}

fn show(v: [f64; 3]) -> String {
    v.map(|x| format!("{x:+.2e}")).join(" / ")
}

#[test]
fn at_vanishing_load_it_is_the_small_strain_solve() {
    // The geometric effect's first-order part (load on the top face, supports on the bottom one)
    // is 5.1e-3 of the deflection at the 31 x 2 x 5 beam's 0.37 N, so 5e-11 at 1e-8 of it.
    for m in [
        issue_beam(0.37),
        beam(24, 3, 4, 0.0005, &parallel(2.0, 1.0), 0.2),
    ] {
        let small = m.with_load_scale(1e-8);
        let a = measures(&small, &run(&small, "native-esys-law"));
        let b = measures(&small, &run(&small, "native-implicit"));
        for (k, e) in rel(a, b).iter().enumerate() {
            assert!(e.abs() < 1e-9, "measure {k}: {e:e}");
        }
    }
}

#[test]
fn on_a_plane_problem_it_is_the_incremental_laws_quasi_static_path() {
    // Two laws written differently (ESyS's angles in the first ball's frame; the incremental
    // law's shear carried and turned increment by increment), solved differently (one total
    // solve; a path in 2 to 64 increments, extrapolated): in a plane they are one law, so the
    // answers agree to the path's own error estimate, while the total law of native-newton is
    // 1e-6 to 1e-4 away.
    for m in [
        issue_beam(0.74),
        beam(40, 5, 4, 0.0005, &parallel(1.0941, 0.75), 0.1),
    ] {
        let esys_law = measures(&m, &run(&m, "native-esys-law"));
        let path = run(&m, "native-incremental");
        let estimate = path.convergence.error_estimate.unwrap();
        let gap = rel(measures(&m, &path), esys_law);
        let total = rel(measures(&m, &run(&m, "native-newton")), esys_law);
        eprintln!(
            "incremental path {} (estimate {estimate:.1e}), native-newton {}",
            show(gap),
            show(total)
        );
        for k in 0..3 {
            assert!(
                gap[k].abs() <= 10.0 * estimate + 1e-11,
                "measure {k}: {:e} from the incremental path (its error estimate {estimate:e})",
                gap[k]
            );
            assert!(
                total[k].abs() > 1e3 * gap[k].abs(),
                "measure {k}: the total law's gap {:e} does not stand out of {:e}",
                total[k],
                gap[k]
            );
        }
    }
}

#[test]
fn a_total_law_does_not_depend_on_the_load_increments() {
    // No state: one increment or 16 reach the same equilibrium.
    let m = issue_beam(0.74);
    let one = run_with(&m, "native-esys-law", &[("increments", "1")], false);
    let many = run_with(&m, "native-esys-law", &[("increments", "16")], false);
    for (k, e) in rel(measures(&m, &many), measures(&m, &one))
        .iter()
        .enumerate()
    {
        assert!(e.abs() < 1e-11, "measure {k}: {e:e}");
    }
}

/// Real ESyS (`--engine esys`, its default stop: a distance to rest of 1e-6) against
/// native-esys-law and native-newton. ESyS's bonds are read here by its own law on its motion
/// (the engine reports them by the total law, which on the 31 x 2 x 5 beam puts its top sigma11
/// 2.1e-6 off where its own law's reading is 5e-8 off).
#[cfg(feature = "crosscheck")]
mod against_esys {
    use super::*;
    use bbr_dem::solver::newton::esys_law::esys_bond_forces;

    /// ESyS's sigma11 scatter about its own law's answer: across stops of 1e-6 to 2e-7 on
    /// compare/scenes/small_parallel.toml it ranged from -2.7e-6 to +2.1e-6 (acos noise of its
    /// angles, ~2e-8 rad, and its stop).
    const SIGMA11_FLOOR: f64 = 5e-6;

    struct Gaps {
        /// ESyS against native-esys-law, and native-newton against it.
        esys: [f64; 3],
        newton: [f64; 3],
        /// ESyS's final distance to rest (relative to its largest displacement).
        stop: f64,
    }

    fn gaps(model: &Model, name: &str) -> Gaps {
        let reference = measures(model, &run(model, "native-esys-law"));
        let newton = rel(measures(model, &run(model, "native-newton")), reference);
        let start = std::time::Instant::now();
        let mut r = run(model, "esys");
        let secs = start.elapsed().as_secs_f64();
        let reported = rel(measures(model, &r), reference);
        let rot = r.rotation_rad.clone().expect("ESyS's rotations");
        r.bond_forces = esys_bond_forces(model, &r.displacement_m, &rot);
        let esys = rel(measures(model, &r), reference);
        let stop = r.convergence.residual.unwrap();
        eprintln!(
            "{name}: esys stopped at {stop:.2e} after {} steps in {secs:.1} s; against \
             native-esys-law (deflection / sigma11 bottom / top): esys {} (its bonds read by the \
             total law as the engine reports them: {}), native-newton {}",
            r.convergence.steps.unwrap(),
            show(esys),
            show(reported),
            show(newton)
        );
        Gaps { esys, newton, stop }
    }

    /// Within ESyS's convergence: the deflection within its distance to rest (which bounds every
    /// displacement's change relative to the largest, the deflection's size), sigma11 within its
    /// measured floor.
    fn within_convergence(g: &Gaps, name: &str) {
        assert!(
            g.esys[0].abs() <= g.stop,
            "{name}: deflection {:e} off, ESyS stopped at {:e}",
            g.esys[0],
            g.stop
        );
        for k in 1..3 {
            assert!(
                g.esys[k].abs() <= SIGMA11_FLOOR,
                "{name}: sigma11 {k} {:e} off",
                g.esys[k]
            );
        }
    }

    #[test]
    fn esys_meets_the_static_answer_of_its_own_law() {
        // The 31 x 2 x 5 beam at 0.37 N: the laws' gap (2.7e-6 / 6.4e-5 / 7.9e-5) stands far
        // above ESyS's floor; ESyS is within 2e-7 of its own law in every measure, 30 times
        // closer than to native-newton at the least. Measured: 9e-9 / 6e-8 / 5.3e-8 at the time
        // step of the largest wall's K / m added to every row, -1.03e-7 in sigma11 top at the
        // longer step of each wall on its own row (src/engine/esys/plan.rs): the stop (distance
        // to rest 1e-6) is the same, its floor in sigma11 is not.
        let g = gaps(&issue_beam(0.37), "31x2x5 at 0.37 N");
        within_convergence(&g, "31x2x5");
        for k in 0..3 {
            assert!(g.esys[k].abs() < 2e-7, "measure {k}: {:e}", g.esys[k]);
            assert!(
                30.0 * g.esys[k].abs() < g.newton[k].abs(),
                "measure {k}: esys {:e}, native-newton {:e}",
                g.esys[k],
                g.newton[k]
            );
        }
        // compare/scenes/small_parallel.toml at its 0.1 N: the laws' gap in sigma11 (6.7e-6 /
        // 7.6e-6) is a few times ESyS's floor, in the deflection (6e-8) below it.
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("compare/scenes/small_parallel.toml");
        let small = Model::from_scene(&Scene::load(&path).unwrap()).unwrap();
        let g = gaps(&small, "small_parallel at 0.1 N");
        within_convergence(&g, "small_parallel");
        for k in 1..3 {
            assert!(
                g.esys[k].abs() < g.newton[k].abs(),
                "sigma11 {k}: esys {:e}, native-newton {:e}",
                g.esys[k],
                g.newton[k]
            );
        }
    }
}
