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
    /// Gershgorin bound of the highest mode of what ESyS integrates (rad/s): the bonds, the
    /// wall springs on the DOFs they hold, and the masses below.
    pub omega_max_rad_s: f64,
    /// Largest factor a walled ball's mass (and inertia) is given over its physical one
    /// ([`Settings::wall_ball_mass_scaling`]; 1: none).
    pub wall_ball_mass_factor: f64,
    /// The mass each ball is given in ESyS (kg); the physical mass except on walled balls.
    #[serde(skip)]
    pub ball_mass_kg: Vec<f64>,
    pub dt_s: f64,
    /// Viscous damping c (1/s) of translations and rotations alike.
    pub viscosity_per_s: f64,
    /// Slowest decay rate of the first mode under that damping (1/s).
    pub decay_rate_per_s: f64,
    /// Spring of the support and pin walls (N/m): this factor times the largest bond kn, and why.
    pub wall_stiffness_n_per_m: f64,
    pub wall_stiffness_factor: f64,
    pub wall_stiffness_choice: String,
    /// A quarter of the first mode's undamped period in steps: where the kinetic start's energy
    /// peaks from rest.
    pub quarter_period_steps: u64,
    /// Steps to bring the first mode's error down by the tolerance, at its decay rate (plus
    /// the quarter period of a kinetic start).
    pub estimated_steps: u64,
    pub max_steps: u64,
    /// Wall time estimate per step (s), from [`STEP_OVERHEAD_S`] and [`BOND_STEP_S`].
    pub step_cost_s: f64,
    /// The run's time limit (s): the smaller of `--time-limit` and the estimate with margin.
    pub time_limit_s: f64,
}

/// Squared Gershgorin bound (1/s^2), per DOF, of what ESyS integrates: the bonds' small-strain
/// stiffness on M^-1/2 K M^-1/2 with the masses `mass` (inertia scaled with them, as ESyS's
/// RotSphere has I = 0.4 m r^2), over the DOFs the model leaves free and those a wall holds
/// (free in ESyS: `walled[p][axis]`), each walled DOF with its wall spring `wall` on the
/// diagonal. Held DOFs that no wall holds (rotations held by symmetry) are left out.
fn esys_row_bounds(model: &Model, mass: &[f64], walled: &[[bool; 3]], wall: f64) -> Vec<f64> {
    let ndof = model.dofs_per_particle();
    let free = |p: usize, a: usize| !model.fixed[p][a] || (a < 3 && walled[p][a]);
    let scale = |p: usize| mass[p] / model.particles[p].mass_kg;
    let inertia = |p: usize, a: usize| {
        if a < 3 {
            mass[p]
        } else {
            model.particles[p].inertia_kg_m2 * scale(p)
        }
    };
    let mut row = crate::model::modes::bound::gershgorin_rows(model, free, inertia);
    for (p, w) in walled.iter().enumerate() {
        for a in 0..3 {
            if w[a] {
                row[p * ndof + a] += wall / mass[p];
            }
        }
    }
    row
}

impl Plan {
    pub fn of(model: &Model, settings: &Settings, opts: &RunOptions) -> Result<Plan> {
        let carried = carry(model).map_err(|m| engine_error(m, None))?;
        Plan::of_carried(model, &carried, settings, opts)
    }

    /// [`Plan::of`] with what ESyS carries of `model` (its walls' tags) already known.
    pub fn of_carried(
        model: &Model,
        carried: &Carry,
        settings: &Settings,
        opts: &RunOptions,
    ) -> Result<Plan> {
        let walled: Vec<[bool; 3]> = carried
            .tags
            .iter()
            .map(|t| [t & TAG_X != 0, t & TAG_Y != 0, t & TAG_Z != 0])
            .collect();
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
        let physical: Vec<f64> = model.particles.iter().map(|p| p.mass_kg).collect();
        let ndof = model.dofs_per_particle();
        // Gershgorin on ESyS's system: a wall spring adds to its ball's diagonal only. The
        // bonds' highest row sets the bulk; a walled ball whose row, wall included, exceeds it
        // is made heavier by the excess (its diagonal falls as 1/s, its couplings as 1/sqrt(s)),
        // squared where one pass leaves it above; omega_max is the bound on the final masses.
        let bulk = esys_row_bounds(model, &physical, &walled, 0.0)
            .into_iter()
            .fold(0.0, f64::max);
        let mut mass = physical.clone();
        if settings.wall_ball_mass_scaling && bulk > 0.0 {
            for pass in 0..4 {
                let rows = esys_row_bounds(model, &mass, &walled, wall);
                let mut changed = false;
                for p in 0..model.particles.len() {
                    let high = rows[p * ndof..(p + 1) * ndof]
                        .iter()
                        .cloned()
                        .fold(0.0, f64::max);
                    if walled[p].iter().any(|&w| w) && high > bulk * (1.0 + 1e-9) {
                        let excess = high / bulk;
                        mass[p] *= if pass == 0 { excess } else { excess * excess };
                        changed = true;
                    }
                }
                if !changed {
                    break;
                }
            }
        }
        let inertia: Vec<f64> = model
            .particles
            .iter()
            .zip(&mass)
            .map(|(p, m)| p.inertia_kg_m2 * m / p.mass_kg)
            .collect();
        let omega_max = esys_row_bounds(model, &mass, &walled, wall)
            .into_iter()
            .fold(0.0, f64::max)
            .sqrt();
        let wall_ball_mass_factor = (0..model.particles.len())
            .map(|p| mass[p] / physical[p])
            .fold(1.0, f64::max);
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
        let dt_s = settings.dt_safety * 2.0 / omega_max;
        let zeta = settings.damping_ratio;
        let viscosity_per_s = 2.0 * zeta * omega1;
        // Slowest decay rate of the first mode under c = 2 zeta omega_1.
        let rate = if zeta > 1.0 {
            omega1 * (zeta - (zeta * zeta - 1.0).sqrt())
        } else {
            zeta * omega1
        };
        let quarter_period_steps = (std::f64::consts::FRAC_PI_2 / (omega1 * dt_s)).ceil() as u64;
        let estimated_steps = ((1.0 / settings.tolerance).ln() / (rate * dt_s)).ceil() as u64
            + if settings.kinetic_start {
                quarter_period_steps
            } else {
                0
            };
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
            wall_ball_mass_factor,
            ball_mass_kg: mass,
            dt_s,
            viscosity_per_s,
            decay_rate_per_s: rate,
            wall_stiffness_n_per_m: wall,
            wall_stiffness_factor,
            wall_stiffness_choice,
            quarter_period_steps,
            estimated_steps,
            max_steps,
            step_cost_s,
            time_limit_s,
        })
    }
}
