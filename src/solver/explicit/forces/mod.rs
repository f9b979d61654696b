//! The force pass: bond forces of every family and their sum on every particle, in one sweep.
//!
//! Particles are cut into chunks (one task each) and chunks into blocks of `BLOCK` ids. For each
//! block a chunk first evaluates the slots whose i end lies in the block, into a small ring buffer
//! per family, then sums on each ball of the block: its load, then, family by family, the force of
//! the slot where it is the i end and minus the force of the slot where it is the j end. A slot's
//! result is read back at most `shift` ids later, so the ring needs only shift + BLOCK entries and
//! stays in cache. A chunk also evaluates the slots just before its first ball that reach into it
//! (a halo, computed again by the neighbour chunk that owns them).
//!
//! The bonded law's shear force per slot is updated in place. The halo slots read it, so a
//! pass runs in two phases: every chunk's halo first, then every chunk's own blocks.
//!
//! Determinism: a slot's force depends only on its inputs, and each ball's sum runs in a fixed
//! order, so forces do not depend on the number of threads. Totals (power, residual, energy) are
//! summed per block in fixed lanes and then over blocks in order, never in scheduling order.

mod gather;

use super::integrate::{stores_step, update_range, Rule, SharedMotion};
use super::kernel::{
    bonded_run, central_run, BondState, BondedConst, BondedSide, CentralConst, Ends,
};
use super::layout::Layout;
use super::shared::{arr3, sum_lanes, SharedMut, VectorUnit, BLOCK};
use super::state::{State, Statics};
use gather::gather;
use rayon::prelude::*;

/// The totals a force pass adds beyond the residual: each is a pass over every ball, so only
/// the damping that reads them asks for them.
#[derive(Debug, Clone, Copy, Default)]
pub struct Wants {
    /// `fv` and `f2m` (FIRE).
    pub power: bool,
    /// `uf` and `mu2` (viscous damping's Rayleigh quotient).
    pub rayleigh: bool,
}

/// The update a force pass makes first (see `Forces::compute`): the step (s), its rule, and
/// whether to sum the kinetic energy of the new velocities.
#[derive(Debug, Clone, Copy)]
pub struct Advance {
    pub dt: f64,
    pub rule: Rule,
    pub kinetic: bool,
}

/// Totals of one force pass over the free DOFs (rotational parts included); those not in the
/// pass's `Wants` stay zero.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sums {
    /// sum F.v + T.w (W).
    pub fv: f64,
    /// sum F^2/m + T^2/I.
    pub f2m: f64,
    /// sum F^2 + (T/R)^2 (N^2), the residual's numerator.
    pub res2: f64,
    /// Potential energy of the bonds (J), on energy passes.
    pub pe: f64,
    /// sum u.F + theta.T (J), theta ~ 2 (q_x, q_y, q_z): with the work of the loads it gives
    /// u^T K u, the numerator of the Rayleigh quotient of the current displacement.
    pub uf: f64,
    /// sum m u^2 + I theta^2 (kg m^2).
    pub mu2: f64,
    /// sum m v'^2 + I w'^2 (J, twice the kinetic energy) after the pass's update, when it made
    /// one with `kinetic`.
    pub mv2: f64,
}

impl Sums {
    fn add(&mut self, o: &Sums) {
        self.fv += o.fv;
        self.f2m += o.f2m;
        self.res2 += o.res2;
        self.pe += o.pe;
        self.uf += o.uf;
        self.mu2 += o.mu2;
        self.mv2 += o.mv2;
    }
}

struct Chunk {
    start: usize,
    end: usize,
    ring: Vec<f64>,
    acc: Vec<f64>,
    scratch: Vec<f64>,
    /// Per owned block.
    sums: Vec<Sums>,
    /// Kinetic sum of the update, per owned block.
    kinetic: Vec<f64>,
    /// The update's step rotations of one block when they are not stored.
    spin_scratch: Vec<f64>,
}

