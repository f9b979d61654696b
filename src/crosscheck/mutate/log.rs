//! What a wrapper did (`mutation.json` in the run directory) and why a fault was not planted:
//! what the run directories' editors report and the runner reads back.

use super::Fault;
use crate::measure::power::Term;
use crate::model::BondModel;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The log a wrapper leaves in the run directory.
pub const LOG_FILE: &str = "mutation.json";

/// Why a fault was not planted.
pub enum Skip {
    /// The run has no such term or target (e.g. a central lattice has no bending spring).
    NotApplicable(String),
    /// The files could not be read or written as expected.
    Error(String),
}

/// What a wrapper did, as `mutation.json` holds it.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Log {
    /// The engine whose run directory this is.
    pub family: Option<String>,
    pub fault: Option<Fault>,
    pub planted: bool,
    /// Why not, when the fault does not apply to this run.
    pub not_applicable: Option<String>,
    /// Why not, when planting went wrong.
    pub error: Option<String>,
    /// Each edit, in words.
    pub notes: Vec<String>,
    /// Balls in the run directory's files (fewer than the Model's on a plane problem's row).
    pub particles: Option<usize>,
    /// The particles (Model numbering) of the targeted bond or ball.
    pub target: Vec<usize>,
    /// New bond types with the ones they stand for (LAMMPS family).
    pub type_map: Vec<(String, String)>,
    /// Whether the edits of the code's answer were made.
    pub outputs_edited: bool,
}

impl Log {
    pub fn write(&self, dir: &Path) {
        // A log that cannot be written leaves the fault unaccounted for: the runner says so.
        if let Ok(text) = serde_json::to_string_pretty(self) {
            let _ = std::fs::write(dir.join(LOG_FILE), text);
        }
    }

    pub fn read(dir: &Path) -> Option<Log> {
        let text = std::fs::read_to_string(dir.join(LOG_FILE)).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// The terms of the bond model named `model` in a settings file.
pub fn model_terms(model: &str) -> Result<&'static [Term], Skip> {
    match model {
        "parallel-bond" => Ok(Term::of_model(BondModel::ParallelBond)),
        "central" => Ok(Term::of_model(BondModel::Central)),
        other => Err(Skip::Error(format!(
            "settings.json names an unknown model \"{other}\""
        ))),
    }
}
