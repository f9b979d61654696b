//! The Generalized Kelvin model (Eq. 13) and its four-element case, the Burgers model (Eq. 12):
//! a spring E_1 and a dashpot eta_1 in series with Kelvin-Voigt elements (spring || dashpot).
//! Both are written as creep strains under a constant stress sigma_0:
//!
//! eps(t) / sigma_0 = D(t) = 1/E_1 + t/eta_1 + sum_{k>=2} (1/E_k) (1 - exp(-t / lambda_k)),
//! lambda_k = eta_k / E_k (the retardation time).
//!
//! The paper prints the exponent of Eqs. 12-13 as -(eta_2/E_2) t, which has units of s^2 and
//! makes a stiffer dashpot retard faster; the Kelvin-Voigt element eta eps' + E eps = sigma_0
//! integrates to (sigma_0/E)(1 - exp(-E t/eta)). This module implements that physical form,
//! exp(-t E_k / eta_k) = exp(-t / lambda_k). Eq. 13 also writes 1/E_2 and eta_2 inside the
//! sum; each element k has its own E_k and eta_k.

use serde::{Deserialize, Serialize};

/// One Kelvin-Voigt element: a spring E_k in parallel with a dashpot eta_k.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KelvinElement {
    /// Spring modulus E_k (Pa).
    pub modulus_pa: f64,
    /// Dashpot viscosity eta_k (Pa s).
    pub viscosity_pa_s: f64,
}

impl KelvinElement {
    /// Retardation time lambda_k = eta_k / E_k (s).
    pub fn retardation_time_s(&self) -> f64 {
        self.viscosity_pa_s / self.modulus_pa
    }
}

/// A creep-compliance series: the Generalized Kelvin model (Burgers with one element).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneralizedKelvin {
    /// The free spring E_1 (Pa): 1/E_1 is the instantaneous compliance.
    pub instant_modulus_pa: f64,
    /// The free dashpot eta_1 (Pa s); `None` for a solid without steady flow (what a Generalized
    /// Maxwell model with E_e > 0 converts to).
    pub flow_viscosity_pa_s: Option<f64>,
    pub elements: Vec<KelvinElement>,
}

impl GeneralizedKelvin {
    /// Eqs. 12-13 with the exponent -t E_k / eta_k: the creep compliance D(t) = eps(t)/sigma_0
    /// (1/Pa), t in s.
    pub fn creep_compliance_per_pa(&self, t_s: f64) -> f64 {
        let flow = self.flow_viscosity_pa_s.map(|eta| t_s / eta).unwrap_or(0.0);
        1.0 / self.instant_modulus_pa
            + flow
            + self
                .elements
                .iter()
                .map(|e| -(-t_s / e.retardation_time_s()).exp_m1() / e.modulus_pa)
                .sum::<f64>()
    }

    /// The elements ordered by retardation time, shortest first.
    pub fn sorted(&self) -> GeneralizedKelvin {
        let mut elements = self.elements.clone();
        elements.sort_by(|a, b| a.retardation_time_s().total_cmp(&b.retardation_time_s()));
        GeneralizedKelvin {
            instant_modulus_pa: self.instant_modulus_pa,
            flow_viscosity_pa_s: self.flow_viscosity_pa_s,
            elements,
        }
    }

    /// s D-bar(s) = 1/E_1 + 1/(eta_1 s) + sum (1/E_k) / (1 + s lambda_k) (1/Pa), the operational
    /// compliance, for tests of s^2 E-bar(s) D-bar(s) = 1.
    pub fn operational_compliance_per_pa(&self, s_per_s: f64) -> f64 {
        let flow = self
            .flow_viscosity_pa_s
            .map(|eta| 1.0 / (eta * s_per_s))
            .unwrap_or(0.0);
        1.0 / self.instant_modulus_pa
            + flow
            + self
                .elements
                .iter()
                .map(|e| 1.0 / (e.modulus_pa * (1.0 + s_per_s * e.retardation_time_s())))
                .sum::<f64>()
    }
}
