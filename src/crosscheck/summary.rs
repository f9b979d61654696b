//! The tables of a case as typed cells (the summary, the runs, the engine rows, the theory rows)
//! and the provenance lines of a report: one content for report.md and report.html, each
//! rendering it in its own markup.

use super::case::Regime;
use super::compare::{reference_record, Verdict};
use super::plots::{history_end, HistoryEnd};
use super::provenance;
use super::record::{RunRecord, RunStatus};
use super::{CaseReport, Report};
use crate::measure::Measure;

/// One cell: plain, or emphasised (a FAIL, a failed run).
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Text(String),
    Strong(String),
}

impl Cell {
    pub fn text(&self) -> &str {
        match self {
            Cell::Text(t) | Cell::Strong(t) => t,
        }
    }
}

impl From<String> for Cell {
    fn from(t: String) -> Cell {
        Cell::Text(t)
    }
}

impl From<&str> for Cell {
    fn from(t: &str) -> Cell {
        Cell::Text(t.to_string())
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub head: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
}

/// `v` in scientific notation with `digits` decimals, "-" when absent.
pub fn sci(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$e}"))
        .unwrap_or_else(|| "-".into())
}

/// A relative difference, signed, 3 digits; "-" when absent.
pub fn signed(v: Option<f64>) -> String {
    v.map(|x| format!("{x:+.2e}")).unwrap_or_else(|| "-".into())
}

pub fn verdict(v: Verdict) -> Cell {
    match v {
        Verdict::Pass => "PASS".into(),
        Verdict::Fail => Cell::Strong("FAIL".into()),
        Verdict::Info => "info".into(),
    }
}

fn tolerance(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.0e}")).unwrap_or_else(|| "-".into())
}

/// The report's verdict in one word: INCOMPLETE while a case is missing engines, else PASS or
/// FAIL.
pub fn verdict_word(rep: &Report) -> &'static str {
    if rep.cases.iter().any(|c| !c.complete) {
        "INCOMPLETE"
    } else if rep.passed {
        "PASS"
    } else {
        "FAIL"
    }
}

/// An engine's verdict over every row it is in.
pub fn engine_verdict(c: &CaseReport, r: &RunRecord) -> Cell {
    let verdicts: Vec<Verdict> = c
        .rows
        .iter()
        .filter(|row| row.a == r.engine || row.b == r.engine)
        .map(|row| row.verdict)
        .collect();
    if verdicts.contains(&Verdict::Fail) {
        Cell::Strong("FAIL".into())
    } else if r.status == RunStatus::NotApplicable {
        "not run".into()
    } else if verdicts.contains(&Verdict::Pass) {
        "PASS".into()
    } else if c.complete {
        "info".into()
    } else {
        "pending".into()
    }
}

/// The case at a glance: one column per engine; its deflection and sigma11 (and its load case's
/// own measures) with their difference to the reference run, its verdict over every row it is in, steps, residual and
/// wall time. Returns the reference's name with the table; None when no engine has a record.
pub fn summary(c: &CaseReport) -> Option<(String, Table)> {
    if c.records.is_empty() {
        return None;
    }
    let reference = reference_record(&c.case, &c.records);
    let mut head = vec![String::new()];
    head.extend(c.records.iter().map(|r| r.engine.clone()));
    let mut rows = Vec::new();
    let line = |label: &str, cell: &dyn Fn(&RunRecord) -> Cell| {
        let mut l: Vec<Cell> = vec![label.into()];
        l.extend(c.records.iter().map(cell));
        l
    };
    for (label, measure, digits) in [
        ("deflection (m)", Measure::Deflection, 7),
        ("sigma11 bottom (Pa)", Measure::Sigma11Bottom, 6),
        ("sigma11 top (Pa)", Measure::Sigma11Top, 6),
    ] {
        rows.push(line(label, &|r| sci(r.measure(measure), digits).into()));
        rows.push(line("  vs reference", &|r| {
            relative_to_reference(r, reference, measure)
                .map_or_else(|| "-".into(), |(text, _)| text.into())
        }));
    }
    // The load case's own measures, those some engine has (none for three-point bending), by
    // their result.json names (units in them).
    let names = crate::model::loadcase::CaseValues::default().named();
    for (k, &measure) in Measure::CASE.iter().enumerate() {
        if c.records.iter().all(|r| r.measure(measure).is_none()) {
            continue;
        }
        rows.push(line(names[k].0, &|r| sci(r.measure(measure), 6).into()));
        rows.push(line("  vs reference", &|r| {
            relative_to_reference(r, reference, measure)
                .map_or_else(|| "-".into(), |(text, _)| text.into())
        }));
    }
    rows.push(line("verdict", &|r| engine_verdict(c, r)));
    rows.push(line("steps", &|r| match (r.status, r.steps) {
        (RunStatus::Ran, Some(n)) => n.to_string().into(),
        (RunStatus::Ran, None) => "direct".into(),
        _ => "-".into(),
    }));
    rows.push(line("residual", &|r| sci(r.residual, 1).into()));
    rows.push(line("wall (s)", &|r| {
        r.wall_time_s
            .map(|t| format!("{t:.2}"))
            .unwrap_or_else(|| "-".into())
            .into()
    }));
    let name = reference.map_or("none ran".to_string(), |r| r.engine.clone());
    Some((name, Table { head, rows }))
}

