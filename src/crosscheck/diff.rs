//! `crosscheck diff OLD NEW`: what moved between two reports of one suite. Per case and engine,
//! the change of every measure, of the steps and of the wall time, and of the provenance (the
//! engine's own and the run's); an answer that moved by more than [`DRIFT_SHARE`] of the
//! tolerance it is held to is drift, shown with the provenance that changed with it, so that a
//! new package or compiler is seen moving an answer long before the answer FAILs.

use super::compare::Verdict;
use super::provenance;
use super::record::{RunRecord, RunStatus};
use super::suite::MEASURES;
use super::{CaseReport, Report};
use crate::error::{Error, Result};
use crate::measure::Measure;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// An answer that moved by more than this share of its tolerance is drift.
pub const DRIFT_SHARE: f64 = 0.1;

/// One field that differs between the two reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldChange {
    pub field: String,
    pub old: String,
    pub new: String,
}

/// One measure of one case and engine in both reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasureChange {
    pub measure: String,
    pub old: Option<f64>,
    pub new: Option<f64>,
    /// (new - old) / |old|; None when either is missing or old is zero and new is not.
    pub relative_change: Option<f64>,
    /// The tightest tolerance the measure of this engine is held to in the case's rows (the
    /// new report's, else the old's); None when no row holds it to one.
    pub tolerance: Option<f64>,
    /// Moved by more than DRIFT_SHARE x tolerance.
    pub drift: bool,
}

/// One case and engine in both reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    pub case: String,
    pub engine: String,
    /// None: not in that report.
    pub old_status: Option<RunStatus>,
    pub new_status: Option<RunStatus>,
    pub measures: Vec<MeasureChange>,
    pub old_steps: Option<u64>,
    pub new_steps: Option<u64>,
    pub old_wall_time_s: Option<f64>,
    pub new_wall_time_s: Option<f64>,
    /// new / old wall time.
    pub wall_time_ratio: Option<f64>,
    /// The engine's own provenance fields that changed.
    pub provenance: Vec<FieldChange>,
    /// The run-wide provenance fields that changed for the run that holds the case.
    pub run_provenance: Vec<FieldChange>,
    /// A measure drifted.
    pub drift: bool,
    /// It ran in the old report and does not in the new one (or is gone from it).
    pub lost: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diff {
    pub suite: String,
    pub old_suite_hash: String,
    pub new_suite_hash: String,
    /// The old and new verdicts (PASS, FAIL, INCOMPLETE).
    pub old_verdict: String,
    pub new_verdict: String,
    /// The run-wide provenance of the two reports' first runs, field by field where it changed.
    pub run_provenance: Vec<FieldChange>,
    pub entries: Vec<Entry>,
}

impl Diff {
    pub fn drifted(&self) -> impl Iterator<Item = &Entry> {
        self.entries.iter().filter(|e| e.drift)
    }

    pub fn lost(&self) -> impl Iterator<Item = &Entry> {
        self.entries.iter().filter(|e| e.lost)
    }

    /// Some answer drifted or was lost: what `--fail-on-drift` exits non-zero on.
    pub fn has_drift(&self) -> bool {
        self.drifted().next().is_some() || self.lost().next().is_some()
    }
}

fn refuse(why: String) -> Error {
    Error::input("crosscheck diff", "reports", why)
}

