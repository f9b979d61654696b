//! The stability suite (`bbr_dem::study::stability`): each hard case has a defined outcome,
//! asserted here. Converging cases are held to the exact small-strain solve within a tolerance
//! derived from the residual tolerance, the bonds' stiffness spread and the size of the
//! geometric terms (see the module doc); refusals must come before any step and name the free
//! modes. The YADE comparison at 100x the BBR load needs `--features crosscheck`.

use bbr_dem::study::stability::{self, Outcome};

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

/// A converging case: converged, and within its tolerance of the exact solve.
fn assert_converges(id: &str) -> Outcome {
    let o = case(id);
    assert!(
        value(&o, "relative_error") <= value(&o, "tolerance"),
        "{id}: {}",
        o.observed
    );
    assert!(o.passed, "{id}: {}", o.observed);
    o
}

#[test]
fn a_step_below_or_at_the_bound_converges_to_the_exact_answer() {
    for id in [
        "dt_0.9_fire2",
        "dt_1.0_fire2",
        "dt_0.9_local",
        "dt_1.0_local",
    ] {
        let o = assert_converges(id);
        let ratio = value(&o, "dt_s") / value(&o, "dt_bound_s");
        assert!(ratio <= 1.0 + 1e-12, "{id}: dt / bound = {ratio}");
    }
}

#[test]
fn a_step_above_the_bound_is_refused_and_never_gives_a_wrong_number_when_forced() {
    for id in ["dt_1.1_fire2", "dt_1.1_local"] {
        let o = case(id);
        assert!(o.passed, "{id}: {}", o.observed);
        assert!(o.observed.starts_with("refused"), "{id}: {}", o.observed);
        if let Some(err) = o.values.get("forced_relative_error") {
            // A forced run that returned a number returned the exact one.
            assert!(*err <= value(&o, "tolerance"), "{id}: {}", o.observed);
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
        let o = assert_converges(id);
        let spread = value(&o, "stiffness_spread");
        let contrast = if id.ends_with("1e3") { 1e3 } else { 1e6 };
        assert!(
            (spread / contrast - 1.0).abs() < 1e-9,
            "{id}: spread {spread}"
        );
    }
}

#[test]
fn a_slender_beam_of_span_100_depths() {
    let o = assert_converges("slender_l_over_h_100");
    assert!((value(&o, "span_over_depth") - 100.0).abs() < 1e-9);
    // At span / depth 100 the lattice is a beam: its exact answer is the discrete Timoshenko
    // closed form's (the discrete layers' I and the bonds' bending springs) to 1e-4.
    let gap = value(&o, "exact_vs_discrete_timoshenko");
    assert!(gap.abs() < 1e-4, "exact vs discrete Timoshenko: {gap:e}");
}

#[test]
fn a_one_layer_beam_bends_by_its_bond_springs_alone() {
    let o = assert_converges("one_layer_parallel");
    assert!(value(&o, "exact_vs_theory") <= value(&o, "exact_vs_theory_tolerance"));
}

#[test]
fn a_one_layer_central_lattice_is_refused_as_a_mechanism() {
    let o = case("one_layer_central");
    assert!(o.passed, "{}", o.observed);
    assert_eq!(value(&o, "force_passes_before_refusal"), 0.0);
}

#[test]
fn with_polydisperse_balls_the_smallest_set_the_step_and_the_run_converges() {
    let o = case("polydisperse_ratio_3");
    assert!(
        value(&o, "dt_bound_s") < value(&o, "dt_bound_equal_balls_s"),
        "{}",
        o.observed
    );
    assert!(o.observed.starts_with("converged"), "{}", o.observed);
}

#[test]
fn with_polydisperse_balls_the_explicit_run_matches_the_exact_solve() {
    assert_converges("polydisperse_ratio_3");
}

#[test]
fn at_100x_the_bbr_load_the_geometric_answer_is_in_equilibrium() {
    let o = case("load_100x");
    assert!(o.passed, "{}", o.observed);
    for d in ["fire2", "local", "viscous"] {
        assert!(value(&o, &format!("{d}_force_balance_error")).is_finite());
    }
    // The total law (native-newton) against the incremental one: a gap, measured and bounded,
    // far below the geometric effect both carry.
    let gap = value(&o, "incremental_total_gap");
    assert!(
        gap <= value(&o, "incremental_total_gap_bound"),
        "{}",
        o.observed
    );
    let geometric = (value(&o, "deflection_over_small_strain") - 1.0).abs();
    assert!(
        gap < geometric / 100.0,
        "gap {gap:e} vs geometric {geometric:e}"
    );
    // Large deflection: the geometric answer departs from small strain by far more than the
    // agreement required, so the check is not met by the linear answer.
    assert!(
        (value(&o, "deflection_over_small_strain") - 1.0).abs() > 100.0 * value(&o, "tolerance")
    );
}

/// The hyperelastic central lattice at 100 x its BBR load: native-explicit's answer is
/// native-newton's, whatever the damping, within the residual's error bound.
#[test]
fn at_100x_the_bbr_load_the_central_lattice_reaches_the_newton_answer() {
    let o = assert_converges("load_100x_central");
    // The check is not met by the small-strain answer.
    assert!(
        (value(&o, "deflection_over_small_strain") - 1.0).abs() > 1e3 * value(&o, "tolerance"),
        "{}",
        o.observed
    );
}

#[test]
fn an_under_constrained_beam_is_refused_before_any_step() {
    let o = case("rigid_body_mode");
    assert!(o.passed, "{}", o.observed);
    assert_eq!(value(&o, "force_passes_before_refusal"), 0.0);
}

#[test]
fn a_nearest_neighbour_central_lattice_is_refused_before_any_step() {
    let o = case("mechanism_central");
    assert!(o.passed, "{}", o.observed);
    assert_eq!(value(&o, "force_passes_before_refusal"), 0.0);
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
fn single_precision_is_not_offered() {
    let o = case("single_precision");
    assert!(o.passed, "{}", o.observed);
    assert!(o.observed.starts_with("not offered"), "{}", o.observed);
}

#[test]
fn every_case_has_a_runner_and_a_test() {
    // The table pairs each id with its runner (a case cannot be listed without one); each id is
    // listed once, each is exercised by a test of this file, and an unknown id is refused,
    // naming the accepted ones.
    let ids: Vec<&str> = stability::CASES.iter().map(|(c, _)| *c).collect();
    let unique: std::collections::BTreeSet<&str> = ids.iter().copied().collect();
    assert_eq!(unique.len(), ids.len(), "{ids:?}");
    let tested: std::collections::BTreeSet<&str> = TESTED.iter().copied().collect();
    assert_eq!(unique, tested, "cases without a test, or tests of no case");
    let err = stability::run_case("no_such_case").unwrap_err().to_string();
    for id in &ids {
        assert!(err.contains(id), "{err}");
    }
}

/// The ids the tests above run (`case`, `assert_converges`).
const TESTED: &[&str] = &[
    "dt_0.9_fire2",
    "dt_1.0_fire2",
    "dt_1.1_fire2",
    "dt_0.9_local",
    "dt_1.0_local",
    "dt_1.1_local",
    "contrast_1e3",
    "contrast_1e6",
    "slender_l_over_h_100",
    "one_layer_parallel",
    "one_layer_central",
    "polydisperse_ratio_3",
    "load_100x",
    "load_100x_central",
    "rigid_body_mode",
    "mechanism_central",
    "single_precision",
];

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
