//! How far an error in one term of the model would move each measure: the relative sensitivity
//! of every measure to each stiffness family and to the load, by one adjoint solve per measure
//! on the exact factorization.
//!
//! In small strain K(p) u = f, with K = sum over bonds of the bond matrices, each linear in the
//! bond's kn, ks, kb, kt (`model::law::bond_stiffness_matrix`). Scaling one family's term by p
//! (p = 1 the model) gives dK/dp = K_F, the stiffness of that term of the family's bonds alone.
//! A measure m = g(p) . u (its gradient g as `sensitivity` builds it; g depends on p only for
//! sigma11, which reads the section bonds' own forces) then moves by
//!   dm/dp = (dg/dp) . u - z . K_F u,   z = K^-1 g,
//! one adjoint solve per measure, the same z for every family. The relative sensitivity is
//! (dm/dp) / m: a relative error e in the term moves the measure by about e (dm/dp) / m.
//! The load enters linearly: every measure moves with it by 1, except S of Eq. 14, which divides
//! the nominal load by the deflection and so moves by -1; a stiffness family moves S of Eq. 14
//! by minus what it moves the deflection. A load case's measures that are linear in the
//! displacements alone (tip deflection, curvature, elongation, strains, twist) have a gradient
//! free of the stiffness: dm/dp = -z . K_F u; root sigma11 and the torque have none here.

use super::sensitivity::{deflection_gradient, sigma11_gradient, Gradient};
use super::{Measure, PerMeasure};
use crate::error::Result;
use crate::model::lattice::BondKind;
use crate::model::law::{self, bond_stiffness_matrix, BondForce};
use crate::model::loadcase::CaseValues;
use crate::model::stiffness::BondStiffness;
use crate::model::{Bond, BondModel, Model};
use crate::solver::implicit::{load_forces, Factored};
use serde::{Deserialize, Serialize};

/// A term of the model an engine could get wrong: one stiffness family, or the load.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Term {
    /// KN of every bond (parallel bond).
    Normal,
    /// KS of every bond (parallel bond).
    Shear,
    /// KB of every bond (parallel bond).
    Bending,
    /// KT of every bond (parallel bond).
    Twisting,
    /// kn of the springs between axis neighbours (central lattice).
    Axis,
    /// kn of the face-diagonal springs (central lattice).
    Diagonal,
    /// The total load.
    Load,
}

impl Term {
    pub const ALL: [Term; 7] = [
        Term::Normal,
        Term::Shear,
        Term::Bending,
        Term::Twisting,
        Term::Axis,
        Term::Diagonal,
        Term::Load,
    ];

    /// The terms a model of `bond_model` has, stiffness families first.
    pub fn of_model(bond_model: BondModel) -> &'static [Term] {
        match bond_model {
            BondModel::ParallelBond => &[
                Term::Normal,
                Term::Shear,
                Term::Bending,
                Term::Twisting,
                Term::Load,
            ],
            BondModel::Central => &[Term::Axis, Term::Diagonal, Term::Load],
        }
    }

    /// The name a fault or a table uses.
    pub fn key(self) -> &'static str {
        match self {
            Term::Normal => "normal",
            Term::Shear => "shear",
            Term::Bending => "bending",
            Term::Twisting => "twisting",
            Term::Axis => "axis",
            Term::Diagonal => "diagonal",
            Term::Load => "load",
        }
    }

    pub fn parse(key: &str) -> Option<Term> {
        Term::ALL.into_iter().find(|t| t.key() == key)
    }

    /// What the term is, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Term::Normal => "normal stiffness KN",
            Term::Shear => "shear stiffness KS",
            Term::Bending => "bending stiffness KB",
            Term::Twisting => "twisting stiffness KT",
            Term::Axis => "axis spring stiffness",
            Term::Diagonal => "diagonal spring stiffness",
            Term::Load => "load",
        }
    }

    /// The part of bond `b`'s stiffness this term scales (None: the bond is not in the term's
    /// family, or the term is the load).
    pub fn part_of(self, b: &Bond) -> Option<BondStiffness> {
        let k = &b.stiffness;
        let only = |kn, ks, kb, kt| BondStiffness {
            kn_n_per_m: kn,
            ks_n_per_m: ks,
            kb_nm_per_rad: kb,
            kt_nm_per_rad: kt,
        };
        match self {
            Term::Normal => Some(only(k.kn_n_per_m, 0.0, 0.0, 0.0)),
            Term::Shear => Some(only(0.0, k.ks_n_per_m, 0.0, 0.0)),
            Term::Bending => Some(only(0.0, 0.0, k.kb_nm_per_rad, 0.0)),
            Term::Twisting => Some(only(0.0, 0.0, 0.0, k.kt_nm_per_rad)),
            Term::Axis => (b.kind == BondKind::Axis).then(|| only(k.kn_n_per_m, 0.0, 0.0, 0.0)),
            Term::Diagonal => {
                (b.kind == BondKind::FaceDiagonal).then(|| only(k.kn_n_per_m, 0.0, 0.0, 0.0))
            }
            Term::Load => None,
        }
    }
}

