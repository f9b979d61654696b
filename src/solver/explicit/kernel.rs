//! Geometrically exact bond laws, one slot (bond) at a time, written so that loops over a run of
//! slots vectorise: no branches on data, no calls, every input a contiguous slice.
//!
//! Both laws take the current bond vector r = D + (u_j - u_i) from the displacements and the
//! family's reference vector D, and the elongation e = |r| - r0 in the cancellation-free form
//! e = (2 D.du + du.du) / (|r| + r0), so that tiny loads keep full relative precision.
//!
//! Central (LIGGGHTS `bond_style harmonic` with K = k/2): F_i = k e n, n = r/|r|.
//!
//! Bonded (YADE's Law2_ScGeom6D_CohFrictPhys_CohesionMoment with phys.kn, ks, kr, ktw set, on
//! ScGeom6D with avoidGranularRatcheting): normal force kn e n; the shear force is incremental and
//! carried with the bond: each step it is first rotated as YADE's ScGeom::rotate does (by
//! n_old x n, then by the mean spin 0.5 n_old.(dtheta_i + dtheta_j) about n_old, both to first
//! order), then incremented by ks times the tangential part of
//! alpha (du_j - du_i) + R_i n x dtheta_i + R_j n x dtheta_j, alpha = (R_i + R_j)/|r|, with du and
//! dtheta the displacement and rotation of the last step. Bending and twisting act on the rotation
//! vector psi of q_i q_j^* (YADE's ScGeom6D::precomputeRotations with identity initial
//! orientations): M_i = -(kt (psi.n) n + kb (psi - (psi.n) n)). The force acts at the contact
//! point at |r| R_i / (R_i + R_j) from centre i (YADE's radius1 - penetrationDepth/2 for equal
//! balls; for unequal ones YADE's point would make the law non-symmetric where balls have a gap).
//!
//! In small strain these reduce to `bond_law`: psi = theta_i - theta_j, so M_i = Kr (theta_j -
//! theta_i), and the accumulated shear is alpha0 KS (I - n n)(u_j - u_i + rho_i n x theta_i +
//! rho_j n x theta_j), alpha0 = (R_i + R_j)/L0 and rho_i = R_i / alpha0 (1 and R_i for touching
//! balls).

use super::layout::Family;

/// Largest |v| of the relative-rotation quaternion for which the series of 2 asin(s)/s is used
/// (relative truncation error below 1e-17); beyond it the slot is recomputed with atan2.
const SERIES_LIMIT_SQ: f64 = 9e-4;

/// Per-family constants of the central law.
#[derive(Debug, Clone, Copy)]
pub struct CentralConst {
    pub d: [f64; 3],
    pub two_d: [f64; 3],
    pub r0: f64,
    pub kn: f64,
    pub inv_kn: f64,
}

impl CentralConst {
    pub fn of(f: &Family) -> Self {
        let kn = f.stiffness.kn_n_per_m;
        CentralConst {
            d: f.d,
            two_d: [2.0 * f.d[0], 2.0 * f.d[1], 2.0 * f.d[2]],
            r0: f.r0,
            kn,
            inv_kn: if kn > 0.0 { 1.0 / kn } else { 0.0 },
        }
    }
}

