//! The stability suite (`bbr_dem::study::stability`): each hard case has a defined outcome,
//! asserted here from the numbers the case records, never from its own verdict (`passed`).
//! Converging cases are held to the exact small-strain solve (a second method) within a
//! tolerance this file derives from the residual tolerance it runs at, the bonds' stiffness
//! spread and the size of the geometric terms (see the module doc); refusals must come before
//! any step and name the free modes. The YADE comparison at 100x the BBR load needs
//! `--features crosscheck`.

use bbr_dem::error::Error;
use bbr_dem::study::stability::{self, Outcome};

/// The residual tolerance of the suite's explicit runs (`stability::RESIDUAL_TOLERANCE`), and
/// of its stiffness-contrast cases, which run closer to equilibrium.
const RESIDUAL: f64 = 1e-9;
const CONTRAST_RESIDUAL: f64 = 1e-12;

fn case(id: &str) -> Outcome {
    let o = stability::run_case(id).unwrap_or_else(|e| panic!("{id}: {e}"));
    assert_eq!(o.id, id, "the runner of {id} reports another case");
    eprintln!("{id}: {}", o.observed);
    o
}

fn value(o: &Outcome, k: &str) -> f64 {
    *o.values
        .get(k)
        .unwrap_or_else(|| panic!("{}: no value {k}: {:?}", o.id, o.values))
}

/// A converging case run at residual tolerance `residual`: the explicit run converged, and its
/// deflection is the exact solve's within 10 x residual x stiffness spread (the compliance that
/// turns a residual force into a displacement error) + the largest bond |du| / L0 (the
/// first-order geometric terms the small-strain solve leaves out).
fn assert_converges(id: &str, residual: f64) -> Outcome {
    let o = case(id);
    assert!(o.observed.starts_with("converged"), "{id}: {}", o.observed);
    let (explicit, exact) = (
        value(&o, "explicit_deflection_m"),
        value(&o, "exact_deflection_m"),
    );
    let err = (explicit / exact - 1.0).abs();
    let tol = 10.0 * residual * value(&o, "stiffness_spread")
        + value(&o, "max_bond_relative_displacement");
    assert!(
        err <= tol,
        "{id}: explicit {explicit:e} m vs exact {exact:e} m: {err:e} > {tol:e}"
    );
    o
}

/// A refusal case: refused before the first force pass, naming `words`.
fn assert_refused_before_any_step(id: &str, words: &[&str]) {
    let o = case(id);
    assert_eq!(
        value(&o, "force_passes_before_refusal"),
        0.0,
        "{}",
        o.observed
    );
    assert!(
        o.observed.starts_with("refused before any step"),
        "{id}: {}",
        o.observed
    );
    for w in words {
        assert!(
            o.observed.contains(w),
            "{id} does not name {w}: {}",
            o.observed
        );
    }
}

#[test]
fn a_step_below_or_at_the_bound_converges_to_the_exact_answer() {
    for id in [
        "dt_0.9_fire2",
        "dt_1.0_fire2",
        "dt_0.9_local",
        "dt_1.0_local",
    ] {
        let o = assert_converges(id, RESIDUAL);
        let ratio = value(&o, "dt_s") / value(&o, "dt_bound_s");
        assert!(ratio <= 1.0 + 1e-12, "{id}: dt / bound = {ratio}");
    }
}

#[test]
fn a_step_above_the_bound_is_refused_and_never_gives_a_wrong_number_when_forced() {
    // Run here, not read from the case: the error and, when forced, the answer itself.
    let m = stability::base_beam().unwrap();
    let exact = bbr_dem::measure::Measures::of(&m, &bbr_dem::solver::implicit::solve(&m).unwrap())
        .deflection_m;
    for damping in ["fire2", "local"] {
        let dt = 1.1 * stability::dt_bound_s(&m, damping).unwrap();
        let mut pairs = vec![
            ("damping", damping.to_string()),
            ("dt", format!("{dt:e}")),
            ("tolerance", RESIDUAL.to_string()),
        ];
        match stability::explicit_run(&m, &pairs) {
            Err(Error::Input { field, message, .. }) => {
                assert_eq!(field, "dt", "{message}");
                assert!(message.contains("stability bound"), "{message}");
            }
            other => panic!(
                "{damping}: dt = 1.1 x the bound was not refused: {:?}",
                other.map(|r| r.convergence)
            ),
        }
        pairs.push(("force_dt", "true".into()));
        pairs.push(("max_steps", "200000".into()));
        match stability::explicit_run(&m, &pairs) {
            Err(Error::Numerical(msg)) => assert!(msg.contains("diverged"), "{msg}"),
            Err(e) => panic!("{damping}, forced: {e}"),
            Ok(r) => {
                // A number, then the exact one (the bound is conservative here).
                let d = bbr_dem::measure::Measures::of(&m, &r).deflection_m;
                let tol = 10.0 * RESIDUAL * stability::stiffness_spread(&m)
                    + stability::max_bond_relative_displacement(
                        &m,
                        &bbr_dem::solver::implicit::solve(&m).unwrap(),
                    );
                assert!(r.convergence.converged, "{damping}: {:?}", r.convergence);
                assert!(
                    (d / exact - 1.0).abs() <= tol,
                    "{damping}, forced: {d:e} m vs exact {exact:e} m"
                );
            }
        }
    }
}

