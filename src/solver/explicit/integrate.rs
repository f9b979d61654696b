//! The update pass: velocities and positions from the forces of the force pass (leapfrog, i.e.
//! velocity Verlet with velocities at half steps), with the damping of the run.
//!
//! Every method but local damping is linear in the old velocity and the acceleration:
//!   v' = keep v + gain a,   x' = x + back v + dt v',
//! (plain: keep 1, gain dt; viscous with rate c, time-centred: keep (1 - c dt/2)/(1 + c dt/2),
//! gain dt/(1 + c dt/2); FIRE: keep (1 - alpha) or 0 after a restart, gain (1 - alpha) dt + beta,
//! back -dt/2 after a FIRE 2.0 restart). Local damping (Cundall, YADE's NewtonIntegrator):
//! a' = a (1 - D sign(a (v + a dt/2))) per DOF, v' = v + dt a'.
//! Rotations follow the same rule with the inertia; the orientation turns by the rotation vector
//! of the step: q' = exp(phi) q, normalised.

use super::shared::{arr3, BLOCK};
use super::shared::{weighted_square_lanes, SharedMut, VectorUnit};
use super::state::{State, Statics};
use rayon::prelude::*;

/// Balls per task of the update.
const CHUNK: usize = 2 * BLOCK;

#[derive(Debug, Clone, Copy)]
pub enum Rule {
    Linear { keep: f64, gain: f64, back: f64 },
    Local { coefficient: f64 },
}

/// One update: positions advance by dt. Returns sum m v'^2 + I w'^2 (twice the kinetic energy)
/// when `kinetic`, else 0 (that sum is a pass of its own over every velocity). `keep_step`
/// stores each ball's displacement and rotation of the step in `st.step` and `st.spin` (the
/// failure path reads them); without it they are stored only when they are not dt v and dt w
/// (a FIRE 2.0 restart), and `st.step_scale` says which.
pub fn update(
    st: &mut State,
    sx: &Statics,
    dt: f64,
    rule: Rule,
    kinetic: bool,
    keep_step: bool,
) -> f64 {
    let n = st.n;
    let rot = st.rotations;
    let chunk = CHUNK;
    let keep_step = stores_step(rule, keep_step);
    st.step_scale = (!keep_step).then_some(dt);
    let sums: Vec<f64> = {
        let State {
            u,
            v,
            step,
            q,
            w,
            spin,
            f,
            t,
            ..
        } = st;
        let [ux, uy, uz] = u;
        let [vx, vy, vz] = v;
        let [sx0, sy0, sz0] = step;
        let trans = (
            (
                ux.par_chunks_mut(chunk),
                uy.par_chunks_mut(chunk),
                uz.par_chunks_mut(chunk),
            ),
            (
                vx.par_chunks_mut(chunk),
                vy.par_chunks_mut(chunk),
                vz.par_chunks_mut(chunk),
            ),
            (
                sx0.par_chunks_mut(chunk),
                sy0.par_chunks_mut(chunk),
                sz0.par_chunks_mut(chunk),
            ),
        );
        let mut out: Vec<f64> = trans
            .into_par_iter()
            .enumerate()
            .map(|(k, ((ux, uy, uz), (vx, vy, vz), (sx_, sy_, sz_)))| {
                let p0 = k * chunk;
                let p1 = p0 + ux.len();
                let mut e = 0.0;
                for (a, (uu, vv, ss)) in [(ux, vx, sx_), (uy, vy, sy_), (uz, vz, sz_)]
                    .into_iter()
                    .enumerate()
                {
                    e += translate(
                        Translate {
                            u: uu,
                            v: vv,
                            step: ss,
                            f: &f[a][p0..p1],
                            inv_m: &sx.inv_mass[p0..p1],
                            mass: kinetic.then(|| &sx.mass[p0..p1]),
                            keep_step,
                        },
                        dt,
                        rule,
                    );
                }
                e
            })
            .collect();
        if rot {
            let [wx, wy, wz] = w;
            let [px, py, pz] = spin;
            let rots = (
                (
                    wx.par_chunks_mut(chunk),
                    wy.par_chunks_mut(chunk),
                    wz.par_chunks_mut(chunk),
                ),
                (
                    px.par_chunks_mut(chunk),
                    py.par_chunks_mut(chunk),
                    pz.par_chunks_mut(chunk),
                ),
            );
            let [q0, q1, q2, q3] = q;
            let quats = (
                q0.par_chunks_mut(chunk),
                q1.par_chunks_mut(chunk),
                q2.par_chunks_mut(chunk),
                q3.par_chunks_mut(chunk),
            );
            let er: Vec<f64> = (rots, quats)
                .into_par_iter()
                .enumerate()
                .map(|(k, (((wx, wy, wz), (px, py, pz)), (q0, q1, q2, q3)))| {
                    let p0 = k * chunk;
                    let p1 = p0 + wx.len();
                    // Only for step rotations that are not stored (this path's callers store
                    // them).
                    let mut scratch = if keep_step {
                        Vec::new()
                    } else {
                        vec![0.0; 3 * (p1 - p0)]
                    };
                    rotate(
                        Rotate {
                            w: [wx, wy, wz],
                            spin: [px, py, pz],
                            q: [q0, q1, q2, q3],
                            t: [&t[0][p0..p1], &t[1][p0..p1], &t[2][p0..p1]],
                            inv_i: &sx.inv_inertia[p0..p1],
                            inertia: kinetic.then(|| &sx.inertia[p0..p1]),
                            keep_spin: keep_step,
                            scratch: &mut scratch,
                        },
                        dt,
                        rule,
                    )
                })
                .collect();
            for (a, b) in out.iter_mut().zip(er) {
                *a += b;
            }
        }
        out
    };
    let _ = n;
    sums.iter().sum()
}

