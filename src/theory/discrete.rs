//! Discrete beam theory of the lattice's midspan section (docs/BEAM_THEORY.md): the bending
//! stiffness EI_d and shear stiffness GA_d of the bonds that cross the section, the midspan
//! deflection with the loaded column(s) where the model puts them, and sigma11 per layer as
//! `measure::sigma11_layers` defines it.
//!
//! Central lattice: EI_d is the exact pure-bending state of one periodic column of the lattice
//! (curvature imposed, every ball's lateral displacement free), so the Poisson contraction of each
//! layer, the missing diagonals of the surface layers and the x-z diagonals at the mid-heights are
//! all counted bond by bond; GA_d is the energy of the x-z diagonals under the shear flow that
//! equilibrium (Jourawski) puts on each interface. Parallel bond: the layers' normal springs
//! and the bonds' bending springs (no lateral coupling: Poisson ratio 0), and the homogenised
//! Timoshenko shear term, which the layer-by-layer count does not improve (docs/BEAM_THEORY.md).
//!
//! The theory is for the regular lattice the scene describes; it reads the bonds' stiffness,
//! direction and layer from the Model (ball positions come from the lattice indices).

use crate::model::{BondModel, Model};
use crate::theory::{bond_bending_rigidity_nm2, eq8_sigma11_pa, timoshenko_shear_m};
use serde::{Deserialize, Serialize};

/// Span/depth below which beam theory is not expected to hold: the load's local stress field
/// and the shear term are then more than about 1 % of the answer.
pub const MIN_SPAN_OVER_DEPTH: f64 = 10.0;

/// Largest [`plate_indicator`] at which the beam is a beam and not a plate strip.
pub const MAX_PLATE_INDICATOR: f64 = 4e-3;

/// The local stress of a concentrated load on the bottom fibre under it, in units of P / (b h):
/// the two-dimensional elasticity solution of a simply supported beam (Timoshenko & Goodier,
/// Theory of Elasticity, after Karman and Seewald): sigma_x = M (h/2) / I - 0.133 P / (b h).
pub const LOCAL_BOTTOM_STRESS: f64 = 0.133;

/// The discrete beam of one model. All zero (`Default`) only where a report was written before
/// this theory existed.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct DiscreteBeam {
    /// Bending stiffness of the section, EI_d (N m^2).
    pub bending_stiffness_nm2: f64,
    /// EI of the same section with the layers held from contracting across the width (the plate
    /// strip's limit) (N m^2).
    pub plate_bending_stiffness_nm2: f64,
    /// Shear stiffness of the section, GA_d, the shear-flow shape included (N).
    pub shear_stiffness_n: f64,
    /// Bending moment at the measuring section, P (l - d) / 4 (N m).
    pub moment_nm: f64,
    pub bending_deflection_m: f64,
    pub shear_deflection_m: f64,
    /// Midspan deflection: bending + shear (m).
    pub deflection_m: f64,
    /// Beam theory's bottom-layer sigma11 (Pa).
    pub sigma11_bending_bottom_pa: f64,
    /// The load's local stress on the bottom layer, -0.133 P / (b h) for three or more layers (Pa).
    pub sigma11_local_bottom_pa: f64,
    /// Bottom layer, bending + local (Pa).
    pub sigma11_bottom_pa: f64,
    /// Top layer, beam theory alone (Pa): the local compression under the load is not in it.
    pub sigma11_top_pa: f64,
    /// sigma11_bottom / Eq. 8 from the section solve.
    pub eq8_factor: f64,
    /// The same from the closed form [`eq8_factor_closed_form`].
    pub eq8_factor_closed_form: f64,
    /// l / h.
    pub span_over_depth: f64,
    /// (b / l)^2 (EI_plate / EI_d - 1), see [`plate_indicator`].
    pub plate_indicator: f64,
    /// span/depth >= 10, plate indicator <= 4e-3 and two or more layers.
    pub in_range: bool,
    /// Number of layers (nz).
    #[serde(default)]
    pub layers: usize,
}