/// Displacements of the i ends and j ends of a run of slots.
pub struct Ends<'a> {
    pub i: [&'a [f64]; 3],
    pub j: [&'a [f64]; 3],
}

/// Largest |x|, x = |r|^2/r0^2 - 1, for which the stretch series below are used: ten terms leave
/// a relative truncation error below 4e-18 up to a 1 % stretch. Beyond it a run is evaluated
/// again with a square root and a division.
const SERIES_STRETCH_LIMIT: f64 = 0.02;

/// (1 - (1 + x)^(-1/2)) / x = sum A_k x^k with A_k = -binom(-1/2, k + 1): with
/// c = x A(x), e / |r| = c and r0 / |r| = 1 - c. Exact binary fractions.
const INV_SQRT_SERIES: [f64; 10] = [
    1.0 / 2.0,
    -3.0 / 8.0,
    5.0 / 16.0,
    -35.0 / 128.0,
    63.0 / 256.0,
    -231.0 / 1024.0,
    429.0 / 2048.0,
    -6435.0 / 32768.0,
    12155.0 / 65536.0,
    -46189.0 / 262144.0,
];

/// ((1 + x)^(1/2) - 1) / x = sum B_k x^k with B_k = binom(1/2, k + 1): e = r0 x B(x).
const SQRT_SERIES: [f64; 10] = [
    1.0 / 2.0,
    -1.0 / 8.0,
    1.0 / 16.0,
    -5.0 / 128.0,
    7.0 / 256.0,
    -21.0 / 1024.0,
    33.0 / 2048.0,
    -429.0 / 32768.0,
    715.0 / 65536.0,
    -2431.0 / 262144.0,
];

/// A degree-9 polynomial by Estrin's scheme: a few fused multiply-adds deep instead of nine, and
/// no square root or division, whose unit is the bottleneck of these loops otherwise. Fused
/// multiply-adds are rounded once, so every instruction set gives the same bits.
#[inline(always)]
fn series(c: &[f64; 10], x: f64) -> f64 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let q0 = c[1].mul_add(x, c[0]);
    let q1 = c[3].mul_add(x, c[2]);
    let q2 = c[5].mul_add(x, c[4]);
    let q3 = c[7].mul_add(x, c[6]);
    let q4 = c[9].mul_add(x, c[8]);
    let r0 = q1.mul_add(x2, q0);
    let r1 = q3.mul_add(x2, q2);
    q4.mul_add(x8, r1.mul_add(x4, r0))
}

/// 2 D.du + du.du = |r|^2 - r0^2 without the cancellation.
#[inline(always)]
fn stretch_numerator(two_d: &[f64; 3], du: [f64; 3]) -> f64 {
    du[0].mul_add(
        two_d[0] + du[0],
        du[1].mul_add(two_d[1] + du[1], du[2] * (two_d[2] + du[2])),
    )
}

/// Central law on a run of slots: force on i into `out`, potential energy into `pe` when given.
#[inline(always)]
pub fn central_run(
    c: &CentralConst,
    u: &Ends,
    mask: &[f64],
    out: [&mut [f64]; 3],
    pe: Option<&mut [f64]>,
) {
    let [ox, oy, oz] = out;
    match pe {
        Some(p) => {
            if !central_loop::<true, false>(c, u, mask, [&mut *ox, &mut *oy, &mut *oz], &mut *p) {
                central_loop::<true, true>(c, u, mask, [ox, oy, oz], p);
            }
        }
        None => {
            if !central_loop::<false, false>(c, u, mask, [&mut *ox, &mut *oy, &mut *oz], &mut []) {
                central_loop::<false, true>(c, u, mask, [ox, oy, oz], &mut []);
            }
        }
    }
}

/// One pass of the central law; without EXACT returns false (results unusable) when a slot is
/// beyond NEWTON_LIMIT.
#[inline(always)]
fn central_loop<const PE: bool, const EXACT: bool>(
    c: &CentralConst,
    u: &Ends,
    mask: &[f64],
    out: [&mut [f64]; 3],
    pe: &mut [f64],
) -> bool {
    let n = mask.len();
    let (uix, uiy, uiz) = (&u.i[0][..n], &u.i[1][..n], &u.i[2][..n]);
    let (ujx, ujy, ujz) = (&u.j[0][..n], &u.j[1][..n], &u.j[2][..n]);
    let [ox, oy, oz] = out;
    let (ox, oy, oz) = (&mut ox[..n], &mut oy[..n], &mut oz[..n]);
    let pl = if PE { n } else { 0 };
    let pe = &mut pe[..pl];
    let inv_r0 = 1.0 / c.r0;
    let inv_r02 = inv_r0 * inv_r0;
    let r02 = c.r0 * c.r0;
    let mut beyond = false;
    for k in 0..n {
        let dux = ujx[k] - uix[k];
        let duy = ujy[k] - uiy[k];
        let duz = ujz[k] - uiz[k];
        let rx = c.d[0] + dux;
        let ry = c.d[1] + duy;
        let rz = c.d[2] + duz;
        let num = stretch_numerator(&c.two_d, [dux, duy, duz]);
        // k e / |r|.
        let s = if EXACT {
            let r2 = rx * rx + ry * ry + rz * rz;
            let rl = r2.sqrt();
            mask[k] * c.kn * num / (r2 + c.r0 * rl)
        } else {
            // A ghost slot (mask 0) joins two balls that need not be close: its stretch is
            // taken as zero, so that it neither sends its run to the exact path nor overflows.
            let x = mask[k] * num * inv_r02;
            beyond |= x.abs() > SERIES_STRETCH_LIMIT;
            c.kn * (x * series(&INV_SQRT_SERIES, x))
        };
        ox[k] = s * rx;
        oy[k] = s * ry;
        oz[k] = s * rz;
        if PE {
            // |F|^2 / (2 k) = k e^2 / 2, |r|^2 = r0^2 + num.
            pe[k] = 0.5 * s * s * (r02 + num) * c.inv_kn;
        }
    }
    EXACT || !beyond
}

