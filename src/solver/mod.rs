//! Native solvers: the exact small-strain static solve (implicit) and the explicit DEM time
//! stepping (explicit).

pub mod assembly;
pub mod constraints;

pub mod explicit;
pub mod failure;
pub mod implicit;
pub mod modes;
pub mod newton;
pub mod ordering;

/// How a native solve is run, not what it solves: a progress bar on long runs, and the
/// wall-clock limit after which a time-stepping run stops (and says so).
#[derive(Debug, Clone, Copy)]
pub struct Control {
    pub progress: bool,
    pub time_limit_s: f64,
}

impl Default for Control {
    fn default() -> Self {
        Control {
            progress: false,
            time_limit_s: 3600.0,
        }
    }
}
