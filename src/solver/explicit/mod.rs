//! The explicit DEM solver (`native-explicit`): time stepping of translations and rotations to
//! static equilibrium, with the geometrically exact bond laws of YADE's CohFrict model and
//! LIGGGHTS's harmonic bonds (see `kernel`).
//!
//! One step: the force pass (`forces`) evaluates every bond at the current configuration and
//! sums forces and moments on the balls; the run checks convergence and divergence; the update
//! pass (`integrate`) advances velocities (at half steps) and positions by leapfrog with the
//! chosen damping; orientations are unit quaternions turned by each step's rotation vector.
//!
//! Time step: safety * 2 / sqrt(lambda), lambda a safe bound on the highest eigenvalue of
//! M^-1 K including the rotational DOFs (`stiffness`); local damping divides it by sqrt(1 + D)
//! since it can amplify forces by (1 + D). Static runs scale the masses (`mass_scaling`) so that
//! every ball has the same bound.

mod fire;
mod forces;
pub(crate) mod integrate;
pub(crate) mod kernel;
mod kinetic;
mod lane;
mod layout;
mod settings;
mod shared;
pub(crate) mod state;

pub use settings::{Damping, Settings};

/// The vector unit the force pass runs on here: "avx512", "avx2" or "baseline" (figures
/// differ by about 2.5x between the last two).
pub fn vector_unit() -> &'static str {
    shared::VectorUnit::detect().name()
}

use crate::error::{Error, Result};
use crate::model::law::BondForce;
use crate::model::modes::{bound as stiffness, first as mode};
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use crate::solver::Control;
use fire::Fire;
use forces::{Advance, Forces, Wants};
use integrate::Rule;
use kernel::{bonded_slot, BondedConst, BondedIn};
use kinetic::Kinetic;
use layout::{Layout, GHOST};
use state::{State, Statics};
use std::time::Instant;

/// Engine name.
pub const NAME: &str = "native-explicit";

/// Runs without a progress bar for this long (s).
const QUIET_S: f64 = 2.0;

/// Divergence: the bonds' and balls' energy exceeds this multiple of the largest work the loads
/// have done. A stable run from rest stays near 1 (a few times 1 for the half-step kinetic
/// energy of the highest modes); an unstable mode grows it geometrically.
const ENERGY_GROWTH_LIMIT: f64 = 100.0;

/// Most samples kept in the deflection history (the interval doubles beyond).
const HISTORY_MAX: usize = 4096;

/// The stable step and the masses of a run.
#[derive(Debug, Clone)]
pub struct StepPlan {
    pub dt_s: f64,
    /// The stability bound for this damping (s).
    pub dt_limit_s: f64,
    pub bound: stiffness::Bound,
    pub mass: Vec<f64>,
    pub inertia: Vec<f64>,
    /// Lowest bending frequency estimate with these masses (rad/s).
    pub omega1_rad_s: Option<f64>,
}

/// Masses, stability bound and time step of `model` under `s`; refuses a user step above the
/// bound unless forced.
pub fn plan(model: &Model, s: &Settings) -> Result<StepPlan> {
    let k = stiffness::NodeStiffness::of(model);
    let mass0: Vec<f64> = model.particles.iter().map(|p| p.mass_kg).collect();
    let inertia0: Vec<f64> = model.particles.iter().map(|p| p.inertia_kg_m2).collect();
    let (mass, inertia) = if s.mass_scaling {
        stiffness::scaled_masses(model, &k, &mass0, &inertia0)
    } else {
        (mass0, inertia0)
    };
    let bound = stiffness::bound(model, &k, &mass, &inertia);
    let damping_factor = if s.damping == Damping::Local {
        1.0 / (1.0 + s.local_coefficient).sqrt()
    } else {
        1.0
    };
    let dt_limit_s = bound.dt_critical_s * damping_factor;
    let dt_s = match s.dt_s {
        Some(dt) => {
            if dt > dt_limit_s && !s.force_dt {
                return Err(Error::input(
                    "--set",
                    "dt",
                    format!(
                        "{dt:e} s is above the stability bound of this scene ({dt_limit_s:e} s, set by {}{}) \
                         (accepted: 0 < dt <= {dt_limit_s:e}, or force_dt=true to run anyway)",
                        bound.limiting_dof,
                        if damping_factor < 1.0 {
                            ", divided by sqrt(1 + D) for local damping"
                        } else {
                            ""
                        }
                    ),
                ));
            }
            dt
        }
        None => s.dt_safety * dt_limit_s,
    };
    if !dt_s.is_finite() {
        return Err(Error::input(
            "--set",
            "dt",
            "the scene has no stiffness to bound the step: give one (accepted: --set dt=SECONDS)",
        ));
    }
    let omega1_rad_s = mode::lowest_bending_omega(model, &mass, &inertia);
    Ok(StepPlan {
        dt_s,
        dt_limit_s,
        bound,
        mass,
        inertia,
        omega1_rad_s,
    })
}

