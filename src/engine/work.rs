//! What an outside run will cost, estimated from the scene before it starts, and the time limit
//! that follows from it (issue 21, item 5): a run is given the larger of the limit asked for and
//! `SLACK` times its estimate, so a run that converges at the expected rate on a busy machine is
//! not cut off by a fixed limit. The verdict is decided by steps and residuals (each engine's
//! max_steps and stall test), never by the wall clock.
//!
//! Steps: a damped relaxation needs a number of steps proportional to 1 / (omega_1 dt), the
//! steps per radian of the slowest (first bending) mode; the factor is the scheme's, measured on
//! native-explicit, which follows the same path as YADE on the same scheme (steps x omega_1 x dt
//! at a residual of 1e-7: kinetic damping 46 on the paper row, 19 on the 102x12x6 central beam,
//! 46 on a 40x5x4 parallel-bond beam; Cundall local damping 0.8 about 300 on the paper row).
//! Cost per step: interactions x the time per interaction and step (YADE 130-230 ns idle, up to
//! 1.2 us measured beside four builders on 2 cores).

/// An estimate of one run: its steps and the wall time of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Work {
    pub steps: f64,
    pub seconds_per_step: f64,
}

/// The limit is at least this many times the estimate.
pub const SLACK: f64 = 10.0;

/// steps x omega_1 x dt of kinetic damping (the largest measured, 46, with room).
pub const KINETIC_STEPS_PER_RADIAN: f64 = 60.0;
/// steps x omega_1 x dt of Cundall local damping 0.8 (measured about 300, with room).
pub const LOCAL_STEPS_PER_RADIAN: f64 = 400.0;

impl Work {
    /// A relaxation of `steps_per_radian` / (omega_1 dt) steps of `interactions` at
    /// `seconds_per_interaction_step` each.
    pub fn relaxation(
        steps_per_radian: f64,
        omega1_rad_s: f64,
        dt_s: f64,
        interactions: usize,
        seconds_per_interaction_step: f64,
    ) -> Work {
        Work {
            steps: (steps_per_radian / (omega1_rad_s * dt_s)).ceil(),
            seconds_per_step: interactions as f64 * seconds_per_interaction_step,
        }
    }

    pub fn seconds(&self) -> f64 {
        self.steps * self.seconds_per_step
    }

    /// The limit a run is given: `given_s`, or `SLACK` times the estimate when that is longer.
    /// A non-finite estimate (no first mode) leaves `given_s`.
    pub fn time_limit_s(&self, given_s: f64) -> f64 {
        let scaled = SLACK * self.seconds();
        if scaled.is_finite() {
            given_s.max(scaled)
        } else {
            given_s
        }
    }

    /// "about N steps x T ms = S s", for the line said before the start.
    pub fn describe(&self) -> String {
        format!(
            "about {:.0} steps x {:.2} ms = {:.0} s",
            self.steps,
            self.seconds_per_step * 1e3,
            self.seconds()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_is_steps_per_radian_over_omega_dt_times_the_step_cost() {
        // omega_1 dt = 1e-3: 60 / 1e-3 = 60,000 steps; 1,000 interactions at 1 us = 1 ms each.
        let w = Work::relaxation(60.0, 1e3, 1e-6, 1_000, 1e-6);
        assert_eq!(w.steps, 60_000.0);
        assert!((w.seconds() - 60.0).abs() < 1e-9);
        // The limit grows with the work, never below the one asked for.
        assert_eq!(w.time_limit_s(3600.0), 3600.0);
        assert!((w.time_limit_s(100.0) - 600.0).abs() < 1e-9);
        let none = Work::relaxation(60.0, f64::NAN, 1e-6, 1_000, 1e-6);
        assert_eq!(none.time_limit_s(100.0), 100.0);
    }
}
