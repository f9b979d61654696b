//! Beyond the paper: a true linear-viscoelastic creep run of the bonded beam. Every bond's
//! stiffness relaxes by the Prony series of the material, the load is applied at t = 0 and held,
//! and the hereditary integral F_b(t) = int_0^t (E(t-s)/E_ref) K_b du(s) is carried by one
//! internal force per bond and Prony arm, updated by the exact recursion for a displacement
//! that varies linearly over each step (the standard one-step scheme for Prony series):
//!
//!   h_n(t + dt) = exp(-dt/tau_n) h_n(t) + (E_n/E_ref) g_n F_ref(du),
//!   g_n = (tau_n/dt) (1 - exp(-dt/tau_n)),
//!
//! with F_ref the bond law at the scene's modulus E_ref. Equilibrium at the end of each step is
//! one solve with the scene's factorization: the step's stiffness is K_ref E_eff/E_ref with
//! E_eff = E_e + sum E_n g_n, and its load is the external force plus the bonds' remembered
//! forces, assembled from the bonds themselves (so nothing here assumes that the beam is
//! homogeneous; the uniform relaxation is what lets one factorization serve every step).
//!
//! For this homogeneous beam the exact answer is delta(t) = delta_el(E_ref) E_ref D(t)
//! (correspondence principle), which the tests check against D(t) from
//! `viscoelastic::convert`.

use crate::bbr::keytime::Curve;
use crate::bbr::viscoelastic::GeneralizedMaxwell;
use crate::error::{Error, Result};
use crate::measure;
use crate::model::law::{self, BondForce};
use crate::model::Model;
use crate::solver::implicit::Factored;
use crate::theory::Theory;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

#[derive(Debug, Clone, Copy, Serialize)]
pub struct CreepOptions {
    /// Steps per decade of time on the geometric grid. The recursion is second-order accurate
    /// while each step is short against the relaxation times; an arm with tau much shorter than
    /// the step acts as a dashpot whose force the scheme takes at the step's mean velocity,
    /// which is first order. With 100 per decade S is within 6e-5 of the exact answer for
    /// Table 2's gm5 and 1e-6 for Burgers; Generalized Kelvin (a 250 GPa arm with
    /// tau = 0.03 s) is within 2e-3, halving with each doubling of the steps.
    pub steps_per_decade: usize,
    /// The first step ends at this fraction of the shortest relaxation time (the jump at t = 0
    /// is taken exactly, with the glassy modulus).
    pub first_step_fraction: f64,
}

