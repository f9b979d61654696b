//! Measures read off any engine's raw answer by one piece of code: midspan deflection, sigma11 per
//! layer at the midspan section, S by Eq. 14, support reactions, profiles for the plots, and a
//! per-ball stress for the field output; `sensitivity`: how far a residual can move each measure;
//! `power`: how far an error in a stiffness family or the load would move each measure.

pub mod loadcase;
pub mod power;
pub mod sensitivity;

use crate::model::law::{self, BondForce};
use crate::model::Model;
use crate::result::RunResult;
use crate::theory::Theory;
use serde::{Deserialize, Serialize};

/// A measure a suite holds to a tolerance, by the name it uses (`deflection`, `sigma11_bottom`,
/// `sigma11_top`, `stiffness_eq14`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// Midspan deflection (m).
    Deflection,
    /// sigma11 of the bottom layer at midspan (Pa).
    Sigma11Bottom,
    /// sigma11 of the top layer at midspan (Pa).
    Sigma11Top,
    /// S of Eq. 14 from the deflection (Pa).
    StiffnessEq14,
    /// The load cases' own measures (docs/LOAD_CASES.md, `loadcase`), held where the case
    /// defines them: the cantilever's tip deflection (m) and root sigma11 (Pa), the four-point
    /// curvature (1/m), the axial pull's elongation (m), axial and lateral strain, the twist
    /// angle (rad), twist rate (rad/m) and torque (N m).
    TipDeflection,
    RootSigma11Bottom,
    RootSigma11Top,
    Curvature,
    Elongation,
    AxialStrain,
    LateralStrain,
    TwistAngle,
    TwistRate,
    Torque,
}

impl Measure {
    pub const ALL: [Measure; 4] = [
        Measure::Deflection,
        Measure::Sigma11Bottom,
        Measure::Sigma11Top,
        Measure::StiffnessEq14,
    ];

    /// The load cases' measures, in `CaseValues::named`'s order.
    pub const CASE: [Measure; 10] = [
        Measure::TipDeflection,
        Measure::RootSigma11Bottom,
        Measure::RootSigma11Top,
        Measure::Curvature,
        Measure::Elongation,
        Measure::AxialStrain,
        Measure::LateralStrain,
        Measure::TwistAngle,
        Measure::TwistRate,
        Measure::Torque,
    ];

    /// Three-point bending's measures, then the load cases'.
    pub fn every() -> impl Iterator<Item = Measure> {
        Measure::ALL.into_iter().chain(Measure::CASE)
    }

    pub fn name(self) -> &'static str {
        match self {
            Measure::Deflection => "deflection",
            Measure::Sigma11Bottom => "sigma11_bottom",
            Measure::Sigma11Top => "sigma11_top",
            Measure::StiffnessEq14 => "stiffness_eq14",
            Measure::TipDeflection => "tip_deflection",
            Measure::RootSigma11Bottom => "root_sigma11_bottom",
            Measure::RootSigma11Top => "root_sigma11_top",
            Measure::Curvature => "curvature",
            Measure::Elongation => "elongation",
            Measure::AxialStrain => "axial_strain",
            Measure::LateralStrain => "lateral_strain",
            Measure::TwistAngle => "twist_angle",
            Measure::TwistRate => "twist_rate",
            Measure::Torque => "torque",
        }
    }

    pub fn parse(name: &str) -> Option<Measure> {
        Measure::every().find(|m| m.name() == name)
    }

    /// The names, for error messages.
    pub fn names() -> String {
        Measure::every()
            .map(Measure::name)
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// A load case's measure in `v` (None for three-point bending's measures).
    pub fn of_case(self, v: &crate::model::loadcase::CaseValues) -> Option<f64> {
        let k = Measure::CASE.iter().position(|&m| m == self)?;
        v.named()[k].1
    }
}

/// One value per measure, where it has one (a relative change, a sensitivity, a bound).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PerMeasure {
    pub deflection: Option<f64>,
    pub sigma11_bottom: Option<f64>,
    pub sigma11_top: Option<f64>,
    pub stiffness_eq14: Option<f64>,
    /// The load case's measures (`Measure::CASE`); empty, and not written, for three-point
    /// bending.
    #[serde(
        default,
        skip_serializing_if = "crate::model::loadcase::CaseValues::is_empty"
    )]
    pub case: crate::model::loadcase::CaseValues,
}

impl PerMeasure {
    /// The value of a measure.
    pub fn of_measure(&self, m: Measure) -> Option<f64> {
        match m {
            Measure::Deflection => self.deflection,
            Measure::Sigma11Bottom => self.sigma11_bottom,
            Measure::Sigma11Top => self.sigma11_top,
            Measure::StiffnessEq14 => self.stiffness_eq14,
            m => m.of_case(&self.case),
        }
    }

    /// The values in `Measure::ALL`'s order.
    pub fn values(&self) -> [Option<f64>; 4] {
        Measure::ALL.map(|m| self.of_measure(m))
    }
}

