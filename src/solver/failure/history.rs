//! The loading history at the load rows: the applied force or the imposed displacement at each
//! time, and when a run ends.

use crate::model::spec::{LoadControl, LoadHistory};
use crate::model::Model;

/// The history a run follows (a static load without one is a step to the full load at t = 0,
/// held until the run is static again).
#[derive(Debug, Clone, Copy)]
pub struct Loading {
    pub control: Control,
    pub final_displacement_m: Option<f64>,
    pub steps: Option<u64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Control {
    /// Total downward force min(rate t, total) (N), split equally over the load balls.
    Force { rate_n_per_s: f64, total_n: f64 },
    /// The load balls move down at rate (m/s): u_z = -rate t.
    /// The drive speeds up uniformly from rest over `start_s`, then keeps the rate:
    /// u = rate t^2 / (2 start) before, rate (t - start / 2) after.
    Displacement { rate_m_per_s: f64, start_s: f64 },
}

impl Loading {
    /// The history of `model`; a displacement drive speeds up over `start_s` (s).
    pub fn of(model: &Model, start_s: f64) -> Loading {
        match model.history {
            Some(LoadHistory {
                control,
                final_displacement_m,
                steps,
            }) => Loading {
                control: match control {
                    LoadControl::Force { rate_n_per_s } => Control::Force {
                        rate_n_per_s,
                        total_n: model.total_load_n,
                    },
                    LoadControl::Displacement { rate_m_per_s } => Control::Displacement {
                        rate_m_per_s,
                        start_s,
                    },
                },
                final_displacement_m,
                steps,
            },
            None => Loading {
                control: Control::Force {
                    rate_n_per_s: f64::INFINITY,
                    total_n: model.total_load_n,
                },
                final_displacement_m: None,
                steps: None,
            },
        }
    }

    /// The applied total force at time t (N), force control only.
    pub fn force_at(&self, t_s: f64) -> Option<f64> {
        match self.control {
            Control::Force {
                rate_n_per_s,
                total_n,
            } => Some(if rate_n_per_s.is_infinite() {
                total_n
            } else {
                (rate_n_per_s * t_s).min(total_n)
            }),
            Control::Displacement { .. } => None,
        }
    }

    /// Whether the force has reached its final value at time t.
    pub fn force_held(&self, t_s: f64) -> bool {
        match self.control {
            Control::Force {
                rate_n_per_s,
                total_n,
            } => rate_n_per_s.is_infinite() || rate_n_per_s * t_s >= total_n,
            Control::Displacement { .. } => false,
        }
    }

    /// Imposed downward displacement (m) and speed (m/s) of the load balls at time t,
    /// displacement control only.
    pub fn drive_at(&self, t_s: f64) -> Option<(f64, f64)> {
        match self.control {
            Control::Displacement {
                rate_m_per_s: r,
                start_s,
            } => Some(if t_s < start_s {
                (0.5 * r * t_s * t_s / start_s, r * t_s / start_s)
            } else {
                (r * (t_s - 0.5 * start_s), r)
            }),
            Control::Force { .. } => None,
        }
    }

    /// Steps the history expects with step dt (for the progress bar and the sampling interval).
    pub fn expected_steps(&self, dt_s: f64, max_steps: u64) -> u64 {
        let by_time = match (self.control, self.final_displacement_m) {
            (
                Control::Displacement {
                    rate_m_per_s,
                    start_s,
                },
                Some(d),
            ) => Some((d / rate_m_per_s + 0.5 * start_s) / dt_s),
            (
                Control::Force {
                    rate_n_per_s,
                    total_n,
                },
                _,
            ) if rate_n_per_s.is_finite() => Some(total_n / rate_n_per_s / dt_s),
            _ => None,
        };
        let mut n = by_time
            .filter(|v| v.is_finite())
            .map(|v| v.ceil() as u64)
            .unwrap_or(max_steps);
        if let Some(s) = self.steps {
            n = n.min(s);
        }
        n.clamp(1, max_steps.max(1))
    }
}
