//! The bonded network seen from the reduced unknowns: bonds grouped into classes that are equal
//! under the symmetry reduction (evaluated once each), the gradient of the energy on the free
//! DOFs, its tangent per bond, and the full model's residual norm.

use super::law::{self, ParallelConst, MAX_ROTATION_RAD};
use crate::error::{Error, Result};
use crate::model::law::{self as bond_law, BondForce};
use crate::model::{BondModel, Model};
use crate::solver::implicit::Factored;
use rayon::prelude::*;
use std::collections::HashMap;

/// A bond that is not evaluated: its energy is zero at every state of the reduced problem.
const INERT: usize = usize::MAX;

/// One class of bonds with the same energy as a function of the reduced unknowns.
struct Class {
    /// The model's bond that stands for the class.
    bond: usize,
    /// How many bonds of the full model it stands for.
    count: f64,
    /// Per end, per DOF: index in the reduced system (None if held) and sign.
    dofs: [[(Option<usize>, f64); 6]; 2],
}

pub struct Network {
    ndof: usize,
    classes: Vec<Class>,
    class_of: Vec<usize>,
    parallel: Vec<ParallelConst>,
    /// Per reduced DOF: the number of full-model particles it stands for, and the radius
    /// dividing a moment (1 for translations), for the full model's residual norm.
    multiplicity: Vec<f64>,
    unit: Vec<f64>,
    inert: usize,
}

/// Gradient and tangent of every class at one state.
pub struct State {
    /// dPi_internal / dq on the reduced DOFs.
    pub gradient: Vec<f64>,
    per_class: Vec<ClassState>,
}

enum ClassState {
    Central {
        force_on_i: [f64; 3],
        h: [[f64; 3]; 3],
    },
    Parallel {
        /// dU/dq in (u_i, theta_i, u_j, theta_j).
        g: [f64; 12],
        spring: [f64; 3],
        h: Box<[[f64; 12]; 12]>,
    },
}

impl Network {
    pub fn new(model: &Model, factored: &Factored) -> Result<Network> {
        let ndof = model.dofs_per_particle();
        let red = factored.reduction();
        let mut classes: Vec<Class> = Vec::new();
        let mut class_of = vec![INERT; model.bonds.len()];
        let mut key_to_class: HashMap<Vec<u64>, usize> = HashMap::new();
        let mut inert = 0;
        // Bonds can be equal under the reduction only where it maps several particles onto one
        // with the same signs (the rows of the plane problem); elsewhere every bond is a class.
        let rows = model
            .bonds
            .iter()
            .any(|b| red.rep_of[b.i] == red.rep_of[b.j] && red.sign[b.i] == red.sign[b.j]);
        for (k, b) in model.bonds.iter().enumerate() {
            let rep = [red.rep_of[b.i], red.rep_of[b.j]];
            let sign = [red.sign[b.i], red.sign[b.j]];
            let d = scaled(model.bond_normal(b), b.rest_length_m);
            if rep[0] == rep[1] && sign[0] == sign[1] && moves_rigidly(factored, rep[0], d, ndof) {
                inert += 1;
                continue;
            }
            let key = if rows {
                class_key(model, b, rep, sign, d)
            } else {
                Vec::new()
            };
            let new_class = classes.len();
            let c = if rows {
                *key_to_class.entry(key).or_insert(new_class)
            } else {
                new_class
            };
            if c == new_class {
                classes.push(Class {
                    bond: k,
                    count: 0.0,
                    dofs: std::array::from_fn(|e| {
                        std::array::from_fn(|a| {
                            let idx = if a < ndof {
                                factored.dof_index(rep[e], a)
                            } else {
                                None
                            };
                            (idx, sign[e][a])
                        })
                    }),
                });
            }
            classes[c].count += 1.0;
            class_of[k] = c;
        }
        let parallel = if model.bond_model == BondModel::ParallelBond {
            classes
                .iter()
                .map(|c| {
                    let b = &model.bonds[c.bond];
                    let (ri, rj) = bond_law::contact_arms(model, b);
                    ParallelConst {
                        d: scaled(model.bond_normal(b), b.rest_length_m),
                        l0: b.rest_length_m,
                        rho_i: ri,
                        rho_j: rj,
                        kn: b.stiffness.kn_n_per_m,
                        ks: bond_law::shear_stiffness(model, b),
                        kb: b.stiffness.kb_nm_per_rad,
                        kt: b.stiffness.kt_nm_per_rad,
                    }
                })
                .collect()
        } else {
            Vec::new()
        };
        let n = factored.stats.free_dofs;
        let mut multiplicity = vec![0.0; n];
        let mut unit = vec![1.0; n];
        for p in 0..model.particles.len() {
            let r = red.rep_of[p];
            for a in 0..ndof {
                if let Some(k) = factored.dof_index(r, a) {
                    multiplicity[k] += 1.0;
                    if a >= 3 {
                        unit[k] = model.particles[red.reps[r]].radius_m;
                    }
                }
            }
        }
        if multiplicity.contains(&0.0) {
            return Err(Error::Numerical(
                "a reduced DOF stands for no particle of the full model".into(),
            ));
        }
        Ok(Network {
            ndof,
            classes,
            class_of,
            parallel,
            multiplicity,
            unit,
            inert,
        })
    }

