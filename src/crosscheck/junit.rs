//! report.junit.xml: the agreement report as CI systems read test results. One `testsuite` per
//! case, one `testcase` per case and engine (its time the engine's wall time), so that a CI page
//! names the case and the engine that failed:
//! - a failure lists the FAIL rows the engine is answerable for: its own run rows and theory
//!   rows, and the engine rows it is in as the engine held against the case's reference run
//!   (both engines of a row when neither is the reference, or no reference ran);
//! - an engine the suite marks not applicable, or whose rows are all informational (held to no
//!   tolerance), is `skipped`, with the reason: nothing was checked;
//! - an engine of an incomplete case that has not finished is an `error`;
//! - in a complete case without a single row held to a tolerance (the report FAILs it: it
//!   checked nothing) every engine that ran fails.
//!
//! The layout follows the JUnit format as Ant's formatter writes it and Jenkins reads it
//! (tests/fixtures/junit/junit.xsd, checked in tests/report_formats.rs).

use super::compare::{Row, Verdict};
use super::provenance;
use super::record::{RunRecord, RunStatus};
use super::{all_engines, CaseReport, Report};
use std::fmt::Write as _;

/// What one case and engine came to.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Passed,
    /// The FAIL rows the engine is answerable for (or why the case checked nothing).
    Failed {
        message: String,
        details: String,
    },
    Skipped {
        message: String,
    },
    /// It has not finished (an incomplete report).
    Error {
        message: String,
    },
}

/// `text` for XML 1.0 text and attribute values: the five markup characters escaped, characters
/// XML 1.0 does not allow (control characters other than tab, newline and carriage return)
/// written as U+FFFD.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// The engines a FAIL row of `c` is answered by (see the module's rules).
pub fn answerable(c: &CaseReport, row: &Row) -> Vec<String> {
    if row.kind != "engine" || row.b.is_empty() {
        return vec![row.a.clone()];
    }
    let record = |e: &str| c.records.iter().find(|r| r.engine == e);
    if row.value_a.is_none() && row.value_b.is_none() {
        // "X did not run": the one that did not.
        let not_ran: Vec<String> = [&row.a, &row.b]
            .into_iter()
            .filter(|e| record(e).is_some_and(|r| r.status != RunStatus::Ran))
            .cloned()
            .collect();
        if !not_ran.is_empty() {
            return not_ran;
        }
    }
    // A held row is (engine, its reference): the engine answers for it (a reference's own
    // failure is its failure row).
    vec![row.a.clone()]
}

/// One line of a failing row: what was compared, the values, the difference and the tolerance.
pub fn row_line(row: &Row) -> String {
    let v = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.9e}"));
    let against = if row.b.is_empty() {
        String::new()
    } else {
        format!(" against {}", row.b)
    };
    format!(
        "{}{against}, {}: {} vs {}, (a-b)/b {}, tolerance {}: {}",
        row.a,
        row.measure,
        v(row.value_a),
        v(row.value_b),
        row.relative_difference
            .map_or("-".to_string(), |d| format!("{d:+.3e}")),
        row.tolerance
            .map_or("none".to_string(), |t| format!("{t:.0e}")),
        crate::names::one_line(&row.note)
    )
}

/// What case `c` came to for `engine`.
pub fn outcome(c: &CaseReport, engine: &str) -> Outcome {
    let Some(r) = c.records.iter().find(|r| r.engine == engine) else {
        return Outcome::Error {
            message: "did not finish: the suite was stopped, or is still running".into(),
        };
    };
    if r.status == RunStatus::NotApplicable {
        return Outcome::Skipped {
            message: format!(
                "not applicable: {}",
                crate::names::one_line(r.reason.as_deref().unwrap_or_default())
            ),
        };
    }
    let fails: Vec<&Row> = c
        .rows
        .iter()
        .filter(|row| row.verdict == Verdict::Fail)
        .filter(|row| answerable(c, row).iter().any(|e| e == engine))
        .collect();
    if !fails.is_empty() {
        return Outcome::Failed {
            message: format!(
                "{} row{} FAIL: {}",
                fails.len(),
                if fails.len() == 1 { "" } else { "s" },
                row_line(fails[0])
            ),
            details: fails
                .iter()
                .map(|row| row_line(row))
                .collect::<Vec<_>>()
                .join("\n"),
        };
    }
    let checked = |row: &&Row| row.verdict != Verdict::Info;
    if c.complete && !c.rows.iter().any(|row| checked(&row)) {
        return Outcome::Failed {
            message: "the case checked nothing: none of its rows is held to a tolerance".into(),
            details: String::new(),
        };
    }
    let held = c
        .rows
        .iter()
        .filter(checked)
        .any(|row| row.a == engine || row.b == engine);
    if !held {
        return Outcome::Skipped {
            message: "held to no tolerance in this case: its rows are informational".into(),
        };
    }
    Outcome::Passed
}

