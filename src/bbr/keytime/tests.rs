use super::*;
use crate::bbr::creep::{self, CreepOptions};
use crate::bbr::viscoelastic::{convert, presets, NamedMaterial};
use crate::model::spec::Scene;
use crate::solver::implicit;

fn scene(e_pa: f64) -> Scene {
    crate::testkit::Beam::paper("parallel-bond", 24, 3, 3)
        .youngs_modulus_pa(e_pa)
        .file("small")
        .scene()
}

fn preset(name: &str) -> NamedMaterial {
    presets::by_name(name).unwrap()
}

/// One factorization scaled by E(t)/E_scene against a model built at E(t) and solved afresh.
#[test]
fn one_factorization_equals_separate_solves() {
    let model = Model::from_scene(&scene(192.8e6)).unwrap();
    let factored = Factored::new(&model).unwrap();
    let gm = preset("gm5").model.relaxation_series();
    let curve = key_time(&model, &factored, &KEY_TIMES_S, |t| {
        gm.relaxation_modulus_pa(t)
    })
    .unwrap();
    for (k, &t) in KEY_TIMES_S.iter().enumerate() {
        let e = gm.relaxation_modulus_pa(t);
        let separate = Model::from_scene(&scene(e)).unwrap();
        let r = implicit::solve(&separate).unwrap();
        let d = measure::midspan_deflection_m(&separate, &r.displacement_m);
        assert!(
            (curve.deflection_m[k] / d - 1.0).abs() < 1e-10,
            "t = {t}: {} vs {d}",
            curve.deflection_m[k]
        );
        assert_eq!(curve.modulus_pa.as_ref().unwrap()[k], e);
    }
}

#[test]
fn m_value_of_a_known_quadratic_and_a_power_law() {
    let (a, b, c) = (9.0, -0.2, -0.08);
    let s: Vec<f64> = KEY_TIMES_S
        .iter()
        .map(|t| {
            let x = t.log10();
            10f64.powf(a + b * x + c * x * x)
        })
        .collect();
    let m = m_value(&KEY_TIMES_S, &s, 60.0).unwrap();
    assert!(
        (m.m - (b + 2.0 * c * 60f64.log10()).abs()).abs() < 1e-10,
        "{m:?}"
    );
    let power: Vec<f64> = KEY_TIMES_S.iter().map(|t| 5e8 * t.powf(-0.35)).collect();
    assert!((m_value(&KEY_TIMES_S, &power, 60.0).unwrap().m - 0.35).abs() < 1e-12);
    // Points outside 8-240 s are not fitted; fewer than 3 inside is refused.
    assert_eq!(
        m_value(&[1.0, 8.0, 15.0], &[3e8, 2e8, 1e8], 60.0)
            .unwrap_err()
            .field(),
        Some("times")
    );
}

#[test]
fn superpave_limits_are_inclusive() {
    assert!(superpave(300e6, 0.300).pass);
    assert!(!superpave(300.1e6, 0.35).stiffness_ok);
    assert!(!superpave(200e6, 0.299).m_value_ok);
}

#[test]
fn deflection_window_warnings() {
    let c = Curve {
        times_s: vec![8.0, 60.0, 240.0],
        modulus_pa: None,
        deflection_m: vec![0.05e-3, 1e-3, 4.5e-3],
        stiffness_pa: vec![1.0; 3],
    };
    let w = c.deflection_warnings();
    assert_eq!(w.len(), 2);
    assert!(
        w[0].contains("t = 8 s") && w[1].contains("t = 240 s"),
        "{w:?}"
    );
}

#[test]
fn extra_times_are_merged_and_checked() {
    assert_eq!(times_with(&[60.0, 1.0]).unwrap()[0], 1.0);
    assert_eq!(times_with(&[60.0]).unwrap().len(), 6);
    assert_eq!(times_with(&[-1.0]).unwrap_err().field(), Some("times"));
}

/// The bonded beam's creep run against the correspondence principle: every bond relaxes alike,
/// so delta(t) = delta_el(E_ref) E_ref D(t) with D the creep compliance of the Prony series,
/// here from the Laplace-domain partial fractions of `convert` (independent of the recursion).
/// A Maxwell solid (gm5) and two fluids (Burgers, Kelvin, converted to relaxation series).
#[test]
fn creep_run_matches_the_correspondence_principle() {
    let e_ref = 192.8e6;
    let model = Model::from_scene(&scene(e_ref)).unwrap();
    let factored = Factored::new(&model).unwrap();
    let (u_el, _) = factored.solve(&model, 1.0, 1.0);
    let d_el = measure::midspan_deflection_m(&model, &u_el);
    let times = times_with(&[0.5, 2.0]).unwrap();
    // Tolerances from CreepOptions' doc: second order for gm5 and Burgers, first order for
    // the Kelvin set's fast, stiff arm.
    for (name, tol) in [("gm5", 1e-4), ("burgers", 1e-5), ("kelvin6", 3e-3)] {
        let m = preset(name).model;
        let prony = m.relaxation_series();
        let compliance = match name {
            "gm5" => convert::maxwell_to_kelvin(&prony),
            "burgers" => presets::burgers(),
            _ => presets::kelvin6(),
        };
        let run = creep::creep(
            &model,
            &factored,
            &prony,
            &times,
            &CreepOptions::default(),
            false,
        )
        .unwrap();
        assert!(
            run.max_relative_residual < 1e-9,
            "{}",
            run.max_relative_residual
        );
        for (k, &t) in run.curve.times_s.iter().enumerate() {
            let exact = d_el * e_ref * compliance.creep_compliance_per_pa(t);
            let rel = run.curve.deflection_m[k] / exact - 1.0;
            assert!(rel.abs() < tol, "{name} t = {t}: {rel:e}");
        }
    }
}

/// Halving the step cuts the error about fourfold: the recursion is second order.
#[test]
fn creep_recursion_is_second_order() {
    let e_ref = 192.8e6;
    let model = Model::from_scene(&scene(e_ref)).unwrap();
    let factored = Factored::new(&model).unwrap();
    let (u_el, _) = factored.solve(&model, 1.0, 1.0);
    let d_el = measure::midspan_deflection_m(&model, &u_el);
    let prony = presets::gm5();
    let exact = d_el * e_ref * convert::maxwell_to_kelvin(&prony).creep_compliance_per_pa(8.0);
    let err = |per_decade: usize| {
        let opts = CreepOptions {
            steps_per_decade: per_decade,
            first_step_fraction: 0.01,
        };
        let run = creep::creep(&model, &factored, &prony, &[8.0], &opts, false).unwrap();
        (run.curve.deflection_m[0] / exact - 1.0).abs()
    };
    let (coarse, fine) = (err(10), err(20));
    assert!(
        coarse / fine > 3.0 && coarse / fine < 5.0,
        "{coarse:e} {fine:e}"
    );
}
