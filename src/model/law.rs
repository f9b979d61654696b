//! The small-strain bond law: forces and moments from displacements and rotations, and the bond
//! stiffness matrix that the exact solver assembles.
//!
//! For a bond from ball i to ball j with unit normal n, the contact point sits at the arm
//! rho_i = L0 R_i / (R_i + R_j) from i along n (L0 the rest length): R_i itself for touching balls;
//! for balls with a gap (polydisperse or perturbed lattices) the arms still add up to L0, so that a
//! rigid rotation stays force-free.
//! Its relative displacement (rotations included) is
//!   delta = u_j - u_i + rho_i n x theta_i + rho_j n x theta_j,
//! the relative rotation is omega = theta_j - theta_i, and
//!   F_i = Kc delta,  Kc = KN n n^T + alpha0 KS (I - n n^T)          (force on i; F_j = -F_i)
//!   M_i^spring = Kr omega,  Kr = KB (I - n n^T) + KT n n^T          (spring moment on i)
//!   M_i = rho_i n x F_i + M_i^spring,  M_j = (-rho_j n) x F_j - M_i^spring.
//! alpha0 = (R_i + R_j)/L0 is 1 for touching balls; for balls with a gap it is the small-strain
//! limit of the shear increment of YADE's CohFrict law without granular ratcheting, which the
//! explicit solver and YADE step (`solver::explicit::kernel`), so all engines solve one problem.
//! These are -dU/dq of U = delta.Kc.delta/2 + omega.Kr.omega/2, so the stiffness matrix is
//! B^T Kc B + C^T Kr C with delta = B q, omega = C q.

use crate::model::{Bond, Model};
use serde::{Deserialize, Serialize};

/// What a bond exerts on its particle i (the one with the lower id). On j: the opposite force
/// and the moments of the law above.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BondForce {
    /// Force on particle i (N). Tension pulls i toward j.
    pub force_on_i_n: [f64; 3],
    /// Spring moment (bending + twisting) on particle i (N m); zero for central bonds.
    pub moment_on_i_nm: [f64; 3],
}

impl BondForce {
    /// Normal force, tension positive (N).
    pub fn normal_n(&self, n: [f64; 3]) -> f64 {
        dot(self.force_on_i_n, n)
    }
    /// Shear force vector (N).
    pub fn shear_n(&self, n: [f64; 3]) -> [f64; 3] {
        let fn_ = self.normal_n(n);
        sub(self.force_on_i_n, scale(n, fn_))
    }
    /// Twisting moment about n (N m).
    pub fn twist_nm(&self, n: [f64; 3]) -> f64 {
        dot(self.moment_on_i_nm, n)
    }
    /// Bending moment vector, normal to n (N m).
    pub fn bending_nm(&self, n: [f64; 3]) -> [f64; 3] {
        sub(self.moment_on_i_nm, scale(n, self.twist_nm(n)))
    }
}

pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Distances from the centres of i and j to the bond's contact point (m).
pub fn contact_arms(model: &Model, b: &Bond) -> (f64, f64) {
    let (ri, rj) = (model.particles[b.i].radius_m, model.particles[b.j].radius_m);
    let s = b.rest_length_m / (ri + rj);
    (ri * s, rj * s)
}

/// The shear stiffness the bond law applies, alpha0 KS with alpha0 = (R_i + R_j)/L0 (N/m).
pub fn shear_stiffness(model: &Model, b: &Bond) -> f64 {
    let (ri, rj) = (model.particles[b.i].radius_m, model.particles[b.j].radius_m);
    b.stiffness.ks_n_per_m * (ri + rj) / b.rest_length_m
}

/// Kc v (or Kr v with the roles of the two constants given): k_par n (n.v) + k_perp (v - n (n.v)).
fn split_apply(n: [f64; 3], k_par: f64, k_perp: f64, v: [f64; 3]) -> [f64; 3] {
    let vn = dot(n, v);
    let perp = sub(v, scale(n, vn));
    add(scale(n, k_par * vn), scale(perp, k_perp))
}

