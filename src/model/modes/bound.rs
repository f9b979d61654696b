//! Stability bound of the explicit step and mass scaling, from the small-strain stiffness matrix
//! of the constrained model (`law::bond_stiffness_matrix`), rotational DOFs included.
//!
//! Two safe upper bounds on the highest eigenvalue of M^-1 K; the smaller one is used:
//! - Gershgorin, per free DOF a: lambda <= max_a sum_b |K_ab| / m_a;
//! - nodal blocks: every bond matrix is B^T D B with B = [B_i, B_j], so
//!   q^T K_bond q <= 2 (q_i^T K_ii q_i + q_j^T K_jj q_j), hence K <= 2 blockdiag(K) and
//!   lambda <= max_i lambda_max(2 M_i^-1/2 K_ii M_i^-1/2), K_ii the 3x3 or 6x6 block of ball i.
//!
//! Leapfrog is stable for dt < 2 / sqrt(lambda).

use crate::model::law::bond_stiffness_matrix;
use crate::model::{Model, DOF_NAMES};
use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;

/// Diagonal blocks and off-block absolute row sums of the constrained stiffness, per particle.
pub struct NodeStiffness {
    ndof: usize,
    /// K_ii, row-major ndof x ndof, fixed DOFs' rows and columns zeroed.
    blocks: Vec<[f64; 36]>,
    /// sum over other particles' free DOFs b of |K_ab|, per DOF a.
    off_abs: Vec<[f64; 6]>,
    free: Vec<[bool; 6]>,
}

impl NodeStiffness {
    pub fn of(model: &Model) -> NodeStiffness {
        let ndof = model.dofs_per_particle();
        let n = model.particles.len();
        let free: Vec<[bool; 6]> = model
            .fixed
            .iter()
            .map(|f| std::array::from_fn(|a| !f[a]))
            .collect();
        let mut blocks = vec![[0.0; 36]; n];
        let mut off_abs = vec![[0.0; 6]; n];
        for b in &model.bonds {
            let k = bond_stiffness_matrix(model, b, ndof);
            let ends = [(b.i, 0usize), (b.j, ndof)];
            for &(p, op) in &ends {
                for &(q, oq) in &ends {
                    for a in 0..ndof {
                        if !free[p][a] {
                            continue;
                        }
                        for c in 0..ndof {
                            if !free[q][c] {
                                continue;
                            }
                            let v = k[op + a][oq + c];
                            if p == q {
                                blocks[p][a * 6 + c] += v;
                            } else {
                                off_abs[p][a] += v.abs();
                            }
                        }
                    }
                }
            }
        }
        NodeStiffness {
            ndof,
            blocks,
            off_abs,
            free,
        }
    }

    /// Largest eigenvalue of 2 M_p^-1/2 K_pp M_p^-1/2 over the free DOFs of p, with translational
    /// mass m and rotational inertia i.
    fn nodal(&self, p: usize, m: f64, i: f64, which: Which) -> f64 {
        let dofs: Vec<usize> = (0..self.ndof)
            .filter(|&a| self.free[p][a])
            .filter(|&a| match which {
                Which::All => true,
                Which::Translation => a < 3,
                Which::Rotation => a >= 3,
            })
            .collect();
        if dofs.is_empty() {
            return 0.0;
        }
        let w = |a: usize| if a < 3 { m } else { i };
        let mat = DMatrix::from_fn(dofs.len(), dofs.len(), |r, c| {
            let (a, b) = (dofs[r], dofs[c]);
            2.0 * self.blocks[p][a * 6 + b] / (w(a) * w(b)).sqrt()
        });
        SymmetricEigen::new(mat).eigenvalues.max().max(0.0)
    }

    /// Gershgorin bound of DOF a of particle p with mass w.
    fn gershgorin(&self, p: usize, a: usize, w: f64) -> f64 {
        if !self.free[p][a] {
            return 0.0;
        }
        let row: f64 = (0..self.ndof)
            .map(|c| self.blocks[p][a * 6 + c].abs())
            .sum();
        (row + self.off_abs[p][a]) / w
    }
}

#[derive(Clone, Copy)]
enum Which {
    All,
    Translation,
    Rotation,
}

/// The stability bound of a mass distribution.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Bound {
    /// Gershgorin bound on the highest eigenvalue of M^-1 K (1/s^2).
    pub gershgorin_per_s2: f64,
    /// Nodal-block bound (1/s^2).
    pub nodal_per_s2: f64,
    /// 2 / sqrt(min of the two) (s): leapfrog is stable below it.
    pub dt_critical_s: f64,
    /// The DOF that sets the smaller bound, in words.
    pub limiting_dof: String,
}

