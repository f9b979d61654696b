//! The Generalized Maxwell (Maxwell-Wiechert) model, Eqs. 10-11 of the paper: an equilibrium
//! spring in parallel with any number of Maxwell arms (spring + dashpot in series).
//!
//! E(t) = E_e + sum_n E_n exp(-t / tau_n)   (Eq. 10),   tau_n = eta_n / E_n   (Eq. 11).
//!
//! Eq. 11 prints a single eta; each arm has its own dashpot, so tau_n = eta_n / E_n.

use serde::{Deserialize, Serialize};

/// One Maxwell arm: a spring E_n in series with a dashpot eta_n.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaxwellArm {
    /// Spring modulus E_n (Pa).
    pub modulus_pa: f64,
    /// Dashpot viscosity eta_n (Pa s).
    pub viscosity_pa_s: f64,
}

impl MaxwellArm {
    /// Eq. 11: relaxation time tau_n = eta_n / E_n (s).
    pub fn relaxation_time_s(&self) -> f64 {
        self.viscosity_pa_s / self.modulus_pa
    }
}

/// A Prony series of relaxation: the Generalized Maxwell model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneralizedMaxwell {
    /// The equilibrium spring E_e (Pa); zero for a fluid (what Burgers and Kelvin convert to).
    pub equilibrium_modulus_pa: f64,
    pub arms: Vec<MaxwellArm>,
}

impl GeneralizedMaxwell {
    /// Eq. 10: the relaxation modulus E(t) (Pa), t in s.
    pub fn relaxation_modulus_pa(&self, t_s: f64) -> f64 {
        self.equilibrium_modulus_pa
            + self
                .arms
                .iter()
                .map(|a| a.modulus_pa * (-t_s / a.relaxation_time_s()).exp())
                .sum::<f64>()
    }

    /// E(0) = E_e + sum E_n, the glassy modulus (Pa).
    pub fn glassy_modulus_pa(&self) -> f64 {
        self.equilibrium_modulus_pa + self.arms.iter().map(|a| a.modulus_pa).sum::<f64>()
    }

    /// The arms ordered by relaxation time, shortest first (fits return arms in any order).
    pub fn sorted(&self) -> GeneralizedMaxwell {
        let mut arms = self.arms.clone();
        arms.sort_by(|a, b| a.relaxation_time_s().total_cmp(&b.relaxation_time_s()));
        GeneralizedMaxwell {
            equilibrium_modulus_pa: self.equilibrium_modulus_pa,
            arms,
        }
    }

    /// Laplace transform of s E(s)-bar, the "operational modulus" Q(s) = E_e + sum E_n s tau_n /
    /// (1 + s tau_n) (Pa), for tests of the creep/relaxation duality s^2 E-bar(s) D-bar(s) = 1.
    pub fn operational_modulus_pa(&self, s_per_s: f64) -> f64 {
        self.equilibrium_modulus_pa
            + self
                .arms
                .iter()
                .map(|a| {
                    let st = s_per_s * a.relaxation_time_s();
                    a.modulus_pa * st / (1.0 + st)
                })
                .sum::<f64>()
    }
}
