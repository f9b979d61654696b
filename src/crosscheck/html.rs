//! report.html: the agreement report as one self-contained page (no external file, style sheet
//! or script): the verdict, the provenance, per case its summary, runs and rows tables and every
//! plot inline as SVG, readable from a CI artifact in any browser. The page is also well-formed
//! XML (every element closed, no named entities but XML's own), so that a test can parse it.
//!
//! Each case is a `<section id="case-N" data-case="ID">`; each engine a column of its summary
//! table, `<th data-engine="NAME">`.

use super::junit::escape;
use super::plots::{charts, plot_file};
use super::summary::{
    case_line, engine_rows, history_notes, power, power_lines, power_sensitivities,
    provenance_lines, runs, start_lines, summary, theory_rows, verdict_word, Cell, Table,
    POWER_LEGEND,
};
use super::{CaseReport, Report};
use crate::error::Result;
use std::fmt::Write as _;

const STYLE: &str = "body{font-family:sans-serif;margin:1.5em;max-width:110em;color:#222}\
table{border-collapse:collapse;margin:0.6em 0;font-size:0.9em}\
th,td{border:1px solid #bbb;padding:0.2em 0.5em;text-align:left;vertical-align:top}\
th{background:#eee}\
.fail{color:#b00000;font-weight:bold}.pass{color:#006000;font-weight:bold}\
.incomplete{color:#a06000;font-weight:bold}\
.plots{display:flex;flex-wrap:wrap;gap:0.5em}.plots svg{max-width:100%;height:auto}\
figure{margin:0}figcaption{font-size:0.8em;color:#555}td.sub{padding-left:1.5em}";

/// The whole report as one HTML page.
pub fn html(rep: &Report) -> Result<String> {
    let mut s = String::new();
    let title = escape(&format!("Cross-check report: {}", rep.suite));
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n\
         <title>{title}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{title}</h1>\n"
    );
    if !rep.description.is_empty() {
        let _ = writeln!(s, "<p>{}</p>", escape(&rep.description));
    }
    let rows: Vec<_> = rep.rows().collect();
    let count = |v| rows.iter().filter(|r| r.verdict == v).count();
    let word = verdict_word(rep);
    let class = match word {
        "PASS" => "pass",
        "FAIL" => "fail",
        _ => "incomplete",
    };
    let done = rep.cases.iter().filter(|c| c.complete).count();
    let _ = writeln!(
        s,
        "<p id=\"verdict\" data-verdict=\"{word}\"><span class=\"{class}\">{word}</span> - {} rows: \
         {} PASS, {} FAIL, {} info; {} cases ({done} complete){}; wall time {:.1} s.</p>",
        rows.len(),
        count(super::compare::Verdict::Pass),
        count(super::compare::Verdict::Fail),
        count(super::compare::Verdict::Info),
        rep.cases.len(),
        rep.shard
            .map(|(i, n)| format!(", shard {i}/{n}"))
            .unwrap_or_default(),
        rep.wall_time_s
    );
    s.push_str("<h2>Provenance</h2>\n<ul>\n");
    for line in provenance_lines(rep) {
        let _ = writeln!(s, "<li>{}</li>", escape(&line));
    }
    s.push_str("</ul>\n<p>Cases:");
    for (k, c) in rep.cases.iter().enumerate() {
        let _ = write!(s, " <a href=\"#case-{k}\">{}</a>", escape(&c.case.id));
    }
    s.push_str("</p>\n");
    for (k, c) in rep.cases.iter().enumerate() {
        case_html(&mut s, k, c)?;
    }
    s.push_str("</body>\n</html>\n");
    Ok(s)
}

fn case_html(s: &mut String, k: usize, c: &CaseReport) -> Result<()> {
    let id = escape(&c.case.id);
    let _ = writeln!(
        s,
        "<section id=\"case-{k}\" data-case=\"{id}\">\n<h2>{id}</h2>\n<p>{}{}</p>",
        escape(&case_line(c)),
        if c.complete {
            ""
        } else {
            " <span class=\"incomplete\">Incomplete: some engines did not finish.</span>"
        }
    );
    if let Some((reference, t)) = summary(c) {
        let _ = writeln!(s, "<h3>Summary (reference: {})</h3>", escape(&reference));
        table(s, &t, "summary", true);
    }
    s.push_str("<h3>Runs</h3>\n");
    table(s, &runs(c), "runs", false);
    let starts = start_lines(c);
    if !starts.is_empty() {
        s.push_str("<ul>\n");
        for line in starts {
            let _ = writeln!(s, "<li>{}.</li>", escape(&line));
        }
        s.push_str("</ul>\n");
    }
    if let Some(t) = engine_rows(c) {
        s.push_str("<h3>Engine against engine</h3>\n");
        table(s, &t, "rows", false);
    }
    if let Some(t) = theory_rows(c) {
        s.push_str("<h3>Engines against theory</h3>\n");
        table(s, &t, "theory", false);
    }
    if let Some(t) = power(c) {
        let _ = writeln!(
            s,
            "<h3>What a PASS rules out</h3>\n<p>{}</p>",
            escape(POWER_LEGEND)
        );
        table(s, &t, "power", false);
        s.push_str("<ul>\n");
        for line in power_lines(c) {
            let _ = writeln!(s, "<li>{}.</li>", escape(&line));
        }
        s.push_str("</ul>\n");
        if let Some(t) = power_sensitivities(c) {
            table(s, &t, "sensitivities", false);
        }
    }
    for note in history_notes(c) {
        let _ = writeln!(s, "<p class=\"note\">Note: {}.</p>", escape(&note));
    }
    s.push_str("<div class=\"plots\">\n");
    for (what, chart) in charts(c) {
        let svg = chart.to_svg()?;
        // Inline: no XML declaration inside the page.
        let svg = match svg.find("<svg") {
            Some(at) => &svg[at..],
            None => svg.as_str(),
        };
        let _ = writeln!(
            s,
            "<figure data-plot=\"{}\">\n{svg}\n<figcaption>{}</figcaption>\n</figure>",
            escape(what),
            escape(&plot_file(&c.case.id, what))
        );
    }
    s.push_str("</div>\n</section>\n");
    Ok(())
}

/// A table; with `engine_columns` the header cells after the first name engines
/// (`data-engine`).
fn table(s: &mut String, t: &Table, class: &str, engine_columns: bool) {
    let _ = write!(s, "<table class=\"{class}\">\n<tr>");
    for (k, h) in t.head.iter().enumerate() {
        if engine_columns && k > 0 {
            let _ = write!(s, "<th data-engine=\"{0}\">{0}</th>", escape(h));
        } else {
            let _ = write!(s, "<th>{}</th>", escape(h));
        }
    }
    s.push_str("</tr>\n");
    for row in &t.rows {
        s.push_str("<tr>");
        for c in row {
            match c {
                // A label indented in the Markdown ("  vs reference") is indented here too.
                Cell::Text(t) if t.starts_with(' ') => {
                    let _ = write!(s, "<td class=\"sub\">{}</td>", escape(t.trim_start()));
                }
                Cell::Text(t) => {
                    let _ = write!(s, "<td>{}</td>", escape(t));
                }
                Cell::Strong(t) => {
                    let _ = write!(s, "<td class=\"fail\">{}</td>", escape(t));
                }
            }
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</table>\n");
}
