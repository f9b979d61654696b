//! Can any bond break under the scene's static load? If not, the failure path's contact list,
//! neighbour search, slip and breakage bookkeeping model nothing, and the intact lattice's fast
//! path gives the same answer.
//!
//! The check: the exact small-strain answer (one factorization of the reduced model), every
//! bond's force and moment split over its contact and parallel parts in proportion to the parts'
//! stiffness (they share one relative displacement), each part's peak against its strength
//! (`strength::contact_bond`, `strength::parallel_bond`), times a dynamic factor of 2: the
//! explicit run applies the load at once, and a suddenly applied load overshoots its static
//! answer by at most a factor 2 (undamped, linear; damping only lowers it). The geometric effect at
//! a load that keeps the utilisation below 1/2 is far below that margin (1e-3 at the BBR load).

use crate::error::Result;
use crate::model::law;
use crate::model::spec::BondSpec;
use crate::model::stiffness::BondStiffness;
use crate::model::Model;
use serde::Serialize;

/// Largest overshoot of a suddenly applied load over its static answer.
pub const DYNAMIC_FACTOR: f64 = 2.0;

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Screen {
    /// Largest ratio of a part's static force or stress to its strength, over all bonds.
    pub peak_utilisation: f64,
    /// The bond where it occurs.
    pub bond: usize,
    pub dynamic_factor: f64,
    /// peak_utilisation x dynamic_factor < 1: no bond can break.
    pub no_bond_can_break: bool,
}

/// The check above, for a scene with strengths and a static load (no loading history).
pub fn screen(model: &Model) -> Result<Option<Screen>> {
    let (Some(strength), None) = (model.strength, model.history) else {
        return Ok(None);
    };
    let exact = crate::solver::implicit::solve(model)?;
    let ratio = |value: f64, limit: Option<f64>| limit.map_or(0.0, |l| value / l);
    let share = |part: f64, total: f64| if total > 0.0 { part / total } else { 0.0 };
    let mut peak = (0.0f64, 0usize);
    for (k, (b, f)) in model.bonds.iter().zip(&exact.bond_forces).enumerate() {
        let n = model.bond_normal(b);
        let (fn_, fs) = (f.normal_n(n), norm(f.shear_n(n)));
        let (mb, mt) = (norm(f.bending_nm(n)), f.twist_nm(n).abs());
        let total = &b.stiffness;
        let u = match model.spec {
            BondSpec::Central { .. } => ratio(fn_, strength.contact_normal_n),
            BondSpec::ParallelBond {
                alpha,
                parallel_radius,
                parallel_shear_ratio,
            } => {
                let p = super::parts::parallel_parts(
                    model,
                    b,
                    alpha,
                    parallel_radius,
                    parallel_shear_ratio,
                );
                let (c, q): (&BondStiffness, &BondStiffness) = (&p.contact, &p.parallel);
                let contact = ratio(
                    fn_ * share(c.kn_n_per_m, total.kn_n_per_m),
                    strength.contact_normal_n,
                )
                .max(ratio(
                    fs * share(c.ks_n_per_m, total.ks_n_per_m),
                    strength.contact_shear_n,
                ));
                let (sigma, tau) = super::strength::parallel_stresses(
                    &p.geometry,
                    fn_ * share(q.kn_n_per_m, total.kn_n_per_m),
                    fs * share(q.ks_n_per_m, total.ks_n_per_m),
                    mb * share(q.kb_nm_per_rad, total.kb_nm_per_rad),
                    mt * share(q.kt_nm_per_rad, total.kt_nm_per_rad),
                );
                contact
                    .max(ratio(sigma, strength.parallel_normal_pa))
                    .max(ratio(tau, strength.parallel_shear_pa))
            }
        };
        if u > peak.0 {
            peak = (u, k);
        }
    }
    Ok(Some(Screen {
        peak_utilisation: peak.0,
        bond: peak.1,
        dynamic_factor: DYNAMIC_FACTOR,
        no_bond_can_break: peak.0 * DYNAMIC_FACTOR < 1.0,
    }))
}

fn norm(v: [f64; 3]) -> f64 {
    law::dot(v, v).sqrt()
}
