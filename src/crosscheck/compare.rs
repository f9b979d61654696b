//! Rows of the agreement report: engine against engine (or the exact solve), and engine against
//! theory, each PASS, FAIL or INFO with the tolerance it was held to.

use super::case::{Case, Regime, TheoryCheck};
use super::record::{RunRecord, RunStatus};
use super::reference::Reference;
use super::suite::MEASURES;
use super::tolerance;
use crate::measure::sensitivity::Sensitivity;
use crate::measure::Measure;
use crate::result::Kinematics;
use crate::theory::Theory;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
pub enum Verdict {
    Pass,
    Fail,
    /// Shown for reading, held to no tolerance.
    Info,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    pub case: String,
    /// "engine" (a against b) or "theory" (a against a closed form named in b).
    pub kind: String,
    pub a: String,
    pub b: String,
    pub measure: String,
    pub value_a: Option<f64>,
    pub value_b: Option<f64>,
    /// (a - b) / b.
    pub relative_difference: Option<f64>,
    pub tolerance: Option<f64>,
    /// The tolerance derived from the two runs' residuals (`tolerance`), where it could be; the
    /// row is held to it unless the case types one.
    #[serde(default)]
    pub derived_tolerance: Option<f64>,
    pub verdict: Verdict,
    /// What the comparison holds (which regime, which kinematics), or why it failed.
    pub note: String,
}

/// The run a case's engines are shown against in the report's summary and plots: in the linear
/// regime the exact small-strain solve; at full load the native geometrically exact static
/// solve when the case ran it, else a native geometrically exact engine, else any geometrically
/// exact one. Only runs that ran and converged qualify; None when no run does.
pub fn reference_record<'a>(case: &Case, records: &'a [RunRecord]) -> Option<&'a RunRecord> {
    let usable = |r: &&RunRecord| r.status == RunStatus::Ran && r.converged != Some(false);
    let caps = |r: &RunRecord| crate::engine::capabilities(&r.engine);
    let native = |r: &RunRecord| caps(r).is_some_and(|c| !c.external);
    let direct = |r: &RunRecord| caps(r).is_some_and(|c| c.static_solve && !c.external);
    let of = |k: Kinematics| move |r: &&RunRecord| r.kinematics == Some(k);
    let ran = || records.iter().filter(usable);
    match case.regime {
        Regime::Linear => ran().filter(of(Kinematics::Linear)).find(|r| direct(r)),
        Regime::Full => {
            let exact = || ran().filter(of(Kinematics::GeometricallyExact));
            exact()
                .find(|r| direct(r))
                .or_else(|| exact().find(|r| native(r)))
                .or_else(|| exact().next())
        }
    }
}

/// How a pair of runs is compared.
pub enum Hold<'a> {
    /// `a` is held to its reference `b`: typed tolerances where the case gives them, derived
    /// ones (`tolerance`) elsewhere.
    Reference {
        sensitivity: Option<&'a Sensitivity>,
        reference: Reference,
        /// Where `a` steps a path-dependent law: the runs of the total law's solve and of the
        /// quasi-static path, whose gap is the law's path-dependent part (`tolerance`).
        path: Option<(Option<&'a RunRecord>, Option<&'a RunRecord>)>,
    },
    /// Shown for reading only (engines of different laws, two engines of one reference).
    Shown,
}

