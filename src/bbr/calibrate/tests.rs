use super::*;
use crate::solver::implicit;

fn scene(e_pa: f64) -> Scene {
    crate::testkit::Beam::paper("parallel-bond", 30, 4, 4)
        .youngs_modulus_pa(e_pa)
        .file("small")
        .scene()
}

fn small_spec() -> CalibrationSpec {
    CalibrationSpec {
        fine_alphas: vec![0.25, 0.75, 1.25, 1.75],
        ..Default::default()
    }
}

/// Eq. 14's S of a model built at `e` with `alpha` and `radius`, solved on its own.
fn s_over_e(e: f64, alpha: f64, radius: ParallelRadius) -> f64 {
    let mut model = Model::from_scene(&scene_with(&scene(e), alpha, radius, 0.75)).unwrap();
    floor_rotational_stiffness(&mut model, ROTATION_FLOOR_RATIO);
    let r = implicit::solve(&model).unwrap();
    let d = measure::midspan_deflection_m(&model, &r.displacement_m);
    let b = model.beam;
    theory::stiffness_eq14_pa(0.98, b.span_m, b.width_m, b.height_m, d) / e
}

#[test]
fn the_random_moduli_all_give_the_same_relative_error() {
    let cal = run(&scene(192.8e6), &small_spec(), false).unwrap();
    assert_eq!(cal.moduli_pa.len(), 15);
    assert!(cal.moduli_pa.iter().all(|&e| (1e8..9e8).contains(&e)));
    for r in &cal.results {
        for p in &r.grid {
            assert!(
                p.spread < 1e-13,
                "{:?} alpha {}: {}",
                r.parallel_radius,
                p.alpha,
                p.spread
            );
        }
    }
    // Independently: two beams built at two moduli give one S/E.
    let (a, b) = (
        s_over_e(1.3e8, 1.0, ParallelRadius::BallRadius),
        s_over_e(8.1e8, 1.0, ParallelRadius::BallRadius),
    );
    assert!((a / b - 1.0).abs() < 1e-10, "{a} {b}");
}

/// The refined alpha zeroes the error when the beam is rebuilt there and solved afresh, and
/// the homogenised closed form lands close by (end effects of supports and load are the gap).
#[test]
fn zero_error_alpha_checks_out() {
    let cal = run(&scene(192.8e6), &small_spec(), false).unwrap();
    let r = cal
        .results
        .iter()
        .find(|r| {
            r.parallel_radius == ParallelRadius::LiteralEq6
                && r.height == HeightReading::Modelled
                && r.length == LengthReading::Span
        })
        .unwrap();
    let alpha = r.zero_error_alpha.expect("a zero within [0, 2]");
    let err = s_over_e(3e8, alpha, ParallelRadius::LiteralEq6) - 1.0;
    assert!(err.abs() < 1e-5, "alpha {alpha}: {err:e}");
    let hom = r.homogenised_zero_error_alpha.unwrap();
    assert!((hom - alpha).abs() < 0.01, "{hom} vs {alpha}");
    // Reading (i) keeps S above E over the whole grid: no zero there.
    assert!(cal
        .results
        .iter()
        .filter(|r| r.parallel_radius == ParallelRadius::BallRadius)
        .all(|r| r.zero_error_alpha.is_none() && r.grid.iter().all(|p| p.mean_error > 0.0)));
}

#[test]
fn bulk_closed_form_agrees_with_bond_homogenised() {
    let cal = run(
        &scene(192.8e6),
        &CalibrationSpec {
            fine_alphas: vec![],
            refine: false,
            ..Default::default()
        },
        false,
    )
    .unwrap();
    for h in &cal.homogenised {
        let a = h.alpha_for_e_x_equal_e.unwrap();
        let spec = BondSpec::ParallelBond {
            alpha: a,
            parallel_radius: h.parallel_radius,
            parallel_shear_ratio: 0.75,
        };
        let m = Material {
            youngs_modulus_pa: 2e8,
            density_kg_m3: 1.0,
        };
        let ex = stiffness::homogenised(&spec, &m, 5e-4).e_x_pa;
        assert!(
            (ex / 2e8 - 1.0).abs() < 1e-12,
            "{:?}: {ex}",
            h.parallel_radius
        );
    }
    // Reading (i): alpha = 1 / (1 - pi/4).
    assert!((cal.homogenised[0].alpha_for_e_x_equal_e.unwrap() - 4.659792).abs() < 1e-5);
}

/// The rotational floor that removes the gear mode of alpha = 0 moves the deflection by about
/// its own size: a hundredfold larger floor changes S by under 1e-5.
#[test]
fn the_rotation_floor_does_not_move_the_answer() {
    let base = scene_with(&scene(2e8), 0.0, ParallelRadius::BallRadius, 0.75);
    let deflection = |ratio: f64| {
        let mut m = Model::from_scene(&base).unwrap();
        assert!(floor_rotational_stiffness(&mut m, ratio) > 0);
        let r = implicit::solve(&m).unwrap();
        measure::midspan_deflection_m(&m, &r.displacement_m)
    };
    let (a, b) = (
        deflection(ROTATION_FLOOR_RATIO),
        deflection(100.0 * ROTATION_FLOOR_RATIO),
    );
    assert!((a / b - 1.0).abs() < 1e-5, "{a} {b}");
    // Without it the matrix cannot be factored.
    assert!(implicit::solve(&Model::from_scene(&base).unwrap()).is_err());
}

#[test]
fn parabola_vertex_of_a_known_parabola() {
    let pts: Vec<(f64, f64)> = [0.0, 0.5, 1.0, 1.5, 2.0]
        .iter()
        .map(|&x| (x, 2.0 * (x - 1.3f64).powi(2) + 0.1))
        .collect();
    assert!((parabola_vertex(&pts).unwrap() - 1.3).abs() < 1e-12);
    let down: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (x, -y)).collect();
    assert!(parabola_vertex(&down).is_none());
}

#[test]
fn a_central_scene_is_refused() {
    let s = Scene::from_toml(
        "[lattice]\nnx = 10\nny = 3\nnz = 3\nspacing_m = 0.001\n[material]\nyoungs_modulus_pa = 1e8\n[bond]\nmodel = \"central\"\n[load]\ntotal_force_n = 1.0\n",
        "c",
    )
    .unwrap();
    assert_eq!(
        run(&s, &CalibrationSpec::default(), false)
            .unwrap_err()
            .field(),
        Some("bond.model")
    );
}
