//! The numbers an ESyS run is set up with: time step, damping tuned to the first bending mode
//! (found by inverse iteration, `solver::modes`),
//! wall springs, and the estimate of its steps and wall time that sets its limits.

use super::*;

/// Fixed cost of one ESyS step (s): its Python step loop and the master-worker round trip.
/// Upper end of what was measured (1-3 ms, docs/ENGINES.md).
pub const STEP_OVERHEAD_S: f64 = 3e-3;
/// Cost of one bond in one step (s), upper end of what was measured (1-3 us).
pub const BOND_STEP_S: f64 = 3e-6;
/// A run gets this much more wall time than its estimate, plus [`START_S`].
pub const TIME_MARGIN: f64 = 3.0;
pub const START_S: f64 = 60.0;

/// Wall springs over the largest kn where a support holds several balls, and where it holds one
/// ([`Settings::wall_stiffness_factor`] says what each costs, measured).
pub const WALL_FACTOR: f64 = 100.0;
pub const SINGLE_BALL_WALL_FACTOR: f64 = 10.0;

/// True when each end's support is one ball (the plane problem's row of a width-uniform beam).
pub fn one_ball_per_support(model: &Model) -> bool {
    let nx = model.lattice.nx;
    let count = |ix: usize| {
        model
            .groups
            .supports
            .iter()
            .filter(|&&p| model.particles[p].grid[0] == ix)
            .count()
    };
    count(0) == 1 && count(nx - 1) == 1
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// The first vertical bending mode (rad/s) by inverse iteration with the exact solver's
    /// factorization (`solver::modes`), and the iterations it took.
    pub first_mode_rad_s: f64,
    pub first_mode_iterations: usize,
    /// "inverse iteration"; or, if it did not converge, that and its last change; or the Ritz
    /// bound with the reason inverse iteration failed.
    pub first_mode_method: String,
    /// The two-shape Ritz estimate of it (`model::modes::first`), an upper bound, for comparison.
    pub ritz_first_mode_rad_s: f64,
    /// Bound of the highest mode with the wall springs on (rad/s).
    pub omega_max_rad_s: f64,
    pub dt_s: f64,
    /// Viscous damping c (1/s) of translations and rotations alike.
    pub viscosity_per_s: f64,
    /// Slowest decay rate of the first mode under that damping (1/s).
    pub decay_rate_per_s: f64,
    /// Spring of the support and pin walls (N/m): this factor times the largest bond kn, and why.
    pub wall_stiffness_n_per_m: f64,
    pub wall_stiffness_factor: f64,
    pub wall_stiffness_choice: String,
    /// Steps to bring the first mode's error down by the tolerance, at its decay rate.
    pub estimated_steps: u64,
    pub max_steps: u64,
    /// Wall time estimate per step (s), from [`STEP_OVERHEAD_S`] and [`BOND_STEP_S`].
    pub step_cost_s: f64,
    /// The run's time limit (s): the smaller of `--time-limit` and the estimate with margin.
    pub time_limit_s: f64,
}

impl Plan {
    pub fn of(model: &Model, settings: &Settings, opts: &RunOptions) -> Result<Plan> {
        let mass: Vec<f64> = model.particles.iter().map(|p| p.mass_kg).collect();
        let inertia: Vec<f64> = model.particles.iter().map(|p| p.inertia_kg_m2).collect();
        let ritz = lowest_bending_omega(model, &mass, &inertia).ok_or_else(|| {
            engine_error("cannot estimate the first bending mode (no supports)", None)
        })?;
        // A model the exact solver cannot factor (a mechanism it refuses, such as a bare chain
        // free to twist) still runs: on the Ritz bound, said in the plan.
        let (omega1, first_mode_iterations, first_mode_method) =
            match crate::solver::modes::lowest_symmetric_omega(model, &mass, &inertia) {
                Ok(m) if m.converged() => {
                    (m.omega_rad_s, m.iterations, "inverse iteration".to_string())
                }
                Ok(m) => (
                    m.omega_rad_s,
                    m.iterations,
                    format!(
                        "inverse iteration, not converged in {} iterations (last relative change \
                         of omega^2 {:.1e}): the last iterate's estimate",
                        m.iterations, m.last_relative_change
                    ),
                ),
                Err(e) => (
                    ritz,
                    0,
                    format!("Ritz bound (inverse iteration failed: {e})"),
                ),
            };
        let kn_max = model
            .bonds
            .iter()
            .map(|b| b.stiffness.kn_n_per_m)
            .fold(0.0, f64::max);
        let (wall_stiffness_factor, wall_stiffness_choice) = match settings.wall_stiffness_factor {
            Some(f) => (f, "set".to_string()),
            None if one_ball_per_support(model) => (
                SINGLE_BALL_WALL_FACTOR,
                "each support is one ball: its settlement is a rigid motion, removed exactly"
                    .to_string(),
            ),
            None => (
                WALL_FACTOR,
                "a support of several balls settles unevenly (~1/K): the stiff default".to_string(),
            ),
        };
        let wall = wall_stiffness_factor * kn_max;
        let m_min = mass.iter().cloned().fold(f64::INFINITY, f64::min);
        // Gershgorin: a wall spring adds to its ball's diagonal only.
        let omega_max = (max_frequency_bound_rad_s(model).powi(2) + wall / m_min).sqrt();
        let dt_s = settings.dt_safety * 2.0 / omega_max;
        let zeta = settings.damping_ratio;
        let viscosity_per_s = 2.0 * zeta * omega1;
        // Slowest decay rate of the first mode under c = 2 zeta omega_1.
        let rate = if zeta > 1.0 {
            omega1 * (zeta - (zeta * zeta - 1.0).sqrt())
        } else {
            zeta * omega1
        };
        let estimated_steps = ((1.0 / settings.tolerance).ln() / (rate * dt_s)).ceil() as u64;
        let max_steps = if settings.max_steps > 0 {
            settings.max_steps
        } else {
            10 * estimated_steps
        };
        let step_cost_s = STEP_OVERHEAD_S + BOND_STEP_S * model.bonds.len() as f64;
        let budget = (3 * estimated_steps).min(max_steps) as f64;
        let time_limit_s = opts
            .time_limit_s
            .min(START_S + TIME_MARGIN * budget * step_cost_s);
        Ok(Plan {
            first_mode_rad_s: omega1,
            first_mode_iterations,
            first_mode_method,
            ritz_first_mode_rad_s: ritz,
            omega_max_rad_s: omega_max,
            dt_s,
            viscosity_per_s,
            decay_rate_per_s: rate,
            wall_stiffness_n_per_m: wall,
            wall_stiffness_factor,
            wall_stiffness_choice,
            estimated_steps,
            max_steps,
            step_cost_s,
            time_limit_s,
        })
    }
}