/// What one unit of curvature does to the section: EI, the x-force of each layer (the measure's
/// shares), and each interface's shear stiffness.
#[derive(Debug, Clone)]
pub struct Section {
    /// Bending stiffness (N m^2).
    pub ei_nm2: f64,
    /// With the layers' contraction across the width held at zero (N m^2).
    pub ei_plate_nm2: f64,
    /// x-force of each layer per unit curvature, bottom first (N m): the bond forces crossing
    /// the plane, a bond between two layers half to each.
    pub layer_force_n_m: Vec<f64>,
    /// Per interface between layers k and k+1, the z-force of its crossing bonds per unit shear
    /// strain (N); empty for the parallel bond (its shear is homogenised).
    pub interface_shear_n: Vec<f64>,
}

impl DiscreteBeam {
    pub fn of(model: &Model) -> DiscreteBeam {
        let b = model.beam;
        let d = b.spacing_m;
        let (l, p) = (b.span_m, model.total_load_n);
        let sec = section(model);
        let ei = sec.ei_nm2;
        let shear_compliance = match model.bond_model {
            BondModel::Central => jourawski_shear_compliance(&sec, d),
            BondModel::ParallelBond => {
                let g = model.homogenised.g_pa;
                if g > 0.0 {
                    // P l / (4 kappa G A) with P l / 4 = 1: kappa G A's compliance.
                    timoshenko_shear_m(4.0, 1.0, g, b.width_m * b.height_m)
                } else {
                    f64::INFINITY
                }
            }
        };
        let span_over_depth = l / b.height_m;
        if !(ei > 0.0 && shear_compliance.is_finite()) {
            // A mechanism (one central layer, no diagonals): no beam to speak of.
            return DiscreteBeam {
                span_over_depth,
                layers: model.lattice.nz,
                ..Default::default()
            };
        }
        let even = model.lattice.nx.is_multiple_of(2);
        let bending = bending_deflection_m(p, l, d, ei, even);
        let shear = shear_deflection_m(p, l, d, shear_compliance, even);
        let moment = section_moment_nm(p, l, d);
        let area = model.lattice.ny as f64 * d * d;
        let nz = model.lattice.nz;
        let layer = |k: usize| moment / ei * sec.layer_force_n_m[k] / area;
        let local = local_bottom_stress_pa(p, b.width_m, b.height_m, nz);
        let eq8 = eq8_sigma11_pa(p, l, b.width_m, b.height_m);
        let bottom = layer(0) + local;
        let pi = plate_indicator(b.width_m, l, sec.ei_plate_nm2, ei);
        DiscreteBeam {
            bending_stiffness_nm2: ei,
            plate_bending_stiffness_nm2: sec.ei_plate_nm2,
            shear_stiffness_n: 1.0 / shear_compliance,
            moment_nm: moment,
            bending_deflection_m: bending,
            shear_deflection_m: shear,
            deflection_m: bending + shear,
            sigma11_bending_bottom_pa: layer(0),
            sigma11_local_bottom_pa: local,
            sigma11_bottom_pa: bottom,
            sigma11_top_pa: layer(nz - 1),
            eq8_factor: bottom / eq8,
            eq8_factor_closed_form: eq8_factor_closed_form(model),
            span_over_depth,
            plate_indicator: pi,
            in_range: span_over_depth >= MIN_SPAN_OVER_DEPTH
                && pi <= MAX_PLATE_INDICATOR
                && nz >= 2,
            layers: nz,
        }
    }

    /// Why the beam is outside the theory's range, or None inside it.
    pub fn range_note(&self) -> Option<String> {
        if self.in_range {
            return None;
        }
        let mut why = Vec::new();
        if self.span_over_depth < MIN_SPAN_OVER_DEPTH {
            why.push(format!(
                "span/depth {:.2} < {MIN_SPAN_OVER_DEPTH}: the load's local stress and the shear \
                 term are more than ~1 % there",
                self.span_over_depth
            ));
        }
        if self.plate_indicator > MAX_PLATE_INDICATOR {
            why.push(format!(
                "(b/l)^2 (EI_plate/EI_d - 1) = {:.2e} > {MAX_PLATE_INDICATOR:e}: a plate strip, \
                 its anticlastic bending is restrained near the load",
                self.plate_indicator
            ));
        }
        if self.layers == 1 {
            why.push("one layer of balls: no section to bend, only the bonds' own springs".into());
        } else if why.is_empty() {
            why.push("the section has no bending or no shear stiffness (a mechanism)".into());
        }
        Some(format!(
            "beam theory not expected to hold: {}",
            why.join("; ")
        ))
    }
}

