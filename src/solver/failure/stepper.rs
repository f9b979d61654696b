//! The failure path's time loop as a stepper: its state, and one method per phase of a step
//! (neighbour search, contact forces with the strength checks, the sum on the balls, the
//! bookkeeping of breaks, energy and the curve, the end conditions, the update).

use super::contact::{Contact, Ends, Eval, Friction};
use super::history::{Control, Loading};
use super::parts::{parts_of, NewContact, Parts};
use super::{
    cells, drive_start_s, strength, BreakEvent, CurvePoint, Energy, FailureRun, FailureSettings,
    Peak, SearchStats,
};
use crate::error::{Error, Result};
use crate::model::law::BondForce;
use crate::model::spec::Strength;
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use crate::solver::explicit::integrate::{self, Rule};
use crate::solver::explicit::state::{State, Statics};
use crate::solver::explicit::{self, Damping, Settings, StepPlan};
use rayon::prelude::*;
use std::collections::HashSet;
use std::time::Instant;

/// A part that broke in this step: (contact, part, what exceeded its strength, energy released).
type NewBreak = (usize, strength::Part, strength::Exceeded, f64);

/// What one force pass measured at the load and deflection balls.
pub(super) struct Pass {
    pub deflection_m: f64,
    pub delta_m: f64,
    /// The applied load (force control) or None (displacement control).
    pub applied_n: Option<f64>,
    /// The total downward load at the load balls (N).
    pub load_n: f64,
    /// Squared unbalanced force on the free DOFs (moments over R).
    pub res2: f64,
    pub broke_now: bool,
}

pub(super) struct Stepper<'a> {
    model: &'a Model,
    fs: &'a FailureSettings,
    s: &'a Settings,
    can_break: bool,
    rot: bool,
    n: usize,
    pub plan: StepPlan,
    pub dt: f64,
    pub loading: Loading,
    statics: Statics,
    load_balls: Vec<usize>,
    pub driven: bool,
    contacts: Vec<Contact>,
    new_contact: NewContact,
    strength: Strength,
    friction: Friction,
    radius: Vec<f64>,
    search: SearchStats,
    pairs: HashSet<(usize, usize)>,
    u_at_search: Vec<[f64; 3]>,
    st: State,
    rule: Rule,
    curve: Vec<CurvePoint>,
    breaks: Vec<BreakEvent>,
    peak: Peak,
    energy: Energy,
    evals: Vec<Eval>,
    load_prev: f64,
    delta_prev: f64,
    kinetic: f64,
    pub step: u64,
    time_s: f64,
    v_old: [Vec<f64>; 6],
    step_old: [Vec<f64>; 6],
    pub sample_every: u64,
}