/// Solves `model` to static equilibrium (or runs it for max_steps with damping=none). A scene
/// whose bonds can break or whose load follows a history is `solver::failure`'s, and refused.
pub fn solve(model: &Model, s: &Settings, ctl: &Control) -> Result<RunResult> {
    // On a pool worker: see `solve_observed`.
    rayon::scope(|_| solve_in_pool(model, s, ctl, None))
}

/// What an observer sees after every force pass.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub step: u64,
    /// Midspan deflection (m).
    pub deflection_m: f64,
    /// Residual |unbalanced force on free DOFs| / |load|.
    pub residual: f64,
    /// Kinetic energy at the half step before (J), with the masses in use.
    pub kinetic_half_j: f64,
    /// Potential energy of the bonds (J), on energy steps (`energy_every`).
    pub potential_j: Option<f64>,
    /// Work of the loads, sum f.u (J).
    pub work_j: f64,
}

/// As `solve_with`, calling `observer` after every force pass (benchmarks use it to find when
/// the deflection reached a tolerance, tests to follow the energy).
pub fn solve_observed(
    model: &Model,
    s: &Settings,
    ctl: &Control,
    observer: &mut (dyn FnMut(&Sample) + Send),
) -> Result<RunResult> {
    // The time loop runs on a worker of the pool, so that its parallel passes start there: a
    // pass started from outside the pool wakes a worker and puts the caller to sleep, twice per
    // pass, which cost 20 % of the run on a one-thread pool on this machine (perf).
    rayon::scope(|_| solve_in_pool(model, s, ctl, Some(observer)))
}

