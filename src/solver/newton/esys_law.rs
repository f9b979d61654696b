//! ESyS-Particle's rotational bond (`RotBondPrms` with `scaling=False`, ESyS-Particle 2.3.5, the
//! Debian package) as a total law the path solver (`incremental`) equilibrates: the exact static
//! answer of the law `--engine esys` steps.
//!
//! Read from ESyS-Particle 2.3.5's source, `Model/ARotBondedInteraction.cpp`, function
//! `ARotBondedInteraction::calcForces` (`CRotBondedInteraction`, the class `RotBondPrms` makes,
//! does not override it), with the quaternion algebra of `Foundation/Quaternion.hpp` and the
//! particle update of `Model/RotParticle.cpp` (`q' = (0, omega) q / 2`, omega spatial: ESyS's
//! quaternion is the ball's body-to-space rotation; its `to_matrix()` is that rotation's
//! transpose). ESyS computes in the first ball's body frame and, for bending and twist, in a
//! frame whose z axis is the bond there; written without frames its law is:
//!
//! With balls 1 and 2 (the bond's first and second id: ESyS sorts a connection's ids, and the
//! lattice's bonds have i < j, so ball 1 is `Bond::i`), Q_k their rotations, r = x_2 - x_1,
//! n = r/|r|, D the initial bond vector, r0 = R_1 + R_2 (ESyS's rest length, not |D|):
//! - normal force on 1: kn (|r| - r0) n;
//! - shear from the bond's turn seen by ball 1: gamma = angle(r, Q_1 D),
//!   F_st = ks r0 gamma t, t the unit vector normal to r towards which r turned away from
//!   Q_1 D (t along r x (r x Q_1 D));
//! - the relative rotation Q_2 Q_1^T = S T split into a twist T about n (angle psi) and a
//!   swing S about an axis a normal to n (angle theta_s; S is the shortest turn of n onto
//!   Q_2 Q_1^T n): sigma = theta_s a;
//! - shear from the swing: F_sr = (ks r0 / 2) n x sigma (linear in the angle at any size);
//! - bending moment on 1: (bendingK / 2) sigma = KB sigma (ESyS applies half its bendingK; the
//!   driver passes bendingK = 2 KB), twisting moment on 1: KT psi n;
//! - the shear force F_s = F_st + F_sr acts at the contact point: moment on 1 about its centre
//!   R_1/r0 r x F_s, on 2 R_2/r0 r x F_s, so the pair's moment balances.
//!
//! So F_1 = kn (|r| - r0) n + F_s = -F_2, M_1 = KB sigma + KT psi n + (R_1/r0) r x F_s,
//! M_2 = (R_2/r0) r x F_s - KB sigma - KT psi n. In small strain this is `model::law`'s bond with
//! KN, KS, KT, KB where R_1 = R_2 (the shear from rotations is ks r0 n x (theta_1 + theta_2)/2);
//! a rigid motion of the pair gives no force at any rotation. It differs from the total law
//! native-newton solves (`law`: shear from the rotated contact points) and from the incremental
//! one at second order in the rotations.
//!
//! ESyS takes the angles by acos, which loses half the digits at small angles (docs/ENGINES.md);
//! here they are atan2 of a sine and a cosine part formed without cancellation: the same law,
//! computed to round-off. ESyS's bond frame degenerates for a bond pointing exactly along -z in
//! the first ball's frame (a non-unit quaternion); the lattice's bonds point from the lower id,
//! so along +z, and this frame-free form is the limit there.
//!
//! ESyS's law is not symmetric in its two balls beyond first order where rotations about
//! different axes combine (the swing axis is turned by the twist); in a plane problem all
//! rotations share one axis and it is symmetric, so the midspan mirror is exact there. On a 3-D
//! beam the mirror-reduced answer is the symmetric one; `--full-model` solves without it.

use super::incremental::PathLaw;
use super::incremental_law::{quaternion, End, IncrementalConst, IncrementalOut};
use crate::model::law::{add, cross, dot, scale, sub, BondForce};
use crate::model::{Bond, Model};

/// ESyS-Particle's rotational bond as a path law: a total law (no state).
pub struct EsysRotational;

