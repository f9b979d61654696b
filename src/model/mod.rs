//! The engine-neutral beam: particles, bonds with their stiffness, fixed DOFs, loads and the
//! groups the measures read. Every engine receives exactly this, so "the same bonded beam" holds
//! by construction.
//!
//! Conventions (fixed so that every engine gets the same problem):
//! - supports: u_z = 0 on the bottom-layer balls of the first and last columns (ix = 0, nx-1);
//!   rigid-body motion removed by u_x = u_y = 0 at ball (0,0,0) and u_y = 0 at ball (nx-1,0,0);
//! - load: the total force split equally over the top-layer balls of the middle column(s), two
//!   columns when nx is even, one when odd, pointing down (-z);
//! - deflection: mean downward displacement of the bottom-layer balls of the middle column(s);
//! - sigma11 per layer: x-force of the bonds crossing the midspan plane (a bond between two layers
//!   counts half to each) over ny*d^2; for odd nx, the mean over the two planes beside the middle
//!   column.

pub mod budget;
pub mod lattice;
pub mod law;
pub mod limits;
pub mod loadcase;
pub mod modes;
pub mod spec;
pub mod stiffness;
pub mod symmetry;

use self::lattice::{BondKind, Grid};
use self::loadcase::CaseGroups;
use self::stiffness::{BondStiffness, Homogenised};
use crate::error::{Error, Result};
use crate::model::spec::{
    BondSpec, LatticeSpec, LoadCase, LoadControl, LoadHistory, Scene, Strength,
};
use serde::Serialize;
use std::f64::consts::PI;

/// Degrees of freedom of a particle, in storage order.
pub const DOF_NAMES: [&str; 6] = ["ux", "uy", "uz", "rx", "ry", "rz"];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BondModel {
    /// 6 DOF per ball; normal, shear, bending and twisting springs (the paper's model).
    ParallelBond,
    /// 3 DOF per ball; normal springs only.
    Central,
}

