//! What a PASS rules out: per engine held to a tolerance, the smallest relative error in each
//! stiffness family and in the load that would have moved one of its measures past the
//! tolerance it was held to, from the measures' sensitivities (`measure::power`).
//!
//! A relative error e in term t moves measure m by about e S_mt (S_mt its relative
//! sensitivity), so a row held to tol_m catches it once |e S_mt| > tol_m. The threshold of t is
//!   e_t = min over the engine's held rows of tol_m / |S_mt|,
//! the first-order size at which the most sensitive measure reaches its tolerance: a fault of
//! 2 e_t moves that measure by twice its tolerance and fails whatever the engine's own
//! difference (at most its tolerance, since it passed); one of e_t / 10 uses a tenth of it.
//! A term no measure moves (|S| <= [`SEE_FLOOR`]) is one the case cannot see.

use super::compare::{Row, Verdict};
use super::CaseReport;
use crate::measure::power::{sensitivities_factored, Term, TermSensitivity};
use crate::measure::Measure;
use crate::model::Model;
use crate::solver::implicit::Factored;
use serde::{Deserialize, Serialize};

/// A relative sensitivity this small is no sensitivity: the term is invisible to the measure
/// (a twisting spring in a beam uniform across its width moves nothing by ~1e-16).
pub const SEE_FLOOR: f64 = 1e-9;

/// A case's power: the sensitivities of its model and, per engine held, what a PASS rules out.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CasePower {
    pub sensitivities: Vec<TermSensitivity>,
    #[serde(default)]
    pub engines: Vec<EnginePower>,
}

/// What one engine's PASS rules out on a case.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EnginePower {
    pub engine: String,
    /// PASS when every row held to a tolerance passed (the thresholds are what that PASS rules
    /// out), FAIL otherwise.
    pub verdict: Verdict,
    pub terms: Vec<RulesOut>,
}

impl EnginePower {
    /// The terms no measure held moves with.
    pub fn blind(&self) -> Vec<&'static str> {
        self.terms
            .iter()
            .filter(|t| t.threshold.is_none())
            .map(|t| t.term.describe())
            .collect()
    }
}

/// The threshold of one term for one engine.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RulesOut {
    pub term: Term,
    /// The smallest relative error the tolerances catch (None: no measure moves with it).
    pub threshold: Option<f64>,
    /// The measure that sets it and what it is held against (a reference engine or a closed
    /// form), with its tolerance.
    pub measure: Option<String>,
    pub against: Option<String>,
    pub tolerance: Option<f64>,
}

impl CasePower {
    /// The sensitivities of `model` (None when its exact solve fails, e.g. a mechanism).
    pub fn of(model: &Model) -> Option<CasePower> {
        Factored::new(model)
            .ok()
            .map(|f| CasePower::of_factored(model, &f))
    }

    /// As [`CasePower::of`], on a factorization of the model already made.
    pub fn of_factored(model: &Model, factored: &Factored) -> CasePower {
        CasePower {
            sensitivities: sensitivities_factored(model, factored),
            engines: Vec::new(),
        }
    }
}

/// Recomputes what each engine's PASS rules out from the case's rows as they stand.
pub fn refresh(cr: &mut CaseReport) {
    if let Some(p) = cr.power.as_mut() {
        p.engines = rules_out(&p.sensitivities, &cr.rows);
    }
}

/// Per engine with rows held to a tolerance (engine rows and theory rows), in row order, the
/// threshold of every term.
pub fn rules_out(sens: &[TermSensitivity], rows: &[Row]) -> Vec<EnginePower> {
    let held = |r: &&Row| {
        r.tolerance.is_some()
            && Measure::parse(&r.measure).is_some()
            && matches!(r.kind.as_str(), "engine" | "theory")
    };
    let mut engines: Vec<&str> = Vec::new();
    for r in rows.iter().filter(held) {
        if !engines.contains(&r.a.as_str()) {
            engines.push(&r.a);
        }
    }
    engines
        .into_iter()
        .map(|e| {
            let mine: Vec<&Row> = rows.iter().filter(held).filter(|r| r.a == e).collect();
            let failed = rows.iter().any(|r| r.a == e && r.verdict == Verdict::Fail);
            let terms = sens
                .iter()
                .map(|s| {
                    let best = mine
                        .iter()
                        .filter_map(|r| {
                            let sm = s.relative.of_measure(Measure::parse(&r.measure)?)?.abs();
                            let tol = r.tolerance?;
                            (sm > SEE_FLOOR).then_some((tol / sm, *r))
                        })
                        .min_by(|x, y| x.0.total_cmp(&y.0));
                    RulesOut {
                        term: s.term,
                        threshold: best.map(|b| b.0),
                        measure: best.map(|b| b.1.measure.clone()),
                        against: best.map(|b| b.1.b.clone()),
                        tolerance: best.and_then(|b| b.1.tolerance),
                    }
                })
                .collect();
            EnginePower {
                engine: e.to_string(),
                verdict: if failed { Verdict::Fail } else { Verdict::Pass },
                terms,
            }
        })
        .collect()
}