impl Default for CreepOptions {
    fn default() -> Self {
        CreepOptions {
            steps_per_decade: 100,
            first_step_fraction: 0.01,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct CreepRun {
    /// Deflection and S(t) at the requested times.
    pub curve: Curve,
    pub steps: usize,
    /// Largest |unbalanced force on the free DOFs| / |load| over the requested times.
    pub max_relative_residual: f64,
    pub options: CreepOptions,
}

/// The time grid: 0, then geometric from t_1 to the last requested time, with every requested
/// time on it.
fn time_grid(t_first: f64, t_end: f64, per_decade: usize, requested: &[f64]) -> Vec<f64> {
    let decades = (t_end / t_first).log10().max(0.0);
    let n = (decades * per_decade as f64).ceil().max(1.0) as usize;
    let mut t: Vec<f64> = (0..=n)
        .map(|k| t_first * (t_end / t_first).powf(k as f64 / n as f64))
        .collect();
    t.extend_from_slice(requested);
    t.push(0.0);
    t.sort_by(f64::total_cmp);
    t.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs().max(1e-300));
    t
}

fn axpy(y: &mut [BondForce], a: f64, x: &[BondForce]) {
    y.par_iter_mut().zip(x).for_each(|(y, x)| {
        for k in 0..3 {
            y.force_on_i_n[k] += a * x.force_on_i_n[k];
            y.moment_on_i_nm[k] += a * x.moment_on_i_nm[k];
        }
    });
}

fn scale(y: &mut [BondForce], a: f64) {
    y.par_iter_mut().for_each(|y| {
        for k in 0..3 {
            y.force_on_i_n[k] *= a;
            y.moment_on_i_nm[k] *= a;
        }
    });
}

/// Creep under the model's load held from t = 0, reported at `times_s`.
pub fn creep(
    model: &Model,
    factored: &Factored,
    relaxation: &GeneralizedMaxwell,
    times_s: &[f64],
    opts: &CreepOptions,
    progress: bool,
) -> Result<CreepRun> {
    let t_end = times_s.iter().copied().fold(0.0, f64::max);
    if t_end <= 0.0 || times_s.iter().any(|t| !t.is_finite() || *t < 0.0) {
        return Err(Error::input(
            "--times",
            "times",
            "creep needs finite report times >= 0 with at least one > 0",
        ));
    }
    if opts.steps_per_decade == 0
        || !opts.first_step_fraction.is_finite()
        || opts.first_step_fraction <= 0.0
    {
        return Err(Error::input(
            "creep options",
            "steps_per_decade",
            "accepted: steps_per_decade >= 1 and first_step_fraction > 0",
        ));
    }
    let e_ref = model.youngs_modulus_pa;
    let e_inf = relaxation.equilibrium_modulus_pa;
    let arms: Vec<(f64, f64)> = relaxation
        .arms
        .iter()
        .map(|a| (a.modulus_pa, a.relaxation_time_s()))
        .collect();
    let tau_min = arms.iter().map(|a| a.1).fold(f64::INFINITY, f64::min);
    let t_first = if tau_min.is_finite() {
        (opts.first_step_fraction * tau_min).min(t_end)
    } else {
        t_end
    };
    let grid = time_grid(t_first, t_end, opts.steps_per_decade, times_s);
    let theory = Theory::of(model);
    let rotations = model.dofs_per_particle() == 6;

    let bar = ProgressBar::new(grid.len() as u64);
    if progress {
        bar.set_draw_target(ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template(
            "creep {bar:30} {pos}/{len} steps, t = {msg} s, {elapsed} elapsed, ~{eta} left",
        ) {
            bar.set_style(style);
        }
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }

    // t = 0+: the instantaneous (glassy) response; every arm holds E_n/E_ref of the elastic force.
    let e0 = relaxation.glassy_modulus_pa();
    let (mut u, mut rot) = factored.solve(model, 1.0, e0 / e_ref);
    let mut f_ref = law::bond_forces(model, &u, rot.as_deref());
    let mut h: Vec<Vec<BondForce>> = arms
        .iter()
        .map(|&(e, _)| {
            let mut v = f_ref.clone();
            scale(&mut v, e / e_ref);
            v
        })
        .collect();

    let mut curve = Curve {
        times_s: Vec::new(),
        modulus_pa: None,
        deflection_m: Vec::new(),
        stiffness_pa: Vec::new(),
    };
    let mut max_residual = 0.0f64;
    let is_requested = |t: f64| {
        times_s
            .iter()
            .any(|&r| (r - t).abs() <= 1e-12 * r.abs().max(1e-300))
    };
    let record = |t: f64,
                  u: &[[f64; 3]],
                  f_total: &[BondForce],
                  curve: &mut Curve,
                  max_residual: &mut f64|
     -> Result<()> {
        let d = measure::midspan_deflection_m(model, u);
        if !d.is_finite() {
            return Err(Error::Numerical(format!(
                "the creep deflection at t = {t} s is not finite"
            )));
        }
        let (f, m) = law::unbalanced_loads(model, f_total);
        *max_residual = max_residual.max(law::relative_residual_of(model, rotations, &f, &m));
        curve.times_s.push(t);
        curve.deflection_m.push(d);
        curve.stiffness_pa.push(theory.stiffness_eq14_pa(d));
        Ok(())
    };
    let total_force = |f_ref: &[BondForce], h: &[Vec<BondForce>]| -> Vec<BondForce> {
        let mut f = f_ref.to_vec();
        scale(&mut f, e_inf / e_ref);
        for hn in h {
            axpy(&mut f, 1.0, hn);
        }
        f
    };
    if is_requested(0.0) {
        record(
            0.0,
            &u,
            &total_force(&f_ref, &h),
            &mut curve,
            &mut max_residual,
        )?;
    }
    bar.inc(1);
    for w in grid.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        let dt = t1 - t0;
        // Decay and the step's weight of each arm: g = (1 - e^{-x}) / x, x = dt/tau.
        let decay: Vec<(f64, f64)> = arms
            .iter()
            .map(|&(_, tau)| {
                let x = dt / tau;
                ((-x).exp(), if x > 1e-12 { -(-x).exp_m1() / x } else { 1.0 })
            })
            .collect();
        let e_eff = e_inf
            + arms
                .iter()
                .zip(&decay)
                .map(|(&(e, _), &(_, g))| e * g)
                .sum::<f64>();
        // Remembered force: E_e part at the old displacement plus the decayed arms.
        let mut known = f_ref.clone();
        scale(&mut known, e_inf / e_ref);
        for (hn, &(ex, _)) in h.iter_mut().zip(&decay) {
            scale(hn, ex);
            axpy(&mut known, 1.0, hn);
        }
        let (f, m) = law::unbalanced_loads(model, &known);
        let (du, drot) = factored.solve_forces(model, &f, Some(&m), e_eff / e_ref);
        let df = law::bond_forces(model, &du, drot.as_deref());
        axpy(&mut f_ref, 1.0, &df);
        for (hn, (&(e, _), &(_, g))) in h.iter_mut().zip(arms.iter().zip(&decay)) {
            axpy(hn, e * g / e_ref, &df);
        }
        for (a, b) in u.iter_mut().zip(&du) {
            *a = law::add(*a, *b);
        }
        if let (Some(r), Some(dr)) = (rot.as_mut(), drot.as_ref()) {
            for (a, b) in r.iter_mut().zip(dr) {
                *a = law::add(*a, *b);
            }
        }
        if is_requested(t1) {
            record(
                t1,
                &u,
                &total_force(&f_ref, &h),
                &mut curve,
                &mut max_residual,
            )?;
        }
        bar.set_message(format!("{t1:.3}"));
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(CreepRun {
        curve,
        steps: grid.len() - 1,
        max_relative_residual: max_residual,
        options: *opts,
    })
}
