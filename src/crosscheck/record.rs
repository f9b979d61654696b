//! What one engine produced on one case, reduced to what the report needs.

use crate::measure::Measures;
use crate::model::Model;
use crate::result::{Kinematics, RunResult};
use crate::theory::Theory;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunStatus {
    Ran,
    /// The engine was asked to run and could not: a failure, with its reason.
    Failed,
    /// The suite says why this engine does not run this case (e.g. no rotational bond).
    NotApplicable,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    pub case: String,
    pub engine: String,
    pub status: RunStatus,
    pub reason: Option<String>,
    /// The bond model of the scene (the model the engine ran when it ran).
    pub bond_model: String,
    pub kinematics: Option<Kinematics>,
    pub deflection_m: Option<f64>,
    pub sigma11_bottom_pa: Option<f64>,
    pub sigma11_top_pa: Option<f64>,
    pub stiffness_eq14_pa: Option<f64>,
    pub sigma11_layers_pa: Vec<f64>,
    pub layer_z_m: Vec<f64>,
    pub deflection_profile: Vec<(f64, f64)>,
    pub converged: Option<bool>,
    pub steps: Option<u64>,
    pub residual: Option<f64>,
    pub wall_time_s: Option<f64>,
    /// Wall time per bond and per step (ns), for time-stepping engines.
    pub ns_per_bond_step: Option<f64>,
    /// (step, deflection in m).
    pub history: Vec<(u64, f64)>,
    pub bonds: usize,
    pub particles: usize,
    /// Where the engine's run directory was kept, if it was.
    pub run_dir: Option<String>,
}

impl RunRecord {
    pub fn not_run(
        case: &str,
        engine: &str,
        bond_model: &str,
        status: RunStatus,
        reason: String,
    ) -> RunRecord {
        RunRecord {
            case: case.into(),
            engine: engine.into(),
            status,
            reason: Some(reason),
            bond_model: bond_model.into(),
            kinematics: None,
            deflection_m: None,
            sigma11_bottom_pa: None,
            sigma11_top_pa: None,
            stiffness_eq14_pa: None,
            sigma11_layers_pa: Vec::new(),
            layer_z_m: Vec::new(),
            deflection_profile: Vec::new(),
            converged: None,
            steps: None,
            residual: None,
            wall_time_s: None,
            ns_per_bond_step: None,
            history: Vec::new(),
            bonds: 0,
            particles: 0,
            run_dir: None,
        }
    }

    pub fn ran(case: &str, model: &Model, result: &RunResult, wall_time_s: f64) -> RunRecord {
        let m = Measures::of(model, result);
        let steps = result.convergence.steps;
        // A reduced run (the plane problem's row) steps fewer bonds than the model has.
        let stepped_bonds = result
            .reduction
            .as_ref()
            .and_then(|r| r.bonds_stepped)
            .unwrap_or(model.bonds.len());
        RunRecord {
            case: case.into(),
            engine: result.engine.clone(),
            status: RunStatus::Ran,
            reason: None,
            bond_model: model.bond_model.name().into(),
            kinematics: Some(result.kinematics),
            deflection_m: Some(m.deflection_m),
            sigma11_bottom_pa: Some(m.sigma11_bottom_pa),
            sigma11_top_pa: Some(m.sigma11_top_pa),
            stiffness_eq14_pa: Some(m.stiffness_eq14_pa),
            sigma11_layers_pa: m.sigma11_layers_pa,
            layer_z_m: m.layer_z_m,
            deflection_profile: m.deflection_profile,
            converged: Some(result.convergence.converged),
            steps,
            residual: result.convergence.residual,
            wall_time_s: Some(wall_time_s),
            ns_per_bond_step: steps
                .filter(|&s| s > 0)
                .map(|s| wall_time_s * 1e9 / (s as f64 * stepped_bonds.max(1) as f64)),
            history: result.convergence.history.clone(),
            bonds: model.bonds.len(),
            particles: model.particles.len(),
            run_dir: result.run_dir().map(|d| d.display().to_string()),
        }
    }

    /// A measure by the name a tolerance uses.
    pub fn measure(&self, name: &str) -> Option<f64> {
        match name {
            "deflection" => self.deflection_m,
            "sigma11_bottom" => self.sigma11_bottom_pa,
            "sigma11_top" => self.sigma11_top_pa,
            "stiffness_eq14" => self.stiffness_eq14_pa,
            _ => None,
        }
    }
}

/// The theory values a record is held against, by the names a suite uses.
pub fn theory_value(t: &Theory, name: &str) -> Option<(&'static str, f64)> {
    Some(match name {
        "eq8" => ("sigma11_bottom", t.eq8_pa),
        "eq8_discrete" => ("sigma11_bottom", t.eq8_discrete_pa),
        "euler_bernoulli" => ("deflection", t.euler_bernoulli_m),
        "timoshenko" => ("deflection", t.timoshenko_m),
        "timoshenko_discrete" => ("deflection", t.timoshenko_discrete_m),
        "discrete_deflection" => ("deflection", t.discrete.deflection_m),
        "discrete_sigma11_bottom" => ("sigma11_bottom", t.discrete.sigma11_bottom_pa),
        "discrete_sigma11_top" => ("sigma11_top", t.discrete.sigma11_top_pa),
        _ => return None,
    })
}
