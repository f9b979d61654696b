//! Least-squares fit of a viscoelastic model to BBR stiffness data S(t), as the paper does for
//! Table 3: Generalized Maxwell (Eq. 10, fitted as E(t) to S(t)), Burgers (Eq. 12) and
//! Generalized Kelvin (Eq. 13), both fitted as 1/D(t) to S(t).
//!
//! Levenberg-Marquardt (the `levenberg-marquardt` crate) on the logarithms of every modulus and
//! time, which keeps all parameters positive, from several starts: a log grid of relaxation (or
//! retardation) times, each with the moduli that make the model linear-least-squares best for
//! those times. The best end point wins. R^2 and RMSE are reported on S as in Table 3.

use crate::bbr::viscoelastic::{
    GeneralizedKelvin, GeneralizedMaxwell, KelvinElement, MaxwellArm, Viscoelastic,
};
use crate::error::{Error, Result};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use serde::Serialize;

/// The model families `fit --model` accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "family")]
pub enum FitModel {
    /// Generalized Maxwell with an equilibrium spring and `arms` Maxwell arms ("gm5": 2 arms).
    Maxwell { arms: usize },
    /// Generalized Kelvin: E_1, eta_1 and `elements` Kelvin-Voigt elements ("burgers": 1,
    /// "kelvin6": 2).
    Kelvin { elements: usize },
}

impl FitModel {
    /// gm<N> (N = 3, 5, 7, ...: 1 + 2 arms elements), burgers, kelvin<N> (N = 4, 6, 8, ...).
    pub fn parse(name: &str) -> Result<FitModel> {
        let bad = || {
            Error::input(
                "--model",
                "model",
                format!(
                    "unknown model \"{name}\" (accepted: gm5, burgers, kelvin6; also gm3, gm7, ... and kelvin4, kelvin8, ...)"
                ),
            )
        };
        if name == "burgers" {
            return Ok(FitModel::Kelvin { elements: 1 });
        }
        let count = |prefix: &str| -> Option<usize> { name.strip_prefix(prefix)?.parse().ok() };
        if let Some(n) = count("gm") {
            if n >= 3 && n % 2 == 1 && n <= 21 {
                return Ok(FitModel::Maxwell { arms: (n - 1) / 2 });
            }
            return Err(bad());
        }
        if let Some(n) = count("kelvin") {
            if n >= 4 && n % 2 == 0 && n <= 22 {
                return Ok(FitModel::Kelvin {
                    elements: (n - 2) / 2,
                });
            }
        }
        Err(bad())
    }

    pub fn name(&self) -> String {
        match *self {
            FitModel::Maxwell { arms } => format!("gm{}", 1 + 2 * arms),
            FitModel::Kelvin { elements: 1 } => "burgers".into(),
            FitModel::Kelvin { elements } => format!("kelvin{}", 2 + 2 * elements),
        }
    }

    /// What Table 3 calls it.
    pub fn description(&self) -> String {
        match *self {
            FitModel::Maxwell { arms } => format!(
                "Generalized Maxwell ({} elements: {} springs, {arms} dashpots)",
                1 + 2 * arms,
                arms + 1
            ),
            FitModel::Kelvin { elements: 1 } => {
                "Burgers (4 elements: 2 springs, 2 dashpots)".into()
            }
            FitModel::Kelvin { elements } => format!(
                "Generalized Kelvin (n={}, {} elements: {} springs, {} dashpots)",
                elements + 1,
                2 + 2 * elements,
                elements + 1,
                elements + 1
            ),
        }
    }

    /// Relaxation or retardation times the model has (the start grid must offer more).
    pub fn time_count(&self) -> usize {
        match *self {
            FitModel::Maxwell { arms } => arms,
            FitModel::Kelvin { elements } => elements,
        }
    }

    pub fn parameter_count(&self) -> usize {
        match *self {
            FitModel::Maxwell { arms } => 1 + 2 * arms,
            FitModel::Kelvin { elements } => 2 + 2 * elements,
        }
    }

