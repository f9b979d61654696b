//! Loading to failure: slip, bond breakage and new contacts in the explicit solver.
//!
//! The explicit engine hands a scene here when it has bond strengths or a loading history
//! (`applies`); every other scene keeps the fixed bond families of `explicit` and pays nothing.
//! Here every bond is a `contact::Contact` of a general list, evaluated by the explicit kernel's
//! bond law part by part (contact bond, parallel bond); the update is `explicit::integrate`.
//!
//! One step: forces of every contact at the current positions; each intact part checked against
//! its strength (`strength`): a part over its strength breaks at this step and the contact is
//! evaluated again without it (a broken contact bond leaves a frictional contact while the balls
//! touch); the load of the history (`history`) at this time; the update. The neighbour search
//! (`cells`, a Verlet list with a skin) runs only when some bond can break, at the start and
//! whenever a ball has moved more than half the skin since the last search.
//!
//! Energy bookkeeping (J): work of the load W = sum of P dDelta (trapezoid, P the total load and
//! Delta the mean downward displacement of the load balls), stored energy of the contacts,
//! kinetic energy of the free DOFs (half step), and the dissipated work of damping (the force
//! m dv/dt - F the update added, times the step), of slip (Coulomb cap times sliding) and of
//! breakage (the energy a part held when it broke). W = stored + kinetic + dissipated up to the
//! leapfrog's O(dt) discretisation, reported as `balance_relative`.

pub mod cells;
pub mod contact;
pub mod history;
mod parts;
pub mod screen;
mod stepper;
pub mod strength;

use crate::error::{Error, Result};
use crate::model::Model;
use crate::result::{RunResult, Timer};
use crate::settings::SettingMap;
use crate::solver::explicit::integrate::Rule;
use crate::solver::explicit::{self, Damping, Progress, Settings, StepPlan};
use serde::Serialize;
use std::time::Instant;
use stepper::Stepper;

/// Whether `model` takes this path: it has bond strengths or a loading history.
pub fn applies(model: &Model) -> bool {
    model.is_failure_scene()
}

/// Settings of a failure run beyond the explicit solver's.
pub const EXTRA_KEYS: [&str; 5] = [
    "skin",
    "stop_below_peak",
    "samples",
    "start_periods",
    "stop_after_breaks",
];

/// Validated settings of a failure run.
#[derive(Debug, Clone)]
pub struct FailureSettings {
    /// The explicit solver's settings, with this path's defaults: local damping, dt_safety 0.5
    /// (new contacts stiffen the balls beyond the intact lattice's bound), physical masses.
    pub base: Settings,
    /// Neighbour-search skin as a fraction of the largest ball diameter.
    pub skin_fraction: f64,
    /// After the peak, end once the load has fallen below this fraction of it (0: never).
    pub stop_below_peak: f64,
    /// Most load-deflection samples kept (break steps are always kept).
    pub samples: u64,
    /// Displacement control: the drive speeds up from rest over this many periods of the
    /// estimated lowest bending mode (a sudden start sends a wave through the beam).
    pub start_periods: f64,
    /// End once this many bond parts have broken (0: never; 1 for first-break cross-checks).
    pub stop_after_breaks: u64,
}

impl FailureSettings {
    pub fn from_settings(settings: &SettingMap) -> Result<FailureSettings> {
        let mut keys: Vec<&str> = Settings::KEYS.to_vec();
        keys.extend(EXTRA_KEYS);
        settings.check_keys("bbr-dem fail", &keys)?;
        let mut base_settings = settings.clone();
        base_settings.retain(|k| !EXTRA_KEYS.contains(&k));
        let mut base = Settings::from_settings(&base_settings, explicit::NAME)?;
        let given = |k: &str| settings.contains_key(k);
        if !given("damping") {
            base.damping = Damping::Local;
        }
        if matches!(
            base.damping,
            Damping::Fire | Damping::Fire2 | Damping::Kinetic
        ) {
            return Err(Error::input(
                "--set",
                "damping",
                "FIRE and kinetic damping reset the velocities, which has no meaning under a \
                 loading history (accepted for failure runs: local, viscous, none)",
            ));
        }
        if !given("dt_safety") {
            base.dt_safety = 0.5;
        }
        if !given("mass_scaling") {
            base.mass_scaling = false;
        }
        Ok(FailureSettings {
            base,
            skin_fraction: settings.real("skin", 0.2, 0.01, 0.4)?,
            stop_below_peak: settings.real("stop_below_peak", 0.0, 0.0, 0.99)?,
            samples: settings.integer("samples", 2000, 10, 10_000_000)?,
            start_periods: settings.real("start_periods", 2.0, 0.0, 1e3)?,
            stop_after_breaks: settings.integer("stop_after_breaks", 0, 0, 1_000_000_000)?,
        })
    }
}

