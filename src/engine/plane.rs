//! The plane problem as a smaller beam for the time-stepping engines.
//!
//! A parallel-bond beam whose rows across the width are all alike (the check is
//! `symmetry::plane_problem`, the same one the exact solver uses) has the answer of its row 0:
//! bonds along y carry nothing under a width-uniform field, so one row of balls loaded with
//! 1/ny of the load is the whole beam's problem, geometrically exact too (rows that move alike
//! leave the y-bonds unstretched and unbent at any rotation about y). The explicit engines,
//! YADE included, then step ny times fewer balls, and their steps are no smaller (the row's
//! stiffness bound lacks the y-bonds' share). The row's answer is copied to every row and the
//! y-bonds get zero force, so the measures are computed on the full beam as for any engine.

use super::WarmStart;
use crate::model::law::BondForce;
use crate::model::{Groups, Model, SectionBond};
use crate::result::{Reduced, RunResult};
use std::collections::HashMap;

/// Row 0 of a width-uniform beam as a model of its own, with the maps back to the full beam.
pub struct RowModel {
    pub model: Model,
    /// Full particle -> its row-0 copy in `model`.
    particle_of: Vec<usize>,
    /// Row particle -> the full beam's particle it is.
    full_of: Vec<usize>,
    /// Full bond -> the row-0 bond it copies; None for bonds along y.
    bond_of: Vec<Option<usize>>,
}

impl RowModel {
    /// The row model of `full`, or why the scene is not a plane problem.
    pub fn of(full: &Model) -> Result<RowModel, String> {
        if full.lattice.ny < 2 {
            return Err("the beam is one row wide already".into());
        }
        if full.is_failure_scene() {
            return Err("bonds can break (a crack need not stay uniform across the width)".into());
        }
        crate::model::symmetry::plane_problem(full)?;
        let mut sub_of = vec![usize::MAX; full.particles.len()];
        let mut particles = Vec::new();
        let mut fixed = Vec::new();
        let mut full_of = Vec::new();
        for (p, part) in full.particles.iter().enumerate() {
            if part.grid[1] == 0 {
                sub_of[p] = particles.len();
                full_of.push(p);
                particles.push(*part);
                // The out-of-plane DOFs vanish in a plane problem; holding them also keeps the
                // row from turning about its own support line.
                let mut f = full.fixed[p];
                for a in [1, 3, 5] {
                    f[a] = true;
                }
                fixed.push(f);
            }
        }
        let by_grid: HashMap<(usize, usize), usize> = full
            .particles
            .iter()
            .enumerate()
            .filter(|(_, q)| q.grid[1] == 0)
            .map(|(p, q)| ((q.grid[0], q.grid[2]), sub_of[p]))
            .collect();
        let particle_of: Vec<usize> = full
            .particles
            .iter()
            .map(|q| by_grid[&(q.grid[0], q.grid[2])])
            .collect();

        let mut bonds = Vec::new();
        let mut sub_bond: HashMap<(usize, usize), usize> = HashMap::new();
        let mut bond_index = vec![None; full.bonds.len()];
        for (k, b) in full.bonds.iter().enumerate() {
            if full.particles[b.i].grid[1] == 0 && full.particles[b.j].grid[1] == 0 {
                let mut c = *b;
                c.i = sub_of[b.i];
                c.j = sub_of[b.j];
                sub_bond.insert((c.i, c.j), bonds.len());
                bond_index[k] = Some(bonds.len());
                bonds.push(c);
            }
        }
        // Every in-plane bond of another row copies the row-0 bond between the same (ix, iz).
        let bond_of: Vec<Option<usize>> = full
            .bonds
            .iter()
            .map(|b| {
                let (i, j) = (particle_of[b.i], particle_of[b.j]);
                if i == j {
                    None
                } else {
                    sub_bond.get(&(i.min(j), i.max(j))).copied()
                }
            })
            .collect();

        let ny = full.lattice.ny as f64;
        let in_row = |p: &usize| full.particles[*p].grid[1] == 0;
        let keep = |v: &[usize]| -> Vec<usize> {
            v.iter().filter(|p| in_row(p)).map(|&p| sub_of[p]).collect()
        };
        let section: Vec<SectionBond> = full
            .groups
            .section
            .iter()
            .filter_map(|s| {
                bond_index[s.bond].map(|k| SectionBond {
                    bond: k,
                    left: sub_of[s.left],
                    shares: s.shares,
                })
            })
            .collect();
        let groups = Groups {
            supports: keep(&full.groups.supports),
            load: keep(&full.groups.load),
            deflection: keep(&full.groups.deflection),
            section,
            pins: full
                .groups
                .pins
                .iter()
                .filter(|(p, _)| in_row(p))
                .map(|&(p, a)| (sub_of[p], a))
                .collect(),
        };
        let mut lattice = full.lattice;
        lattice.ny = 1;
        let mut beam = full.beam;
        beam.width_m = full.beam.width_m / ny;
        let model = Model {
            name: format!("{} (row 0 of {})", full.name, full.lattice.ny),
            bond_model: full.bond_model,
            spec: full.spec,
            lattice,
            youngs_modulus_pa: full.youngs_modulus_pa,
            density_kg_m3: full.density_kg_m3,
            particles,
            bonds,
            fixed,
            loads: full
                .loads
                .iter()
                .filter(|(p, _)| in_row(p))
                .map(|&(p, f)| (sub_of[p], f))
                .collect(),
            total_load_n: full.total_load_n / ny,
            groups,
            beam,
            homogenised: full.homogenised,
            strength: None,
            history: None,
            modulus_factor: full
                .modulus_factor
                .iter()
                .zip(&full.particles)
                .filter(|(_, q)| q.grid[1] == 0)
                .map(|(f, _)| *f)
                .collect(),
            load_case: full.load_case,
            case_groups: full.case_groups.clone(),
        };
        Ok(RowModel {
            model,
            particle_of,
            full_of,
            bond_of,
        })
    }