/// Per-family constants of the bonded law.
#[derive(Debug, Clone, Copy)]
pub struct BondedConst {
    pub d: [f64; 3],
    pub two_d: [f64; 3],
    pub r0: f64,
    pub kn: f64,
    pub ks: f64,
    pub kb: f64,
    pub kt: f64,
    pub inv_ks: f64,
    pub inv_r0: f64,
    pub ri: f64,
    pub rj: f64,
}

impl BondedConst {
    pub fn of(f: &Family) -> Self {
        let k = f.stiffness;
        BondedConst {
            d: f.d,
            two_d: [2.0 * f.d[0], 2.0 * f.d[1], 2.0 * f.d[2]],
            r0: f.r0,
            kn: k.kn_n_per_m,
            ks: k.ks_n_per_m,
            kb: k.kb_nm_per_rad,
            kt: k.kt_nm_per_rad,
            inv_ks: if k.ks_n_per_m > 0.0 {
                1.0 / k.ks_n_per_m
            } else {
                0.0
            },
            inv_r0: 1.0 / f.r0,
            ri: f.radius_i_m,
            rj: f.radius_j_m,
        }
    }
}

/// What one bonded slot reads.
#[derive(Debug, Clone, Copy, Default)]
pub struct BondedIn {
    /// u_j - u_i (m).
    pub du: [f64; 3],
    /// Displacement of i and j over the last step (m).
    pub step_i: [f64; 3],
    pub step_j: [f64; 3],
    /// Rotation vectors of i and j over the last step (rad).
    pub spin_i: [f64; 3],
    pub spin_j: [f64; 3],
    /// Orientations (w, x, y, z).
    pub qi: [f64; 4],
    pub qj: [f64; 4],
    /// Shear force on i and bond normal after the previous step.
    pub shear: [f64; 3],
    pub normal: [f64; 3],
    pub mask: f64,
}

/// What one bonded slot gives.
#[derive(Debug, Clone, Copy, Default)]
pub struct BondedOut {
    /// Force on i (N).
    pub f: [f64; 3],
    /// Moment on i and on j about their centres (N m).
    pub ti: [f64; 3],
    pub tj: [f64; 3],
    /// Spring moment (bending + twisting) on i (N m).
    pub spring: [f64; 3],
    pub shear: [f64; 3],
    pub normal: [f64; 3],
    pub pe: f64,
    /// The relative rotation was beyond the series' range (recompute with EXACT).
    pub large: bool,
}

