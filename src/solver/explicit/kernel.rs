//! Geometrically exact bond laws, one slot (bond) at a time, written so that loops over a run of
//! slots vectorise: no branches on data, no calls, every input a contiguous slice (the bonded law
//! over the `lane` type, eight slots per AVX-512 register or pair of AVX2 registers).
//!
//! Both laws take the current bond vector r = D + (u_j - u_i) from the displacements and the
//! family's reference vector D, and the stretch x = |r|^2/r0^2 - 1 in the cancellation-free form
//! x = (2 D.du + du.du) / r0^2, so that tiny loads keep full relative precision; e/|r|, r0/|r|
//! and e/r0 follow from x by series (exact path: square root and division beyond 1 % stretch).
//!
//! Central (LIGGGHTS `bond_style harmonic` with K = k/2): F_i = k e n, n = r/|r|.
//!
//! Bonded (YADE's Law2_ScGeom6D_CohFrictPhys_CohesionMoment with phys.kn, ks, kr, ktw set, on
//! ScGeom6D with avoidGranularRatcheting): normal force kn e n; the shear force is incremental and
//! carried with the bond: each step it is first rotated as YADE's ScGeom::rotate does (by
//! n_old x n, then by the mean spin 0.5 n.(dtheta_i + dtheta_j) about the normal, both to first
//! order; see `bonded_lanes` for the liberty taken), then incremented by ks times the tangential
//! part of alpha (du_j - du_i) + R_i n x dtheta_i + R_j n x dtheta_j, alpha = (R_i + R_j)/|r|,
//! with du and dtheta the displacement and rotation of the last step (stored, or dt times the
//! velocities that made them). The shear force per slot is the only state, updated in place. Bending and twisting act on the rotation
//! vector psi of q_i q_j^* (YADE's ScGeom6D::precomputeRotations with identity initial
//! orientations): M_i = -(kt (psi.n) n + kb (psi - (psi.n) n)). The force acts at the contact
//! point at |r| R_i / (R_i + R_j) from centre i (YADE's radius1 - penetrationDepth/2 for equal
//! balls; for unequal ones YADE's point would make the law non-symmetric where balls have a gap).
//!
//! In small strain these reduce to `bond_law`: psi = theta_i - theta_j, so M_i = Kr (theta_j -
//! theta_i), and the accumulated shear is alpha0 KS (I - n n)(u_j - u_i + rho_i n x theta_i +
//! rho_j n x theta_j), alpha0 = (R_i + R_j)/L0 and rho_i = R_i / alpha0 (1 and R_i for touching
//! balls).

use super::lane::Lane;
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
fn series<L: Lane>(c: &[f64; 10], x: L) -> L {
    let k = L::splat;
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let q0 = k(c[1]).mul_add(x, k(c[0]));
    let q1 = k(c[3]).mul_add(x, k(c[2]));
    let q2 = k(c[5]).mul_add(x, k(c[4]));
    let q3 = k(c[7]).mul_add(x, k(c[6]));
    let q4 = k(c[9]).mul_add(x, k(c[8]));
    let r0 = q1.mul_add(x2, q0);
    let r1 = q3.mul_add(x2, q2);
    q4.mul_add(x8, r1.mul_add(x4, r0))
}

/// 2 D.du + du.du = |r|^2 - r0^2 without the cancellation.
#[inline(always)]
fn stretch_numerator<L: Lane>(two_d: &[L; 3], du: [L; 3]) -> L {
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
                central_exact_where_beyond::<true>(c, u, mask, [ox, oy, oz], p);
            }
        }
        None => {
            if !central_loop::<false, false>(c, u, mask, [&mut *ox, &mut *oy, &mut *oz], &mut []) {
                central_exact_where_beyond::<false>(c, u, mask, [ox, oy, oz], &mut []);
            }
        }
    }
}

/// Each slot of a run that is beyond the series' range, again with the exact law. The choice is
/// made slot by slot, so that a slot's force does not depend on the run it was evaluated in
/// (chunks evaluate halo slots in runs of their own): results do not depend on the threads.
#[cold]
fn central_exact_where_beyond<const PE: bool>(
    c: &CentralConst,
    u: &Ends,
    mask: &[f64],
    out: [&mut [f64]; 3],
    pe: &mut [f64],
) {
    let [ox, oy, oz] = out;
    for k in 0..mask.len() {
        let one = Ends {
            i: [&u.i[0][k..k + 1], &u.i[1][k..k + 1], &u.i[2][k..k + 1]],
            j: [&u.j[0][k..k + 1], &u.j[1][k..k + 1], &u.j[2][k..k + 1]],
        };
        let m = &mask[k..k + 1];
        let p: &mut [f64] = if PE { &mut pe[k..k + 1] } else { &mut [] };
        let o = [&mut ox[k..k + 1], &mut oy[k..k + 1], &mut oz[k..k + 1]];
        if !central_loop::<PE, false>(c, &one, m, o, &mut *p) {
            let o = [&mut ox[k..k + 1], &mut oy[k..k + 1], &mut oz[k..k + 1]];
            central_loop::<PE, true>(c, &one, m, o, p);
        }
    }
}

/// One pass of the central law; without EXACT returns false (results of the slots beyond it
/// unusable) when a slot is beyond SERIES_STRETCH_LIMIT.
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

