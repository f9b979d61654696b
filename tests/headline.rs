//! The paper beam's headline figures (compare/scenes/paper.toml, native-implicit): midspan
//! deflection and S by Eq. 14, each held to a value this code does not produce by the same
//! computation.
//!
//! - The deflection: a second method on the same reduced problem, the explicit solver (FIRE 2.0
//!   on the plane problem's one row, 2,652 balls) at 1e-3 of the load, scaled back by 1e3. Its
//!   distance from the small-strain answer is the geometric effect at that load (about 1.1e-3 x
//!   1e-3 = 1.1e-6, odd in the load) plus its convergence (residual 1e-10 of the load): it is
//!   held to 1e-5, which both stay far below.
//! - S: Eq. 14 evaluated in this file, with the modelled dimensions written out from the scene
//!   by hand, on the explicit solver's deflection; against the S the code reports for its exact
//!   solve. The same 1e-5 (S is inversely proportional to the deflection).

use bbr_dem::engine::{self, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use std::path::Path;

fn paper() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/paper.toml");
    Model::from_scene(&Scene::load(&path).unwrap()).unwrap()
}

fn measures(engine_name: &str, model: &Model, settings: &[(&str, &str)]) -> Measures {
    let mut opts = RunOptions::default();
    for (k, v) in settings {
        opts.settings.insert(k.to_string(), v.to_string());
    }
    let e = engine::by_name(engine_name).unwrap();
    let r = engine::run(e.as_ref(), model, &opts).unwrap();
    assert!(
        r.convergence.converged,
        "{engine_name}: {:?}",
        r.convergence
    );
    Measures::of(model, &r)
}

/// The explicit solve's deflection at 1e-3 of the load, scaled back to the full load.
fn explicit_deflection(model: &Model) -> f64 {
    let scale = 1e-3;
    let small = model.with_load_scale(scale);
    measures("native-explicit", &small, &[("tolerance", "1e-10")]).deflection_m / scale
}

#[test]
fn the_paper_beam_deflection_and_s_hold_against_the_explicit_solve_and_eq14_by_hand() {
    let model = paper();
    let exact = measures("native-implicit", &model, &[]);
    let explicit = explicit_deflection(&model);
    let rel = (explicit - exact.deflection_m) / exact.deflection_m;
    assert!(
        rel.abs() < 1e-5,
        "explicit {explicit} vs exact {}: {rel:e}",
        exact.deflection_m
    );
    // Eq. 14, S = P l^3 / (4 b h^3 delta), with the modelled dimensions of 204 x 25 x 13 balls
    // of d = 0.5 mm (paper.toml: 102 x 12.5 x 6.5 mm at R = 0.25 mm): l = 203 d = 0.1015 m
    // between the support columns, b = 25 d = 0.0125 m, h = 13 d = 0.0065 m; P = 0.98 N:
    // 0.98 x 0.1015^3 = 1.02476...e-3 N m^3; 4 x 0.0125 x 0.0065^3 = 1.373125e-8 m^4.
    let p_l3 = 0.98 * 0.1015f64.powi(3);
    let four_b_h3 = 4.0 * 0.0125 * 0.0065f64.powi(3);
    assert!((four_b_h3 / 1.373125e-8 - 1.0).abs() < 1e-12);
    let s_by_hand = p_l3 / (four_b_h3 * explicit);
    let rel_s = (exact.stiffness_eq14_pa - s_by_hand) / s_by_hand;
    eprintln!(
        "deflection: exact {:e} m, explicit {explicit:e} m ({rel:+e}); S: {:e} Pa vs {s_by_hand:e} \
         Pa by hand ({rel_s:+e})",
        exact.deflection_m, exact.stiffness_eq14_pa
    );
    let rel = rel_s;
    assert!(
        rel.abs() < 1e-5,
        "S {} Pa vs Eq. 14 by hand on the explicit deflection {s_by_hand} Pa: {rel:e}",
        exact.stiffness_eq14_pa
    );
}
