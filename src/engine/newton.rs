//! The geometrically exact static solve as an engine (`solver::newton`).

use super::{Engine, RunOptions};
use crate::error::Result;
use crate::model::Model;
use crate::result::RunResult;
use crate::solver::newton::{self, Settings};

/// Newton-Raphson on the total bond laws, kinematics "geometrically-exact".
pub struct Newton;

/// `--set` keys native-newton reads.
pub const SETTINGS: &[&str] = &["tolerance", "increments", "max_iterations"];

impl Newton {
    /// The solver settings from `--set`, each checked against its range.
    pub fn settings(opts: &RunOptions) -> Result<Settings> {
        opts.check_setting_keys(newton::NAME, SETTINGS)?;
        let d = Settings::default();
        Ok(Settings {
            tolerance: opts.setting_f64("tolerance", d.tolerance, 1e-15, 1e-3)?,
            increments: whole(opts, "increments", d.increments, 1000)?,
            max_iterations: whole(opts, "max_iterations", d.max_iterations, 200)?,
            reduce: !opts.full_model,
        })
    }
}

impl Engine for Newton {
    fn name(&self) -> &'static str {
        newton::NAME
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        newton::solve(model, &Newton::settings(opts)?)
    }
    fn reduces_itself(&self) -> bool {
        true
    }
}

/// A whole-number setting in [1, hi].
fn whole(opts: &RunOptions, key: &str, default: usize, hi: usize) -> Result<usize> {
    let v = opts.setting_f64(key, default as f64, 1.0, hi as f64)?;
    if v.fract() != 0.0 {
        return Err(crate::error::Error::input(
            "--set",
            key,
            format!("{v} is not a whole number (accepted: 1 <= {key} <= {hi})"),
        ));
    }
    Ok(v as usize)
}
