//! YADE 2023.02a against the native engines on small beams of both bond models (needs YADE:
//! `cargo test --features crosscheck`). Each test prints one line with its YADE figures; run with
//! `-- --nocapture` to see them.
//!
//! - Linear regime: the load is scaled down so that YADE's geometrically exact answer is within
//!   a few 1e-6 of small strain (the difference grows in proportion to the load, about 1e-2 to
//!   3e-2 per unit load scale on these slender beams), and compared with the exact sparse solve
//!   within 1e-5 in deflection and bottom-layer sigma11, and bond by bond. The scale is not lower
//!   because YADE's residual has a round-off floor that grows as the load shrinks (each bond
//!   force carries about kn * eps * |position| of noise): at 2e-4 of the load it sits near 1e-8,
//!   so the tolerance 2e-7 is safely reachable and still far tighter than the 1e-5 asked for.
//! - Full load: against native-explicit (issue 3) within 1e-4.

#![cfg(feature = "crosscheck")]

use bbr_dem::engine::{self, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::Model;
use bbr_dem::result::RunResult;
use bbr_dem::solver::implicit;
use bbr_dem::testkit::Beam;
use std::path::{Path, PathBuf};

/// Load scale of the linear-regime comparisons.
const LINEAR_LOAD_SCALE: f64 = 2e-4;
/// Tolerance of the linear-regime runs (above the round-off floor at that load, see above).
const LINEAR_TOLERANCE: &str = "2e-7";

fn beam(model: &str, nx: usize, ny: usize, nz: usize) -> Model {
    Beam::paper(model, nx, ny, nz)
        .density_kg_m3(1030.0)
        .file(&format!("{model}-{nx}x{ny}x{nz}"))
        .model()
}

fn options(settings: &[(&str, &str)]) -> RunOptions {
    let mut opts = RunOptions {
        time_limit_s: 600.0,
        ..RunOptions::default()
    };
    for (k, v) in settings {
        opts.settings.insert(k.to_string(), v.to_string());
    }
    opts
}

fn run_yade(model: &Model, settings: &[(&str, &str)]) -> RunResult {
    let yade = engine::by_name("yade").unwrap();
    let r = engine::run(yade.as_ref(), model, &options(settings)).unwrap();
    assert_eq!(r.engine, "yade");
    assert!(
        r.convergence.converged,
        "YADE did not converge: residual {:?} after {:?} steps ({})",
        r.convergence.residual, r.convergence.steps, r.convergence.criterion
    );
    r
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Largest difference of the bond force (and moment) vectors, over the largest exact one.
fn bond_by_bond(exact: &RunResult, other: &RunResult) -> (f64, f64) {
    let max_norm = |v: &dyn Fn(usize) -> [f64; 3]| {
        (0..exact.bond_forces.len())
            .map(|k| v(k).iter().map(|c| c * c).sum::<f64>().sqrt())
            .fold(0.0, f64::max)
    };
    let diff = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let e = &exact.bond_forces;
    let o = &other.bond_forces;
    let f = max_norm(&|k| diff(o[k].force_on_i_n, e[k].force_on_i_n))
        / max_norm(&|k| e[k].force_on_i_n);
    let fm = max_norm(&|k| e[k].moment_on_i_nm);
    let m = if fm > 0.0 {
        max_norm(&|k| diff(o[k].moment_on_i_nm, e[k].moment_on_i_nm)) / fm
    } else {
        0.0
    };
    (f, m)
}

fn report(name: &str, model: &Model, r: &RunResult, agreement: &str) {
    let t = |k: &str| {
        r.timings_s
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| *v)
            .unwrap_or(f64::NAN)
    };
    eprintln!(
        "{name}: {} balls, {} bonds | YADE wall {:.2} s (relax {:.2} s) | steps {} | {:.0} ns per interaction per step | residual {:.2e} | dt {:.3e} s, damping {} | {agreement}",
        model.particles.len(),
        model.bonds.len(),
        r.total_time_s(),
        t("yade relax"),
        r.convergence.steps.unwrap_or(0),
        r.outside
            .as_ref()
            .and_then(|o| o.ns_per_bond_step)
            .unwrap_or(f64::NAN),
        r.convergence.residual.unwrap_or(f64::NAN),
        r.info["dt_s"].as_f64().unwrap_or(f64::NAN),
        r.info["damping"],
    );
}

fn linear_regime(model: &str, nx: usize, ny: usize, nz: usize) {
    let m = beam(model, nx, ny, nz).with_load_scale(LINEAR_LOAD_SCALE);
    let exact = implicit::solve(&m).unwrap();
    let y = run_yade(&m, &[("tolerance", LINEAR_TOLERANCE)]);
    let (me, my) = (Measures::of(&m, &exact), Measures::of(&m, &y));
    let dd = rel(my.deflection_m, me.deflection_m);
    let ds = rel(my.sigma11_bottom_pa, me.sigma11_bottom_pa);
    let (bf, bm) = bond_by_bond(&exact, &y);
    report(
        &format!("{model} {nx}x{ny}x{nz}, load x {LINEAR_LOAD_SCALE:e}, vs exact solve"),
        &m,
        &y,
        &format!("deflection {dd:.2e}, sigma11 bottom {ds:.2e}, bond forces {bf:.2e}, bond moments {bm:.2e}"),
    );
    assert!(
        dd < 1e-5,
        "deflection: YADE {} vs exact {}",
        my.deflection_m,
        me.deflection_m
    );
    assert!(
        ds < 1e-5,
        "sigma11: YADE {} vs exact {}",
        my.sigma11_bottom_pa,
        me.sigma11_bottom_pa
    );
    // A sign slip in any component would show up here as a difference of order one.
    assert!(
        bf < 1e-4 && bm < 1e-4,
        "bond by bond: forces {bf:e}, moments {bm:e}"
    );
    assert_eq!(y.rotation_rad.is_some(), model == "parallel-bond");
}

#[test]
fn parallel_bond_agrees_with_the_exact_solve_in_the_linear_regime() {
    linear_regime("parallel-bond", 20, 3, 4);
}

#[test]
fn central_agrees_with_the_exact_solve_in_the_linear_regime() {
    linear_regime("central", 20, 3, 4);
}

/// YADE is geometrically exact: its departure from small strain must grow in proportion to the
/// load (to first order), which also shows that the linear-regime agreement above is not luck.
/// The small-load departure per unit load is known to within what YADE's final residual can move
/// the deflection (2 S r, `measure::sensitivity`), over the load scale; the second-order term is
/// checked by a third load.
#[test]
fn departure_from_small_strain_grows_in_proportion_to_the_load() {
    let full = beam("central", 20, 3, 4);
    // 1e-2 of the load: small enough for the second-order term, large enough that YADE's residual
    // floor (it grows as the load shrinks) leaves the small departure resolved.
    let scale = 1e-2;
    let small = full.with_load_scale(scale);
    let departure = |m: &Model, tol: &str| {
        let exact = Measures::of(m, &implicit::solve(m).unwrap()).deflection_m;
        let y = run_yade(m, &[("tolerance", tol)]);
        let d = Measures::of(m, &y).deflection_m;
        report(
            &format!(
                "central 20x3x4, load x {:e}, departure",
                m.total_load_n / 0.98
            ),
            m,
            &y,
            &format!("(YADE - exact) / exact = {:.4e}", d / exact - 1.0),
        );
        (d / exact - 1.0, y.convergence.residual.unwrap())
    };
    let (at_full, _) = departure(&full, "1e-9");
    let (small_departure, small_residual) = departure(&small, "1e-9");
    let at_small = small_departure / scale;
    let s = bbr_dem::measure::sensitivity::Sensitivity::of(&small)
        .unwrap()
        .deflection
        .unwrap();
    let precision = 2.0 * s * small_residual / scale;
    assert!(
        precision < 0.1 * at_full.abs(),
        "the small run resolves too little: +- {precision:e} per unit load from its residual \
         {small_residual:e}"
    );
    assert!(
        at_full > 1e-3,
        "a visible stiffening or softening at full load: {at_full:e}"
    );
    // First order: the departure per unit load d(s)/s = a + b s with a second-order b small
    // against a (measured: 1.58e-2 at 1e-2 of the load, 1.52e-2 at full load), and a third load
    // on the line through the other two, to within a fifth of b's share there.
    let b = (at_full - at_small) / (1.0 - scale);
    assert!(
        b.abs() < 0.1 * at_full.abs(),
        "departure per unit load: {at_small:e} at {scale:e} of the load (+- {precision:e}), \
         {at_full:e} at full load: not proportional to first order"
    );
    let (half, _) = departure(&full.with_load_scale(0.5), "1e-9");
    let predicted = at_small + b * (0.5 - scale);
    assert!(
        (half / 0.5 - predicted).abs() < 0.2 * (b * (0.5 - scale)).abs() + precision,
        "departure per unit load at half the load {:e}, {predicted:e} on the line through \
         {at_small:e} and {at_full:e}",
        half / 0.5
    );
}

fn full_load(model: &str, nx: usize, ny: usize, nz: usize) {
    let m = beam(model, nx, ny, nz);
    let native = engine::by_name("native-explicit").unwrap();
    let n = engine::run(native.as_ref(), &m, &RunOptions::default()).unwrap();
    let y = run_yade(&m, &[("tolerance", "1e-9")]);
    let (mn, my) = (Measures::of(&m, &n), Measures::of(&m, &y));
    let dd = rel(my.deflection_m, mn.deflection_m);
    let ds = rel(my.sigma11_bottom_pa, mn.sigma11_bottom_pa);
    report(
        &format!("{model} {nx}x{ny}x{nz}, full load, vs native-explicit"),
        &m,
        &y,
        &format!("deflection {dd:.2e}, sigma11 bottom {ds:.2e}"),
    );
    assert!(
        dd < 1e-4,
        "deflection: YADE {} vs native-explicit {}",
        my.deflection_m,
        mn.deflection_m
    );
    assert!(
        ds < 1e-4,
        "sigma11: YADE {} vs native-explicit {}",
        my.sigma11_bottom_pa,
        mn.sigma11_bottom_pa
    );
}

#[test]
fn parallel_bond_agrees_with_native_explicit_at_full_load() {
    full_load("parallel-bond", 20, 3, 4);
}

#[test]
fn central_agrees_with_native_explicit_at_full_load() {
    full_load("central", 20, 3, 4);
}

/// The kept run directory of an engine error.
fn kept(e: &bbr_dem::Error) -> PathBuf {
    match e {
        bbr_dem::Error::Engine {
            run_dir: Some(d), ..
        } => d.clone(),
        other => panic!("expected an engine error with a kept run directory, got {other}"),
    }
}

#[test]
fn a_diverging_run_is_reported_as_non_finite() {
    // Four times the stable step: the highest mode grows about 14-fold per step.
    let m = beam("parallel-bond", 8, 2, 2);
    let yade = engine::by_name("yade").unwrap();
    // The whole 3-D beam: its one-row plane problem has a looser Gershgorin bound, and 4x it
    // is still stable there (an undamped oscillation that never converges).
    let opts = RunOptions {
        full_model: true,
        time_limit_s: 120.0,
        // Local damping on the physical masses: kinetic damping halves the step at every restart
        // and would tame the blow-up this test needs.
        ..options(&[
            ("scheme", "local"),
            ("mass_scaling", "false"),
            ("dt_safety", "4"),
            ("damping", "0"),
            ("check_interval", "20"),
        ])
    };
    let e = engine::run(yade.as_ref(), &m, &opts).unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
    let dir = kept(&e);
    assert!(dir.join("status.json").is_file());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn cli_run_with_engine_yade_writes_result_json_like_the_native_engine() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        "name = \"cli-yade\"\n[lattice]\nnx = 10\nny = 2\nnz = 3\nspacing_m = 0.0005\n\
         [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\nmodel = \"central\"\n\
         [load]\ntotal_force_n = 0.98\n",
    )
    .unwrap();
    let run = |engine: &str, out: &Path, extra: &[&str]| {
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
            .arg("run")
            .arg(&scene)
            .args(["--engine", engine, "--load-scale", "2e-4", "--out"])
            .arg(out)
            .args(extra)
            .status()
            .unwrap();
        assert!(status.success(), "{engine} run failed");
        let text = std::fs::read_to_string(out.join("result.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()
    };
    let y = run(
        "yade",
        &dir.path().join("yade"),
        &["--set", "tolerance=2e-7", "--set", "damping=0.8"],
    );
    let n = run("native-implicit", &dir.path().join("native"), &[]);
    assert_eq!(y["engine"], "yade");
    assert_eq!(y["kinematics"], "geometrically-exact");
    assert_eq!(y["convergence"]["converged"], true);
    assert!(dir.path().join("yade/particles.csv").is_file());
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    assert!(rel(f(&y, "deflection_m"), f(&n, "deflection_m")) < 1e-5);
    assert!(rel(f(&y, "sigma11_bottom_pa"), f(&n, "sigma11_bottom_pa")) < 1e-5);
}
