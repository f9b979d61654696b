//! The agreement report: report.md (tables to read), report.json (everything, for scripts),
//! rows.csv and runs.csv, per case four SVG plots (plots.rs), report.junit.xml (one test case
//! per case and engine, for CI pages: junit.rs) and report.html (one file with every table and
//! plot inline: html.rs).

use super::compare::Verdict;
use super::plots::{charts, plot_file, write_plots};
use super::summary::{
    case_line, engine_rows, history_notes, power, power_lines, power_sensitivities,
    provenance_lines, runs, start_lines, summary, theory_rows, verdict_word, Cell, Table,
    POWER_LEGEND,
};
use super::{html, junit, CaseReport, Report};
use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Writes the whole report into `dir`: report.json, rows.csv, runs.csv, every case's plots,
/// report.junit.xml, report.html and report.md.
pub fn write_all(dir: &Path, rep: &Report) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::report::output::write_json(&dir.join("report.json"), rep)?;
    write_rows_csv(&dir.join("rows.csv"), rep)?;
    write_runs_csv(&dir.join("runs.csv"), rep)?;
    for c in &rep.cases {
        write_plots(dir, c)?;
    }
    write_file(&dir.join("report.junit.xml"), &junit::junit_xml(rep))?;
    write_file(&dir.join("report.html"), &html::html(rep)?)?;
    write_markdown(dir, rep)
}

