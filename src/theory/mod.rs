//! Closed forms the measures are held against: the paper's Eq. 8 and Eq. 14, Euler-Bernoulli and
//! Timoshenko beams with the lattice's homogenised moduli, and the discrete-layer corrections.
//!
//! All use the modelled dimensions: span l between the support columns, b = ny d, h = nz d.

pub mod discrete;
pub mod loadcase;
pub mod periodic;

use crate::model::Model;
use serde::{Deserialize, Serialize};

/// Shear correction factor of a rectangular section.
pub const TIMOSHENKO_KAPPA: f64 = 5.0 / 6.0;

/// Eq. 8: midspan bending stress of a three-point beam, sigma11 = 3 P l / (2 b h^2) (Pa).
pub fn eq8_sigma11_pa(load_n: f64, span_m: f64, width_m: f64, height_m: f64) -> f64 {
    3.0 * load_n * span_m / (2.0 * width_m * height_m * height_m)
}

/// Eq. 14: BBR stiffness S(t) = P l^3 / (4 b h^3 delta(t)) (Pa).
pub fn stiffness_eq14_pa(
    load_n: f64,
    span_m: f64,
    width_m: f64,
    height_m: f64,
    deflection_m: f64,
) -> f64 {
    load_n * span_m.powi(3) / (4.0 * width_m * height_m.powi(3) * deflection_m)
}

/// Inverse of Eq. 14: the deflection at which a beam of stiffness S is read (m).
pub fn deflection_eq14_m(
    load_n: f64,
    span_m: f64,
    width_m: f64,
    height_m: f64,
    stiffness_pa: f64,
) -> f64 {
    load_n * span_m.powi(3) / (4.0 * width_m * height_m.powi(3) * stiffness_pa)
}

/// Euler-Bernoulli midspan deflection P l^3 / (48 E I) (m).
pub fn euler_bernoulli_m(load_n: f64, span_m: f64, e_pa: f64, inertia_m4: f64) -> f64 {
    load_n * span_m.powi(3) / (48.0 * e_pa * inertia_m4)
}

/// Timoshenko's shear term P l / (4 kappa G A) (m), added to the bending deflection.
pub fn timoshenko_shear_m(load_n: f64, span_m: f64, g_pa: f64, area_m2: f64) -> f64 {
    load_n * span_m / (4.0 * TIMOSHENKO_KAPPA * g_pa * area_m2)
}

/// Second moment of n discrete layers of pitch d over height h = n d: I (1 - 1/n^2).
pub fn discrete_inertia_factor(layers: usize) -> f64 {
    1.0 - 1.0 / (layers as f64).powi(2)
}