/// `model` with `term` multiplied by `factor` (the stiffness of the family's bonds, or every
/// load): the model an engine that got the term wrong by factor - 1 would solve.
pub fn with_term_scaled(model: &Model, term: Term, factor: f64) -> Model {
    if term == Term::Load {
        return model.with_load_scale(factor);
    }
    let mut m = model.clone();
    for b in &mut m.bonds {
        if let Some(part) = term.part_of(b) {
            let add = part.scaled(factor - 1.0);
            let k = &mut b.stiffness;
            k.kn_n_per_m += add.kn_n_per_m;
            k.ks_n_per_m += add.ks_n_per_m;
            k.kb_nm_per_rad += add.kb_nm_per_rad;
            k.kt_nm_per_rad += add.kt_nm_per_rad;
        }
    }
    m
}

/// Per measure, (dm/m) / (dp/p) of one term (None where the measure is zero at this load).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TermSensitivity {
    pub term: Term,
    #[serde(flatten)]
    pub relative: PerMeasure,
}

/// The relative sensitivity of every measure to every term of `model` (`Term::of_model`), at
/// its load: one factorization, the static answer, and one adjoint solve per measure; S of
/// Eq. 14 (nominal load over the deflection) moves by minus the deflection's sensitivity.
pub fn sensitivities(model: &Model) -> Result<Vec<TermSensitivity>> {
    Ok(sensitivities_factored(model, &Factored::new(model)?))
}

/// As [`sensitivities`], on a factorization of the model already made (the one the residual
/// bounds of `sensitivity` use).
pub fn sensitivities_factored(model: &Model, factored: &Factored) -> Vec<TermSensitivity> {
    let rotations = model.dofs_per_particle() == 6;
    let f = load_forces(model, 1.0);
    let (u, rot) = factored.solve_forces(model, &f, None, 1.0);
    let forces = law::bond_forces(model, &u, rot.as_deref());
    let layers = super::sigma11_layers(model, &forces);
    let top = layers.len() - 1;
    let deflection = super::midspan_deflection_m(model, &u);
    let adjoint = |g: &Gradient| factored.solve_forces(model, &g.force, Some(&g.moment), 1.0);
    // (value, adjoint, sigma11 layer whose section forces depend on the stiffness)
    let measures = [
        (deflection, adjoint(&deflection_gradient(model)), None),
        (
            layers[0],
            adjoint(&sigma11_gradient(model, 0, rotations)),
            Some(0),
        ),
        (
            layers[top],
            adjoint(&sigma11_gradient(model, top, rotations)),
            Some(top),
        ),
    ];
    let state = State {
        u: &u,
        rot: rot.as_deref(),
    };
    // The load case's measures linear in the displacements alone (`loadcase::
    // displacement_gradient`): their gradient has no stiffness in it, so dm/dp = -z . K_F u.
    let case: Vec<Option<(f64, Adjoint)>> = Measure::CASE
        .iter()
        .map(|&m| {
            let force = super::loadcase::displacement_gradient(model, m)?;
            let value: f64 = force.iter().zip(&u).map(|(g, x)| law::dot(*g, *x)).sum();
            let g = Gradient {
                moment: vec![[0.0; 3]; force.len()],
                force,
            };
            (value != 0.0 && value.is_finite()).then(|| (value, adjoint(&g)))
        })
        .collect();
    let mut out = Vec::new();
    for &term in Term::of_model(model.bond_model) {
        let rel: Vec<Option<f64>> = measures
            .iter()
            .map(|(value, (z, zr), layer)| {
                if *value == 0.0 || !value.is_finite() {
                    return None;
                }
                if term == Term::Load {
                    return Some(1.0);
                }
                let adj = State {
                    u: z,
                    rot: zr.as_deref(),
                };
                let direct = layer.map_or(0.0, |k| section_term(model, term, &state, k));
                let coupled = energy_product(model, term, &adj, &state);
                Some((direct - coupled) / value)
            })
            .collect();
        let eq14 = if term == Term::Load {
            rel[0].map(|_| -1.0)
        } else {
            rel[0].map(|d| -d)
        };
        let mut case_rel = CaseValues::default();
        case_rel.set_named(
            &case
                .iter()
                .map(|c| {
                    let (value, (z, zr)) = c.as_ref()?;
                    if term == Term::Load {
                        return Some(1.0);
                    }
                    let adj = State {
                        u: z,
                        rot: zr.as_deref(),
                    };
                    Some(-energy_product(model, term, &adj, &state) / value)
                })
                .collect::<Vec<_>>(),
        );
        out.push(TermSensitivity {
            term,
            relative: PerMeasure {
                case: case_rel,
                deflection: rel[0],
                sigma11_bottom: rel[1],
                sigma11_top: rel[2],
                stiffness_eq14: eq14,
            },
        });
    }
    out
}