/// The solve; without an observer the kinetic energy is summed only on the steps that read it.
fn solve_in_pool(
    model: &Model,
    s: &Settings,
    ctl: &Control,
    mut observer: Option<&mut (dyn FnMut(&Sample) + Send)>,
) -> Result<RunResult> {
    // Only scenes that can break or load in time take the failure solver's general contact
    // list (`solver::failure`); the intact static lattice keeps the fixed bond families below.
    if model.is_failure_scene() {
        return Err(Error::Engine {
            engine: NAME.into(),
            message: "this scene has bond strengths or a loading history: the failure solver \
                      (`solver::failure`, `bbr-dem fail`) runs it, not the static time loop"
                .into(),
            run_dir: None,
        });
    }
    crate::solver::constraints::check_rigid_modes(model)?;
    // Time stepping a mechanism drifts without end: refuse it before the first step.
    crate::solver::constraints::check_mechanism(model)?;
    let mut timer = Timer::start();
    let rotations = model.bond_model == BondModel::ParallelBond;
    let plan = plan(model, s)?;
    let layout = Layout::of(model)?;
    let n = model.particles.len();
    let mut statics = Statics::of(model, plan.mass.clone(), plan.inertia.clone());
    let ramp_s = ramp_duration_s(model, s, &plan)?;
    let threads = rayon::current_num_threads();
    let mut forces = Forces::new(layout, n, rotations, threads);
    let mut st = State::at_rest(n, rotations);
    timer.lap("setup");

    let dt = plan.dt_s;
    // Viscous damping follows the lowest mode: the Ritz estimate at first, then the Rayleigh
    // quotient of the current displacement once it is lower (both bound omega_1^2 from above,
    // and the displacement tends to the static shape, close to the first mode).
    let mut omega_viscous = match (s.damping, plan.omega1_rad_s) {
        (Damping::Viscous, Some(w)) => w,
        (Damping::Viscous, None) => {
            return Err(Error::Engine {
                engine: NAME.into(),
                message: "viscous damping needs the lowest bending frequency, which this scene's \
                          supports do not define (use damping=fire2 or local)"
                    .into(),
                run_dir: None,
            })
        }
        _ => 0.0,
    };
    let mut fire = matches!(s.damping, Damping::Fire | Damping::Fire2).then(|| {
        let lambda = (2.0 / plan.dt_limit_s).powi(2);
        Fire::new(
            s.damping == Damping::Fire2,
            dt,
            lambda,
            (dt / plan.dt_limit_s).min(1.0),
            s.fire_alpha_start,
            s.fire_f_alpha,
        )
    });
    let mut kinetic_damping = (s.damping == Damping::Kinetic).then(|| Kinetic::new(dt));
    let load_norm = statics.load_norm2.sqrt();
    // The residual is |unbalanced force| / |load|: a load whose square under- or overflows f64
    // would make it 0 ("converged after 0 steps") or NaN, so such a load is refused here.
    let loaded = model.loads.iter().any(|(_, f)| f.iter().any(|&c| c != 0.0));
    if loaded && !statics.load_norm2.is_normal() {
        return Err(Error::Numerical(format!(
            "the load's norm squared ({:e} N^2) is outside f64's normal range: the residual \
             |unbalanced force| / |load| cannot be formed (scale the load into 1e-9..1e6 N)",
            statics.load_norm2
        )));
    }
    let deflection_of = |st: &State| -> f64 {
        let g = &model.groups.deflection;
        if g.is_empty() {
            0.0
        } else {
            -g.iter().map(|&p| st.u[2][p]).sum::<f64>() / g.len() as f64
        }
    };

    let start = Instant::now();
    let bar = Progress::new(ctl.progress, s.max_steps);
    let mut history: Vec<(u64, f64)> = Vec::new();
    let mut every = s.history_every;
    let mut mv2_half = 0.0;
    let mut work_max: f64 = 0.0;
    let mut residual;
    let wants = Wants {
        power: fire.is_some(),
        rayleigh: s.damping == Damping::Viscous,
    };
    let mut step: u64 = 0;
    let mut time_s = 0.0;
    let stop: &str;
    // The update decided at the end of one iteration is made by the next force pass, ahead of
    // the law (see `Forces::compute`).
    let mut pending: Option<Advance> = None;
    loop {
        let energy = step.is_multiple_of(s.energy_every);
        statics.load_factor = ramp_factor(time_s, ramp_s);
        let sums = forces.compute(&mut st, &statics, energy, wants, pending.take());
        if step > 0 {
            mv2_half = sums.mv2;
        }
        residual = if load_norm > 0.0 {
            sums.res2.sqrt() / load_norm
        } else {
            sums.res2.sqrt()
        };
        let deflection = deflection_of(&st);
        let work: f64 = model
            .loads
            .iter()
            .map(|&(p, f)| f[0] * st.u[0][p] + f[1] * st.u[1][p] + f[2] * st.u[2][p])
            .sum();
        if let Some(o) = observer.as_mut() {
            o(&Sample {
                step,
                deflection_m: deflection,
                residual,
                kinetic_half_j: 0.5 * mv2_half,
                potential_j: energy.then_some(sums.pe),
                work_j: work,
            });
        }
        if step.is_multiple_of(every) {
            history.push((step, deflection));
            if history.len() >= HISTORY_MAX {
                history = history.into_iter().step_by(2).collect();
                every *= 2;
            }
        }
        if !residual.is_finite() || !deflection.is_finite() {
            return Err(diverged(
                model,
                s,
                &plan,
                step,
                "a force or displacement is no longer finite",
            ));
        }
        if energy {
            work_max = work_max.max(work.abs());
            let e = 0.5 * mv2_half + sums.pe;
            if !e.is_finite() || e > ENERGY_GROWTH_LIMIT * work_max {
                return Err(diverged(
                    model,
                    s,
                    &plan,
                    step,
                    &format!(
                        "the energy of the balls and bonds ({e:.3e} J) grew past {ENERGY_GROWTH_LIMIT} times \
                         the largest work of the loads ({work_max:.3e} J)"
                    ),
                ));
            }
        }
        if residual <= s.tolerance && s.damping != Damping::None && time_s >= ramp_s {
            stop = "converged";
            break;
        }
        if step >= s.max_steps {
            stop = "max_steps";
            break;
        }
        if step.is_multiple_of(256) {
            let elapsed = start.elapsed().as_secs_f64();
            if elapsed > ctl.time_limit_s {
                stop = "time_limit";
                break;
            }
            bar.tick(elapsed, step, residual);
        }
        if s.damping == Damping::Viscous && sums.mu2 > 0.0 {
            let rq = (work - sums.uf) / sums.mu2;
            if rq > 0.0 && rq.is_finite() {
                omega_viscous = omega_viscous.min(rq.sqrt());
            }
        }
        let viscous_rate = 2.0 * s.damping_ratio * omega_viscous;
        let (h, rule) = match s.damping {
            Damping::None => (
                dt,
                Rule::Linear {
                    keep: 1.0,
                    gain: dt,
                    back: 0.0,
                },
            ),
            Damping::Viscous => {
                let half = 0.5 * viscous_rate * dt;
                (
                    dt,
                    Rule::Linear {
                        keep: (1.0 - half) / (1.0 + half),
                        gain: dt / (1.0 + half),
                        back: 0.0,
                    },
                )
            }
            Damping::Local => (
                dt,
                Rule::Local {
                    coefficient: s.local_coefficient,
                },
            ),
            Damping::Fire | Damping::Fire2 => fire
                .as_mut()
                .expect("FIRE state")
                // The velocities are those the last update left, whose m v^2 it summed.
                .step(sums.fv, sums.f2m, mv2_half),
            Damping::Kinetic => kinetic_damping
                .as_mut()
                .expect("kinetic damping state")
                .step(mv2_half),
        };
        // The kinetic energy of the new velocities is read by FIRE, by the energy check of the
        // next pass and by an observer.
        let kinetic = observer.is_some()
            || fire.is_some()
            || kinetic_damping.is_some()
            || (step + 1).is_multiple_of(s.energy_every);
        pending = Some(Advance {
            dt: h,
            rule,
            kinetic,
        });
        time_s += h;
        step += 1;
    }
    bar.finish();
    timer.lap("time stepping");
    if history.last().map(|h| h.0) != Some(step) {
        history.push((step, deflection_of(&st)));
    }

    let bond_forces = bond_forces(model, &forces, &st);
    let rotation_rad = rotations.then(|| (0..n).map(|p| st.rotation_vector(p)).collect());
    timer.lap("bond forces");
    let converged = stop == "converged";
    let mut criterion = format!(
        "|unbalanced force on free DOFs| / |load| (moments / R) <= {:e}",
        s.tolerance
    );
    match stop {
        "max_steps" => criterion.push_str(&format!("; stopped at max_steps = {}", s.max_steps)),
        "time_limit" => criterion.push_str(&format!(
            "; stopped at the time limit ({} s)",
            ctl.time_limit_s
        )),
        _ => {}
    }
    if s.damping == Damping::None {
        criterion = format!(
            "undamped dynamics for {} steps (no convergence test)",
            s.max_steps
        );
    }
    let mut info = serde_json::Map::new();
    info.insert("damping".into(), s.damping.name().into());
    info.insert("dt_s".into(), dt.into());
    info.insert("dt_limit_s".into(), plan.dt_limit_s.into());
    info.insert(
        "stability_bound".into(),
        serde_json::to_value(&plan.bound).unwrap_or_default(),
    );
    info.insert("mass_scaling".into(), s.mass_scaling.into());
    if let Some(w) = plan.omega1_rad_s {
        info.insert("omega1_estimate_rad_s".into(), w.into());
    }
    if s.damping == Damping::Local {
        info.insert("local_coefficient".into(), s.local_coefficient.into());
    }
    if s.damping == Damping::Viscous {
        info.insert("damping_ratio".into(), s.damping_ratio.into());
        info.insert("viscous_omega1_final_rad_s".into(), omega_viscous.into());
    }
    if let Some(f) = &fire {
        info.insert("fire_restarts".into(), f.restarts.into());
        info.insert("fire_alpha_start".into(), f.alpha_start.into());
        info.insert("fire_f_alpha".into(), f.f_alpha.into());
    }
    if let Some(k) = &kinetic_damping {
        info.insert("kinetic_restarts".into(), k.restarts.into());
    }
    info.insert("simulated_time_s".into(), time_s.into());
    if ramp_s > 0.0 {
        info.insert("ramp_s".into(), ramp_s.into());
        info.insert("ramp_periods".into(), s.ramp_periods.into());
    }
    info.insert("threads".into(), rayon::current_num_threads().into());
    info.insert("simd".into(), forces.simd.into());
    info.insert("bond_families".into(), forces.layout.families.len().into());
    info.insert(
        "ghost_slots".into(),
        (forces.layout.slots - model.bonds.len()).into(),
    );
    let result = RunResult {
        engine: NAME.into(),
        kinematics: Kinematics::GeometricallyExact,
        displacement_m: (0..n)
            .map(|p| [st.u[0][p], st.u[1][p], st.u[2][p]])
            .collect(),
        rotation_rad,
        bond_forces,
        convergence: Convergence {
            converged,
            steps: Some(step),
            residual: Some(residual),
            history,
            criterion,
            residual_kind: crate::result::ResidualKind::Force,
            error_estimate: None,
        },
        timings_s: timer.into_phases(),
        info,
        reduction: None,
        outside: None,
        provenance: None,
    };
    if let Some(what) = result.first_non_finite() {
        return Err(diverged(
            model,
            s,
            &plan,
            step,
            &format!("the {what} is not finite"),
        ));
    }
    Ok(result)
}

