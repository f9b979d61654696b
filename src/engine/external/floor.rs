//! The round-off floor of an outside code's residual: it computes bond forces from absolute
//! coordinates, so a residual below this cannot be reached at a given load.

use crate::model::Model;

/// Rough floor of the relative residual that double-precision absolute coordinates allow: each
/// bond force k (r - r0) carries an error of about k eps |x|max, and these add up at random over
/// the balls. Measured residuals at the floor were 0.2-2 times this.
pub fn residual_floor_estimate(model: &Model, load_norm_n: f64) -> f64 {
    let xmax = model
        .particles
        .iter()
        .flat_map(|p| p.position_m)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let mut ksum = vec![0.0; model.particles.len()];
    for b in &model.bonds {
        ksum[b.i] += b.stiffness.kn_n_per_m;
        ksum[b.j] += b.stiffness.kn_n_per_m;
    }
    let noise = 0.5 * f64::EPSILON * xmax * ksum.iter().map(|k| k * k).sum::<f64>().sqrt();
    noise / load_norm_n.max(f64::MIN_POSITIVE)
}
