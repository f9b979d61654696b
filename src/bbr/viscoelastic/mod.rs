//! Linear viscoelastic models of asphalt binder (Eqs. 10-13): relaxation modulus E(t) and creep
//! compliance D(t) in SI units, the exact conversion between the two, Table 2's parameter sets,
//! and the JSON form `fit` writes and `bbr` reads.
//!
//! - [`GeneralizedMaxwell`]: a Prony series of relaxation (Eqs. 10-11), any number of arms.
//! - [`GeneralizedKelvin`]: a creep series (Eq. 13), with Burgers (Eq. 12) as its one-element case.
//!
//! Every model has both functions: the other one comes from [`convert`] (partial fractions).

pub mod convert;
pub mod kelvin;
pub mod maxwell;
pub mod presets;

pub use kelvin::{GeneralizedKelvin, KelvinElement};
pub use maxwell::{GeneralizedMaxwell, MaxwellArm};

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A linear viscoelastic material in whichever form it was given (fitted or from Table 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Viscoelastic {
    /// Relaxation form, Eqs. 10-11.
    GeneralizedMaxwell(GeneralizedMaxwell),
    /// Creep form, Eqs. 12-13 (Burgers = one Kelvin-Voigt element).
    GeneralizedKelvin(GeneralizedKelvin),
}

impl Viscoelastic {
    /// The relaxation modulus as a Prony series (converted exactly for a Kelvin model).
    pub fn relaxation_series(&self) -> GeneralizedMaxwell {
        match self {
            Viscoelastic::GeneralizedMaxwell(m) => m.sorted(),
            Viscoelastic::GeneralizedKelvin(k) => convert::kelvin_to_maxwell(k).sorted(),
        }
    }

    /// The creep compliance as a Kelvin series (converted exactly for a Maxwell model).
    pub fn compliance_series(&self) -> GeneralizedKelvin {
        match self {
            Viscoelastic::GeneralizedMaxwell(m) => convert::maxwell_to_kelvin(m).sorted(),
            Viscoelastic::GeneralizedKelvin(k) => k.sorted(),
        }
    }

    /// The function a BBR stiffness curve S(t) is fitted with, in the paper's practice: the
    /// relaxation modulus E(t) of Eq. 10 for a Maxwell model, and sigma_0 / eps(t) = 1 / D(t)
    /// of Eqs. 12-13 for the creep models (Pa). For a homogeneous beam S(t) is exactly 1/D(t)
    /// (correspondence principle), so fitting E(t) to S(t) treats a creep stiffness as a
    /// relaxation modulus; `bbr` reports the size of that difference.
    pub fn bbr_stiffness_pa(&self, t_s: f64) -> f64 {
        match self {
            Viscoelastic::GeneralizedMaxwell(m) => m.relaxation_modulus_pa(t_s),
            Viscoelastic::GeneralizedKelvin(k) => 1.0 / k.creep_compliance_per_pa(t_s),
        }
    }

    /// The same material with arms (elements) ordered by time, shortest first.
    pub fn sorted(&self) -> Viscoelastic {
        match self {
            Viscoelastic::GeneralizedMaxwell(m) => Viscoelastic::GeneralizedMaxwell(m.sorted()),
            Viscoelastic::GeneralizedKelvin(k) => Viscoelastic::GeneralizedKelvin(k.sorted()),
        }
    }

    /// Short name of the form: "generalized-maxwell" or "generalized-kelvin".
    pub fn kind(&self) -> &'static str {
        match self {
            Viscoelastic::GeneralizedMaxwell(_) => "generalized-maxwell",
            Viscoelastic::GeneralizedKelvin(_) => "generalized-kelvin",
        }
    }

    /// Parameters as (name, value in SI, unit), named and ordered as in Table 2: for a Maxwell
    /// model E_1 is the equilibrium spring E_e and arm n is (E_{n+1}, eta_{n+1}); for a Kelvin
    /// model E_1, eta_1 are the free spring and dashpot and element k is (E_{k+1}, eta_{k+1}).
    pub fn parameters(&self) -> Vec<(String, f64, &'static str)> {
        let mut v = Vec::new();
        match self {
            Viscoelastic::GeneralizedMaxwell(m) => {
                v.push(("E_1".to_string(), m.equilibrium_modulus_pa, "Pa"));
                for (n, a) in m.arms.iter().enumerate() {
                    v.push((format!("E_{}", n + 2), a.modulus_pa, "Pa"));
                }
                for (n, a) in m.arms.iter().enumerate() {
                    v.push((format!("eta_{}", n + 2), a.viscosity_pa_s, "Pa s"));
                }
            }
            Viscoelastic::GeneralizedKelvin(k) => {
                v.push(("E_1".to_string(), k.instant_modulus_pa, "Pa"));
                for (n, e) in k.elements.iter().enumerate() {
                    v.push((format!("E_{}", n + 2), e.modulus_pa, "Pa"));
                }
                if let Some(eta) = k.flow_viscosity_pa_s {
                    v.push(("eta_1".to_string(), eta, "Pa s"));
                }
                for (n, e) in k.elements.iter().enumerate() {
                    v.push((format!("eta_{}", n + 2), e.viscosity_pa_s, "Pa s"));
                }
            }
        }
        v
    }

    /// Every modulus and viscosity finite and > 0 (E_e >= 0); `file` names the source in errors.
    pub fn validate(&self, file: &str) -> Result<()> {
        let positive = |v: f64, field: String, unit: &str| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::input(
                    file,
                    field,
                    format!("{v} is out of range (accepted: finite > 0 {unit})"),
                ))
            }
        };
        match self {
            Viscoelastic::GeneralizedMaxwell(m) => {
                let e = m.equilibrium_modulus_pa;
                if !e.is_finite() || e < 0.0 {
                    return Err(Error::input(
                        file,
                        "model.equilibrium_modulus_pa",
                        format!("{e} is out of range (accepted: finite >= 0 Pa)"),
                    ));
                }
                if m.arms.is_empty() && e == 0.0 {
                    return Err(Error::input(
                        file,
                        "model.arms",
                        "a model with no arm needs equilibrium_modulus_pa > 0",
                    ));
                }
                for (n, a) in m.arms.iter().enumerate() {
                    positive(a.modulus_pa, format!("model.arms[{n}].modulus_pa"), "Pa")?;
                    positive(
                        a.viscosity_pa_s,
                        format!("model.arms[{n}].viscosity_pa_s"),
                        "Pa s",
                    )?;
                }
            }
            Viscoelastic::GeneralizedKelvin(k) => {
                positive(
                    k.instant_modulus_pa,
                    "model.instant_modulus_pa".into(),
                    "Pa",
                )?;
                if let Some(eta) = k.flow_viscosity_pa_s {
                    positive(eta, "model.flow_viscosity_pa_s".into(), "Pa s")?;
                }
                for (n, e) in k.elements.iter().enumerate() {
                    positive(
                        e.modulus_pa,
                        format!("model.elements[{n}].modulus_pa"),
                        "Pa",
                    )?;
                    positive(
                        e.viscosity_pa_s,
                        format!("model.elements[{n}].viscosity_pa_s"),
                        "Pa s",
                    )?;
                }
            }
        }
        Ok(())
    }
}