/// Writes `text` beside `path` and renames it there: a reader never sees half a file.
fn write_file(path: &Path, text: &str) -> Result<()> {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    std::fs::write(&tmp, text).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Writes what a running suite has so far: report.json, report.junit.xml and report.md (which
/// say it is partial while a case is incomplete) and the plots of case `case` (the one whose
/// run just finished). report.html, with every plot inline, is written at the end.
pub fn write_progress(dir: &Path, rep: &Report, case: usize) -> Result<()> {
    crate::report::output::write_json(&dir.join("report.json"), rep)?;
    if let Some(c) = rep.cases.get(case) {
        write_plots(dir, c)?;
    }
    write_file(&dir.join("report.junit.xml"), &junit::junit_xml(rep))?;
    write_markdown(dir, rep)
}

fn write_markdown(dir: &Path, rep: &Report) -> Result<()> {
    write_file(&dir.join("report.md"), &markdown(rep))
}

/// A table as Markdown: cells one line each, `|` written as `/`, emphasised cells bold.
fn markdown_table(s: &mut String, t: &Table) {
    let cell = |c: &str| c.replace('|', "/").replace('\n', " ");
    // An empty cell is one space between its bars (`| |`), as the summary's blank corner.
    let line = |cells: Vec<String>| {
        let mut line = String::from("|");
        for c in cells {
            if c.is_empty() {
                line.push_str(" |");
            } else {
                let _ = write!(line, " {c} |");
            }
        }
        line
    };
    let _ = writeln!(s, "{}", line(t.head.iter().map(|h| cell(h)).collect()));
    let _ = writeln!(s, "|{}", "---|".repeat(t.head.len()));
    for row in &t.rows {
        let cells: Vec<String> = row
            .iter()
            .map(|c| match c {
                Cell::Text(t) => cell(t),
                Cell::Strong(t) => format!("**{}**", cell(t)),
            })
            .collect();
        let _ = writeln!(s, "{}", line(cells));
    }
}

/// The whole report as Markdown.
pub fn markdown(rep: &Report) -> String {
    let mut s = String::new();
    let rows: Vec<_> = rep.rows().collect();
    let count = |v: Verdict| rows.iter().filter(|r| r.verdict == v).count();
    let _ = writeln!(s, "# Cross-check report: {}\n", rep.suite);
    if !rep.description.is_empty() {
        let _ = writeln!(s, "{}\n", rep.description);
    }
    let done = rep.cases.iter().filter(|c| c.complete).count();
    if done < rep.cases.len() {
        let _ = writeln!(
            s,
            "**PARTIAL REPORT: {done} of {} cases complete.** The suite is still running, or was \
             stopped before it finished; the verdict below covers only what has run and is not \
             the suite's.\n",
            rep.cases.len()
        );
    }
    let _ = writeln!(
        s,
        "**{}** - {} rows: {} PASS, {} FAIL, {} info; {} cases{}; wall time {:.1} s.\n",
        verdict_word(rep),
        rows.len(),
        count(Verdict::Pass),
        count(Verdict::Fail),
        count(Verdict::Info),
        rep.cases.len(),
        rep.shard
            .map(|(i, n)| format!(" (shard {i}/{n})"))
            .unwrap_or_default(),
        rep.wall_time_s
    );
    let _ = writeln!(s, "Provenance:\n");
    for line in provenance_lines(rep) {
        let _ = writeln!(s, "- {line}");
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Relative differences are (a - b) / b. Linear-regime rows hold every engine against the exact \
         small-strain solve at a scaled-down load; full-load rows hold the geometrically exact engines \
         against each other. Each case opens with a summary: one column per engine, its measures and \
         their difference to the case's reference run (the exact small-strain solve in the linear \
         regime; at full load the native geometrically exact static solve when the case runs it, else \
         the native explicit engine), its verdict over every row it is in, steps, residual and time. \
         Theory rows say how far each engine is from Eq. 8 and beam theory; they pass or fail only \
         where the suite gives a tolerance.\n"
    );
    for c in &rep.cases {
        case_markdown(&mut s, c);
    }
    s
}

fn case_markdown(s: &mut String, c: &CaseReport) {
    let _ = writeln!(
        s,
        "## {}\n\n{}{}\n",
        c.case.id,
        case_line(c),
        if c.complete {
            ""
        } else {
            " **Incomplete: some engines did not finish.**"
        }
    );
    if let Some((reference, table)) = summary(c) {
        let _ = writeln!(s, "Summary (reference: {reference}).\n");
        markdown_table(s, &table);
        let _ = writeln!(s);
    }
    markdown_table(s, &runs(c));
    let starts = start_lines(c);
    if !starts.is_empty() {
        let _ = writeln!(s);
    }
    for line in starts {
        let _ = writeln!(s, "- {line}.");
    }
    if let Some(t) = engine_rows(c) {
        let _ = writeln!(s);
        markdown_table(s, &t);
    }
    if let Some(t) = theory_rows(c) {
        let _ = writeln!(s);
        markdown_table(s, &t);
    }
    if let Some(t) = power(c) {
        let _ = writeln!(s, "\n{POWER_LEGEND}\n");
        markdown_table(s, &t);
        let _ = writeln!(s);
        for line in power_lines(c) {
            let _ = writeln!(s, "- {line}.");
        }
        if let Some(t) = power_sensitivities(c) {
            let _ = writeln!(s);
            markdown_table(s, &t);
            let _ = writeln!(s);
        }
    }
    for note in history_notes(c) {
        let _ = writeln!(s, "\nNote: {note}.");
    }
    // The plots write_plots writes for the case, by their titles.
    let images: Vec<String> = charts(c)
        .iter()
        .map(|(what, chart)| format!("![{}]({})", chart.title, plot_file(&c.case.id, what)))
        .collect();
    if !images.is_empty() {
        let _ = writeln!(s, "\n{}\n", images.join(" "));
    }
}

fn write_rows_csv(path: &Path, rep: &Report) -> Result<()> {
    let io = |e: csv::Error| Error::Other(format!("{}: {e}", path.display()));
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    w.write_record([
        "case",
        "kind",
        "a",
        "b",
        "measure",
        "value_a",
        "value_b",
        "relative_difference",
        "tolerance",
        "verdict",
        "note",
    ])
    .map_err(io)?;
    let o = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
    for r in rep.rows() {
        w.write_record([
            r.case.clone(),
            r.kind.clone(),
            r.a.clone(),
            r.b.clone(),
            r.measure.clone(),
            o(r.value_a),
            o(r.value_b),
            o(r.relative_difference),
            o(r.tolerance),
            format!("{:?}", r.verdict).to_uppercase(),
            r.note.clone(),
        ])
        .map_err(io)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

fn write_runs_csv(path: &Path, rep: &Report) -> Result<()> {
    let io = |e: csv::Error| Error::Other(format!("{}: {e}", path.display()));
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    w.write_record([
        "case",
        "engine",
        "status",
        "bond_model",
        "deflection_m",
        "sigma11_bottom_pa",
        "sigma11_top_pa",
        "stiffness_eq14_pa",
        "steps",
        "residual",
        "wall_time_s",
        "ns_per_bond_step",
        "reason",
    ])
    .map_err(io)?;
    let o = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
    for c in &rep.cases {
        for r in &c.records {
            w.write_record([
                r.case.clone(),
                r.engine.clone(),
                format!("{:?}", r.status),
                r.bond_model.clone(),
                o(r.deflection_m),
                o(r.sigma11_bottom_pa),
                o(r.sigma11_top_pa),
                o(r.stiffness_eq14_pa),
                r.steps.map(|n| n.to_string()).unwrap_or_default(),
                o(r.residual),
                o(r.wall_time_s),
                o(r.ns_per_bond_step),
                r.reason.clone().unwrap_or_default(),
            ])
            .map_err(io)?;
        }
    }
    w.flush().map_err(|e| Error::io(path, e))
}