/// Bending moment at the measuring section (N m): the section sits half a pitch from the loaded
/// column (odd nx, the mean of the planes beside it) or between the two loaded columns (even nx),
/// both at x = (l - d)/2 from a support: M = (P/2)(l - d)/2.
pub fn section_moment_nm(load_n: f64, span_m: f64, spacing_m: f64) -> f64 {
    load_n * (span_m - spacing_m) / 4.0
}

/// Bending deflection at the loaded column(s) (m). Odd nx: P l^3 / (48 EI). Even nx: two loads
/// P/2 at a = (l - d)/2 from each support, read under them: (P/2) a^2 (3 l - 4 a) / (6 EI)
/// = P a^2 (l + 2 d) / (12 EI).
pub fn bending_deflection_m(load_n: f64, span_m: f64, spacing_m: f64, ei: f64, even: bool) -> f64 {
    if even {
        let a = (span_m - spacing_m) / 2.0;
        load_n * a * a * (span_m + 2.0 * spacing_m) / (12.0 * ei)
    } else {
        load_n * span_m.powi(3) / (48.0 * ei)
    }
}

/// Shear deflection at the loaded column(s) (m): the shear force P/2 over the distance from the
/// support to the load, (l - d)/2 for even nx, l/2 for odd, times the section's shear compliance
/// 1/GA_d.
pub fn shear_deflection_m(
    load_n: f64,
    span_m: f64,
    spacing_m: f64,
    compliance_per_n: f64,
    even: bool,
) -> f64 {
    let arm = if even { span_m - spacing_m } else { span_m };
    load_n * arm / 4.0 * compliance_per_n
}

/// The load's local stress on the bottom layer (Pa): -0.133 P / (b h) ([`LOCAL_BOTTOM_STRESS`]).
/// Zero for one or two layers: the two layers' forces are then fixed by the moment and zero net
/// force alone, so no self-equilibrated local stress can sit on them.
pub fn local_bottom_stress_pa(load_n: f64, width_m: f64, height_m: f64, layers: usize) -> f64 {
    if layers < 3 {
        0.0
    } else {
        -LOCAL_BOTTOM_STRESS * load_n / (width_m * height_m)
    }
}

/// How far the beam is from a plate strip: (b / l)^2 (EI_plate / EI_d - 1). EI_plate - EI_d is
/// what the layers' contraction across the width saves; a wide beam cannot use all of it near
/// the load, where its anticlastic curvature would have to kink, and is stiffer than EI_d by
/// about this fraction (docs/BEAM_THEORY.md).
pub fn plate_indicator(width_m: f64, span_m: f64, ei_plate: f64, ei: f64) -> f64 {
    (width_m / span_m).powi(2) * (ei_plate / ei - 1.0)
}

/// Shear compliance 1/GA_d of the central lattice (1/N): the shear force V splits over the
/// interfaces as equilibrium of the layers above each one demands (Jourawski),
/// V_k / V = d sum_{layers above} F_l / EI, and each interface's x-z diagonals store
/// V_k^2 / (2 K_k) per length: 1/GA_d = sum_k (V_k / V)^2 / K_k.
pub fn jourawski_shear_compliance(sec: &Section, spacing_m: f64) -> f64 {
    let n = sec.layer_force_n_m.len();
    (0..sec.interface_shear_n.len())
        .map(|k| {
            let above: f64 = sec.layer_force_n_m[k + 1..n].iter().sum();
            let s = spacing_m * above / sec.ei_nm2;
            let kk = sec.interface_shear_n[k];
            if kk > 0.0 {
                s * s / kk
            } else {
                f64::INFINITY
            }
        })
        .sum()
}

/// The section of either model.
pub fn section(model: &Model) -> Section {
    match model.bond_model {
        BondModel::Central => central_section(model),
        BondModel::ParallelBond => parallel_section(model),
    }
}