    /// The model of log-parameters theta: Maxwell [ln E_e, (ln E_n, ln tau_n)...], Kelvin
    /// [ln E_1, ln eta_1, (ln E_k, ln lambda_k)...].
    pub fn material(&self, theta: &[f64]) -> Viscoelastic {
        match *self {
            FitModel::Maxwell { arms } => Viscoelastic::GeneralizedMaxwell(
                GeneralizedMaxwell {
                    equilibrium_modulus_pa: theta[0].exp(),
                    arms: (0..arms)
                        .map(|n| {
                            let (e, tau) = (theta[1 + 2 * n].exp(), theta[2 + 2 * n].exp());
                            MaxwellArm {
                                modulus_pa: e,
                                viscosity_pa_s: e * tau,
                            }
                        })
                        .collect(),
                }
                .sorted(),
            ),
            FitModel::Kelvin { elements } => Viscoelastic::GeneralizedKelvin(
                GeneralizedKelvin {
                    instant_modulus_pa: theta[0].exp(),
                    flow_viscosity_pa_s: Some(theta[1].exp()),
                    elements: (0..elements)
                        .map(|k| {
                            let (e, lam) = (theta[2 + 2 * k].exp(), theta[3 + 2 * k].exp());
                            KelvinElement {
                                modulus_pa: e,
                                viscosity_pa_s: e * lam,
                            }
                        })
                        .collect(),
                }
                .sorted(),
            ),
        }
    }

    /// S(t) and dS/dtheta (Pa per unit log-parameter).
    fn predict(&self, theta: &[f64], t: f64, grad: &mut [f64]) -> f64 {
        match *self {
            FitModel::Maxwell { arms } => {
                let ee = theta[0].exp();
                let mut s = ee;
                grad[0] = ee;
                for n in 0..arms {
                    let (e, tau) = (theta[1 + 2 * n].exp(), theta[2 + 2 * n].exp());
                    let x = e * (-t / tau).exp();
                    s += x;
                    grad[1 + 2 * n] = x;
                    grad[2 + 2 * n] = x * t / tau;
                }
                s
            }
            FitModel::Kelvin { elements } => {
                let (e1, eta) = (theta[0].exp(), theta[1].exp());
                let mut d = 1.0 / e1 + t / eta;
                // dD/dtheta first, then dS = -S^2 dD.
                grad[0] = -1.0 / e1;
                grad[1] = -t / eta;
                for k in 0..elements {
                    let (e, lam) = (theta[2 + 2 * k].exp(), theta[3 + 2 * k].exp());
                    let y = (-t / lam).exp();
                    d += (1.0 - y) / e;
                    grad[2 + 2 * k] = -(1.0 - y) / e;
                    grad[3 + 2 * k] = -y * t / (lam * e);
                }
                let s = 1.0 / d;
                for g in grad.iter_mut() {
                    *g *= -s * s;
                }
                s
            }
        }
    }
}

/// How residuals are weighted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Weighting {
    /// S_model - S_data: minimises the RMSE that Table 3 reports.
    Absolute,
    /// (S_model - S_data) / S_data: every decade of time counts alike.
    Relative,
}

#[derive(Debug, Clone, Copy)]
pub struct FitOptions {
    pub weighting: Weighting,
    /// Points of the log grid of start times (between t_min/2 and 2 t_max).
    pub start_grid: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            weighting: Weighting::Absolute,
            start_grid: 7,
        }
    }
}

/// One fitted model, with Table 3's measures of fit.
#[derive(Debug, Clone, Serialize)]
pub struct FitResult {
    pub model: String,
    pub description: String,
    pub material: Viscoelastic,
    /// Parameters in the order of Table 2 (SI units) and their relative standard error
    /// (linearised, from J^T J at the optimum; None when J^T J is singular).
    pub parameters: Vec<FittedParameter>,
    pub r_squared: f64,
    pub rmse_pa: f64,
    pub max_abs_residual_pa: f64,
    /// Data points R^2, RMSE and the largest residual are measured on (all of them).
    pub points: usize,
    /// Points the least-squares search ran on: all of them up to [`MAX_FIT_POINTS`], else the
    /// means of that many runs of consecutive points (see [`thin`]).
    pub fitted_points: usize,
    pub weighting: Weighting,
    pub starts_tried: usize,
    pub starts_successful: usize,
    pub evaluations: usize,
    pub termination: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct FittedParameter {
    pub name: String,
    pub value: f64,
    pub unit: &'static str,
    /// The parameter (or one it is made of) sits on the search box: the data do not fix it.
    pub at_bound: bool,
    pub relative_standard_error: Option<f64>,
}

struct Problem<'a> {
    model: FitModel,
    t: &'a [f64],
    s: &'a [f64],
    /// Divisor of each residual: the data scale (absolute) or the datum (relative).
    w: Vec<f64>,
    theta: DVector<f64>,
    /// Box on each log-parameter: beyond it the model holds the bound's value (a parameter the
    /// data cannot determine, such as the flow viscosity of a material that does not flow,
    /// stops there instead of running to infinity).
    bounds: Vec<(f64, f64)>,
}