impl<'a> Stepper<'a> {
    /// The set-up: step plan, loading, masses, contacts, damping rule.
    pub fn new(model: &'a Model, fs: &'a FailureSettings) -> Result<Stepper<'a>> {
        let s = &fs.base;
        let can_break = model.strength.is_some_and(|s| s.can_break());
        // Where contacts can form, a ball free of bonds is no error: it moves until it touches.
        if !can_break {
            crate::solver::constraints::check_rigid_modes(model)?;
        }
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
            contacts,
            new_contact,
        } = parts_of(model)?;
        let strength = model.strength.unwrap_or_default();
        let friction = Friction {
            mu: strength.friction,
        };
        let radius: Vec<f64> = model.particles.iter().map(|p| p.radius_m).collect();
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let search = SearchStats {
            skin_m: fs.skin_fraction * 2.0 * r_max,
            ..Default::default()
        };
        let pairs: HashSet<(usize, usize)> = contacts.iter().map(|c| (c.i, c.j)).collect();
        let rule = super::damping_rule(s, &plan, dt)?;
        let expected = loading.expected_steps(dt, s.max_steps);
        Ok(Stepper {
            model,
            fs,
            s,
            can_break,
            rot,
            n,
            dt,
            loading,
            statics,
            load_balls,
            driven,
            contacts,
            new_contact,
            strength,
            friction,
            radius,
            search,
            pairs,
            u_at_search: vec![[0.0; 3]; n],
            st: State::at_rest(n, rot),
            rule,
            curve: Vec::new(),
            breaks: Vec::new(),
            peak: Peak::default(),
            energy: Energy::default(),
            evals: Vec::new(),
            load_prev: 0.0,
            delta_prev: 0.0,
            kinetic: 0.0,
            step: 0,
            time_s: 0.0,
            v_old: Default::default(),
            step_old: Default::default(),
            sample_every: (expected / fs.samples.max(1)).max(1),
            plan,
        })
    }

    /// Steps the loading history expects (for the progress bar).
    pub fn expected_steps(&self) -> u64 {
        self.loading.expected_steps(self.dt, self.s.max_steps)
    }

    pub fn broken_parts(&self) -> usize {
        self.breaks.len()
    }

    /// Neighbour search, when some bond can break: at the start and whenever a ball has moved
    /// more than half the skin since the last search.
    pub fn search_neighbours(&mut self) {
        if !self.can_break {
            return;
        }
        let (n, st) = (self.n, &self.st);
        let moved = (0..n)
            .map(|p| {
                let d: f64 = (0..3)
                    .map(|a| (st.u[a][p] - self.u_at_search[p][a]).powi(2))
                    .sum();
                d
            })
            .fold(0.0, f64::max)
            .sqrt();
        if self.step != 0 && moved <= 0.5 * self.search.skin_m {
            return;
        }
        let model = self.model;
        let t0 = Instant::now();
        let x: Vec<[f64; 3]> = (0..n)
            .map(|p| {
                let x0 = model.particles[p].position_m;
                [x0[0] + st.u[0][p], x0[1] + st.u[1][p], x0[2] + st.u[2][p]]
            })
            .collect();
        let near: HashSet<(usize, usize)> = cells::near_pairs(&x, &self.radius, self.search.skin_m)
            .into_iter()
            .collect();
        let pairs = &mut self.pairs;
        self.contacts.retain(|c| {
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
            let (kn, ks) = (self.new_contact)(model, i, j);
            let x0i = model.particles[i].position_m;
            let x0j = model.particles[j].position_m;
            let c = Contact::new(
                i,
                j,
                None,
                crate::model::law::sub(x0j, x0i),
                self.radius[i],
                self.radius[j],
                kn,
                ks,
                None,
            );
            self.contacts.push(c);
            pairs.insert((i, j));
            self.search.contacts_made += 1;
        }
        for p in 0..n {
            self.u_at_search[p] = [st.u[0][p], st.u[1][p], st.u[2][p]];
        }
        self.search.searches += 1;
        self.search.seconds += t0.elapsed().as_secs_f64();
    }

    /// Forces of every contact, then the strength checks: a part over its strength breaks and
    /// its contact is evaluated again without it.
    fn contact_forces(&mut self) -> Vec<NewBreak> {
        let (st, rot, friction) = (&self.st, self.rot, self.friction);
        self.evals = self
            .contacts
            .par_iter()
            .map(|c| c.evaluate(&ends_of(st, c.i, c.j, rot), friction))
            .collect();
        let mut new_breaks = Vec::new();
        if !self.can_break {
            return new_breaks;
        }
        let strength = &self.strength;
        for (k, c) in self.contacts.iter_mut().enumerate() {
            if !c.bonded() {
                continue;
            }
            let e = &self.evals[k];
            let mut broke = Vec::new();
            if c.contact_bonded {
                if let Some(x) =
                    strength::contact_bond(strength, e.contact_normal_n, e.contact_shear_n)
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
                if let Some(x) = strength::parallel_bond(strength, sigma, tau) {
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
            let again = c.evaluate(&ends_of(st, c.i, c.j, rot), friction);
            let released = (before - again.energy_j) / broke.len() as f64;
            self.evals[k] = again;
            for (part, x) in broke {
                new_breaks.push((k, part, x, released));
            }
        }
        new_breaks
    }

    /// Sums the contacts' forces on the balls with the load of the history; returns the total
    /// load (N), the squared residual and the stored energy (J).
    fn sum_on_balls(&mut self, applied: Option<f64>) -> (f64, f64, f64) {
        let (n, rot) = (self.n, self.rot);
        let st = &mut self.st;
        let mut stored = 0.0;
        for a in 0..3 {
            st.f[a].fill(0.0);
            if rot {
                st.t[a].fill(0.0);
            }
        }
        for (c, e) in self.contacts.iter_mut().zip(&self.evals) {
            c.commit(e);
            stored += e.energy_j;
            self.energy.dissipated_slip_j += e.slip_work_j;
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
                let per = p / self.load_balls.len() as f64;
                for &b in &self.load_balls {
                    st.f[2][b] -= per;
                }
                p
            }
            None => self.load_balls.iter().map(|&b| st.f[2][b]).sum(),
        };
        let statics = &self.statics;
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
        (load, res2, stored)
    }

    /// One force pass: forces, breaks, the sum on the balls and the bookkeeping of the work, the
    /// breaks, the energy, the peak and the curve. Fails when the run diverged.
    pub fn force_pass(&mut self) -> Result<(Pass, CurvePoint)> {
        let new_breaks = self.contact_forces();
        let deflection = mean_down(&self.st, &self.model.groups.deflection);
        let delta = mean_down(&self.st, &self.load_balls);
        let applied = self.loading.force_at(self.time_s);
        let (load, res2, stored) = self.sum_on_balls(applied);
        let (step, time_s) = (self.step, self.time_s);
        let energy = &mut self.energy;
        if step > 0 {
            energy.work_of_load_j += 0.5 * (load + self.load_prev) * (delta - self.delta_prev);
        }
        self.load_prev = load;
        self.delta_prev = delta;
        for (k, part, x, released) in new_breaks {
            let c = &self.contacts[k];
            let e = &self.evals[k];
            let st = &self.st;
            let xi = self.model.particles[c.i].position_m;
            let position_m =
                std::array::from_fn(|a| xi[a] + st.u[a][c.i] + e.arm_i_m * e.normal[a]);
            let xj = self.model.particles[c.j].position_m;
            let share = self.radius[c.i] / (self.radius[c.i] + self.radius[c.j]);
            let reference_position_m = std::array::from_fn(|a| xi[a] + share * (xj[a] - xi[a]));
            energy.dissipated_breakage_j += released;
            self.breaks.push(BreakEvent {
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
        energy.kinetic_j = self.kinetic;
        energy.close();
        if !load.is_finite() || !deflection.is_finite() || !res2.is_finite() || !stored.is_finite()
        {
            return Err(Error::Numerical(format!(
                "{} failure run diverged at step {step}: a force or displacement is no longer \
                 finite (dt = {:e} s of the bound {:e} s; lower dt_safety)",
                explicit::NAME,
                self.dt,
                self.plan.dt_limit_s
            )));
        }
        if load > self.peak.load_n {
            self.peak = Peak {
                load_n: load,
                deflection_m: deflection,
                load_point_displacement_m: delta,
                step,
            };
        }
        let broke_now = self.breaks.last().is_some_and(|b| b.step == step);
        let point = CurvePoint {
            step,
            time_s,
            load_n: load,
            load_point_displacement_m: delta,
            deflection_m: deflection,
            broken_parts: self.breaks.len(),
            kinetic_j: self.kinetic,
            work_of_load_j: energy.work_of_load_j,
            stored_j: stored,
            dissipated_j: energy.dissipated_j,
        };
        if step.is_multiple_of(self.sample_every) || broke_now {
            self.curve.push(point);
        }
        let pass = Pass {
            deflection_m: deflection,
            delta_m: delta,
            applied_n: applied,
            load_n: load,
            res2,
            broke_now,
        };
        Ok((pass, point))
    }

    /// Why the run ends after this pass, if it does (the time limit is the caller's).
    pub fn end_reason(&self, pass: &Pass) -> Option<String> {
        let (s, fs, loading) = (self.s, self.fs, &self.loading);
        let (step, delta, load) = (self.step, pass.delta_m, pass.load_n);
        let load_norm = pass.applied_n.unwrap_or(load).abs().max(f64::MIN_POSITIVE);
        let residual = pass.res2.sqrt() / load_norm;
        if loading.steps.is_some_and(|m| step >= m) {
            Some(format!("reached load.steps = {step}"))
        } else if loading.final_displacement_m.is_some_and(|d| delta >= d) {
            Some(format!(
                "the load balls reached load.final_displacement_m ({delta:.6e} m)"
            ))
        } else if !self.driven
            && loading.force_held(self.time_s)
            && residual <= s.tolerance
            && !pass.broke_now
            && s.damping != Damping::None
        {
            Some(format!(
                "static under the full load (residual {residual:.2e} <= tolerance {:e})",
                s.tolerance
            ))
        } else if fs.stop_below_peak > 0.0
            && !self.breaks.is_empty()
            && step > self.peak.step
            && load < fs.stop_below_peak * self.peak.load_n
        {
            Some(format!(
                "the load fell below {} of its peak ({:.6e} N)",
                fs.stop_below_peak, self.peak.load_n
            ))
        } else if fs.stop_after_breaks > 0 && self.breaks.len() as u64 >= fs.stop_after_breaks {
            Some(format!(
                "{} bond parts broke (stop_after_breaks = {})",
                self.breaks.len(),
                fs.stop_after_breaks
            ))
        } else if step >= s.max_steps {
            Some(format!("stopped at max_steps = {}", s.max_steps))
        } else {
            None
        }
    }

    /// Keeps the last point of the curve when the run ends between samples.
    pub fn keep_last(&mut self, pass: &Pass, point: CurvePoint) {
        if !pass.broke_now && !self.step.is_multiple_of(self.sample_every) {
            self.curve.push(point);
        }
    }

    /// The update: velocities and positions by the damping rule, the drive of the load balls,
    /// the kinetic energy and the work of damping.
    pub fn update(&mut self) {
        let (n, rot, dt, s) = (self.n, self.rot, self.dt, self.s);
        let damped = s.damping != Damping::None;
        let st = &mut self.st;
        let (v_old, step_old) = (&mut self.v_old, &mut self.step_old);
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
        let statics = &self.statics;
        integrate::update(st, statics, dt, self.rule, false, true);
        if let Some((d, speed)) = self.loading.drive_at(self.time_s + dt) {
            for &p in &self.load_balls {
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
        self.kinetic = 0.5 * ke2;
        self.energy.dissipated_damping_j += damping_work;
        self.time_s += dt;
        self.step += 1;
    }

    /// The run's outputs after it stopped for `stop`.
    pub fn finish(self, stop: String, timer: Timer) -> Result<FailureRun> {
        let (model, s, n, rot) = (self.model, self.s, self.n, self.rot);
        let (st, search, breaks, peak, energy) =
            (&self.st, self.search, self.breaks, self.peak, self.energy);
        let mut bond_forces = vec![BondForce::default(); model.bonds.len()];
        for (c, e) in self.contacts.iter().zip(&self.evals) {
            if let Some(b) = c.bond {
                bond_forces[b] = BondForce {
                    force_on_i_n: e.force_on_i_n,
                    moment_on_i_nm: e.spring_on_i_nm,
                };
            }
        }
        let history: Vec<(u64, f64)> = self
            .curve
            .iter()
            .map(|c| (c.step, c.deflection_m))
            .collect();
        let mut info = serde_json::Map::new();
        info.insert("path".into(), "failure".into());
        info.insert("damping".into(), s.damping.name().into());
        if s.damping == Damping::Local {
            info.insert("local_coefficient".into(), s.local_coefficient.into());
        }
        info.insert("dt_s".into(), self.dt.into());
        info.insert("dt_limit_s".into(), self.plan.dt_limit_s.into());
        info.insert("mass_scaling".into(), s.mass_scaling.into());
        info.insert("simulated_time_s".into(), self.time_s.into());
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
                steps: Some(self.step),
                residual: None,
                history,
                criterion: format!("loading history to failure: {stop}"),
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
            return Err(Error::Numerical(format!(
                "{} failure run: the {what} is not finite",
                explicit::NAME
            )));
        }
        Ok(FailureRun {
            curve: self.curve,
            breaks,
            peak,
            energy,
            search,
            stop,
            steps: self.step,
            dt_s: self.dt,
            result,
        })
    }
}

/// Mean downward displacement of the balls `g` (m; 0 for none).
fn mean_down(st: &State, g: &[usize]) -> f64 {
    if g.is_empty() {
        0.0
    } else {
        -g.iter().map(|&p| st.u[2][p]).sum::<f64>() / g.len() as f64
    }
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
