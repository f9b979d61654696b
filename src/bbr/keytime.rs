//! The simulated BBR test by the paper's key-time method: one elastic solve per time t with the
//! relaxation modulus E(t) (the paper: "within each time period, the time-dependent relaxation
//! modulus of asphalt was assumed to be constant"), S(t) by Eq. 14, the m-value at 60 s, and the
//! Superpave check.
//!
//! Every bond stiffness is proportional to E, so K(t) = K(E_scene) E(t) / E_scene and one
//! factorization serves every time: u(t) = u(E_scene) E_scene / E(t).

use crate::error::{Error, Result};
use crate::measure;
use crate::model::Model;
use crate::solver::implicit::Factored;
use crate::theory::Theory;
use serde::Serialize;

/// The BBR key times of the test standard (s).
pub const KEY_TIMES_S: [f64; 6] = [8.0, 15.0, 30.0, 60.0, 120.0, 240.0];
/// The time of the Superpave check (s).
pub const CHECK_TIME_S: f64 = 60.0;
/// Superpave: S(60 s) <= 300 MPa ...
pub const MAX_STIFFNESS_PA: f64 = 300e6;
/// ... and m(60 s) >= 0.300.
pub const MIN_M_VALUE: f64 = 0.300;
/// Deflections the test standard accepts (m): 0.08 to 4 mm.
pub const DEFLECTION_WINDOW_M: (f64, f64) = (0.08e-3, 4.0e-3);
/// The m-value's quadratic fit uses the points in this time range (s), the standard's 8-240 s.
pub const M_FIT_RANGE_S: (f64, f64) = (8.0, 240.0);

/// Which modulus the key-time method gives the bonds at time t.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum KeyModulus {
    /// The relaxation modulus E(t), as the paper does.
    Relaxation,
    /// 1/D(t): for a homogeneous linear viscoelastic beam this gives the exact creep answer
    /// (correspondence principle), so it isolates what the quasi-elastic shortcut costs.
    InverseCreep,
}

/// Midspan deflection and S(t) at each time.
#[derive(Debug, Clone, Serialize)]
pub struct Curve {
    pub times_s: Vec<f64>,
    /// The bond modulus used at each time (Pa); the creep run has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modulus_pa: Option<Vec<f64>>,
    pub deflection_m: Vec<f64>,
    /// Eq. 14 with the modelled span, width and height (Pa).
    pub stiffness_pa: Vec<f64>,
}

impl Curve {
    /// S at a time that is one of the curve's (Pa).
    pub fn stiffness_at(&self, t_s: f64) -> Option<f64> {
        self.times_s
            .iter()
            .position(|&t| (t - t_s).abs() <= 1e-9 * t_s.max(1.0))
            .map(|i| self.stiffness_pa[i])
    }

    /// Deflections outside the standard's window, as warnings.
    pub fn deflection_warnings(&self) -> Vec<String> {
        let (lo, hi) = DEFLECTION_WINDOW_M;
        self.times_s
            .iter()
            .zip(&self.deflection_m)
            .filter(|(_, &d)| d < lo || d > hi)
            .map(|(&t, &d)| {
                format!(
                    "deflection {:.4} mm at t = {t} s is outside the 0.08-4 mm window of the test standard (AASHTO T 313 / ASTM D6648)",
                    d * 1e3
                )
            })
            .collect()
    }
}

