//! The total (hyperelastic) bond laws the Newton solver equilibrates: energy, internal forces
//! and consistent tangent of one bond at any displacement and rotation.
//!
//! Central spring (LIGGGHTS `bond_style harmonic`, the explicit engine's central law):
//!   U = kn (|r| - L0)^2 / 2,  r = D + u_j - u_i,
//! force on i k e n (n = r/|r|), tangent on du = u_j - u_i
//!   H = kn (n n^T + (e/|r|) (I - n n^T)).
//!
//! Parallel/contact bond: each ball i carries a rotation Q_i = exp([theta_i]x) (total rotation
//! vector theta_i), and its share of the bond, the arm a_i = rho_i n0 from its centre to the
//! contact point (rho_i = L0 R_i/(R_i + R_j), n0 = D/L0), turns with it. With
//!   delta = (x_j - Q_j rho_j n0) - (x_i + Q_i rho_i n0)
//!         = du - (Q_i - I) a_i - (Q_j - I) a_j          (the rotated initial contact points),
//!   psi   = rotation vector of Q_i Q_j^T                 (as the explicit kernel's q_i q_j^*),
//! the energy is
//!   U = kn e^2/2 + ks' |delta - n (n.delta)|^2 / 2 + kb |psi|^2/2 + (kt - kb) (psi.n)^2/2,
//! e = |r| - L0, ks' = alpha0 KS (`bond_law::shear_stiffness`). In small strain this is exactly
//! `bond_law`'s quadratic form: delta -> u_j - u_i + rho_i n x theta_i + rho_j n x theta_j and
//! psi -> theta_i - theta_j. A rigid motion of the pair (Q_i = Q_j = Q, r = Q D) gives
//! delta = 0, psi = 0, e = 0: no force at any rotation.
//!
//! It is a total law: the shear force is ks' times the tangential part of the gap between the
//! two balls' rotated contact points, where the explicit engine (and YADE) carry the shear force
//! incrementally, rotating it with the bond each step; the two agree in small strain and differ
//! at second order in the rotations along a loading path (measured in tests/newton.rs). Bending
//! and twisting act on the same relative rotation as the explicit kernel; here they are the
//! derivative of an energy, which adds the (second-order) coupling of the twist split to the bond
//! direction that the explicit kernel's moment leaves out when kt != kb. ESyS-Particle's
//! rotational bond is another total law (shear from the angle between the current and initial
//! bond direction in the first ball's frame); this one is not it.
//!
//! Everything is evaluated on second-order jets (`jet`), so the forces are the exact gradient of
//! U and the tangent its exact, symmetric Hessian. Differences that vanish at small load (the
//! stretch, (Q - I) a) are formed without cancellation, as in the explicit kernel.

use super::jet::{add3, cross, cst3, dot, dot_c, scale3, sub3, Jet, V3};
use std::sync::OnceLock;

/// Number of terms of the power series in x = |theta|^2 (entire functions: at |theta| = 3 rad the
/// 30th term is below 1e-30).
const TERMS: usize = 30;

/// Largest ball rotation (rad) the rotation-vector parametrisation is used for.
pub const MAX_ROTATION_RAD: f64 = 3.0;

struct Series {
    /// sin t / t, (1 - cos t)/t^2, cos(t/2), sin(t/2)/t in x = t^2.
    sinc: [f64; TERMS],
    cosc: [f64; TERMS],
    half_cos: [f64; TERMS],
    half_sinc: [f64; TERMS],
    /// 2 asin(s)/s in y = s^2 (used for y < ASIN_SERIES_LIMIT).
    asinc: [f64; TERMS],
}

/// Beyond this |v|^2 of the relative quaternion 2 asin(s)/s is taken in closed form.
const ASIN_SERIES_LIMIT: f64 = 0.25;

fn series() -> &'static Series {
    static S: OnceLock<Series> = OnceLock::new();
    S.get_or_init(|| {
        let fact = |n: usize| (1..=n).fold(1.0f64, |f, k| f * k as f64);
        let sign = |k: usize| if k.is_multiple_of(2) { 1.0 } else { -1.0 };
        Series {
            sinc: std::array::from_fn(|k| sign(k) / fact(2 * k + 1)),
            cosc: std::array::from_fn(|k| sign(k) / fact(2 * k + 2)),
            half_cos: std::array::from_fn(|k| sign(k) / (4f64.powi(k as i32) * fact(2 * k))),
            half_sinc: std::array::from_fn(|k| {
                sign(k) / (2f64.powi(2 * k as i32 + 1) * fact(2 * k + 1))
            }),
            // asin(s)/s = sum (2k)! / (4^k (k!)^2 (2k + 1)) s^(2k); the ratio of terms avoids
            // the factorials' overflow.
            asinc: {
                let mut c = [0.0; TERMS];
                let mut binom = 1.0; // (2k)! / (4^k (k!)^2)
                for (k, ck) in c.iter_mut().enumerate() {
                    if k > 0 {
                        binom *= (2 * k - 1) as f64 / (2 * k) as f64;
                    }
                    *ck = 2.0 * binom / (2 * k + 1) as f64;
                }
                c
            },
        }
    })
}

