//! The time step of a YADE run (a Gershgorin bound of the highest frequency, shrunk for local
//! damping) and the blocked DOFs of a ball.

use super::*;

// DEDUPE: the same Gershgorin bound as solver/explicit/stiffness.rs (`bound`); the lead moves one
// copy into the model layer (issue 17), after which this calls it.
/// Upper bound of the highest angular frequency (rad/s) of the free DOFs, rotations included:
/// Gershgorin's circle theorem on M^-1/2 K M^-1/2, summing |K_ab| bond by bond (which can only
/// overestimate), with the ball mass for translations and its moment of inertia for rotations.
pub fn max_frequency_bound_rad_s(model: &Model) -> f64 {
    let ndof = model.dofs_per_particle();
    let mut row_sum = vec![0.0f64; model.particles.len() * ndof];
    let inertia = |p: usize, a: usize| {
        if a < 3 {
            model.particles[p].mass_kg
        } else {
            model.particles[p].inertia_kg_m2
        }
    };
    for b in &model.bonds {
        let k = bond_stiffness_matrix(model, b, ndof);
        let dof = |local: usize| -> (usize, usize) {
            if local < ndof {
                (b.i, local)
            } else {
                (b.j, local - ndof)
            }
        };
        for r in 0..2 * ndof {
            let (pr, ar) = dof(r);
            if model.fixed[pr][ar] {
                continue;
            }
            let mr = inertia(pr, ar);
            for c in 0..2 * ndof {
                let (pc, ac) = dof(c);
                if model.fixed[pc][ac] {
                    continue;
                }
                row_sum[pr * ndof + ar] += k[r][c].abs() / (mr * inertia(pc, ac)).sqrt();
            }
        }
    }
    row_sum.iter().cloned().fold(0.0, f64::max).sqrt()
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