/// Rows comparing engines `a` and `b` on `case`.
pub fn engine_rows(case: &Case, a: &RunRecord, b: &RunRecord, hold: &Hold) -> Vec<Row> {
    let note = match (case.regime, hold) {
        (Regime::Linear, _) => format!(
            "linear regime (load x {:e}): {} against the exact small-strain solve",
            case.load_scale, a.engine
        ),
        (Regime::Full, Hold::Reference { reference, .. }) if reference.own_law => format!(
            "full load: {} held to the exact answer of its own law ({})",
            a.engine, b.engine
        ),
        (Regime::Full, Hold::Reference { .. }) => format!(
            "full load: {} held to {} (the total law's answer: no native solve of its own law \
             yet, so the law gap is inside the tolerance)",
            a.engine, b.engine
        ),
        (Regime::Full, Hold::Shown) => "full load: shown, not held (the gap between two laws, or \
             two engines of one reference)"
            .to_string(),
    };
    let not_ran = [a, b].into_iter().find(|r| r.status != RunStatus::Ran);
    if let Some(r) = not_ran {
        let verdict = if r.status == RunStatus::NotApplicable || matches!(hold, Hold::Shown) {
            Verdict::Info
        } else {
            Verdict::Fail
        };
        return vec![Row {
            case: case.id.clone(),
            kind: "engine".into(),
            a: a.engine.clone(),
            b: b.engine.clone(),
            measure: "(all)".into(),
            value_a: None,
            value_b: None,
            relative_difference: None,
            tolerance: None,
            derived_tolerance: None,
            verdict,
            note: format!(
                "{} did not run: {}",
                r.engine,
                r.reason
                    .clone()
                    .unwrap_or_else(|| "no reason recorded".into())
            ),
        }];
    }
    let mut rows = Vec::new();
    let small_strain_at_full_load = case.regime == Regime::Full
        && (a.kinematics != Some(Kinematics::GeometricallyExact)
            || b.kinematics != Some(Kinematics::GeometricallyExact));
    // Three-point bending's measures, then the load case's; a measure neither run has (one the
    // case does not define) is no row.
    for m in MEASURES.into_iter().chain(Measure::CASE) {
        let (va, vb) = (a.measure(m), b.measure(m));
        if va.is_none() && vb.is_none() {
            continue;
        }
        let rel = match (va, vb) {
            (Some(x), Some(y)) if y != 0.0 => Some((x - y) / y),
            _ => None,
        };
        let (tol, derived, row_note) = match hold {
            Hold::Shown => (None, None, note.clone()),
            Hold::Reference { .. } if small_strain_at_full_load => (
                None,
                None,
                "one engine is small-strain: held to no tolerance at full load".to_string(),
            ),
            Hold::Reference {
                sensitivity, path, ..
            } => {
                let typed = case.tolerance.get(&m).copied();
                let path_part = path.map(|(total, quasi)| path_part(total, quasi));
                let derived = tolerance::derived(case, *sensitivity, a, b, m, path_part);
                let d = derived.as_ref().ok().map(|d| d.value);
                let extra = match (typed, &derived) {
                    (Some(t), Ok(d)) if t > tolerance::LOOSE_FACTOR * d.value => format!(
                        "; typed tolerance {t:.1e} is {:.0} x the derived {:.1e} ({})",
                        t / d.value,
                        d.value,
                        d.describe()
                    ),
                    (Some(_), _) => "; typed tolerance".to_string(),
                    (None, Ok(d)) => format!("; derived tolerance: {}", d.describe()),
                    (None, Err(why)) => format!("; no tolerance: {why}, and the case types none"),
                };
                (typed.or(d), d, format!("{note}{extra}"))
            }
        };
        let held = matches!(hold, Hold::Reference { .. }) && !small_strain_at_full_load;
        let verdict = match (tol, rel) {
            (Some(t), Some(r)) if r.abs() <= t && r.is_finite() => Verdict::Pass,
            (Some(_), _) => Verdict::Fail,
            (None, _) if held => Verdict::Fail,
            (None, _) => Verdict::Info,
        };
        rows.push(Row {
            case: case.id.clone(),
            kind: "engine".into(),
            a: a.engine.clone(),
            b: b.engine.clone(),
            measure: m.to_string(),
            value_a: va,
            value_b: vb,
            relative_difference: rel,
            tolerance: tol,
            derived_tolerance: derived,
            verdict,
            note: row_note,
        });
    }
    rows
}

/// The law's path-dependent part on this beam: the largest |total - quasi-static| / quasi-static
/// over the deflection and both layers' sigma11. A stepped path's departure from the quasi-static
/// one moves every measure by a share of the path dependence of the whole beam, not of the
/// measure's own (which can be near zero where the others are not: compare/beams.toml's beam_d
/// has 5e-8 in deflection and 3.7e-7 in sigma11, and native-explicit's ramped path is 6.5e-8 off
/// in deflection).
fn path_part(total: Option<&RunRecord>, quasi: Option<&RunRecord>) -> Result<f64, String> {
    let value = |r: Option<&RunRecord>, m: Measure| {
        r.filter(|r| r.status == RunStatus::Ran && r.converged == Some(true))
            .and_then(|r| r.measure(m))
    };
    let mut part: Option<f64> = None;
    let shown = [
        Measure::Deflection,
        Measure::Sigma11Bottom,
        Measure::Sigma11Top,
    ];
    for m in shown.into_iter().chain(Measure::CASE) {
        match (value(total, m), value(quasi, m)) {
            (Some(t), Some(q)) if q != 0.0 => {
                part = Some(part.unwrap_or(0.0).max(((t - q) / q).abs()));
            }
            _ => {}
        }
    }
    part.ok_or_else(|| {
        "the path term needs the total law's solve and the quasi-static path, and one of them \
         did not run or converge"
            .into()
    })
}