pub struct Forces {
    pub layout: Layout,
    bonded: bool,
    central: Vec<CentralConst>,
    bonded_c: Vec<BondedConst>,
    ring_len: Vec<usize>,
    ring_off: Vec<usize>,
    comps: usize,
    /// Offset of each family's slots in the bond-state arrays.
    fam_off: Vec<usize>,
    chunks: Vec<Chunk>,
    /// Shear force on i (N, 3 components) per slot, after the last pass.
    state: [Vec<f64>; 3],
    n: usize,
    pub simd: &'static str,
}

/// Up to two runs of slots [k0, k1) contiguous in a ring of size r (a power of two):
/// (first slot, ring position, length).
#[inline(always)]
fn pieces(k0: usize, k1: usize, r: usize) -> [(usize, usize, usize); 2] {
    let pos = k0 & (r - 1);
    let len = k1 - k0;
    let first = len.min(r - pos);
    [(k0, pos, first), (k0 + first, 0, len - first)]
}

/// The component runs [pos, pos + len) of a family's ring, three (central) or nine (bonded),
/// written out: `std::array::from_fn` is not inlined into the vectorised chunk code.
#[inline(always)]
fn ring_runs(
    ring: &mut [f64],
    off: usize,
    r: usize,
    pos: usize,
    len: usize,
    comps: usize,
) -> impl Iterator<Item = &mut [f64]> {
    ring[off..off + comps * r]
        .chunks_mut(r)
        .map(move |s| &mut s[pos..pos + len])
}

#[inline(always)]
fn ring_parts9(ring: &mut [f64], off: usize, r: usize, pos: usize, len: usize) -> [&mut [f64]; 9] {
    let mut it = ring_runs(ring, off, r, pos, len, 9);
    let mut n = || it.next().expect("ring component");
    [n(), n(), n(), n(), n(), n(), n(), n(), n()]
}

#[inline(always)]
fn ring_parts3(ring: &mut [f64], off: usize, r: usize, pos: usize, len: usize) -> [&mut [f64]; 3] {
    let mut it = ring_runs(ring, off, r, pos, len, 3);
    let mut n = || it.next().expect("ring component");
    [n(), n(), n()]
}

