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
pub mod screen;
pub mod strength;

use crate::engine::RunOptions;
use crate::error::{Error, Result};
use crate::model::law::BondForce;
use crate::model::spec::BondSpec;
use crate::model::stiffness::{self, BondStiffness};
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use crate::solver::explicit::integrate::{self, Rule};
use crate::solver::explicit::state::{State, Statics};
use crate::solver::explicit::{self, Damping, Progress, Settings};
use contact::{Contact, Ends, Eval, Friction, ParallelPart};
use history::{Control, Loading};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashSet;
use std::time::Instant;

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
    pub fn from_options(opts: &RunOptions) -> Result<FailureSettings> {
        let mut keys: Vec<&str> = Settings::KEYS.to_vec();
        keys.extend(EXTRA_KEYS);
        opts.check_setting_keys("bbr-dem fail", &keys)?;
        let mut base_opts = opts.clone();
        base_opts
            .settings
            .retain(|k, _| !EXTRA_KEYS.contains(&k.as_str()));
        let mut base = Settings::from_options(&base_opts, explicit::NAME)?;
        let given = |k: &str| opts.settings.contains_key(k);
        if !given("damping") {
            base.damping = Damping::Local;
        }
        if matches!(base.damping, Damping::Fire | Damping::Fire2) {
            return Err(Error::input(
                "--set",
                "damping",
                "FIRE resets the velocities, which has no meaning under a loading history \
                 (accepted for failure runs: local, viscous, none)",
            ));
        }
        if !given("dt_safety") {
            base.dt_safety = 0.5;
        }
        if !given("mass_scaling") {
            base.mass_scaling = false;
        }
        let samples = opts.setting_f64("samples", 2000.0, 10.0, 1e7)?;
        Ok(FailureSettings {
            base,
            skin_fraction: opts.setting_f64("skin", 0.2, 0.01, 0.4)?,
            stop_below_peak: opts.setting_f64("stop_below_peak", 0.0, 0.0, 0.99)?,
            samples: samples as u64,
            start_periods: opts.setting_f64("start_periods", 2.0, 0.0, 1e3)?,
            stop_after_breaks: opts.setting_f64("stop_after_breaks", 0.0, 0.0, 1e9)? as u64,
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

/// The explicit engine's entry for failure scenes: the final state.
pub fn solve_as_engine(model: &Model, _s: &Settings, opts: &RunOptions) -> Result<RunResult> {
    let fs = FailureSettings::from_options(opts)?;
    Ok(run(model, &fs, opts)?.result)
}

/// The start-up time of a displacement drive (s): `start_periods` periods of the estimated
/// lowest bending mode (0 where the supports define none).
pub fn drive_start_s(fs: &FailureSettings, plan: &explicit::StepPlan) -> f64 {
    fs.start_periods
        * plan
            .omega1_rad_s
            .map_or(0.0, |w| 2.0 * std::f64::consts::PI / w)
}

/// (kn, ks) of a new contact between balls i and j (N/m).
type NewContact = Box<dyn Fn(&Model, usize, usize) -> (f64, f64) + Sync>;

/// Contact and parallel parts of every bond, with the stiffness of contacts made later.
struct Parts {
    contacts: Vec<Contact>,
    /// (kn, ks) of a new contact between balls i and j (N/m).
    new_contact: NewContact,
}

/// The modulus of a bond between balls i and j: E times the harmonic mean of their layers'
/// factors (Pa).
pub(crate) fn pair_modulus(m: &Model, i: usize, j: usize) -> f64 {
    let (fa, fb) = (m.modulus_factor[i], m.modulus_factor[j]);
    m.youngs_modulus_pa * 2.0 * fa * fb / (fa + fb)
}

fn parts_of(model: &Model) -> Result<Parts> {
    if model.modulus_factor.len() != model.particles.len() {
        return Err(Error::Other(format!(
            "the model has {} layer factors for {} particles",
            model.modulus_factor.len(),
            model.particles.len()
        )));
    }
    let mut contacts = Vec::with_capacity(model.bonds.len());
    for (k, b) in model.bonds.iter().enumerate() {
        let (pi, pj) = (&model.particles[b.i], &model.particles[b.j]);
        let d = crate::model::law::sub(pj.position_m, pi.position_m);
        let (kn, ks, parallel) = match model.spec {
            BondSpec::ParallelBond {
                alpha,
                parallel_radius,
                parallel_shear_ratio,
            } => {
                let e = pair_modulus(model, b.i, b.j);
                let p = stiffness::parallel_bond_model_parts(
                    e,
                    alpha,
                    pi.radius_m,
                    pj.radius_m,
                    parallel_radius,
                    parallel_shear_ratio,
                );
                check_parts(k, &p.total(), &b.stiffness)?;
                (
                    p.contact.kn_n_per_m,
                    p.contact.ks_n_per_m,
                    Some(ParallelPart {
                        kn_n_per_m: p.parallel.kn_n_per_m,
                        ks_n_per_m: p.parallel.ks_n_per_m,
                        kb_nm_per_rad: p.parallel.kb_nm_per_rad,
                        kt_nm_per_rad: p.parallel.kt_nm_per_rad,
                        geometry: p.geometry,
                    }),
                )
            }
            BondSpec::Central { .. } => (b.stiffness.kn_n_per_m, 0.0, None),
        };
        contacts.push(Contact::new(
            b.i,
            b.j,
            Some(k),
            d,
            pi.radius_m,
            pj.radius_m,
            kn,
            ks,
            parallel,
        ));
    }
    let new_contact: NewContact = match model.spec {
        BondSpec::ParallelBond { alpha, .. } => Box::new(move |m: &Model, i: usize, j: usize| {
            // The contact model of the unbonded balls: Eq. 4's kn = ks with Ec of Eq. 3.
            let (ec, _) = stiffness::split_modulus(pair_modulus(m, i, j), alpha);
            let k = stiffness::contact_bond_stiffness(
                ec,
                m.particles[i].radius_m,
                m.particles[j].radius_m,
            );
            (k, k)
        }),
        BondSpec::Central { diagonal_ratio, .. } => {
            Box::new(move |m: &Model, i: usize, j: usize| {
                let (k_axis, _) = stiffness::central_springs(
                    pair_modulus(m, i, j),
                    m.beam.spacing_m,
                    diagonal_ratio,
                );
                (k_axis, 0.0)
            })
        }
    };
    Ok(Parts {
        contacts,
        new_contact,
    })
}

fn check_parts(k: usize, parts: &BondStiffness, total: &BondStiffness) -> Result<()> {
    let pairs = [
        (parts.kn_n_per_m, total.kn_n_per_m),
        (parts.ks_n_per_m, total.ks_n_per_m),
        (parts.kb_nm_per_rad, total.kb_nm_per_rad),
        (parts.kt_nm_per_rad, total.kt_nm_per_rad),
    ];
    for (a, b) in pairs {
        if (a - b).abs() > 1e-9 * b.abs().max(a.abs()) {
            return Err(Error::Other(format!(
                "bond {k}: its stiffness ({total:?}) is not the sum of its contact and parallel \
                 bond ({parts:?}); the failure solver needs the paper's split (Eqs. 3-7)"
            )));
        }
    }
    Ok(())
}

/// Runs `model` through its loading history with slip and breakage.
pub fn run(model: &Model, fs: &FailureSettings, opts: &RunOptions) -> Result<FailureRun> {
    // On a pool worker, as the explicit solver's time loop (see `explicit::solve_observed`).
    rayon::scope(|_| run_in_pool(model, fs, opts))
}

fn run_in_pool(model: &Model, fs: &FailureSettings, opts: &RunOptions) -> Result<FailureRun> {
    let s = &fs.base;
    let can_break = model.strength.is_some_and(|s| s.can_break());
    // Where contacts can form, a ball free of bonds is no error: it moves until it touches.
    if !can_break {
        crate::solver::constraints::check_rigid_modes(model)?;
    }
    let mut timer = Timer::start();
    let rot = model.bond_model == BondModel::ParallelBond;
    let n = model.particles.len();
    let plan = explicit::plan(model, s)?;
    let dt = plan.dt_s;
    let start_s = drive_start_s(fs, &plan);
    let loading = Loading::of(model, start_s);
    let mut statics = Statics::of(model, plan.mass.clone(), plan.inertia.clone());
    let load_balls = model.groups.load.clone();
    if load_balls.is_empty() {
        return Err(Error::Other(
            "the model has no load balls (groups.load is empty)".into(),
        ));
    }
    let driven = matches!(loading.control, Control::Displacement { .. });
    if driven {
        for &p in &load_balls {
            statics.free_t[2][p] = 0.0;
        }
        statics.find_special();
    }
    let Parts {
        mut contacts,
        new_contact,
    } = parts_of(model)?;
    let strength = model.strength.unwrap_or_default();
    let friction = Friction {
        mu: strength.friction,
    };
    let radius: Vec<f64> = model.particles.iter().map(|p| p.radius_m).collect();
    let r_max = radius.iter().cloned().fold(0.0, f64::max);
    let mut search = SearchStats {
        skin_m: fs.skin_fraction * 2.0 * r_max,
        ..Default::default()
    };
    let mut pairs: HashSet<(usize, usize)> = contacts.iter().map(|c| (c.i, c.j)).collect();
    let mut u_at_search = vec![[0.0; 3]; n];
    let mut st = State::at_rest(n, rot);
    let rule = match s.damping {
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
        Damping::Fire | Damping::Fire2 => unreachable_fire()?,
    };
    timer.lap("setup");

    let expected = loading.expected_steps(dt, s.max_steps);
    let sample_every = (expected / fs.samples.max(1)).max(1);
    let bar = Progress::new(opts.progress, expected);
    let start = Instant::now();
    let mean_down = |st: &State, g: &[usize]| -> f64 {
        if g.is_empty() {
            0.0
        } else {
            -g.iter().map(|&p| st.u[2][p]).sum::<f64>() / g.len() as f64
        }
    };
    let mut curve = Vec::new();
    let mut breaks: Vec<BreakEvent> = Vec::new();
    let mut peak = Peak::default();
    let mut energy = Energy::default();
    let mut evals: Vec<Eval>;
    let mut load_prev = 0.0;
    let mut delta_prev = 0.0;
    let mut kinetic = 0.0;
    let mut step: u64 = 0;
    let mut time_s = 0.0;
    let mut v_old: [Vec<f64>; 6] = Default::default();
    let mut step_old: [Vec<f64>; 6] = Default::default();
    let stop: String;
    loop {
        // Neighbour search.
        if can_break {
            let moved = (0..n)
                .map(|p| {
                    let d: f64 = (0..3)
                        .map(|a| (st.u[a][p] - u_at_search[p][a]).powi(2))
                        .sum();
                    d
                })
                .fold(0.0, f64::max)
                .sqrt();
            if step == 0 || moved > 0.5 * search.skin_m {
                let t0 = Instant::now();
                let x: Vec<[f64; 3]> = (0..n)
                    .map(|p| {
                        let x0 = model.particles[p].position_m;
                        [x0[0] + st.u[0][p], x0[1] + st.u[1][p], x0[2] + st.u[2][p]]
                    })
                    .collect();
                let near: HashSet<(usize, usize)> = cells::near_pairs(&x, &radius, search.skin_m)
                    .into_iter()
                    .collect();
                contacts.retain(|c| {
                    let keep = c.bond.is_some() || near.contains(&(c.i, c.j));
                    if !keep {
                        pairs.remove(&(c.i, c.j));
                    }
                    keep
                });
                let mut fresh: Vec<(usize, usize)> =
                    near.into_iter().filter(|p| !pairs.contains(p)).collect();
                fresh.sort_unstable();
                for (i, j) in fresh {
                    let (kn, ks) = new_contact(model, i, j);
                    let x0i = model.particles[i].position_m;
                    let x0j = model.particles[j].position_m;
                    let c = Contact::new(
                        i,
                        j,
                        None,
                        crate::model::law::sub(x0j, x0i),
                        radius[i],
                        radius[j],
                        kn,
                        ks,
                        None,
                    );
                    contacts.push(c);
                    pairs.insert((i, j));
                    search.contacts_made += 1;
                }
                for p in 0..n {
                    u_at_search[p] = [st.u[0][p], st.u[1][p], st.u[2][p]];
                }
                search.searches += 1;
                search.seconds += t0.elapsed().as_secs_f64();
            }
        }

        // Forces of every contact, then the strength checks.
        evals = contacts
            .par_iter()
            .map(|c| c.evaluate(&ends_of(&st, c.i, c.j, rot), friction))
            .collect();
        let deflection = mean_down(&st, &model.groups.deflection);
        let delta = mean_down(&st, &load_balls);
        let applied = loading.force_at(time_s);
        let mut new_breaks: Vec<(usize, strength::Part, strength::Exceeded, f64)> = Vec::new();
        if can_break {
            for (k, c) in contacts.iter_mut().enumerate() {
                if !c.bonded() {
                    continue;
                }
                let e = &evals[k];
                let mut broke = Vec::new();
                if c.contact_bonded {
                    if let Some(x) =
                        strength::contact_bond(&strength, e.contact_normal_n, e.contact_shear_n)
                    {
                        broke.push((strength::Part::ContactBond, x));
                    }
                }
                if let (true, Some(p)) = (c.parallel_bonded, c.parallel) {
                    let (sigma, tau) = strength::parallel_stresses(
                        &p.geometry,
                        e.parallel_normal_n,
                        e.parallel_shear_n,
                        e.parallel_bending_nm,
                        e.parallel_twist_nm,
                    );
                    if let Some(x) = strength::parallel_bond(&strength, sigma, tau) {
                        broke.push((strength::Part::ParallelBond, x));
                    }
                }
                if broke.is_empty() {
                    continue;
                }
                let before = e.energy_j;
                for (part, _) in &broke {
                    match part {
                        strength::Part::ContactBond => c.contact_bonded = false,
                        strength::Part::ParallelBond => c.parallel_bonded = false,
                    }
                }
                let again = c.evaluate(&ends_of(&st, c.i, c.j, rot), friction);
                let released = (before - again.energy_j) / broke.len() as f64;
                evals[k] = again;
                for (part, x) in broke {
                    new_breaks.push((k, part, x, released));
                }
            }
        }

        // Sum on the balls.
        let mut stored = 0.0;
        for a in 0..3 {
            st.f[a].fill(0.0);
            if rot {
                st.t[a].fill(0.0);
            }
        }
        for (c, e) in contacts.iter_mut().zip(&evals) {
            c.commit(e);
            stored += e.energy_j;
            energy.dissipated_slip_j += e.slip_work_j;
            for a in 0..3 {
                st.f[a][c.i] += e.force_on_i_n[a];
                st.f[a][c.j] -= e.force_on_i_n[a];
                if rot {
                    st.t[a][c.i] += e.moment_i_nm[a];
                    st.t[a][c.j] += e.moment_j_nm[a];
                }
            }
        }
        let load = match applied {
            Some(p) => {
                let per = p / load_balls.len() as f64;
                for &b in &load_balls {
                    st.f[2][b] -= per;
                }
                p
            }
            None => load_balls.iter().map(|&b| st.f[2][b]).sum(),
        };
        let mut res2 = 0.0;
        for a in 0..3 {
            for p in 0..n {
                st.f[a][p] *= statics.free_t[a][p];
                res2 += st.f[a][p] * st.f[a][p];
                if rot {
                    st.t[a][p] *= statics.free_r[a][p];
                    res2 += st.t[a][p] * st.t[a][p] * statics.inv_radius2[p];
                }
            }
        }
        if step > 0 {
            energy.work_of_load_j += 0.5 * (load + load_prev) * (delta - delta_prev);
        }
        load_prev = load;
        delta_prev = delta;
        for (k, part, x, released) in new_breaks {
            let c = &contacts[k];
            let e = &evals[k];
            let xi = model.particles[c.i].position_m;
            let position_m =
                std::array::from_fn(|a| xi[a] + st.u[a][c.i] + e.arm_i_m * e.normal[a]);
            let xj = model.particles[c.j].position_m;
            let share = radius[c.i] / (radius[c.i] + radius[c.j]);
            let reference_position_m = std::array::from_fn(|a| xi[a] + share * (xj[a] - xi[a]));
            energy.dissipated_breakage_j += released;
            breaks.push(BreakEvent {
                step,
                time_s,
                bond: c.bond.unwrap_or(usize::MAX),
                i: c.i,
                j: c.j,
                part,
                mode: x.mode,
                value: x.value,
                strength: x.strength,
                position_m,
                reference_position_m,
                load_n: load,
                deflection_m: deflection,
                released_j: released,
            });
        }
        energy.stored_j = stored;
        energy.kinetic_j = kinetic;
        energy.close();
        if !load.is_finite() || !deflection.is_finite() || !res2.is_finite() || !stored.is_finite()
        {
            return Err(Error::Numerical(format!(
                "{} failure run diverged at step {step}: a force or displacement is no longer \
                 finite (dt = {dt:e} s of the bound {:e} s; lower dt_safety)",
                explicit::NAME,
                plan.dt_limit_s
            )));
        }
        if load > peak.load_n {
            peak = Peak {
                load_n: load,
                deflection_m: deflection,
                load_point_displacement_m: delta,
                step,
            };
        }
        let broke_now = breaks.last().is_some_and(|b| b.step == step);
        let point = CurvePoint {
            step,
            time_s,
            load_n: load,
            load_point_displacement_m: delta,
            deflection_m: deflection,
            broken_parts: breaks.len(),
            kinetic_j: kinetic,
            work_of_load_j: energy.work_of_load_j,
            stored_j: stored,
            dissipated_j: energy.dissipated_j,
        };
        if step.is_multiple_of(sample_every) || broke_now {
            curve.push(point);
        }

        // Ends.
        let load_norm = applied.unwrap_or(load).abs().max(f64::MIN_POSITIVE);
        let residual = res2.sqrt() / load_norm;
        let mut end: Option<String> = None;
        if loading.steps.is_some_and(|m| step >= m) {
            end = Some(format!("reached load.steps = {step}"));
        } else if loading.final_displacement_m.is_some_and(|d| delta >= d) {
            end = Some(format!(
                "the load balls reached load.final_displacement_m ({delta:.6e} m)"
            ));
        } else if !driven
            && loading.force_held(time_s)
            && residual <= s.tolerance
            && !broke_now
            && s.damping != Damping::None
        {
            end = Some(format!(
                "static under the full load (residual {residual:.2e} <= tolerance {:e})",
                s.tolerance
            ));
        } else if fs.stop_below_peak > 0.0
            && !breaks.is_empty()
            && step > peak.step
            && load < fs.stop_below_peak * peak.load_n
        {
            end = Some(format!(
                "the load fell below {} of its peak ({:.6e} N)",
                fs.stop_below_peak, peak.load_n
            ));
        } else if fs.stop_after_breaks > 0 && breaks.len() as u64 >= fs.stop_after_breaks {
            end = Some(format!(
                "{} bond parts broke (stop_after_breaks = {})",
                breaks.len(),
                fs.stop_after_breaks
            ));
        } else if step >= s.max_steps {
            end = Some(format!("stopped at max_steps = {}", s.max_steps));
        } else if step.is_multiple_of(256) {
            let elapsed = start.elapsed().as_secs_f64();
            if elapsed > opts.time_limit_s {
                end = Some(format!(
                    "stopped at the time limit ({} s)",
                    opts.time_limit_s
                ));
            }
            bar.tick_with(elapsed, step, || {
                format!(
                    "load {load:.4e} N, deflection {deflection:.3e} m, {} broken",
                    breaks.len()
                )
            });
        }
        if let Some(e) = end {
            if !broke_now && !step.is_multiple_of(sample_every) {
                curve.push(point);
            }
            stop = e;
            break;
        }

        // Update.
        let damped = s.damping != Damping::None;
        if damped {
            for a in 0..3 {
                v_old[a].clone_from(&st.v[a]);
                step_old[a].clone_from(&st.step[a]);
                if rot {
                    v_old[3 + a].clone_from(&st.w[a]);
                    step_old[3 + a].clone_from(&st.spin[a]);
                }
            }
        }
        integrate::update(&mut st, &statics, dt, rule, false, true);
        if let Some((d, speed)) = loading.drive_at(time_s + dt) {
            for &p in &load_balls {
                // The update moved the ball by its velocity: the step is from where it was.
                let u_new = -d;
                let u_old = st.u[2][p] - st.step[2][p];
                st.step[2][p] = u_new - u_old;
                st.u[2][p] = u_new;
                st.v[2][p] = -speed;
            }
        }
        let mut ke2 = 0.0;
        let mut damping_work = 0.0;
        for a in 0..3 {
            for p in 0..n {
                if statics.free_t[a][p] > 0.0 {
                    let m = statics.mass[p];
                    ke2 += m * st.v[a][p] * st.v[a][p];
                    if damped {
                        // The work of the force the update added on the centred increment
                        // (u_{n+1} - u_{n-1}) / 2, with which the half-step kinetic energy
                        // balances exactly.
                        let fd = m * (st.v[a][p] - v_old[a][p]) / dt - st.f[a][p];
                        damping_work -= fd * 0.5 * (st.step[a][p] + step_old[a][p]);
                    }
                }
                if rot && statics.free_r[a][p] > 0.0 {
                    let i = statics.inertia[p];
                    ke2 += i * st.w[a][p] * st.w[a][p];
                    if damped {
                        let td = i * (st.w[a][p] - v_old[3 + a][p]) / dt - st.t[a][p];
                        damping_work -= td * 0.5 * (st.spin[a][p] + step_old[3 + a][p]);
                    }
                }
            }
        }
        kinetic = 0.5 * ke2;
        energy.dissipated_damping_j += damping_work;
        time_s += dt;
        step += 1;
    }
    bar.finish();
    timer.lap("time stepping");

    let mut bond_forces = vec![BondForce::default(); model.bonds.len()];
    for (c, e) in contacts.iter().zip(&evals) {
        if let Some(b) = c.bond {
            bond_forces[b] = BondForce {
                force_on_i_n: e.force_on_i_n,
                moment_on_i_nm: e.spring_on_i_nm,
            };
        }
    }
    let history: Vec<(u64, f64)> = curve.iter().map(|c| (c.step, c.deflection_m)).collect();
    let mut info = serde_json::Map::new();
    info.insert("path".into(), "failure".into());
    info.insert("damping".into(), s.damping.name().into());
    if s.damping == Damping::Local {
        info.insert("local_coefficient".into(), s.local_coefficient.into());
    }
    info.insert("dt_s".into(), dt.into());
    info.insert("dt_limit_s".into(), plan.dt_limit_s.into());
    info.insert("mass_scaling".into(), s.mass_scaling.into());
    info.insert("simulated_time_s".into(), time_s.into());
    info.insert("neighbour_searches".into(), search.searches.into());
    info.insert("neighbour_search_s".into(), search.seconds.into());
    info.insert("contacts_made".into(), search.contacts_made.into());
    info.insert("broken_parts".into(), breaks.len().into());
    info.insert("peak_load_n".into(), peak.load_n.into());
    info.insert(
        "energy".into(),
        serde_json::to_value(energy).unwrap_or_default(),
    );
    info.insert("stop".into(), stop.clone().into());
    let result = RunResult {
        engine: explicit::NAME.into(),
        kinematics: Kinematics::GeometricallyExact,
        displacement_m: (0..n)
            .map(|p| [st.u[0][p], st.u[1][p], st.u[2][p]])
            .collect(),
        rotation_rad: rot.then(|| (0..n).map(|p| st.rotation_vector(p)).collect()),
        bond_forces,
        convergence: Convergence {
            converged: stop.starts_with("static")
                || stop.contains("final_displacement")
                || stop.contains("load.steps")
                || stop.contains("fell below")
                || stop.contains("stop_after_breaks"),
            steps: Some(step),
            residual: None,
            history,
            criterion: format!("loading history to failure: {stop}"),
        },
        timings_s: timer.into_phases(),
        info,
    };
    if let Some(what) = result.first_non_finite() {
        return Err(Error::Numerical(format!(
            "{} failure run: the {what} is not finite",
            explicit::NAME
        )));
    }
    Ok(FailureRun {
        curve,
        breaks,
        peak,
        energy,
        search,
        stop,
        steps: step,
        dt_s: dt,
        result,
    })
}

fn unreachable_fire() -> Result<Rule> {
    Err(Error::input(
        "--set",
        "damping",
        "FIRE is not available for failure runs (accepted: local, viscous, none)",
    ))
}

/// Kinematics of the pair (i, j) in the current state.
fn ends_of(st: &State, i: usize, j: usize, rot: bool) -> Ends {
    let v3 = |x: &[Vec<f64>; 3], p: usize| [x[0][p], x[1][p], x[2][p]];
    let ident = [1.0, 0.0, 0.0, 0.0];
    Ends {
        du: [
            st.u[0][j] - st.u[0][i],
            st.u[1][j] - st.u[1][i],
            st.u[2][j] - st.u[2][i],
        ],
        step_i: v3(&st.step, i),
        step_j: v3(&st.step, j),
        spin_i: if rot { v3(&st.spin, i) } else { [0.0; 3] },
        spin_j: if rot { v3(&st.spin, j) } else { [0.0; 3] },
        qi: if rot {
            [st.q[0][i], st.q[1][i], st.q[2][i], st.q[3][i]]
        } else {
            ident
        },
        qj: if rot {
            [st.q[0][j], st.q[1][j], st.q[2][j], st.q[3][j]]
        } else {
            ident
        },
    }
}

#[cfg(test)]
mod tests;