/// One engine's power in a sentence: "a PASS of lammps rules out an axis spring stiffness
/// error above 3.1e-7 (deflection), ...; it cannot see the ...".
pub fn sentence(e: &EnginePower) -> String {
    let seen: Vec<String> = e
        .terms
        .iter()
        .filter_map(|t| {
            let what = t.term.describe();
            let article = if what.starts_with(['a', 'e', 'i', 'o', 'u']) {
                "an"
            } else {
                "a"
            };
            Some(format!(
                "{article} {what} error above {:.1e} ({})",
                t.threshold?,
                t.measure.as_deref().unwrap_or("?")
            ))
        })
        .collect();
    let blind = e.blind();
    let mut s = format!(
        "{} {}",
        match e.verdict {
            Verdict::Fail => "had it passed, a PASS of",
            _ => "this PASS of",
        },
        e.engine
    );
    if seen.is_empty() {
        s += " rules out no error in any term";
    } else {
        s += &format!(" rules out {}", seen.join(", "));
    }
    if !blind.is_empty() {
        s += &format!("; it cannot see the {}", blind.join(" or the "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::PerMeasure;

    fn row(a: &str, measure: &str, tol: Option<f64>, verdict: Verdict) -> Row {
        Row {
            case: "c".into(),
            kind: "engine".into(),
            a: a.into(),
            b: "native-newton".into(),
            measure: measure.into(),
            value_a: Some(1.0),
            value_b: Some(1.0),
            relative_difference: Some(0.0),
            tolerance: tol,
            derived_tolerance: None,
            verdict,
            note: String::new(),
        }
    }

    fn sens(term: Term, d: f64, s: f64) -> TermSensitivity {
        TermSensitivity {
            term,
            relative: PerMeasure {
                case: Default::default(),
                deflection: Some(d),
                sigma11_bottom: Some(s),
                sigma11_top: Some(s),
                stiffness_eq14: Some(-d),
            },
        }
    }

    /// Thresholds by hand: deflection held to 1e-6 with S = -0.8 gives 1.25e-6; sigma11 held to
    /// 1e-5 with S = 0.1 gives 1e-4, so the deflection sets it; a term with S = 0 everywhere is
    /// not seen; a row without a tolerance holds nothing.
    #[test]
    fn the_most_sensitive_held_measure_sets_the_threshold() {
        let s = [
            sens(Term::Axis, -0.8, 0.1),
            sens(Term::Twisting, 0.0, 1e-16),
            sens(Term::Load, 1.0, 1.0),
        ];
        let rows = [
            row("lammps", "deflection", Some(1e-6), Verdict::Pass),
            row("lammps", "sigma11_bottom", Some(1e-5), Verdict::Pass),
            row("yade", "deflection", None, Verdict::Info),
        ];
        let p = rules_out(&s, &rows);
        assert_eq!(p.len(), 1, "only lammps is held: {p:?}");
        let t = &p[0].terms;
        assert!((t[0].threshold.unwrap() - 1.25e-6).abs() < 1e-18);
        assert_eq!(t[0].measure.as_deref(), Some("deflection"));
        assert_eq!(t[1].threshold, None);
        assert!((t[2].threshold.unwrap() - 1e-6).abs() < 1e-18);
        let line = sentence(&p[0]);
        assert!(
            line.contains("above 1.2e-6") || line.contains("above 1.3e-6"),
            "{line}"
        );
        assert!(
            line.contains("cannot see the twisting stiffness KT"),
            "{line}"
        );
    }
}
