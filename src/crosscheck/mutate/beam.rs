//! Which bond or ball a fault targets, by one geometric rule that reads nothing but positions and
//! bond pairs: the wrapper applies it to the files in the run directory, the prediction to the
//! Model, and the two must name the same particles (the mutation log records them).
//!
//! Coordinates are compared in units of the shortest bond (so that a deck's scaled units give
//! the same choice) and rounded to 1e-6 of it; ties go to the lowest particle ids (the largest
//! for the support, away from the pins at the first row).

use super::Fault;
use crate::model::Model;

/// The bond a per-bond fault targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BondTarget {
    /// The bottom-layer bond along x nearest the midspan plane and the middle of the width: the
    /// most strained bond of three-point bending.
    Strained,
    /// The bottom-layer bond along y nearest midspan and the middle of the width: a bond that a
    /// load uniform across the width does not strain in the parallel-bond lattice.
    Across,
}

/// Positions and bond pairs (particle indices from 0) of a beam, in any length unit.
pub struct Geometry<'a> {
    pub positions: &'a [[f64; 3]],
    pub bonds: &'a [(usize, usize)],
}

impl Geometry<'_> {
    fn unit(&self) -> f64 {
        self.bonds
            .iter()
            .map(|&(i, j)| dist(self.positions[i], self.positions[j]))
            .filter(|l| *l > 0.0)
            .fold(f64::INFINITY, f64::min)
    }

    fn bounds(&self, a: usize) -> (f64, f64) {
        self.positions
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[a]), hi.max(p[a]))
            })
    }

    /// `v` in units of the shortest bond, rounded to 1e-6 of it.
    fn q(&self, v: f64) -> i64 {
        (v / self.unit() * 1e6).round() as i64
    }

    /// The bond `target` names, as an index into `bonds`; None when the beam has none.
    pub fn pick_bond(&self, target: BondTarget) -> Option<usize> {
        let l = self.unit();
        if !l.is_finite() {
            return None;
        }
        let (z0, _) = self.bounds(2);
        let (x0, x1) = self.bounds(0);
        let (y0, y1) = self.bounds(1);
        let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let along = match target {
            BondTarget::Strained => 0,
            BondTarget::Across => 1,
        };
        let small = |v: f64| v.abs() < 1e-6 * l;
        self.bonds
            .iter()
            .enumerate()
            .filter(|(_, &(i, j))| {
                let (a, b) = (self.positions[i], self.positions[j]);
                let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                (0..3).all(|k| {
                    if k == along {
                        d[k].abs() > 0.5 * l
                    } else {
                        small(d[k])
                    }
                }) && small(a[2] - z0)
                    && small(b[2] - z0)
            })
            .min_by_key(|(_, &(i, j))| {
                let (a, b) = (self.positions[i], self.positions[j]);
                let c = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
                (
                    self.q((c[0] - xm).abs()),
                    self.q((c[1] - ym).abs()),
                    i.min(j),
                )
            })
            .map(|(k, _)| k)
    }

    /// The support ball whose fixity a fault drops: among `held_z`, the bottom balls of the first
    /// column nearest the middle of the width (the largest id on a tie).
    pub fn pick_support(&self, held_z: &[bool]) -> Option<usize> {
        let l = self.unit();
        let (z0, _) = self.bounds(2);
        let (x0, _) = self.bounds(0);
        let (y0, y1) = self.bounds(1);
        let ym = 0.5 * (y0 + y1);
        (0..self.positions.len())
            .filter(|&p| {
                let x = self.positions[p];
                held_z[p] && (x[2] - z0).abs() < 1e-6 * l && (x[0] - x0).abs() < 1e-6 * l
            })
            .min_by_key(|&p| (self.q((self.positions[p][1] - ym).abs()), usize::MAX - p))
    }

    /// The ball a moved-position fault moves: the one nearest the beam's centre among those not
    /// `excluded` (held, loaded or measured), the lowest id on a tie.
    pub fn pick_interior(&self, excluded: &[bool]) -> Option<usize> {
        let c: Vec<f64> = (0..3)
            .map(|a| {
                let (lo, hi) = self.bounds(a);
                0.5 * (lo + hi)
            })
            .collect();
        (0..self.positions.len())
            .filter(|&p| !excluded[p])
            .min_by_key(|&p| (self.q(dist(self.positions[p], [c[0], c[1], c[2]])), p))
    }

    /// The length of the shortest bond: the unit a moved ball's shift is given in.
    pub fn spacing(&self) -> f64 {
        self.unit()
    }
}