/// Per-family constants of the bonded law, with the combinations the law uses precomputed.
#[derive(Debug, Clone, Copy)]
pub struct BondedConst {
    /// Reference bond vector (m) and twice it.
    pub d: [f64; 3],
    pub two_d: [f64; 3],
    /// Reference length (m), its inverse and inverse square.
    pub r0: f64,
    pub inv_r0: f64,
    pub inv_r02: f64,
    /// Normal and shear stiffness (N/m), bending and twisting stiffness (N m/rad).
    pub kn: f64,
    pub ks: f64,
    pub kb: f64,
    pub kt: f64,
    /// kt - kb (N m/rad): the moment is -(kb psi + (kt - kb) (psi.n) n).
    pub kt_minus_kb: f64,
    /// 1 / (ks (R_i + R_j)) (1/N), for the shear spring's energy.
    pub inv_ks_sum_r: f64,
    /// Radii of the i and j balls (m), their sum, and the shares R_i / (R_i + R_j),
    /// R_j / (R_i + R_j) of the bond from each centre to the contact point.
    pub ri: f64,
    pub rj: f64,
    pub sum_r: f64,
    pub share_i: f64,
    pub share_j: f64,
}

impl BondedConst {
    /// Constants of a bond with reference vector `d` (m) between balls of radii `ri`, `rj` (m).
    #[allow(clippy::too_many_arguments)]
    pub fn new(d: [f64; 3], ri: f64, rj: f64, kn: f64, ks: f64, kb: f64, kt: f64) -> Self {
        let r0 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let sum_r = ri + rj;
        BondedConst {
            d,
            two_d: [2.0 * d[0], 2.0 * d[1], 2.0 * d[2]],
            r0,
            inv_r0: 1.0 / r0,
            inv_r02: 1.0 / (r0 * r0),
            kn,
            ks,
            kb,
            kt,
            kt_minus_kb: kt - kb,
            inv_ks_sum_r: if ks > 0.0 { 1.0 / (ks * sum_r) } else { 0.0 },
            ri,
            rj,
            sum_r,
            share_i: ri / sum_r,
            share_j: rj / sum_r,
        }
    }

    pub fn of(f: &Family) -> Self {
        let k = f.stiffness;
        let mut c = BondedConst::new(
            f.d,
            f.radius_i_m,
            f.radius_j_m,
            k.kn_n_per_m,
            k.ks_n_per_m,
            k.kb_nm_per_rad,
            k.kt_nm_per_rad,
        );
        // The family's own reference length (the same number up to rounding).
        c.r0 = f.r0;
        c.inv_r0 = 1.0 / f.r0;
        c.inv_r02 = c.inv_r0 * c.inv_r0;
        c
    }
}

/// What one bonded slot (or eight, see `lane`) reads.
#[derive(Debug, Clone, Copy, Default)]
pub struct BondedIn<L = f64> {
    /// u_j - u_i (m).
    pub du: [L; 3],
    /// Displacement of i and j over the last step (m), and their rotation vectors then
    /// (rad), each divided by `step_scale`.
    pub step_i: [L; 3],
    pub step_j: [L; 3],
    pub spin_i: [L; 3],
    pub spin_j: [L; 3],
    /// 1 when the four above are the step's displacements and rotations; the step (s) when
    /// they are the velocities (m/s, rad/s) that made them.
    pub step_scale: L,
    /// Orientations (w, x, y, z).
    pub qi: [L; 4],
    pub qj: [L; 4],
    /// Shear force on i after the previous step (N).
    pub shear: [L; 3],
    pub mask: L,
}

/// What one bonded slot (or eight) gives.
#[derive(Debug, Clone, Copy, Default)]
pub struct BondedOut<L = f64> {
    /// Force on i (N).
    pub f: [L; 3],
    /// Moment on i and on j about their centres (N m).
    pub ti: [L; 3],
    pub tj: [L; 3],
    /// Spring moment (bending + twisting) on i (N m).
    pub spring: [L; 3],
    pub shear: [L; 3],
    pub normal: [L; 3],
    pub pe: L,
    /// The relative rotation or the stretch was beyond the series' range (recompute with
    /// EXACT).
    pub large: bool,
}

