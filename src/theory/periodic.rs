//! The periodic column of a beam uniform along x (docs/LOAD_CASES.md, "The periodic column"):
//! the exact small-strain stiffness of the discrete section under uniform axial strain (EA_d and
//! the section's lateral contraction) and under uniform twist (the discrete Saint-Venant torsion
//! stiffness GJ_d), from the Model's own bonds.
//!
//! Far from its ends a beam under a uniform axial force or torque deforms alike in every column:
//! its motion is an imposed field linear in x (u_x = e x; or the section's rotation phi x about
//! the axis, u_y = -phi x z', u_z = phi x y', theta_x = phi x), which strains no bond inside a
//! column, plus a periodic part v (the same in every column: the lateral contraction, the
//! warping u_x = phi w(y', z'), the balls' own rotations), free. The energy of one column (its own
//! bonds and those to the next column) is quadratic in v; its minimum W per unit e^2 (or phi^2)
//! gives the stiffness per length, 2 W / d: EA_d = 2 W / d, GJ_d = 2 W / d. This is the same
//! argument as `theory::discrete::central_section` for bending (docs/BEAM_THEORY.md), for any
//! bond model: each bond counts with the 12 x 12 (or 6 x 6) stiffness of `model::law`. The
//! column's rigid motions (translations, the rotation about x) carry no energy and get a
//! stiffness 1e-12 of the largest diagonal, which moves no strain.

use crate::model::law::bond_stiffness_matrix;
use crate::model::loadcase::{layer_offset_m, row_offset_m};
use crate::model::Model;
use nalgebra::{DMatrix, DVector};

/// The uniform state imposed on the column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Imposed {
    /// Unit axial strain: u_x = x.
    Axial,
    /// Unit twist rate about the section's centre: u_y = -x z', u_z = x y', theta_x = x.
    Twist,
}

/// The periodic column's answer to one imposed state.
#[derive(Debug, Clone)]
pub struct PeriodicColumn {
    /// 2 W / d: EA_d (N) for `Axial`, GJ_d (N m^2) for `Twist`.
    pub stiffness: f64,
    /// Mean u_y of the last row minus the first over (ny - 1) d, per unit imposed strain (the
    /// section's lateral strain over its axial strain: minus its Poisson ratio); 0 for one row.
    pub lateral_per_axial: f64,
}

/// One bond of the column: its stiffness matrix, the unknown of each local DOF, the imposed field
/// on its local DOFs.
struct Cell {
    km: [[f64; 12]; 12],
    idx: Vec<usize>,
    imp: [f64; 12],
}

/// The periodic column of `model` under `imposed`: the column left of midspan and its bonds to
/// the next one (needs nx >= 2).
pub fn periodic_column(model: &Model, imposed: Imposed) -> PeriodicColumn {
    let l = &model.lattice;
    let (ny, nz, d) = (l.ny, l.nz, l.spacing_m);
    let c = (l.nx / 2).saturating_sub(1);
    let dofs = model.dofs_per_particle();
    let nb = ny * nz;
    let n = dofs * nb;
    // Slot of a ball of column c or c + 1 (its image in column c), and whether it is in c + 1.
    let slot = |p: usize| -> Option<(usize, bool)> {
        let [ix, iy, iz] = model.particles[p].grid;
        (ix == c || ix == c + 1).then_some((iy * nz + iz, ix == c + 1))
    };
    // The imposed field at x = d (column c + 1) on a ball's DOFs; zero in column c.
    let field = |p: usize| -> [f64; 6] {
        let [_, iy, iz] = model.particles[p].grid;
        let (y, z) = (row_offset_m(iy, ny, d), layer_offset_m(iz, nz, d));
        match imposed {
            Imposed::Axial => [d, 0.0, 0.0, 0.0, 0.0, 0.0],
            Imposed::Twist => [0.0, -d * z, d * y, d, 0.0, 0.0],
        }
    };
    let mut k = DMatrix::<f64>::zeros(n, n);
    let mut rhs = DVector::<f64>::zeros(n);
    let mut cells: Vec<Cell> = Vec::new();
    for b in &model.bonds {
        let (Some((si, ni)), Some((sj, nj))) = (slot(b.i), slot(b.j)) else {
            continue;
        };
        if ni && nj {
            continue; // column c + 1's own bond: the next cell's.
        }
        let km = bond_stiffness_matrix(model, b, dofs);
        let mut idx = Vec::with_capacity(2 * dofs);
        let mut imp = [0.0; 12];
        for (end, (s, next, p)) in [(si, ni, b.i), (sj, nj, b.j)].into_iter().enumerate() {
            let f = if next { field(p) } else { [0.0; 6] };
            for a in 0..dofs {
                idx.push(s * dofs + a);
                imp[end * dofs + a] = f[a];
            }
        }
        let m = 2 * dofs;
        for r in 0..m {
            let load: f64 = (0..m).map(|q| km[r][q] * imp[q]).sum();
            rhs[idx[r]] -= load;
            for q in 0..m {
                k[(idx[r], idx[q])] += km[r][q];
            }
        }
        cells.push(Cell { km, idx, imp });
    }
    let big = (0..n).map(|i| k[(i, i)]).fold(0.0f64, f64::max);
    for i in 0..n {
        k[(i, i)] += 1e-12 * big.max(f64::MIN_POSITIVE);
    }
    let v = match k.cholesky() {
        Some(ch) => ch.solve(&rhs),
        None => DVector::zeros(n),
    };
    let mut w = 0.0;
    for Cell { km, idx, imp } in &cells {
        let m = idx.len();
        let q: Vec<f64> = (0..m).map(|r| v[idx[r]] + imp[r]).collect();
        for r in 0..m {
            for s in 0..m {
                w += 0.5 * q[r] * km[r][s] * q[s];
            }
        }
    }
    let lateral_per_axial = if ny >= 2 {
        let row = |iy: usize| -> f64 {
            (0..nz).map(|iz| v[(iy * nz + iz) * dofs + 1]).sum::<f64>() / nz as f64
        };
        (row(ny - 1) - row(0)) / ((ny - 1) as f64 * d)
    } else {
        0.0
    };
    PeriodicColumn {
        stiffness: 2.0 * w / d,
        lateral_per_axial,
    }
}