/// The load's ramp duration (s): `ramp_periods` periods of the first symmetric bending mode
/// with the run's masses (by inverse iteration, `solver::modes`), 0 without a ramp.
fn ramp_duration_s(model: &Model, s: &Settings, plan: &StepPlan) -> Result<f64> {
    if s.ramp_periods == 0.0 {
        return Ok(0.0);
    }
    let mode = crate::solver::modes::lowest_symmetric_omega(model, &plan.mass, &plan.inertia)?;
    Ok(s.ramp_periods * 2.0 * std::f64::consts::PI / mode.omega_rad_s)
}

/// The smooth ramp t/T - sin(2 pi t/T)/(2 pi) from 0 to 1 over T = `ramp_s` (rate zero at both
/// ends); 1 from T on.
pub fn ramp_factor(time_s: f64, ramp_s: f64) -> f64 {
    if time_s >= ramp_s {
        return 1.0;
    }
    let f = time_s / ramp_s;
    f - (2.0 * std::f64::consts::PI * f).sin() / (2.0 * std::f64::consts::PI)
}

/// The error of a run that blew up, with the step and the likely cause.
fn diverged(model: &Model, s: &Settings, plan: &StepPlan, step: u64, what: &str) -> Error {
    let cause = if plan.dt_s > plan.dt_limit_s {
        format!(
            "the time step dt = {:e} s is above the stability bound {:e} s (set by {}), and force_dt=true let it run",
            plan.dt_s, plan.dt_limit_s, plan.bound.limiting_dof
        )
    } else {
        format!(
            "dt = {:e} s is within the small-strain stability bound ({:e} s), so the bonds have stiffened \
             under large deformation or the load is too large for the beam ({} N); lower dt_safety or the load",
            plan.dt_s, plan.dt_limit_s, model.total_load_n
        )
    };
    Error::Numerical(format!(
        "{NAME} diverged at step {step} (damping {}): {what}; likely cause: {cause}",
        s.damping.name()
    ))
}