/// Search box of each log-parameter, from the data's scales: moduli within 1e-3..1e3 of the
/// stiffness range, times within 1e-2..1e2 of the time range, the flow viscosity within
/// 1e-2 S_min t_min..1e3 S_max t_max.
fn bounds(model: FitModel, t: &[f64], s: &[f64]) -> Vec<(f64, f64)> {
    let (t_min, t_max) = (t[0], t[t.len() - 1]);
    let s_min = s.iter().copied().fold(f64::INFINITY, f64::min);
    let s_max = s.iter().copied().fold(0.0, f64::max);
    let modulus = ((1e-3 * s_min).ln(), (1e3 * s_max).ln());
    let time = ((1e-2 * t_min).ln(), (1e2 * t_max).ln());
    let flow = ((1e-2 * s_min * t_min).ln(), (1e3 * s_max * t_max).ln());
    match model {
        FitModel::Maxwell { arms } => {
            let mut b = vec![modulus];
            for _ in 0..arms {
                b.extend([modulus, time]);
            }
            b
        }
        FitModel::Kelvin { elements } => {
            let mut b = vec![modulus, flow];
            for _ in 0..elements {
                b.extend([modulus, time]);
            }
            b
        }
    }
}

impl Problem<'_> {
    /// theta held inside its box, and which entries sit on a bound.
    fn clamped(&self, theta: &[f64]) -> (Vec<f64>, Vec<bool>) {
        theta
            .iter()
            .zip(&self.bounds)
            .map(|(&v, &(lo, hi))| (v.clamp(lo, hi), v <= lo || v >= hi))
            .unzip()
    }

    fn eval(&self, theta: &[f64]) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let (m, p) = (self.t.len(), theta.len());
        let (theta, at_bound) = self.clamped(theta);
        let mut r = DVector::zeros(m);
        let mut jac = DMatrix::zeros(m, p);
        let mut g = vec![0.0; p];
        for i in 0..m {
            let s = self.model.predict(&theta, self.t[i], &mut g);
            r[i] = (s - self.s[i]) / self.w[i];
            for k in 0..p {
                jac[(i, k)] = if at_bound[k] { 0.0 } else { g[k] / self.w[i] };
            }
        }
        (r.iter().all(|v| v.is_finite()) && jac.iter().all(|v| v.is_finite())).then_some((r, jac))
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.theta.copy_from(x);
    }
    fn params(&self) -> DVector<f64> {
        self.theta.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        self.eval(self.theta.as_slice()).map(|(r, _)| r)
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.eval(self.theta.as_slice()).map(|(_, j)| j)
    }
}

/// k-subsets of 0..n in lexicographic order.
fn combinations(n: usize, k: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut c: Vec<usize> = (0..k).collect();
    if k > n {
        return out;
    }
    loop {
        out.push(c.clone());
        let mut i = k;
        while i > 0 && c[i - 1] == n - k + i - 1 {
            i -= 1;
        }
        if i == 0 {
            return out;
        }
        c[i - 1] += 1;
        for j in i..k {
            c[j] = c[j - 1] + 1;
        }
    }
}

/// Weighted linear least squares min |W (A x - b)|, by SVD.
fn linear_fit(a: &DMatrix<f64>, b: &DVector<f64>, w: &[f64]) -> Option<DVector<f64>> {
    let mut aw = a.clone();
    let mut bw = b.clone();
    for i in 0..a.nrows() {
        for k in 0..a.ncols() {
            aw[(i, k)] *= w[i];
        }
        bw[i] *= w[i];
    }
    aw.svd(true, true).solve(&bw, 1e-12).ok()
}

