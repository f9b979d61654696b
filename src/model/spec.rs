//! The typed scene: what the user describes (beam, packing, material, bond model, load, bond
//! strengths), validated. The Model embeds it; `crate::scene` reads it from TOML and checks every
//! field. Units are SI; every field names its unit.

use serde::{Deserialize, Serialize};

/// Density of asphalt binder used when a scene gives none (kg/m^3). Statics do not depend on it;
/// it only sets the explicit solver's time scale, and the result records the value used.
pub const DEFAULT_DENSITY_KG_M3: f64 = 1030.0;

/// Largest particle count a scene may ask for (memory guard for the direct solver).
pub const MAX_PARTICLES: usize = 5_000_000;

#[derive(Debug, Clone, Serialize)]
pub struct Scene {
    pub name: String,
    pub lattice: LatticeSpec,
    pub material: Material,
    pub layers: Vec<Layer>,
    pub bond: BondSpec,
    pub load: Load,
    /// Bond strengths and the slip model; None: an intact elastic lattice.
    pub strength: Option<Strength>,
}

/// Simple cubic packing of equal balls touching their axis neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatticeSpec {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    /// Centre-to-centre distance of axis neighbours, d = 2R (m).
    pub spacing_m: f64,
    /// Each ball centre moves by a seeded uniform offset in [-p, p]^3 (m); 0 for a perfect lattice.
    pub perturbation_m: f64,
    /// Radii drawn uniformly in [d / (2 ratio), d / 2]; 1 for equal balls touching their neighbours.
    pub radius_ratio: f64,
    /// Seed of the perturbation and radius draws.
    pub seed: u64,
}

impl LatticeSpec {
    /// The ball radius of the perfect lattice, d/2 (the largest radius of a polydisperse one).
    pub fn ball_radius_m(&self) -> f64 {
        0.5 * self.spacing_m
    }
    /// A perfect lattice of equal touching balls.
    pub fn regular(nx: usize, ny: usize, nz: usize, spacing_m: f64) -> Self {
        LatticeSpec {
            nx,
            ny,
            nz,
            spacing_m,
            perturbation_m: 0.0,
            radius_ratio: 1.0,
            seed: 1,
        }
    }
    pub fn particle_count(&self) -> usize {
        self.nx * self.ny * self.nz
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Material {
    /// The macroscopic modulus E the bond stiffness is derived from (Pa).
    pub youngs_modulus_pa: f64,
    pub density_kg_m3: f64,
}

/// A range of ball layers whose modulus is scaled (stiffness contrast between layers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Layer {
    /// First and last layer index iz (inclusive).
    pub iz_from: usize,
    pub iz_to: usize,
    /// Factor on E for bonds within these layers; a bond between layers of factors a and b
    /// takes 2ab/(a+b) (two springs in series).
    pub modulus_factor: f64,
}

/// How the parallel-bond radius of Eqs. 6-7 is read (see docs/ARCHITECTURE.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParallelRadius {
    /// Reading (i), the default: Rbar = min(Ra, Rb), i.e. lambda = 1 (PFC's usual multiplier, or
    /// Table 1's 2.5e-4 m taken as the radius itself).
    BallRadius,
    /// Reading (ii): Eq. 6 literally with Table 1's lambda = 2.5e-4 as a multiplier,
    /// Rbar = 2.5e-4 * min(Ra, Rb): a parallel bond that carries almost nothing.
    LiteralEq6,
}

