//! The incremental parallel bond (native-explicit's and YADE's law) over one load increment: the
//! bond's shear force is state, carried from the end of the previous increment the way the
//! explicit kernel carries it over one time step (`solver::explicit::kernel`), with the
//! increment's change of relative displacement and the balls' incremental rotations in place of
//! one step's.
//!
//! With r = D + u_j - u_i the bond vector at the increment's end, n = r/|r|, dr its change over
//! the increment and dtheta_i the spatial rotation vector of Q_i,end Q_i,start^T:
//!   F' = F + w x F,  w = r x dr / |r|^2               (turned with the bond),
//!   F'' = F' + (s n) x F',  s = n.(dtheta_i + dtheta_j)/2   (the mean spin about the bond),
//!   F_new = F'' + ks (I - n n)(alpha dr + n x (R_i dtheta_i + R_j dtheta_j)),
//! alpha = (R_i + R_j)/|r|, ks the bond's shear stiffness per unit of that increment (its
//! `ks_n_per_m`); the normal force kn e n (e = |r| - L0), the spring moment
//! -(kb psi + (kt - kb)(psi.n) n) on psi, the rotation vector of q_i q_j^*, and the force at the
//! contact point |r| R_i / (R_i + R_j) from centre i: exactly the explicit kernel's formulas. As
//! the increments shrink this tends to the continuous law
//!   dF = (n x dn + n (n.(dtheta_i + dtheta_j))/2) x F + ks (I - n n)(alpha dr + n x (R_i dtheta_i + R_j dtheta_j)),
//! whose quasi-static path `incremental` integrates (the explicit kernel's per-step error, second
//! order in the step, vanishes in the same limit).

use crate::model::law::{add, cross, dot, scale, sub};

/// Constants of one bond of the incremental law (the explicit kernel's `BondedConst`).
#[derive(Debug, Clone, Copy)]
pub struct IncrementalConst {
    /// Reference bond vector x_j - x_i (m) and its length (m).
    pub d: [f64; 3],
    pub l0: f64,
    /// Radii of the two balls (m).
    pub ri: f64,
    pub rj: f64,
    /// Normal stiffness (N/m), shear stiffness per unit of the shear increment (N/m), bending and
    /// twisting stiffness (N m/rad).
    pub kn: f64,
    pub ks: f64,
    pub kb: f64,
    pub kt: f64,
}