/// Whether an update by `rule` must store the step's displacements (see `update`).
pub fn stores_step(rule: Rule, keep_step: bool) -> bool {
    keep_step || matches!(rule, Rule::Linear { back, .. } if back != 0.0)
}

/// The motion arrays of every ball, shared by the tasks of a force pass that also makes the
/// update (`forces::Forces::compute` with an `Advance`): each task updates balls of its own.
pub struct SharedMotion<'a> {
    pub u: [SharedMut<'a>; 3],
    pub v: [SharedMut<'a>; 3],
    pub step: [SharedMut<'a>; 3],
    pub q: [SharedMut<'a>; 4],
    pub w: [SharedMut<'a>; 3],
    pub spin: [SharedMut<'a>; 3],
    pub rotations: bool,
}

/// `update` on balls [p0, p1) alone, storing the step when `store_step` (from `stores_step`);
/// `f` and `t` are the forces and moments of the balls; `scratch` holds 3 (p1 - p0) numbers
/// (the step rotations when they are not stored). Returns their m v'^2 + I w'^2 when
/// `kinetic`.
///
/// # Safety
/// No other reference to the balls' entries of `m`, `f` or `t` may be live.
#[allow(clippy::too_many_arguments)]
pub unsafe fn update_range(
    m: &SharedMotion,
    f: &[SharedMut; 3],
    t: &[SharedMut; 3],
    sx: &Statics,
    (p0, p1): (usize, usize),
    dt: f64,
    rule: Rule,
    kinetic: bool,
    store_step: bool,
    scratch: &mut [f64],
) -> f64 {
    let mut e = 0.0;
    // SAFETY (all ranges): the caller's contract.
    for a in 0..3 {
        e += translate(
            Translate {
                u: unsafe { m.u[a].range(p0, p1) },
                v: unsafe { m.v[a].range(p0, p1) },
                step: unsafe { m.step[a].range(p0, p1) },
                f: unsafe { f[a].read(p0, p1) },
                inv_m: &sx.inv_mass[p0..p1],
                mass: kinetic.then(|| &sx.mass[p0..p1]),
                keep_step: store_step,
            },
            dt,
            rule,
        );
    }
    if m.rotations {
        e += rotate(
            Rotate {
                w: arr3(|a| unsafe { m.w[a].range(p0, p1) }),
                spin: arr3(|a| unsafe { m.spin[a].range(p0, p1) }),
                q: unsafe {
                    [
                        m.q[0].range(p0, p1),
                        m.q[1].range(p0, p1),
                        m.q[2].range(p0, p1),
                        m.q[3].range(p0, p1),
                    ]
                },
                t: arr3(|a| unsafe { t[a].read(p0, p1) }),
                inv_i: &sx.inv_inertia[p0..p1],
                inertia: kinetic.then(|| &sx.inertia[p0..p1]),
                keep_spin: store_step,
                scratch,
            },
            dt,
            rule,
        );
    }
    e
}

#[inline(always)]
fn advance<const KEEP_STEP: bool>(
    u: &mut [f64],
    v: &mut [f64],
    s: &mut [f64],
    f: &[f64],
    inv_m: &[f64],
    dt: f64,
    rule: Rule,
) {
    let n = u.len();
    let (v, s, f, inv_m) = (&mut v[..n], &mut s[..n], &f[..n], &inv_m[..n]);
    match rule {
        Rule::Linear { keep, gain, back } => {
            for k in 0..n {
                let a = f[k] * inv_m[k];
                let vn = keep * v[k] + gain * a;
                let d = back * v[k] + dt * vn;
                v[k] = vn;
                if KEEP_STEP {
                    s[k] = d;
                }
                u[k] += d;
            }
        }
        Rule::Local { coefficient } => {
            for k in 0..n {
                let a = local_damped(f[k] * inv_m[k], v[k], dt, coefficient);
                let vn = v[k] + dt * a;
                let d = dt * vn;
                v[k] = vn;
                if KEEP_STEP {
                    s[k] = d;
                }
                u[k] += d;
            }
        }
    }
}

#[inline(always)]
fn spin_only(s: &mut [f64], w: &mut [f64], t: &[f64], inv_i: &[f64], dt: f64, rule: Rule) {
    let n = s.len();
    let (w, t, inv_i) = (&mut w[..n], &t[..n], &inv_i[..n]);
    match rule {
        Rule::Linear { keep, gain, back } => {
            for k in 0..n {
                let a = t[k] * inv_i[k];
                let wn = keep * w[k] + gain * a;
                s[k] = back * w[k] + dt * wn;
                w[k] = wn;
            }
        }
        Rule::Local { coefficient } => {
            for k in 0..n {
                let a = local_damped(t[k] * inv_i[k], w[k], dt, coefficient);
                let wn = w[k] + dt * a;
                s[k] = dt * wn;
                w[k] = wn;
            }
        }
    }
}

/// Cundall's local damping of one DOF's acceleration, with the velocity estimated at the full
/// step (YADE's cundallDamp2nd).
#[inline(always)]
fn local_damped(a: f64, v: f64, dt: f64, d: f64) -> f64 {
    let x = a * (v + 0.5 * dt * a);
    let sign = if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    };
    a * (1.0 - d * sign)
}

/// One component of the translational update of a chunk of balls.
struct Translate<'a> {
    u: &'a mut [f64],
    v: &'a mut [f64],
    step: &'a mut [f64],
    f: &'a [f64],
    inv_m: &'a [f64],
    /// Given: the kinetic sum is wanted.
    mass: Option<&'a [f64]>,
    keep_step: bool,
}

/// The rotational update of a chunk of balls.
struct Rotate<'a, 'b> {
    w: [&'b mut [f64]; 3],
    spin: [&'b mut [f64]; 3],
    q: [&'b mut [f64]; 4],
    t: [&'a [f64]; 3],
    inv_i: &'a [f64],
    /// Given: the kinetic sum is wanted.
    inertia: Option<&'a [f64]>,
    /// Store the step's rotation in `spin` (else it only turns `q`, from `scratch`, which
    /// then holds three times as many numbers as there are balls).
    keep_spin: bool,
    scratch: &'b mut [f64],
}

#[inline(always)]
fn translate_body(x: Translate, dt: f64, rule: Rule) -> f64 {
    if x.keep_step {
        advance::<true>(x.u, x.v, x.step, x.f, x.inv_m, dt, rule);
    } else {
        advance::<false>(x.u, x.v, x.step, x.f, x.inv_m, dt, rule);
    }
    // Not Option::map_or: its closure is not inlined into the vectorised code.
    match x.mass {
        Some(m) => weighted_square_lanes(x.v, m),
        None => 0.0,
    }
}

#[inline(always)]
fn rotate_body(x: Rotate, dt: f64, rule: Rule) -> f64 {
    let Rotate {
        w,
        mut spin,
        q,
        t,
        inv_i,
        inertia,
        keep_spin,
        scratch,
    } = x;
    let m = w[0].len();
    // Three runs of m numbers (empty when the spin is stored).
    let (s0, rest) = scratch.split_at_mut(m.min(scratch.len()));
    let (s1, rest) = rest.split_at_mut(m.min(rest.len()));
    let l2 = m.min(rest.len());
    let scratch = [s0, s1, &mut rest[..l2]];
    let mut e = 0.0;
    for (a, (ww, pp)) in w.into_iter().zip(spin.iter_mut()).enumerate() {
        // The rotation "displacement" is not kept: only its step (the spin).
        let s = if keep_spin {
            &mut **pp
        } else {
            &mut *scratch[a]
        };
        spin_only(s, ww, t[a], inv_i, dt, rule);
        if let Some(i) = inertia {
            e += weighted_square_lanes(ww, i);
        }
    }
    let [q0, q1, q2, q3] = q;
    if keep_spin {
        let [px, py, pz] = spin;
        turn(q0, q1, q2, q3, px, py, pz);
    } else {
        let [px, py, pz] = scratch;
        turn(q0, q1, q2, q3, px, py, pz);
    }
    e
}

// The update loops compiled for the widest vector unit this CPU has (as the force pass; see
// `forces::pick_chunk_fn` for why every variant gives the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx,fma")]
unsafe fn translate_avx512(x: Translate, dt: f64, rule: Rule) -> f64 {
    translate_body(x, dt, rule)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx,fma")]
unsafe fn translate_avx2(x: Translate, dt: f64, rule: Rule) -> f64 {
    translate_body(x, dt, rule)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx,fma")]
unsafe fn rotate_avx512(x: Rotate, dt: f64, rule: Rule) -> f64 {
    rotate_body(x, dt, rule)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx,fma")]
unsafe fn rotate_avx2(x: Rotate, dt: f64, rule: Rule) -> f64 {
    rotate_body(x, dt, rule)
}

fn translate(x: Translate, dt: f64, rule: Rule) -> f64 {
    match VectorUnit::detect() {
        // SAFETY: the CPU has AVX-512F and FMA (detected).
        #[cfg(target_arch = "x86_64")]
        VectorUnit::Avx512 => unsafe { translate_avx512(x, dt, rule) },
        // SAFETY: the CPU has AVX2 and FMA (detected).
        #[cfg(target_arch = "x86_64")]
        VectorUnit::Avx2 => unsafe { translate_avx2(x, dt, rule) },
        _ => translate_body(x, dt, rule),
    }
}

fn rotate(x: Rotate, dt: f64, rule: Rule) -> f64 {
    match VectorUnit::detect() {
        // SAFETY: the CPU has AVX-512F and FMA (detected).
        #[cfg(target_arch = "x86_64")]
        VectorUnit::Avx512 => unsafe { rotate_avx512(x, dt, rule) },
        // SAFETY: the CPU has AVX2 and FMA (detected).
        #[cfg(target_arch = "x86_64")]
        VectorUnit::Avx2 => unsafe { rotate_avx2(x, dt, rule) },
        _ => rotate_body(x, dt, rule),
    }
}

/// Largest |phi|^2 of a step's rotation for which `exp_map`'s series is used.
const EXP_SERIES_LIMIT_SQ: f64 = 1e-4;

/// q <- exp(phi) q, normalised, phi the rotation vector of the step. The common case (every
/// step rotation within the series' range) runs without branches, square roots or divisions,
/// so that it vectorises: the product of two unit quaternions is unit to rounding, and two
/// Newton steps of 1/sqrt(|r|^2) from 1 restore the norm to full precision (their error is
/// O((|r|^2 - 1)^4), against a departure of a few ulps). A chunk with a larger step rotation
/// takes the general formula.
#[inline(always)]
fn turn(
    q0: &mut [f64],
    q1: &mut [f64],
    q2: &mut [f64],
    q3: &mut [f64],
    px: &[f64],
    py: &[f64],
    pz: &[f64],
) {
    let n = q0.len();
    let (q1, q2, q3) = (&mut q1[..n], &mut q2[..n], &mut q3[..n]);
    let (px, py, pz) = (&px[..n], &py[..n], &pz[..n]);
    let mut large = false;
    for k in 0..n {
        large |= px[k] * px[k] + py[k] * py[k] + pz[k] * pz[k] >= EXP_SERIES_LIMIT_SQ;
    }
    if large {
        for k in 0..n {
            let d = exp_map([px[k], py[k], pz[k]]);
            let r = quat_mul(d, [q0[k], q1[k], q2[k], q3[k]]);
            let norm = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]).sqrt();
            q0[k] = r[0] / norm;
            q1[k] = r[1] / norm;
            q2[k] = r[2] / norm;
            q3[k] = r[3] / norm;
        }
        return;
    }
    for k in 0..n {
        let phi = [px[k], py[k], pz[k]];
        let (c, s) = exp_series(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]);
        let d = [c, s * phi[0], s * phi[1], s * phi[2]];
        let r = quat_mul(d, [q0[k], q1[k], q2[k], q3[k]]);
        let n2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3];
        let y = 1.5 - 0.5 * n2;
        let y = y * (1.5 - 0.5 * n2 * y * y);
        q0[k] = r[0] * y;
        q1[k] = r[1] * y;
        q2[k] = r[2] * y;
        q3[k] = r[3] * y;
    }
}

/// cos(|phi|/2) and sin(|phi|/2)/|phi| from |phi|^2 below EXP_SERIES_LIMIT_SQ: half angle
/// h < 5e-3, series to h^6 (error below 1e-20), by Horner's rule on reciprocal constants (a
/// division by 24 or 720 is a division instruction, the slowest in the update loop).
#[inline(always)]
fn exp_series(a2: f64) -> (f64, f64) {
    const C2: f64 = -1.0 / 2.0;
    const C4: f64 = 1.0 / 24.0;
    const C6: f64 = -1.0 / 720.0;
    const S2: f64 = -1.0 / 6.0;
    const S4: f64 = 1.0 / 120.0;
    const S6: f64 = -1.0 / 5040.0;
    let h2 = 0.25 * a2;
    let c = h2.mul_add(h2.mul_add(h2.mul_add(C6, C4), C2), 1.0);
    let s = h2.mul_add(h2.mul_add(h2.mul_add(S6, S4), S2), 1.0);
    (c, 0.5 * s)
}

/// Unit quaternion of the rotation vector phi.
#[inline(always)]
pub fn exp_map(phi: [f64; 3]) -> [f64; 4] {
    let a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2];
    let (c, s) = if a2 < EXP_SERIES_LIMIT_SQ {
        exp_series(a2)
    } else {
        let a = a2.sqrt();
        ((0.5 * a).cos(), (0.5 * a).sin() / a)
    };
    [c, s * phi[0], s * phi[1], s * phi[2]]
}

/// Hamilton product a b of quaternions (w, x, y, z).
#[inline(always)]
pub fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branch_free_turn_matches_the_closed_form_and_stays_unit() {
        // Unit orientations and step rotations within the series' range, turned by the fast
        // path, against exp_map (cos and sin) times q divided by its norm.
        let n = 64;
        let mut q: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; n]);
        let mut phi: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; n]);
        for k in 0..n {
            let t = k as f64;
            let v = [
                1.0,
                (0.7 * t).sin(),
                (1.3 * t).cos() * 0.5,
                0.2 * (0.3 * t).sin(),
            ];
            let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            for a in 0..4 {
                q[a][k] = v[a] / norm;
            }
            let size = 9.9e-3 * (k as f64 / n as f64);
            let dir = [(2.1 * t).cos(), (0.9 * t).sin(), 0.4];
            let dn = dir.iter().map(|a| a * a).sum::<f64>().sqrt();
            for a in 0..3 {
                phi[a][k] = size * dir[a] / dn;
            }
        }
        let expected: Vec<[f64; 4]> = (0..n)
            .map(|k| {
                let a2 = phi[0][k].powi(2) + phi[1][k].powi(2) + phi[2][k].powi(2);
                let a = a2.sqrt();
                let s = if a > 0.0 { (0.5 * a).sin() / a } else { 0.5 };
                let d = [(0.5 * a).cos(), s * phi[0][k], s * phi[1][k], s * phi[2][k]];
                let r = quat_mul(d, [q[0][k], q[1][k], q[2][k], q[3][k]]);
                let norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
                r.map(|x| x / norm)
            })
            .collect();
        let [q0, q1, q2, q3] = &mut q;
        turn(q0, q1, q2, q3, &phi[0], &phi[1], &phi[2]);
        for k in 0..n {
            let got = [q[0][k], q[1][k], q[2][k], q[3][k]];
            let norm2: f64 = got.iter().map(|x| x * x).sum();
            assert!(
                (norm2 - 1.0).abs() < 1e-15,
                "slot {k}: |q|^2 - 1 = {}",
                norm2 - 1.0
            );
            for a in 0..4 {
                assert!((got[a] - expected[k][a]).abs() < 1e-15, "slot {k}");
            }
        }
    }
}