/// Parallel bond: every axis bond across the section stretches by kappa z d and carries KN kappa
/// z d (no lateral coupling in a lattice without diagonals); its bending spring adds KB d to EI.
pub fn parallel_section(model: &Model) -> Section {
    let nz = model.lattice.nz;
    let mut force = vec![0.0; nz];
    let mut ei = bond_bending_rigidity_nm2(model);
    for s in &model.groups.section {
        let bond = &model.bonds[s.bond];
        let (gi, gj) = (model.particles[bond.i].grid, model.particles[bond.j].grid);
        if gi[1] != gj[1] || gi[2] != gj[2] {
            continue; // only bonds along x (a parallel-bond lattice has no others)
        }
        let z = layer_height(model, gi[2]);
        let k = bond.stiffness.kn_n_per_m * bond.rest_length_m;
        for (layer, w) in s.shares {
            force[layer] -= w * k * z;
        }
        let w: f64 = s.shares.iter().map(|(_, w)| w).sum();
        ei += w * k * z * z;
    }
    Section {
        ei_nm2: ei,
        ei_plate_nm2: ei,
        layer_force_n_m: force,
        interface_shear_n: Vec::new(),
    }
}

/// Height of layer iz above the beam's mid-plane (m).
fn layer_height(model: &Model, iz: usize) -> f64 {
    (iz as f64 - (model.lattice.nz as f64 - 1.0) / 2.0) * model.lattice.spacing_m
}

/// One bond of the periodic column: its stiffness, unit vector, the section positions of its
/// two ends, the imposed elongation per unit curvature, and its ends' layers if it crosses the
/// plane.
struct CellBond {
    k: f64,
    n: [f64; 3],
    ends: [usize; 2],
    e0: f64,
    crossing: Option<[usize; 2]>,
    len: f64,
}

/// Central lattice: the exact pure-bending state of one column of the lattice. Curvature kappa
/// is imposed on the column left of the midspan plane and the next one, u_x = -kappa x z and
/// u_z = kappa x^2 / 2; every ball's y and z displacement is free and the same in both columns
/// (the beam is uniform along x). Minimising the energy sum k e^2 / 2 of the column's own bonds
/// and of those crossing to the next column gives EI = sum k e^2 / d per unit kappa^2, and each
/// crossing bond's x-force. A layer with its diagonals on one side only, a surface row, a
/// diagonal crossing at a mid-height: each bond counts where and as it is.
pub fn central_section(model: &Model) -> Section {
    let (nx, ny, nz) = (model.lattice.nx, model.lattice.ny, model.lattice.nz);
    let d = model.lattice.spacing_m;
    let c = nx / 2 - 1;
    let pos = |iy: usize, iz: usize| iy * nz + iz;
    let mut bonds = Vec::new();
    for b in &model.bonds {
        let (gi, gj) = (model.particles[b.i].grid, model.particles[b.j].grid);
        let (ga, gb) = if gi[0] == c && (gj[0] == c || gj[0] == c + 1) {
            (gi, gj)
        } else if gj[0] == c && gi[0] == c + 1 {
            (gj, gi)
        } else {
            continue;
        };
        let off = [
            gb[0] as f64 - ga[0] as f64,
            gb[1] as f64 - ga[1] as f64,
            gb[2] as f64 - ga[2] as f64,
        ];
        let len = (off[0] * off[0] + off[1] * off[1] + off[2] * off[2]).sqrt();
        let n = [off[0] / len, off[1] / len, off[2] / len];
        // Imposed field per unit curvature, x from column c's balls.
        let imposed = |g: [usize; 3]| {
            let x = (g[0] - c) as f64 * d;
            let z = layer_height(model, g[2]);
            [-x * z, 0.0, 0.5 * x * x]
        };
        let (ua, ub) = (imposed(ga), imposed(gb));
        let e0 = (0..3).map(|q| n[q] * (ub[q] - ua[q])).sum();
        bonds.push(CellBond {
            k: b.stiffness.kn_n_per_m,
            n,
            ends: [pos(ga[1], ga[2]), pos(gb[1], gb[2])],
            e0,
            crossing: (gb[0] != ga[0]).then_some([ga[2], gb[2]]),
            len: len * d,
        });
    }
    let cells = ny * nz;
    let free = solve_cell(&bonds, cells, ny, nz, true);
    let held = solve_cell(&bonds, cells, ny, nz, false);
    let energy = |u: &[f64]| -> f64 { bonds.iter().map(|b| b.k * elongation(b, u).powi(2)).sum() };
    let ei = energy(&free) / d;
    let ei_plate = energy(&held) / d;
    let mut force = vec![0.0; nz];
    let mut shear = vec![0.0; nz.saturating_sub(1)];
    for b in &bonds {
        let Some([za, zb]) = b.crossing else { continue };
        let fx = b.k * elongation(b, &free) * b.n[0];
        if za == zb {
            force[za] += fx;
        } else {
            force[za] += 0.5 * fx;
            force[zb] += 0.5 * fx;
            // z-force per unit shear strain: e = n_z gamma (n_x L), along n, its z part.
            shear[za.min(zb)] += b.k * b.n[2] * b.n[2] * b.n[0] * b.len;
        }
    }
    Section {
        ei_nm2: ei,
        ei_plate_nm2: ei_plate,
        layer_force_n_m: force,
        interface_shear_n: shear,
    }
}