impl PathLaw for EsysRotational {
    fn describe(&self) -> &'static str {
        "ESyS-Particle 2.3.5's rotational bond (RotBondPrms, ARotBondedInteraction::calcForces): \
         shear from the bond's turn in the first ball's frame and half the relative swing, \
         bending and twist from the swing-twist split of the relative rotation; a total law \
         (solver::newton::esys_law)"
    }
    fn stateful(&self) -> bool {
        false
    }
    fn bond(
        &self,
        c: &IncrementalConst,
        _start: [End; 2],
        end: [End; 2],
        _shear: [f64; 3],
    ) -> IncrementalOut {
        esys_bond(c, end)
    }
}

/// (R(q) - I) v for the unit quaternion q = (w, x, y, z), without cancellation:
/// 2 w (q_v x v) + 2 q_v x (q_v x v).
fn rotate_minus_identity(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let qv = [q[1], q[2], q[3]];
    let a = cross(qv, v);
    let b = cross(qv, a);
    std::array::from_fn(|k| 2.0 * (q[0] * a[k] + b[k]))
}

/// atan2(s, c) / s for s >= 0 (its limit 1/c at s = 0 where c > 0; 0 where both vanish).
fn angle_over_sine(s: f64, c: f64) -> f64 {
    if s > 0.0 {
        s.atan2(c) / s
    } else if c > 0.0 {
        1.0 / c
    } else {
        0.0
    }
}

/// The quaternion product a b^* (w, x, y, z): R(a) R(b)^T.
fn times_conjugate(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let va = [a[1], a[2], a[3]];
    let vb = [b[1], b[2], b[3]];
    let x = cross(va, vb);
    [
        a[0] * b[0] + dot(va, vb),
        b[0] * va[0] - a[0] * vb[0] - x[0],
        b[0] * va[1] - a[0] * vb[1] - x[1],
        b[0] * va[2] - a[0] * vb[2] - x[2],
    ]
}

/// The swing vector sigma = theta_s a and the twist angle psi of the rotation with quaternion
/// (w, v) about the unit axis n: the split R = S T, T about n, S about an axis normal to n
/// (ESyS's `pasi` = 2 atan2(n.v, w) and `sita` = 2 atan2(|v_perp|, sqrt(w^2 + (n.v)^2)), the
/// axis (-s_fai, c_fai, 0) of its bond frame: the vector part of S, (w v_perp + (n.v) n x
/// v_perp) / sqrt(w^2 + (n.v)^2)).
fn swing_twist(q: [f64; 4], n: [f64; 3]) -> ([f64; 3], f64) {
    let w = q[0];
    let v = [q[1], q[2], q[3]];
    let nv = dot(n, v);
    let v_perp = sub(v, scale(n, nv));
    let c0 = (w * w + nv * nv).sqrt();
    let sp = dot(v_perp, v_perp).sqrt();
    let psi = if nv == 0.0 { 0.0 } else { 2.0 * nv.atan2(w) };
    if c0 == 0.0 {
        // A half turn about an axis normal to n: ESyS's cos(theta_s) is -1, which it takes as
        // no swing (and no twist).
        return ([0.0; 3], 0.0);
    }
    let s_vec = scale(add(scale(v_perp, w), scale(cross(n, v_perp), nv)), 1.0 / c0);
    let sigma = scale(s_vec, 2.0 * angle_over_sine(sp, c0));
    (sigma, psi)
}

/// ESyS's rotational bond at the ends `end` (ball 1 = end 0): force on 1, moments on 1 and 2
/// about their centres (spatial), the spring moment on 1 (bending and twist) and the shear
/// force on 1 (F_s). See the module for the law.
pub fn esys_bond(c: &IncrementalConst, end: [End; 2]) -> IncrementalOut {
    let du = sub(end[1].u, end[0].u);
    let r = add(c.d, du);
    // |r|^2 - L0^2 = 2 D.du + du.du without the cancellation.
    let num = 2.0 * dot(c.d, du) + dot(du, du);
    let rl = (c.l0 * c.l0 + num).sqrt();
    let r0 = c.ri + c.rj;
    let stretch = num / (rl + c.l0) + (c.l0 - r0);
    let n = scale(r, 1.0 / rl);
    let q1 = quaternion(end[0].theta);
    let q2 = quaternion(end[1].theta);
    // The initial bond carried by ball 1, Q_1 D = D + a, and r x Q_1 D without D x D.
    let a = rotate_minus_identity(q1, c.d);
    let d1 = add(c.d, a);
    let rxd = add(add(cross(c.d, a), cross(du, c.d)), cross(du, a));
    let sin_part = dot(rxd, rxd).sqrt();
    let gamma_over_sin = angle_over_sine(sin_part, dot(r, d1));
    // ks r0 gamma t with t = r x (r x Q_1 D) / (|r| |r x Q_1 D|).
    let f_st = scale(cross(r, rxd), c.ks * r0 * gamma_over_sin / rl);
    let (sigma, psi) = swing_twist(times_conjugate(q2, q1), n);
    let f_sr = scale(cross(n, sigma), 0.5 * c.ks * r0);
    let shear = add(f_st, f_sr);
    let force_on_i = add(scale(n, c.kn * stretch), shear);
    let spring = add(scale(sigma, c.kb), scale(n, c.kt * psi));
    let m = cross(r, shear);
    IncrementalOut {
        force_on_i,
        shear,
        moment_i: add(scale(m, c.ri / r0), spring),
        moment_j: sub(scale(m, c.rj / r0), spring),
        spring,
    }
}

