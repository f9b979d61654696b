//! The verdict of each planted fault on each engine and case, against what it should be
//! (`predict`), and the table of them (mutations.md, mutations.json).

use super::log::Log;
use super::plant::Family;
use super::predict::{expected, Changes, Effect, Expected, Held};
use super::Fault;
use crate::crosscheck::compare::Verdict;
use crate::crosscheck::{CaseReport, Report};
use crate::measure::Measure;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// What happened to one fault on one engine and case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// FAIL, as it had to (or may, near a tolerance).
    Caught,
    /// PASS where it had to FAIL.
    Missed,
    /// PASS, as it had to (or may).
    Passed,
    /// FAIL where the answer cannot have moved past a tolerance (or the untouched run fails).
    FalseAlarm,
    NotApplicable,
    /// The fault could not be planted or its run could not be read.
    Error,
}

impl Outcome {
    fn word(self) -> &'static str {
        match self {
            Outcome::Caught => "caught",
            Outcome::Missed => "MISSED",
            Outcome::Passed => "passed",
            Outcome::FalseAlarm => "FALSE ALARM",
            Outcome::NotApplicable => "n/a",
            Outcome::Error => "ERROR",
        }
    }

    /// Whether it counts against the suite.
    pub fn is_problem(self) -> bool {
        matches!(self, Outcome::Missed | Outcome::FalseAlarm | Outcome::Error)
    }
}

/// One fault on one engine and one case.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cell {
    pub case: String,
    pub engine: String,
    /// What the wrapper planted, in words (None: nothing was planted).
    pub planted: Option<String>,
    pub expected: Expected,
    pub outcome: Outcome,
    pub predicted: Changes,
    /// The faulty run's measures against the untouched run's.
    pub observed: Changes,
    pub detail: String,
}

/// One fault over the suite.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FaultRow {
    pub spec: String,
    pub cells: Vec<Cell>,
    /// Where the fault's suite run is (report, run directories, log).
    pub dir: String,
}

/// The whole mutation run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MutationReport {
    pub suite: String,
    pub engines: Vec<String>,
    pub faults: Vec<FaultRow>,
    /// Per case and engine, the terms no measure of the untouched run moves with.
    pub blind: Vec<String>,
    pub passed: bool,
    pub wall_time_s: f64,
}

/// The engine's held measures on the untouched run of a case.
pub fn held(cr: &CaseReport, engine: &str) -> Vec<Held> {
    cr.rows
        .iter()
        .filter(|r| r.kind == "engine" && r.a == engine)
        .filter_map(|r| {
            Some(Held {
                measure: Measure::parse(&r.measure)?,
                difference: r.relative_difference?,
                tolerance: r.tolerance?,
            })
        })
        .collect()
}

fn observed(base: &CaseReport, run: &CaseReport, engine: &str) -> Changes {
    let rec = |c: &CaseReport| c.records.iter().find(|r| r.engine == engine).cloned();
    let (Some(a), Some(b)) = (rec(base), rec(run)) else {
        return Changes::default();
    };
    let rel = |m: Measure| match (a.measure(m), b.measure(m)) {
        (Some(x), Some(y)) if x != 0.0 => Some((y - x) / x),
        _ => None,
    };
    let mut case = crate::model::loadcase::CaseValues::default();
    case.set_named(&Measure::CASE.map(rel));
    Changes {
        deflection: rel(Measure::Deflection),
        sigma11_bottom: rel(Measure::Sigma11Bottom),
        sigma11_top: rel(Measure::Sigma11Top),
        stiffness_eq14: rel(Measure::StiffnessEq14),
        case,
    }
}

/// Why the engine's rows on a case fail, in one line, and whether a measure row is among them
/// (else only the run itself failed: refused by one of its checks). None: none fails.
fn failures(cr: &CaseReport, engine: &str) -> Option<(String, bool)> {
    let failing: Vec<&crate::crosscheck::compare::Row> = cr
        .rows
        .iter()
        .filter(|r| r.a == engine && r.verdict == Verdict::Fail)
        .collect();
    let by_measures = failing
        .iter()
        .any(|r| Measure::parse(&r.measure).is_some() && r.relative_difference.is_some());
    let f: Vec<String> = failing
        .iter()
        .map(|r| match (r.relative_difference, r.tolerance) {
            (Some(d), Some(t)) => format!("{} {d:+.2e} vs {t:.1e}", r.measure),
            _ => format!(
                "{}: {}",
                r.measure,
                crate::names::one_line(&r.note)
                    .chars()
                    .take(160)
                    .collect::<String>()
            ),
        })
        .collect();
    (!f.is_empty()).then(|| (f.join("; "), by_measures))
}