pub fn bound(model: &Model, k: &NodeStiffness, mass: &[f64], inertia: &[f64]) -> Bound {
    let n = model.particles.len();
    let per: Vec<(f64, usize, f64, usize)> = (0..n)
        .into_par_iter()
        .map(|p| {
            let nodal = k.nodal(p, mass[p], inertia[p], Which::All);
            let (mut g, mut ga) = (0.0, 0);
            for a in 0..k.ndof {
                let w = if a < 3 { mass[p] } else { inertia[p] };
                let v = k.gershgorin(p, a, w);
                if v > g {
                    g = v;
                    ga = a;
                }
            }
            (nodal, p, g, ga)
        })
        .collect();
    let (mut nodal, mut np) = (0.0, 0);
    let (mut gersh, mut gp, mut ga) = (0.0, 0, 0);
    for &(nv, p, g, a) in &per {
        if nv > nodal {
            nodal = nv;
            np = p;
        }
        if g > gersh {
            gersh = g;
            gp = p;
            ga = a;
        }
    }
    let lambda = nodal.min(gersh);
    let limiting_dof = if nodal <= gersh {
        format!("the DOFs of {}", model.describe_particle(np))
    } else {
        format!("{} of {}", DOF_NAMES[ga], model.describe_particle(gp))
    };
    Bound {
        gershgorin_per_s2: gersh,
        nodal_per_s2: nodal,
        dt_critical_s: if lambda > 0.0 {
            2.0 / lambda.sqrt()
        } else {
            f64::INFINITY
        },
        limiting_dof,
    }
}

/// Masses for statics: every ball gets the nodal bound of the stiffest ball with its physical
/// masses, translational and rotational parts balanced by their own stiffness. The static answer
/// does not depend on the masses; the step stays that of the physical model, and the softer balls
/// (on faces, edges, supports) no longer lag behind.
pub fn scaled_masses(
    model: &Model,
    k: &NodeStiffness,
    mass: &[f64],
    inertia: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let n = model.particles.len();
    let target = (0..n)
        .into_par_iter()
        .map(|p| k.nodal(p, mass[p], inertia[p], Which::All))
        .reduce(|| 0.0, f64::max);
    if target <= 0.0 {
        return (mass.to_vec(), inertia.to_vec());
    }
    let rot = k.ndof == 6;
    let pairs: Vec<(f64, f64)> = (0..n)
        .into_par_iter()
        .map(|p| {
            // Uncoupled choice: each part's own bound equals the target.
            let lt = k.nodal(p, 1.0, 1.0, Which::Translation);
            let lr = if rot {
                k.nodal(p, 1.0, 1.0, Which::Rotation)
            } else {
                0.0
            };
            let mut m = if lt > 0.0 { lt / target } else { mass[p] };
            let mut i = if lr > 0.0 { lr / target } else { inertia[p] };
            // Then both scaled so that the coupled block meets the target exactly.
            let l = k.nodal(p, m, i, Which::All);
            if l > 0.0 {
                m *= l / target;
                i *= l / target;
            }
            (m, i)
        })
        .collect();
    pairs.into_iter().unzip()
}

/// Upper bound of the highest angular frequency (rad/s) of the free DOFs, rotations included:
/// Gershgorin's circle theorem on M^-1/2 K M^-1/2, summing |K_ab| bond by bond (which can only
/// overestimate), with the ball mass for translations and its moment of inertia for rotations:
/// the physical masses' bound, which YADE's time step is set from (`bound` is the explicit
/// solver's, on M^-1 K with the masses in use).
pub fn max_frequency_bound_rad_s(model: &Model) -> f64 {
    let inertia = |p: usize, a: usize| {
        if a < 3 {
            model.particles[p].mass_kg
        } else {
            model.particles[p].inertia_kg_m2
        }
    };
    gershgorin_rows(model, |p, a| !model.fixed[p][a], inertia)
        .into_iter()
        .fold(0.0, f64::max)
        .sqrt()
}

/// Per DOF (particle-major, `dofs_per_particle` each), the Gershgorin row sum of the bonds'
/// M^-1/2 K M^-1/2 over the DOFs where `free(particle, axis)`, with `inertia(particle, axis)`
/// the mass or moment of inertia of each: sum_c |K_rc| / sqrt(m_r m_c). Held rows are 0.
pub fn gershgorin_rows(
    model: &Model,
    free: impl Fn(usize, usize) -> bool,
    inertia: impl Fn(usize, usize) -> f64,
) -> Vec<f64> {
    let ndof = model.dofs_per_particle();
    let mut row_sum = vec![0.0f64; model.particles.len() * ndof];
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
            if !free(pr, ar) {
                continue;
            }
            let mr = inertia(pr, ar);
            for c in 0..2 * ndof {
                let (pc, ac) = dof(c);
                if !free(pc, ac) {
                    continue;
                }
                row_sum[pr * ndof + ar] += k[r][c].abs() / (mr * inertia(pc, ac)).sqrt();
            }
        }
    }
    row_sum
}
