//! Kinetic damping: the undamped leapfrog, with every velocity set to zero at each peak of the
//! total kinetic energy (M. R. Barnes, "Form finding and analysis of tension structures by
//! dynamic relaxation", Int. J. Space Structures 14 (1999) 89-104, the kinetic-damping variant of
//! dynamic relaxation). The run goes on undamped while the kinetic energy of the half-step
//! velocities rises; the first update that lowers it is followed by a restart from rest at the
//! current positions, with the leapfrog's starting half step from rest, v = (dt/2) F/m (a full
//! dt F/m would give the highest modes a velocity of the order of their amplitude times
//! omega at each restart, which near the stability bound grows their energy restart by restart:
//! measured, the paper row diverged after 2,636 steps), and with FIRE's adaptation of the step
//! (halved at a restart, grown back after N_MIN rising steps; see the constants). YADE's driver
//! makes the same decision at the same point of the step (the PyRunner `kinetic_peak` of yade_scripts/bbr_yade_driver.py,
//! between the force pass and the integrator), so both engines follow one load path.

use super::integrate::Rule;

/// FIRE's time-step adaptation (Bitzek et al., PRL 97, 170201, 2006): N_min, f_inc, f_dec, and
/// dt_min as a fraction of dt_max. Without it the restarts come every few steps (measured on the
/// paper row: 8,282 restarts in 40,000 steps, residual still 3e-4): the highest modes' energy
/// falls and rises on their own short period, and each fall stops the slow bending mode too.
/// Halving the step at a restart calms them; the step grows back after N_MIN rising steps.
pub const N_MIN: u64 = 5;
pub const F_INC: f64 = 1.1;
pub const F_DEC: f64 = 0.5;
pub const DT_MIN_FRACTION: f64 = 0.02;

#[derive(Debug, Clone)]
pub struct Kinetic {
    /// sum m v^2 + I w^2 of the last update (twice the kinetic energy), 0 after a restart.
    last_mv2: f64,
    /// Steps of rising energy since the last restart.
    positive: u64,
    /// The current and the largest (stable) step (s).
    pub dt: f64,
    pub dt_max: f64,
    /// Number of restarts (velocities zeroed).
    pub restarts: u64,
}

impl Kinetic {
    pub fn new(dt_max: f64) -> Kinetic {
        Kinetic {
            last_mv2: 0.0,
            positive: 0,
            dt: dt_max,
            dt_max,
            restarts: 0,
        }
    }

    /// The step and update after a force pass, given `mv2` = sum m v^2 + I w^2 of the
    /// velocities the last update left: plain leapfrog while the energy rises (the step growing
    /// back to dt_max after N_MIN such steps), a restart from rest with a halved step when it fell.
    pub fn step(&mut self, mv2: f64) -> (f64, Rule) {
        if mv2 < self.last_mv2 {
            self.restarts += 1;
            self.last_mv2 = 0.0;
            self.positive = 0;
            if self.dt * F_DEC >= DT_MIN_FRACTION * self.dt_max {
                self.dt *= F_DEC;
            }
            (
                self.dt,
                Rule::Linear {
                    keep: 0.0,
                    gain: 0.5 * self.dt,
                    back: 0.0,
                },
            )
        } else {
            self.last_mv2 = mv2;
            self.positive += 1;
            if self.positive > N_MIN {
                self.dt = (self.dt * F_INC).min(self.dt_max);
            }
            (
                self.dt,
                Rule::Linear {
                    keep: 1.0,
                    gain: self.dt,
                    back: 0.0,
                },
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keep_gain(r: Rule) -> (f64, f64) {
        match r {
            Rule::Linear { keep, gain, .. } => (keep, gain),
            Rule::Local { .. } => panic!("kinetic damping gives a linear update"),
        }
    }

    /// One spring-mass, x'' = -w^2 (x - x0) from rest at 0: leapfrog with restarts at the
    /// energy peaks ends at x0 (the static answer), and the first restart comes a quarter
    /// period after the start (the first peak of the kinetic energy, at x = x0).
    #[test]
    fn a_single_oscillator_comes_to_rest_at_its_equilibrium() {
        let (w, x0) = (2.0f64, 1.0f64);
        let dt = 0.01;
        let (mut x, mut v) = (0.0f64, 0.0f64);
        let mut k = Kinetic::new(dt);
        let mut first_restart = None;
        for n in 0..20_000u64 {
            let f = -w * w * (x - x0);
            let (h, rule) = k.step(v * v);
            let (kp, gain) = keep_gain(rule);
            if kp == 0.0 && first_restart.is_none() {
                first_restart = Some(n);
            }
            assert!(h <= dt && h >= DT_MIN_FRACTION * dt);
            v = kp * v + gain * f;
            x += h * v;
        }
        assert!((x - x0).abs() < 1e-6, "x = {x}");
        // A quarter period is pi / (2 w) / dt = 78.5 steps; the peak is seen one step after.
        let quarter = std::f64::consts::PI / (2.0 * w) / dt;
        let n = first_restart.expect("a restart") as f64;
        assert!(
            (n - quarter).abs() <= 2.0,
            "first restart at {n}, quarter period {quarter}"
        );
        assert!(k.restarts >= 1);
    }
}