#[test]
fn local_damping_lowers_the_bound_by_sqrt_of_one_plus_d() {
    // Cundall's local damping can amplify the force by (1 + D), D = 0.8 by default.
    let m = stability::base_beam().unwrap();
    let plain = stability::dt_bound_s(&m, "fire2").unwrap();
    let local = stability::dt_bound_s(&m, "local").unwrap();
    assert!((local * 1.8f64.sqrt() / plain - 1.0).abs() < 1e-12);
}

#[test]
fn stiffness_contrast_of_1e3_and_1e6_between_layers() {
    for id in ["contrast_1e3", "contrast_1e6"] {
        let o = assert_converges(id, CONTRAST_RESIDUAL);
        let spread = value(&o, "stiffness_spread");
        let contrast = if id.ends_with("1e3") { 1e3 } else { 1e6 };
        // The bond between a stiff and a soft layer is two springs in series, 2 c / (1 + c) of
        // the soft one; the stiff layers' bonds are c: the spread is c.
        assert!(
            (spread / contrast - 1.0).abs() < 1e-9,
            "{id}: spread {spread}"
        );
    }
}

#[test]
fn a_slender_beam_of_span_100_depths() {
    let o = assert_converges("slender_l_over_h_100", RESIDUAL);
    // 201 x 2 x 2 balls: span 200 d over depth 2 d.
    assert!((value(&o, "span_over_depth") - 100.0).abs() < 1e-9);
    // At span / depth 100 the lattice is a beam: its exact answer is the discrete Timoshenko
    // closed form's (the discrete layers' I and the bonds' bending springs) to 1e-4.
    let gap = value(&o, "exact_vs_discrete_timoshenko");
    assert!(gap.abs() < 1e-4, "exact vs discrete Timoshenko: {gap:e}");
}

#[test]
fn a_one_layer_beam_bends_by_its_bond_springs_alone() {
    let o = assert_converges("one_layer_parallel", RESIDUAL);
    // Beam theory ignores the load's local effect, of order d / span = 1 / 23 (24 balls).
    assert!(value(&o, "exact_vs_theory") <= 1.0 / 23.0, "{}", o.observed);
}

#[test]
fn a_one_layer_central_lattice_is_refused_as_a_mechanism() {
    assert_refused_before_any_step("one_layer_central", &["mechanism", "free to move"]);
}

#[test]
fn with_polydisperse_balls_the_smallest_set_the_step_and_the_run_converges() {
    let o = assert_converges("polydisperse_ratio_3", RESIDUAL);
    // The step bound scales with the smallest ball's sqrt(m / k) ~ R: radii down to d/6 put it
    // below the equal balls' (d/2).
    assert!(
        value(&o, "dt_bound_s") < value(&o, "dt_bound_equal_balls_s"),
        "{}",
        o.observed
    );
}

