//! The quasi-static path of the incremental parallel bond as an engine
//! (`solver::newton::incremental`): the exact static answer of native-explicit's and YADE's law
//! loaded slowly from zero, the reference those engines are held to.

use super::{Capabilities, Engine, RunOptions};
use crate::error::Result;
use crate::model::{BondModel, Model};
use crate::result::{Kinematics, ParallelLaw, RunResult};
use crate::solver::newton::incremental::{self, Settings};

/// The engine name.
pub const NAME: &str = "native-incremental";

/// The path solve of the incremental law.
pub struct Incremental;

/// Its registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: NAME,
    make: || Box::new(Incremental),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::ParallelBond, BondModel::Central],
    reduces_itself: true,
    runs_failure_scenes: false,
    uses_mpi: false,
    external: false,
    static_solve: true,
    parallel_law: Some(ParallelLaw::Incremental),
    warm_start: false,
    warm_start_rotations: false,
};

/// `--set` keys native-incremental reads.
pub const SETTINGS: &[&str] = &[
    "first_increments",
    "max_increments",
    "error_target",
    "tolerance",
    "max_iterations",
];

impl Incremental {
    /// The solver settings from `--set`, each checked against its range.
    pub fn settings(opts: &RunOptions) -> Result<Settings> {
        let s = &opts.settings;
        s.check_keys(NAME, SETTINGS)?;
        let d = Settings::default();
        Ok(Settings {
            first_increments: s.integer("first_increments", d.first_increments as u64, 1, 4096)?
                as usize,
            max_increments: s.integer("max_increments", d.max_increments as u64, 4, 65536)?
                as usize,
            error_target: s.real("error_target", d.error_target, 1e-14, 1e-3)?,
            tolerance: s.real("tolerance", d.tolerance, 1e-15, 1e-6)?,
            max_iterations: s.integer("max_iterations", d.max_iterations as u64, 1, 500)? as usize,
            reduce: !opts.full_model,
        })
    }
}

impl Engine for Incremental {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        incremental::solve(model, &Incremental::settings(opts)?, NAME)
    }
}
