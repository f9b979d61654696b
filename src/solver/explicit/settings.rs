//! The engine's `--set key=value` settings, validated into typed values.

use crate::error::{Error, Result};
use crate::settings::SettingMap;

/// How the run reaches static equilibrium.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Damping {
    /// No damping: plain dynamics (energy-conserving; for tests and wave studies).
    None,
    /// Cundall's local non-viscous damping, as YADE's NewtonIntegrator and PFC apply it.
    Local,
    /// Mass-proportional viscous damping, a fraction of critical for the lowest bending mode.
    Viscous,
    /// FIRE, Bitzek et al., Phys. Rev. Lett. 97, 170201 (2006).
    Fire,
    /// FIRE 2.0, Guenole et al., Comput. Mater. Sci. 175, 109584 (2020).
    Fire2,
    /// Kinetic damping: undamped, velocities zeroed at each kinetic-energy peak (`kinetic.rs`).
    Kinetic,
}

impl Damping {
    pub const NAMES: [&'static str; 6] = ["none", "local", "viscous", "fire", "fire2", "kinetic"];
    pub fn name(self) -> &'static str {
        match self {
            Damping::None => "none",
            Damping::Local => "local",
            Damping::Viscous => "viscous",
            Damping::Fire => "fire",
            Damping::Fire2 => "fire2",
            Damping::Kinetic => "kinetic",
        }
    }
    fn parse(s: &str) -> Damping {
        match s {
            "none" => Damping::None,
            "local" => Damping::Local,
            "viscous" => Damping::Viscous,
            "fire" => Damping::Fire,
            "kinetic" => Damping::Kinetic,
            _ => Damping::Fire2,
        }
    }
}

/// FIRE 2.0 mixing defaults of this solver (the paper's are 0.25 and 0.99): on the 102x12x6
/// central beam they reach 1e-4 in deflection in 2,230 steps instead of 5,400.
pub const FIRE2_ALPHA_START: f64 = 0.1;
pub const FIRE2_F_ALPHA: f64 = 0.995;

/// The parallel bond's default load ramp (periods of the first mode).
pub const PARALLEL_RAMP_PERIODS: f64 = 0.5;
/// The parallel bond's default stop (|R| / |f|): at 1e-7 the deflection of the paper row was
/// 2.6e-6 short of the static answer (the slowest mode's share of the residual).
pub const PARALLEL_TOLERANCE: f64 = 1e-8;

/// Validated settings of one explicit run.
#[derive(Debug, Clone)]
pub struct Settings {
    pub damping: Damping,
    /// Cundall coefficient D of local damping (dimensionless, 0..1).
    pub local_coefficient: f64,
    /// Viscous damping as a fraction of critical for the estimated lowest mode.
    pub damping_ratio: f64,
    /// Time step given by the user (s); None: safety * the stability bound.
    pub dt_s: Option<f64>,
    /// Accept a user time step above the stability bound.
    pub force_dt: bool,
    /// Fraction of the stability bound used when no dt is given.
    pub dt_safety: f64,
    /// Stop when |unbalanced force on free DOFs| / |load| falls to this (moments over R).
    pub tolerance: f64,
    pub max_steps: u64,
    /// Scale masses and inertias so that every ball has the same stability bound (statics only).
    pub mass_scaling: bool,
    /// Steps between deflection samples in the history (doubles when the history is full).
    pub history_every: u64,
    /// Steps between energy checks for divergence.
    pub energy_every: u64,
    /// FIRE's alpha_start and f_alpha (None: the method's default).
    pub fire_alpha_start: Option<f64>,
    pub fire_f_alpha: Option<f64>,
    /// Duration of the load's ramp from zero, in periods of the first bending mode with the
    /// run's masses (0: the whole load from the first step). The ramp is smooth,
    /// t/T - sin(2 pi t/T)/(2 pi), and no convergence is declared before it ends.
    pub ramp_periods: f64,
}

