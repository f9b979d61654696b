//! The central law (LIGGGHTS `bond_style harmonic` with K = k/2): F_i = k e n, n = r/|r|, with
//! the stretch from the series of the parent module and the exact path beyond it.

use super::super::layout::Family;
use super::{series, stretch_numerator, Ends, INV_SQRT_SERIES, SERIES_STRETCH_LIMIT};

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