/// Per-bond forces of the final state, in the `BondForce` convention (on particle i, global
/// frame, current configuration).
fn bond_forces(model: &Model, forces: &Forces, st: &State) -> Vec<BondForce> {
    let layout = &forces.layout;
    let mut out = vec![BondForce::default(); model.bonds.len()];
    let rot = st.rotations;
    let state = if rot { forces.bond_state() } else { &EMPTY3 };
    for (fi, fam) in layout.families.iter().enumerate() {
        let off = forces.family_offset(fi);
        let c = BondedConst::of(fam);
        for (k, &b) in fam.bond.iter().enumerate() {
            if b == GHOST {
                continue;
            }
            let i = fam.lo + k;
            let j = i + fam.shift;
            let du = [
                st.u[0][j] - st.u[0][i],
                st.u[1][j] - st.u[1][i],
                st.u[2][j] - st.u[2][i],
            ];
            if !rot {
                let r = [c.d[0] + du[0], c.d[1] + du[1], c.d[2] + du[2]];
                let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
                let rl = r2.sqrt();
                let num = du[0] * (c.two_d[0] + du[0])
                    + du[1] * (c.two_d[1] + du[1])
                    + du[2] * (c.two_d[2] + du[2]);
                let sc = c.kn * num / (r2 + c.r0 * rl);
                out[b as usize].force_on_i_n = [sc * r[0], sc * r[1], sc * r[2]];
                continue;
            }
            // The last force pass left its shear force in the bond state: the law with no
            // step and no spin keeps it as it is and gives that pass's forces.
            let s0 = off + k;
            let x = BondedIn {
                du,
                step_i: [0.0; 3],
                step_j: [0.0; 3],
                spin_i: [0.0; 3],
                spin_j: [0.0; 3],
                step_scale: 1.0,
                qi: [st.q[0][i], st.q[1][i], st.q[2][i], st.q[3][i]],
                qj: [st.q[0][j], st.q[1][j], st.q[2][j], st.q[3][j]],
                shear: [state[0][s0], state[1][s0], state[2][s0]],
                mask: 1.0,
            };
            let r = bonded_slot::<true>(&c, &x);
            out[b as usize] = BondForce {
                force_on_i_n: r.f,
                moment_on_i_nm: r.spring,
            };
        }
    }
    out
}