/// Small-strain force and moment of one bond. `rot` is None for the central model.
pub fn bond_force(
    model: &Model,
    b: &Bond,
    disp: &[[f64; 3]],
    rot: Option<&[[f64; 3]]>,
) -> BondForce {
    let n = model.bond_normal(b);
    let k = &b.stiffness;
    let mut delta = sub(disp[b.j], disp[b.i]);
    let mut omega = [0.0; 3];
    if let Some(rot) = rot {
        let (ri, rj) = contact_arms(model, b);
        delta = add(
            delta,
            add(scale(cross(n, rot[b.i]), ri), scale(cross(n, rot[b.j]), rj)),
        );
        omega = sub(rot[b.j], rot[b.i]);
    }
    BondForce {
        force_on_i_n: split_apply(n, k.kn_n_per_m, shear_stiffness(model, b), delta),
        moment_on_i_nm: if rot.is_some() {
            split_apply(n, k.kt_nm_per_rad, k.kb_nm_per_rad, omega)
        } else {
            [0.0; 3]
        },
    }
}

/// Small-strain forces of all bonds.
pub fn bond_forces(model: &Model, disp: &[[f64; 3]], rot: Option<&[[f64; 3]]>) -> Vec<BondForce> {
    use rayon::prelude::*;
    model
        .bonds
        .par_iter()
        .map(|b| bond_force(model, b, disp, rot))
        .collect()
}

/// The unbalanced load of every particle: its external load plus what its bonds exert on it
/// (N, N m).
pub fn unbalanced_loads(model: &Model, forces: &[BondForce]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let (mut f, m) = particle_loads(model, forces);
    for &(p, load) in &model.loads {
        f[p] = add(f[p], load);
    }
    (f, m)
}

/// |unbalanced force on the free DOFs| / |load|, moments over R, with rotational DOFs when
/// `rotations`: the one residual every solver and engine reports.
pub fn relative_residual(model: &Model, rotations: bool, forces: &[BondForce]) -> f64 {
    let (f, m) = unbalanced_loads(model, forces);
    relative_residual_of(model, rotations, &f, &m)
}

/// As [`relative_residual`], from the unbalanced loads already summed. Scale-free: every force is
/// divided by the largest load component before it is squared, so that neither a tiny nor a huge
/// load under- or overflows the sums. Without a load it is the unbalanced force itself (N).
pub fn relative_residual_of(model: &Model, rotations: bool, f: &[[f64; 3]], m: &[[f64; 3]]) -> f64 {
    let scale = model
        .loads
        .iter()
        .flat_map(|(_, l)| l.iter().map(|c| c.abs()))
        .fold(0.0, f64::max);
    let scale = if scale > 0.0 && scale.is_finite() {
        scale
    } else {
        1.0
    };
    let mut sum = 0.0;
    for (p, fp) in f.iter().enumerate() {
        for a in 0..3 {
            if !model.fixed[p][a] {
                sum += (fp[a] / scale).powi(2);
            }
        }
        if rotations {
            let r = model.particles[p].radius_m;
            for a in 0..3 {
                if !model.fixed[p][3 + a] {
                    sum += (m[p][a] / r / scale).powi(2);
                }
            }
        }
    }
    let load: f64 = model
        .loads
        .iter()
        .map(|(_, l)| {
            let l = [l[0] / scale, l[1] / scale, l[2] / scale];
            dot(l, l)
        })
        .sum::<f64>();
    if load == 0.0 {
        return sum.sqrt() * scale;
    }
    (sum / load).sqrt()
}

/// Net force and moment on every particle from its bonds (N, N m).
pub fn particle_loads(model: &Model, forces: &[BondForce]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut f = vec![[0.0; 3]; model.particles.len()];
    let mut m = vec![[0.0; 3]; model.particles.len()];
    for (b, bf) in model.bonds.iter().zip(forces) {
        let n = model.bond_normal(b);
        f[b.i] = add(f[b.i], bf.force_on_i_n);
        f[b.j] = sub(f[b.j], bf.force_on_i_n);
        let (ri, rj) = contact_arms(model, b);
        let mi = add(cross(scale(n, ri), bf.force_on_i_n), bf.moment_on_i_nm);
        let mj = sub(
            cross(scale(n, -rj), scale(bf.force_on_i_n, -1.0)),
            bf.moment_on_i_nm,
        );
        m[b.i] = add(m[b.i], mi);
        m[b.j] = add(m[b.j], mj);
    }
    (f, m)
}