impl IncrementalConst {
    /// The constants of bond `b` of `model`: its reference vector, its balls' radii and its
    /// KN, KS, KB, KT (ESyS's normalK, shearK, half its bendingK and torsionK are the same).
    pub fn of(model: &crate::model::Model, b: &crate::model::Bond) -> IncrementalConst {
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
}

/// One end of a bond at one state: displacement (m) and total rotation vector (rad).
#[derive(Debug, Clone, Copy, Default)]
pub struct End {
    pub u: [f64; 3],
    pub theta: [f64; 3],
}

/// What the bond exerts at the end of the increment.
#[derive(Debug, Clone, Copy, Default)]
pub struct IncrementalOut {
    /// Force on i (N), its shear part (the new state, N), moments on i and j about their
    /// centres (N m, spatial), and the spring moment on i (N m).
    pub force_on_i: [f64; 3],
    pub shear: [f64; 3],
    pub moment_i: [f64; 3],
    pub moment_j: [f64; 3],
    pub spring: [f64; 3],
}

/// Unit quaternion (w, x, y, z) of exp([theta]x).
pub fn quaternion(theta: [f64; 3]) -> [f64; 4] {
    let t = dot(theta, theta).sqrt();
    if t == 0.0 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    let s = (0.5 * t).sin() / t;
    [(0.5 * t).cos(), s * theta[0], s * theta[1], s * theta[2]]
}

/// Rotation vector of the unit quaternion a b^* (angle in [-pi, pi]).
pub fn relative_rotation(a: [f64; 4], b: [f64; 4]) -> [f64; 3] {
    let va = [a[1], a[2], a[3]];
    let vb = [b[1], b[2], b[3]];
    let mut w = a[0] * b[0] + dot(va, vb);
    let vx = cross(va, vb);
    let mut v: [f64; 3] = std::array::from_fn(|k| b[0] * va[k] - a[0] * vb[k] - vx[k]);
    if w < 0.0 {
        w = -w;
        v = scale(v, -1.0);
    }
    let s = dot(v, v).sqrt();
    let factor = if s > 0.0 { 2.0 * s.atan2(w) / s } else { 2.0 };
    scale(v, factor)
}

/// The spatial rotation vector of Q(end) Q(start)^T: the ball's rotation over the increment.
pub fn incremental_rotation(start: [f64; 3], end: [f64; 3]) -> [f64; 3] {
    relative_rotation(quaternion(end), quaternion(start))
}

/// J_l(theta)^T m: the generalized force conjugate to the rotation vector theta of a spatial
/// moment m (omega = J_l(theta) theta-dot, J_l = I + (1 - cos t)/t^2 [theta]x +
/// (t - sin t)/t^3 [theta]x^2, the left Jacobian of exp on SO(3)).
pub fn conjugate_moment(theta: [f64; 3], m: [f64; 3]) -> [f64; 3] {
    let t2 = dot(theta, theta);
    let (a, b) = if t2 < 1e-8 {
        // Series: (1 - cos t)/t^2 = 1/2 - t^2/24, (t - sin t)/t^3 = 1/6 - t^2/120.
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    // J^T m = m - a theta x m + b theta x (theta x m)  ([theta]x^T = -[theta]x).
    let tm = cross(theta, m);
    let ttm = cross(theta, tm);
    std::array::from_fn(|k| m[k] - a * tm[k] + b * ttm[k])
}

/// The bond at the end of an increment from `start` to `end` (ends i and j), carrying the shear
/// force `shear` (N, on i) it had at the start. See the module for the law.
pub fn incremental_bond(
    c: &IncrementalConst,
    start: [End; 2],
    end: [End; 2],
    shear: [f64; 3],
) -> IncrementalOut {
    let du = sub(end[1].u, end[0].u);
    let du0 = sub(start[1].u, start[0].u);
    let r = add(c.d, du);
    let dr = sub(du, du0);
    // |r|^2 - L0^2 = 2 D.du + du.du without the cancellation.
    let num = 2.0 * dot(c.d, du) + dot(du, du);
    let r2 = c.l0 * c.l0 + num;
    let rl = r2.sqrt();
    let e_over_rl = num / (rl * (rl + c.l0));
    let n = scale(r, 1.0 / rl);
    let dth_i = incremental_rotation(start[0].theta, end[0].theta);
    let dth_j = incremental_rotation(start[1].theta, end[1].theta);
    let w = scale(cross(r, dr), 1.0 / r2);
    let s1 = add(shear, cross(w, shear));
    let spin = 0.5 * dot(n, add(dth_i, dth_j));
    let s2 = add(s1, cross(scale(n, spin), s1));
    let sum_r = c.ri + c.rj;
    let alpha = sum_r / rl;
    let turn = add(scale(dth_i, c.ri), scale(dth_j, c.rj));
    let inc = add(scale(dr, alpha), cross(n, turn));
    let tangential = sub(inc, scale(n, dot(inc, n)));
    let new_shear = add(s2, scale(tangential, c.ks));
    let force_on_i = add(scale(r, c.kn * e_over_rl), new_shear);
    let psi = relative_rotation(quaternion(end[0].theta), quaternion(end[1].theta));
    let twist = dot(psi, n);
    let spring: [f64; 3] = std::array::from_fn(|k| -(c.kb * psi[k] + (c.kt - c.kb) * twist * n[k]));
    let m = cross(r, new_shear);
    let (share_i, share_j) = (c.ri / sum_r, c.rj / sum_r);
    IncrementalOut {
        force_on_i,
        shear: new_shear,
        moment_i: add(scale(m, share_i), spring),
        moment_j: sub(scale(m, share_j), spring),
        spring,
    }
}

/// The bond's generalized internal forces dPi/dq in (u_i, theta_i, u_j, theta_j) at `end`:
/// minus the force and the conjugate moments (`conjugate_moment`) the bond exerts on its balls.
pub fn generalized_forces(end: [End; 2], out: &IncrementalOut) -> [f64; 12] {
    let mi = conjugate_moment(end[0].theta, out.moment_i);
    let mj = conjugate_moment(end[1].theta, out.moment_j);
    let f = out.force_on_i;
    [
        -f[0], -f[1], -f[2], -mi[0], -mi[1], -mi[2], f[0], f[1], f[2], -mj[0], -mj[1], -mj[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bond() -> IncrementalConst {
        IncrementalConst {
            d: [0.6, 0.8, 0.0],
            l0: 1.0,
            ri: 0.5,
            rj: 0.5,
            kn: 3.0,
            ks: 2.0,
            kb: 0.5,
            kt: 0.8,
        }
    }

    /// Rotation of v by the rotation vector t (Rodrigues).
    fn rotate(t: [f64; 3], v: [f64; 3]) -> [f64; 3] {
        let a = dot(t, t).sqrt();
        if a == 0.0 {
            return v;
        }
        let k = scale(t, 1.0 / a);
        let kv = cross(k, v);
        let kd = dot(k, v);
        std::array::from_fn(|i| v[i] * a.cos() + kv[i] * a.sin() + k[i] * kd * (1.0 - a.cos()))
    }

    #[test]
    fn a_rigid_rotation_in_many_increments_turns_the_shear_force_with_the_bond() {
        // Shear the bond a little, then turn the pair rigidly by 0.6 rad about z about ball i in
        // 2,000 increments: the shear force must turn with the bond (its magnitude kept, its
        // direction the turned one, the normal force still zero).
        let c = bond();
        let ends = |theta: f64, shear_u: [f64; 3]| -> [End; 2] {
            let t = [0.0, 0.0, theta];
            let rd = rotate(t, c.d);
            let turned_shear = rotate(t, shear_u);
            [
                End {
                    u: [0.0; 3],
                    theta: t,
                },
                End {
                    u: add(sub(rd, c.d), turned_shear),
                    theta: t,
                },
            ]
        };
        // A shear displacement normal to the bond, in the x-y plane.
        let s = [-0.8e-3, 0.6e-3, 0.0];
        let zero = [End::default(); 2];
        let first = incremental_bond(&c, zero, ends(0.0, s), [0.0; 3]);
        let f0 = first.shear;
        // The first increment sheared it by ks |s| (alpha = 1 at |r| = L0 to first order).
        assert!((dot(f0, f0).sqrt() - c.ks * 1e-3).abs() < 1e-8, "{f0:?}");
        let steps = 2000;
        let mut state = f0;
        let mut prev = ends(0.0, s);
        for k in 1..=steps {
            let next = ends(0.6 * k as f64 / steps as f64, s);
            state = incremental_bond(&c, prev, next, state).shear;
            prev = next;
        }
        let expect = rotate([0.0, 0.0, 0.6], f0);
        for a in 0..3 {
            assert!(
                (state[a] - expect[a]).abs() < 1e-3 * c.ks * 1e-3,
                "{state:?} vs {expect:?}"
            );
        }
    }

    #[test]
    fn small_increments_reproduce_the_small_strain_law() {
        // One small increment from rest: force and moments are bond_law's to first order.
        let c = bond();
        let h = 1e-7;
        let end = [
            End {
                u: [h, -2.0 * h, 0.5 * h],
                theta: [0.3 * h, h, -h],
            },
            End {
                u: [-h, h, 2.0 * h],
                theta: [-h, 0.5 * h, 0.2 * h],
            },
        ];
        let out = incremental_bond(&c, [End::default(); 2], end, [0.0; 3]);
        let n = [0.6, 0.8, 0.0];
        let (rho_i, rho_j) = (0.5, 0.5);
        let delta: [f64; 3] = std::array::from_fn(|k| {
            end[1].u[k] - end[0].u[k]
                + rho_i * cross(n, end[0].theta)[k]
                + rho_j * cross(n, end[1].theta)[k]
        });
        let dn = dot(delta, n);
        let expect: [f64; 3] =
            std::array::from_fn(|k| c.kn * dn * n[k] + c.ks * (delta[k] - dn * n[k]));
        for k in 0..3 {
            assert!(
                (out.force_on_i[k] - expect[k]).abs() < 1e-6 * h * c.kn,
                "{k}: {} vs {}",
                out.force_on_i[k],
                expect[k]
            );
        }
        let omega = sub(end[1].theta, end[0].theta);
        let on = dot(omega, n);
        for k in 0..3 {
            let m = c.kb * (omega[k] - on * n[k]) + c.kt * on * n[k];
            assert!((out.spring[k] - m).abs() < 1e-6 * h, "{k}");
        }
    }

    #[test]
    fn the_conjugate_moment_is_the_work_of_the_spatial_moment() {
        // m . omega dt = (J^T m) . dtheta for any small change dtheta of theta.
        let theta = [0.4, -0.7, 0.9];
        let m = [1.3, 0.2, -0.5];
        let dtheta = [1e-7, -2e-7, 0.5e-7];
        let after: [f64; 3] = std::array::from_fn(|k| theta[k] + dtheta[k]);
        let omega = incremental_rotation(theta, after);
        let g = conjugate_moment(theta, m);
        let lhs = dot(m, omega);
        let rhs = dot(g, dtheta);
        assert!((lhs - rhs).abs() < 1e-6 * lhs.abs(), "{lhs} vs {rhs}");
    }
}
