//! The bonded law (YADE's CohFrict with phys values set directly): normal force on the current
//! bond, incremental shear carried with the bond, bending and twisting on the relative rotation;
//! see the parent module for the law in full and `bonded_lanes` for the liberty taken.

use super::super::lane::Lane;
use super::super::layout::Family;
use super::*;

/// Largest |v| of the relative-rotation quaternion for which the series of 2 asin(s)/s is used
/// (relative truncation error below 1e-17); beyond it the slot is recomputed with atan2.
const SERIES_LIMIT_SQ: f64 = 9e-4;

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
    let k = run.groups::<PE, true, super::super::lane::F64x4x2>(0, n);
    run.groups::<PE, true, super::super::lane::F64x4>(k, n)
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
            k = self.groups::<PE, false, super::super::lane::F64x8>(0, n);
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
