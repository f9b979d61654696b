//! The native engines: the exact small-strain solve.

use super::{Engine, RunOptions};
use crate::error::Result;
use crate::model::Model;
use crate::result::RunResult;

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
        opts.check_setting_keys(self.name(), &[])?;
        crate::solver::implicit::solve_with(model, !opts.full_model)
    }
}
