//! FIRE (Bitzek et al., PRL 97, 170201, 2006) and FIRE 2.0 (Guenole et al., Comput. Mater. Sci.
//! 175, 109584, 2020): the time step and the velocity mixing of each step from the power
//! P = F.v, in the mass-weighted metric (|v|^2 = sum m v^2, |F|^2 = sum F^2/m), so that scaled
//! masses act as a preconditioner.
//!
//! Both run as semi-implicit Euler (= leapfrog): v <- v + dt F/m, v <- (1 - alpha) v +
//! alpha |v| F/|F|, x <- x + dt v. FIRE 2.0 adds the initial delay (no dt growth nor alpha reset
//! during the first N_delay steps) and moves back half a step, x <- x - dt v/2, when it stops.
//! dt never exceeds dt_max, the stable step of the run.

use super::integrate::Rule;

#[derive(Debug, Clone)]
pub struct Fire {
    pub v2: bool,
    pub dt: f64,
    pub dt_max: f64,
    pub dt_min: f64,
    pub alpha: f64,
    pub alpha_start: f64,
    pub f_alpha: f64,
    pub f_inc: f64,
    pub f_dec: f64,
    /// N_min (FIRE) or N_delay (FIRE 2.0).
    pub n_delay: u64,
    /// Bound on the highest eigenvalue of M^-1 K (1/s^2) and the safety factor of the step.
    pub lambda_max: f64,
    pub safety: f64,
    positive: u64,
    iteration: u64,
    /// Number of stops (P <= 0).
    pub restarts: u64,
}

impl Fire {
    /// The published parameters, with dt starting at dt_max.
    /// FIRE with the published parameters, or FIRE 2.0 with alpha_start and f_alpha as given
    /// (the run's defaults: 0.1 and 0.995, tuned on the 102x12x6 beam, see the report); dt starts
    /// at dt_max.
    pub fn new(
        v2: bool,
        dt_max: f64,
        lambda_max: f64,
        safety: f64,
        alpha_start: Option<f64>,
        f_alpha: Option<f64>,
    ) -> Fire {
        let mut f = Fire::published(v2, dt_max);
        f.lambda_max = lambda_max;
        f.safety = safety;
        if let Some(a) = alpha_start {
            f.alpha_start = a;
            f.alpha = a;
        }
        if let Some(fa) = f_alpha {
            f.f_alpha = fa;
        }
        f
    }

    fn published(v2: bool, dt_max: f64) -> Fire {
        Fire {
            v2,
            dt: dt_max,
            dt_max,
            dt_min: 0.02 * dt_max,
            alpha: if v2 { 0.25 } else { 0.1 },
            alpha_start: if v2 { 0.25 } else { 0.1 },
            f_alpha: 0.99,
            f_inc: 1.1,
            f_dec: 0.5,
            n_delay: if v2 { 20 } else { 5 },
            lambda_max: 0.0,
            safety: 1.0,
            positive: 0,
            iteration: 0,
            restarts: 0,
        }
    }

    /// The step to take after a force pass with power `fv` = F.v, sum F^2/m = `f2m` and
    /// sum m v^2 = `mv2`: (dt, update rule).
    pub fn step(&mut self, fv: f64, f2m: f64, mv2: f64) -> (f64, Rule) {
        let mut keep0 = 1.0;
        let mut back = 0.0;
        if fv > 0.0 {
            self.positive += 1;
            if self.positive > self.n_delay {
                self.dt = (self.dt * self.f_inc).min(self.dt_max);
                self.alpha *= self.f_alpha;
            }
        } else {
            self.positive = 0;
            self.restarts += 1;
            if !(self.v2 && self.iteration < self.n_delay) {
                if self.dt * self.f_dec >= self.dt_min {
                    self.dt *= self.f_dec;
                }
                self.alpha = self.alpha_start;
            }
            if self.v2 {
                back = -0.5 * self.dt;
            }
            keep0 = 0.0;
        }
        self.iteration += 1;
        let dt = self.dt;
        // |v| after the kick, in the mass metric, from the pass's totals.
        let v_after2 = (keep0 * keep0 * mv2 + 2.0 * keep0 * dt * fv + dt * dt * f2m).max(0.0);
        let beta = if f2m > 0.0 {
            self.alpha * (v_after2 / f2m).sqrt()
        } else {
            0.0
        };
        let keep = (1.0 - self.alpha) * keep0;
        // The mixing adds a steepest-descent step of beta along F/m. For the highest mode the
        // update is x'' - (1 + keep - s) x' + keep x = 0 with s = dt gain omega^2, stable for
        // s < 2 (1 + keep): cap the gain there, with the run's safety factor (plain leapfrog,
        // keep = 1, gain = dt, gives back dt <= safety 2/omega).
        let mut gain = (1.0 - self.alpha) * dt + beta;
        if self.lambda_max > 0.0 {
            let cap = self.safety * self.safety * 2.0 * (1.0 + keep) / (dt * self.lambda_max);
            gain = gain.min(cap);
        }
        (dt, Rule::Linear { keep, gain, back })
    }
}