/// One point of the load-deflection curve.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CurvePoint {
    pub step: u64,
    pub time_s: f64,
    /// Total downward load at the load balls (N): applied (force control) or their reaction
    /// (displacement control).
    pub load_n: f64,
    /// Mean downward displacement of the load balls (m).
    pub load_point_displacement_m: f64,
    /// Midspan deflection (m), mean downward displacement of the bottom midspan balls.
    pub deflection_m: f64,
    /// Bond parts broken so far.
    pub broken_parts: usize,
    pub kinetic_j: f64,
    pub work_of_load_j: f64,
    pub stored_j: f64,
    pub dissipated_j: f64,
}

/// One bond part that broke.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BreakEvent {
    pub step: u64,
    pub time_s: f64,
    /// Index into the model's bonds.
    pub bond: usize,
    pub i: usize,
    pub j: usize,
    pub part: strength::Part,
    pub mode: strength::Mode,
    /// The force (N, contact bond) or stress (Pa, parallel bond) that exceeded the strength.
    pub value: f64,
    pub strength: f64,
    /// Contact point at the break (m, current configuration).
    pub position_m: [f64; 3],
    /// The same point in the undeformed beam (m): where on the lattice the bond sits.
    pub reference_position_m: [f64; 3],
    /// Total load at that step (N) and the midspan deflection (m).
    pub load_n: f64,
    pub deflection_m: f64,
    /// Energy the part held, lost at the break (J).
    pub released_j: f64,
}

/// The energy terms at the end of a run (J).
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct Energy {
    pub work_of_load_j: f64,
    pub stored_j: f64,
    pub kinetic_j: f64,
    pub dissipated_damping_j: f64,
    pub dissipated_slip_j: f64,
    pub dissipated_breakage_j: f64,
    pub dissipated_j: f64,
    /// (W - stored - kinetic - dissipated) / max(|W|, largest term).
    pub balance_relative: f64,
}

impl Energy {
    fn close(&mut self) {
        self.dissipated_j =
            self.dissipated_damping_j + self.dissipated_slip_j + self.dissipated_breakage_j;
        let gap = self.work_of_load_j - self.stored_j - self.kinetic_j - self.dissipated_j;
        let scale = self
            .work_of_load_j
            .abs()
            .max(self.stored_j.abs())
            .max(self.dissipated_j.abs());
        self.balance_relative = if scale > 0.0 { gap / scale } else { 0.0 };
    }
}

/// The peak of the load-deflection curve.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct Peak {
    pub load_n: f64,
    pub deflection_m: f64,
    pub load_point_displacement_m: f64,
    pub step: u64,
}

/// Cost of the neighbour search.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct SearchStats {
    pub searches: u64,
    pub seconds: f64,
    pub contacts_made: u64,
    pub skin_m: f64,
}

/// Everything a failure run gives.
#[derive(Debug, Clone)]
pub struct FailureRun {
    pub curve: Vec<CurvePoint>,
    pub breaks: Vec<BreakEvent>,
    pub peak: Peak,
    pub energy: Energy,
    pub search: SearchStats,
    /// Why the run ended, in words.
    pub stop: String,
    pub steps: u64,
    pub dt_s: f64,
    /// The final state, in the engines' format.
    pub result: RunResult,
}