/// A record's measure against the reference's: ("reference" or the signed relative difference,
/// the difference). None when either value is missing or the reference's is zero.
pub fn relative_to_reference(
    r: &RunRecord,
    reference: Option<&RunRecord>,
    measure: Measure,
) -> Option<(String, Option<f64>)> {
    let x = reference?;
    if x.engine == r.engine {
        return Some(("reference".into(), None));
    }
    match (r.measure(measure), x.measure(measure)) {
        (Some(a), Some(b)) if b != 0.0 => {
            let d = (a - b) / b;
            Some((signed(Some(d)), Some(d)))
        }
        _ => None,
    }
}

/// One line per record: its measures, steps, residual and times, or why it did not run.
pub fn runs(c: &CaseReport) -> Table {
    let head = [
        "engine",
        "model run",
        "kinematics",
        "deflection (m)",
        "sigma11 bottom (Pa)",
        "sigma11 top (Pa)",
        "S Eq. 14 (Pa)",
        "steps",
        "residual",
        "wall (s)",
        "ns/bond/step",
    ]
    .map(String::from)
    .to_vec();
    let rows = c
        .records
        .iter()
        .map(|r| match r.status {
            RunStatus::Ran => vec![
                r.engine.as_str().into(),
                r.bond_model.as_str().into(),
                r.kinematics
                    .map(|k| format!("{k:?}"))
                    .unwrap_or_default()
                    .into(),
                sci(r.deflection_m, 7).into(),
                sci(r.sigma11_bottom_pa, 6).into(),
                sci(r.sigma11_top_pa, 6).into(),
                sci(r.stiffness_eq14_pa, 6).into(),
                r.steps
                    .map(|n| n.to_string())
                    .unwrap_or_else(|| "direct".into())
                    .into(),
                sci(r.residual, 1).into(),
                r.wall_time_s
                    .map(|t| format!("{t:.2}"))
                    .unwrap_or_default()
                    .into(),
                r.ns_per_bond_step
                    .map(|t| format!("{t:.1}"))
                    .unwrap_or_else(|| "-".into())
                    .into(),
            ],
            RunStatus::Failed | RunStatus::NotApplicable => {
                let reason = crate::names::one_line(r.reason.as_deref().unwrap_or_default());
                let mut l: Vec<Cell> = vec![r.engine.as_str().into(), "-".into(), "-".into()];
                l.push(if r.status == RunStatus::Failed {
                    Cell::Strong(format!("did not run (failure): {reason}"))
                } else {
                    format!("not run: {reason}").into()
                });
                l.extend((0..7).map(|_| Cell::from("")));
                l
            }
        })
        .collect();
    Table { head, rows }
}