/// Stress at the outer layer of ball centres in pure bending, relative to Eq. 8: n / (n + 1).
pub fn discrete_stress_factor(layers: usize) -> f64 {
    let n = layers as f64;
    n / (n + 1.0)
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Theory {
    pub load_n: f64,
    pub span_m: f64,
    pub width_m: f64,
    pub height_m: f64,
    pub layers: usize,
    /// Homogenised modulus along the beam axis (Pa).
    pub e_x_pa: f64,
    /// Homogenised shear modulus (Pa).
    pub g_pa: f64,
    pub eq8_pa: f64,
    /// Eq. 8 * n/(n+1) * force_share: the outer-layer stress of a lattice of n layers.
    pub eq8_discrete_pa: f64,
    /// n / (n + 1).
    pub discrete_stress_factor: f64,
    /// 1 - 1/n^2.
    pub discrete_inertia_factor: f64,
    /// Bending rigidity of the bond springs alone, sum of KB d over the bonds of a section
    /// (N m^2): the couple stress of the parallel-bond lattice, zero for central springs.
    pub bond_bending_rigidity_nm2: f64,
    /// Share of the bending moment the bond forces carry:
    /// E_x I (1 - 1/n^2) / (E_x I (1 - 1/n^2) + sum KB d).
    pub force_share: f64,
    pub euler_bernoulli_m: f64,
    pub timoshenko_m: f64,
    /// With I (1 - 1/n^2).
    pub euler_bernoulli_discrete_m: f64,
    pub timoshenko_discrete_m: f64,
    /// The discrete beam theory of the section (`theory::discrete`, docs/BEAM_THEORY.md).
    #[serde(default)]
    pub discrete: crate::theory::discrete::DiscreteBeam,
}

impl Theory {
    pub fn of(model: &Model) -> Theory {
        let b = model.beam;
        let p = model.total_load_n;
        let h = model.homogenised;
        let inertia = b.width_m * b.height_m.powi(3) / 12.0;
        let fi = discrete_inertia_factor(b.layers);
        let eb = euler_bernoulli_m(p, b.span_m, h.e_x_pa, inertia);
        let rot = bond_bending_rigidity_nm2(model);
        let ei_forces = h.e_x_pa * inertia * fi;
        let force_share = ei_forces / (ei_forces + rot);
        // P l^3 / (48 (E I_lattice + sum KB d)); a one-layer beam (I_lattice = 0) bends by KB alone.
        let eb_d = euler_bernoulli_m(p, b.span_m, 1.0, ei_forces + rot);
        let shear = if h.g_pa > 0.0 {
            timoshenko_shear_m(p, b.span_m, h.g_pa, b.width_m * b.height_m)
        } else {
            f64::INFINITY
        };
        let eq8 = eq8_sigma11_pa(p, b.span_m, b.width_m, b.height_m);
        let fs = discrete_stress_factor(b.layers);
        Theory {
            load_n: p,
            span_m: b.span_m,
            width_m: b.width_m,
            height_m: b.height_m,
            layers: b.layers,
            e_x_pa: h.e_x_pa,
            g_pa: h.g_pa,
            eq8_pa: eq8,
            eq8_discrete_pa: eq8 * fs * force_share,
            discrete_stress_factor: fs,
            discrete_inertia_factor: fi,
            bond_bending_rigidity_nm2: rot,
            force_share,
            euler_bernoulli_m: eb,
            timoshenko_m: eb + shear,
            euler_bernoulli_discrete_m: eb_d,
            timoshenko_discrete_m: eb_d + shear,
            discrete: crate::theory::discrete::DiscreteBeam::of(model),
        }
    }

    /// Eq. 14 applied to a deflection of this beam.
    pub fn stiffness_eq14_pa(&self, deflection_m: f64) -> f64 {
        stiffness_eq14_pa(
            self.load_n,
            self.span_m,
            self.width_m,
            self.height_m,
            deflection_m,
        )
    }
}

/// Bending rigidity contributed by the bonds' bending springs at the midspan section: each
/// axis bond across it turns by kappa d under curvature kappa and carries KB kappa d, so the
/// section's moment gains kappa * sum(KB d).
pub fn bond_bending_rigidity_nm2(model: &Model) -> f64 {
    section_axis_sum(model, |k| k.kb_nm_per_rad)
}

/// Twisting rigidity of the bonds' twisting springs at the midspan section: each axis bond
/// across it turns by phi d about its axis under a twist rate phi and carries KT phi d, so the
/// section's torque gains phi * sum(KT d) (N m^2).
pub fn twisting_rigidity_nm2(model: &Model) -> f64 {
    section_axis_sum(model, |k| k.kt_nm_per_rad)
}

/// sum over the axis bonds across the midspan section of (their share of it) x `spring` x d.
fn section_axis_sum(
    model: &Model,
    spring: impl Fn(&crate::model::stiffness::BondStiffness) -> f64,
) -> f64 {
    model
        .groups
        .section
        .iter()
        .filter(|s| model.bonds[s.bond].kind == crate::model::lattice::BondKind::Axis)
        .map(|s| {
            let b = &model.bonds[s.bond];
            let weight: f64 = s.shares.iter().map(|(_, w)| w).sum();
            weight * spring(&b.stiffness) * b.rest_length_m
        })
        .sum()
}

/// (measured - expected) / expected.
pub fn relative_error(measured: f64, expected: f64) -> f64 {
    (measured - expected) / expected
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn paper_numbers() {
        // The paper: 2.8e5 Pa from Eq. 8 for P = 0.98 N, l = 102 mm, b = 12.5 mm, h = 6.5 mm.
        let s = eq8_sigma11_pa(0.98, 0.102, 0.0125, 0.0065);
        assert!((s - 2.8e5).abs() < 0.05e5, "{s}");
        // 13 layers: the outer layer of centres sees 13/14 of it, the paper's 2.6e5 Pa.
        assert!((s * discrete_stress_factor(13) - 2.6e5).abs() < 0.05e5);
    }

    #[test]
    fn eq14_inverts_euler_bernoulli() {
        // For an Euler-Bernoulli beam Eq. 14 returns E exactly.
        let (p, l, b, h, e): (f64, f64, f64, f64, f64) = (0.98, 0.1, 0.0125, 0.0065, 2e8);
        let d = euler_bernoulli_m(p, l, e, b * h.powi(3) / 12.0);
        assert_relative_eq!(stiffness_eq14_pa(p, l, b, h, d), e, max_relative = 1e-14);
        assert_relative_eq!(deflection_eq14_m(p, l, b, h, e), d, max_relative = 1e-14);
    }

    #[test]
    fn discrete_factors_from_layer_sums() {
        // Sum of z_k^2 over n layers of pitch 1 centred at 0, against h^3/12 with h = n.
        for n in [2usize, 5, 13] {
            let s: f64 = (0..n)
                .map(|k| (k as f64 - (n as f64 - 1.0) / 2.0).powi(2))
                .sum();
            assert_relative_eq!(
                s,
                (n as f64).powi(3) / 12.0 * discrete_inertia_factor(n),
                max_relative = 1e-12
            );
            // outer stress: M z_out / I_lattice relative to M (h/2) / I
            let z_out = (n as f64 - 1.0) / 2.0;
            let ratio = (z_out / s) / ((n as f64 / 2.0) / ((n as f64).powi(3) / 12.0));
            assert_relative_eq!(ratio, discrete_stress_factor(n), max_relative = 1e-12);
        }
    }
}