impl Settings {
    pub const KEYS: [&'static str; 14] = [
        "damping",
        "local_coefficient",
        "damping_ratio",
        "dt",
        "force_dt",
        "dt_safety",
        "tolerance",
        "max_steps",
        "mass_scaling",
        "history_every",
        "energy_every",
        "fire_alpha_start",
        "fire_f_alpha",
        "ramp_periods",
    ];

    /// The settings a run of `bond_model` gets: as [`Settings::from_settings`], except that the
    /// parallel bond's defaults keep the quasi-static path of its incremental law: the load
    /// ramped over half a period of the first mode ([`PARALLEL_RAMP_PERIODS`]) and a stop at
    /// [`PARALLEL_TOLERANCE`] (a sudden load sends FIRE's path 1e-4 to 6e-4 off it in sigma11 on
    /// beams at deflection/span 2e-3 to 1e-2; docs/SOLVERS.md has the measurements). The central
    /// lattice is hyperelastic: its path does not matter.
    pub fn for_model(
        settings: &SettingMap,
        engine: &str,
        bond_model: crate::model::BondModel,
    ) -> Result<Settings> {
        let mut s = Settings::from_settings(settings, engine)?;
        if bond_model == crate::model::BondModel::ParallelBond {
            if !settings.contains_key("ramp_periods") {
                s.ramp_periods = PARALLEL_RAMP_PERIODS;
            }
            if !settings.contains_key("tolerance") {
                s.tolerance = PARALLEL_TOLERANCE;
            }
        }
        Ok(s)
    }

    /// Reads and validates `settings` for the engine called `engine`.
    pub fn from_settings(settings: &SettingMap, engine: &str) -> Result<Settings> {
        settings.check_keys(engine, &Self::KEYS)?;
        let damping = Damping::parse(&settings.choice("damping", "fire2", &Damping::NAMES)?);
        let dt_s = match settings.get("dt") {
            None => None,
            Some(_) => Some(settings.real("dt", 0.0, 1e-300, 1e3)?),
        };
        let force_dt = settings.choice("force_dt", "false", &["true", "false"])? == "true";
        if force_dt && dt_s.is_none() {
            return Err(Error::input(
                "--set",
                "force_dt",
                "force_dt=true needs a time step (accepted: together with --set dt=SECONDS)",
            ));
        }
        let max_steps = settings.integer("max_steps", 10_000_000, 1, 1_000_000_000_000)?;
        Ok(Settings {
            damping,
            local_coefficient: settings.real("local_coefficient", 0.8, 0.0, 0.99)?,
            damping_ratio: settings.real("damping_ratio", 1.0, 0.01, 100.0)?,
            dt_s,
            force_dt,
            dt_safety: settings.real("dt_safety", 0.95, 0.01, 1.0)?,
            tolerance: settings.real("tolerance", 1e-7, 1e-15, 1.0)?,
            max_steps,
            mass_scaling: settings.choice("mass_scaling", "true", &["true", "false"])? == "true",
            history_every: settings.integer("history_every", 10, 1, 1_000_000_000)?,
            energy_every: settings.integer("energy_every", 4, 1, 1_000_000)?,
            fire_alpha_start: match (settings.contains_key("fire_alpha_start"), damping) {
                (true, _) => Some(settings.real("fire_alpha_start", 0.1, 0.0, 1.0)?),
                (false, Damping::Fire2) => Some(FIRE2_ALPHA_START),
                _ => None,
            },
            fire_f_alpha: match (settings.contains_key("fire_f_alpha"), damping) {
                (true, _) => Some(settings.real("fire_f_alpha", 0.99, 0.5, 1.0)?),
                (false, Damping::Fire2) => Some(FIRE2_F_ALPHA),
                _ => None,
            },
            ramp_periods: settings.real("ramp_periods", 0.0, 0.0, 1000.0)?,
        })
    }
}
