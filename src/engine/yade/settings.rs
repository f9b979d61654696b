//! The `--set` settings of a YADE run.

use super::*;

/// How the driver brings the beam to rest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Scheme {
    /// Cundall local damping of YADE's NewtonIntegrator (coefficient `damping`).
    Local,
    /// Kinetic damping: undamped, every velocity zeroed at each peak of the kinetic energy (done
    /// in the driver; native-explicit's `damping=kinetic` is the same scheme).
    Kinetic,
}

impl Scheme {
    pub const NAMES: [&'static str; 2] = ["local", "kinetic"];
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Local => "local",
            Scheme::Kinetic => "kinetic",
        }
    }
}

/// Solver settings of one YADE run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settings {
    /// Local or kinetic damping.
    pub scheme: Scheme,
    /// Masses and inertias scaled as native-explicit's `mass_scaling` (every ball the same
    /// stability bound; the static answer does not depend on them).
    pub mass_scaling: bool,
    /// Stop when |unbalanced force on free DOFs| / |load| (moments over R) falls to this.
    pub tolerance: f64,
    /// Give up (not converged) after this many time steps.
    pub max_steps: u64,
    /// Cundall local damping coefficient D of YADE's NewtonIntegrator (scheme local only).
    pub damping: f64,
    /// Time step as a fraction of the bound in [`stable_time_step_s`].
    pub dt_safety: f64,
    /// Steps between two residual checks (and history samples). Under kinetic damping the
    /// residual swings between restarts, so a check every 200 steps met the tolerance up to
    /// ~3,000 steps after native-explicit (which checks every step) on the same path (paper
    /// row: 18,401 against 15,447); a check costs about one step's time.
    pub check_interval: u64,
    /// OpenMP threads of YADE (OMP_NUM_THREADS).
    pub threads: u64,
    /// The load's smooth ramp from zero, in periods of the first bending mode with the run's
    /// masses (native-explicit's `ramp_periods`); 0 applies it at once. No convergence is
    /// declared before it ends.
    pub ramp_periods: f64,
}

/// The parallel bond's default ramp (periods of the first mode with the run's masses): a sudden
/// load sends the incremental law's answer off its quasi-static path (kinetic damping: -2.2e-6 in
/// deflection and -1.4e-5 in sigma11 on compare/scenes/beams/beam_a.toml, 0.8 and 0.2 of the
/// law's path-dependent part there); ramped over one period it ends 0.09 and 0.06 of that part
/// away, over half a period 0.24 in deflection (docs/SOLVERS.md).
pub const PARALLEL_RAMP_PERIODS: f64 = 1.0;

/// A tolerance below this many times the residual's round-off floor at the run's load
/// (`external::floor`, measured at 0.2-2 times the estimate) is raised to it: the run could only
/// stall there, at a residual that depends on the CPU's rounding.
pub const FLOOR_FACTOR: f64 = 4.0;

impl Default for Settings {
    fn default() -> Self {
        Settings {
            scheme: Scheme::Kinetic,
            mass_scaling: true,
            tolerance: 1e-8,
            max_steps: 5_000_000,
            damping: 0.8,
            dt_safety: 0.95,
            check_interval: 50,
            threads: 1,
            ramp_periods: 0.0,
        }
    }
}

impl Settings {
    /// Reads and validates `--set` values; every rejection names the key and the accepted range.
    pub fn from_options(opts: &RunOptions) -> Result<Settings> {
        opts.settings.check_keys(ENGINE, SETTING_KEYS)?;
        let d = Settings::default();
        let scheme = match opts
            .settings
            .choice("scheme", d.scheme.name(), &Scheme::NAMES)?
            .as_str()
        {
            "local" => Scheme::Local,
            _ => Scheme::Kinetic,
        };
        let mass_scaling = opts.settings.choice(
            "mass_scaling",
            if d.mass_scaling { "true" } else { "false" },
            &["true", "false"],
        )? == "true";
        Ok(Settings {
            scheme,
            mass_scaling,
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
            ramp_periods: opts
                .settings
                .real("ramp_periods", d.ramp_periods, 0.0, 1000.0)?,
        })
    }

    /// The settings of a run of `model`: as `from_options`, with the parallel bond's default
    /// ramp ([`PARALLEL_RAMP_PERIODS`]) where none is given.
    pub fn for_model(opts: &RunOptions, model: &Model) -> Result<Settings> {
        let mut s = Settings::from_options(opts)?;
        if model.bond_model == BondModel::ParallelBond
            && !opts.settings.contains_key("ramp_periods")
        {
            s.ramp_periods = PARALLEL_RAMP_PERIODS;
        }
        Ok(s)
    }

    /// The local damping coefficient the integrator applies: D for the local scheme, 0 for the
    /// kinetic one (it runs undamped between its restarts).
    pub fn integrator_damping(&self) -> f64 {
        match self.scheme {
            Scheme::Local => self.damping,
            Scheme::Kinetic => 0.0,
        }
    }
}