#[inline(always)]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline(always)]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The bonded law on one slot. EXACT evaluates 2 asin(s)/s with atan2 instead of the series.
#[inline(always)]
pub fn bonded_slot<const EXACT: bool>(c: &BondedConst, x: &BondedIn) -> BondedOut {
    let du = x.du;
    let r = [c.d[0] + du[0], c.d[1] + du[1], c.d[2] + du[2]];
    let num = stretch_numerator(&c.two_d, du);
    // A ghost slot (mask 0) is taken at zero stretch (see `central_loop`).
    let xs = x.mask * num * c.inv_r0 * c.inv_r0;
    // 1/|r| and the elongation e = |r| - r0.
    let (inv_rl, e) = if EXACT {
        let rl = dot(r, r).sqrt();
        let sum = rl + c.r0;
        let t = 1.0 / (rl * sum);
        (t * sum, num * t * rl)
    } else {
        let cc = xs * series(&INV_SQRT_SERIES, xs);
        (
            (1.0 - cc) * c.inv_r0,
            c.r0 * (xs * series(&SQRT_SERIES, xs)),
        )
    };
    let n = [r[0] * inv_rl, r[1] * inv_rl, r[2] * inv_rl];

    // Shear force carried with the bond (YADE's ScGeom::rotate, first order).
    let no = x.normal;
    let axis = cross(no, n);
    let s0 = x.shear;
    let s1c = cross(s0, axis);
    let s1 = [s0[0] - s1c[0], s0[1] - s1c[1], s0[2] - s1c[2]];
    let spin = 0.5 * (dot(no, x.spin_i) + dot(no, x.spin_j));
    let tw = [spin * no[0], spin * no[1], spin * no[2]];
    let s2c = cross(s1, tw);
    let s2 = [s1[0] - s2c[0], s1[1] - s2c[1], s1[2] - s2c[2]];
    // Shear increment without granular ratcheting.
    let alpha = (c.ri + c.rj) * inv_rl;
    let ai = cross(n, x.spin_i);
    let aj = cross(n, x.spin_j);
    let mut inc = [0.0; 3];
    for a in 0..3 {
        inc[a] = alpha * (x.step_j[a] - x.step_i[a]) + c.ri * ai[a] + c.rj * aj[a];
    }
    let inc_n = dot(inc, n);
    let ks = c.ks * x.mask;
    let mut shear = [0.0; 3];
    for a in 0..3 {
        shear[a] = s2[a] + ks * (inc[a] - inc_n * n[a]);
    }

    let fnorm = c.kn * x.mask * e;
    let f = [
        fnorm * n[0] + shear[0],
        fnorm * n[1] + shear[1],
        fnorm * n[2] + shear[2],
    ];

    // Relative rotation q_i q_j^*.
    let (qi, qj) = (x.qi, x.qj);
    let vi = [qi[1], qi[2], qi[3]];
    let vj = [qj[1], qj[2], qj[3]];
    let vx = cross(vi, vj);
    let mut w = qi[0] * qj[0] + dot(vi, vj);
    let mut v = [
        qj[0] * vi[0] - qi[0] * vj[0] - vx[0],
        qj[0] * vi[1] - qi[0] * vj[1] - vx[1],
        qj[0] * vi[2] - qi[0] * vj[2] - vx[2],
    ];
    // q and -q are the same rotation: take the angle in [-pi, pi].
    let sign = if w < 0.0 { -1.0 } else { 1.0 };
    w *= sign;
    for a in 0..3 {
        v[a] *= sign;
    }
    let s2v = dot(v, v);
    let factor = if EXACT {
        let s = s2v.sqrt();
        if s > 0.0 {
            2.0 * s.atan2(w) / s
        } else {
            2.0
        }
    } else {
        // 2 asin(s)/s = 2 (1 + s^2/6 + 3 s^4/40 + 5 s^6/112 + 35 s^8/1152 + ...)
        2.0 + s2v * (1.0 / 3.0 + s2v * (3.0 / 20.0 + s2v * (5.0 / 56.0 + s2v * (35.0 / 576.0))))
    };
    let psi = [factor * v[0], factor * v[1], factor * v[2]];
    let twist = dot(psi, n);
    let bend = [
        psi[0] - twist * n[0],
        psi[1] - twist * n[1],
        psi[2] - twist * n[2],
    ];
    let kb = c.kb * x.mask;
    let kt = c.kt * x.mask;
    let spring = [
        -(kt * twist * n[0] + kb * bend[0]),
        -(kt * twist * n[1] + kb * bend[1]),
        -(kt * twist * n[2] + kb * bend[2]),
    ];
    let nf = cross(n, f);
    // The contact point divides the current bond in the ratio of the radii: the arms the shear
    // increment above uses (R_i / alpha), so the law's small-strain limit is `bond_law`'s
    // symmetric stiffness, and the arms add up to |r| (no spurious torque) also for balls with a
    // gap. For equal balls this is YADE's radius1 - penetrationDepth/2.
    let arm_i = c.ri / alpha;
    let arm_j = c.rj / alpha;
    let ti = [
        arm_i * nf[0] + spring[0],
        arm_i * nf[1] + spring[1],
        arm_i * nf[2] + spring[2],
    ];
    let tj = [
        arm_j * nf[0] - spring[0],
        arm_j * nf[1] - spring[1],
        arm_j * nf[2] - spring[2],
    ];
    // The shear spring acts on the arms' relative displacement with stiffness alpha ks (see the
    // increment above), so it stores |F_s|^2 / (2 alpha ks).
    let pe = 0.5
        * (fnorm * e
            + dot(shear, shear) * c.inv_ks / alpha
            + kb * dot(bend, bend)
            + kt * twist * twist);
    BondedOut {
        f,
        ti,
        tj,
        spring,
        shear,
        normal: n,
        pe,
        large: !EXACT && (x.mask * s2v > SERIES_LIMIT_SQ || xs.abs() > SERIES_STRETCH_LIMIT),
    }
}