impl ParallelRadius {
    /// The multiplier lambda of Eq. 6.
    pub fn lambda(self) -> f64 {
        match self {
            ParallelRadius::BallRadius => 1.0,
            ParallelRadius::LiteralEq6 => 2.5e-4,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum BondSpec {
    /// The paper's model: contact bond + parallel bond, stiffness split by alpha (Eqs. 1-7).
    ParallelBond {
        alpha: f64,
        parallel_radius: ParallelRadius,
        /// kbar_s / kbar_n of the parallel bond; Eq. 5 (3D) gives 3*phi^2/4, 0.75 for phi = 1.
        parallel_shear_ratio: f64,
    },
    /// Nearest + face-diagonal central springs: the model LIGGGHTS can also run.
    Central {
        /// k_diagonal / k_axis; 1 gives an isotropic lattice with Poisson ratio 1/4.
        diagonal_ratio: f64,
        /// Without the face diagonals the lattice is a mechanism (kept to test that refusal).
        diagonals: bool,
    },
}

impl BondSpec {
    pub fn model_name(&self) -> &'static str {
        match self {
            BondSpec::ParallelBond { .. } => "parallel-bond",
            BondSpec::Central { .. } => "central",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Load {
    /// Total downward force at midspan, split equally over the load balls (N); 0 under
    /// displacement control. For `LoadCase::Torsion` the sum of the couple's force magnitudes
    /// (set by the Model; the scene gives `torque_nm`).
    pub total_force_n: f64,
    /// How the load changes in time; None: the static load `total_force_n`, applied at once.
    pub history: Option<LoadHistory>,
    /// Where the beam is held and loaded (`[load] case`, docs/LOAD_CASES.md).
    pub case: LoadCase,
}

/// The supports and loads of a scene (`[load] case`); `crate::model::loadcase` builds each one's
/// held DOFs, per-ball forces and measured groups, docs/LOAD_CASES.md derives their theory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
#[serde(tag = "case", rename_all = "kebab-case")]
pub enum LoadCase {
    /// Two supports under the end columns, the load on the top balls of the middle column(s):
    /// the paper's test, the default.
    #[default]
    ThreePoint,
    /// The supports of three-point bending, the load in two halves on the top balls of the
    /// columns `load_column` and nx - 1 - `load_column` (a = load_column d from each support);
    /// constant moment between them.
    FourPoint { load_column: usize },
    /// The root column (ix = 0) held in every DOF, the load down on every ball of the tip column
    /// (ix = nx - 1).
    Cantilever,
    /// The column ix = 0 held along x (free across), the load along +x on every ball of the
    /// column ix = nx - 1.
    AxialPull,
    /// The column ix = 0 held in every DOF, a couple `torque_nm` about +x on the column
    /// ix = nx - 1 as tangential forces on its balls.
    Torsion { torque_nm: f64 },
    /// Three-point bending with the load on the top balls of one row `row` of the middle
    /// column(s), `offset_m` from mid-width (+y): bending plus torsion.
    Eccentric { offset_m: f64, row: usize },
}

impl LoadCase {
    /// The names `[load] case` accepts, in the order of the enum.
    pub const NAMES: [&'static str; 6] = [
        "three-point",
        "four-point",
        "cantilever",
        "axial-pull",
        "torsion",
        "eccentric",
    ];

    pub fn name(&self) -> &'static str {
        match self {
            LoadCase::ThreePoint => Self::NAMES[0],
            LoadCase::FourPoint { .. } => Self::NAMES[1],
            LoadCase::Cantilever => Self::NAMES[2],
            LoadCase::AxialPull => Self::NAMES[3],
            LoadCase::Torsion { .. } => Self::NAMES[4],
            LoadCase::Eccentric { .. } => Self::NAMES[5],
        }
    }

    pub fn is_three_point(&self) -> bool {
        matches!(self, LoadCase::ThreePoint)
    }

    /// Whether the midspan deflection and sigma11 are among the case's measures (the bending
    /// cases with midspan supports); Eq. 14's S is three-point bending's alone.
    pub fn has_midspan_measures(&self) -> bool {
        matches!(
            self,
            LoadCase::ThreePoint | LoadCase::FourPoint { .. } | LoadCase::Eccentric { .. }
        )
    }
}

/// A loading history at the load rows (the top-layer balls of the middle column(s)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadHistory {
    pub control: LoadControl,
    /// End when the load rows have moved down this far (m).
    pub final_displacement_m: Option<f64>,
    /// End after this many time steps.
    pub steps: Option<u64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "control", rename_all = "kebab-case")]
pub enum LoadControl {
    /// The total force rises at `rate_n_per_s` (N/s) to `total_force_n`, then stays.
    Force { rate_n_per_s: f64 },
    /// The load rows move down at `rate_m_per_s` (m/s); the load is their reaction.
    Displacement { rate_m_per_s: f64 },
}

/// Bond strengths and the slip model (Potyondy and Cundall 2004 for the parallel bond). A
/// strength left out (None) never breaks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Strength {
    /// Contact bond tensile strength, on the contact bond's normal force (N).
    pub contact_normal_n: Option<f64>,
    /// Contact bond shear strength, on the magnitude of its shear force (N).
    pub contact_shear_n: Option<f64>,
    /// Parallel bond normal strength on sigma = F_n/A + |M_b| Rbar/I (Pa).
    pub parallel_normal_pa: Option<f64>,
    /// Parallel bond shear strength on tau = |F_s|/A + |M_t| Rbar/J (Pa).
    pub parallel_shear_pa: Option<f64>,
    /// Coulomb friction coefficient mu of unbonded contacts (dimensionless).
    pub friction: f64,
}

impl Strength {
    /// Whether any bond can break.
    pub fn can_break(&self) -> bool {
        self.contact_normal_n.is_some()
            || self.contact_shear_n.is_some()
            || self.parallel_normal_pa.is_some()
            || self.parallel_shear_pa.is_some()
    }
}
