//! What an engine returns: the raw answer (displacements, rotations, bond forces) and how it was
//! reached. Measures are computed from this by the same Rust code for every engine.

use crate::model::law::BondForce;
use crate::model::symmetry::Reduction;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which kinematics produced the answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kinematics {
    /// Small strain: answer linear in the load (exact static solve).
    Linear,
    /// Current bond direction and length (explicit DEM, YADE, LIGGGHTS).
    GeometricallyExact,
}

/// Which parallel-bond law an engine runs: at full load each has its own static answer (they
/// agree in small strain), so each engine is held to the exact answer of its own law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParallelLaw {
    /// Hyperelastic: shear on the rotated initial contact points, bending and twist on the
    /// relative rotation (`solver::newton::law`; native-newton).
    Total,
    /// The shear force carried incrementally with the bond (YADE's CohFrict, PFC's parallel
    /// bond, native-explicit): path dependent; its reference is the quasi-static path
    /// (`solver::newton::incremental`; native-incremental).
    Incremental,
    /// ESyS-Particle's rotational bond.
    EsysRotational,
}

impl ParallelLaw {
    pub fn name(self) -> &'static str {
        match self {
            ParallelLaw::Total => "total",
            ParallelLaw::Incremental => "incremental",
            ParallelLaw::EsysRotational => "esys-rotational",
        }
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Convergence {
    /// Whether the engine's own criterion was met.
    pub converged: bool,
    /// Time steps or iterations taken (None for a direct solve).
    pub steps: Option<u64>,
    /// Final residual: |unbalanced force on free DOFs| / |load| (dimensionless).
    pub residual: Option<f64>,
    /// (step, midspan deflection in m) samples.
    pub history: Vec<(u64, f64)>,
    /// What the criterion was, in words.
    pub criterion: String,
    /// What `residual` measures.
    #[serde(default)]
    pub residual_kind: ResidualKind,
    /// The engine's own estimate of its answer's relative error where it has one beyond the
    /// residual (a path extrapolation's), None otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_estimate: Option<f64>,
}

/// What an engine's reported residual is: the unbalanced force (the norm a derived tolerance
/// reads through `measure::sensitivity`), or another stop measure.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResidualKind {
    /// |unbalanced force on the free DOFs| / |load|, moments over the ball radius.
    #[default]
    Force,
    /// A relative change of the displacements (ESyS's distance to rest): no force bound.
    DisplacementChange,
}

/// Exit status of a command whose answer was written but did not meet its engine's convergence
/// criterion (and the user did not accept that with `--accept-unconverged`).
pub const EXIT_NOT_CONVERGED: i32 = 3;

impl Convergence {
    /// None when the engine's criterion was met; otherwise why the answer is not a static one
    /// (the criterion, the residual and the steps), for the one rule of `cli::convergence_exit`.
    pub fn not_converged_reason(&self) -> Option<String> {
        if self.converged {
            return None;
        }
        Some(format!(
            "the engine's criterion ({}) was not met{}{}",
            if self.criterion.is_empty() {
                "not recorded"
            } else {
                self.criterion.as_str()
            },
            self.residual
                .map(|r| format!(": residual {r:.3e}"))
                .unwrap_or_default(),
            self.steps
                .map(|n| format!(" after {n} steps"))
                .unwrap_or_default()
        ))
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunResult {
    pub engine: String,
    pub kinematics: Kinematics,
    /// Per particle (m).
    pub displacement_m: Vec<[f64; 3]>,
    /// Per particle (rad), for models with rotational DOFs.
    pub rotation_rad: Option<Vec<[f64; 3]>>,
    /// Per bond, in the model's bond order.
    pub bond_forces: Vec<BondForce>,
    pub convergence: Convergence,
    /// (phase, wall seconds), in the order the phases ran.
    pub timings_s: Vec<(String, f64)>,
    /// Engine settings and statistics worth reporting (time step, damping, factor size, ...):
    /// shown in result.json, never read back by another layer (those read the typed fields).
    pub info: serde_json::Map<String, serde_json::Value>,
    /// What was solved when it was less than the whole model (mirror planes, the plane problem's
    /// row), or why the whole model was solved; None when nothing was tried.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reduction: Option<Reduced>,
    /// The run of an outside code (None for the native engines): how its loop stopped, its
    /// run directory, its wall time and its own time per bond update.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outside: Option<OutsideRun>,
    /// What produced the answer: the outside code's own version, its executable, threads and
    /// ranks (None for the native engines, whose provenance is bbr-dem's own).
    #[serde(default)]
    pub provenance: Option<Provenance>,
}

/// The code behind one run, as it reports itself: what a nightly report records per engine so
/// that two runs can be told apart by what produced them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The code's own name for itself ("YADE", "LIGGGHTS", "LAMMPS", "ESyS-Particle").
    pub code: String,
    /// The version the code printed (its banner or version call); empty when it printed none.
    pub version: String,
    /// The Debian package version of the code, when it came from a package (`dpkg-query`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub package_version: Option<String>,
    /// The absolute path of the executable (or interpreter) that ran.
    pub executable: String,
    /// Threads per process the code was given.
    pub threads: usize,
    /// MPI ranks (1 without mpirun).
    pub mpi_ranks: usize,
}

/// What an engine solved in place of the whole model, in words and counts.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Reduced {
    /// The symmetry used (mirror planes, "rows across the width (plane problem)"); empty when
    /// the whole model was solved.
    pub planes: Vec<String>,
    /// Balls solved for.
    pub representatives: usize,
    /// Bonds stepped, when the engine ran a smaller model than the one measured (the plane
    /// problem's row); None: the model's own bonds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bonds_stepped: Option<usize>,
    /// Why a reduction was not used, or how it was.
    pub notes: Vec<String>,
}