    /// How many classes of bonds the network evaluates.
    pub fn class_count(&self) -> usize {
        self.classes.len()
    }

    /// The model's bond that stands for class `c`.
    pub fn class_bond(&self, c: usize) -> usize {
        self.classes[c].bond
    }

    /// The class of the model's bond `k` (None for a bond that carries nothing at any state).
    pub fn class_of(&self, k: usize) -> Option<usize> {
        (self.class_of[k] != INERT).then_some(self.class_of[k])
    }

    /// Displacement and rotation vector of end `e` (0: i, 1: j) of class `c` at the reduced
    /// unknowns `x`, in the full model's coordinates (zero rotations for the central model).
    pub fn end_state(&self, c: usize, e: usize, x: &[f64]) -> ([f64; 3], [f64; 3]) {
        let cl = &self.classes[c];
        let value = |a: usize| -> f64 {
            if a >= self.ndof {
                return 0.0;
            }
            let (idx, s) = cl.dofs[e][a];
            idx.map(|k| s * x[k]).unwrap_or(0.0)
        };
        ([0, 1, 2].map(value), [3, 4, 5].map(value))
    }

    /// The reduced gradient of per-class generalized forces `g` (dPi/dq of each class's bond in
    /// (u_i, theta_i, u_j, theta_j), the full model's coordinates; (u_i, u_j) first for the
    /// central model).
    pub fn assemble(&self, g: &[[f64; 12]], n: usize) -> Vec<f64> {
        let mut gradient = vec![0.0; n];
        for (c, g) in self.classes.iter().zip(g) {
            for e in 0..2 {
                for a in 0..self.ndof {
                    if let (Some(k), s) = c.dofs[e][a] {
                        gradient[k] += c.count * s * g[e * self.ndof + a];
                    }
                }
            }
        }
        gradient
    }