/// An adjoint solve's answer: z for the displacements, and for the rotations where the model has
/// them.
type Adjoint = (Vec<[f64; 3]>, Option<Vec<[f64; 3]>>);

/// Displacements and rotations (None for 3-DOF models) of every particle.
struct State<'a> {
    u: &'a [[f64; 3]],
    rot: Option<&'a [[f64; 3]]>,
}

impl State<'_> {
    /// The bond's DOFs in the layout of `bond_stiffness_matrix`.
    fn dofs_of(&self, b: &Bond) -> [f64; 12] {
        let mut q = [0.0; 12];
        match self.rot {
            Some(r) => {
                q[0..3].copy_from_slice(&self.u[b.i]);
                q[3..6].copy_from_slice(&r[b.i]);
                q[6..9].copy_from_slice(&self.u[b.j]);
                q[9..12].copy_from_slice(&r[b.j]);
            }
            None => {
                q[0..3].copy_from_slice(&self.u[b.i]);
                q[3..6].copy_from_slice(&self.u[b.j]);
            }
        }
        q
    }
}

/// z . K_F u: the bilinear form of the term's part of the family's bonds.
fn energy_product(model: &Model, term: Term, z: &State, u: &State) -> f64 {
    let dofs = model.dofs_per_particle();
    model
        .bonds
        .iter()
        .filter_map(|b| {
            let part = term.part_of(b)?;
            let k = bond_stiffness_matrix(
                model,
                &Bond {
                    stiffness: part,
                    ..*b
                },
                dofs,
            );
            let (qz, qu) = (z.dofs_of(b), u.dofs_of(b));
            let mut s = 0.0;
            for r in 0..12 {
                let row: f64 = (0..12).map(|c| k[r][c] * qu[c]).sum();
                s += qz[r] * row;
            }
            Some(s)
        })
        .sum()
}