impl From<&Reduction> for Reduced {
    fn from(r: &Reduction) -> Reduced {
        Reduced {
            planes: r.planes.clone(),
            representatives: r.representatives,
            bonds_stepped: None,
            notes: r.notes.clone(),
        }
    }
}

/// How an outside code's own loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// Its convergence criterion was met.
    Converged,
    /// It ran out of steps (its `max_steps`) first.
    MaxSteps,
    /// Its residual stopped falling (a round-off floor), or its minimizer made no progress.
    Stalled,
}

impl Stop {
    /// The one place an outside code's stop decides convergence.
    pub fn converged(self) -> bool {
        self == Stop::Converged
    }
}

/// The typed record of one outside code's run, for the layers that read it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutsideRun {
    /// How its loop ended.
    pub stop: Stop,
    /// The run directory, when it was kept after a success (`--keep`, or named by the caller;
    /// a failure always keeps it and the error names it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_dir: Option<PathBuf>,
    /// Wall time of its process, start to exit (s).
    pub process_wall_s: f64,
    /// The time limit it ran under (s).
    pub time_limit_s: f64,
    /// Its own time per bond (interaction) update, from its timers over its steps and bonds
    /// (ns); None when it reported none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ns_per_bond_step: Option<f64>,
    /// Relative change of the deflection over its last chunk, for the codes whose stopping rule
    /// reads it (LIGGGHTS, LAMMPS).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_relative_change: Option<f64>,
    /// It ran in a network namespace whose only interface is loopback (every mpirun, where the
    /// system allows one).
    pub loopback_namespace: bool,
}

impl RunResult {
    /// The run directory kept after the run, if any.
    pub fn run_dir(&self) -> Option<&std::path::Path> {
        self.outside.as_ref().and_then(|o| o.run_dir.as_deref())
    }

    pub fn total_time_s(&self) -> f64 {
        self.timings_s.iter().map(|(_, t)| t).sum()
    }

    /// Every number finite? Engines call this before returning; a NaN never reaches a report.
    pub fn first_non_finite(&self) -> Option<String> {
        for (p, u) in self.displacement_m.iter().enumerate() {
            if u.iter().any(|v| !v.is_finite()) {
                return Some(format!("displacement of particle {p}"));
            }
        }
        if let Some(rot) = &self.rotation_rad {
            for (p, r) in rot.iter().enumerate() {
                if r.iter().any(|v| !v.is_finite()) {
                    return Some(format!("rotation of particle {p}"));
                }
            }
        }
        for (b, f) in self.bond_forces.iter().enumerate() {
            if f.force_on_i_n
                .iter()
                .chain(&f.moment_on_i_nm)
                .any(|v| !v.is_finite())
            {
                return Some(format!("force of bond {b}"));
            }
        }
        None
    }
}

/// Wall-clock phases.
#[derive(Default)]
pub struct Timer {
    phases: Vec<(String, f64)>,
    last: Option<std::time::Instant>,
}

impl Timer {
    pub fn start() -> Self {
        Timer {
            phases: Vec::new(),
            last: Some(std::time::Instant::now()),
        }
    }
    /// Ends the current phase under `name` and starts the next.
    pub fn lap(&mut self, name: &str) {
        let now = std::time::Instant::now();
        let t = self.last.map(|l| (now - l).as_secs_f64()).unwrap_or(0.0);
        self.phases.push((name.to_string(), t));
        self.last = Some(now);
    }
    pub fn into_phases(self) -> Vec<(String, f64)> {
        self.phases
    }
}