/// (field, old, new) of the pairs that differ; a field only one side has shows "-" on the other.
fn changes(old: &[(&'static str, String)], new: &[(&'static str, String)]) -> Vec<FieldChange> {
    let mut out = Vec::new();
    let value = |list: &[(&'static str, String)], f: &str| {
        list.iter()
            .find(|(k, _)| *k == f)
            .map_or("-".to_string(), |(_, v)| v.clone())
    };
    let mut fields: Vec<&str> = old.iter().map(|(k, _)| *k).collect();
    for (k, _) in new {
        if !fields.contains(k) {
            fields.push(k);
        }
    }
    for f in fields {
        let (o, n) = (value(old, f), value(new, f));
        if o != n {
            out.push(FieldChange {
                field: f.to_string(),
                old: o,
                new: n,
            });
        }
    }
    out
}

fn run_fields(p: Option<&provenance::RunProvenance>) -> Vec<(&'static str, String)> {
    p.map_or_else(|| vec![("run", "not recorded".to_string())], |p| p.fields())
}

fn record_fields(r: Option<&RunRecord>) -> Vec<(&'static str, String)> {
    match r.and_then(|r| r.provenance.as_ref()) {
        Some(p) => provenance::fields(p),
        None => vec![("provenance", "not reported".to_string())],
    }
}

/// The tightest tolerance any row of case `c` holds `engine`'s `measure` to.
fn tolerance_of(c: Option<&CaseReport>, engine: &str, measure: &str) -> Option<f64> {
    c?.rows
        .iter()
        .filter(|r| r.verdict != Verdict::Info && r.measure == measure)
        .filter(|r| r.a == engine || r.b == engine)
        .filter_map(|r| r.tolerance)
        .reduce(f64::min)
}

/// (new - old) / |old|.
pub fn relative_change(old: f64, new: f64) -> Option<f64> {
    if old != 0.0 {
        Some((new - old) / old.abs())
    } else if new == 0.0 {
        Some(0.0)
    } else {
        None
    }
}

/// The diff of two reports of one suite; refused for reports of different suites.
pub fn diff(old: &Report, new: &Report) -> Result<Diff> {
    if old.suite != new.suite {
        return Err(refuse(format!(
            "reports of different suites (\"{}\" and \"{}\"): a diff compares two runs of one suite",
            old.suite, new.suite
        )));
    }
    let mut run_provenance = changes(
        &run_fields(old.provenance.first()),
        &run_fields(new.provenance.first()),
    );
    if old.suite_hash != new.suite_hash {
        run_provenance.insert(
            0,
            FieldChange {
                field: "suite file".into(),
                old: old.suite_hash.clone(),
                new: new.suite_hash.clone(),
            },
        );
    }
    // Every case and engine of either report: the new report's order, then what only the old
    // one has.
    let mut keys: Vec<(String, String)> = Vec::new();
    for rep in [new, old] {
        for c in &rep.cases {
            for r in &c.records {
                let k = (c.case.id.clone(), r.engine.clone());
                if !keys.contains(&k) {
                    keys.push(k);
                }
            }
        }
    }
    let case_of = |rep: &'_ Report, id: &str| -> Option<usize> {
        rep.cases.iter().position(|c| c.case.id == id)
    };
    let mut entries = Vec::with_capacity(keys.len());
    for (case, engine) in keys {
        let oc = case_of(old, &case).map(|k| &old.cases[k]);
        let nc = case_of(new, &case).map(|k| &new.cases[k]);
        let find = |c: Option<&CaseReport>| {
            c.and_then(|c| c.records.iter().find(|r| r.engine == engine))
                .cloned()
        };
        let (o, n) = (find(oc), find(nc));
        // Three-point bending's measures always; a load case's own where either run has them.
        let has = |m: Measure| {
            o.as_ref().and_then(|r| r.measure(m)).is_some()
                || n.as_ref().and_then(|r| r.measure(m)).is_some()
        };
        let measures: Vec<MeasureChange> = MEASURES
            .into_iter()
            .chain(Measure::CASE.into_iter().filter(|&m| has(m)))
            .map(|m| {
                let (ov, nv) = (
                    o.as_ref().and_then(|r| r.measure(m)),
                    n.as_ref().and_then(|r| r.measure(m)),
                );
                let rel = match (ov, nv) {
                    (Some(a), Some(b)) => relative_change(a, b),
                    _ => None,
                };
                let tolerance = tolerance_of(nc, &engine, m.name())
                    .or_else(|| tolerance_of(oc, &engine, m.name()));
                let drift = match (ov, nv, tolerance) {
                    (Some(a), Some(b), Some(t)) => {
                        rel.map_or(a != b, |d| d.abs() > DRIFT_SHARE * t)
                    }
                    _ => false,
                };
                MeasureChange {
                    measure: m.to_string(),
                    old: ov,
                    new: nv,
                    relative_change: rel,
                    tolerance,
                    drift,
                }
            })
            .collect();
        let ran = |r: &Option<RunRecord>| r.as_ref().is_some_and(|r| r.status == RunStatus::Ran);
        let (ow, nw) = (
            o.as_ref().and_then(|r| r.wall_time_s),
            n.as_ref().and_then(|r| r.wall_time_s),
        );
        entries.push(Entry {
            drift: measures.iter().any(|m| m.drift),
            lost: ran(&o) && !ran(&n),
            old_status: o.as_ref().map(|r| r.status),
            new_status: n.as_ref().map(|r| r.status),
            old_steps: o.as_ref().and_then(|r| r.steps),
            new_steps: n.as_ref().and_then(|r| r.steps),
            old_wall_time_s: ow,
            new_wall_time_s: nw,
            wall_time_ratio: match (ow, nw) {
                (Some(a), Some(b)) if a > 0.0 => Some(b / a),
                _ => None,
            },
            provenance: changes(&record_fields(o.as_ref()), &record_fields(n.as_ref())),
            run_provenance: changes(
                &run_fields(provenance::of_case(old, &case)),
                &run_fields(provenance::of_case(new, &case)),
            ),
            measures,
            case,
            engine,
        });
    }
    Ok(Diff {
        suite: new.suite.clone(),
        old_suite_hash: old.suite_hash.clone(),
        new_suite_hash: new.suite_hash.clone(),
        old_verdict: super::summary::verdict_word(old).into(),
        new_verdict: super::summary::verdict_word(new).into(),
        run_provenance,
        entries,
    })
}

fn status(s: Option<RunStatus>) -> &'static str {
    match s {
        None => "absent",
        Some(RunStatus::Ran) => "ran",
        Some(RunStatus::Failed) => "failed",
        Some(RunStatus::NotApplicable) => "not applicable",
    }
}

fn change_list(list: &[FieldChange]) -> String {
    list.iter()
        .map(|c| format!("{} {} -> {}", c.field, c.old, c.new))
        .collect::<Vec<_>>()
        .join("; ")
}

