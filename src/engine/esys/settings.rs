//! The `--set` settings of an ESyS run.

use super::*;

/// Solver settings of one ESyS run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settings {
    /// Stop when the distance to rest (module doc) falls to this. ESyS's bond law takes its angles
    /// from acos, whose absolute error (~sqrt(2 eps) = 2e-8 rad) sets a noise floor on the forces
    /// and displacements: 2.8e-7 on a 20 x 3 x 3 row at 0.01 N (measured), lower at larger loads.
    pub tolerance: f64,
    /// Give up (not converged) after this many time steps; 0: ten times the estimate of
    /// [`Plan::estimated_steps`].
    pub max_steps: u64,
    /// Damping ratio of the first bending mode (viscous F = -c m v, M = -c I w, c = 2 zeta omega_1)
    /// with omega_1 found by inverse iteration ([`Plan::first_mode_rad_s`]): critical by default.
    /// (Before, omega_1 was the Ritz estimate, 3.2 times too high on the R = 1 mm row, and 0.4 of
    /// its critical value had been found best: about critical on the true mode. R = 1 mm row,
    /// walls at 10 kn, steps to a distance to rest of 1e-6: 24,501 at 1.0, 23,001 at 0.8, on the
    /// true omega_1; measured.)
    pub damping_ratio: f64,
    /// Start undamped and turn the damping on at the first peak of the kinetic energy, every
    /// velocity set to zero there (the driver's `kinetic_phase`): the first mode, which carries
    /// nearly all of the static answer from rest, is at its static value then. Measured in
    /// docs/ENGINES.md, "ESyS's steps": 40 x 5 x 4 row 10,501 steps without it, 9,166 with it
    /// (reset at step 666); 20 x 3 x 3 central beam 3,001 and 2,670; paper row 61,951 (90,001
    /// before issue 28); each as close to its reference as without. Resetting at every later
    /// peak (kinetic damping throughout) was measured to diverge on the paper row: ESyS's
    /// undamped motion is not stable there. Off by default: with it the R = 1 mm row's right
    /// reaction read -3.2e-4 off P/2, past tests/esys_crosscheck.rs's 3e-4 (without it -1.6e-4;
    /// with it at stops of 5e-7 and 2e-7 -1.6e-4 / +1.7e-4 and -2.6e-4 / -2.2e-5: ESyS's floor
    /// on a reaction read by the total law, not its convergence).
    pub kinetic_start: bool,
    /// Steps between two readings of the kinetic energy in the kinetic start (each reads every
    /// ball back to the master).
    pub kinetic_interval: u64,
    /// Time step as a fraction of 2 / omega_max (the Gershgorin bound of each row, its wall
    /// included: [`Plan::omega_max_rad_s`]).
    pub dt_safety: f64,
    /// Steps between two residual checks (each reads every ball back to the master).
    pub check_interval: u64,
    /// Stiffness of the support and pin walls' springs over the largest bond kn; None: chosen by
    /// the scene ([`Plan::wall_stiffness_factor`]). The walls' springs bound the time step (they
    /// add K / m to omega_max^2), and their settlement is removed afterwards as a rigid motion,
    /// which is exact only where each support is one ball (the plane problem's row). Measured:
    /// on the R = 1 mm row (one ball per support) 10 instead of 100 gives a time step 1.8 times
    /// longer and moved the answer by 6e-9 in deflection, 1e-6 in sigma11; on the 3-D 20 x 3 x 3
    /// central beam (three balls per support) 10 put the deflection 1.0e-6 off native-newton,
    /// 100 1.2e-7 (the reaction's spread across the width, ~1/K).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_stiffness_factor: Option<f64>,
    /// Give each ball a support or pin wall holds the mass (and moment of inertia) that brings
    /// its Gershgorin row, wall spring included, down to the unwalled balls' highest: m (1 + K /
    /// (m omega_bulk^2)). A static answer does not depend on the masses; the wall's K / m no
    /// longer shortens the time step. Measured (docs/ENGINES.md, "ESyS's steps"): on the plane
    /// rows no walled row is the highest (nothing changes); on the 3-D 20 x 3 x 3 central beam
    /// (walls at 100 kn) the supports are made up to 5.9 times heavier, dt is 2.32 times longer
    /// and the steps 6,501 -> 3,001, deflection +1.16e-7 -> +1.17e-7 off native-newton.
    pub wall_ball_mass_scaling: bool,
    /// Distance (m) the load wall is kept from the loaded balls (its spring: load / distance).
    pub load_wall_distance_m: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            tolerance: 1e-6,
            max_steps: 0,
            damping_ratio: 1.0,
            kinetic_start: false,
            kinetic_interval: 50,
            dt_safety: 0.9,
            check_interval: 500,
            wall_stiffness_factor: None,
            wall_ball_mass_scaling: true,
            load_wall_distance_m: 1000.0,
        }
    }
}

impl Settings {
    /// Reads and validates `--set` values; every rejection names the key and the accepted range.
    pub fn from_options(opts: &RunOptions) -> Result<Settings> {
        let s = &opts.settings;
        s.check_keys(ENGINE, SETTING_KEYS)?;
        let d = Settings::default();
        Ok(Settings {
            tolerance: s.real("tolerance", d.tolerance, 1e-15, 1e-1)?,
            max_steps: s.integer("max_steps", d.max_steps, 0, 1_000_000_000)?,
            damping_ratio: s.real("damping_ratio", d.damping_ratio, 0.05, 10.0)?,
            kinetic_start: s.flag("kinetic_start", d.kinetic_start)?,
            kinetic_interval: s.integer("kinetic_interval", d.kinetic_interval, 1, 1_000_000)?,
            dt_safety: s.real("dt_safety", d.dt_safety, 1e-3, 1.0)?,
            check_interval: s.integer("check_interval", d.check_interval, 1, 1_000_000)?,
            wall_stiffness_factor: match s.get("wall_stiffness_factor") {
                Some(_) => Some(s.real("wall_stiffness_factor", 100.0, 1.0, 1e6)?),
                None => None,
            },
            wall_ball_mass_scaling: s.flag("wall_ball_mass_scaling", d.wall_ball_mass_scaling)?,
            load_wall_distance_m: s.real(
                "load_wall_distance_m",
                d.load_wall_distance_m,
                1.0,
                1e6,
            )?,
        })
    }
}
