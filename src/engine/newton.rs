//! The geometrically exact static solve as an engine (`solver::newton`).

use super::{Capabilities, Engine, RunOptions};
use crate::error::Result;
use crate::model::{BondModel, Model};
use crate::result::{Kinematics, ParallelLaw, RunResult};
use crate::solver::newton::{self, Settings};

/// Newton-Raphson on the total bond laws, kinematics "geometrically-exact".
pub struct Newton;

/// Its registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: newton::NAME,
    make: || Box::new(Newton),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::ParallelBond, BondModel::Central],
    reduces_itself: true,
    runs_failure_scenes: false,
    uses_mpi: false,
    external: false,
    static_solve: true,
    parallel_law: Some(ParallelLaw::Total),
    warm_start: false,
    warm_start_rotations: false,
};

/// `--set` keys native-newton reads.
pub const SETTINGS: &[&str] = &["tolerance", "increments", "max_iterations"];

impl Newton {
    /// The solver settings from `--set`, each checked against its range.
    pub fn settings(opts: &RunOptions) -> Result<Settings> {
        opts.settings.check_keys(newton::NAME, SETTINGS)?;
        let d = Settings::default();
        Ok(Settings {
            tolerance: opts.settings.real("tolerance", d.tolerance, 1e-15, 1e-3)?,
            increments: opts
                .settings
                .integer("increments", d.increments as u64, 1, 1000)?
                as usize,
            max_iterations: opts.settings.integer(
                "max_iterations",
                d.max_iterations as u64,
                1,
                200,
            )? as usize,
            reduce: !opts.full_model,
        })
    }
}

impl Engine for Newton {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        newton::solve(model, &Newton::settings(opts)?)
    }
}