/// Rows of the engine comparisons (and of runs that failed or did not converge).
pub fn engine_rows(c: &CaseReport) -> Option<Table> {
    let rows: Vec<Vec<Cell>> = c
        .rows
        .iter()
        .filter(|r| r.kind != "theory")
        .map(|r| {
            vec![
                r.a.as_str().into(),
                r.b.as_str().into(),
                r.measure.as_str().into(),
                sci(r.value_a, 7).into(),
                sci(r.value_b, 7).into(),
                signed(r.relative_difference).into(),
                tolerance(r.tolerance).into(),
                verdict(r.verdict),
                crate::names::one_line(&r.note).into(),
            ]
        })
        .collect();
    let head = [
        "a",
        "b",
        "measure",
        "a",
        "b",
        "(a-b)/b",
        "tolerance",
        "verdict",
        "note",
    ];
    (!rows.is_empty()).then(|| Table {
        head: head.map(String::from).to_vec(),
        rows,
    })
}

/// Rows of every engine against the closed forms.
pub fn theory_rows(c: &CaseReport) -> Option<Table> {
    let rows: Vec<Vec<Cell>> = c
        .rows
        .iter()
        .filter(|r| r.kind == "theory")
        .map(|r| {
            vec![
                r.a.as_str().into(),
                crate::names::one_line(&r.note).into(),
                r.measure.as_str().into(),
                sci(r.value_a, 6).into(),
                sci(r.value_b, 6).into(),
                signed(r.relative_difference).into(),
                tolerance(r.tolerance).into(),
                verdict(r.verdict),
            ]
        })
        .collect();
    let head = [
        "engine",
        "against",
        "measure",
        "engine",
        "theory",
        "(a-b)/b",
        "tolerance",
        "verdict",
    ];
    (!rows.is_empty()).then(|| Table {
        head: head.map(String::from).to_vec(),
        rows,
    })
}

/// The report's provenance in lines: one per run (shard), then one per engine and distinct
/// provenance (the cases it ran, when not all of its runs share one).
pub fn provenance_lines(rep: &Report) -> Vec<String> {
    let mut out: Vec<String> = rep.provenance.iter().map(|p| p.line()).collect();
    if out.is_empty() {
        out.push("run: not recorded (a report of an older bbr-dem)".into());
    }
    // (engine, line, cases), in the order engines first appear.
    let mut seen: Vec<(String, String, Vec<String>)> = Vec::new();
    for r in rep.cases.iter().flat_map(|c| c.records.iter()) {
        if r.status != RunStatus::Ran {
            continue;
        }
        let line = r.provenance.as_ref().map_or_else(
            || "not reported by the engine".to_string(),
            provenance::line,
        );
        match seen
            .iter_mut()
            .find(|(e, l, _)| *e == r.engine && *l == line)
        {
            Some((_, _, cases)) => cases.push(r.case.clone()),
            None => seen.push((r.engine.clone(), line, vec![r.case.clone()])),
        }
    }
    for (engine, line, cases) in &seen {
        let several = seen.iter().filter(|(e, _, _)| e == engine).count() > 1;
        out.push(if several {
            format!("{engine}: {line} (cases {})", cases.join(", "))
        } else {
            format!("{engine}: {line}")
        });
    }
    out
}

/// Notes on histories that do not end at their run's measured answer (the time-against-error
/// plot draws those runs' final answer only).
pub fn history_notes(c: &CaseReport) -> Vec<String> {
    c.records
        .iter()
        .filter_map(|r| match history_end(r) {
            HistoryEnd::Differs {
                step,
                last_m,
                measured_m,
            } => Some(format!(
                "{}: its history ends at step {step} at a deflection of {last_m:.9e} m, its \
                 measured answer is {measured_m:.9e} m ({:+.2e}): the history is measured \
                 another way, so the time-against-error plot shows its final answer only",
                r.engine,
                (last_m - measured_m) / measured_m
            )),
            _ => None,
        })
        .collect()
}