impl Forces {
    pub fn new(layout: Layout, n: usize, bonded: bool, threads: usize) -> Forces {
        let comps = if bonded { 9 } else { 3 };
        let mut ring_len = Vec::new();
        let mut ring_off = Vec::new();
        let mut fam_off = Vec::new();
        let (mut roff, mut soff) = (0, 0);
        for f in &layout.families {
            let r = (f.shift + BLOCK)
                .next_power_of_two()
                .min(f.len.next_power_of_two());
            ring_len.push(r);
            ring_off.push(roff);
            roff += comps * r;
            fam_off.push(soff);
            soff += f.len;
        }
        // One chunk per thread: every chunk but the first evaluates again the slots of a halo
        // as long as the largest id shift (a whole layer of the lattice), which cost a quarter of
        // the pass with four chunks on one thread.
        let blocks = n.div_ceil(BLOCK).max(1);
        let want = threads.max(1).min(blocks);
        let per = blocks.div_ceil(want.max(1));
        let mut chunks = Vec::new();
        let mut b = 0;
        while b < blocks {
            let e = (b + per).min(blocks);
            chunks.push(Chunk {
                start: b * BLOCK,
                end: (e * BLOCK).min(n),
                ring: vec![0.0; roff],
                acc: vec![0.0; 6 * BLOCK],
                scratch: vec![0.0; BLOCK],
                sums: vec![Sums::default(); e - b],
                kinetic: vec![0.0; e - b],
                spin_scratch: vec![0.0; 3 * BLOCK],
            });
            b = e;
        }
        let state_len = if bonded { soff } else { 0 };
        let state: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; state_len]);
        Forces {
            central: layout.families.iter().map(CentralConst::of).collect(),
            bonded_c: layout.families.iter().map(BondedConst::of).collect(),
            layout,
            bonded,
            ring_len,
            ring_off,
            comps,
            fam_off,
            chunks,
            state,
            n,
            simd: VectorUnit::detect().name(),
        }
    }

    /// Shear force on i per slot after the last pass (N; bonded model).
    pub fn bond_state(&self) -> &[Vec<f64>; 3] {
        &self.state
    }

    pub fn family_offset(&self, f: usize) -> usize {
        self.fam_off[f]
    }

    /// Forces and moments on every particle at the current configuration, into `st.f`, `st.t`;
    /// advances the bond state by one step. `energy` adds the bonds' potential energy.
    ///
    /// With `advance`, the pass first makes the update (`integrate::update`, with the forces
    /// of the last pass) block by block, each block just before the law first reads it, so that
    /// the law finds the new positions in cache rather than reading them back from memory. The
    /// result is the same as an update followed by a pass without one; chunk edges are
    /// updated in a phase of their own first, as the neighbours' laws read across them.
    pub fn compute(
        &mut self,
        st: &mut State,
        sx: &Statics,
        energy: bool,
        wants: Wants,
        advance: Option<Advance>,
    ) -> Sums {
        let store_step = advance.is_some_and(|a| stores_step(a.rule, false));
        if let Some(a) = advance {
            st.step_scale = (!store_step).then_some(a.dt);
        }
        let step_scale = st.step_scale;
        let rotations = st.rotations;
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
        fn sh3(x: &mut [Vec<f64>; 3]) -> [SharedMut<'_>; 3] {
            let [a, b, c] = x;
            [SharedMut::new(a), SharedMut::new(b), SharedMut::new(c)]
        }
        let m = {
            let [q0, q1, q2, q3] = q;
            SharedMotion {
                u: sh3(u),
                v: sh3(v),
                step: sh3(step),
                q: [
                    SharedMut::new(q0),
                    SharedMut::new(q1),
                    SharedMut::new(q2),
                    SharedMut::new(q3),
                ],
                w: sh3(w),
                spin: sh3(spin),
                rotations,
            }
        };
        let (law_step, law_spin) = match step_scale {
            None => (m.step.clone(), m.spin.clone()),
            Some(_) => (m.v.clone(), m.w.clone()),
        };
        let [n0, n1, n2] = &mut self.state;
        let ctx = Ctx {
            layout: &self.layout,
            bonded: self.bonded,
            central: &self.central,
            bonded_c: &self.bonded_c,
            ring_len: &self.ring_len,
            ring_off: &self.ring_off,
            comps: self.comps,
            fam_off: &self.fam_off,
            n: self.n,
            law_step,
            law_spin,
            step_scale: step_scale.unwrap_or(1.0),
            state: [SharedMut::new(n0), SharedMut::new(n1), SharedMut::new(n2)],
            f: sh3(f),
            t: sh3(t),
            m,
            sx,
            energy,
            wants,
            advance,
            store_step,
            several: self.chunks.len() > 1,
        };
        let run: fn(&Ctx, &mut Chunk, Phase) = pick_chunk_fn();
        if ctx.several {
            if advance.is_some() {
                self.chunks
                    .par_iter_mut()
                    .for_each(|ch| run(&ctx, ch, Phase::Edges));
            }
            self.chunks
                .par_iter_mut()
                .for_each(|ch| run(&ctx, ch, Phase::Halo));
        }
        self.chunks
            .par_iter_mut()
            .for_each(|ch| run(&ctx, ch, Phase::Own));
        let mut total = Sums::default();
        for ch in &self.chunks {
            for s in &ch.sums {
                total.add(s);
            }
            if advance.is_some_and(|a| a.kinetic) {
                // Block by block in id order, as the other totals: a sum per chunk first would
                // make the bits depend on the number of threads (and FIRE's path with them).
                for k in &ch.kinetic {
                    total.mv2 += k;
                }
            }
        }
        total
    }
}

