//! The README's headline figures for the paper beam (compare/scenes/paper.toml, native-implicit):
//! midspan deflection 2.8808e-4 m and S = 259.1 MPa, each held to a value that does not come from
//! this code's own output of the same computation.
//!
//! - S: Eq. 14 evaluated by hand below from the README's deflection and the modelled dimensions.
//! - The deflection: a second method on the same reduced problem, the explicit solver (FIRE 2.0
//!   on the plane problem's one row, 2,652 balls) at 1e-3 of the load, scaled back by 1e3. Its
//!   distance from the small-strain answer is the geometric effect at that load (about 1.1e-3 x
//!   1e-3 = 1.1e-6, odd in the load) plus its convergence (residual 1e-10 of the load): it is held
//!   to 1e-5, which both stay far below and which still resolves the README's five digits.

use bbr_dem::engine::{self, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use std::path::Path;

const README_DEFLECTION_M: f64 = 2.8808e-4;
const README_S_PA: f64 = 259.1e6;

fn paper() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/paper.toml");
    Model::from_scene(&Scene::load(&path).unwrap()).unwrap()
}

fn deflection(engine_name: &str, model: &Model, settings: &[(&str, &str)]) -> f64 {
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
    Measures::of(model, &r).deflection_m
}

#[test]
fn s_of_the_paper_beam_is_eq14_by_hand() {
    // Eq. 14, S = P l^3 / (4 b h^3 delta), with the modelled dimensions of 204 x 25 x 13 balls
    // of d = 0.5 mm: l = 203 d = 0.1015 m between the support columns, b = 25 d = 0.0125 m,
    // h = 13 d = 0.0065 m; P = 0.98 N:
    // 0.98 x 0.1015^3 = 1.0247652e-3; 4 x 0.0125 x 0.0065^3 = 1.373125e-8;
    // S = 1.0247652e-3 / (1.373125e-8 x 2.8808e-4 m) = 2.59063e8 Pa.
    let by_hand = 1.0247652e-3 / (1.373125e-8 * README_DEFLECTION_M);
    assert!((by_hand - README_S_PA).abs() < 0.05e6, "{by_hand}");
    let model = paper();
    let m = Measures::of(
        &model,
        &engine::run(
            engine::by_name("native-implicit").unwrap().as_ref(),
            &model,
            &RunOptions::default(),
        )
        .unwrap(),
    );
    // The code's S is Eq. 14 of its own deflection: the same figure to the README's digits.
    assert!(
        (m.stiffness_eq14_pa - README_S_PA).abs() < 0.05e6,
        "{}",
        m.stiffness_eq14_pa
    );
}

#[test]
fn the_paper_beam_deflection_holds_against_the_explicit_solve_of_the_same_problem() {
    let model = paper();
    let exact = deflection("native-implicit", &model, &[]);
    // The README's five digits.
    assert!((exact - README_DEFLECTION_M).abs() < 0.5e-8, "{exact}");
    let scale = 1e-3;
    let small = model.with_load_scale(scale);
    let explicit = deflection("native-explicit", &small, &[("tolerance", "1e-10")]) / scale;
    let rel = (explicit - exact) / exact;
    assert!(
        rel.abs() < 1e-5,
        "explicit {explicit} vs exact {exact}: {rel:e}"
    );
    assert!((explicit - README_DEFLECTION_M).abs() < 0.5e-8 + 1e-5 * exact);
}