/// 2 asin(sqrt y)/sqrt y with its first two derivatives in y.
fn asinc<const N: usize>(y: Jet<N>) -> Jet<N> {
    if y.v < ASIN_SERIES_LIMIT {
        return y.series(&series().asinc);
    }
    // g = 2A/s, g' = (1/c - g/2)/y, g'' = (h' y - h)/y^2 with h = 1/c - g/2,
    // h' = (1 - y)^(-3/2)/2 - g'/2, s = sqrt y, c = sqrt(1 - y), A = asin s.
    let x = y.v;
    let s = x.sqrt();
    let c = (1.0 - x).sqrt();
    let g = 2.0 * s.asin() / s;
    let h = 1.0 / c - 0.5 * g;
    let g1 = h / x;
    let h1 = 0.5 / (c * c * c) - 0.5 * g1;
    let g2 = (h1 * x - h) / (x * x);
    y.apply(g, g1, g2)
}

/// Constants of one parallel/contact bond.
#[derive(Debug, Clone, Copy)]
pub struct ParallelConst {
    /// Reference bond vector x_j - x_i (m) and its length L0 (m).
    pub d: [f64; 3],
    pub l0: f64,
    /// Arms rho_i, rho_j (m): the contact point's distance from each centre, adding up to L0.
    pub rho_i: f64,
    pub rho_j: f64,
    /// Normal and (alpha0-scaled) shear stiffness (N/m), bending and twisting (N m/rad).
    pub kn: f64,
    pub ks: f64,
    pub kb: f64,
    pub kt: f64,
}

/// What one parallel bond gives at a configuration.
pub struct ParallelOut {
    /// Energy with its gradient and (full) Hessian in (u_i, theta_i, u_j, theta_j).
    pub energy: Jet<12>,
    /// Current unit normal and relative rotation vector (of Q_i Q_j^T).
    pub normal: [f64; 3],
    pub psi: [f64; 3],
}

/// (Q - I) a for Q = exp([theta]x) and a constant a: s theta x a + c theta x (theta x a).
fn turned_minus_rest<const N: usize>(theta: &V3<N>, a: [f64; 3]) -> V3<N> {
    let x = dot(theta, theta);
    let s = x.series(&series().sinc);
    let c = x.series(&series().cosc);
    let ta = cross(theta, &cst3(a));
    let tta = cross(theta, &ta);
    add3(&scale3(s, &ta), &scale3(c, &tta))
}

/// Unit quaternion (w, v) of exp([theta]x).
fn quaternion<const N: usize>(theta: &V3<N>) -> (Jet<N>, V3<N>) {
    let x = dot(theta, theta);
    let w = x.series(&series().half_cos);
    let s = x.series(&series().half_sinc);
    (w, scale3(s, theta))
}

/// The parallel bond's energy at displacements `u` (u_i, u_j, m) and rotations `theta` (rad).
pub fn parallel_energy(c: &ParallelConst, u: [[f64; 3]; 2], theta: [[f64; 3]; 2]) -> ParallelOut {
    type J = Jet<12>;
    let var = |v: [f64; 3], at: usize| -> V3<12> { std::array::from_fn(|a| J::var(v[a], at + a)) };
    let ui = var(u[0], 0);
    let uj = var(u[1], 6);
    let du = sub3(&uj, &ui);
    let r: V3<12> = std::array::from_fn(|a| du[a] + c.d[a]);
    // |r|^2 - L0^2 = 2 D.du + du.du without the cancellation.
    let num = dot_c(c.d, &du) * 2.0 + dot(&du, &du);
    let r2 = num + c.l0 * c.l0;
    let inv_r2 = r2.recip();
    let rl = r2.sqrt();
    let e = num * (rl + c.l0).recip();
    let n0 = [c.d[0] / c.l0, c.d[1] / c.l0, c.d[2] / c.l0];
    let arm = |rho: f64| [n0[0] * rho, n0[1] * rho, n0[2] * rho];
    // What depends on one ball's rotation alone is formed on jets in its three variables.
    let ball = |theta: [f64; 3], rho: f64, at: usize| {
        let t: V3<3> = std::array::from_fn(|a| Jet::var(theta[a], a));
        let turned = turned_minus_rest(&t, arm(rho)).map(|x| J::embed(&x, at));
        let (w, v) = quaternion(&t);
        (turned, J::embed(&w, at), v.map(|x| J::embed(&x, at)))
    };
    let (turned_i, wi, vi) = ball(theta[0], c.rho_i, 3);
    let (turned_j, wj, vj) = ball(theta[1], c.rho_j, 9);
    let delta = sub3(&sub3(&du, &turned_i), &turned_j);
    let rd = dot(&r, &delta);
    let shear2 = dot(&delta, &delta) - rd * rd * inv_r2;
    // q_i q_j^*: w = w_i w_j + v_i.v_j, v = w_j v_i - w_i v_j - v_i x v_j.
    let w = wi.v * wj.v + (0..3).map(|a| vi[a].v * vj[a].v).sum::<f64>();
    let vx = cross(&vi, &vj);
    let mut v: V3<12> = std::array::from_fn(|a| wj * vi[a] - wi * vj[a] - vx[a]);
    if w < 0.0 {
        // q and -q are the same rotation: the angle is taken in [-pi, pi].
        v = v.map(|x| -x);
    }
    let y = dot(&v, &v);
    let psi = scale3(asinc(y), &v);
    let pr = dot(&psi, &r);
    let energy =
        (e * e * c.kn + shear2 * c.ks + dot(&psi, &psi) * c.kb + pr * pr * inv_r2 * (c.kt - c.kb))
            * 0.5;
    let rlv = rl.v;
    let mut energy = energy;
    energy.h = energy.hessian();
    ParallelOut {
        energy,
        normal: [r[0].v / rlv, r[1].v / rlv, r[2].v / rlv],
        psi: [psi[0].v, psi[1].v, psi[2].v],
    }
}