    /// The class counts, for the report.
    pub fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "classes": self.classes.len(),
            "bonds": self.class_of.len(),
            "inert": self.inert,
        })
    }

    /// Forces per particle of the full model summed onto the reduced DOFs.
    pub fn reduced_load(&self, factored: &Factored, forces: &[[f64; 3]]) -> Vec<f64> {
        let red = factored.reduction();
        let mut out = vec![0.0; factored.stats.free_dofs];
        for (p, f) in forces.iter().enumerate() {
            for a in 0..3 {
                if let Some(k) = factored.dof_index(red.rep_of[p], a) {
                    out[k] += red.sign[p][a] * f[a];
                }
            }
        }
        out
    }

    /// |f| of the model's full load (N).
    pub fn load_norm(&self, model: &Model) -> f64 {
        model
            .loads
            .iter()
            .map(|(_, l)| bond_law::dot(*l, *l))
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE)
    }

    /// The full model's |R| from the reduced residual: each reduced DOF stands for m particles
    /// whose residuals are its own over m (by symmetry), so it adds R_k^2 / m; moments over R.
    pub fn residual_norm(&self, r: &[f64]) -> f64 {
        r.iter()
            .zip(&self.multiplicity)
            .zip(&self.unit)
            .map(|((v, m), u)| (v / u).powi(2) / m)
            .sum::<f64>()
            .sqrt()
    }

    /// The residual's rounding floor at `x`: rounding each displacement to the nearest double
    /// moves its DOF's force by up to u K_kk |x_k| (u = eps/2 the unit roundoff, `diagonal`
    /// the tangent's diagonal), normed as the residual.
    pub fn floor_norm(&self, diagonal: &[f64], x: &[f64]) -> f64 {
        let per_dof: Vec<f64> = (0..x.len())
            .map(|k| 0.5 * f64::EPSILON * diagonal[k] * x[k].abs())
            .collect();
        self.residual_norm(&per_dof)
    }

    /// Gradient and per-class tangent at the reduced unknowns `x`.
    pub fn evaluate(&self, model: &Model, x: &[f64]) -> Result<State> {
        let value = |c: &Class, e: usize, a: usize| -> f64 {
            let (idx, s) = c.dofs[e][a];
            idx.map(|k| s * x[k]).unwrap_or(0.0)
        };
        let per_class: Vec<ClassState> = self
            .classes
            .par_iter()
            .enumerate()
            .map(|(ci, c)| {
                let b = &model.bonds[c.bond];
                let u = [0, 1].map(|e| [0, 1, 2].map(|a| value(c, e, a)));
                if self.ndof == 3 {
                    let du = bond_law::sub(u[1], u[0]);
                    let d = scaled(model.bond_normal(b), b.rest_length_m);
                    let (force_on_i, h) =
                        law::central(d, b.rest_length_m, b.stiffness.kn_n_per_m, du);
                    return ClassState::Central { force_on_i, h };
                }
                let th = [0, 1].map(|e| [3, 4, 5].map(|a| value(c, e, a)));
                let pc = &self.parallel[ci];
                let out = law::parallel_energy(pc, u, th);
                ClassState::Parallel {
                    g: out.energy.g,
                    spring: law::spring_moment(pc, &out),
                    h: Box::new(out.energy.h),
                }
            })
            .collect();
        let mut gradient = vec![0.0; x.len()];
        let mut max_rotation = 0.0f64;
        for (c, st) in self.classes.iter().zip(&per_class) {
            let g: [f64; 12] = match st {
                ClassState::Central { force_on_i, .. } => {
                    let f = force_on_i;
                    [
                        -f[0], -f[1], -f[2], f[0], f[1], f[2], 0., 0., 0., 0., 0., 0.,
                    ]
                }
                ClassState::Parallel { g, .. } => *g,
            };
            for e in 0..2 {
                for a in 0..self.ndof {
                    if let (Some(k), s) = c.dofs[e][a] {
                        gradient[k] += c.count * s * g[e * self.ndof + a];
                    }
                }
            }
        }
        for c in &self.classes {
            if self.ndof == 6 {
                for e in 0..2 {
                    let t: f64 = (3..6).map(|a| value(c, e, a).powi(2)).sum::<f64>().sqrt();
                    max_rotation = max_rotation.max(t);
                }
            }
        }
        if max_rotation > MAX_ROTATION_RAD || gradient.iter().any(|v| !v.is_finite()) {
            return Err(Error::Numerical(format!(
                "the Newton iterate left the range of the rotation-vector parametrisation \
                 (largest ball rotation {max_rotation:.3} rad, allowed {MAX_ROTATION_RAD} rad) or \
                 produced a non-finite force: use more load increments (--set increments=N)"
            )));
        }
        Ok(State {
            gradient,
            per_class,
        })
    }

    /// The tangent of the model's bond k at `state`, in `bond_law::bond_stiffness_matrix`'s
    /// layout (zero for an inert bond).
    pub fn tangent(&self, state: &State, k: usize) -> [[f64; 12]; 12] {
        let c = self.class_of[k];
        let mut out = [[0.0; 12]; 12];
        if c == INERT {
            return out;
        }
        match &state.per_class[c] {
            ClassState::Central { h, .. } => {
                for r in 0..3 {
                    for s in 0..3 {
                        out[r][s] = h[r][s];
                        out[r][s + 3] = -h[r][s];
                        out[r + 3][s] = -h[r][s];
                        out[r + 3][s + 3] = h[r][s];
                    }
                }
                out
            }
            ClassState::Parallel { h, .. } => **h,
        }
    }

    /// Every bond's force (its class's; zero for an inert bond).
    pub fn bond_forces(&self, model: &Model, state: &State) -> Vec<BondForce> {
        (0..model.bonds.len())
            .map(|k| {
                let c = self.class_of[k];
                if c == INERT {
                    return BondForce::default();
                }
                match &state.per_class[c] {
                    ClassState::Central { force_on_i, .. } => BondForce {
                        force_on_i_n: *force_on_i,
                        moment_on_i_nm: [0.0; 3],
                    },
                    ClassState::Parallel { g, spring, .. } => BondForce {
                        force_on_i_n: [-g[0], -g[1], -g[2]],
                        moment_on_i_nm: *spring,
                    },
                }
            })
            .collect()
    }
}

/// What makes two bonds' energies the same function of the reduced unknowns: their ends'
/// representatives and signs, reference vector, arms and stiffness (exact bits).
fn class_key(
    model: &Model,
    b: &crate::model::Bond,
    rep: [usize; 2],
    sign: [[f64; 6]; 2],
    d: [f64; 3],
) -> Vec<u64> {
    let (ri, rj) = bond_law::contact_arms(model, b);
    let s = &b.stiffness;
    let mut key: Vec<u64> = vec![rep[0] as u64, rep[1] as u64];
    key.extend(sign.iter().flatten().map(|v| v.to_bits()));
    key.extend(d.iter().map(|v| v.to_bits()));
    key.extend(
        [
            ri,
            rj,
            s.kn_n_per_m,
            s.ks_n_per_m,
            s.kb_nm_per_rad,
            s.kt_nm_per_rad,
            bond_law::shear_stiffness(model, b),
        ]
        .map(f64::to_bits),
    );
    key
}

fn scaled(v: [f64; 3], s: f64) -> [f64; 3] {
    [v[0] * s, v[1] * s, v[2] * s]
}

/// A bond joining two particles that the reduction moves alike (same representative, same signs:
/// the rows of the plane problem) has du = 0 and no relative rotation; it is unstrained at every
/// state if the representative's free rotations are about axes along the bond (then
/// (Q - I) D = 0), or it has no rotations at all.
fn moves_rigidly(factored: &Factored, rep: usize, d: [f64; 3], ndof: usize) -> bool {
    if ndof == 3 {
        return true;
    }
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    (0..3).all(|axis| {
        if factored.dof_index(rep, 3 + axis).is_none() {
            return true;
        }
        // |e_axis x d| = length of d's part normal to the axis.
        let normal: f64 = (0..3)
            .filter(|&a| a != axis)
            .map(|a| d[a] * d[a])
            .sum::<f64>()
            .sqrt();
        normal <= 1e-12 * len
    })
}