/// Start points: for each set of times from the log grid, the moduli (or compliances) that are
/// linear-least-squares best, clamped to stay positive.
fn starts(model: FitModel, t: &[f64], s: &[f64], w: &[f64], grid: usize) -> Vec<Vec<f64>> {
    let (t_min, t_max) = (t[0], t[t.len() - 1]);
    let (lo, hi) = ((0.5 * t_min).ln(), (2.0 * t_max).ln());
    let times: Vec<f64> = (0..grid)
        .map(|k| (lo + (hi - lo) * k as f64 / (grid.max(2) - 1) as f64).exp())
        .collect();
    let m = t.len();
    let s_mean = s.iter().sum::<f64>() / m as f64;
    let mut out = Vec::new();
    match model {
        FitModel::Maxwell { arms } => {
            for combo in combinations(grid, arms) {
                let taus: Vec<f64> = combo.iter().map(|&k| times[k]).collect();
                let a = DMatrix::from_fn(m, arms + 1, |i, k| {
                    if k == 0 {
                        1.0
                    } else {
                        (-t[i] / taus[k - 1]).exp()
                    }
                });
                let inv_w: Vec<f64> = w.iter().map(|v| 1.0 / v).collect();
                let Some(x) = linear_fit(&a, &DVector::from_column_slice(s), &inv_w) else {
                    continue;
                };
                let floor = 1e-3 * s_mean;
                let mut theta = vec![x[0].max(floor).ln()];
                for n in 0..arms {
                    theta.push(x[n + 1].max(floor).ln());
                    theta.push(taus[n].ln());
                }
                out.push(theta);
            }
        }
        FitModel::Kelvin { elements } => {
            // D = 1/S is linear in (1/E_1, 1/eta_1, J_k); an error dD moves S by -S^2 dD.
            let d: Vec<f64> = s.iter().map(|v| 1.0 / v).collect();
            let wd: Vec<f64> = (0..m).map(|i| s[i] * s[i] / w[i]).collect();
            let d_mean = d.iter().sum::<f64>() / m as f64;
            for combo in combinations(grid, elements) {
                let lams: Vec<f64> = combo.iter().map(|&k| times[k]).collect();
                let a = DMatrix::from_fn(m, elements + 2, |i, k| match k {
                    0 => 1.0,
                    1 => t[i],
                    _ => 1.0 - (-t[i] / lams[k - 2]).exp(),
                });
                let Some(x) = linear_fit(&a, &DVector::from_column_slice(&d), &wd) else {
                    continue;
                };
                let floor = 1e-3 * d_mean;
                let mut theta = vec![
                    (1.0 / x[0].max(floor)).ln(),
                    (1.0 / x[1].max(floor / t_max)).ln(),
                ];
                for k in 0..elements {
                    theta.push((1.0 / x[k + 2].max(floor)).ln());
                    theta.push(lams[k].ln());
                }
                out.push(theta);
            }
        }
    }
    out
}

/// Most points the least-squares search runs on. Its cost is rows x starts x evaluations (a
/// 1e4-row BBR record with 21 starts of up to 2,400 evaluations ran for minutes); BBR data are
/// smooth, so the means of runs of consecutive points fit the same model.
pub const MAX_FIT_POINTS: usize = 1000;

/// The data thinned to at most `max` points: runs of `ceil(m / max)` consecutive points become
/// their mean time and mean stiffness, each weighted by sqrt(run length) so that the weighted
/// sum of squares stands for the sum over every point. Returns (t, S, weights); the weights are
/// all 1 when the data are short enough.
pub fn thin(t: &[f64], s: &[f64], max: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let m = t.len();
    if m <= max.max(1) {
        return (t.to_vec(), s.to_vec(), vec![1.0; m]);
    }
    let k = m.div_ceil(max.max(1));
    let (mut tt, mut ss, mut ww) = (Vec::new(), Vec::new(), Vec::new());
    for (ct, cs) in t.chunks(k).zip(s.chunks(k)) {
        let n = ct.len() as f64;
        tt.push(ct.iter().sum::<f64>() / n);
        ss.push(cs.iter().sum::<f64>() / n);
        ww.push(n.sqrt());
    }
    (tt, ss, ww)
}