/// Elongation of a cell bond under the imposed curvature and the lateral field u (per section
/// position: y then z).
fn elongation(b: &CellBond, u: &[f64]) -> f64 {
    let [a, c] = b.ends;
    b.e0 + b.n[1] * (u[2 * c] - u[2 * a]) + b.n[2] * (u[2 * c + 1] - u[2 * a + 1])
}

/// Minimises sum k e^2 over the lateral field (y and z per section position; y held at zero when
/// `y_free` is false), by a banded Cholesky factorisation of the normal equations. The section's
/// rigid motions (and any position no bond holds) get a stiffness 1e-12 of the largest diagonal,
/// which leaves every elongation as it is.
fn solve_cell(bonds: &[CellBond], cells: usize, ny: usize, nz: usize, y_free: bool) -> Vec<f64> {
    // Order the positions with the shorter side fastest: half-bandwidth 2 (short + 1) + 1.
    let order = |p: usize| -> usize {
        let (iy, iz) = (p / nz, p % nz);
        if nz <= ny {
            iy * nz + iz
        } else {
            iz * ny + iy
        }
    };
    let short = ny.min(nz);
    let w = 2 * (short + 1) + 1;
    let n = 2 * cells;
    let mut band = vec![0.0; n * (w + 1)];
    let mut rhs = vec![0.0; n];
    for b in bonds {
        let [a, c] = b.ends;
        let mut terms: Vec<(usize, f64)> = Vec::with_capacity(4);
        if y_free && b.n[1] != 0.0 {
            terms.push((2 * order(c), b.n[1]));
            terms.push((2 * order(a), -b.n[1]));
        }
        if b.n[2] != 0.0 {
            terms.push((2 * order(c) + 1, b.n[2]));
            terms.push((2 * order(a) + 1, -b.n[2]));
        }
        for &(i, ci) in &terms {
            rhs[i] -= b.k * b.e0 * ci;
            for &(j, cj) in &terms {
                if j >= i {
                    band[i * (w + 1) + (j - i)] += b.k * ci * cj;
                }
            }
        }
    }
    let max_diag = (0..n).map(|i| band[i * (w + 1)]).fold(0.0, f64::max);
    for i in 0..n {
        band[i * (w + 1)] += 1e-12 * max_diag.max(f64::MIN_POSITIVE);
    }
    band_cholesky_solve(&mut band, &mut rhs, n, w);
    // Back to section-position order.
    let mut u = vec![0.0; n];
    for p in 0..cells {
        u[2 * p] = rhs[2 * order(p)];
        u[2 * p + 1] = rhs[2 * order(p) + 1];
    }
    u
}