impl std::fmt::Display for Measure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Measures {
    /// Mean downward displacement of the bottom-layer balls of the middle column(s) (m).
    pub deflection_m: f64,
    /// Per layer, bottom layer first (Pa, tension positive).
    pub sigma11_layers_pa: Vec<f64>,
    pub sigma11_bottom_pa: f64,
    pub sigma11_top_pa: f64,
    /// Eq. 14 with the measured deflection (Pa).
    pub stiffness_eq14_pa: f64,
    /// Vertical support reactions, upward positive (N): left row, right row.
    pub reaction_left_n: f64,
    pub reaction_right_n: f64,
    /// Mean downward displacement of the bottom layer, per column: (x in m, deflection in m).
    pub deflection_profile: Vec<(f64, f64)>,
    /// Layer heights above the beam's mid-plane (m), matching `sigma11_layers_pa`.
    pub layer_z_m: Vec<f64>,
    /// The load case's own measures (`loadcase`; all None for three-point bending).
    pub case: loadcase::CaseMeasures,
    /// The load case's own quantity along the span (twist or axial displacement; None for the
    /// bending cases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub case_profile: Option<loadcase::CaseProfile>,
}

impl Measures {
    pub fn of(model: &Model, result: &RunResult) -> Measures {
        let u = &result.displacement_m;
        let deflection_m = midspan_deflection_m(model, u);
        let sigma11_layers_pa = sigma11_layers(model, &result.bond_forces);
        let theory = Theory::of(model);
        let (fsum, _) = law::particle_loads(model, &result.bond_forces);
        let nx = model.lattice.nx;
        let (mut left, mut right) = (0.0, 0.0);
        for &p in &model.groups.supports {
            // The support holds the ball: reaction = -(bond forces on it), no external load there.
            let r = -fsum[p][2];
            if model.particles[p].grid[0] == 0 {
                left += r;
            } else if model.particles[p].grid[0] == nx - 1 {
                right += r;
            }
        }
        let d = model.lattice.spacing_m;
        let mut sum = vec![0.0; nx];
        let mut count = vec![0usize; nx];
        for (p, part) in model.particles.iter().enumerate() {
            if part.grid[2] == 0 {
                sum[part.grid[0]] -= u[p][2];
                count[part.grid[0]] += 1;
            }
        }
        let deflection_profile = (0..nx)
            .map(|ix| ((ix as f64 + 0.5) * d, sum[ix] / count[ix].max(1) as f64))
            .collect();
        let nz = model.lattice.nz;
        let layer_z_m = (0..nz)
            .map(|k| (k as f64 - (nz as f64 - 1.0) / 2.0) * d)
            .collect();
        Measures {
            deflection_m,
            sigma11_bottom_pa: sigma11_layers_pa[0],
            sigma11_top_pa: sigma11_layers_pa[nz - 1],
            sigma11_layers_pa,
            stiffness_eq14_pa: theory.stiffness_eq14_pa(deflection_m),
            reaction_left_n: left,
            reaction_right_n: right,
            deflection_profile,
            layer_z_m,
            case: loadcase::CaseMeasures::of(model, result),
            case_profile: loadcase::CaseProfile::of(model, u),
        }
    }
}

/// Mean downward displacement of the bottom-layer balls of the middle column(s) (m).
pub fn midspan_deflection_m(model: &Model, displacement_m: &[[f64; 3]]) -> f64 {
    -model
        .groups
        .deflection
        .iter()
        .map(|&p| displacement_m[p][2])
        .sum::<f64>()
        / model.groups.deflection.len() as f64
}

/// sigma11 per layer at midspan: x-force the left part exerts across the plane through each layer's
/// bonds, over the layer's area ny d^2 (tension positive).
pub fn sigma11_layers(model: &Model, forces: &[BondForce]) -> Vec<f64> {
    sigma11_layers_of(model, &model.groups.section, forces)
}

/// sigma11 per layer across the planes of `section` (as [`sigma11_layers`] at midspan).
pub fn sigma11_layers_of(
    model: &Model,
    section: &[crate::model::SectionBond],
    forces: &[BondForce],
) -> Vec<f64> {
    let nz = model.lattice.nz;
    let d = model.lattice.spacing_m;
    let area = model.lattice.ny as f64 * d * d;
    let mut layer = vec![0.0; nz];
    for s in section {
        let b = &model.bonds[s.bond];
        // The force on the left ball points right (+x) when the bond is in tension.
        let f_left_x = if s.left == b.i {
            forces[s.bond].force_on_i_n[0]
        } else {
            -forces[s.bond].force_on_i_n[0]
        };
        for (k, w) in s.shares {
            layer[k] += w * f_left_x;
        }
    }
    layer.iter().map(|f| f / area).collect()
}

/// Per-ball stress tensor (Pa) from its bonds: sigma = (1/V) sum sym(l_c (x) f_c), with l_c the
/// half bond vector and V = d^3 the ball's lattice cell. Order: xx, yy, zz, xy, yz, xz.
pub fn ball_stress(model: &Model, forces: &[BondForce]) -> Vec<[f64; 6]> {
    let d = model.lattice.spacing_m;
    let v = d * d * d;
    let mut s = vec![[0.0; 6]; model.particles.len()];
    for (b, f) in model.bonds.iter().zip(forces) {
        let n = model.bond_normal(b);
        let l = 0.5 * b.rest_length_m;
        let fi = f.force_on_i_n;
        // (l n) (x) F_i, the same for both balls (branch and force both flip for j).
        let t = [
            l * n[0] * fi[0],
            l * n[1] * fi[1],
            l * n[2] * fi[2],
            0.5 * l * (n[0] * fi[1] + n[1] * fi[0]),
            0.5 * l * (n[1] * fi[2] + n[2] * fi[1]),
            0.5 * l * (n[0] * fi[2] + n[2] * fi[0]),
        ];
        for p in [b.i, b.j] {
            for k in 0..6 {
                s[p][k] += t[k] / v;
            }
        }
    }
    s
}