/// How each run of a case with `warm_from` started: the warm ones with the code's own residual at
/// the start and how far they moved, the cold ones with why (empty without `warm_from`).
pub fn start_lines(c: &CaseReport) -> Vec<String> {
    let Some(source) = &c.case.warm_from else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for r in c.records.iter().filter(|r| r.status == RunStatus::Ran) {
        if let Some(w) = &r.warm {
            let residual = match w.start_residual {
                Some(x) => format!("its own unbalanced force there {x:.1e} of the load"),
                None => "its unbalanced force there not reported by it".into(),
            };
            out.push(format!(
                "{} started at {}'s answer ({residual}) and moved {} of its largest displacement \
                 from there",
                r.engine,
                w.from_engine,
                sci(w.moved_from_start, 1),
            ));
        } else if let Some(why) = &r.cold_because {
            // A static solve has no run a start could shorten: nothing to say.
            let solves = crate::engine::capabilities(&r.engine).is_some_and(|c| c.static_solve);
            if r.engine != *source && !solves {
                out.push(format!("{} started at rest: {why}", r.engine));
            }
        }
    }
    out
}

/// The case's scene, model, size, regime and load in one sentence.
pub fn case_line(c: &CaseReport) -> String {
    let regime = match c.case.regime {
        Regime::Linear => format!("linear regime, load x {:e}", c.case.load_scale),
        Regime::Full => "full load".to_string(),
    };
    format!(
        "Scene `{}` ({}), {} balls, {} bonds, {}: total load {:.6e} N.",
        c.scene_name, c.bond_model, c.particles, c.bonds, regime, c.load_n,
    )
}

/// What a PASS rules out, per engine held to a tolerance: one column per term of the model, the
/// smallest relative error its tolerances catch and the measure that catches it, or "cannot
/// see" (`power`). None when the case has no sensitivities or no engine is held yet.
pub fn power(c: &CaseReport) -> Option<Table> {
    let p = c.power.as_ref()?;
    let first = p.engines.first()?;
    let mut head = vec!["engine".to_string(), "verdict".to_string()];
    head.extend(first.terms.iter().map(|t| t.term.describe().to_string()));
    let rows = p
        .engines
        .iter()
        .map(|e| {
            let mut l: Vec<Cell> = vec![e.engine.as_str().into(), verdict(e.verdict)];
            l.extend(e.terms.iter().map(|t| match t.threshold {
                Some(x) => Cell::Text(format!("{x:.1e} ({})", t.measure.as_deref().unwrap_or("?"))),
                None => Cell::Text("cannot see".into()),
            }));
            l
        })
        .collect();
    Some(Table { head, rows })
}

/// The relative sensitivity of each measure to each term: the figures the power table is made
/// of. None when the case has none.
pub fn power_sensitivities(c: &CaseReport) -> Option<Table> {
    let p = c.power.as_ref()?;
    let mut head = vec!["term".to_string()];
    head.extend(super::suite::MEASURES.iter().map(|m| m.to_string()));
    let rows = p
        .sensitivities
        .iter()
        .map(|s| {
            let mut l: Vec<Cell> = vec![s.term.describe().into()];
            l.extend(
                super::suite::MEASURES
                    .iter()
                    .map(|m| Cell::Text(signed(s.relative.of_measure(*m)))),
            );
            l
        })
        .collect();
    Some(Table { head, rows })
}

/// One sentence per engine held: what its PASS rules out and what it cannot see.
pub fn power_lines(c: &CaseReport) -> Vec<String> {
    c.power
        .as_ref()
        .map(|p| p.engines.iter().map(super::power::sentence).collect())
        .unwrap_or_default()
}

/// What the power table is, in one paragraph (md and html).
pub const POWER_LEGEND: &str = "What a PASS rules out: per engine held to a tolerance, the \
     smallest relative error in each stiffness family and in the load that would have moved one \
     of its measures past the tolerance it was held to (tolerance / |relative sensitivity|, to \
     first order, the sensitivities below from adjoint solves on the exact factorization), with \
     the measure that catches it; \"cannot see\": no measure moves with that term. A fault of \
     twice the figure fails whatever the engine's own difference; one of a tenth of it passes \
     unless the engine already uses nine tenths of its tolerance.";