/// Solves A x = r in place for a symmetric positive definite band matrix stored by rows as
/// a[i (w+1) + (j - i)], j = i..=i+w (upper half): A = U^T U, then the two triangular solves.
fn band_cholesky_solve(a: &mut [f64], r: &mut [f64], n: usize, w: usize) {
    let at = |i: usize, j: usize| i * (w + 1) + (j - i);
    for i in 0..n {
        let mut s = a[at(i, i)];
        for k in i.saturating_sub(w)..i {
            s -= a[at(k, i)] * a[at(k, i)];
        }
        let piv = s.max(f64::MIN_POSITIVE).sqrt();
        a[at(i, i)] = piv;
        for j in i + 1..(i + w + 1).min(n) {
            let mut s = a[at(i, j)];
            for k in j.saturating_sub(w)..i {
                s -= a[at(k, i)] * a[at(k, j)];
            }
            a[at(i, j)] = s / piv;
        }
    }
    for i in 0..n {
        let mut s = r[i];
        for k in i.saturating_sub(w)..i {
            s -= a[at(k, i)] * r[k];
        }
        r[i] = s / a[at(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = r[i];
        for j in i + 1..(i + w + 1).min(n) {
            s -= a[at(i, j)] * r[j];
        }
        r[i] = s / a[at(i, i)];
    }
}

/// Eq. 8 x its discrete factor in closed form: the bottom layer's sigma11 over Eq. 8,
///
/// C = (1 - 1/(nx - 1)) nz^2 F_0 / (6 EI / d)  -  0.0887 nz / (nx - 1)   (the last for nz >= 3),
///
/// with F_0 the bottom layer's force and EI the section's stiffness per unit curvature.
/// Parallel bond: F_0 = KN d^2 ny (nz - 1)/2, EI = KN d^3 ny nz (nz^2 - 1)/12 + ny nz KB d, so
/// C = (1 - 1/(nx-1)) nz/(nz+1) s - 0.0887 nz/(nx-1), s the bond-force share of the moment
/// (the paper's 13/14 with the two corrections). Central lattice (k1 axis, k2 = r k1 diagonal):
/// each layer's ny - 1 gaps of in-layer diagonals relax across the width by a, each interface's
/// x-z diagonals by b (the uniform-contraction solution of the section,
/// [`central_relaxation`]); a layer carries A_l = ny k1 + (ny - 1) k2 (1 - a), an interface
/// A_m = ny k2 (1 - b), EI/d^3 = A_l S_z + A_m S_m with S_z = nz (nz^2 - 1)/12 over the layers and
/// S_m = (nz - 1) nz (nz - 2)/12 over the mid-heights, and
/// F_0/d^2 = A_l (nz - 1)/2 + A_m (nz - 2)/4 (half the lowest interface). Exact for up to three layers (the bottom layer's
/// force is then fixed by the moment alone); above that it comes out high, within 1.5 % of the
/// section solve where ny >= nz and up to 6 % for narrow deep sections (docs/BEAM_THEORY.md).
pub fn eq8_factor_closed_form(model: &Model) -> f64 {
    let (nx, ny, nz) = (
        model.lattice.nx as f64,
        model.lattice.ny as f64,
        model.lattice.nz as f64,
    );
    let lever = 1.0 - 1.0 / (nx - 1.0);
    let local = if nz >= 3.0 {
        -LOCAL_BOTTOM_STRESS * 2.0 / 3.0 * nz / (nx - 1.0)
    } else {
        0.0
    };
    let sz = nz * (nz * nz - 1.0) / 12.0;
    let sm = (nz - 1.0) * nz * (nz - 2.0) / 12.0;
    let (f0, ei) = match model.bond_model {
        BondModel::ParallelBond => {
            let sec = parallel_section(model);
            let ei_f = sec.ei_nm2 - bond_bending_rigidity_nm2(model);
            let share = ei_f / sec.ei_nm2;
            return lever * nz / (nz + 1.0) * share + local;
        }
        BondModel::Central => {
            let (k1, k2) = axis_and_diagonal_stiffness(model);
            let (a, b) = central_relaxation(ny, sz, sm, k1, k2);
            let al = ny * k1 + (ny - 1.0) * k2 * (1.0 - a);
            let am = ny * k2 * (1.0 - b);
            (
                al * (nz - 1.0) / 2.0 + am * (nz - 2.0) / 4.0,
                al * sz + am * sm,
            )
        }
    };
    if ei > 0.0 {
        lever * nz * nz * f0 / (6.0 * ei) + local
    } else {
        0.0
    }
}

/// k1 and k2 of the central lattice (N/m): the normal stiffness of a bond along x and of a
/// face diagonal crossing the midspan plane (k2 = 0 without diagonals).
pub fn axis_and_diagonal_stiffness(model: &Model) -> (f64, f64) {
    let (mut k1, mut k2) = (0.0, 0.0);
    for s in &model.groups.section {
        let b = &model.bonds[s.bond];
        let (gi, gj) = (model.particles[b.i].grid, model.particles[b.j].grid);
        if gi[1] == gj[1] && gi[2] == gj[2] {
            k1 = b.stiffness.kn_n_per_m;
        } else {
            k2 = b.stiffness.kn_n_per_m;
        }
    }
    (k1, k2)
}

/// The central section's uniform contraction under bending: in-layer diagonals relax by a,
/// interface diagonals by b (lateral strain a kappa z and b kappa z), anticlastic curvature free.
/// Minimises (y springs, z springs and y-z diagonals included)
///
///   W = (ny-1) S_z [k2 (1-a)^2 + k1 a^2] + ny S_m [k2 (1-b)^2 + k1 b^2] + k2 (ny-1) S_m (a+b)^2,
///
/// the 2 x 2 system (for S_m > 0)
///
///   (ny-1) S_z [(k1+k2) a - k2] + k2 (ny-1) S_m (a+b) = 0,
///   ny [(k1+k2) b - k2] + k2 (ny-1) (a+b) = 0.
pub fn central_relaxation(ny: f64, sz: f64, sm: f64, k1: f64, k2: f64) -> (f64, f64) {
    let s = k1 + k2;
    if sm <= 0.0 {
        // Two layers: the interface sits on the neutral axis; each gap relaxes on its own.
        return (k2 / s, k2 / s);
    }
    if ny < 2.0 {
        // One row: no in-layer diagonals; the interfaces relax on their own.
        return (0.0, k2 / s);
    }
    let a11 = (ny - 1.0) * sz * s + k2 * (ny - 1.0) * sm;
    let a12 = k2 * (ny - 1.0) * sm;
    let a21 = k2 * (ny - 1.0);
    let a22 = ny * s + k2 * (ny - 1.0);
    let (r1, r2) = ((ny - 1.0) * sz * k2, ny * k2);
    let det = a11 * a22 - a12 * a21;
    ((r1 * a22 - a12 * r2) / det, (a11 * r2 - a21 * r1) / det)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;

    fn model(bond: &str, nx: usize, ny: usize, nz: usize) -> Model {
        let s = format!(
            "[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.001\n[material]\n\
             youngs_modulus_pa = 1e8\n[bond]\n{bond}\n[load]\ntotal_force_n = 1.0\n"
        );
        Model::from_scene(&Scene::from_toml(&s, "t").unwrap()).unwrap()
    }

    #[test]
    fn two_by_two_central_section_by_hand() {
        // ny = nz = 2, k1 = k2 = k: each layer has 2 axis springs and one gap of two diagonals
        // that relaxes to k/2 in x (y spring k in series with the diagonals' k), so a layer
        // carries 2.5 k d per unit strain; two layers at +-d/2: EI = 2 (2.5 k d) (d/2)^2 d
        // = 1.25 k d^3, half the continuum's 2.5 k d^3.
        let m = model("model = \"central\"", 41, 2, 2);
        let k = m.bonds[0].stiffness.kn_n_per_m;
        let d: f64 = 0.001;
        let s = central_section(&m);
        assert!(
            (s.ei_nm2 / (1.25 * k * d.powi(3)) - 1.0).abs() < 1e-9,
            "{}",
            s.ei_nm2
        );
        // Held across the width the gap keeps its full k: 3 k d per layer.
        assert!((s.ei_plate_nm2 / (1.5 * k * d.powi(3)) - 1.0).abs() < 1e-9);
        // The interface: two rows of two x-z diagonals, k/2 each: 2 k d.
        assert!((s.interface_shear_n[0] / (2.0 * k * d) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn closed_form_relaxation_is_the_bulk_poisson_ratio_in_a_thick_section() {
        // ny, nz -> infinity: a = b = k2 / (k1 + 3 k2), the lattice's nu.
        for r in [0.25, 1.0, 2.0] {
            let n = 1e6;
            let (a, b) = central_relaxation(n, n * n * n / 12.0, n * n * n / 12.0, 1.0, r);
            let nu = r / (1.0 + 3.0 * r);
            assert!(
                (a - nu).abs() < 1e-5 && (b - nu).abs() < 1e-5,
                "{a} {b} {nu}"
            );
        }
    }

    #[test]
    fn parallel_factor_is_the_papers_13_over_14_with_the_lever_and_local_terms() {
        let m = model("model = \"parallel-bond\"\nalpha = 1.0", 204, 3, 13);
        let t = DiscreteBeam::of(&m);
        let share = crate::theory::Theory::of(&m).force_share;
        let want = (1.0 - 1.0 / 203.0) * 13.0 / 14.0 * share - 0.133 * 2.0 / 3.0 * 13.0 / 203.0;
        assert!((t.eq8_factor_closed_form / want - 1.0).abs() < 1e-12);
        // The section's own count gives the same.
        assert!(
            (t.eq8_factor / want - 1.0).abs() < 1e-9,
            "{} {want}",
            t.eq8_factor
        );
    }
}
