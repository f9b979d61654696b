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

//!
//! One law per file: `central`, `bonded`; the series, the stretch and the small vector algebra
//! over the lane type they share are here.

mod bonded;
mod central;

pub use bonded::{
    bonded_run, bonded_slot, BondState, BondedConst, BondedIn, BondedOut, BondedSide,
};
pub use central::{central_run, CentralConst};

use super::lane::Lane;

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
#[cfg(test)]
mod tests {
    use super::bonded::bonded_lanes;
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
    #[cfg_attr(
        not(host_avx512),
        ignore = "no AVX-512 on this CPU: the eight-lane law is never run here"
    )]
    fn eight_lanes_give_the_scalar_law_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        {
            use crate::solver::explicit::shared::VectorUnit;
            assert_eq!(
                VectorUnit::detect(),
                VectorUnit::Avx512,
                "no AVX-512 on this CPU: the eight-lane law cannot be checked here"
            );
            // SAFETY: the CPU has AVX-512F and FMA (checked above).
            wide_law_matches_scalar(8, |c, g| unsafe { eight_at_once(c, g) });
        }
    }

    #[test]
    #[cfg_attr(
        not(host_avx2),
        ignore = "no AVX2 and FMA on this CPU: the four-lane law is never run here"
    )]
    fn four_lanes_and_pairs_of_four_give_the_scalar_law_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        {
            use crate::solver::explicit::shared::VectorUnit;
            assert_ne!(
                VectorUnit::detect(),
                VectorUnit::Baseline,
                "no AVX2 and FMA on this CPU: the four-lane law cannot be checked here"
            );
            // SAFETY: the CPU has AVX2 and FMA (AVX-512 machines have both).
            wide_law_matches_scalar(4, |c, g| unsafe { four_at_once(c, g) });
            // SAFETY: as above.
            wide_law_matches_scalar(8, |c, g| unsafe { pair_at_once(c, g) });
        }
    }
}
