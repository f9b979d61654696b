//! The `--set` settings of a YADE run.

use super::*;

/// Solver settings of one YADE run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settings {
    /// Stop when |unbalanced force on free DOFs| / |load| (moments over R) falls to this.
    pub tolerance: f64,
    /// Give up (not converged) after this many time steps.
    pub max_steps: u64,
    /// Cundall local damping coefficient D of YADE's NewtonIntegrator.
    pub damping: f64,
    /// Time step as a fraction of the bound in [`stable_time_step_s`].
    pub dt_safety: f64,
    /// Steps between two residual checks (and history samples).
    pub check_interval: u64,
    /// OpenMP threads of YADE (OMP_NUM_THREADS).
    pub threads: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            tolerance: 1e-8,
            max_steps: 5_000_000,
            damping: 0.8,
            dt_safety: 0.95,
            check_interval: 200,
            threads: 1,
        }
    }
}

impl Settings {
    /// Reads and validates `--set` values; every rejection names the key and the accepted range.
    pub fn from_options(opts: &RunOptions) -> Result<Settings> {
        opts.settings.check_keys(ENGINE, SETTING_KEYS)?;
        let d = Settings::default();
        Ok(Settings {
            tolerance: opts.settings.real("tolerance", d.tolerance, 1e-15, 1e-1)?,
            max_steps: opts
                .settings
                .integer("max_steps", d.max_steps, 1, 1_000_000_000)?,
            damping: opts.settings.real("damping", d.damping, 0.0, 0.99)?,
            dt_safety: opts.settings.real("dt_safety", d.dt_safety, 1e-3, 4.0)?,
            check_interval: opts.settings.integer(
                "check_interval",
                d.check_interval,
                1,
                1_000_000,
            )?,
            threads: opts.settings.integer("threads", d.threads, 1, 256)?,
        })
    }
}
