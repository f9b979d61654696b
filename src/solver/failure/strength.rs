//! When a bond part breaks (Potyondy and Cundall 2004, Int. J. Rock Mech. Min. Sci. 41, 1329).
//!
//! - Contact bond: a point bond at the contact; it breaks in tension when its normal force
//!   (tension positive) exceeds `contact_normal_n`, in shear when the magnitude of its shear force
//!   exceeds `contact_shear_n` (both forces, N).
//! - Parallel bond: a cemented disc of radius Rbar, area A = pi Rbar^2, I = pi Rbar^4 / 4,
//!   J = pi Rbar^4 / 2 (Eqs. 5-7). The largest stresses at its periphery are
//!   sigma = F_n / A + |M_b| Rbar / I (tension positive) and tau = |F_s| / A + |M_t| Rbar / J;
//!   it breaks when sigma exceeds `parallel_normal_pa` or tau exceeds `parallel_shear_pa`.
//!
//! A strength left out never breaks that way.

use crate::model::spec::Strength;
use crate::model::stiffness::ParallelBond;
use serde::Serialize;

/// Which part of a bond broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Part {
    ContactBond,
    ParallelBond,
}

/// How it broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Normal force (contact bond) or peripheral normal stress (parallel bond).
    Tension,
    /// Shear force (contact bond) or peripheral shear stress (parallel bond).
    Shear,
}

/// A strength that was exceeded: the mode, the value that exceeded it and the strength (N for a
/// contact bond, Pa for a parallel bond).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Exceeded {
    pub mode: Mode,
    pub value: f64,
    pub strength: f64,
}

/// The contact bond's check on its normal force `normal_n` (tension positive) and shear force
/// magnitude `shear_n`. Tension is checked first: a bond over both limits breaks in tension.
pub fn contact_bond(s: &Strength, normal_n: f64, shear_n: f64) -> Option<Exceeded> {
    if let Some(limit) = s.contact_normal_n {
        if normal_n > limit {
            return Some(Exceeded {
                mode: Mode::Tension,
                value: normal_n,
                strength: limit,
            });
        }
    }
    if let Some(limit) = s.contact_shear_n {
        if shear_n > limit {
            return Some(Exceeded {
                mode: Mode::Shear,
                value: shear_n,
                strength: limit,
            });
        }
    }
    None
}

/// Peripheral stresses of a parallel bond (Pa): sigma = F_n/A + |M_b| Rbar/I and
/// tau = |F_s|/A + |M_t| Rbar/J (Potyondy and Cundall 2004, Eq. 9; geometry of Eqs. 5-7).
pub fn parallel_stresses(
    g: &ParallelBond,
    normal_n: f64,
    shear_n: f64,
    bending_nm: f64,
    twist_nm: f64,
) -> (f64, f64) {
    let sigma = normal_n / g.area_m2 + bending_nm.abs() * g.radius_m / g.inertia_m4;
    let tau = shear_n.abs() / g.area_m2 + twist_nm.abs() * g.radius_m / g.polar_m4;
    (sigma, tau)
}

/// The parallel bond's check on its peripheral stresses (tension first).
pub fn parallel_bond(s: &Strength, sigma_pa: f64, tau_pa: f64) -> Option<Exceeded> {
    if let Some(limit) = s.parallel_normal_pa {
        if sigma_pa > limit {
            return Some(Exceeded {
                mode: Mode::Tension,
                value: sigma_pa,
                strength: limit,
            });
        }
    }
    if let Some(limit) = s.parallel_shear_pa {
        if tau_pa > limit {
            return Some(Exceeded {
                mode: Mode::Shear,
                value: tau_pa,
                strength: limit,
            });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::ParallelRadius;
    use crate::model::stiffness::parallel_bond as pb;

    #[test]
    fn peripheral_stress_of_a_disc_in_bending_is_m_r_over_i() {
        let g = pb(1e8, 2e-4, 2e-4, ParallelRadius::BallRadius, 0.75);
        let r = g.radius_m;
        // Closed forms of a solid disc: A = pi r^2, I = pi r^4/4, J = pi r^4/2.
        let pi = std::f64::consts::PI;
        let (sigma, tau) = parallel_stresses(&g, 2.0, 3.0, 1e-4, 2e-4);
        let want_sigma = 2.0 / (pi * r * r) + 1e-4 * r / (pi * r.powi(4) / 4.0);
        let want_tau = 3.0 / (pi * r * r) + 2e-4 * r / (pi * r.powi(4) / 2.0);
        assert!((sigma / want_sigma - 1.0).abs() < 1e-12);
        assert!((tau / want_tau - 1.0).abs() < 1e-12);
    }

    #[test]
    fn missing_strengths_never_break_and_tension_comes_first() {
        let none = Strength::default();
        assert!(contact_bond(&none, 1e9, 1e9).is_none());
        assert!(parallel_bond(&none, 1e20, 1e20).is_none());
        let s = Strength {
            contact_normal_n: Some(1.0),
            contact_shear_n: Some(1.0),
            ..Default::default()
        };
        assert_eq!(contact_bond(&s, 2.0, 2.0).unwrap().mode, Mode::Tension);
        assert_eq!(contact_bond(&s, -5.0, 2.0).unwrap().mode, Mode::Shear);
        assert!(contact_bond(&s, 1.0, 1.0).is_none());
    }
}
