//! Closed forms of the load cases beyond three-point bending (docs/LOAD_CASES.md), each in the
//! one function that implements it, on the discrete section's stiffnesses: EI_d and the layer
//! forces of `theory::discrete` (docs/BEAM_THEORY.md), GA_d (its shear stiffness), EA_d and GJ_d
//! of the periodic column (`theory::periodic`).

use crate::model::loadcase::CaseValues;
use crate::model::spec::LoadCase;
use crate::model::Model;
use crate::theory::discrete::{section, DiscreteBeam};
use crate::theory::periodic::{periodic_column, Imposed};
use serde::Serialize;
use std::f64::consts::PI;

/// A load case's theory: the section stiffnesses it uses and the expected value of each measure
/// the case defines (the others None).
#[derive(Debug, Clone, Serialize)]
pub struct CaseTheory {
    pub case: &'static str,
    /// EI_d of the section (N m^2), where the case bends the beam.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bending_stiffness_nm2: Option<f64>,
    /// GA_d (N), where the case shears it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shear_stiffness_n: Option<f64>,
    /// EA_d of the periodic column (N).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axial_stiffness_n: Option<f64>,
    /// GJ_d of the periodic column: the discrete Saint-Venant torsion stiffness (N m^2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torsional_stiffness_nm2: Option<f64>,
    /// The homogenised Saint-Venant value G k b h^3 + the twisting springs (N m^2), shown beside
    /// GJ_d ([`homogenised_torsion_nm2`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub homogenised_torsional_stiffness_nm2: Option<f64>,
    /// Midspan deflection, bottom and top sigma11 (four-point; eccentric: the deflection).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deflection_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma11_bottom_pa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma11_top_pa: Option<f64>,
    /// The case's own measures, expected.
    pub expected: CaseValues,
}

impl CaseTheory {
    /// The theory of `model`'s load case; None for three-point bending (`Theory` is its theory).
    pub fn of(model: &Model) -> Option<CaseTheory> {
        let b = model.beam;
        let d = b.spacing_m;
        let p = model.total_load_n;
        let (nx, ny) = (model.lattice.nx, model.lattice.ny);
        let area = ny as f64 * d * d;
        let bending = || {
            let sec = section(model);
            let db = DiscreteBeam::of(model);
            let nz = sec.layer_force_n_m.len();
            // sigma11 of the bottom and top layers per unit moment (Pa / N m).
            let per_moment = (
                sec.layer_force_n_m[0] / (sec.ei_nm2 * area),
                sec.layer_force_n_m[nz - 1] / (sec.ei_nm2 * area),
            );
            (sec.ei_nm2, db.shear_stiffness_n, per_moment)
        };
        let mut t = CaseTheory {
            case: model.load_case.name(),
            bending_stiffness_nm2: None,
            shear_stiffness_n: None,
            axial_stiffness_n: None,
            torsional_stiffness_nm2: None,
            homogenised_torsional_stiffness_nm2: None,
            deflection_m: None,
            sigma11_bottom_pa: None,
            sigma11_top_pa: None,
            expected: CaseValues::default(),
        };
        let length = (nx - 1) as f64 * d;
        match model.load_case {
            LoadCase::ThreePoint => return None,
            LoadCase::FourPoint { load_column } => {
                let (ei, ga, s) = bending();
                let a = load_column as f64 * d;
                let m = 0.5 * p * a;
                t.bending_stiffness_nm2 = Some(ei);
                t.shear_stiffness_n = Some(ga);
                t.deflection_m = Some(four_point_deflection_m(p, b.span_m, a, ei, ga));
                t.sigma11_bottom_pa = Some(m * s.0);
                t.sigma11_top_pa = Some(m * s.1);
                t.expected.curvature_per_m = Some(m / ei);
            }
            LoadCase::Cantilever => {
                let (ei, ga, s) = bending();
                t.bending_stiffness_nm2 = Some(ei);
                t.shear_stiffness_n = Some(ga);
                t.expected.tip_deflection_m = Some(cantilever_tip_deflection_m(p, length, ei, ga));
                // Hogging moment at the root plane, d/2 from the held column.
                let m = -p * (length - 0.5 * d);
                t.expected.root_sigma11_bottom_pa = Some(m * s.0);
                t.expected.root_sigma11_top_pa = Some(m * s.1);
            }
            LoadCase::AxialPull => {
                let col = periodic_column(model, Imposed::Axial);
                let strain = p / col.stiffness;
                t.axial_stiffness_n = Some(col.stiffness);
                t.expected.elongation_m = Some(strain * length);
                t.expected.axial_strain_m_per_m = Some(strain);
                t.expected.lateral_strain_m_per_m =
                    (ny >= 2).then_some(col.lateral_per_axial * strain);
            }
            LoadCase::Torsion { torque_nm } => {
                let gj = periodic_column(model, Imposed::Twist).stiffness;
                t.torsional_stiffness_nm2 = Some(gj);
                t.homogenised_torsional_stiffness_nm2 = Some(homogenised_torsion_nm2(model));
                t.expected.twist_angle_rad = Some(torque_nm * length / gj);
                t.expected.twist_rate_rad_per_m = Some(torque_nm / gj);
                t.expected.torque_nm = Some(torque_nm);
            }
            LoadCase::Eccentric { offset_m, .. } => {
                let gj = periodic_column(model, Imposed::Twist).stiffness;
                t.torsional_stiffness_nm2 = Some(gj);
                t.homogenised_torsional_stiffness_nm2 = Some(homogenised_torsion_nm2(model));
                t.deflection_m = Some(DiscreteBeam::of(model).deflection_m);
                // The nearest loaded column's distance from its support column.
                let a = ((nx - 1) / 2) as f64 * d;
                t.expected.twist_angle_rad = Some(eccentric_twist_rad(-p * offset_m, a, gj));
            }
        }
        Some(t)
    }
}

