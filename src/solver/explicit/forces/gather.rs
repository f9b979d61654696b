//! The gather of a force pass: the forces and moments of a block's bond families, added from the
//! ring of slot results into the block's sums, up to four families per pass over the sums.

use super::super::layout::Family;
use super::super::shared::{dot_lanes, weighted_square_lanes, SharedMut, BLOCK};
use super::{pieces, Chunk, Ctx, Sums};

/// Net force and moment on particles [p0, p1) from the ring, with the totals of the block.
#[inline(always)]
pub(super) fn gather<'a>(c: &Ctx<'a>, ch: &mut Chunk, p0: usize, p1: usize) -> Sums {
    let m = p1 - p0;
    let rot = c.bonded;
    let (acc_f, acc_t) = ch.acc.split_at_mut(3 * BLOCK);
    let (mut af, mut at) = (three_of(acc_f, m), three_of(acc_t, m));
    // The sums start from the first family that covers the block (set, not added), else from
    // zero.
    let mut fresh = true;
    let zero = |af: &mut [&mut [f64]; 3], at: &mut [&mut [f64]; 3], fresh: &mut bool| {
        if *fresh {
            for a in 0..3 {
                af[a].fill(0.0);
                if rot {
                    at[a].fill(0.0);
                }
            }
            *fresh = false;
        }
    };
    // The families with an i end and a j end on every ball of the block (the common case) are
    // added first, up to MAX_BATCH in one pass over the sums, which reads and writes each sum
    // once for all of them.
    let covers = |fam: &Family| {
        let ((lo, hi), (jl, jh)) = (fam.i_end(), fam.j_end());
        lo <= p0 && p1 <= hi && jl <= p0 && p1 <= jh
    };
    let mut full = [0usize; MAX_BATCHED];
    let mut n_full = 0;
    for (fi, fam) in c.layout.families.iter().enumerate() {
        if n_full < MAX_BATCHED && covers(fam) {
            full[n_full] = fi;
            n_full += 1;
        }
    }
    let batched = &full[..n_full];
    for batch in batched.chunks(MAX_BATCH) {
        let (af, at) = (&mut af, &mut at);
        match batch.len() {
            4 => add_batch::<4>(c, &ch.ring, batch, p0, af, at, fresh),
            3 => add_batch::<3>(c, &ch.ring, batch, p0, af, at, fresh),
            2 => add_batch::<2>(c, &ch.ring, batch, p0, af, at, fresh),
            _ => add_batch::<1>(c, &ch.ring, batch, p0, af, at, fresh),
        }
        fresh = false;
    }
    for (fi, fam) in c.layout.families.iter().enumerate() {
        if batched.contains(&fi) {
            continue;
        }
        let r = c.ring_len[fi];
        let off = c.ring_off[fi];
        let ring = &ch.ring[off..off + c.comps * r];
        let (lo, hi) = fam.i_end();
        let (jl, jh) = fam.j_end();
        zero(&mut af, &mut at, &mut fresh);
        // i ends: + F, + T_i.
        let (a, e) = (p0.max(lo), p1.min(hi));
        if a < e {
            for (k0, pos, len) in pieces(a - lo, e - lo, r) {
                let d = lo + k0 - p0;
                for comp in 0..3 {
                    add_into(
                        &mut af[comp][d..d + len],
                        &ring[comp * r + pos..comp * r + pos + len],
                    );
                    if rot {
                        add_into(
                            &mut at[comp][d..d + len],
                            &ring[(3 + comp) * r + pos..(3 + comp) * r + pos + len],
                        );
                    }
                }
            }
        }
        // j ends: - F, + T_j.
        let (a, e) = (p0.max(jl), p1.min(jh));
        if a < e {
            for (k0, pos, len) in pieces(a - jl, e - jl, r) {
                let d = jl + k0 - p0;
                for comp in 0..3 {
                    sub_from(
                        &mut af[comp][d..d + len],
                        &ring[comp * r + pos..comp * r + pos + len],
                    );
                    if rot {
                        add_into(
                            &mut at[comp][d..d + len],
                            &ring[(6 + comp) * r + pos..(6 + comp) * r + pos + len],
                        );
                    }
                }
            }
        }
    }
    zero(&mut af, &mut at, &mut fresh);
    let sx = c.sx;
    // SAFETY: the block's balls were updated before its law; nothing writes them now.
    let rd = |x: &SharedMut<'a>| unsafe { x.read(p0, p1) };
    // Loads and fixed DOFs, on the few balls that have them.
    let first = sx.special.partition_point(|&p| p < p0);
    for &p in sx.special[first..].iter().take_while(|&&p| p < p1) {
        let d = p - p0;
        for a in 0..3 {
            af[a][d] = (af[a][d] + sx.load_factor * sx.load[a][p]) * sx.free_t[a][p];
            if rot {
                at[a][d] *= sx.free_r[a][p];
            }
        }
    }
    let w = c.wants;
    let mut s = Sums::default();
    for a in 0..3 {
        // SAFETY: particles [p0, p1) belong to this chunk alone.
        let f = unsafe { c.f[a].range(p0, p1) };
        f.copy_from_slice(&af[a][..]);
        s.res2 += dot_lanes(f, f);
        if w.power {
            s.fv += dot_lanes(f, rd(&c.m.v[a]));
            s.f2m += weighted_square_lanes(f, &sx.inv_mass[p0..p1]);
        }
        if w.rayleigh {
            s.uf += dot_lanes(f, rd(&c.m.u[a]));
            s.mu2 += weighted_square_lanes(rd(&c.m.u[a]), &sx.mass[p0..p1]);
        }
        if rot {
            // SAFETY: as above.
            let t = unsafe { c.t[a].range(p0, p1) };
            t.copy_from_slice(&at[a][..]);
            s.res2 += weighted_square_lanes(t, &sx.inv_radius2[p0..p1]);
            if w.power {
                s.fv += dot_lanes(t, rd(&c.m.w[a]));
                s.f2m += weighted_square_lanes(t, &sx.inv_inertia[p0..p1]);
            }
            if w.rayleigh {
                // Small rotations: theta = 2 (q_x, q_y, q_z).
                s.uf += 2.0 * dot_lanes(t, rd(&c.m.q[1 + a]));
                s.mu2 += 4.0 * weighted_square_lanes(rd(&c.m.q[1 + a]), &sx.inertia[p0..p1]);
            }
        }
    }
    s
}