/// Everything one cell needs.
pub struct Inputs<'a> {
    pub fault: Option<&'a Fault>,
    pub family: Family,
    pub effect: &'a Effect,
    pub base: &'a CaseReport,
    pub run: Option<&'a CaseReport>,
    pub particles: usize,
}

/// The cell of one fault on one engine and case.
pub fn cell(i: &Inputs) -> Cell {
    let engine = i.family.engine();
    let mut c = Cell {
        case: i.base.case.id.clone(),
        engine: engine.to_string(),
        planted: None,
        expected: Expected::NotApplicable,
        outcome: Outcome::Error,
        predicted: match i.effect {
            Effect::Changes(ch, _) => *ch,
            _ => Changes::default(),
        },
        observed: Changes::default(),
        detail: String::new(),
    };
    let Some(fault) = i.fault else {
        c.outcome = Outcome::NotApplicable;
        c.detail = "nothing to plant: the suite cannot see the term on this engine".into();
        return c;
    };
    let untouched = *fault == Fault::None;
    let (exp, why) = if untouched {
        (Expected::Pass, "the untouched run".to_string())
    } else {
        expected(i.effect, &held(i.base, engine))
    };
    c.expected = exp;
    let Some(run) = i.run else {
        c.detail = "the fault's suite run wrote no report (see its crosscheck.log)".into();
        return c;
    };
    let Some(rec) = run.records.iter().find(|r| r.engine == engine) else {
        c.detail = format!("{engine} has no record in the fault's report");
        return c;
    };
    let log = rec.run_dir.as_deref().and_then(|d| Log::read(Path::new(d)));
    let Some(log) = log else {
        c.outcome = if rec.status == crate::crosscheck::record::RunStatus::NotApplicable {
            Outcome::NotApplicable
        } else {
            Outcome::Error
        };
        c.detail = format!(
            "no wrapper log in {engine}'s run directory ({}): the fault was not planted",
            rec.reason.as_deref().unwrap_or("no run directory kept")
        );
        return c;
    };
    if let Some(e) = &log.error {
        c.detail = format!("planting failed: {e}");
        return c;
    }
    let plane_row = log.particles.is_some_and(|n| n != i.particles);
    let targeted = matches!(
        fault,
        Fault::RemoveBond | Fault::HalveBond { .. } | Fault::FreeSupport
    );
    if let Some(why) = &log.not_applicable {
        c.outcome = if exp == Expected::NotApplicable || plane_row {
            Outcome::NotApplicable
        } else {
            Outcome::Error
        };
        c.detail = format!("not planted: {why}");
        return c;
    }
    if exp == Expected::NotApplicable {
        c.outcome = Outcome::Error;
        c.detail = format!("planted, but the prediction says it does not apply: {why}");
        return c;
    }
    if plane_row && targeted {
        c.outcome = Outcome::NotApplicable;
        c.detail = format!(
            "{engine} ran the plane problem's row ({} of {} balls): one bond there stands for \
             a row of them (run the case with full_model = true)",
            log.particles.unwrap_or(0),
            i.particles
        );
        return c;
    }
    if let Effect::Changes(_, target) = i.effect {
        let (mut a, mut b) = (target.clone(), log.target.clone());
        a.sort_unstable();
        b.sort_unstable();
        if a != b {
            c.detail = format!(
                "the wrapper planted on particles {:?}, the prediction is for {:?}",
                log.target, target
            );
            return c;
        }
    }
    c.planted = (!untouched).then(|| log.notes.join("; "));
    c.observed = observed(i.base, run, engine);
    let failed = failures(run, engine);
    // A small real fault may be refused by a check of the run that is tighter than any
    // tolerance (ESyS's load wall, checked to 1e-8): caught, not a false alarm. The untouched
    // run and a fault that cannot change the answer must not fail at all.
    c.outcome = match (exp, &failed) {
        (_, Some(_)) if untouched => Outcome::FalseAlarm,
        (Expected::Catch | Expected::Marginal, Some(_)) => Outcome::Caught,
        (Expected::Pass, Some((_, false))) => Outcome::Caught,
        (Expected::Catch, None) => Outcome::Missed,
        (_, None) => Outcome::Passed,
        (_, Some(_)) => Outcome::FalseAlarm,
    };
    c.detail = match failed {
        Some((f, false)) if exp == Expected::Pass && !untouched => format!(
            "FAIL by a check of the run, tighter than the measures' tolerances: {f} (the \
             measures alone: {why})"
        ),
        Some((f, _)) => format!("FAIL: {f} (expected: {why})"),
        None => format!("PASS (expected: {why})"),
    };
    c
}

impl MutationReport {
    pub fn refresh(&mut self) {
        self.passed = self
            .faults
            .iter()
            .flat_map(|f| &f.cells)
            .all(|c| !c.outcome.is_problem());
    }

