//! What a planted fault should do to each measure, from the Model alone: the exact small-strain
//! solve of the Model the faulty code would be solving (the same fault applied to the Model, the
//! same target picked by `beam`), read as bbr-dem reads that engine's answer, against the solve
//! of the Model itself. Then what the verdict must be, given how far the untouched run already
//! was from its reference and the tolerance it was held to.

use super::beam::{bond_fault, model_excluded, model_geometry, Geometry};
use super::plant::Family;
use super::Fault;
use crate::measure::power::{with_term_scaled, Term};
use crate::measure::{Measure, Measures, PerMeasure};
use crate::model::loadcase::CaseValues;
use crate::model::{law, Model};
use crate::solver::implicit::solve_with;
use serde::{Deserialize, Serialize};

/// A relative change this small is no change: the fault cannot move a measure.
pub const INVISIBLE: f64 = 1e-10;

/// The share of a tolerance kept as a margin for run-to-run noise between the untouched and the
/// faulty run (YADE's stall test stops at slightly different residuals from run to run).
pub const MARGIN: f64 = 0.1;

/// Relative changes of the four measures.
pub type Changes = PerMeasure;

fn between(base: &Read, moved: &Read) -> Changes {
    let rel = |k: usize| (base.0[k] != 0.0).then(|| (moved.0[k] - base.0[k]) / base.0[k]);
    let (b, m) = (base.1.named(), moved.1.named());
    let mut case = CaseValues::default();
    let changes: Vec<Option<f64>> = (0..b.len())
        .map(|k| match (b[k].1, m[k].1) {
            (Some(x), Some(y)) if x != 0.0 => Some((y - x) / x),
            _ => None,
        })
        .collect();
    case.set_named(&changes);
    Changes {
        deflection: rel(0),
        sigma11_bottom: rel(1),
        sigma11_top: rel(2),
        stiffness_eq14: rel(3),
        case,
    }
}

fn largest(c: &Changes) -> f64 {
    c.values()
        .iter()
        .chain(c.case.named().iter().map(|(_, v)| v))
        .flatten()
        .fold(0.0f64, |a, v| a.max(v.abs()))
}

/// The four midspan measures (0 where the load case does not define them: no change is read
/// off them) and the load case's own.
type Read = ([f64; 4], CaseValues);

/// What a fault should do, before the verdicts are read.
// Changes carries the load case's measures too (248 bytes); an Effect is made once per fault,
// case and engine, so its size costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// The measures move by these changes; `target` the particles the fault picks (if any).
    Changes(Changes, Vec<usize>),
    /// It must fail whatever the numbers (a run stopped far from the static answer).
    Fails(String),
    /// It cannot change the answer, by construction.
    Invisible(String),
    /// The case's model or the engine has no such term or target.
    NotApplicable(String),
}

/// The four measures of a small-strain solve of `solved`, read on the case's `model` as bbr-dem
/// reads `family`'s answer (bond forces the code's own, or recomputed from the displacements).
fn measures(model: &Model, solved: &Model, family: Family) -> crate::Result<Read> {
    let mut r = solve_with(solved, false)?;
    if family.forces_from_displacements() {
        r.bond_forces = law::bond_forces(model, &r.displacement_m, r.rotation_rad.as_deref());
    }
    let x = Measures::of(model, &r);
    let lc = model.load_case;
    let mid = |v: f64| if lc.has_midspan_measures() { v } else { 0.0 };
    Ok((
        [
            mid(x.deflection_m),
            mid(x.sigma11_bottom_pa),
            mid(x.sigma11_top_pa),
            if lc.is_three_point() {
                x.stiffness_eq14_pa
            } else {
                0.0
            },
        ],
        x.case,
    ))
}

