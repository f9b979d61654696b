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
}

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
        })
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