/// Four-point bending, two loads P/2 at a from each support of span l: midspan deflection
/// (P/2) a (3 l^2 - 4 a^2) / (24 EI) + (P/2) a / GA (m). Bending: Roark's Formulas for Stress
/// and Strain (7th ed.), Table 8.1 case 1e (a load W at a from one support, deflection at
/// midspan W a (3 l^2 - 4 a^2) / (48 EI), doubled for the two loads); shear: the shear force P/2
/// over the two outer spans of length a, none between the loads (Timoshenko's shear
/// deflection, int V / GA dx).
pub fn four_point_deflection_m(load_n: f64, span_m: f64, a_m: f64, ei: f64, ga: f64) -> f64 {
    0.5 * load_n * a_m * (3.0 * span_m * span_m - 4.0 * a_m * a_m) / (24.0 * ei)
        + 0.5 * load_n * a_m / ga
}

/// Cantilever of length L under a tip load P: P L^3 / (3 EI) + P L / GA (m). Bending: Roark
/// (7th ed.), Table 8.1 case 1a; shear: Timoshenko's term with the shear force P over L (the
/// case Itasca's PFC documentation verifies its parallel bond against).
pub fn cantilever_tip_deflection_m(load_n: f64, length_m: f64, ei: f64, ga: f64) -> f64 {
    load_n * length_m.powi(3) / (3.0 * ei) + load_n * length_m / ga
}

/// Twist of the loaded section of a beam whose end sections are held against twist, under a
/// torque T at midspan (or T/2 at each of the two middle columns): each half carries T/2 over the
/// distance a from its support to the (nearest) load, theta = (T/2) a / GJ (rad) (Saint-Venant,
/// uniform torsion between the sections; Timoshenko & Goodier, Theory of Elasticity, ch. 10).
pub fn eccentric_twist_rad(torque_nm: f64, a_m: f64, gj: f64) -> f64 {
    0.5 * torque_nm * a_m / gj
}

/// The homogenised Saint-Venant torsion stiffness of the section b x h: G k(b/h) b h^3 with
/// k = (1/3) [1 - (192/pi^5)(h/b) sum_{n odd} tanh(n pi b / (2h)) / n^5] (b >= h; Timoshenko &
/// Goodier, Theory of Elasticity, 3rd ed., section 109, Eq. (167)), G the lattice's homogenised
/// G_xz, plus the parallel bond's twisting springs, KT d for each x-bond across a section (N m^2).
/// Only shown: it homogenises G over a section a few balls across, and the exact discrete value
/// is the periodic column's (docs/LOAD_CASES.md compares them).
pub fn homogenised_torsion_nm2(model: &Model) -> f64 {
    let b = model.beam;
    let (wide, thin) = if b.width_m >= b.height_m {
        (b.width_m, b.height_m)
    } else {
        (b.height_m, b.width_m)
    };
    let mut sum = 0.0;
    for k in 0..50 {
        let n = (2 * k + 1) as f64;
        sum += (n * PI * wide / (2.0 * thin)).tanh() / n.powi(5);
    }
    let kappa = (1.0 - 192.0 / PI.powi(5) * thin / wide * sum) / 3.0;
    let springs: f64 = crate::theory::twisting_rigidity_nm2(model);
    model.homogenised.g_pa * kappa * wide * thin.powi(3) + springs
}