/// Fits `model` to S(t) (t in s, S in Pa).
pub fn fit(t_all: &[f64], s_all: &[f64], model: FitModel, opts: &FitOptions) -> Result<FitResult> {
    let (t, s) = (t_all, s_all);
    let p = model.parameter_count();
    if t.len() != s.len() {
        return Err(Error::Other(
            "fit: time and stiffness differ in length".into(),
        ));
    }
    if t.len() < p + 2 {
        return Err(Error::input(
            "data",
            "(rows)",
            format!(
                "{} points are too few for {} ({p} parameters; accepted: at least {})",
                t.len(),
                model.name(),
                p + 2
            ),
        ));
    }
    let m = t.len();
    let (s_lo, s_hi) = s
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let spread = s_hi - s_lo;
    if spread.is_nan() || spread <= 1e-9 * s_hi.abs() {
        return Err(Error::input(
            "data",
            "stiffness",
            format!(
                "the stiffness is {s_lo:e} Pa at every one of the {m} points: with no change in time \
                 there is nothing to fit and R^2 is not defined (accepted: data whose stiffness \
                 changes over the test)"
            ),
        ));
    }
    let s_rms = (s.iter().map(|v| v * v).sum::<f64>() / m as f64).sqrt();
    let w_all: Vec<f64> = match opts.weighting {
        Weighting::Absolute => vec![s_rms; m],
        Weighting::Relative => s.to_vec(),
    };
    // The search runs on the thinned data; the measures below on every point.
    let (t_fit, s_fit, counts) = thin(t_all, s_all, MAX_FIT_POINTS);
    let (t, s) = (t_fit.as_slice(), s_fit.as_slice());
    let w: Vec<f64> = match opts.weighting {
        Weighting::Absolute => counts.iter().map(|c| s_rms / c).collect(),
        Weighting::Relative => s.iter().zip(&counts).map(|(v, c)| v / c).collect(),
    };
    let lm = LevenbergMarquardt::new().with_patience(400);
    let bounds = bounds(model, t, s);
    // A grid of at least one more time than the model has, so that every model the parser
    // accepts has starts (a 7-point grid has no 8-subset: gm17 had none).
    let grid = opts.start_grid.max(2).max(model.time_count() + 1);
    let candidates: Vec<Vec<f64>> = starts(model, t, s, &w, grid)
        .into_iter()
        .map(|th| {
            th.iter()
                .zip(&bounds)
                // Strictly inside, so that every parameter starts free.
                .map(|(&v, &(lo, hi))| v.clamp(lo + 1e-6, hi - 1e-6))
                .collect()
        })
        .collect();
    let mut best: Option<(f64, DVector<f64>, String, usize)> = None;
    let (mut successful, mut evaluations) = (0, 0);
    for theta0 in &candidates {
        let problem = Problem {
            model,
            t,
            s,
            w: w.clone(),
            theta: DVector::from_column_slice(theta0),
            bounds: bounds.clone(),
        };
        let (done, report) = lm.minimize(problem);
        evaluations += report.number_of_evaluations;
        if report.termination.was_successful() {
            successful += 1;
        }
        let Some((r, _)) = done.eval(done.theta.as_slice()) else {
            continue;
        };
        let cost = r.norm_squared();
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((
                cost,
                done.theta.clone(),
                format!("{:?}", report.termination),
                report.number_of_evaluations,
            ));
        }
    }
    let Some((cost, theta, termination, _)) = best else {
        return Err(Error::Numerical(format!(
            "fit of {}: no start of {} reached a finite residual",
            model.name(),
            candidates.len()
        )));
    };
    let fitted_points = t.len();
    let problem = Problem {
        model,
        t,
        s,
        w,
        theta: theta.clone(),
        bounds,
    };
    let (theta_in_box, at_bound) = problem.clamped(theta.as_slice());
    let material = model.material(&theta_in_box);
    // Measures on S itself, at every point.
    let (t, s) = (t_all, s_all);
    let mean = s.iter().sum::<f64>() / m as f64;
    let (mut ss_res, mut ss_tot, mut max_abs, mut cost_all) = (0.0, 0.0, 0.0f64, 0.0);
    for i in 0..m {
        let e = material.bbr_stiffness_pa(t[i]) - s[i];
        ss_res += e * e;
        ss_tot += (s[i] - mean).powi(2);
        max_abs = max_abs.max(e.abs());
        cost_all += (e / w_all[i]).powi(2);
    }
    // Thinned, the search's cost leaves out the scatter within each run of points.
    let cost = if fitted_points < m { cost_all } else { cost };
    let parameters = parameter_errors(&problem, &material, &at_bound, cost, m, p);
    Ok(FitResult {
        model: model.name(),
        description: model.description(),
        material,
        parameters,
        r_squared: 1.0 - ss_res / ss_tot,
        rmse_pa: (ss_res / m as f64).sqrt(),
        max_abs_residual_pa: max_abs,
        points: m,
        fitted_points,
        weighting: opts.weighting,
        starts_tried: candidates.len(),
        starts_successful: successful,
        evaluations,
        termination,
    })
}