#[test]
fn at_100x_the_bbr_load_the_geometric_answer_is_in_equilibrium() {
    let o = case("load_100x");
    // 24 x 3 x 3 balls, 6 DOFs each, 2 x 3 supports and 3 pins held: 1287 free DOFs. The
    // support reactions less the load are the sum of the z residuals on the free balls, at most
    // sqrt(1287) x residual x |load| (Cauchy-Schwarz).
    let bound = 1287f64.sqrt() * RESIDUAL;
    for d in ["fire2", "local", "viscous"] {
        assert!(
            o.observed.contains(&format!("{d}: converged")),
            "{}",
            o.observed
        );
        let balance = value(&o, &format!("{d}_force_balance_error"));
        assert!(balance <= bound, "{d}: {balance:e} > {bound:e}");
    }
    // The three dampings reach one equilibrium within the suites' full-load tolerance (1e-4):
    // the incremental shear law's path dependence, not the residual.
    assert!(value(&o, "damping_spread") <= 1e-4, "{}", o.observed);
    // The total law (native-newton) against the incremental one: a gap far below the geometric
    // effect both carry.
    let gap = value(&o, "incremental_total_gap");
    let geometric = (value(&o, "deflection_over_small_strain") - 1.0).abs();
    assert!(
        gap < geometric / 100.0,
        "gap {gap:e} vs geometric {geometric:e}"
    );
    // Large deflection: the geometric answer departs from small strain by far more than the
    // agreement required, so the check is not met by the linear answer.
    assert!(geometric > 100.0 * 1e-4, "{geometric:e}");
}

/// The hyperelastic central lattice at 100 x its BBR load: native-explicit's answer is
/// native-newton's, whatever the damping, within 10 x the residual tolerance.
#[test]
fn at_100x_the_bbr_load_the_central_lattice_reaches_the_newton_answer() {
    let o = case("load_100x_central");
    let tol = 10.0 * RESIDUAL;
    for d in ["fire2", "local"] {
        assert!(
            o.observed.contains(&format!("{d}: converged")),
            "{}",
            o.observed
        );
        let err = (value(&o, &format!("{d}_deflection_m")) / value(&o, "newton_deflection_m")
            - 1.0)
            .abs();
        assert!(err <= tol, "{d}: {err:e} from native-newton > {tol:e}");
    }
    // The check is not met by the small-strain answer.
    assert!(
        (value(&o, "deflection_over_small_strain") - 1.0).abs() > 1e3 * tol,
        "{}",
        o.observed
    );
}

#[test]
fn an_under_constrained_beam_is_refused_before_any_step() {
    assert_refused_before_any_step(
        "rigid_body_mode",
        &["rigid-body modes", "translation along x"],
    );
}

#[test]
fn a_nearest_neighbour_central_lattice_is_refused_before_any_step() {
    assert_refused_before_any_step("mechanism_central", &["mechanism", "shear"]);
}

#[test]
fn the_explicit_engine_refuses_a_mechanism_at_its_entry() {
    // Through the engine, as `bbr-dem run --engine native-explicit` does.
    let m = stability::beam(12, 3, 3, "model = \"central\"\ndiagonals = false", "").unwrap();
    match stability::explicit_run(&m, &[]) {
        Err(bbr_dem::Error::Singular(msg)) => assert!(msg.contains("zero-energy modes"), "{msg}"),
        other => panic!(
            "expected a singular error, got {:?}",
            other.map(|r| r.engine)
        ),
    }
}

#[test]
fn an_unknown_case_is_refused_naming_the_cases() {
    let err = stability::run_case("no_such_case").unwrap_err().to_string();
    for (id, _) in stability::CASES {
        assert!(err.contains(id), "{err}");
    }
}

/// native-explicit against YADE at 100x the BBR load: both geometrically exact with the same
/// CohFrict law, each converged to a residual of 1e-8, held to the suites' full-load tolerance.
#[cfg(feature = "crosscheck")]
#[test]
fn at_100x_the_bbr_load_native_explicit_and_yade_agree() {
    use bbr_dem::engine::{self, RunOptions};
    use bbr_dem::measure::Measures;
    let model = stability::at_bbr_load(
        &stability::beam(24, 3, 3, stability::PARALLEL, "").unwrap(),
        100.0,
    )
    .unwrap();
    let mut deflections = Vec::new();
    for name in ["native-explicit", "yade"] {
        let mut opts = RunOptions {
            time_limit_s: 1200.0,
            ..RunOptions::default()
        };
        opts.settings.insert("tolerance".into(), "1e-8".into());
        let eng = engine::by_name(name).unwrap();
        let r = engine::run(eng.as_ref(), &model, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            r.convergence.converged,
            "{name}: {}",
            r.convergence.criterion
        );
        deflections.push(Measures::of(&model, &r).deflection_m);
    }
    let diff = (deflections[0] / deflections[1] - 1.0).abs();
    eprintln!(
        "native-explicit {:e} m, yade {:e} m: {diff:e}",
        deflections[0], deflections[1]
    );
    assert!(
        diff <= stability::LARGE_DEFLECTION_AGREEMENT,
        "native-explicit {:e} m vs yade {:e} m: {diff:e}",
        deflections[0],
        deflections[1]
    );
}