/// The law's constants of bond `b` of `model` (ESyS's normalK, shearK, torsionK and half its
/// bendingK: KN, KS, KT, KB).
pub fn constants_of(model: &Model, b: &Bond) -> IncrementalConst {
    let n = model.bond_normal(b);
    let s = &b.stiffness;
    IncrementalConst {
        d: [0, 1, 2].map(|a| n[a] * b.rest_length_m),
        l0: b.rest_length_m,
        ri: model.particles[b.i].radius_m,
        rj: model.particles[b.j].radius_m,
        kn: s.kn_n_per_m,
        ks: s.ks_n_per_m,
        kb: s.kb_nm_per_rad,
        kt: s.kt_nm_per_rad,
    }
}

/// Every parallel bond's force and spring moment under ESyS's law at displacements `disp` (m)
/// and total rotation vectors `rot` (rad): an ESyS run's motion read with the law ESyS ran.
pub fn esys_bond_forces(model: &Model, disp: &[[f64; 3]], rot: &[[f64; 3]]) -> Vec<BondForce> {
    use rayon::prelude::*;
    model
        .bonds
        .par_iter()
        .map(|b| {
            let end = [b.i, b.j].map(|p| End {
                u: disp[p],
                theta: rot[p],
            });
            let out = esys_bond(&constants_of(model, b), end);
            BondForce {
                force_on_i_n: out.force_on_i,
                moment_on_i_nm: out.spring,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::incremental_law::generalized_forces;
    use super::*;
    use crate::model::law::bond_stiffness_matrix;
    use crate::testkit::Beam;

    /// A bond along x of length 1 between balls of radius 1/2 (the lattice's touching balls).
    fn along_x() -> IncrementalConst {
        IncrementalConst {
            d: [1.0, 0.0, 0.0],
            l0: 1.0,
            ri: 0.5,
            rj: 0.5,
            kn: 3.0,
            ks: 2.0,
            kb: 0.5,
            kt: 0.8,
        }
    }

    fn at(u: [[f64; 3]; 2], theta: [[f64; 3]; 2]) -> [End; 2] {
        [0, 1].map(|e| End {
            u: u[e],
            theta: theta[e],
        })
    }

    fn close(a: [f64; 3], b: [f64; 3], tol: f64, what: &str) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() <= tol, "{what}: {a:?} vs {b:?}");
        }
    }

    /// Rotation matrix (row-major) of the unit quaternion q = (w, x, y, z): v -> q v q^*.
    fn matrix(q: [f64; 4]) -> [[f64; 3]; 3] {
        let [w, x, y, z] = q;
        [
            [
                w * w + x * x - y * y - z * z,
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                w * w - x * x + y * y - z * z,
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                w * w - x * x - y * y + z * z,
            ],
        ]
    }

    fn apply(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|r| dot(m[r], v))
    }

    fn apply_t(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|c| (0..3).map(|r| m[r][c] * v[r]).sum())
    }

    fn mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        let (va, vb) = ([a[1], a[2], a[3]], [b[1], b[2], b[3]]);
        let x = cross(va, vb);
        [
            a[0] * b[0] - dot(va, vb),
            a[0] * vb[0] + b[0] * va[0] + x[0],
            a[0] * vb[1] + b[0] * va[1] + x[1],
            a[0] * vb[2] + b[0] * va[2] + x[2],
        ]
    }

    fn conj(q: [f64; 4]) -> [f64; 4] {
        [q[0], -q[1], -q[2], -q[3]]
    }

    /// ESyS's own computation, step by step in its frames (ARotBondedInteraction::calcForces
    /// worked on paper): the bond in ball 1's body frame, the bond frame qm whose z axis is the
    /// bond there, the relative rotation in that frame, its angles by acos, the forces and
    /// moments in the bond frame, then back. Returns (force on 1, moment on 1, moment on 2).
    fn esys_in_frames(c: &IncrementalConst, end: [End; 2]) -> [[f64; 3]; 3] {
        let q1 = quaternion(end[0].theta);
        let q2 = quaternion(end[1].theta);
        let r1 = matrix(q1);
        let rbp = add(c.d, sub(end[1].u, end[0].u));
        let rb = apply_t(&r1, rbp);
        let rbn = dot(rb, rb).sqrt();
        let r0 = c.ri + c.rj;
        let fr = scale(rb, c.kn * (rbn - r0) / rbn);
        let gamma = (dot(rb, c.d) / (rbn * dot(c.d, c.d).sqrt())).acos();
        let rb_0 = cross(rb, c.d);
        let rb_b0 = cross(rb, rb_0);
        let fst = scale(rb_b0, c.ks * r0 * gamma / dot(rb_b0, rb_b0).sqrt());
        let mst = scale(rb_0, -dot(fst, fst).sqrt() / dot(rb_0, rb_0).sqrt());
        // qm turns z onto rb: cos(b/2), sin(b/2) (-rb_y, rb_x, 0)/|rb_xy|.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let rxy = (rb[0] * rb[0] + rb[1] * rb[1]).sqrt();
        let m1 = -h * ((rbn - rb[2]) / rbn).sqrt();
        let qm = [
            h * ((rbn + rb[2]) / rbn).sqrt(),
            m1 * rb[1] / rxy,
            -m1 * rb[0] / rxy,
            0.0,
        ];
        let mat = matrix(qm);
        let p = mul(conj(qm), mul(mul(conj(q1), q2), qm));
        let temp0 = p[0] * p[0] + p[3] * p[3];
        let pasi = 2.0 * (p[0] / temp0.sqrt()).acos() * p[3].signum();
        let temp2 = p[1] * p[1] + p[2] * p[2];
        let sita = (temp0 - temp2).acos();
        let sq = (temp0 * temp2).sqrt();
        let c_fai = (p[1] * p[3] + p[0] * p[2]) / sq;
        let s_fai = (p[2] * p[3] - p[0] * p[1]) / sq;
        // ESyS's m_kb is its bendingK = 2 KB.
        let kb_esys = 2.0 * c.kb;
        let mbr = apply(
            &mat,
            [
                -0.5 * kb_esys * sita * s_fai,
                0.5 * kb_esys * sita * c_fai,
                0.0,
            ],
        );
        let mtr = apply(&mat, [0.0, 0.0, c.kt * pasi]);
        let k = 0.5 * c.ks * sita * r0;
        let fsr = apply(&mat, [-k * c_fai, -k * s_fai, 0.0]);
        let msr = apply(&mat, [k * s_fai, -k * c_fai, 0.0]);
        let (e1, e2) = (c.ri / r0, c.rj / r0);
        let force = apply(&r1, add(add(fr, fst), fsr));
        let shear_m = add(msr, mst);
        let m_1 = apply(&r1, add(add(mbr, mtr), scale(shear_m, e1 * rbn)));
        let m_2 = apply(&r1, sub(scale(shear_m, e2 * rbn), add(mbr, mtr)));
        [force, m_1, m_2]
    }

    #[test]
    fn in_small_strain_it_is_the_bond_of_model_law() {
        // The Jacobian of the generalized forces at rest, by central differences, against the
        // small-strain bond matrix of `model::law` (KN, KS, KT, KB: what ESyS's two-ball tangent
        // test gave), for bonds along x, y and z of a lattice.
        let m = Beam::unit("parallel-bond", 3, 2, 2)
            .bond_toml("model = \"parallel-bond\"\nalpha = 1.0941\nparallel_shear_ratio = 0.6")
            .model();
        let mut kinds = std::collections::BTreeSet::new();
        for b in &m.bonds {
            let n = m.bond_normal(b);
            let axis = (0..3).find(|&a| n[a].abs() > 0.5).unwrap();
            if !kinds.insert(axis) {
                continue;
            }
            let c = constants_of(&m, b);
            let k = bond_stiffness_matrix(&m, b, 6);
            let h = 1e-6 * c.l0;
            let scale_k = k.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
            for col in 0..12 {
                let g = |sign: f64| {
                    let mut q = [0.0; 12];
                    q[col] = sign * if col % 6 < 3 { h } else { h / c.l0 };
                    let end = [0, 1].map(|e| End {
                        u: [q[6 * e], q[6 * e + 1], q[6 * e + 2]],
                        theta: [q[6 * e + 3], q[6 * e + 4], q[6 * e + 5]],
                    });
                    generalized_forces(end, &esys_bond(&c, end))
                };
                let (gp, gm) = (g(1.0), g(-1.0));
                let dq = 2.0 * if col % 6 < 3 { h } else { h / c.l0 };
                for row in 0..12 {
                    let fd = (gp[row] - gm[row]) / dq;
                    assert!(
                        (fd - k[row][col]).abs() < 1e-7 * scale_k,
                        "bond along {axis}, K[{row}][{col}]: {fd} vs {}",
                        k[row][col]
                    );
                }
            }
        }
        assert_eq!(kinds.len(), 3);
    }

    #[test]
    fn a_rigid_motion_of_the_pair_exerts_nothing() {
        let c = IncrementalConst {
            d: [0.0, 0.6, 0.8],
            ..along_x()
        };
        let theta = [0.9, -0.4, 1.3];
        let q = quaternion(theta);
        let t = [0.2, -0.1, 0.3];
        // x_1 at the origin, x_2 at D; both turned by Q about the origin and moved by t.
        let u = [t, add(rotate_minus_identity(q, c.d), t)];
        let out = esys_bond(&c, at(u, [theta, theta]));
        for v in [out.force_on_i, out.moment_i, out.moment_j] {
            close(v, [0.0; 3], 1e-14, "rigid motion");
        }
    }

    #[test]
    fn a_finite_pure_shear_is_the_angle_times_ks_r0() {
        // Ball 2 moved by s = 0.3 across the bond, no rotation: the bond turns by
        // gamma = atan(s / L0) from D, so F_st = ks r0 gamma along the turn, with no swing.
        let c = along_x();
        let s = 0.3;
        let out = esys_bond(&c, at([[0.0; 3], [0.0, 0.0, s]], [[0.0; 3]; 2]));
        let rl = (1.0 + s * s).sqrt();
        let n = [1.0 / rl, 0.0, s / rl];
        let t = [-s / rl, 0.0, 1.0 / rl];
        let gamma = s.atan();
        let f_s = scale(t, c.ks * 1.0 * gamma);
        let expect = add(scale(n, c.kn * (rl - 1.0)), f_s);
        close(out.force_on_i, expect, 1e-15, "force");
        // At the contact point, |r|/2 from each centre: moment |r|/2 |F_s| about -y on each.
        let m = [0.0, -0.5 * rl * c.ks * gamma, 0.0];
        close(out.moment_i, m, 1e-15, "moment on 1");
        close(out.moment_j, m, 1e-15, "moment on 2");
        close(out.spring, [0.0; 3], 0.0, "spring");
    }

    #[test]
    fn a_finite_pure_bend_is_linear_in_the_angle() {
        // Ball 2 turned by beta = 0.4 about y, nothing moved: the swing is beta about y, so the
        // shear is (ks r0 / 2) x-hat x beta y-hat = ks beta / 2 along z (not sin beta), and the
        // spring moment on 1 KB beta about y.
        let c = along_x();
        let beta = 0.4;
        let out = esys_bond(&c, at([[0.0; 3]; 2], [[0.0; 3], [0.0, beta, 0.0]]));
        close(
            out.force_on_i,
            [0.0, 0.0, 0.5 * c.ks * beta],
            1e-15,
            "force",
        );
        close(out.spring, [0.0, c.kb * beta, 0.0], 1e-15, "spring");
        let shear_m = -0.25 * c.ks * beta;
        close(
            out.moment_i,
            [0.0, c.kb * beta + shear_m, 0.0],
            1e-15,
            "moment on 1",
        );
        close(
            out.moment_j,
            [0.0, shear_m - c.kb * beta, 0.0],
            1e-15,
            "moment on 2",
        );
        // Ball 1 turned instead: the bond turned by beta in its frame (F_st = ks r0 beta along
        // z) and the swing is -beta (F_sr = -ks r0 beta / 2 along z).
        let out = esys_bond(&c, at([[0.0; 3]; 2], [[0.0, beta, 0.0], [0.0; 3]]));
        close(
            out.force_on_i,
            [0.0, 0.0, 0.5 * c.ks * beta],
            1e-15,
            "force, ball 1 turned",
        );
        close(
            out.spring,
            [0.0, -c.kb * beta, 0.0],
            1e-15,
            "spring, ball 1",
        );
    }

    #[test]
    fn a_finite_twist_is_kt_psi_about_the_bond() {
        let c = along_x();
        let psi = 0.7;
        let out = esys_bond(&c, at([[0.0; 3]; 2], [[0.0; 3], [psi, 0.0, 0.0]]));
        close(out.force_on_i, [0.0; 3], 1e-15, "force");
        close(out.moment_i, [c.kt * psi, 0.0, 0.0], 1e-15, "moment on 1");
        close(out.moment_j, [-c.kt * psi, 0.0, 0.0], 1e-15, "moment on 2");
    }

    #[test]
    fn it_is_esys_computation_in_its_frames_at_finite_motions() {
        // General finite motions (stretch, shear, bend about two axes and twist together, bonds
        // in several directions, unequal radii): the frame-free law against ESyS's steps.
        let cases = [
            (
                [0.6, 0.0, 0.8],
                [[0.01, -0.02, 0.03], [0.05, 0.04, -0.06]],
                [[0.1, -0.2, 0.15], [-0.12, 0.25, 0.3]],
            ),
            (
                [0.0, 0.0, 1.0],
                [[0.0; 3], [0.1, -0.05, 0.02]],
                [[0.3, 0.1, -0.2], [0.0, -0.3, 0.4]],
            ),
            (
                [-0.48, 0.6, 0.64],
                [[-0.03, 0.02, 0.0], [0.02, 0.0, 0.05]],
                [[0.05, 0.02, 0.6], [-0.4, 0.1, -0.05]],
            ),
        ];
        for (d, u, theta) in cases {
            let c = IncrementalConst {
                d,
                ri: 0.4,
                rj: 0.6,
                ..along_x()
            };
            let end = at(u, theta);
            let out = esys_bond(&c, end);
            let [f, m1, m2] = esys_in_frames(&c, end);
            close(out.force_on_i, f, 1e-13, "force");
            close(out.moment_i, m1, 1e-13, "moment on 1");
            close(out.moment_j, m2, 1e-13, "moment on 2");
        }
    }

    #[test]
    fn in_a_plane_the_two_balls_play_alike() {
        // Rotations about y only, the bond in the x-z plane: swapping the balls (r -> -r, D ->
        // -D) gives the opposite force and swapped moments exactly, so a mirror that maps a
        // bond's first ball onto another bond's second is exact for a plane problem.
        let c = IncrementalConst {
            d: [0.6, 0.0, 0.8],
            ..along_x()
        };
        let u = [[0.01, 0.0, -0.03], [0.04, 0.0, 0.02]];
        let theta = [[0.0, 0.2, 0.0], [0.0, -0.35, 0.0]];
        let out = esys_bond(&c, at(u, theta));
        let swapped = IncrementalConst {
            d: scale(c.d, -1.0),
            ..c
        };
        let back = esys_bond(&swapped, at([u[1], u[0]], [theta[1], theta[0]]));
        close(back.force_on_i, scale(out.force_on_i, -1.0), 1e-15, "force");
        close(back.moment_i, out.moment_j, 1e-15, "moment on 2");
        close(back.moment_j, out.moment_i, 1e-15, "moment on 1");
    }

    #[test]
    fn the_forces_balance_and_the_moments_balance_about_any_point() {
        let c = IncrementalConst {
            d: [0.0, 0.6, 0.8],
            ri: 0.3,
            rj: 0.7,
            ..along_x()
        };
        let u = [[0.02, -0.01, 0.03], [-0.04, 0.05, 0.01]];
        let out = esys_bond(&c, at(u, [[0.2, -0.1, 0.3], [-0.25, 0.15, 0.05]]));
        // Angular momentum: M_1 + M_2 + x_1 x F_1 + x_2 x (-F_1) = 0, x_1 = u_1, x_2 = D + u_2.
        let x2 = add(c.d, u[1]);
        let total = add(
            add(out.moment_i, out.moment_j),
            sub(cross(u[0], out.force_on_i), cross(x2, out.force_on_i)),
        );
        close(total, [0.0; 3], 1e-15, "moment balance");
    }
}