static EMPTY3: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];

/// A progress bar that appears only once a run has lasted `QUIET_S`.
pub(crate) struct Progress {
    enabled: bool,
    total: u64,
    bar: std::cell::RefCell<Option<indicatif::ProgressBar>>,
}

impl Progress {
    pub(crate) fn new(enabled: bool, total: u64) -> Self {
        Progress {
            enabled,
            total,
            bar: std::cell::RefCell::new(None),
        }
    }
    fn tick(&self, elapsed_s: f64, step: u64, residual: f64) {
        self.tick_with(elapsed_s, step, || format!("residual {residual:.2e}"));
    }
    /// Draws the bar at `step` with the message `msg` (only built when drawn).
    pub(crate) fn tick_with(&self, elapsed_s: f64, step: u64, msg: impl FnOnce() -> String) {
        if !self.enabled || elapsed_s < QUIET_S {
            return;
        }
        let mut slot = self.bar.borrow_mut();
        let bar = slot.get_or_insert_with(|| {
            let b = indicatif::ProgressBar::new(self.total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{elapsed_precise}] {pos}/{len} steps ({per_sec}) {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_prefix(NAME);
            b
        });
        bar.set_position(step);
        bar.set_message(msg());
    }
    pub(crate) fn finish(&self) {
        if let Some(b) = self.bar.borrow_mut().take() {
            b.finish_and_clear();
        }
    }
}
