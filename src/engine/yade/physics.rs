//! The time step and the masses of a YADE run (a bound of the highest frequency, shrunk for
//! local damping; masses physical or scaled as native-explicit scales them) and the blocked DOFs
//! of a ball.

use super::*;
use crate::model::modes::bound::{bound, scaled_masses, NodeStiffness};

/// The masses and the time step a YADE run is given.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub dt_s: f64,
    pub mass_kg: Vec<f64>,
    pub inertia_kg_m2: Vec<f64>,
}

impl Step {
    /// The physical masses with a given step.
    pub fn physical(model: &Model, dt_s: f64) -> Step {
        Step {
            dt_s,
            mass_kg: model.particles.iter().map(|p| p.mass_kg).collect(),
            inertia_kg_m2: model.particles.iter().map(|p| p.inertia_kg_m2).collect(),
        }
    }

    /// The run's masses and step: physical masses with [`stable_time_step_s`], or the masses
    /// native-explicit's mass scaling gives (`model::modes::bound::scaled_masses`: every ball
    /// the nodal bound of the stiffest one) with the same bound native-explicit steps by
    /// (`bound`, 2 / sqrt(lambda)), shrunk by sqrt(1 + D) for local damping, times the safety
    /// factor. So YADE and native-explicit on one scheme run the same dynamical system.
    pub fn of(model: &Model, settings: &Settings) -> Step {
        let d = settings.integrator_damping();
        if !settings.mass_scaling {
            return Step::physical(model, stable_time_step_s(model, d, settings.dt_safety));
        }
        let k = NodeStiffness::of(model);
        let physical = Step::physical(model, 0.0);
        let (mass_kg, inertia_kg_m2) =
            scaled_masses(model, &k, &physical.mass_kg, &physical.inertia_kg_m2);
        let b = bound(model, &k, &mass_kg, &inertia_kg_m2);
        Step {
            dt_s: settings.dt_safety * b.dt_critical_s / (1.0 + d).sqrt(),
            mass_kg,
            inertia_kg_m2,
        }
    }
}

/// A stable time step (s) for YADE's leapfrog with local damping D: the undamped bound 2/omega_max
/// shrunk by sqrt(1 + D), because local damping can amplify a force by up to (1 + D)
/// (docs/ENGINES.md), times the safety factor.
pub fn stable_time_step_s(model: &Model, damping: f64, safety: f64) -> f64 {
    let omega = max_frequency_bound_rad_s(model);
    safety * 2.0 / omega / (1.0 + damping).sqrt()
}

/// YADE's blockedDOFs string of a particle: x y z for held translations, X Y Z for held
/// rotations; all rotations of the central model (3 DOF per ball) are held.
pub fn blocked_dofs(model: &Model, p: usize) -> String {
    let f = &model.fixed[p];
    let mut s = String::new();
    for (a, c) in ['x', 'y', 'z'].iter().enumerate() {
        if f[a] {
            s.push(*c);
        }
    }
    for (a, c) in ['X', 'Y', 'Z'].iter().enumerate() {
        if model.bond_model == BondModel::Central || f[3 + a] {
            s.push(*c);
        }
    }
    s
}