/// The report as JUnit XML.
pub fn junit_xml(rep: &Report) -> String {
    let mut suites = String::new();
    let (mut tests, mut failures, mut errors, mut skipped) = (0, 0, 0, 0);
    for c in &rep.cases {
        let engines = match super::bond_model_of(c) {
            Some(b) => all_engines(&c.case, b),
            None => c.case.engines.clone(),
        };
        let mut cases = String::new();
        let (mut f, mut e, mut s, mut time) = (0, 0, 0, 0.0);
        for engine in &engines {
            let record = c.records.iter().find(|r| &r.engine == engine);
            let t = record.and_then(|r| r.wall_time_s).unwrap_or(0.0);
            time += t;
            let _ = writeln!(
                cases,
                "    <testcase name=\"{}\" classname=\"{}\" time=\"{t:.3}\">",
                escape(engine),
                escape(&format!("{}.{}", rep.suite, c.case.id)),
            );
            match outcome(c, engine) {
                Outcome::Passed => {}
                Outcome::Skipped { message } => {
                    s += 1;
                    let _ = writeln!(cases, "      <skipped message=\"{}\"/>", escape(&message));
                }
                Outcome::Error { message } => {
                    e += 1;
                    let _ = writeln!(
                        cases,
                        "      <error message=\"{}\" type=\"incomplete\"/>",
                        escape(&message)
                    );
                }
                Outcome::Failed { message, details } => {
                    f += 1;
                    let _ = writeln!(
                        cases,
                        "      <failure message=\"{}\" type=\"crosscheck\">{}</failure>",
                        escape(&message),
                        escape(&details)
                    );
                }
            }
            if let Some(r) = record {
                let _ = writeln!(
                    cases,
                    "      <system-out>{}</system-out>",
                    escape(&record_text(r))
                );
            }
            cases.push_str("    </testcase>\n");
        }
        tests += engines.len();
        failures += f;
        errors += e;
        skipped += s;
        let world = provenance::of_case(rep, &c.case.id);
        let mut props = vec![("suite_hash", rep.suite_hash.clone())];
        if let Some(w) = world {
            props.extend(w.fields());
            props.push(("start_utc", w.start_utc.clone()));
            props.push(("end_utc", w.end_utc.clone()));
        }
        let _ = write!(
            suites,
            "  <testsuite name=\"{}\" package=\"{}\" tests=\"{}\" failures=\"{f}\" errors=\"{e}\" \
             skipped=\"{s}\" time=\"{time:.3}\"{}>\n    <properties>\n",
            escape(&c.case.id),
            escape(&rep.suite),
            engines.len(),
            world
                .map(|w| format!(
                    " timestamp=\"{}\"",
                    escape(w.start_utc.trim_end_matches('Z'))
                ))
                .unwrap_or_default(),
        );
        for (k, v) in props {
            let _ = writeln!(
                suites,
                "      <property name=\"{}\" value=\"{}\"/>",
                escape(k),
                escape(&v)
            );
        }
        suites.push_str("    </properties>\n");
        suites.push_str(&cases);
        suites.push_str("  </testsuite>\n");
    }
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- {skipped} of {tests} test cases skipped \
         (not applicable or held to no tolerance) -->\n<testsuites name=\"{}\" tests=\"{tests}\" \
         failures=\"{failures}\" errors=\"{errors}\" time=\"{:.3}\">\n{suites}</testsuites>\n",
        escape(&format!("bbr-dem crosscheck {}", rep.suite)),
        rep.wall_time_s
    )
}

/// What a test case's output shows: the engine's provenance, its measures, steps and residual,
/// or why it did not run.
fn record_text(r: &RunRecord) -> String {
    let mut out = format!(
        "provenance: {}\n",
        r.provenance
            .as_ref()
            .map_or("not reported by the engine".into(), provenance::line)
    );
    match r.status {
        RunStatus::Ran => {
            let v = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.9e}"));
            let _ = write!(
                out,
                "deflection_m {}, sigma11_bottom_pa {}, sigma11_top_pa {}, steps {}, residual {}",
                v(r.deflection_m),
                v(r.sigma11_bottom_pa),
                v(r.sigma11_top_pa),
                r.steps.map_or("direct".to_string(), |n| n.to_string()),
                r.residual.map_or("-".to_string(), |x| format!("{x:.3e}")),
            );
        }
        _ => {
            let _ = write!(
                out,
                "did not run: {}",
                r.reason.as_deref().unwrap_or("no reason recorded")
            );
        }
    }
    if let Some(d) = &r.run_dir {
        let _ = write!(out, "\nrun directory: {d}");
    }
    out
}