/// The bond's stiffness matrix in the DOFs (u_i, theta_i, u_j, theta_j): 12 x 12 for 6 DOF per
/// ball, the leading 6 x 6 of (u_i, u_j) for central bonds (returned in a 12 x 12 with the
/// layout [u_i, u_j, 0...] when `dofs == 3`).
pub fn bond_stiffness_matrix(model: &Model, b: &Bond, dofs: usize) -> [[f64; 12]; 12] {
    let n = model.bond_normal(b);
    let k = &b.stiffness;
    let mut out = [[0.0; 12]; 12];
    let kc = split_matrix(n, k.kn_n_per_m, shear_stiffness(model, b));
    if dofs == 3 {
        // delta = u_j - u_i: B = [-I, I].
        for r in 0..3 {
            for c in 0..3 {
                out[r][c] = kc[r][c];
                out[r][c + 3] = -kc[r][c];
                out[r + 3][c] = -kc[r][c];
                out[r + 3][c + 3] = kc[r][c];
            }
        }
        return out;
    }
    let (ri, rj) = contact_arms(model, b);
    // With B = [-I, Ri N, I, Rj N] (N = [n]x, N^T = -N) and C = [0, -I, 0, I], the 3 x 3 blocks
    // of B^T Kc B + C^T Kr C are built from P = Kc, Q = Kc N and S = N^T Kc N.
    let nx = skew(n);
    let p = kc;
    let q = mul3(&p, &nx);
    let s = mul3(&transpose3(&nx), &q);
    let kr = split_matrix(n, k.kt_nm_per_rad, k.kb_nm_per_rad);
    let qt = transpose3(&q);
    // Upper blocks (row block, column block) -> 3 x 3 value; the lower ones are their transposes.
    let blocks: [((usize, usize), Mat3); 10] = [
        ((0, 0), p),
        ((0, 1), scale3(&q, -ri)),
        ((0, 2), scale3(&p, -1.0)),
        ((0, 3), scale3(&q, -rj)),
        ((1, 1), add3(&scale3(&s, ri * ri), &kr)),
        ((1, 2), scale3(&qt, ri)),
        ((1, 3), add3(&scale3(&s, ri * rj), &scale3(&kr, -1.0))),
        ((2, 2), p),
        ((2, 3), scale3(&q, rj)),
        ((3, 3), add3(&scale3(&s, rj * rj), &kr)),
    ];
    for ((bi, bj), m) in blocks {
        for r in 0..3 {
            for c in 0..3 {
                out[3 * bi + r][3 * bj + c] = m[r][c];
                out[3 * bj + c][3 * bi + r] = m[r][c];
            }
        }
    }
    out
}

type Mat3 = [[f64; 3]; 3];

fn mul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| {
        std::array::from_fn(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c])
    })
}
fn transpose3(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| a[c][r]))
}
fn scale3(a: &[[f64; 3]; 3], s: f64) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| a[r][c] * s))
}
fn add3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| a[r][c] + b[r][c]))
}

fn split_matrix(n: [f64; 3], k_par: f64, k_perp: f64) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            let nn = n[r] * n[c];
            m[r][c] = k_par * nn + k_perp * (if r == c { 1.0 } else { 0.0 } - nn);
        }
    }
    m
}