/// The target and the stiffness factor of a per-bond fault.
pub fn bond_fault(fault: &Fault) -> (BondTarget, f64) {
    match fault {
        Fault::HalveBond { across: true } => (BondTarget::Across, 0.5),
        Fault::HalveBond { across: false } => (BondTarget::Strained, 0.5),
        _ => (BondTarget::Strained, 0.0),
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()
}

/// A Model's positions and bond pairs, for [`Geometry`].
pub fn model_geometry(model: &Model) -> (Vec<[f64; 3]>, Vec<(usize, usize)>) {
    (
        model.particles.iter().map(|p| p.position_m).collect(),
        model.bonds.iter().map(|b| (b.i, b.j)).collect(),
    )
}

/// The balls a moved-position fault must not move: held, loaded or in the deflection group.
pub fn model_excluded(model: &Model) -> Vec<bool> {
    let mut ex: Vec<bool> = model.fixed.iter().map(|f| f.iter().any(|&b| b)).collect();
    for &(p, _) in &model.loads {
        ex[p] = true;
    }
    for &p in &model.groups.deflection {
        ex[p] = true;
    }
    ex
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;

    fn model(nx: usize, ny: usize, nz: usize, bond: &str) -> Model {
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.0005\n[material]\n\
                 youngs_modulus_pa = 1e8\n[bond]\n{bond}\n[load]\ntotal_force_n = 0.01\n"
            ),
            "t",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    /// The targets by lattice index, derived by hand: for nx = 10, ny = 5 the strained bond joins
    /// columns 4 and 5 of row 2 at the bottom; the across bond sits in column 4 (the lower of
    /// the two middle columns), between rows 1-2 or 2-3 (equally far: the lower ids, rows 1-2);
    /// the support is column 0, row 2.
    #[test]
    fn the_targets_are_the_hand_derived_balls_and_bonds() {
        let m = model(10, 5, 3, "model = \"parallel-bond\"\nalpha = 1.0");
        let (pos, bonds) = model_geometry(&m);
        let g = Geometry {
            positions: &pos,
            bonds: &bonds,
        };
        let grid = |p: usize| m.particles[p].grid;
        let (i, j) = bonds[g.pick_bond(BondTarget::Strained).unwrap()];
        let mut cols = [grid(i), grid(j)];
        cols.sort();
        assert_eq!(cols, [[4, 2, 0], [5, 2, 0]]);
        let (i, j) = bonds[g.pick_bond(BondTarget::Across).unwrap()];
        let mut rows = [grid(i), grid(j)];
        rows.sort();
        assert_eq!(rows, [[4, 1, 0], [4, 2, 0]]);
        let held: Vec<bool> = m.fixed.iter().map(|f| f[2]).collect();
        assert_eq!(grid(g.pick_support(&held).unwrap()), [0, 2, 0]);
        let ball = g.pick_interior(&model_excluded(&m)).unwrap();
        assert_eq!(grid(ball)[2], 1, "mid-height");
        // Scaling every length (a deck's units) changes no choice.
        let scaled: Vec<[f64; 3]> = pos.iter().map(|x| x.map(|v| v * 1024.0)).collect();
        let h = Geometry {
            positions: &scaled,
            bonds: &bonds,
        };
        assert_eq!(
            h.pick_bond(BondTarget::Strained),
            g.pick_bond(BondTarget::Strained)
        );
        assert_eq!(h.pick_support(&held), g.pick_support(&held));
    }
}