/// (dg/dp) . u of sigma11 in `layer`: the layer's stress from the term's part of the section
/// bonds' forces alone (sigma11 is linear in them).
fn section_term(model: &Model, term: Term, u: &State, layer: usize) -> f64 {
    let mut forces = vec![BondForce::default(); model.bonds.len()];
    for s in &model.groups.section {
        let b = &model.bonds[s.bond];
        if let Some(part) = term.part_of(b) {
            forces[s.bond] = law::bond_force(
                model,
                &Bond {
                    stiffness: part,
                    ..*b
                },
                u.u,
                u.rot,
            );
        }
    }
    super::sigma11_layers(model, &forces)[layer]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;
    use crate::solver::implicit::solve_with;

    fn beam(bond: &str, nx: usize, ny: usize, nz: usize) -> Model {
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.001\n[material]\n\
                 youngs_modulus_pa = 1e8\n[bond]\n{bond}\n[load]\ntotal_force_n = 0.01\n"
            ),
            "test",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    /// The measures of the exact small-strain solve of `solved`, without symmetry reduction,
    /// read as bbr-dem reads every engine's answer: on the case's model `m` (S of Eq. 14 with
    /// its nominal load).
    fn measures(m: &Model, solved: &Model) -> [f64; 4] {
        let r = solve_with(solved, false).unwrap();
        let x = crate::measure::Measures::of(m, &r);
        [
            x.deflection_m,
            x.sigma11_bottom_pa,
            x.sigma11_top_pa,
            x.stiffness_eq14_pa,
        ]
    }

    /// Every sensitivity against the central difference of the exact solve with the term
    /// scaled by 1 -+ h (its error is h^2 of the third derivative, ~1e-8 here).
    #[test]
    fn sensitivities_are_the_derivatives_of_the_exact_solve() {
        for (bond, nx, ny, nz) in [
            ("model = \"central\"", 12, 3, 3),
            ("model = \"parallel-bond\"\nalpha = 1.0", 13, 2, 4),
        ] {
            let m = beam(bond, nx, ny, nz);
            let base = measures(&m, &m);
            let h = 1e-4;
            for s in sensitivities(&m).unwrap() {
                let up = measures(&m, &with_term_scaled(&m, s.term, 1.0 + h));
                let down = measures(&m, &with_term_scaled(&m, s.term, 1.0 - h));
                let adjoint = s.relative.values();
                for k in 0..4 {
                    let fd = (up[k] - down[k]) / (2.0 * h) / base[k];
                    let a = adjoint[k].unwrap();
                    assert!(
                        (a - fd).abs() <= 1e-6 * fd.abs().max(1e-3),
                        "{bond} {:?} measure {k}: adjoint {a:e}, finite difference {fd:e}",
                        s.term
                    );
                }
            }
        }
    }

    /// The load cases' measures: each sensitivity against the central difference of the exact
    /// solve's case measures (read as every engine's are) with the term scaled by 1 -+ h.
    #[test]
    fn case_sensitivities_are_the_derivatives_of_the_exact_solve() {
        let load = |case: &str| {
            format!(
                "[lattice]\nnx = 11\nny = 3\nnz = 3\nspacing_m = 0.001\n[material]\n\
                 youngs_modulus_pa = 1e8\n[bond]\nmodel = \"parallel-bond\"\nalpha = 1.0\n\
                 [load]\n{case}\n"
            )
        };
        for text in [
            load("case = \"eccentric\"\noffset_m = 0.001\ntotal_force_n = 0.01"),
            load("case = \"torsion\"\ntorque_nm = 1e-5"),
            load("case = \"cantilever\"\ntotal_force_n = 0.01"),
            load("case = \"four-point\"\nload_spacing_m = 0.004\ntotal_force_n = 0.01"),
        ] {
            let m = Model::from_scene(&Scene::from_toml(&text, "test").unwrap()).unwrap();
            let case = |solved: &Model| {
                let r = solve_with(solved, false).unwrap();
                CaseValues::of(&m, &r).named().map(|(_, v)| v)
            };
            let base = case(&m);
            let h = 1e-4;
            let mut checked = 0;
            for s in sensitivities(&m).unwrap() {
                let up = case(&with_term_scaled(&m, s.term, 1.0 + h));
                let down = case(&with_term_scaled(&m, s.term, 1.0 - h));
                for (k, name) in Measure::CASE.iter().enumerate() {
                    let Some(a) = name.of_case(&s.relative.case) else {
                        continue;
                    };
                    let fd = (up[k].unwrap() - down[k].unwrap()) / (2.0 * h) / base[k].unwrap();
                    assert!(
                        (a - fd).abs() <= 1e-6 * fd.abs().max(1e-3),
                        "{text}: {:?} {name}: adjoint {a:e}, finite difference {fd:e}",
                        s.term
                    );
                    checked += 1;
                }
            }
            assert!(checked >= 5, "{text}: only {checked} sensitivities");
        }
    }

    /// Scaling every stiffness by s divides every displacement by s and leaves every force:
    /// the families' sensitivities sum to -1 for the deflection and to 0 for sigma11.
    #[test]
    fn the_families_add_up_to_a_uniform_stiffness_change() {
        for bond in [
            "model = \"central\"",
            "model = \"parallel-bond\"\nalpha = 1.0",
        ] {
            let m = beam(bond, 12, 3, 3);
            let s = sensitivities(&m).unwrap();
            let sum = |f: fn(&PerMeasure) -> Option<f64>| -> f64 {
                s.iter()
                    .filter(|t| t.term != Term::Load)
                    .map(|t| f(&t.relative).unwrap())
                    .sum()
            };
            assert!((sum(|t| t.deflection) + 1.0).abs() < 1e-9, "{bond}");
            assert!(sum(|t| t.sigma11_bottom).abs() < 1e-9, "{bond}");
            assert!(sum(|t| t.sigma11_top).abs() < 1e-9, "{bond}");
            let load = s.iter().find(|t| t.term == Term::Load).unwrap();
            assert_eq!(load.relative.deflection, Some(1.0));
            assert_eq!(load.relative.stiffness_eq14, Some(-1.0));
        }
    }

    /// A beam uniform across its width leaves every twisting spring unstrained (no rotation
    /// about a bond's own axis): the measures cannot see KT.
    #[test]
    fn the_twisting_stiffness_is_invisible_in_a_width_uniform_beam() {
        let m = beam("model = \"parallel-bond\"\nalpha = 1.0", 12, 3, 3);
        let s = sensitivities(&m).unwrap();
        let kt = s.iter().find(|t| t.term == Term::Twisting).unwrap();
        for v in [
            kt.relative.deflection,
            kt.relative.sigma11_bottom,
            kt.relative.sigma11_top,
        ] {
            assert!(v.unwrap().abs() < 1e-12, "{kt:?}");
        }
    }
}