/// A material with the name it is reported under: the file `fit` writes, `bbr --model` reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedMaterial {
    pub name: String,
    /// Where the parameters come from (free text).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    pub model: Viscoelastic,
}

impl NamedMaterial {
    /// A Table 2 preset by name, or a JSON file of this form.
    pub fn from_preset_or_file(spec: &str) -> Result<NamedMaterial> {
        if let Some(p) = presets::by_name(spec) {
            return Ok(p);
        }
        let path = Path::new(spec);
        if !path.exists() {
            return Err(Error::input(
                "--model",
                "model",
                format!(
                    "\"{spec}\" is neither a preset nor a file (accepted: {} or a JSON file written by `bbr-dem fit`)",
                    presets::NAMES.join(", ")
                ),
            ));
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_json(&text, &path.display().to_string())
    }

    pub fn from_json(text: &str, file: &str) -> Result<NamedMaterial> {
        let m: NamedMaterial = serde_json::from_str(text).map_err(|e| {
            Error::input(
                file,
                "(json)",
                format!("{e} (accepted: {{\"name\": ..., \"model\": {{\"kind\": \"generalized-maxwell\" | \"generalized-kelvin\", ...}}}})"),
            )
        })?;
        m.model.validate(file)?;
        Ok(m)
    }
}

#[cfg(test)]
mod tests;
