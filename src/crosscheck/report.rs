//! The agreement report: report.md (tables to read), report.json (everything, for scripts),
//! rows.csv and runs.csv, and per case four SVG plots (plots.rs).

use super::compare::{reference_record, Verdict};
use super::plots::{plot_file, write_plots};
use super::record::RunStatus;
use super::suite::Regime;
use super::{CaseReport, Report};
use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Writes the whole report into `dir`: report.json, rows.csv, runs.csv, every case's plots and
/// report.md.
pub fn write_all(dir: &Path, rep: &Report) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::report::output::write_json(&dir.join("report.json"), rep)?;
    write_rows_csv(&dir.join("rows.csv"), rep)?;
    write_runs_csv(&dir.join("runs.csv"), rep)?;
    for c in &rep.cases {
        write_plots(dir, c)?;
    }
    write_markdown(dir, rep)
}

/// Writes what a running suite has so far: report.json, report.md (which says it is partial
/// while a case is incomplete) and the plots of case `case` (the one whose run just finished).
pub fn write_progress(dir: &Path, rep: &Report, case: usize) -> Result<()> {
    crate::report::output::write_json(&dir.join("report.json"), rep)?;
    if let Some(c) = rep.cases.get(case) {
        write_plots(dir, c)?;
    }
    write_markdown(dir, rep)
}

fn write_markdown(dir: &Path, rep: &Report) -> Result<()> {
    let path = dir.join("report.md");
    // Written beside and renamed: a reader never sees half a file.
    let tmp = dir.join(".report.md.tmp");
    std::fs::write(&tmp, markdown(rep)).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$e}"))
        .unwrap_or_else(|| "-".into())
}

fn pct(v: Option<f64>) -> String {
    v.map(|x| format!("{:+.2e}", x))
        .unwrap_or_else(|| "-".into())
}

fn verdict(v: Verdict) -> &'static str {
    match v {
        Verdict::Pass => "PASS",
        Verdict::Fail => "**FAIL**",
        Verdict::Info => "info",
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
        if done < rep.cases.len() {
            "INCOMPLETE"
        } else if rep.passed {
            "PASS"
        } else {
            "FAIL"
        },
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
    let regime = match c.case.regime {
        Regime::Linear => format!("linear regime, load x {:e}", c.case.load_scale),
        Regime::Full => "full load".to_string(),
    };
    let _ = writeln!(
        s,
        "## {}\n\nScene `{}` ({}), {} balls, {} bonds, {}: total load {:.6e} N.{}\n",
        c.case.id,
        c.scene_name,
        c.bond_model,
        c.particles,
        c.bonds,
        regime,
        c.load_n,
        if c.complete {
            ""
        } else {
            " **Incomplete: some engines did not finish.**"
        }
    );
    summary_table(s, c);
    let _ = writeln!(
        s,
        "| engine | model run | kinematics | deflection (m) | sigma11 bottom (Pa) | sigma11 top (Pa) | S Eq. 14 (Pa) | steps | residual | wall (s) | ns/bond/step |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &c.records {
        match r.status {
            RunStatus::Ran => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    r.engine,
                    r.bond_model,
                    r.kinematics.map(|k| format!("{k:?}")).unwrap_or_default(),
                    fmt_opt(r.deflection_m, 7),
                    fmt_opt(r.sigma11_bottom_pa, 6),
                    fmt_opt(r.sigma11_top_pa, 6),
                    fmt_opt(r.stiffness_eq14_pa, 6),
                    r.steps
                        .map(|n| n.to_string())
                        .unwrap_or_else(|| "direct".into()),
                    fmt_opt(r.residual, 1),
                    r.wall_time_s.map(|t| format!("{t:.2}")).unwrap_or_default(),
                    r.ns_per_bond_step
                        .map(|t| format!("{t:.1}"))
                        .unwrap_or_else(|| "-".into()),
                );
            }
            RunStatus::Failed | RunStatus::NotApplicable => {
                let what = if r.status == RunStatus::Failed {
                    "**did not run (failure)**"
                } else {
                    "not run"
                };
                let _ = writeln!(
                    s,
                    "| {} | - | - | {what}: {} | | | | | | | |",
                    r.engine,
                    r.reason
                        .clone()
                        .unwrap_or_default()
                        .replace('|', "/")
                        .replace('\n', " ")
                );
            }
        }
    }
    let engine_rows: Vec<_> = c.rows.iter().filter(|r| r.kind != "theory").collect();
    if !engine_rows.is_empty() {
        let _ = writeln!(
            s,
            "\n| a | b | measure | a | b | (a-b)/b | tolerance | verdict | note |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for r in engine_rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.a,
                r.b,
                r.measure,
                fmt_opt(r.value_a, 7),
                fmt_opt(r.value_b, 7),
                pct(r.relative_difference),
                r.tolerance
                    .map(|t| format!("{t:.0e}"))
                    .unwrap_or_else(|| "-".into()),
                verdict(r.verdict),
                r.note.replace('|', "/").replace('\n', " ")
            );
        }
    }
    let theory_rows: Vec<_> = c.rows.iter().filter(|r| r.kind == "theory").collect();
    if !theory_rows.is_empty() {
        let _ = writeln!(
            s,
            "\n| engine | against | measure | engine | theory | (a-b)/b | tolerance | verdict |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for r in theory_rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                r.a,
                r.note,
                r.measure,
                fmt_opt(r.value_a, 6),
                fmt_opt(r.value_b, 6),
                pct(r.relative_difference),
                r.tolerance
                    .map(|t| format!("{t:.0e}"))
                    .unwrap_or_else(|| "-".into()),
                verdict(r.verdict)
            );
        }
    }
    let id = &c.case.id;
    let _ = writeln!(
        s,
        "\n![deflection along the span]({}) ![difference to the reference along the span]({}) \
         ![sigma11 through the depth]({}) ![time against error]({})\n",
        plot_file(id, "deflection"),
        plot_file(id, "deflection_difference"),
        plot_file(id, "sigma11"),
        plot_file(id, "time_error"),
    );
}