/// Spring moment on i reported for a parallel bond: -(kb psi + (kt - kb)(psi.n) n), the explicit
/// kernel's (the work-conjugate moment of U differs from it at second order when kt != kb).
pub fn spring_moment(c: &ParallelConst, out: &ParallelOut) -> [f64; 3] {
    let (n, psi) = (out.normal, out.psi);
    let tw = psi[0] * n[0] + psi[1] * n[1] + psi[2] * n[2];
    std::array::from_fn(|a| -(c.kb * psi[a] + (c.kt - c.kb) * tw * n[a]))
}

/// Central spring of stiffness `kn` and reference vector `d` (length `l0`) stretched by
/// du = u_j - u_i: (force on i, 3 x 3 tangent on du).
pub fn central(d: [f64; 3], l0: f64, kn: f64, du: [f64; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let r: [f64; 3] = std::array::from_fn(|a| d[a] + du[a]);
    let num =
        du[0] * (2.0 * d[0] + du[0]) + du[1] * (2.0 * d[1] + du[1]) + du[2] * (2.0 * d[2] + du[2]);
    let rl = (l0 * l0 + num).sqrt();
    let e_over_rl = num / (rl * (rl + l0));
    let n: [f64; 3] = std::array::from_fn(|a| r[a] / rl);
    let force = std::array::from_fn(|a| kn * e_over_rl * r[a]);
    let h = std::array::from_fn(|a| {
        std::array::from_fn(|b| {
            let nn = n[a] * n[b];
            kn * (nn + e_over_rl * (if a == b { 1.0 } else { 0.0 } - nn))
        })
    });
    (force, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bond() -> ParallelConst {
        ParallelConst {
            d: [0.6, 0.8, 0.0],
            l0: 1.0,
            rho_i: 0.7,
            rho_j: 0.3,
            kn: 3.0,
            ks: 2.0,
            kb: 0.5,
            kt: 0.8,
        }
    }

    fn q_of(x: &[f64; 12]) -> ([[f64; 3]; 2], [[f64; 3]; 2]) {
        (
            [[x[0], x[1], x[2]], [x[6], x[7], x[8]]],
            [[x[3], x[4], x[5]], [x[9], x[10], x[11]]],
        )
    }

    /// A large, generic configuration: rotations of 0.3-0.9 rad, stretch and shear of 10 %.
    const Q: [f64; 12] = [
        0.02, -0.05, 0.03, 0.3, -0.4, 0.5, 0.1, 0.04, -0.07, -0.6, 0.2, 0.55,
    ];

    #[test]
    fn tangent_is_the_derivative_of_the_internal_forces() {
        let c = bond();
        let (u, t) = q_of(&Q);
        let at = parallel_energy(&c, u, t).energy;
        for k in 0..12 {
            let h = 1e-6;
            let mut p = Q;
            let mut m = Q;
            p[k] += h;
            m[k] -= h;
            let (up, tp) = q_of(&p);
            let (um, tm) = q_of(&m);
            let gp = parallel_energy(&c, up, tp).energy;
            let gm = parallel_energy(&c, um, tm).energy;
            // Gradient against the energy, Hessian against the gradient (central differences).
            let fd_g = (gp.v - gm.v) / (2.0 * h);
            assert!(
                (fd_g - at.g[k]).abs() < 1e-8 * (1.0 + at.g[k].abs()),
                "dU/dq{k}: {fd_g} vs {}",
                at.g[k]
            );
            for r in 0..12 {
                let fd = (gp.g[r] - gm.g[r]) / (2.0 * h);
                assert!(
                    (fd - at.h[r][k]).abs() < 1e-7 * (1.0 + at.h[r][k].abs()),
                    "H[{r}][{k}]: {fd} vs {}",
                    at.h[r][k]
                );
                assert_eq!(at.h[r][k], at.h[k][r]);
            }
        }
    }

    #[test]
    fn rigid_rotation_of_the_pair_gives_no_force() {
        let c = bond();
        // Rotate the pair by 1.1 rad about an oblique axis, about centre i.
        let axis = [0.3f64, -0.5, 0.81];
        let na = (axis[0].powi(2) + axis[1].powi(2) + axis[2].powi(2)).sqrt();
        let th: [f64; 3] = std::array::from_fn(|a| 1.1 * axis[a] / na);
        // Q D - D by Rodrigues' formula in f64.
        let t = 1.1f64;
        let k: [f64; 3] = std::array::from_fn(|a| axis[a] / na);
        let kd = k[0] * c.d[0] + k[1] * c.d[1] + k[2] * c.d[2];
        let kxd = [
            k[1] * c.d[2] - k[2] * c.d[1],
            k[2] * c.d[0] - k[0] * c.d[2],
            k[0] * c.d[1] - k[1] * c.d[0],
        ];
        let qd: [f64; 3] = std::array::from_fn(|a| {
            c.d[a] * t.cos() + kxd[a] * t.sin() + k[a] * kd * (1.0 - t.cos())
        });
        let uj: [f64; 3] = std::array::from_fn(|a| qd[a] - c.d[a] + 0.2);
        let out = parallel_energy(&c, [[0.2, 0.2, 0.2], uj], [th, th]);
        assert!(out.energy.v.abs() < 1e-28, "energy {}", out.energy.v);
        for a in 0..12 {
            assert!(
                out.energy.g[a].abs() < 1e-14,
                "force {a}: {}",
                out.energy.g[a]
            );
        }
    }

    #[test]
    fn small_strain_tangent_is_the_linear_bond_matrix() {
        // At q = 0 the Hessian is B^T Kc B + C^T Kr C (bond_law's matrix for this bond).
        let c = bond();
        let h = parallel_energy(&c, [[0.0; 3]; 2], [[0.0; 3]; 2]).energy.h;
        let n = [0.6, 0.8, 0.0];
        // Unit relative displacement of the contact point along the normal (u_j = n): kn.
        let quad = |q: [f64; 12]| -> f64 {
            (0..12)
                .map(|r| (0..12).map(|s| q[r] * h[r][s] * q[s]).sum::<f64>())
                .sum()
        };
        let mut q = [0.0; 12];
        q[6..9].copy_from_slice(&n);
        assert!((quad(q) - c.kn).abs() < 1e-14);
        // Shear along z: ks.
        let mut q = [0.0; 12];
        q[8] = 1.0;
        assert!((quad(q) - c.ks).abs() < 1e-14);
        // Relative rotation about n (twist): kt; about z (bending, plus the shear of the arm
        // rho_j n x theta_j = rho_j (n x z)): kb + ks rho_j^2.
        let mut q = [0.0; 12];
        q[9..12].copy_from_slice(&n);
        assert!((quad(q) - c.kt).abs() < 1e-14);
        let mut q = [0.0; 12];
        q[11] = 1.0;
        assert!((quad(q) - (c.kb + c.ks * c.rho_j * c.rho_j)).abs() < 1e-14);
    }

    #[test]
    fn central_tangent_is_the_derivative_of_the_force() {
        let d = [0.0, 0.6, 0.8];
        let du = [0.05, -0.1, 0.2];
        let (_, h) = central(d, 1.0, 2.5, du);
        for k in 0..3 {
            let mut p = du;
            let mut m = du;
            p[k] += 1e-6;
            m[k] -= 1e-6;
            let (fp, _) = central(d, 1.0, 2.5, p);
            let (fm, _) = central(d, 1.0, 2.5, m);
            for r in 0..3 {
                let fd = (fp[r] - fm[r]) / 2e-6;
                assert!((fd - h[r][k]).abs() < 1e-8, "H[{r}][{k}] {fd} {}", h[r][k]);
            }
        }
        // Force: kn e n.
        let (f, _) = central(d, 1.0, 2.5, du);
        let r: [f64; 3] = std::array::from_fn(|a| d[a] + du[a]);
        let rl = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
        for a in 0..3 {
            assert!((f[a] - 2.5 * (rl - 1.0) * r[a] / rl).abs() < 1e-15);
        }
    }
}
