//! Particle positions and bond topology of a simple cubic lattice.
//!
//! Ball (ix, iy, iz) sits at ((ix + 1/2) d, (iy + 1/2) d, (iz + 1/2) d), so the beam fills
//! [0, nx d] x [0, ny d] x [0, nz d]; x is the beam axis, z points up. Ids run with iz fastest and
//! ix slowest, which keeps the bandwidth of the natural order at one cross-section.

use crate::model::spec::LatticeSpec;
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BondKind {
    /// Between axis neighbours (rest length d).
    Axis,
    /// Between face-diagonal neighbours (rest length sqrt(2) d); central lattice only.
    FaceDiagonal,
}

/// A pair of particle ids joined by a bond, i < j.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pair {
    pub i: usize,
    pub j: usize,
    pub kind: BondKind,
}

#[derive(Debug, Clone, Copy)]
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
}

impl Grid {
    pub fn of(spec: &LatticeSpec) -> Self {
        Grid {
            nx: spec.nx,
            ny: spec.ny,
            nz: spec.nz,
        }
    }
    pub fn len(&self) -> usize {
        self.nx * self.ny * self.nz
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn id(&self, ix: usize, iy: usize, iz: usize) -> usize {
        (ix * self.ny + iy) * self.nz + iz
    }
    pub fn index(&self, id: usize) -> [usize; 3] {
        let iz = id % self.nz;
        let iy = (id / self.nz) % self.ny;
        let ix = id / (self.nz * self.ny);
        [ix, iy, iz]
    }
    /// Id of (ix, iy, iz) + offset, if inside the lattice.
    fn shifted(&self, [ix, iy, iz]: [usize; 3], [dx, dy, dz]: [i64; 3]) -> Option<usize> {
        let x = ix as i64 + dx;
        let y = iy as i64 + dy;
        let z = iz as i64 + dz;
        (x >= 0
            && y >= 0
            && z >= 0
            && (x as usize) < self.nx
            && (y as usize) < self.ny
            && (z as usize) < self.nz)
            .then(|| self.id(x as usize, y as usize, z as usize))
    }
}

/// Centre positions (m) of all balls, in id order.
pub fn positions(spec: &LatticeSpec) -> Vec<[f64; 3]> {
    let g = Grid::of(spec);
    let d = spec.spacing_m;
    (0..g.len())
        .map(|id| {
            let [ix, iy, iz] = g.index(id);
            [
                (ix as f64 + 0.5) * d,
                (iy as f64 + 0.5) * d,
                (iz as f64 + 0.5) * d,
            ]
        })
        .collect()
}

const AXIS: [[i64; 3]; 3] = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
/// The six face-diagonal directions with a positive first non-zero component.
const FACE_DIAGONALS: [[i64; 3]; 6] = [
    [1, 1, 0],
    [1, -1, 0],
    [1, 0, 1],
    [1, 0, -1],
    [0, 1, 1],
    [0, 1, -1],
];

/// All bonded pairs: axis neighbours, plus face diagonals when asked. Each pair appears once,
/// with i < j, ordered by i.
pub fn pairs(spec: &LatticeSpec, face_diagonals: bool) -> Vec<Pair> {
    let g = Grid::of(spec);
    let mut out = Vec::with_capacity(g.len() * if face_diagonals { 9 } else { 3 });
    for i in 0..g.len() {
        let at = g.index(i);
        for off in AXIS {
            if let Some(j) = g.shifted(at, off) {
                out.push(Pair {
                    i,
                    j,
                    kind: BondKind::Axis,
                });
            }
        }
        if face_diagonals {
            for off in FACE_DIAGONALS {
                if let Some(j) = g.shifted(at, off) {
                    out.push(Pair {
                        i: i.min(j),
                        j: i.max(j),
                        kind: BondKind::FaceDiagonal,
                    });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(nx: usize, ny: usize, nz: usize) -> LatticeSpec {
        LatticeSpec::regular(nx, ny, nz, 1.0)
    }

    #[test]
    fn bond_counts_match_closed_form() {
        let (nx, ny, nz) = (7, 4, 3);
        let axis = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1);
        let diag =
            2 * ((nx - 1) * (ny - 1) * nz + (nx - 1) * ny * (nz - 1) + nx * (ny - 1) * (nz - 1));
        assert_eq!(pairs(&spec(nx, ny, nz), false).len(), axis);
        assert_eq!(pairs(&spec(nx, ny, nz), true).len(), axis + diag);
    }

    #[test]
    fn pairs_are_unique_and_at_the_right_distance() {
        let s = spec(5, 3, 4);
        let x = positions(&s);
        let p = pairs(&s, true);
        let mut seen = std::collections::HashSet::new();
        for b in &p {
            assert!(b.i < b.j);
            assert!(seen.insert((b.i, b.j)));
            let d: f64 = (0..3)
                .map(|k| (x[b.j][k] - x[b.i][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            let want = match b.kind {
                BondKind::Axis => 1.0,
                BondKind::FaceDiagonal => 2f64.sqrt(),
            };
            assert!((d - want).abs() < 1e-12);
        }
    }

    #[test]
    fn index_round_trips() {
        let g = Grid {
            nx: 4,
            ny: 3,
            nz: 2,
        };
        for id in 0..g.len() {
            let [a, b, c] = g.index(id);
            assert_eq!(g.id(a, b, c), id);
        }
    }
}
