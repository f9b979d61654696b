//! What one engine produced on one case, reduced to what the report needs.

use crate::measure::{Measure, Measures};
use crate::model::loadcase::CaseValues;
use crate::model::Model;
use crate::result::{Kinematics, Provenance, ResidualKind, RunResult};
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
    /// The load case's own quantity along the span (twist, axial displacement), where it has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub case_profile: Option<crate::measure::loadcase::CaseProfile>,
    pub converged: Option<bool>,
    pub steps: Option<u64>,
    pub residual: Option<f64>,
    /// What `residual` measures (an unbalanced force, or ESyS's distance to rest).
    #[serde(default)]
    pub residual_kind: ResidualKind,
    /// The run's own estimate of its relative error beyond the residual (native-incremental's
    /// extrapolation), if it has one.
    #[serde(default)]
    pub error_estimate: Option<f64>,
    pub wall_time_s: Option<f64>,
    /// Wall time per bond and per step (ns), for time-stepping engines.
    pub ns_per_bond_step: Option<f64>,
    /// (step, deflection in m).
    pub history: Vec<(u64, f64)>,
    pub bonds: usize,
    pub particles: usize,
    /// Where the engine's run directory was kept, if it was.
    pub run_dir: Option<String>,
    /// The code that produced the answer: the outside code's own report, bbr-dem's for the
    /// native engines; None when the run did not happen or the engine reported none.
    #[serde(default)]
    pub provenance: Option<Provenance>,
    /// A warm start (`crosscheck::warm`): where the run started; None at rest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm: Option<WarmRecord>,
    /// In a case with `warm_from`, why this engine started at rest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cold_because: Option<String>,
    /// The load case's own measures (none for three-point bending, and then not written).
    #[serde(default, skip_serializing_if = "CaseValues::is_empty")]
    pub case_measures: CaseValues,
}

/// Where a warm-started run started and what it did from there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WarmRecord {
    /// The engine whose answer it started at.
    pub from_engine: String,
    /// The code's own unbalanced force at the start over |load| (outside codes that report
    /// it): the disagreement of its law with the start's at the start, itself a check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_residual: Option<f64>,
    /// max |u_final - u_start| / max |u_final| over the balls.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moved_from_start: Option<f64>,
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
            case_profile: None,
            converged: None,
            steps: None,
            residual: None,
            residual_kind: ResidualKind::Force,
            error_estimate: None,
            wall_time_s: None,
            ns_per_bond_step: None,
            history: Vec::new(),
            bonds: 0,
            particles: 0,
            run_dir: None,
            provenance: None,
            warm: None,
            cold_because: None,
            case_measures: CaseValues::default(),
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
        // The midspan measures where the case defines them (a torsion beam's midspan deflection
        // is round-off, not a measure), Eq. 14 for three-point bending alone.
        let lc = model.load_case;
        let midspan = |v: f64| lc.has_midspan_measures().then_some(v);
        RunRecord {
            case: case.into(),
            engine: result.engine.clone(),
            status: RunStatus::Ran,
            reason: None,
            bond_model: model.bond_model.name().into(),
            kinematics: Some(result.kinematics),
            deflection_m: midspan(m.deflection_m),
            sigma11_bottom_pa: midspan(m.sigma11_bottom_pa),
            sigma11_top_pa: midspan(m.sigma11_top_pa),
            stiffness_eq14_pa: lc.is_three_point().then_some(m.stiffness_eq14_pa),
            sigma11_layers_pa: m.sigma11_layers_pa,
            layer_z_m: m.layer_z_m,
            deflection_profile: m.deflection_profile,
            case_profile: m.case_profile,
            converged: Some(result.convergence.converged),
            steps,
            residual: result.convergence.residual,
            residual_kind: result.convergence.residual_kind,
            error_estimate: result.convergence.error_estimate,
            wall_time_s: Some(wall_time_s),
            ns_per_bond_step: steps
                .filter(|&s| s > 0)
                .map(|s| wall_time_s * 1e9 / (s as f64 * stepped_bonds.max(1) as f64)),
            history: result.convergence.history.clone(),
            bonds: model.bonds.len(),
            particles: model.particles.len(),
            run_dir: result.run_dir().map(|d| d.display().to_string()),
            provenance: result.provenance.clone().or_else(|| {
                crate::engine::capabilities(&result.engine)
                    .filter(|c| !c.external)
                    .map(|_| super::provenance::native(rayon::current_num_threads()))
            }),
            warm: None,
            cold_because: None,
            case_measures: m.case,
        }
    }

    /// A measure's value.
    pub fn measure(&self, m: Measure) -> Option<f64> {
        match m {
            Measure::Deflection => self.deflection_m,
            Measure::Sigma11Bottom => self.sigma11_bottom_pa,
            Measure::Sigma11Top => self.sigma11_top_pa,
            Measure::StiffnessEq14 => self.stiffness_eq14_pa,
            m => m.of_case(&self.case_measures),
        }
    }
}
