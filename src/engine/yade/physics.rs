//! The time step of a YADE run (a Gershgorin bound of the highest frequency, shrunk for local
//! damping) and the blocked DOFs of a ball.

use super::*;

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