/// [n]x: the matrix with [n]x v = n x v.
fn skew(n: [f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::lattice::BondKind;
    use crate::model::spec::Scene;
    use crate::model::stiffness::BondStiffness;
    use crate::model::Particle;

    /// Two balls of radius 0.5 at (0,0,0) and (1,0,0) with KN=1, KS=2, KB=3, KT=4.
    fn pair() -> Model {
        let s = Scene::from_toml(
            "[lattice]\nnx=3\nny=1\nnz=1\nspacing_m=1.0\n[material]\nyoungs_modulus_pa=1.0\n\
             [bond]\nmodel=\"parallel-bond\"\nalpha=1.0\n[load]\ntotal_force_n=1.0\n",
            "pair",
        )
        .unwrap();
        let mut m = Model::from_scene(&s).unwrap();
        let p = |x: f64| Particle {
            position_m: [x, 0.0, 0.0],
            radius_m: 0.5,
            mass_kg: 1.0,
            inertia_kg_m2: 0.1,
            grid: [0, 0, 0],
        };
        m.particles = vec![p(0.0), p(1.0)];
        m.bonds = vec![Bond {
            i: 0,
            j: 1,
            kind: BondKind::Axis,
            stiffness: BondStiffness {
                kn_n_per_m: 1.0,
                ks_n_per_m: 2.0,
                kb_nm_per_rad: 3.0,
                kt_nm_per_rad: 4.0,
            },
            rest_length_m: 1.0,
        }];
        m
    }

    fn force(m: &Model, q: [f64; 12]) -> BondForce {
        let disp = [[q[0], q[1], q[2]], [q[6], q[7], q[8]]];
        let rot = [[q[3], q[4], q[5]], [q[9], q[10], q[11]]];
        bond_force(m, &m.bonds[0], &disp, Some(&rot))
    }

    #[test]
    fn hand_derived_forces_for_each_dof() {
        let m = pair();
        let unit = |k: usize| {
            let mut q = [0.0; 12];
            q[k] = 1.0;
            q
        };
        // u_jx = 1: stretch, tension KN pulls i toward j.
        assert_eq!(force(&m, unit(6)).force_on_i_n, [1.0, 0.0, 0.0]);
        // u_jy = 1: shear KS on i along +y.
        assert_eq!(force(&m, unit(7)).force_on_i_n, [0.0, 2.0, 0.0]);
        // theta_iz = 1: contact point of i moves by R n x theta... n x z = -y: delta = -0.5 y.
        assert_eq!(force(&m, unit(5)).force_on_i_n, [0.0, -1.0, 0.0]);
        // theta_jz = 1: delta = R_j n x theta_j = 0.5 (x cross z) = -0.5 y.
        assert_eq!(force(&m, unit(11)).force_on_i_n, [0.0, -1.0, 0.0]);
        // theta_jy = 1: bending KB; theta_jx = 1: twisting KT.
        assert_eq!(force(&m, unit(10)).moment_on_i_nm, [0.0, 3.0, 0.0]);
        assert_eq!(force(&m, unit(9)).moment_on_i_nm, [4.0, 0.0, 0.0]);
    }

    #[test]
    fn rigid_motion_gives_no_force() {
        let m = pair();
        // translation
        let f = force(
            &m,
            [0.3, -0.2, 0.7, 0.0, 0.0, 0.0, 0.3, -0.2, 0.7, 0.0, 0.0, 0.0],
        );
        assert_eq!(f, BondForce::default());
        // small rigid rotation theta about the origin: u = theta x x.
        let th = [1e-6, -2e-6, 3e-6];
        let uj = cross(th, [1.0, 0.0, 0.0]);
        let f = force(
            &m,
            [
                0.0, 0.0, 0.0, th[0], th[1], th[2], uj[0], uj[1], uj[2], th[0], th[1], th[2],
            ],
        );
        for c in 0..3 {
            assert!(f.force_on_i_n[c].abs() < 1e-20 && f.moment_on_i_nm[c].abs() < 1e-20);
        }
    }

    #[test]
    fn rigid_rotation_of_balls_with_a_gap_gives_no_force() {
        let mut m = pair();
        m.particles[0].radius_m = 0.3;
        m.particles[1].radius_m = 0.1;
        let th = [2e-6, 1e-6, -3e-6];
        let uj = cross(th, [1.0, 0.0, 0.0]);
        let f = force(
            &m,
            [
                0.0, 0.0, 0.0, th[0], th[1], th[2], uj[0], uj[1], uj[2], th[0], th[1], th[2],
            ],
        );
        for c in 0..3 {
            assert!(f.force_on_i_n[c].abs() < 1e-20 && f.moment_on_i_nm[c].abs() < 1e-20);
        }
        assert_eq!(contact_arms(&m, &m.bonds[0]), (0.75, 0.25));
    }

    #[test]
    fn matrix_is_the_derivative_of_the_forces() {
        let m = pair();
        let k = bond_stiffness_matrix(&m, &m.bonds[0], 6);
        for c in 0..12 {
            let mut q = [0.0; 12];
            q[c] = 1.0;
            let bf = force(&m, q);
            let (f, mo) = particle_loads(&m, &[bf]);
            let gen = [f[0], mo[0], f[1], mo[1]].concat();
            for r in 0..12 {
                // generalised force = -K q
                assert!((gen[r] + k[r][c]).abs() < 1e-12, "K[{r}][{c}]");
                assert!((k[r][c] - k[c][r]).abs() < 1e-12);
            }
        }
    }
}