/// The case at a glance: one column per engine; its deflection and sigma11 with their difference
/// to the reference run, its verdict over every row it is in, steps, residual and wall time.
fn summary_table(s: &mut String, c: &CaseReport) {
    if c.records.is_empty() {
        return;
    }
    let reference = reference_record(&c.case, &c.records);
    let _ = writeln!(
        s,
        "Summary (reference: {}).\n",
        reference.map_or("none ran".to_string(), |r| r.engine.clone())
    );
    let mut head = String::from("| |");
    let mut rule = String::from("|---|");
    for r in &c.records {
        let _ = write!(head, " {} |", r.engine);
        rule.push_str("---|");
    }
    let _ = writeln!(s, "{head}\n{rule}");
    let mut line = |label: &str, cell: &dyn Fn(&super::record::RunRecord) -> String| {
        let mut l = format!("| {label} |");
        for r in &c.records {
            let _ = write!(l, " {} |", cell(r));
        }
        let _ = writeln!(s, "{l}");
    };
    for (label, measure, digits) in [
        ("deflection (m)", "deflection", 7),
        ("sigma11 bottom (Pa)", "sigma11_bottom", 6),
        ("sigma11 top (Pa)", "sigma11_top", 6),
    ] {
        line(label, &|r| fmt_opt(r.measure(measure), digits));
        line("  vs reference", &|r| match reference {
            Some(x) if x.engine == r.engine => "reference".into(),
            Some(x) => match (r.measure(measure), x.measure(measure)) {
                (Some(a), Some(b)) if b != 0.0 => pct(Some((a - b) / b)),
                _ => "-".into(),
            },
            None => "-".into(),
        });
    }
    line("verdict", &|r| {
        let mine = c
            .rows
            .iter()
            .filter(|row| row.a == r.engine || row.b == r.engine);
        let verdicts: Vec<Verdict> = mine.map(|row| row.verdict).collect();
        if verdicts.contains(&Verdict::Fail) {
            "**FAIL**".into()
        } else if r.status == RunStatus::NotApplicable {
            "not run".into()
        } else if verdicts.contains(&Verdict::Pass) {
            "PASS".into()
        } else if c.complete {
            "info".into()
        } else {
            "pending".into()
        }
    });
    line("steps", &|r| match (r.status, r.steps) {
        (RunStatus::Ran, Some(n)) => n.to_string(),
        (RunStatus::Ran, None) => "direct".into(),
        _ => "-".into(),
    });
    line("residual", &|r| fmt_opt(r.residual, 1));
    line("wall (s)", &|r| {
        r.wall_time_s
            .map(|t| format!("{t:.2}"))
            .unwrap_or_else(|| "-".into())
    });
    let _ = writeln!(s);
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