struct Ctx<'a> {
    layout: &'a Layout,
    bonded: bool,
    central: &'a [CentralConst],
    bonded_c: &'a [BondedConst],
    ring_len: &'a [usize],
    ring_off: &'a [usize],
    comps: usize,
    fam_off: &'a [usize],
    n: usize,
    /// The motion of the balls, and what the bonded law reads as the last step: `m.step` and
    /// `m.spin`, or `m.v` and `m.w` times `step_scale`.
    m: SharedMotion<'a>,
    law_step: [SharedMut<'a>; 3],
    law_spin: [SharedMut<'a>; 3],
    step_scale: f64,
    state: [SharedMut<'a>; 3],
    f: [SharedMut<'a>; 3],
    t: [SharedMut<'a>; 3],
    sx: &'a Statics,
    energy: bool,
    wants: Wants,
    advance: Option<Advance>,
    store_step: bool,
    /// More than one chunk: chunk edges are updated, and halos evaluated, in phases of their own.
    several: bool,
}

/// The part of a pass a chunk runs (see `Forces::compute`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// The update of the balls within reach of a neighbour chunk's law.
    Edges,
    /// The law on the slots before the chunk that reach into it.
    Halo,
    /// The update of the other balls, the law on the chunk's slots and the sums on its balls.
    Own,
}

impl Chunk {
    /// Balls [start, head) and [tail, end) are the edges: a neighbour's law reads them (the
    /// one before reads ahead up to the largest id shift plus a block, the halo of the one
    /// after reads back up to the largest shift). Block boundaries.
    fn edges(&self, max_shift: usize) -> (usize, usize) {
        let head = (self.start + (max_shift + 2 * BLOCK).div_ceil(BLOCK) * BLOCK).min(self.end);
        let tail = (self.end.saturating_sub(max_shift) / BLOCK * BLOCK).max(head);
        (head, tail)
    }
}

/// The update of the balls [p0, p1) (within one block) of the chunk.
#[inline(always)]
fn update_block(c: &Ctx, ch: &mut Chunk, p0: usize, p1: usize) {
    if let Some(a) = c.advance {
        // SAFETY: the balls belong to this chunk and are updated once per pass, before the law
        // or anything else reads them (phases and the order of the pass).
        let e = unsafe {
            update_range(
                &c.m,
                &c.f,
                &c.t,
                c.sx,
                (p0, p1),
                a.dt,
                a.rule,
                a.kinetic,
                c.store_step,
                &mut ch.spin_scratch[..3 * (p1 - p0)],
            )
        };
        ch.kinetic[(p0 - ch.start) / BLOCK] = e;
    }
}

/// The chunk routine compiled for the widest vector unit this CPU has. All variants give the same
/// bits: fused multiply-adds appear only where the kernels write `mul_add` (Rust never contracts
/// a*b+c on its own), and they are rounded once on every instruction set (the generic variant
/// calls the C library's fma, slowly).
fn pick_chunk_fn() -> fn(&Ctx, &mut Chunk, Phase) {
    match VectorUnit::detect() {
        #[cfg(target_arch = "x86_64")]
        VectorUnit::Avx512 => |c, ch, phase| {
            // SAFETY: the CPU has AVX-512F and FMA (detected).
            unsafe { chunk_avx512(c, ch, phase) }
        },
        #[cfg(target_arch = "x86_64")]
        VectorUnit::Avx2 => |c, ch, phase| {
            // SAFETY: the CPU has AVX2 and FMA (detected).
            unsafe { chunk_avx2(c, ch, phase) }
        },
        _ => chunk_generic,
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx,fma")]
unsafe fn chunk_avx512(c: &Ctx, ch: &mut Chunk, phase: Phase) {
    chunk_body::<8>(c, ch, phase)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx,fma")]
unsafe fn chunk_avx2(c: &Ctx, ch: &mut Chunk, phase: Phase) {
    chunk_body::<4>(c, ch, phase)
}

fn chunk_generic(c: &Ctx, ch: &mut Chunk, phase: Phase) {
    chunk_body::<1>(c, ch, phase)
}

/// One phase of the pass on one chunk. W: the slots per register of the bonded law (8 in code
/// compiled with AVX-512F, 4 with AVX2, 1 elsewhere).
#[inline(always)]
fn chunk_body<'a, const W: usize>(c: &Ctx<'a>, ch: &mut Chunk, phase: Phase) {
    let max_shift = c.layout.max_shift;
    let (head, tail) = if c.several {
        ch.edges(max_shift)
    } else {
        (ch.start, ch.end)
    };
    if phase == Phase::Edges {
        for p0 in (ch.start..head).chain(tail..ch.end).step_by(BLOCK) {
            update_block(c, ch, p0, (p0 + BLOCK).min(ch.end));
        }
        return;
    }
    let (mut b, stop) = if phase == Phase::Halo {
        (
            (ch.start.saturating_sub(max_shift) / BLOCK) * BLOCK,
            ch.start,
        )
    } else {
        (ch.start, ch.end)
    };
    // The next ball the update of this phase reaches (the edges are done).
    let mut updated = head;
    while b < stop {
        if phase == Phase::Own && c.advance.is_some() {
            // The law of this block reads balls up to b + BLOCK + max_shift.
            let need = (b + BLOCK + max_shift).min(tail);
            while updated < need {
                let e = (updated + BLOCK).min(tail);
                update_block(c, ch, updated, e);
                updated = e;
            }
        }
        let be = (b + BLOCK).min(c.n);
        let owned = b >= ch.start;
        let mut pe = 0.0;
        for (fi, fam) in c.layout.families.iter().enumerate() {
            let (lo, hi) = fam.i_end();
            let a = b.max(lo).max(ch.start.saturating_sub(fam.shift));
            let e = be.min(hi).min(ch.end);
            if a >= e {
                continue;
            }
            let r = c.ring_len[fi];
            for (k0, pos, len) in pieces(a - lo, e - lo, r) {
                if len == 0 {
                    continue;
                }
                let want_pe = c.energy && owned;
                let scratch = &mut ch.scratch[..len];
                let i0 = lo + k0;
                let j0 = i0 + fam.shift;
                let mask = &fam.mask[k0..k0 + len];
                if c.bonded {
                    // SAFETY (reads): these balls were updated before this block (or are not
                    // updated in this pass) and nothing writes them for the rest of it.
                    let rd = |x: &SharedMut<'a>, p0: usize| unsafe { x.read(p0, p0 + len) };
                    let side = |p0: usize| BondedSide {
                        u: arr3(|a| rd(&c.m.u[a], p0)),
                        step: arr3(|a| rd(&c.law_step[a], p0)),
                        spin: arr3(|a| rd(&c.law_spin[a], p0)),
                        q: [
                            rd(&c.m.q[0], p0),
                            rd(&c.m.q[1], p0),
                            rd(&c.m.q[2], p0),
                            rd(&c.m.q[3], p0),
                        ],
                        step_scale: c.step_scale,
                    };
                    let s0 = c.fam_off[fi] + k0;
                    let state = if owned {
                        // SAFETY: slot s belongs to the chunk owning particle lo + s, so
                        // owned slot ranges of different chunks are disjoint, and the halo
                        // phase that reads other chunks' slots is over.
                        BondState::Update(arr3(|k| unsafe { c.state[k].range(s0, s0 + len) }))
                    } else {
                        // SAFETY: the halo phase writes no bond state.
                        BondState::Read(arr3(|k| unsafe { c.state[k].read(s0, s0 + len) }))
                    };
                    let out = ring_parts9(&mut ch.ring, c.ring_off[fi], r, pos, len);
                    bonded_run::<W>(
                        &c.bonded_c[fi],
                        &side(i0),
                        &side(j0),
                        mask,
                        state,
                        out,
                        want_pe.then_some(&mut *scratch),
                    );
                } else {
                    // SAFETY: as for the bonded law's reads.
                    let rd = |x: &SharedMut<'a>, p0: usize| unsafe { x.read(p0, p0 + len) };
                    let ends = Ends {
                        i: arr3(|a| rd(&c.m.u[a], i0)),
                        j: arr3(|a| rd(&c.m.u[a], j0)),
                    };
                    let out = ring_parts3(&mut ch.ring, c.ring_off[fi], r, pos, len);
                    central_run(
                        &c.central[fi],
                        &ends,
                        mask,
                        out,
                        want_pe.then_some(&mut *scratch),
                    );
                }
                if want_pe {
                    pe += sum_lanes(&ch.scratch[..len]);
                }
            }
        }
        if owned {
            let sums = gather(c, ch, b, be.min(ch.end));
            ch.sums[(b - ch.start) / BLOCK] = Sums { pe, ..sums };
        }
        b += BLOCK;
    }
}