    /// A warm start of the full beam as the row's: the values of the row's own balls, with the
    /// out-of-plane components the row holds (u_y, r_x, r_z) at zero, as the row starts them.
    pub fn warm_start(&self, full: &WarmStart) -> WarmStart {
        // The DOFs the row holds besides the beam's own: 1, 3, 5 (see `of`).
        let pick = |v: &[[f64; 3]], zero: &[usize]| -> Vec<[f64; 3]> {
            self.full_of
                .iter()
                .map(|&p| {
                    let mut x = v[p];
                    for &a in zero {
                        x[a] = 0.0;
                    }
                    x
                })
                .collect()
        };
        WarmStart {
            displacement_m: pick(&full.displacement_m, &[1]),
            rotation_rad: full.rotation_rad.as_deref().map(|r| pick(r, &[0, 2])),
            from_engine: full.from_engine.clone(),
        }
    }

    /// The full beam's answer from the row's: every row moves as row 0, y-bonds carry nothing.
    pub fn expand(&self, full: &Model, row: RunResult) -> RunResult {
        let spread =
            |v: &[[f64; 3]]| -> Vec<[f64; 3]> { self.particle_of.iter().map(|&p| v[p]).collect() };
        let displacement_m = spread(&row.displacement_m);
        let rotation_rad = row.rotation_rad.as_deref().map(spread);
        let bond_forces = self
            .bond_of
            .iter()
            .map(|k| k.map(|k| row.bond_forces[k]).unwrap_or_default())
            .collect::<Vec<BondForce>>();
        let reduction = Some(Reduced {
            planes: vec!["rows across the width (plane problem)".into()],
            representatives: self.model.particles.len(),
            bonds_stepped: Some(self.model.bonds.len()),
            notes: vec![format!(
                "the engine ran one row of {} balls with 1/{} of the load; every row moves alike",
                self.model.particles.len(),
                full.lattice.ny
            )],
        });
        RunResult {
            displacement_m,
            rotation_rad,
            bond_forces,
            reduction,
            ..row
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;

    fn model(bond: &str) -> Model {
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx=12\nny=3\nnz=3\nspacing_m=0.0005\n[material]\nyoungs_modulus_pa=2e8\n\
                 [bond]\n{bond}\n[load]\ntotal_force_n=0.3\n"
            ),
            "t",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    #[test]
    fn the_row_carries_its_share_of_everything() {
        let full = model("model=\"parallel-bond\"\nalpha=1.0");
        let row = RowModel::of(&full).unwrap();
        let m = &row.model;
        assert_eq!(m.particles.len(), 12 * 3);
        // Bonds of one row: 11 x 3 along x, 12 x 2 along z.
        assert_eq!(m.bonds.len(), 11 * 3 + 12 * 2);
        assert!((m.total_load_n - 0.1).abs() < 1e-15);
        let load: f64 = m.loads.iter().map(|(_, f)| -f[2]).sum();
        assert!((load - 0.1).abs() < 1e-15);
        assert_eq!(m.groups.supports.len(), 2);
        assert_eq!(m.groups.section.len(), 3);
    }

    #[test]
    fn the_rows_warm_start_is_its_own_balls_values_in_plane() {
        let full = model("model=\"parallel-bond\"\nalpha=1.0");
        let row = RowModel::of(&full).unwrap();
        // A start whose every value names its ball: u = (p, p + 0.5, -p) um, r = (p, -p, 2p) urad.
        let n = full.particles.len();
        let w = WarmStart {
            displacement_m: (0..n)
                .map(|p| [p as f64 * 1e-6, (p as f64 + 0.5) * 1e-6, -(p as f64) * 1e-6])
                .collect(),
            rotation_rad: Some(
                (0..n)
                    .map(|p| [p as f64 * 1e-6, -(p as f64) * 1e-6, 2.0 * p as f64 * 1e-6])
                    .collect(),
            ),
            from_engine: "native-newton".into(),
        };
        let r = row.warm_start(&w);
        assert_eq!(r.displacement_m.len(), row.model.particles.len());
        for (k, part) in row.model.particles.iter().enumerate() {
            // The full beam's ball at the same place (row 0 keeps the positions).
            let p = full
                .particles
                .iter()
                .position(|q| q.position_m == part.position_m)
                .unwrap();
            assert_eq!(full.particles[p].grid[1], 0);
            let f = p as f64 * 1e-6;
            assert_eq!(r.displacement_m[k], [f, 0.0, -f]);
            assert_eq!(r.rotation_rad.as_ref().unwrap()[k], [0.0, -f, 0.0]);
        }
        assert_eq!(r.from_engine, "native-newton");
    }

    #[test]
    fn a_central_lattice_is_not_a_plane_problem() {
        let full = model("model=\"central\"");
        let why = RowModel::of(&full).err().unwrap();
        assert!(why.contains("diagonals"), "{why}");
    }
}