/// Most families whose sums `gather` adds in batches (the rest go one by one).
const MAX_BATCHED: usize = 16;

/// The forces (and moments) of N families that have both ends on every ball of the block
/// [p0, p0 + m), added to the sums (set when `fresh`) in one pass per component, family by
/// family in the order given for every ball.
#[inline(always)]
fn add_batch<const N: usize>(
    c: &Ctx,
    ring: &[f64],
    fis: &[usize],
    p0: usize,
    af: &mut [&mut [f64]; 3],
    at: &mut [&mut [f64]; 3],
    fresh: bool,
) {
    let m = af[0].len();
    let mut base = [(0usize, 0usize, 0usize, 0usize); N];
    // Segment ends: the block, cut where a family's i or j positions wrap around its ring.
    let mut cuts = [m; 2 * MAX_BATCH + 2];
    cuts[0] = 0;
    for t in 0..N {
        let fam = &c.layout.families[fis[t]];
        let r = c.ring_len[fis[t]];
        let (pi, pj) = (
            (p0 - fam.i_end().0) & (r - 1),
            (p0 - fam.j_end().0) & (r - 1),
        );
        base[t] = (c.ring_off[fis[t]], r, pi, pj);
        cuts[1 + 2 * t] = (r - pi).min(m);
        cuts[2 + 2 * t] = (r - pj).min(m);
    }
    let cuts = &mut cuts[..2 * N + 2];
    cuts.sort_unstable();
    for w in cuts.windows(2) {
        let (s0, s1) = (w[0], w[1]);
        if s0 == s1 {
            continue;
        }
        let len = s1 - s0;
        // The ring entries of component `comp` for slots s0..s1: i ends, j ends.
        let part = |t: usize, comp: usize, j: bool| {
            let (off, r, pi, pj) = base[t];
            let q = ((if j { pj } else { pi }) + s0) & (r - 1);
            &ring[off + comp * r + q..off + comp * r + q + len]
        };
        for comp in 0..3 {
            let mut a: [&[f64]; N] = [&[]; N];
            let mut b: [&[f64]; N] = [&[]; N];
            for t in 0..N {
                a[t] = part(t, comp, false);
                b[t] = part(t, comp, true);
            }
            fold::<N, false>(&mut af[comp][s0..s1], a, b, fresh);
            if c.bonded {
                for t in 0..N {
                    a[t] = part(t, 3 + comp, false);
                    b[t] = part(t, 6 + comp, true);
                }
                fold::<N, true>(&mut at[comp][s0..s1], a, b, fresh);
            }
        }
    }
}

/// Families per `add_batch` pass (`gather` has a match arm for each batch size up to it).
const MAX_BATCH: usize = 4;
const _: () = assert!(MAX_BATCH == 4);

/// dst = (dst +) (a_0 -+ b_0) + (a_1 -+ b_1) + ... in that order (dst left out when `fresh`;
/// + between a and b when SUM).
#[inline(always)]
fn fold<const N: usize, const SUM: bool>(
    dst: &mut [f64],
    a: [&[f64]; N],
    b: [&[f64]; N],
    fresh: bool,
) {
    let n = dst.len();
    let mut aa: [&[f64]; N] = [&[]; N];
    let mut bb: [&[f64]; N] = [&[]; N];
    for t in 0..N {
        aa[t] = &a[t][..n];
        bb[t] = &b[t][..n];
    }
    let term = |t: usize, k: usize| {
        if SUM {
            aa[t][k] + bb[t][k]
        } else {
            aa[t][k] - bb[t][k]
        }
    };
    if fresh {
        for k in 0..n {
            let mut s = term(0, k);
            for t in 1..N {
                s += term(t, k);
            }
            dst[k] = s;
        }
    } else {
        for k in 0..n {
            let mut s = dst[k];
            for t in 0..N {
                s += term(t, k);
            }
            dst[k] = s;
        }
    }
}

#[inline(always)]
fn add_into(dst: &mut [f64], src: &[f64]) {
    let n = dst.len().min(src.len());
    let (dst, src) = (&mut dst[..n], &src[..n]);
    for k in 0..n {
        dst[k] += src[k];
    }
}

/// The first m entries of the three BLOCK-long parts of `acc`.
#[inline(always)]
fn three_of(acc: &mut [f64], m: usize) -> [&mut [f64]; 3] {
    let (a, rest) = acc.split_at_mut(BLOCK);
    let (b, rest) = rest.split_at_mut(BLOCK);
    [&mut a[..m], &mut b[..m], &mut rest[..m]]
}

#[inline(always)]
fn sub_from(dst: &mut [f64], src: &[f64]) {
    let n = dst.len().min(src.len());
    let (dst, src) = (&mut dst[..n], &src[..n]);
    for k in 0..n {
        dst[k] -= src[k];
    }
}