/// Rows holding one engine's measures against the closed forms.
pub fn theory_rows(case: &Case, r: &RunRecord, theory: &Theory) -> Vec<Row> {
    // Three-point bending's closed forms: a run of another load case has no midspan measures
    // they hold, or (four-point, eccentric) not under their load.
    if r.status != RunStatus::Ran || r.stiffness_eq14_pa.is_none() {
        return Vec::new();
    }
    TheoryCheck::ALL
        .iter()
        .filter_map(|check| {
            let (measure, expected) = check.value(theory);
            let value = r.measure(measure)?;
            let rel = (value - expected) / expected;
            let tol = case.theory.get(check).copied();
            let name = check.name();
            let verdict = match tol {
                Some(t) if rel.abs() <= t => Verdict::Pass,
                Some(_) => Verdict::Fail,
                None => Verdict::Info,
            };
            // Outside the range of beam theory the row says so, whatever its verdict.
            let note = match theory.discrete.range_note() {
                Some(why) => format!("{}; {why}", theory_note(name, theory)),
                None => theory_note(name, theory),
            };
            Some(Row {
                case: case.id.clone(),
                kind: "theory".into(),
                a: r.engine.clone(),
                b: name.to_string(),
                measure: measure.to_string(),
                value_a: Some(value),
                value_b: Some(expected),
                relative_difference: Some(rel),
                tolerance: tol,
                derived_tolerance: None,
                verdict,
                note,
            })
        })
        .collect()
}

fn theory_note(name: &str, t: &Theory) -> String {
    match name {
        "eq8" => "Eq. 8, 3 P l / (2 b h^2)".into(),
        "eq8_discrete" => format!(
            "Eq. 8 x n/(n+1) = {:.5} x bond-force share {:.5}",
            t.discrete_stress_factor, t.force_share
        ),
        "euler_bernoulli" => "P l^3 / (48 E_x I)".into(),
        "timoshenko" => "Euler-Bernoulli + P l / (4 kappa G A), kappa = 5/6".into(),
        "timoshenko_discrete" => "Timoshenko with I (1 - 1/n^2) + bond bending rigidity".into(),
        "discrete_deflection" => format!(
            "discrete beam: EI_d {:.4e} N m^2, GA_d {:.4e} N of the section's bonds, loads where \
             the model puts them (docs/BEAM_THEORY.md)",
            t.discrete.bending_stiffness_nm2, t.discrete.shear_stiffness_n
        ),
        "discrete_sigma11_bottom" => format!(
            "Eq. 8 x {:.5}: the section's bottom-layer force at M = P (l - d)/4, with the load's \
             local -0.133 P/(b h)",
            t.discrete.eq8_factor
        ),
        "discrete_sigma11_top" => "the section's top-layer force at M = P (l - d)/4; the local \
             compression under the load is not in beam theory"
            .into(),
        _ => String::new(),
    }
}

/// A row for an engine that failed to run or did not converge, so that the failure shows even
/// without a partner.
pub fn failure_row(case: &Case, r: &RunRecord) -> Option<Row> {
    let note = match (r.status, r.converged) {
        (RunStatus::Failed, _) => r.reason.clone().unwrap_or_default(),
        (RunStatus::Ran, Some(false)) => format!(
            "did not converge (residual {} after {}): its measures are not a static answer",
            r.residual
                .map_or("not reported".to_string(), |x| format!("{x:.3e}")),
            r.steps
                .map_or("an unreported number of steps".to_string(), |n| format!(
                    "{n} steps"
                ))
        ),
        _ => return None,
    };
    Some(Row {
        case: case.id.clone(),
        kind: "run".into(),
        a: r.engine.clone(),
        b: String::new(),
        measure: "(run)".into(),
        value_a: None,
        value_b: None,
        relative_difference: None,
        tolerance: None,
        derived_tolerance: None,
        verdict: Verdict::Fail,
        note,
    })
}