impl BondModel {
    pub fn dofs_per_particle(self) -> usize {
        match self {
            BondModel::ParallelBond => 6,
            BondModel::Central => 3,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            BondModel::ParallelBond => "parallel-bond",
            BondModel::Central => "central",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Particle {
    pub position_m: [f64; 3],
    pub radius_m: f64,
    pub mass_kg: f64,
    /// Moment of inertia of the ball about its centre (kg m^2).
    pub inertia_kg_m2: f64,
    /// Lattice index (ix, iy, iz).
    pub grid: [usize; 3],
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bond {
    pub i: usize,
    pub j: usize,
    pub kind: BondKind,
    pub stiffness: BondStiffness,
    /// Initial centre distance (m).
    pub rest_length_m: f64,
}

/// A bond that crosses a midspan plane, with its share of each layer's force.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SectionBond {
    pub bond: usize,
    /// Particle on the side x < midspan; its bond force's x-component is the layer's traction.
    pub left: usize,
    /// (layer, weight) pairs; weights of one bond sum to the plane weight (1, or 1/2 for odd nx).
    pub shares: [(usize, f64); 2],
}

/// Beam dimensions as the theory uses them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Beam {
    /// Distance between the support columns, (nx - 1) d (m).
    pub span_m: f64,
    /// Modelled width b = ny d (m).
    pub width_m: f64,
    /// Modelled height h = nz d (m).
    pub height_m: f64,
    /// Overall length nx d (m).
    pub length_m: f64,
    /// Number of ball layers through the height, n = nz.
    pub layers: usize,
    pub spacing_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Groups {
    /// Balls with u_z = 0 (left support row, then right).
    pub supports: Vec<usize>,
    /// Balls carrying the load.
    pub load: Vec<usize>,
    /// Balls whose mean downward displacement is the midspan deflection.
    pub deflection: Vec<usize>,
    /// Bonds crossing the midspan plane(s).
    pub section: Vec<SectionBond>,
    /// (particle, DOF) constraints that only remove rigid-body motion (x, y translation and
    /// rotation about z); their reactions are zero under the vertical load.
    pub pins: Vec<(usize, usize)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Model {
    pub name: String,
    pub bond_model: BondModel,
    pub spec: BondSpec,
    pub lattice: LatticeSpec,
    pub youngs_modulus_pa: f64,
    pub density_kg_m3: f64,
    pub particles: Vec<Particle>,
    pub bonds: Vec<Bond>,
    /// Per particle, which of ux, uy, uz, rx, ry, rz are held at zero.
    pub fixed: Vec<[bool; 6]>,
    /// External forces (N): (particle, force vector).
    pub loads: Vec<(usize, [f64; 3])>,
    pub total_load_n: f64,
    pub groups: Groups,
    pub beam: Beam,
    pub homogenised: Homogenised,
    /// Bond strengths and the slip model (None: bonds never break).
    pub strength: Option<Strength>,
    /// The loading history at the load rows (None: the static `loads`).
    pub history: Option<LoadHistory>,
    /// Per particle, the factor on E of its layer (`[[material.layer]]`; 1 without layers): the
    /// stiffness of contacts made during a run.
    pub modulus_factor: Vec<f64>,
    /// Where the beam is held and loaded (`[load] case`); three-point bending by default.
    pub load_case: LoadCase,
    /// The groups the load case's own measures read (all None for three-point bending).
    pub case_groups: CaseGroups,
}

impl Model {
    /// Builds the beam of a scene: the memory it needs checked first, then the balls, the
    /// bonds, the constraints, the load and the measured groups, each by a function of its own.
    pub fn from_scene(scene: &Scene) -> Result<Model> {
        let spec = scene.lattice;
        let (bond_model, diagonals) = match scene.bond {
            BondSpec::ParallelBond { .. } => (BondModel::ParallelBond, false),
            BondSpec::Central { diagonals, .. } => (BondModel::Central, diagonals),
        };
        budget::check(
            &format!(
                "a beam of {} balls and {} bonds",
                spec.particle_count(),
                budget::bond_count(&spec, diagonals)
            ),
            "lattice.nx, lattice.ny, lattice.nz",
            budget::model_bytes(&spec, diagonals),
        )?;
        let d = spec.spacing_m;
        let rho = scene.material.density_kg_m3;
        let particles = place_particles(&spec, rho);
        let bonds = make_bonds(scene, &particles, diagonals);
        let modulus_factor = particles
            .iter()
            .map(|q| layer_factor(scene, q.grid[2]))
            .collect();
        let (load, deflection) = midspan_groups(&spec);
        let (fixed, supports, pins, load, loads, p, case_groups) =
            match loadcase::setup(scene, || constraints(&spec)) {
                // Three-point bending: the module doc's conventions.
                None => {
                    let (fixed, supports, pins) = constraints(&spec);
                    let loads = static_loads(scene, &load);
                    let p = scene.load.total_force_n;
                    (fixed, supports, pins, load, loads, p, CaseGroups::default())
                }
                Some(s) => (
                    s.fixed,
                    s.supports,
                    s.pins,
                    s.load,
                    s.loads,
                    s.total_load_n,
                    s.groups,
                ),
            };
        let (nx, ny, nz) = (spec.nx, spec.ny, spec.nz);
        let mut model = Model {
            name: scene.name.clone(),
            bond_model,
            spec: scene.bond,
            lattice: spec,
            youngs_modulus_pa: scene.material.youngs_modulus_pa,
            density_kg_m3: rho,
            particles,
            bonds,
            fixed,
            loads,
            total_load_n: p,
            groups: Groups {
                supports,
                load,
                deflection,
                section: Vec::new(),
                pins,
            },
            beam: Beam {
                span_m: (nx - 1) as f64 * d,
                width_m: ny as f64 * d,
                height_m: nz as f64 * d,
                length_m: nx as f64 * d,
                layers: nz,
                spacing_m: d,
            },
            homogenised: stiffness::homogenised(&scene.bond, &scene.material, d),
            strength: scene.strength,
            history: scene.load.history,
            modulus_factor,
            load_case: scene.load.case,
            case_groups,
        };
        model.groups.section = section_bonds(&model);
        if model.groups.section.is_empty() {
            return Err(Error::input(
                &scene.name,
                "lattice.nx",
                "no bond crosses the midspan plane (accepted: nx >= 3)",
            ));
        }
        Ok(model)
    }

    pub fn dofs_per_particle(&self) -> usize {
        self.bond_model.dofs_per_particle()
    }

    /// Whether this is a failure scene (bond strengths or a loading history): `bbr-dem fail`
    /// and the failure solver run it, the static engines refuse it.
    pub fn is_failure_scene(&self) -> bool {
        self.strength.is_some() || self.history.is_some()
    }

    /// Total DOFs before constraints.
    pub fn dofs(&self) -> usize {
        self.particles.len() * self.dofs_per_particle()
    }

    pub fn fixed_dofs(&self) -> usize {
        let n = self.dofs_per_particle();
        self.fixed
            .iter()
            .map(|f| f[..n].iter().filter(|&&b| b).count())
            .sum()
    }

    pub fn free_dofs(&self) -> usize {
        self.dofs() - self.fixed_dofs()
    }

    /// The same beam with every load multiplied by `s` (linear-regime comparisons).
    pub fn with_load_scale(&self, s: f64) -> Model {
        let mut m = self.clone();
        for (_, f) in &mut m.loads {
            for c in f.iter_mut() {
                *c *= s;
            }
        }
        m.total_load_n *= s;
        // The torsion case's couple is its load: its theory reads the torque from the case.
        if let LoadCase::Torsion { torque_nm } = &mut m.load_case {
            *torque_nm *= s;
        }
        m
    }

    /// Unit vector from particle i to particle j of bond b, in the initial configuration.
    pub fn bond_normal(&self, b: &Bond) -> [f64; 3] {
        let (xi, xj) = (
            self.particles[b.i].position_m,
            self.particles[b.j].position_m,
        );
        let l = b.rest_length_m;
        [
            (xj[0] - xi[0]) / l,
            (xj[1] - xi[1]) / l,
            (xj[2] - xi[2]) / l,
        ]
    }

    /// Names a particle for error messages: id and lattice index.
    pub fn describe_particle(&self, id: usize) -> String {
        let [ix, iy, iz] = self.particles[id].grid;
        format!("particle {id} (ix={ix}, iy={iy}, iz={iz})")
    }
}

/// Ball centres, radii and masses: the lattice positions, moved and resized by the scene's seeded
/// disorder (perturbation, polydispersity) when it asks for any.
fn place_particles(spec: &LatticeSpec, density_kg_m3: f64) -> Vec<Particle> {
    use rand::{RngExt, SeedableRng};
    let g = Grid::of(spec);
    let r_max = spec.ball_radius_m();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(spec.seed);
    lattice::positions(spec)
        .into_iter()
        .enumerate()
        .map(|(id, mut x)| {
            if spec.perturbation_m > 0.0 {
                for c in x.iter_mut() {
                    *c += rng.random_range(-spec.perturbation_m..=spec.perturbation_m);
                }
            }
            let r = if spec.radius_ratio > 1.0 {
                rng.random_range(r_max / spec.radius_ratio..=r_max)
            } else {
                r_max
            };
            let mass = density_kg_m3 * 4.0 / 3.0 * PI * r.powi(3);
            Particle {
                position_m: x,
                radius_m: r,
                mass_kg: mass,
                inertia_kg_m2: 0.4 * mass * r * r,
                grid: g.index(id),
            }
        })
        .collect()
}

/// The factor on E of layer `iz` (the product of the `[[material.layer]]` entries covering it;
/// 1 without layers).
fn layer_factor(scene: &Scene, iz: usize) -> f64 {
    scene
        .layers
        .iter()
        .filter(|l| (l.iz_from..=l.iz_to).contains(&iz))
        .map(|l| l.modulus_factor)
        .product()
}

/// The bonds of the lattice with their stiffness: the axis pairs (and the face diagonals of the
/// central lattice when `diagonals`), each at the modulus of the layers it joins.
fn make_bonds(scene: &Scene, particles: &[Particle], diagonals: bool) -> Vec<Bond> {
    let d = scene.lattice.spacing_m;
    lattice::pairs(&scene.lattice, diagonals)
        .into_iter()
        .map(|p| {
            let (a, b) = (&particles[p.i], &particles[p.j]);
            let (fa, fb) = (
                layer_factor(scene, a.grid[2]),
                layer_factor(scene, b.grid[2]),
            );
            // Two springs in series when a bond joins layers of different moduli.
            let e = scene.material.youngs_modulus_pa * 2.0 * fa * fb / (fa + fb);
            let stiffness = match scene.bond {
                BondSpec::ParallelBond {
                    alpha,
                    parallel_radius,
                    parallel_shear_ratio,
                } => stiffness::parallel_bond_model_stiffness(
                    e,
                    alpha,
                    a.radius_m,
                    b.radius_m,
                    parallel_radius,
                    parallel_shear_ratio,
                ),
                BondSpec::Central { diagonal_ratio, .. } => {
                    let (k_axis, k_diag) = stiffness::central_springs(e, d, diagonal_ratio);
                    BondStiffness {
                        kn_n_per_m: if p.kind == BondKind::Axis {
                            k_axis
                        } else {
                            k_diag
                        },
                        ..Default::default()
                    }
                }
            };
            Bond {
                i: p.i,
                j: p.j,
                kind: p.kind,
                stiffness,
                rest_length_m: distance(a.position_m, b.position_m),
            }
        })
        .collect()
}

/// The fixed DOFs (the module doc's conventions), the support balls (left row, then right) and
/// the pins that remove rigid-body motion.
#[allow(clippy::type_complexity)]
fn constraints(spec: &LatticeSpec) -> (Vec<[bool; 6]>, Vec<usize>, Vec<(usize, usize)>) {
    let g = Grid::of(spec);
    let (nx, ny) = (spec.nx, spec.ny);
    let mut fixed = vec![[false; 6]; g.len()];
    let mut supports = Vec::with_capacity(2 * ny);
    for ix in [0, nx - 1] {
        for iy in 0..ny {
            let id = g.id(ix, iy, 0);
            fixed[id][2] = true;
            supports.push(id);
        }
    }
    let pins = vec![
        (g.id(0, 0, 0), 0),
        (g.id(0, 0, 0), 1),
        (g.id(nx - 1, 0, 0), 1),
    ];
    for &(p, a) in &pins {
        fixed[p][a] = true;
    }
    (fixed, supports, pins)
}

/// The balls of the middle column(s): (the top ones, which carry the load; the bottom ones,
/// whose mean displacement is the deflection).
fn midspan_groups(spec: &LatticeSpec) -> (Vec<usize>, Vec<usize>) {
    let g = Grid::of(spec);
    let (nx, ny, nz) = (spec.nx, spec.ny, spec.nz);
    let middle: Vec<usize> = if nx.is_multiple_of(2) {
        vec![nx / 2 - 1, nx / 2]
    } else {
        vec![nx / 2]
    };
    let load: Vec<usize> = middle
        .iter()
        .flat_map(|&ix| (0..ny).map(move |iy| (ix, iy)))
        .map(|(ix, iy)| g.id(ix, iy, nz - 1))
        .collect();
    let deflection: Vec<usize> = middle
        .iter()
        .flat_map(|&ix| (0..ny).map(move |iy| g.id(ix, iy, 0)))
        .collect();
    (load, deflection)
}

/// The scene's total force split equally over the `load` balls, pointing down; none under
/// displacement control, where the load rows are driven, not loaded.
fn static_loads(scene: &Scene, load: &[usize]) -> Vec<(usize, [f64; 3])> {
    let driven = matches!(
        scene.load.history,
        Some(LoadHistory {
            control: LoadControl::Displacement { .. },
            ..
        })
    );
    if driven {
        return Vec::new();
    }
    let per_ball = scene.load.total_force_n / load.len() as f64;
    load.iter().map(|&id| (id, [0.0, 0.0, -per_ball])).collect()
}

pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()
}

/// Bonds crossing the midspan plane, or the two planes beside the middle column for odd nx.
fn section_bonds(m: &Model) -> Vec<SectionBond> {
    let nx = m.lattice.nx;
    // Column pairs (left, right) whose gap is a measuring plane, with that plane's weight.
    let planes: Vec<(usize, f64)> = if nx.is_multiple_of(2) {
        vec![(nx / 2 - 1, 1.0)]
    } else {
        vec![(nx / 2 - 1, 0.5), (nx / 2, 0.5)]
    };
    plane_bonds(m, &planes)
}

/// Bonds crossing the planes between columns (left, left + 1), each plane with its weight, with
/// their shares of each layer (a bond between two layers half to each).
pub fn plane_bonds(m: &Model, planes: &[(usize, f64)]) -> Vec<SectionBond> {
    let mut out = Vec::new();
    for (k, b) in m.bonds.iter().enumerate() {
        let (gi, gj) = (m.particles[b.i].grid, m.particles[b.j].grid);
        for &(left_col, w) in planes {
            let (left, right) = if gi[0] == left_col && gj[0] == left_col + 1 {
                (b.i, b.j)
            } else if gj[0] == left_col && gi[0] == left_col + 1 {
                (b.j, b.i)
            } else {
                continue;
            };
            let (zl, zr) = (m.particles[left].grid[2], m.particles[right].grid[2]);
            let shares = if zl == zr {
                [(zl, w), (zl, 0.0)]
            } else {
                [(zl, 0.5 * w), (zr, 0.5 * w)]
            };
            out.push(SectionBond {
                bond: k,
                left,
                shares,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;

    pub(crate) fn scene(model: &str, nx: usize, ny: usize, nz: usize) -> Scene {
        let bond = crate::testkit::bond_table(model, 1.0);
        crate::testkit::Beam::unit(model, nx, ny, nz)
            .bond_toml(&bond)
            .scene()
    }

    #[test]
    fn loads_sum_to_the_total_and_sit_on_top_midspan() {
        for nx in [10, 11] {
            let m = Model::from_scene(&scene("central", nx, 3, 4)).unwrap();
            let total: f64 = m.loads.iter().map(|(_, f)| f[2]).sum();
            assert!((total + 1.0).abs() < 1e-15);
            let cols: std::collections::BTreeSet<usize> = m
                .groups
                .load
                .iter()
                .map(|&p| m.particles[p].grid[0])
                .collect();
            assert_eq!(cols.len(), if nx.is_multiple_of(2) { 2 } else { 1 });
            assert!(m.groups.load.iter().all(|&p| m.particles[p].grid[2] == 3));
        }
    }

    #[test]
    fn section_weights_cover_each_layer_once() {
        // Every layer's axis bonds carry weight ny in total whatever the parity of nx.
        for nx in [8, 9] {
            for model in ["central", "parallel-bond"] {
                let m = Model::from_scene(&scene(model, nx, 3, 4)).unwrap();
                let mut axis = [0.0; 4];
                for s in &m.groups.section {
                    if m.bonds[s.bond].kind == BondKind::Axis {
                        for (layer, w) in s.shares {
                            axis[layer] += w;
                        }
                    }
                }
                assert_eq!(axis, [3.0; 4], "{model} nx={nx}");
            }
        }
    }

    #[test]
    fn constraints_are_the_documented_ones() {
        let m = Model::from_scene(&scene("parallel-bond", 6, 2, 3)).unwrap();
        assert_eq!(m.fixed_dofs(), 2 * 2 + 3);
        assert_eq!(m.dofs(), 6 * 36);
    }
}