/// What changed with an entry: its engine's provenance, then the run's.
pub fn changed_with(e: &Entry) -> String {
    let mut parts: Vec<String> = Vec::new();
    if !e.provenance.is_empty() {
        parts.push(format!("{}: {}", e.engine, change_list(&e.provenance)));
    }
    if !e.run_provenance.is_empty() {
        parts.push(format!("run: {}", change_list(&e.run_provenance)));
    }
    if parts.is_empty() {
        "no provenance changed".into()
    } else {
        parts.join("; ")
    }
}

/// One line: DRIFT or NO DRIFT, with the counts.
pub fn headline(d: &Diff) -> String {
    let (drift, lost) = (d.drifted().count(), d.lost().count());
    format!(
        "{}: {drift} case/engine answer{} moved by more than {DRIFT_SHARE} of {} tolerance, {lost} \
         lost, of {} compared (verdict {} -> {})",
        if d.has_drift() { "DRIFT" } else { "NO DRIFT" },
        if drift == 1 { "" } else { "s" },
        if drift == 1 { "its" } else { "their" },
        d.entries.len(),
        d.old_verdict,
        d.new_verdict
    )
}

/// The diff as Markdown.
pub fn markdown(d: &Diff) -> String {
    let mut s = String::new();
    let cell = |t: &str| t.replace('|', "/").replace('\n', " ");
    let v = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.9e}"));
    let rel = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:+.3e}"));
    let _ = writeln!(
        s,
        "# Cross-check diff: {}\n\n**{}**\n",
        d.suite,
        headline(d)
    );
    let _ = writeln!(
        s,
        "Changes are (new - old) / |old|; drift is a change above {DRIFT_SHARE} of the tightest \
         tolerance the case holds that engine's measure to.\n"
    );
    s.push_str("## What changed in the run\n\n");
    if d.run_provenance.is_empty() {
        s.push_str("Nothing: the same build, machine and settings.\n\n");
    }
    for c in &d.run_provenance {
        let _ = writeln!(s, "- {}: {} -> {}", c.field, cell(&c.old), cell(&c.new));
    }
    if !d.run_provenance.is_empty() {
        s.push('\n');
    }
    let flagged: Vec<&Entry> = d.entries.iter().filter(|e| e.drift || e.lost).collect();
    if !flagged.is_empty() {
        s.push_str("## Drift\n\n| case | engine | measure | old | new | change | tolerance | changed with it |\n|---|---|---|---|---|---|---|---|\n");
        for e in flagged {
            if e.lost {
                let _ = writeln!(
                    s,
                    "| {} | {} | (run) | {} | {} | answer lost | - | {} |",
                    cell(&e.case),
                    cell(&e.engine),
                    status(e.old_status),
                    status(e.new_status),
                    cell(&changed_with(e))
                );
            }
            for m in e.measures.iter().filter(|m| m.drift) {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} | {} | {} | {} |",
                    cell(&e.case),
                    cell(&e.engine),
                    m.measure,
                    v(m.old),
                    v(m.new),
                    rel(m.relative_change),
                    m.tolerance.map_or("-".into(), |t| format!("{t:.0e}")),
                    cell(&changed_with(e))
                );
            }
        }
        s.push('\n');
    }
    s.push_str("## Every case and engine\n\n| case | engine | status | ");
    s.push_str(&MEASURES.map(|m| m.name()).join(" | "));
    s.push_str(" | load case measures | steps | wall new/old | provenance changed |\n|");
    s.push_str(&"---|".repeat(MEASURES.len() + 7));
    s.push('\n');
    for e in &d.entries {
        let st = if e.old_status == e.new_status {
            status(e.new_status).to_string()
        } else {
            format!("{} -> {}", status(e.old_status), status(e.new_status))
        };
        let mut line = format!("| {} | {} | {st} |", cell(&e.case), cell(&e.engine));
        let flag = |m: &MeasureChange| if m.drift { " **drift**" } else { "" };
        let (bending, case): (Vec<&MeasureChange>, Vec<&MeasureChange>) = e
            .measures
            .iter()
            .partition(|m| MEASURES.iter().any(|b| b.name() == m.measure));
        for m in bending {
            let _ = write!(line, " {}{} |", rel(m.relative_change), flag(m));
        }
        let case: Vec<String> = case
            .iter()
            .map(|m| format!("{} {}{}", m.measure, rel(m.relative_change), flag(m)))
            .collect();
        let _ = write!(
            line,
            " {} |",
            if case.is_empty() {
                "-".to_string()
            } else {
                case.join("; ")
            }
        );
        let steps = |x: Option<u64>| x.map_or("-".to_string(), |n| n.to_string());
        let _ = writeln!(
            s,
            "{line} {} |  {} | {} |",
            if e.old_steps == e.new_steps {
                steps(e.new_steps)
            } else {
                format!("{} -> {}", steps(e.old_steps), steps(e.new_steps))
            },
            e.wall_time_ratio.map_or("-".into(), |r| format!("{r:.2}")),
            if e.provenance.is_empty() && e.run_provenance.is_empty() {
                "-".to_string()
            } else {
                cell(&changed_with(e))
            }
        );
    }
    s
}