/// Particle arrays one bonded run reads, for its i ends or its j ends.
pub struct BondedSide<'a> {
    pub u: [&'a [f64]; 3],
    pub step: [&'a [f64]; 3],
    pub spin: [&'a [f64]; 3],
    pub q: [&'a [f64]; 4],
}

/// Bonded law on a run of slots. `state_in` is (shear, normal) per slot, `state_out` receives
/// the new values when given (only the owner of a slot stores them).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn bonded_run(
    c: &BondedConst,
    si: &BondedSide,
    sj: &BondedSide,
    mask: &[f64],
    state_in: [&[f64]; 6],
    out: [&mut [f64]; 9],
    state_out: Option<[&mut [f64]; 6]>,
    pe: Option<&mut [f64]>,
) {
    let n = mask.len();
    let mut dummy_state: [&mut [f64]; 6] = Default::default();
    let mut dummy_pe: &mut [f64] = &mut [];
    let large = match (state_out, pe) {
        (Some(so), Some(p)) => {
            bonded_loop::<true, true, false>(c, si, sj, mask, &state_in, out, so, p)
        }
        (Some(so), None) => {
            bonded_loop::<true, false, false>(c, si, sj, mask, &state_in, out, so, dummy_pe)
        }
        (None, Some(p)) => {
            bonded_loop::<false, true, false>(c, si, sj, mask, &state_in, out, dummy_state, p)
        }
        (None, None) => bonded_loop::<false, false, false>(
            c,
            si,
            sj,
            mask,
            &state_in,
            out,
            std::mem::take(&mut dummy_state),
            std::mem::take(&mut dummy_pe),
        ),
    };
    debug_assert!(n == mask.len());
    let _ = large;
}

/// Lanes per group: inputs are copied into small local arrays first, so that the compiler sees
/// no possible aliasing between the many input and output slices and vectorises the lane loop.
const LANES: usize = 8;

#[inline(always)]
fn lanes_in(dst: &mut [f64; LANES], src: &[f64]) {
    if src.len() == LANES {
        dst.copy_from_slice(src);
    } else {
        dst[..src.len()].copy_from_slice(src);
    }
}

#[inline(always)]
fn lanes_out(dst: &mut [f64], src: &[f64; LANES]) {
    if dst.len() == LANES {
        dst.copy_from_slice(src);
    } else {
        let m = dst.len();
        dst.copy_from_slice(&src[..m]);
    }
}

/// Returns whether a slot's relative rotation was beyond the series (then the whole run is
/// evaluated again with the exact formula, still storing everything).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn bonded_loop<const STORE: bool, const PE: bool, const EXACT: bool>(
    c: &BondedConst,
    si: &BondedSide,
    sj: &BondedSide,
    mask: &[f64],
    state_in: &[&[f64]; 6],
    out: [&mut [f64]; 9],
    state_out: [&mut [f64]; 6],
    pe: &mut [f64],
) -> bool {
    let n = mask.len();
    let mut large = false;
    let [o0, o1, o2, o3, o4, o5, o6, o7, o8] = out;
    let [s0, s1, s2, s3, s4, s5] = state_out;
    let mut k0 = 0;
    while k0 < n {
        let m = LANES.min(n - k0);
        // Inputs, lane-major; unused lanes stay a harmless bond at rest with mask 0.
        let mut inp = [[0.0f64; LANES]; 30];
        for l in 0..LANES {
            inp[15][l] = 1.0; // q_i w
            inp[19][l] = 1.0; // q_j w
            inp[27][l] = 1.0; // normal x
        }
        let rng = k0..k0 + m;
        for a in 0..3 {
            let (uj, ui) = (&sj.u[a][rng.clone()], &si.u[a][rng.clone()]);
            if m == LANES {
                for l in 0..LANES {
                    inp[a][l] = uj[l] - ui[l];
                }
            } else {
                for l in 0..m {
                    inp[a][l] = uj[l] - ui[l];
                }
            }
            lanes_in(&mut inp[3 + a], &si.step[a][rng.clone()]);
            lanes_in(&mut inp[6 + a], &sj.step[a][rng.clone()]);
            lanes_in(&mut inp[9 + a], &si.spin[a][rng.clone()]);
            lanes_in(&mut inp[12 + a], &sj.spin[a][rng.clone()]);
            lanes_in(&mut inp[24 + a], &state_in[a][rng.clone()]);
            lanes_in(&mut inp[27 + a], &state_in[3 + a][rng.clone()]);
        }
        for a in 0..4 {
            lanes_in(&mut inp[15 + a], &si.q[a][rng.clone()]);
            lanes_in(&mut inp[19 + a], &sj.q[a][rng.clone()]);
        }
        lanes_in(&mut inp[23], &mask[rng.clone()]);
        let mut res = [[0.0f64; LANES]; 16];
        let mut big = [false; LANES];
        for l in 0..LANES {
            let g = |i: usize| inp[i][l];
            let x = BondedIn {
                du: [g(0), g(1), g(2)],
                step_i: [g(3), g(4), g(5)],
                step_j: [g(6), g(7), g(8)],
                spin_i: [g(9), g(10), g(11)],
                spin_j: [g(12), g(13), g(14)],
                qi: [g(15), g(16), g(17), g(18)],
                qj: [g(19), g(20), g(21), g(22)],
                mask: g(23),
                shear: [g(24), g(25), g(26)],
                normal: [g(27), g(28), g(29)],
            };
            let r = bonded_slot::<EXACT>(c, &x);
            for a in 0..3 {
                res[a][l] = r.f[a];
                res[3 + a][l] = r.ti[a];
                res[6 + a][l] = r.tj[a];
                res[9 + a][l] = r.shear[a];
                res[12 + a][l] = r.normal[a];
            }
            res[15][l] = r.pe;
            big[l] = r.large;
        }
        large |= big.iter().any(|&b| b);
        for (o, r) in [
            (&mut *o0, &res[0]),
            (&mut *o1, &res[1]),
            (&mut *o2, &res[2]),
            (&mut *o3, &res[3]),
            (&mut *o4, &res[4]),
            (&mut *o5, &res[5]),
            (&mut *o6, &res[6]),
            (&mut *o7, &res[7]),
            (&mut *o8, &res[8]),
        ] {
            lanes_out(&mut o[rng.clone()], r);
        }
        if STORE {
            for (o, r) in [
                (&mut *s0, &res[9]),
                (&mut *s1, &res[10]),
                (&mut *s2, &res[11]),
                (&mut *s3, &res[12]),
                (&mut *s4, &res[13]),
                (&mut *s5, &res[14]),
            ] {
                lanes_out(&mut o[rng.clone()], r);
            }
        }
        if PE {
            lanes_out(&mut pe[rng.clone()], &res[15]);
        }
        k0 += LANES;
    }
    if !EXACT && large {
        return bonded_loop::<STORE, PE, true>(
            c,
            si,
            sj,
            mask,
            state_in,
            [o0, o1, o2, o3, o4, o5, o6, o7, o8],
            [s0, s1, s2, s3, s4, s5],
            pe,
        );
    }
    large
}
