//! The native engines: the exact small-strain solve and the explicit DEM solver.

use super::{Capabilities, Engine, RunOptions};
use crate::error::Result;
use crate::model::{BondModel, Model};
use crate::result::{Kinematics, ParallelLaw, RunResult};
use crate::solver::{explicit, failure};

/// The exact solve's registry row.
pub const IMPLICIT: Capabilities = Capabilities {
    name: "native-implicit",
    make: || Box::new(Implicit),
    kinematics: Kinematics::Linear,
    bond_models: &[BondModel::ParallelBond, BondModel::Central],
    reduces_itself: true,
    runs_failure_scenes: false,
    uses_mpi: false,
    external: false,
    static_solve: true,
    parallel_law: None,
    warm_start: false,
    warm_start_rotations: false,
};

/// The explicit solver's registry row.
pub const EXPLICIT: Capabilities = Capabilities {
    name: explicit::NAME,
    make: || Box::new(Explicit),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::ParallelBond, BondModel::Central],
    reduces_itself: false,
    runs_failure_scenes: true,
    uses_mpi: false,
    external: false,
    static_solve: false,
    parallel_law: Some(ParallelLaw::Incremental),
    warm_start: true,
    warm_start_rotations: true,
};

/// Exact static solve with a sparse Cholesky factorization (small strain).
pub struct Implicit;

impl Engine for Implicit {
    fn capabilities(&self) -> &'static Capabilities {
        &IMPLICIT
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        opts.settings.check_keys(self.name(), &[])?;
        crate::solver::implicit::solve_with(model, !opts.full_model)
    }
}

/// Explicit DEM time stepping to static equilibrium, geometrically exact (see
/// `solver::explicit`).
pub struct Explicit;

impl Engine for Explicit {
    fn capabilities(&self) -> &'static Capabilities {
        &EXPLICIT
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        if model.is_failure_scene() {
            let s = explicit::Settings::from_settings(&opts.settings, explicit::NAME)?;
            return failure::solve_as_engine(model, &s, &opts.settings, &opts.control());
        }
        let s = explicit::Settings::for_model(&opts.settings, explicit::NAME, model.bond_model)?;
        match &opts.warm_start {
            Some(w) => explicit::solve_from(
                model,
                &s,
                &opts.control(),
                explicit::Start {
                    displacement_m: &w.displacement_m,
                    rotation_rad: w.rotation_rad.as_deref(),
                },
            ),
            None => explicit::solve(model, &s, &opts.control()),
        }
    }
}