/// Linearised standard errors: cov(theta) = s^2 (J^T J)^-1 with s^2 = cost / (m - p), mapped to
/// the output parameters (ln eta = ln E + ln tau) in the order of `Viscoelastic::parameters`.
fn parameter_errors(
    problem: &Problem,
    material: &Viscoelastic,
    at_bound: &[bool],
    cost: f64,
    m: usize,
    p: usize,
) -> Vec<FittedParameter> {
    let names = material.parameters();
    // Sort theta's arms the way `material` sorted them, so that rows line up.
    let theta = problem.theta.as_slice();
    let (head, pairs): (usize, Vec<(usize, f64)>) = match problem.model {
        FitModel::Maxwell { arms } => (1, (0..arms).map(|n| (n, theta[2 + 2 * n])).collect()),
        FitModel::Kelvin { elements } => {
            (2, (0..elements).map(|k| (k, theta[3 + 2 * k])).collect())
        }
    };
    let mut order = pairs;
    order.sort_by(|a, b| a.1.total_cmp(&b.1));
    // Covariance of the free parameters; a parameter on its bound has none.
    let free: Vec<usize> = (0..p).filter(|&k| !at_bound[k]).collect();
    let cov = problem.eval(theta).and_then(|(_, j)| {
        let jf = DMatrix::from_fn(j.nrows(), free.len(), |i, c| j[(i, free[c])]);
        let jtj = jf.transpose() * &jf;
        let inv = jtj.try_inverse()?;
        let dof = (m.saturating_sub(free.len())).max(1) as f64;
        let mut full = DMatrix::from_element(p, p, f64::NAN);
        for (a, &ka) in free.iter().enumerate() {
            for (b, &kb) in free.iter().enumerate() {
                full[(ka, kb)] = inv[(a, b)] * cost / dof;
            }
        }
        Some(full)
    });
    // Rows of A: each output log-parameter as a combination of the theta entries.
    let k = order.len();
    let mut rows: Vec<Vec<(usize, f64)>> = Vec::new();
    match problem.model {
        FitModel::Maxwell { .. } => {
            rows.push(vec![(0, 1.0)]);
            for &(n, _) in &order {
                rows.push(vec![(1 + 2 * n, 1.0)]);
            }
            for &(n, _) in &order {
                rows.push(vec![(1 + 2 * n, 1.0), (2 + 2 * n, 1.0)]);
            }
        }
        FitModel::Kelvin { .. } => {
            rows.push(vec![(0, 1.0)]);
            for &(n, _) in &order {
                rows.push(vec![(2 + 2 * n, 1.0)]);
            }
            rows.push(vec![(1, 1.0)]);
            for &(n, _) in &order {
                rows.push(vec![(2 + 2 * n, 1.0), (3 + 2 * n, 1.0)]);
            }
        }
    }
    debug_assert_eq!(rows.len(), names.len());
    debug_assert_eq!(head + 2 * k, p);
    names
        .into_iter()
        .zip(rows)
        .map(|((name, value, unit), row)| {
            let se = cov.as_ref().and_then(|c| {
                let mut var = 0.0;
                for &(a, wa) in &row {
                    for &(b, wb) in &row {
                        var += wa * wb * c[(a, b)];
                    }
                }
                (var.is_finite() && var >= 0.0).then(|| var.sqrt())
            });
            FittedParameter {
                name,
                value,
                unit,
                at_bound: row.iter().any(|&(k, _)| at_bound[k]),
                relative_standard_error: se,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests;