/// The explicit engine's entry for failure scenes: the final state. A static load that cannot
/// break any bond (`screen`) is the intact lattice's problem, solved by the explicit solver with
/// its settings `s` (model only what a scene needs); otherwise the failure path runs with
/// `settings` read as a failure run's.
pub fn solve_as_engine(
    model: &Model,
    s: &Settings,
    settings: &SettingMap,
    ctl: &crate::solver::Control,
) -> Result<RunResult> {
    if let Some(screen) = screen::screen(model)? {
        if screen.no_bond_can_break {
            let intact = Model {
                strength: None,
                ..model.clone()
            };
            let mut r = explicit::solve(&intact, s, ctl)?;
            r.info.insert(
                "strength_screen".into(),
                serde_json::to_value(screen).unwrap_or_default(),
            );
            return Ok(r);
        }
    }
    let fs = FailureSettings::from_settings(settings)?;
    Ok(run(model, &fs, ctl)?.result)
}

/// The start-up time of a displacement drive (s): `start_periods` periods of the estimated
/// lowest bending mode (0 where the supports define none).
pub fn drive_start_s(fs: &FailureSettings, plan: &explicit::StepPlan) -> f64 {
    fs.start_periods
        * plan
            .omega1_rad_s
            .map_or(0.0, |w| 2.0 * std::f64::consts::PI / w)
}

/// The update rule of the failure path's damping (FIRE resets velocities: no meaning here).
pub(super) fn damping_rule(s: &Settings, plan: &StepPlan, dt: f64) -> Result<Rule> {
    Ok(match s.damping {
        Damping::None => Rule::Linear {
            keep: 1.0,
            gain: dt,
            back: 0.0,
        },
        Damping::Local => Rule::Local {
            coefficient: s.local_coefficient,
        },
        Damping::Viscous => {
            let w = plan.omega1_rad_s.ok_or_else(|| {
                Error::input(
                    "--set",
                    "damping",
                    "viscous damping needs the lowest bending frequency, which this scene's \
                     supports do not define (accepted here: local, none)",
                )
            })?;
            let half = s.damping_ratio * w * dt;
            Rule::Linear {
                keep: (1.0 - half) / (1.0 + half),
                gain: dt / (1.0 + half),
                back: 0.0,
            }
        }
        Damping::Fire | Damping::Fire2 | Damping::Kinetic => {
            return Err(Error::input(
                "--set",
                "damping",
                "FIRE and kinetic damping are not available for failure runs (accepted: local, viscous, none)",
            ))
        }
    })
}

/// Runs `model` through its loading history with slip and breakage.
pub fn run(
    model: &Model,
    fs: &FailureSettings,
    ctl: &crate::solver::Control,
) -> Result<FailureRun> {
    // On a pool worker, as the explicit solver's time loop (see `explicit::solve_observed`).
    rayon::scope(|_| run_in_pool(model, fs, ctl))
}

fn run_in_pool(
    model: &Model,
    fs: &FailureSettings,
    ctl: &crate::solver::Control,
) -> Result<FailureRun> {
    let mut timer = Timer::start();
    let mut stepper = Stepper::new(model, fs)?;
    timer.lap("setup");
    let bar = Progress::new(ctl.progress, stepper.expected_steps());
    let start = Instant::now();
    let stop = loop {
        stepper.search_neighbours();
        let (pass, point) = stepper.force_pass()?;
        let mut end = stepper.end_reason(&pass);
        if end.is_none() && stepper.step.is_multiple_of(256) {
            let elapsed = start.elapsed().as_secs_f64();
            if elapsed > ctl.time_limit_s {
                end = Some(format!(
                    "stopped at the time limit ({} s)",
                    ctl.time_limit_s
                ));
            }
            bar.tick_with(elapsed, stepper.step, || {
                format!(
                    "load {:.4e} N, deflection {:.3e} m, {} broken",
                    pass.load_n,
                    pass.deflection_m,
                    stepper.broken_parts()
                )
            });
        }
        if let Some(e) = end {
            stepper.keep_last(&pass, point);
            break e;
        }
        stepper.update();
    };
    bar.finish();
    timer.lap("time stepping");
    stepper.finish(stop, timer)
}

#[cfg(test)]
mod tests;