/// The key-time method: one solve per time with the bonds at `modulus_pa(t)`, all from the one
/// factorization of `model` (at the scene's E).
pub fn key_time(
    model: &Model,
    factored: &Factored,
    times_s: &[f64],
    modulus_pa: impl Fn(f64) -> f64,
) -> Result<Curve> {
    let theory = Theory::of(model);
    let e_scene = model.youngs_modulus_pa;
    let mut curve = Curve {
        times_s: times_s.to_vec(),
        modulus_pa: Some(Vec::with_capacity(times_s.len())),
        deflection_m: Vec::with_capacity(times_s.len()),
        stiffness_pa: Vec::with_capacity(times_s.len()),
    };
    for &t in times_s {
        let e = modulus_pa(t);
        if !e.is_finite() || e <= 0.0 {
            return Err(Error::Numerical(format!(
                "the modulus at t = {t} s is {e} Pa (accepted: finite > 0)"
            )));
        }
        let (u, _) = factored.solve(model, 1.0, e / e_scene);
        let d = measure::midspan_deflection_m(model, &u);
        if !d.is_finite() {
            return Err(Error::Numerical(format!(
                "the deflection at t = {t} s is not finite"
            )));
        }
        if let Some(m) = curve.modulus_pa.as_mut() {
            m.push(e);
        }
        curve.deflection_m.push(d);
        curve.stiffness_pa.push(theory.stiffness_eq14_pa(d));
    }
    Ok(curve)
}

/// The m-value: |d log S / d log t| at `at_s` from the quadratic fit
/// log10 S = a + b x + c x^2, x = log10 t, over the points within [`M_FIT_RANGE_S`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MValue {
    pub at_s: f64,
    pub m: f64,
    /// a, b, c of the fit.
    pub coefficients: [f64; 3],
    pub points: usize,
}

pub fn m_value(times_s: &[f64], stiffness_pa: &[f64], at_s: f64) -> Result<MValue> {
    let pts: Vec<(f64, f64)> = times_s
        .iter()
        .zip(stiffness_pa)
        .filter(|(&t, _)| t >= M_FIT_RANGE_S.0 - 1e-9 && t <= M_FIT_RANGE_S.1 + 1e-9)
        .map(|(&t, &s)| (t.log10(), s.log10()))
        .collect();
    if pts.len() < 3 {
        return Err(Error::input(
            "--times",
            "times",
            format!(
                "the m-value needs at least 3 times within {}-{} s ({} given there)",
                M_FIT_RANGE_S.0,
                M_FIT_RANGE_S.1,
                pts.len()
            ),
        ));
    }
    // Normal equations of the 3-parameter fit, solved by nalgebra's LU.
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut aty = nalgebra::Vector3::<f64>::zeros();
    for &(x, y) in &pts {
        let row = nalgebra::Vector3::new(1.0, x, x * x);
        ata += row * row.transpose();
        aty += row * y;
    }
    let c = ata
        .lu()
        .solve(&aty)
        .ok_or_else(|| Error::Numerical("the m-value fit is singular".into()))?;
    let x = at_s.log10();
    Ok(MValue {
        at_s,
        m: (c[1] + 2.0 * c[2] * x).abs(),
        coefficients: [c[0], c[1], c[2]],
        points: pts.len(),
    })
}

/// The Superpave low-temperature criteria at 60 s.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Superpave {
    pub s60_pa: f64,
    pub m60: f64,
    pub stiffness_ok: bool,
    pub m_value_ok: bool,
    pub pass: bool,
}

pub fn superpave(s60_pa: f64, m60: f64) -> Superpave {
    let stiffness_ok = s60_pa <= MAX_STIFFNESS_PA;
    let m_value_ok = m60 >= MIN_M_VALUE;
    Superpave {
        s60_pa,
        m60,
        stiffness_ok,
        m_value_ok,
        pass: stiffness_ok && m_value_ok,
    }
}

/// The key times plus any extra ones, sorted, without duplicates; all must be finite and > 0.
pub fn times_with(extra_s: &[f64]) -> Result<Vec<f64>> {
    let mut t: Vec<f64> = KEY_TIMES_S.to_vec();
    for &x in extra_s {
        if !x.is_finite() || x <= 0.0 || x > 1e6 {
            return Err(Error::input(
                "--times",
                "times",
                format!("{x} is out of range (accepted: 0 < t <= 1e6 s)"),
            ));
        }
        t.push(x);
    }
    t.sort_by(f64::total_cmp);
    t.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
    Ok(t)
}

#[cfg(test)]
mod tests;
