//! The native engines: the exact small-strain solve and the explicit DEM solver.

use super::{Engine, RunOptions};
use crate::error::Result;
use crate::model::Model;
use crate::result::RunResult;
use crate::solver::{explicit, failure};

/// Exact static solve with a sparse Cholesky factorization (small strain).
pub struct Implicit;

impl Engine for Implicit {
    fn name(&self) -> &'static str {
        "native-implicit"
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        opts.settings.check_keys(self.name(), &[])?;
        crate::solver::implicit::solve_with(model, !opts.full_model)
    }
    fn reduces_itself(&self) -> bool {
        true
    }
}

/// Explicit DEM time stepping to static equilibrium, geometrically exact (see
/// `solver::explicit`).
pub struct Explicit;

impl Engine for Explicit {
    fn name(&self) -> &'static str {
        explicit::NAME
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        let s = explicit::Settings::from_settings(&opts.settings, explicit::NAME)?;
        if model.is_failure_scene() {
            return failure::solve_as_engine(model, &s, &opts.settings, &opts.control());
        }
        explicit::solve(model, &s, &opts.control())
    }
}
