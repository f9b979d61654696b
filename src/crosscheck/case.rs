//! One case of a cross-check suite: its scene, engines, load regime, tolerances and settings, and
//! the theory comparisons it may hold (the suite file's `[[case]]` tables, parsed by `suite`).

use crate::measure::Measure;
use crate::theory::Theory;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A theory comparison a case may hold to a tolerance: one measure against one closed form of
/// `theory::Theory`, by the name a suite uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TheoryCheck {
    /// Eq. 8, 3 P l / (2 b h^2), against sigma11 of the bottom layer.
    Eq8,
    /// Eq. 8 x n/(n+1) x the bond-force share.
    Eq8Discrete,
    EulerBernoulli,
    Timoshenko,
    TimoshenkoDiscrete,
    /// The discrete beam theory of the section (docs/BEAM_THEORY.md).
    DiscreteDeflection,
    DiscreteSigma11Bottom,
    DiscreteSigma11Top,
}

impl TheoryCheck {
    pub const ALL: [TheoryCheck; 8] = [
        TheoryCheck::Eq8,
        TheoryCheck::Eq8Discrete,
        TheoryCheck::EulerBernoulli,
        TheoryCheck::Timoshenko,
        TheoryCheck::TimoshenkoDiscrete,
        TheoryCheck::DiscreteDeflection,
        TheoryCheck::DiscreteSigma11Bottom,
        TheoryCheck::DiscreteSigma11Top,
    ];

    pub fn name(self) -> &'static str {
        match self {
            TheoryCheck::Eq8 => "eq8",
            TheoryCheck::Eq8Discrete => "eq8_discrete",
            TheoryCheck::EulerBernoulli => "euler_bernoulli",
            TheoryCheck::Timoshenko => "timoshenko",
            TheoryCheck::TimoshenkoDiscrete => "timoshenko_discrete",
            TheoryCheck::DiscreteDeflection => "discrete_deflection",
            TheoryCheck::DiscreteSigma11Bottom => "discrete_sigma11_bottom",
            TheoryCheck::DiscreteSigma11Top => "discrete_sigma11_top",
        }
    }

    pub fn parse(name: &str) -> Option<TheoryCheck> {
        TheoryCheck::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The measure it holds and the closed form's value.
    pub fn value(self, t: &Theory) -> (Measure, f64) {
        use TheoryCheck::*;
        match self {
            Eq8 => (Measure::Sigma11Bottom, t.eq8_pa),
            Eq8Discrete => (Measure::Sigma11Bottom, t.eq8_discrete_pa),
            EulerBernoulli => (Measure::Deflection, t.euler_bernoulli_m),
            Timoshenko => (Measure::Deflection, t.timoshenko_m),
            TimoshenkoDiscrete => (Measure::Deflection, t.timoshenko_discrete_m),
            DiscreteDeflection => (Measure::Deflection, t.discrete.deflection_m),
            DiscreteSigma11Bottom => (Measure::Sigma11Bottom, t.discrete.sigma11_bottom_pa),
            DiscreteSigma11Top => (Measure::Sigma11Top, t.discrete.sigma11_top_pa),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regime {
    /// Load scaled into the linear regime: every engine against the exact small-strain solve.
    Linear,
    /// The scene's full load: geometrically exact engines against each other.
    Full,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Case {
    pub id: String,
    pub scene: PathBuf,
    pub engines: Vec<String>,
    pub regime: Regime,
    /// Factor on the scene's load (1 in the full regime).
    pub load_scale: f64,
    /// Relative tolerance per measure for an engine held to its reference (typed: measures
    /// without one get a derived tolerance).
    pub tolerance: BTreeMap<Measure, f64>,
    /// Relative tolerance per theory comparison (rows without one are informational).
    pub theory: BTreeMap<TheoryCheck, f64>,
    /// Engines deliberately not run on this case, with the reason shown in the report.
    pub not_applicable: BTreeMap<String, String>,
    /// `--set` settings per engine.
    pub settings: BTreeMap<String, BTreeMap<String, String>>,
    /// Wall-clock limit per engine run (s).
    pub time_limit_s: f64,
    /// Run every engine on the full model (no plane-problem row, no symmetry reduction).
    pub full_model: bool,
    /// The native static solve whose answer the case's other engines start from where their law
    /// is total and they can be given a start (`crosscheck::warm`); None: every engine at rest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_from: Option<String>,
}
