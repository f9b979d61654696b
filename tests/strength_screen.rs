//! A scene with bond strengths under a static load that cannot break any bond runs the intact
//! lattice's fast path (no contact list, no neighbour search), and gives its answer.

use bbr_dem::engine::{self, RunOptions};
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::solver::implicit;

fn model(strength: &str) -> Model {
    let s = Scene::from_toml(
        &format!(
            "[lattice]\nnx=16\nny=3\nnz=3\nspacing_m=0.0005\n[material]\nyoungs_modulus_pa=2e8\n\
             [bond]\nmodel=\"central\"\n[load]\ntotal_force_n=0.01\n{strength}"
        ),
        "t",
    )
    .unwrap();
    Model::from_scene(&s).unwrap()
}

/// The largest bond tension of the exact answer (N), computed here from its bond forces.
fn peak_tension_n(m: &Model) -> f64 {
    let r = implicit::solve(m).unwrap();
    m.bonds
        .iter()
        .zip(&r.bond_forces)
        .map(|(b, f)| f.normal_n(m.bond_normal(b)))
        .fold(0.0, f64::max)
}

#[test]
fn a_load_that_cannot_break_a_bond_runs_the_intact_lattice() {
    let plain = model("");
    let t = peak_tension_n(&plain);
    assert!(t > 0.0);
    let explicit = engine::by_name("native-explicit").unwrap();
    let opts = RunOptions::default();
    // Strength 3x the peak static tension: even a 2x dynamic overshoot cannot break a bond.
    let strong = model(&format!("[strength]\ncontact_normal_n = {:e}\n", 3.0 * t));
    let r = engine::run(explicit.as_ref(), &strong, &opts).unwrap();
    let screen = &r.info["strength_screen"];
    assert_eq!(screen["no_bond_can_break"], true);
    let u = screen["peak_utilisation"].as_f64().unwrap();
    assert!((u - 1.0 / 3.0).abs() < 1e-9, "{u}");
    assert!(r.info.get("neighbour_searches").is_none());
    // The same answer as the scene without strengths, bit for bit.
    let base = engine::run(explicit.as_ref(), &plain, &opts).unwrap();
    assert_eq!(r.displacement_m, base.displacement_m);

    // Strength 1.5x the peak: a sudden load could overshoot it, so the failure path runs.
    let weak = model(&format!("[strength]\ncontact_normal_n = {:e}\n", 1.5 * t));
    let r = engine::run(explicit.as_ref(), &weak, &opts).unwrap();
    assert!(r.info.get("strength_screen").is_none());
    assert!(
        r.info.get("neighbour_searches").is_some(),
        "{:?}",
        r.info.keys()
    );
}