/// What `fault`, planted in `family`'s files, should do on the case's `model`.
pub fn effect(fault: &Fault, family: Family, model: &Model) -> crate::Result<Effect> {
    let (positions, pairs) = model_geometry(model);
    let g = Geometry {
        positions: &positions,
        bonds: &pairs,
    };
    let mut target = Vec::new();
    let faulty: Model = match fault {
        Fault::None => return Ok(Effect::Changes(Changes::default(), target)),
        Fault::Stiffness { terms } => {
            let have = Term::of_model(model.bond_model);
            let mine: Vec<&(Term, f64)> = terms.iter().filter(|(t, _)| have.contains(t)).collect();
            if mine.is_empty() {
                return Ok(Effect::NotApplicable(format!(
                    "the {} model has none of these families",
                    model.bond_model.name()
                )));
            }
            mine.iter()
                .fold(model.clone(), |m, (t, e)| with_term_scaled(&m, *t, 1.0 + e))
        }
        Fault::Load { relative } => with_term_scaled(model, Term::Load, 1.0 + relative),
        Fault::RemoveBond | Fault::HalveBond { .. } => {
            let (which, factor) = bond_fault(fault);
            let Some(k) = g.pick_bond(which) else {
                return Ok(Effect::NotApplicable(format!(
                    "the beam has no {which:?} bond"
                )));
            };
            let mut m = model.clone();
            m.bonds[k].stiffness = m.bonds[k].stiffness.scaled(factor);
            target = vec![pairs[k].0, pairs[k].1];
            m
        }
        Fault::FreeSupport => {
            let held: Vec<bool> = model.fixed.iter().map(|f| f[2]).collect();
            let Some(p) = g.pick_support(&held) else {
                return Ok(Effect::NotApplicable("no support ball".into()));
            };
            let mut m = model.clone();
            m.fixed[p][2] = false;
            target = vec![p];
            m
        }
        Fault::Displacements { relative } => {
            let forces = if family.forces_from_displacements() {
                Some(*relative)
            } else {
                Some(0.0)
            };
            return Ok(Effect::Changes(
                Changes {
                    deflection: Some(*relative),
                    sigma11_bottom: forces,
                    sigma11_top: forces,
                    stiffness_eq14: Some(1.0 / (1.0 + relative) - 1.0),
                    // Every case measure scales with the displacements; root sigma11 and the
                    // torque with the bond forces.
                    case: {
                        let mut c = CaseValues::default();
                        c.set_named(&Measure::CASE.map(|m| match m {
                            Measure::RootSigma11Bottom
                            | Measure::RootSigma11Top
                            | Measure::Torque => forces,
                            _ => Some(*relative),
                        }));
                        c
                    },
                },
                target,
            ));
        }
        Fault::EarlyStop => {
            return Ok(Effect::Fails(
                "it stops at its first checks, far from the static answer".into(),
            ))
        }
        Fault::MoveBall => {
            if !family.rest_lengths_from_types() {
                return Ok(Effect::NotApplicable(format!(
                    "{} takes rest lengths from the initial positions",
                    family.engine()
                )));
            }
            let p = g.pick_interior(&model_excluded(model));
            return Ok(Effect::Invisible(format!(
                "{} takes rest lengths from bond types: the static answer does not depend on \
                 where a ball starts (ball {})",
                family.engine(),
                p.map_or("?".to_string(), |p| p.to_string())
            )));
        }
    };
    let base = measures(model, model, family)?;
    let moved = measures(model, &faulty, family)?;
    let c = between(&base, &moved);
    if largest(&c) <= INVISIBLE {
        return Ok(Effect::Invisible(format!(
            "no measure moves (largest change {:.1e}): no load of the case strains it",
            largest(&c)
        )));
    }
    Ok(Effect::Changes(c, target))
}

/// What the verdict of a fault must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Expected {
    /// A measure moves past its tolerance plus the untouched run's own difference.
    Catch,
    /// Every measure stays inside its tolerance with the untouched run's difference added.
    Pass,
    /// No measure can move.
    CannotChange,
    /// Near a tolerance: either verdict is right.
    Marginal,
    NotApplicable,
}

/// One held measure of the untouched run: its relative difference to the reference and the
/// tolerance it was held to.
#[derive(Debug, Clone, PartialEq)]
pub struct Held {
    pub measure: Measure,
    pub difference: f64,
    pub tolerance: f64,
}

/// The verdict `effect` calls for, given the untouched run's held measures, with the reason.
pub fn expected(effect: &Effect, held: &[Held]) -> (Expected, String) {
    match effect {
        Effect::Fails(why) => (Expected::Catch, why.clone()),
        Effect::Invisible(why) => (Expected::CannotChange, why.clone()),
        Effect::NotApplicable(why) => (Expected::NotApplicable, why.clone()),
        Effect::Changes(c, _) => {
            let known: Vec<(&Held, f64)> = held
                .iter()
                .filter_map(|h| c.of_measure(h.measure).map(|p| (h, p)))
                .collect();
            if let Some((h, p)) = known
                .iter()
                .find(|(h, p)| p.abs() > h.tolerance * (1.0 + MARGIN) + h.difference.abs())
            {
                return (
                    Expected::Catch,
                    format!(
                        "{} should move {p:+.2e}, past its tolerance {:.1e} and the untouched \
                         difference {:+.1e}",
                        h.measure, h.tolerance, h.difference
                    ),
                );
            }
            if !known.is_empty()
                && known
                    .iter()
                    .all(|(h, p)| p.abs() + h.difference.abs() <= h.tolerance * (1.0 - MARGIN))
            {
                let (h, p) = known
                    .iter()
                    .max_by(|a, b| {
                        (a.1.abs() / a.0.tolerance).total_cmp(&(b.1.abs() / b.0.tolerance))
                    })
                    .copied()
                    .unwrap_or((known[0].0, known[0].1));
                return (
                    Expected::Pass,
                    format!(
                        "{} should move {p:+.2e}: with the untouched difference {:+.1e} inside \
                         its tolerance {:.1e}",
                        h.measure, h.difference, h.tolerance
                    ),
                );
            }
            (
                Expected::Marginal,
                "the predicted change sits near a tolerance".into(),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn held(m: &str, d: f64, t: f64) -> Held {
        Held {
            measure: Measure::parse(m).unwrap(),
            difference: d,
            tolerance: t,
        }
    }

    #[test]
    fn the_expected_verdict_keeps_the_untouched_difference_and_a_margin() {
        let c = |d: f64| {
            Effect::Changes(
                Changes {
                    deflection: Some(d),
                    ..Changes::default()
                },
                Vec::new(),
            )
        };
        let h = [held("deflection", 3e-7, 1e-6)];
        // 2 tolerances out: past 1e-6 x 1.1 + 3e-7.
        assert_eq!(expected(&c(2e-6), &h).0, Expected::Catch);
        assert_eq!(expected(&c(-2e-6), &h).0, Expected::Catch);
        // A tenth: 1e-7 + 3e-7 <= 0.9e-6.
        assert_eq!(expected(&c(1e-7), &h).0, Expected::Pass);
        // In between.
        assert_eq!(expected(&c(1.2e-6), &h).0, Expected::Marginal);
        assert_eq!(expected(&Effect::Fails("x".into()), &h).0, Expected::Catch);
    }
}