#[inline(always)]
fn cross<L: Lane>(a: [L; 3], b: [L; 3]) -> [L; 3] {
    [
        a[1].mul_sub(b[2], a[2] * b[1]),
        a[2].mul_sub(b[0], a[0] * b[2]),
        a[0].mul_sub(b[1], a[1] * b[0]),
    ]
}
#[inline(always)]
fn dot<L: Lane>(a: [L; 3], b: [L; 3]) -> L {
    a[0].mul_add(b[0], a[1].mul_add(b[1], a[2] * b[2]))
}
#[inline(always)]
fn scale<L: Lane>(s: L, a: [L; 3]) -> [L; 3] {
    [s * a[0], s * a[1], s * a[2]]
}
/// [f(0), f(1), f(2)] (array::map does not inline into the vector code).
#[inline(always)]
fn tri<L: Copy>(f: impl Fn(usize) -> L) -> [L; 3] {
    [f(0), f(1), f(2)]
}
/// a - a x b with fused multiply-adds (a turned by the small rotation vector b, first order).
#[inline(always)]
fn minus_cross<L: Lane>(a: [L; 3], b: [L; 3]) -> [L; 3] {
    [
        a[2].mul_add(b[1], a[1].neg_mul_add(b[2], a[0])),
        a[0].mul_add(b[2], a[2].neg_mul_add(b[0], a[1])),
        a[1].mul_add(b[0], a[0].neg_mul_add(b[1], a[2])),
    ]
}
#[inline(always)]
fn add3<L: Lane>(a: [L; 3], b: [L; 3]) -> [L; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
fn sub3<L: Lane>(a: [L; 3], b: [L; 3]) -> [L; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The bonded law on one slot. EXACT evaluates 2 asin(s)/s with atan2 and the stretch with a
/// square root instead of the series.
#[inline(always)]
pub fn bonded_slot<const EXACT: bool>(c: &BondedConst, x: &BondedIn) -> BondedOut {
    bonded_lanes::<EXACT, f64>(c, x)
}

/// The bonded law on one slot per lane of L.
///
/// Written for few operations, as fused multiply-adds where they pair up: the normal force is
/// kn (e/|r|) r, so the elongation itself is needed only for the energy; the moment of the force
/// about centre i is share_i (r x F_s) (the arm share_i |r| n crosses only the shear part); the
/// two rotation terms of the shear increment share one cross product.
#[inline(always)]
pub fn bonded_lanes<const EXACT: bool, L: Lane>(c: &BondedConst, x: &BondedIn<L>) -> BondedOut<L> {
    let rot = relative_rotation::<EXACT, L>(x.qi, x.qj, x.mask);
    bonded_given_rotation::<EXACT, L>(c, x, rot)
}

/// The relative rotation of a bond's ends (see `relative_rotation`).
#[derive(Clone, Copy)]
struct RelativeRotation<L> {
    /// Rotation vector (rad), zero on a ghost slot.
    psi: [L; 3],
    /// |v|^2 of the relative quaternion, zero on a ghost slot: beyond SERIES_LIMIT_SQ the
    /// series of `psi` is out of its range.
    s2v: L,
}

/// The rotation vector psi of q_i q_j^* = (w, v): 2 asin(|v|)/|v| v, with the angle taken in
/// [-pi, pi] (q and -q are the same rotation). EXACT uses atan2 instead of the series.
#[inline(always)]
fn relative_rotation<const EXACT: bool, L: Lane>(
    qi: [L; 4],
    qj: [L; 4],
    mask: L,
) -> RelativeRotation<L> {
    let k = L::splat;
    let vi = [qi[1], qi[2], qi[3]];
    let vj = [qj[1], qj[2], qj[3]];
    let vx = cross(vi, vj);
    let w = qi[0].mul_add(qj[0], dot(vi, vj));
    let v = tri(|a| qj[0].mul_sub(vi[a], qi[0].mul_add(vj[a], vx[a])));
    let sign = w.sign_of();
    let w = sign * w;
    let s2v = dot(v, v);
    let factor = if EXACT {
        s2v.map2(w, |s2, w| {
            let s = s2.sqrt();
            if s > 0.0 {
                2.0 * s.atan2(w) / s
            } else {
                2.0
            }
        })
    } else {
        // 2 asin(s)/s = 2 (1 + s^2/6 + 3 s^4/40 + 5 s^6/112 + 35 s^8/1152 + ...)
        let p = s2v.mul_add(k(35.0 / 576.0), k(5.0 / 56.0));
        let p = s2v.mul_add(p, k(3.0 / 20.0));
        let p = s2v.mul_add(p, k(1.0 / 3.0));
        s2v.mul_add(p, k(2.0))
    };
    // A ghost's relative rotation is masked here, once for both springs.
    RelativeRotation {
        psi: scale(sign * factor * mask, v),
        s2v: mask * s2v,
    }
}

/// The bonded law given the relative rotation of the slot's ends (x.qi and x.qj unread). Apart
/// from `bonded_lanes`: folded back into it, the AVX2 law ran about 3 % slower (paired runs).
#[inline(always)]
fn bonded_given_rotation<const EXACT: bool, L: Lane>(
    c: &BondedConst,
    x: &BondedIn<L>,
    rot: RelativeRotation<L>,
) -> BondedOut<L> {
    let k = L::splat;
    let du = x.du;
    let r = [k(c.d[0]) + du[0], k(c.d[1]) + du[1], k(c.d[2]) + du[2]];
    let num = stretch_numerator(&[k(c.two_d[0]), k(c.two_d[1]), k(c.two_d[2])], du);
    // A ghost slot (mask 0) is taken at zero stretch (see `central_loop`).
    let xs = x.mask * num * k(c.inv_r02);
    // e/|r| and 1/|r|.
    let (e_over_rl, inv_rl) = if EXACT {
        let r2 = dot(r, r);
        let rl = r2.map2(k(0.0), |a, _| a.sqrt());
        // (|r|^2 - r0^2) / (|r| (|r| + r0)) = e/|r|.
        let q = (r2 + k(c.r0) * rl).map2(k(0.0), |a, _| 1.0 / a);
        (x.mask * num * q, rl.map2(k(0.0), |a, _| 1.0 / a))
    } else {
        let ce = xs * series(&INV_SQRT_SERIES, xs);
        (ce, (k(1.0) - ce) * k(c.inv_r0))
    };
    let n = scale(inv_rl, r);

    // Shear force carried with the bond (YADE's ScGeom::rotate, first order): turned by
    // n_old x n, then by the mean spin about the normal. With r_old = r - dstep,
    // n_old x n = (r x dstep) / (|r_old| |r|), taken as (r x dstep) / |r|^2, and the spin
    // about n rather than n_old: both differ from YADE's by the square of the step's turn,
    // the order the first-order rotation itself neglects, and need no second normal.
    let dstep = scale(x.step_scale, sub3(x.step_j, x.step_i));
    let axis = scale(inv_rl * inv_rl, cross(r, dstep));
    let s1 = minus_cross(x.shear, axis);
    let spin = k(0.5) * x.step_scale * dot(n, add3(x.spin_i, x.spin_j));
    let s2 = minus_cross(s1, scale(spin, n));
    // Shear increment without granular ratcheting:
    // alpha (du_j - du_i) + n x (R_i dtheta_i + R_j dtheta_j), alpha = (R_i + R_j)/|r|.
    let alpha = k(c.sum_r) * inv_rl;
    let turn = tri(|a| x.step_scale * k(c.ri).mul_add(x.spin_i[a], k(c.rj) * x.spin_j[a]));
    let arms = cross(n, turn);
    let inc = tri(|a| alpha.mul_add(dstep[a], arms[a]));
    let inc_n = dot(inc, n);
    let ks = k(c.ks) * x.mask;
    let tangential = tri(|a| inc_n.neg_mul_add(n[a], inc[a]));
    let shear = tri(|a| ks.mul_add(tangential[a], s2[a]));

    // e/|r| carries the mask already (zero stretch on a ghost).
    let fn_per_r = k(c.kn) * e_over_rl;
    let f = tri(|a| fn_per_r.mul_add(r[a], shear[a]));

    let psi = rot.psi;
    let twist = dot(psi, n);
    let twist_part = k(-c.kt_minus_kb) * twist;
    // -(kt (psi.n) n + kb (psi - (psi.n) n)).
    let spring = tri(|a| k(-c.kb).mul_add(psi[a], twist_part * n[a]));
    // The contact point divides the current bond in the ratio of the radii: the arms the shear
    // increment above uses (R_i / alpha = |r| R_i / (R_i + R_j)), so the law's small-strain
    // limit is `bond_law`'s symmetric stiffness, and the arms add up to |r| (no spurious
    // torque) also for balls with a gap. For equal balls this is YADE's radius1 -
    // penetrationDepth/2.
    let m = cross(r, shear);
    let ti = tri(|a| k(c.share_i).mul_add(m[a], spring[a]));
    let tj = tri(|a| k(c.share_j).mul_sub(m[a], spring[a]));

    // Energy (dead code unless a caller reads it): normal spring kn e^2 / 2; the shear spring
    // acts on the arms' relative displacement with stiffness alpha ks (see the increment
    // above), so it stores |F_s|^2 / (2 alpha ks); bending and twisting springs.
    let e = if EXACT {
        e_over_rl * inv_rl.map2(k(0.0), |a, _| 1.0 / a)
    } else {
        k(c.r0) * (xs * series(&SQRT_SERIES, xs))
    };
    let rl = k(c.r0) + e;
    let bend = sub3(psi, scale(twist, n));
    let pe = k(0.5)
        * (k(c.kn) * x.mask * e * e
            + dot(shear, shear) * k(c.inv_ks_sum_r) * rl
            + k(c.kb) * dot(bend, bend)
            + k(c.kt) * twist * twist);
    BondedOut {
        f,
        ti,
        tj,
        spring,
        shear,
        normal: n,
        pe,
        large: !EXACT
            && (rot.s2v.any_above(SERIES_LIMIT_SQ) || xs.abs().any_above(SERIES_STRETCH_LIMIT)),
    }
}

/// Particle arrays one bonded run reads, for its i ends or its j ends.
pub struct BondedSide<'a> {
    pub u: [&'a [f64]; 3],
    pub step: [&'a [f64]; 3],
    pub spin: [&'a [f64]; 3],
    pub q: [&'a [f64]; 4],
    /// See `BondedIn::step_scale`.
    pub step_scale: f64,
}

/// The shear force per slot of a bonded run: updated in place by the owner of the slots, read
/// only by a neighbour chunk that evaluates them again as its halo.
pub enum BondState<'a> {
    Update([&'a mut [f64]; 3]),
    Read([&'a [f64]; 3]),
}

/// Bonded law on a run of slots, from and into `state`. W = 8 runs whole groups of eight slots
/// in AVX-512 registers, W = 4 groups of eight in pairs of AVX2 registers, then of four (only
/// from code compiled with those features, on a CPU that has them), the rest one by one, with the
/// same bits.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn bonded_run<const W: usize>(
    c: &BondedConst,
    si: &BondedSide,
    sj: &BondedSide,
    mask: &[f64],
    state: BondState,
    out: [&mut [f64]; 9],
    pe: Option<&mut [f64]>,
) {
    let n = mask.len();
    let mut no_pe: &mut [f64] = &mut [];
    let (store, state_len, state_in, state_out) = match state {
        BondState::Update(s) => (
            true,
            s.iter().map(|x| x.len()).min().unwrap_or(0),
            s.each_ref().map(|x| x.as_ptr()),
            s.map(|x| x.as_mut_ptr()),
        ),
        BondState::Read(s) => (
            false,
            s.iter().map(|x| x.len()).min().unwrap_or(0),
            s.map(|x| x.as_ptr()),
            [std::ptr::null_mut(); 3],
        ),
    };
    let (want_pe, p) = match pe {
        Some(p) => (true, p),
        None => (false, std::mem::take(&mut no_pe)),
    };
    // The group loads and stores below go unchecked: every slice they touch holds n slots.
    let inputs = [si, sj]
        .iter()
        .flat_map(|s| s.u.iter().chain(&s.step).chain(&s.spin).chain(&s.q))
        .all(|x| x.len() >= n);
    assert!(inputs, "bonded run: an input slice is shorter than the run");
    assert!(state_len >= n, "bonded run: short bond state");
    assert!(out.iter().all(|x| x.len() >= n), "bonded run: short output");
    assert!(!want_pe || p.len() >= n, "bonded run: short energy slice");
    let mut run = Run {
        c,
        si,
        sj,
        mask,
        state_in,
        out,
        state_out,
        pe: p,
        store,
    };
    if want_pe {
        run.pass::<W, true>(n);
    } else {
        run.pass::<W, false>(n);
    }
}

/// The AVX2 groups of a run: pairs of registers, then one. Compiled for AVX2 itself: reached
/// straight from the chunk routine, the pair's intrinsics were left as calls.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx,fma")]
#[inline(never)]
unsafe fn groups_avx2<const PE: bool>(run: &mut Run, n: usize) -> usize {
    let k = run.groups::<PE, true, super::lane::F64x4x2>(0, n);
    run.groups::<PE, true, super::lane::F64x4>(k, n)
}

/// One bonded run's slices, each at least as long as the run (checked by `bonded_run`).
struct Run<'r, 'a> {
    c: &'r BondedConst,
    si: &'r BondedSide<'a>,
    sj: &'r BondedSide<'a>,
    mask: &'r [f64],
    /// The bond state, read and (when `store`) written at the same slots: pointers, as
    /// the two alias.
    state_in: [*const f64; 3],
    state_out: [*mut f64; 3],
    out: [&'r mut [f64]; 9],
    pe: &'r mut [f64],
    store: bool,
}

impl Run<'_, '_> {
    /// Every slot of the run, each by the series, or exactly where it is beyond their range.
    /// The choice is made slot by slot, so that a slot's result does not depend on the run it
    /// is part of (chunks evaluate halo slots in runs of their own), and before anything is
    /// stored, as the bond state is updated in place. PE stores each slot's energy.
    #[inline(always)]
    fn pass<const W: usize, const PE: bool>(&mut self, n: usize) {
        let mut k = 0;
        #[cfg(target_arch = "x86_64")]
        if W == 8 {
            k = self.groups::<PE, false, super::lane::F64x8>(0, n);
        } else if W == 4 {
            // SAFETY: W = 4 only from code compiled with AVX2 and FMA, on a CPU with them.
            k = unsafe { groups_avx2::<PE>(self, n) };
        }
        while k < n {
            self.slot::<PE>(k);
            k += 1;
        }
    }

    /// The whole groups of L::LANES slots from slot `from` on, each slot of a group that has one
    /// beyond the series alone; returns where the groups end.
    #[inline(always)]
    fn groups<const PE: bool, const OPAQUE: bool, L: Lane>(
        &mut self,
        from: usize,
        n: usize,
    ) -> usize {
        let mut k = from;
        while k + L::LANES <= n {
            // OPAQUE: an opaque index. With forty-odd streams, strength reduction turned
            // addresses into induction variables of their own and spilled them (AVX2 code,
            // where it was measured; the AVX-512 path keeps the index it was measured with).
            let at = if OPAQUE { std::hint::black_box(k) } else { k };
            // SAFETY: slots at..at + LANES lie in the run (loop condition).
            if !unsafe { self.group::<false, PE, L>(at) } {
                for s in at..at + L::LANES {
                    self.slot::<PE>(s);
                }
            }
            k += L::LANES;
        }
        k
    }

    /// Slot k < run length alone.
    #[inline(always)]
    fn slot<const PE: bool>(&mut self, k: usize) {
        // SAFETY: slot k lies in the run (caller); a group that returns false stored nothing.
        unsafe {
            if !self.group::<false, PE, f64>(k) {
                self.group::<true, PE, f64>(k);
            }
        }
    }

    /// Slots k.. (one per lane of L); false when one was beyond the series.
    ///
    /// # Safety
    /// k + L::LANES must not exceed the run's length.
    #[inline(always)]
    unsafe fn group<const EXACT: bool, const PE: bool, L: Lane>(&mut self, k: usize) -> bool {
        // SAFETY: k + LANES <= run (caller).
        let x = unsafe { self.inputs::<L>(k) };
        let r = bonded_lanes::<EXACT, L>(self.c, &x);
        if r.large && !EXACT {
            return false;
        }
        // SAFETY: as above; nothing was stored for these slots yet.
        unsafe { self.put::<PE, L>(k, &r) };
        true
    }

    /// What slots k.. read.
    ///
    /// # Safety
    /// k + L::LANES must not exceed the run's length.
    #[inline(always)]
    unsafe fn inputs<L: Lane>(&self, k: usize) -> BondedIn<L> {
        // SAFETY: every slice holds the run (checked in `bonded_run`), k + LANES <= run
        // (caller).
        let g = |s: &[f64]| unsafe { L::load(s.as_ptr().add(k)) };
        let g3 = |s: &[&[f64]; 3]| [g(s[0]), g(s[1]), g(s[2])];
        let g4 = |s: &[&[f64]; 4]| [g(s[0]), g(s[1]), g(s[2]), g(s[3])];
        let (si, sj) = (self.si, self.sj);
        let (ui, uj) = (g3(&si.u), g3(&sj.u));
        BondedIn {
            du: [uj[0] - ui[0], uj[1] - ui[1], uj[2] - ui[2]],
            step_i: g3(&si.step),
            step_j: g3(&sj.step),
            spin_i: g3(&si.spin),
            spin_j: g3(&sj.spin),
            step_scale: L::splat(si.step_scale),
            qi: g4(&si.q),
            qj: g4(&sj.q),
            mask: g(self.mask),
            // SAFETY: the state holds the run (checked in `bonded_run`).
            shear: {
                let [s0, s1, s2] = self.state_in;
                unsafe { [L::load(s0.add(k)), L::load(s1.add(k)), L::load(s2.add(k))] }
            },
        }
    }

    /// The results of slots k.. into the outputs and (when `store`) the bond state.
    ///
    /// # Safety
    /// k + L::LANES must not exceed the run's length.
    #[inline(always)]
    unsafe fn put<const PE: bool, L: Lane>(&mut self, k: usize, r: &BondedOut<L>) {
        let vals = [
            r.f[0], r.f[1], r.f[2], r.ti[0], r.ti[1], r.ti[2], r.tj[0], r.tj[1], r.tj[2],
        ];
        // SAFETY: every slice holds the run (checked in `bonded_run`), k + LANES <= run.
        let p = |v: L, o: &mut [f64]| unsafe { v.store(o.as_mut_ptr().add(k)) };
        for (o, v) in self.out.iter_mut().zip(vals) {
            p(v, o);
        }
        if self.store {
            for (o, v) in self.state_out.iter().zip(r.shear) {
                // SAFETY: as above; this slot's state was read before (in `inputs`).
                unsafe { v.store(o.add(k)) };
            }
        }
        if PE {
            p(r.pe, self.pe);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic numbers in [-1, 1).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    #[test]
    fn stretch_series_match_the_square_root_forms() {
        // Closed forms without cancellation: with s = sqrt(1 + x),
        // (1 - 1/s)/x = 1/(s (1 + s)) and (s - 1)/x = 1/(1 + s).
        let mut xs = vec![1e-14, -1e-14, 1e-9, -3e-7, 2e-5, -1e-3, 5e-3, -0.0199, 0.02];
        let mut g = Lcg(7);
        xs.extend((0..2000).map(|_| SERIES_STRETCH_LIMIT * g.next()));
        for x in xs {
            let s = (1.0 + x).sqrt();
            let a = series(&INV_SQRT_SERIES, x);
            let b = series(&SQRT_SERIES, x);
            let (a_ref, b_ref) = (1.0 / (s * (1.0 + s)), 1.0 / (1.0 + s));
            assert!(((a - a_ref) / a_ref).abs() < 1e-15, "x {x}: {a} vs {a_ref}");
            assert!(((b - b_ref) / b_ref).abs() < 1e-15, "x {x}: {b} vs {b_ref}");
        }
    }

    fn unit_quaternion_near_identity(g: &mut Lcg, spread: f64) -> [f64; 4] {
        let q = [1.0, spread * g.next(), spread * g.next(), spread * g.next()];
        let n = q.iter().map(|a| a * a).sum::<f64>().sqrt();
        q.map(|a| a / n)
    }

    /// A bond between two 0.25 mm balls 0.5 mm apart along x.
    fn test_bond() -> BondedConst {
        BondedConst::new(
            [0.5e-3, 0.0, 0.0],
            0.25e-3,
            0.25e-3,
            3.0e4,
            2.7e4,
            1.1e-3,
            2.2e-3,
        )
    }

    fn inputs(seed: u64) -> (BondedConst, Vec<BondedIn>) {
        let mut g = Lcg(seed);
        let c = test_bond();
        let small = |g: &mut Lcg, s: f64| [s * g.next(), s * g.next(), s * g.next()];
        let slots = (0..64)
            .map(|k| {
                let ghost = k % 8 == 5;
                let shear = small(&mut g, 1e-3);
                BondedIn {
                    du: small(&mut g, 2e-6),
                    step_i: small(&mut g, 1e-9),
                    step_j: small(&mut g, 1e-9),
                    spin_i: small(&mut g, 1e-6),
                    spin_j: small(&mut g, 1e-6),
                    step_scale: 1.0,
                    qi: unit_quaternion_near_identity(&mut g, 1e-3),
                    qj: unit_quaternion_near_identity(&mut g, 1e-3),
                    // Every eighth slot a ghost: no shear ever builds up on it.
                    shear: if ghost { [0.0; 3] } else { shear },
                    mask: if ghost { 0.0 } else { 1.0 },
                }
            })
            .collect();
        (c, slots)
    }

    fn outputs(o: &BondedOut) -> Vec<f64> {
        let mut v = Vec::new();
        for a in [o.f, o.ti, o.tj, o.spring, o.shear, o.normal] {
            v.extend(a);
        }
        v.push(o.pe);
        v
    }

    #[test]
    fn series_law_agrees_with_the_exact_law() {
        let (c, slots) = inputs(11);
        for (k, x) in slots.iter().enumerate() {
            let (s, e) = (bonded_slot::<false>(&c, x), bonded_slot::<true>(&c, x));
            assert!(!s.large);
            // A ghost's normal is a placeholder (its stretch is taken as zero); everything it
            // sends to the balls is zero in both.
            let (mut os, mut oe) = (outputs(&s), outputs(&e));
            if x.mask == 0.0 {
                os.drain(15..18);
                oe.drain(15..18);
                assert!(os.iter().chain(&oe).all(|v| *v == 0.0), "slot {k}");
            }
            // Each output against the largest of its kind (force, moment, ...).
            for (a, b) in os.chunks(3).zip(oe.chunks(3)) {
                let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for (p, q) in a.iter().zip(b) {
                    assert!((p - q).abs() <= 1e-13 * scale, "slot {k}: {p} vs {q}");
                }
            }
        }
    }

    /// The shear force of a bond turned rigidly by `angle` (rad) about `axis` (x or z) in
    /// `steps` equal steps, starting from `shear0`: balls at 0 and D, both spinning with the
    /// bond, so the shear increment vanishes and only the carrying rotations act.
    fn carried_shear(axis: usize, angle: f64, steps: usize, shear0: [f64; 3]) -> [f64; 3] {
        let c = test_bond();
        let turn = |t: f64, v: [f64; 3]| -> [f64; 3] {
            let (s, co) = t.sin_cos();
            if axis == 2 {
                [co * v[0] - s * v[1], s * v[0] + co * v[1], v[2]]
            } else {
                [v[0], co * v[1] - s * v[2], s * v[1] + co * v[2]]
            }
        };
        let d = angle / steps as f64;
        let mut shear = shear0;
        for k in 1..=steps {
            let (t0, t1) = ((k - 1) as f64 * d, k as f64 * d);
            let (p0, p1) = (turn(t0, c.d), turn(t1, c.d));
            let (h, mut spin, mut q) = ((0.5 * t1).sin_cos(), [0.0; 3], [0.0; 4]);
            spin[axis] = d;
            q[0] = h.1;
            q[1 + axis] = h.0;
            let x = BondedIn {
                du: sub3(p1, c.d),
                step_i: [0.0; 3],
                step_j: sub3(p1, p0),
                spin_i: spin,
                spin_j: spin,
                step_scale: 1.0,
                qi: q,
                qj: q,
                shear,
                mask: 1.0,
            };
            let o = bonded_slot::<false>(&c, &x);
            assert!(!o.large, "step {k}");
            shear = o.shear;
        }
        shear
    }

    #[test]
    fn the_shear_force_turns_with_a_rigidly_turning_bond() {
        let f = 1e-3;
        // Turning the bond (about z) and twisting it (about its own axis x), 0.3 rad in 300
        // steps: the first-order carrying rotations leave an error of about steps * step^2.
        for (axis, shear0) in [(2, [0.0, f, 0.0]), (2, [0.0, 0.0, f]), (0, [0.0, f, 0.0])] {
            let got = carried_shear(axis, 0.3, 300, shear0);
            let (s, co) = 0.3f64.sin_cos();
            let want = if axis == 2 {
                [
                    co * shear0[0] - s * shear0[1],
                    s * shear0[0] + co * shear0[1],
                    shear0[2],
                ]
            } else {
                [
                    shear0[0],
                    co * shear0[1] - s * shear0[2],
                    s * shear0[1] + co * shear0[2],
                ]
            };
            for a in 0..3 {
                assert!(
                    (got[a] - want[a]).abs() < 1e-3 * f,
                    "axis {axis}, shear {shear0:?}: {got:?} vs {want:?}"
                );
            }
        }
        // Without the carrying rotation the turned bond's shear force would keep its
        // direction and show a normal part of sin(0.3) |F|.
        let got = carried_shear(2, 0.3, 300, [0.0, f, 0.0]);
        let n = [0.3f64.cos(), 0.3f64.sin(), 0.0];
        assert!(dot(got, n).abs() < 1e-3 * f, "{got:?}");
    }

    #[test]
    fn large_rotations_and_stretches_are_flagged_for_the_exact_law() {
        let (c, slots) = inputs(13);
        let mut x = slots[0];
        x.du = [0.05 * c.r0, 0.0, 0.0];
        assert!(
            bonded_slot::<false>(&c, &x).large,
            "a 5 % stretch is beyond the series"
        );
        let mut x = slots[0];
        x.qi = [0.96f64.sqrt(), 0.2, 0.0, 0.0];
        assert!(
            bonded_slot::<false>(&c, &x).large,
            "a 23 degree turn is beyond it"
        );
        let mut ghost = x;
        ghost.mask = 0.0;
        assert!(!bonded_slot::<false>(&c, &ghost).large, "a ghost never is");
    }

    /// The law on x.len() == L::LANES slots at once, one output vector per slot.
    ///
    /// # Safety
    /// Only from code compiled with the features L needs, on a CPU that has them.
    #[inline(always)]
    unsafe fn lanes_at_once<L: Lane>(c: &BondedConst, x: &[BondedIn]) -> Vec<Vec<f64>> {
        assert_eq!(x.len(), L::LANES);
        let lanes = |f: &dyn Fn(&BondedIn) -> f64| {
            let v: Vec<f64> = x.iter().map(f).collect();
            // SAFETY: LANES readable f64 (asserted).
            unsafe { L::load(v.as_ptr()) }
        };
        let l3 = |f: &dyn Fn(&BondedIn) -> [f64; 3]| tri(|a| lanes(&|s: &BondedIn| f(s)[a]));
        let l4 = |f: &dyn Fn(&BondedIn) -> [f64; 4]| {
            [0, 1, 2, 3].map(|a| lanes(&|s: &BondedIn| f(s)[a]))
        };
        let w = BondedIn {
            du: l3(&|s| s.du),
            step_i: l3(&|s| s.step_i),
            step_j: l3(&|s| s.step_j),
            spin_i: l3(&|s| s.spin_i),
            spin_j: l3(&|s| s.spin_j),
            step_scale: lanes(&|s| s.step_scale),
            qi: l4(&|s| s.qi),
            qj: l4(&|s| s.qj),
            shear: l3(&|s| s.shear),
            mask: lanes(&|s| s.mask),
        };
        let o = bonded_lanes::<false, L>(c, &w);
        let mut per_lane = vec![Vec::new(); L::LANES];
        let mut push = |v: L| {
            let mut a = vec![0.0; L::LANES];
            // SAFETY: LANES writable f64.
            unsafe { v.store(a.as_mut_ptr()) };
            for (l, x) in a.iter().enumerate() {
                per_lane[l].push(*x);
            }
        };
        for a in [o.f, o.ti, o.tj, o.spring, o.shear, o.normal] {
            for v in a {
                push(v);
            }
        }
        push(o.pe);
        per_lane
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx,fma")]
    unsafe fn eight_at_once(c: &BondedConst, x: &[BondedIn]) -> Vec<Vec<f64>> {
        // SAFETY: compiled with AVX-512F; the caller checked the CPU.
        unsafe { lanes_at_once::<crate::solver::explicit::lane::F64x8>(c, x) }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx,fma")]
    unsafe fn four_at_once(c: &BondedConst, x: &[BondedIn]) -> Vec<Vec<f64>> {
        // SAFETY: compiled with AVX2 and FMA; the caller checked the CPU.
        unsafe { lanes_at_once::<crate::solver::explicit::lane::F64x4>(c, x) }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx,fma")]
    unsafe fn pair_at_once(c: &BondedConst, x: &[BondedIn]) -> Vec<Vec<f64>> {
        // SAFETY: compiled with AVX2 and FMA; the caller checked the CPU.
        unsafe { lanes_at_once::<crate::solver::explicit::lane::F64x4x2>(c, x) }
    }

    /// Every group of `lanes` test slots through `wide` against the scalar law, bit for bit.
    fn wide_law_matches_scalar(
        lanes: usize,
        wide: impl Fn(&BondedConst, &[BondedIn]) -> Vec<Vec<f64>>,
    ) {
        let (c, slots) = inputs(17);
        let bits = |v: &[f64]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
        let mut compared = 0;
        for group in slots.chunks_exact(lanes) {
            for (x, w) in group.iter().zip(wide(&c, group)) {
                let s = outputs(&bonded_slot::<false>(&c, x));
                assert_eq!(bits(&s), bits(&w));
                compared += 1;
            }
        }
        assert!(compared >= 2 * lanes, "too few slots compared: {compared}");
    }

    #[test]
    fn eight_lanes_give_the_scalar_law_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        {
            use crate::solver::explicit::shared::VectorUnit;
            if VectorUnit::detect() != VectorUnit::Avx512 {
                eprintln!("no AVX-512 on this CPU: the eight-lane law is never run here");
                return;
            }
            // SAFETY: the CPU has AVX-512F and FMA (checked above).
            wide_law_matches_scalar(8, |c, g| unsafe { eight_at_once(c, g) });
        }
    }

    #[test]
    fn four_lanes_and_pairs_of_four_give_the_scalar_law_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        {
            use crate::solver::explicit::shared::VectorUnit;
            if VectorUnit::detect() == VectorUnit::Baseline {
                eprintln!("no AVX2 and FMA on this CPU: the four-lane law is never run here");
                return;
            }
            // SAFETY: the CPU has AVX2 and FMA (AVX-512 machines have both).
            wide_law_matches_scalar(4, |c, g| unsafe { four_at_once(c, g) });
            // SAFETY: as above.
            wide_law_matches_scalar(8, |c, g| unsafe { pair_at_once(c, g) });
        }
    }
}