    fn count(&self, o: Outcome) -> usize {
        self.faults
            .iter()
            .flat_map(|f| &f.cells)
            .filter(|c| c.outcome == o)
            .count()
    }

    /// The verdict line.
    pub fn headline(&self) -> String {
        format!(
            "{}: {} faults on {}: {} caught, {} missed, {} passed, {} false alarms, {} not \
             applicable, {} errors",
            if self.passed { "PASS" } else { "FAIL" },
            self.faults.len(),
            self.engines.join(", "),
            self.count(Outcome::Caught),
            self.count(Outcome::Missed),
            self.count(Outcome::Passed),
            self.count(Outcome::FalseAlarm),
            self.count(Outcome::NotApplicable),
            self.count(Outcome::Error),
        )
    }

    /// mutations.md: the fault x engine table, every cell in detail, and what the suite cannot
    /// see.
    pub fn markdown(&self, command: &str) -> String {
        let mut s = format!(
            "# Mutation run: {}\n\n**{}**\n\n",
            self.suite,
            self.headline()
        );
        let _ = writeln!(
            s,
            "Regenerate: `{command}`. Each fault is planted by a wrapper named by the engine's \
             executable override, in the files the code reads (or, for the returned \
             displacements, in what it wrote); the suite then runs as it always does. \
             \"caught\": the engine's rows FAIL; a fault must be caught when its predicted \
             change (the exact solve of the Model with the same fault) moves a measure past its \
             tolerance plus the untouched run's difference (plus {:.0} % of the tolerance); it \
             must pass when every measure stays inside that margin; near it either verdict is \
             right (marked marginal). Wall time {:.0} s.\n",
            super::predict::MARGIN * 100.0,
            self.wall_time_s
        );
        let mut head = "| fault |".to_string();
        let mut rule = "|---|".to_string();
        for e in &self.engines {
            head += &format!(" {e} |");
            rule += "---|";
        }
        let _ = writeln!(s, "{head}\n{rule}");
        for f in &self.faults {
            let mut line = format!("| `{}` |", f.spec);
            for e in &self.engines {
                let cells: Vec<String> = f
                    .cells
                    .iter()
                    .filter(|c| &c.engine == e)
                    .map(|c| {
                        let marginal = if c.expected == Expected::Marginal {
                            " (marginal)"
                        } else if c.expected == Expected::CannotChange {
                            " (cannot change the answer)"
                        } else {
                            ""
                        };
                        format!("{}{marginal} {}", c.outcome.word(), c.case)
                    })
                    .collect();
                line += &format!(
                    " {} |",
                    if cells.is_empty() {
                        "-".into()
                    } else {
                        cells.join("; ")
                    }
                );
            }
            let _ = writeln!(s, "{line}");
        }
        let _ = writeln!(
            s,
            "\n## Every cell\n\n| fault | case | engine | expected | outcome | predicted \
             deflection | observed deflection | predicted sigma11 bottom | observed sigma11 \
             bottom | detail |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        let sg = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:+.2e}"));
        for f in &self.faults {
            for c in &f.cells {
                let detail = match &c.planted {
                    Some(p) => format!("{}; planted: {p}", c.detail),
                    None => c.detail.clone(),
                };
                let _ = writeln!(
                    s,
                    "| `{}` | {} | {} | {:?} | {} | {} | {} | {} | {} | {} |",
                    f.spec,
                    c.case,
                    c.engine,
                    c.expected,
                    c.outcome.word(),
                    sg(c.predicted.deflection),
                    sg(c.observed.deflection),
                    sg(c.predicted.sigma11_bottom),
                    sg(c.observed.sigma11_bottom),
                    detail.replace('|', "/")
                );
            }
        }
        let _ = writeln!(s, "\n## What the suite cannot see\n");
        for f in &self.faults {
            for c in f
                .cells
                .iter()
                .filter(|c| c.expected == Expected::CannotChange && c.outcome == Outcome::Passed)
            {
                let _ = writeln!(
                    s,
                    "- `{}` on {} ({}): {}",
                    f.spec, c.engine, c.case, c.detail
                );
            }
        }
        for b in &self.blind {
            let _ = writeln!(s, "- {b}");
        }
        s
    }
}

/// Per case and engine of the untouched report, the terms its rows cannot see.
pub fn blind_terms(rep: &Report) -> Vec<String> {
    let mut out = Vec::new();
    for c in &rep.cases {
        let Some(p) = &c.power else { continue };
        for e in &p.engines {
            let blind = e.blind();
            if !blind.is_empty() {
                out.push(format!(
                    "{} on {}: no measure moves with the {}",
                    e.engine,
                    c.case.id,
                    blind.join(" or the ")
                ));
            }
        }
    }
    out
}
