//! The agreement report: report.md (tables to read), report.json (everything, for scripts),
//! rows.csv and runs.csv, and per case three SVG plots.

use super::compare::Verdict;
use super::record::{RunRecord, RunStatus};
use super::suite::Regime;
use super::{CaseReport, Report};
use crate::error::{Error, Result};
use crate::report::plot::{Chart, Mark};
use crate::result::Kinematics;
use std::fmt::Write as _;
use std::path::Path;

pub fn write_all(dir: &Path, rep: &Report) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::report::output::write_json(&dir.join("report.json"), rep)?;
    write_rows_csv(&dir.join("rows.csv"), rep)?;
    write_runs_csv(&dir.join("runs.csv"), rep)?;
    for c in &rep.cases {
        write_plots(dir, c)?;
    }
    let md = markdown(rep);
    let path = dir.join("report.md");
    std::fs::write(&path, md).map_err(|e| Error::io(&path, e))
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
    let _ = writeln!(
        s,
        "**{}** - {} rows: {} PASS, {} FAIL, {} info; {} cases{}; wall time {:.1} s.\n",
        if rep.passed { "PASS" } else { "FAIL" },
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
         small-strain solve (native-implicit) at a scaled-down load; full-load rows hold the geometrically \
         exact engines (native-explicit, YADE, LIGGGHTS) against each other. Theory rows say how far each \
         engine is from Eq. 8 and beam theory; they pass or fail only where the suite gives a tolerance.\n"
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
        "\n![deflection along the span]({id}_deflection.svg) ![sigma11 through the depth]({id}_sigma11.svg) ![time against error]({id}_time_error.svg)\n"
    );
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

/// Deflection along the span, sigma11 through the depth with the linear Eq. 8 profile, and time
/// against error for every engine of a case.
fn write_plots(dir: &Path, c: &CaseReport) -> Result<()> {
    let ran: Vec<_> = c
        .records
        .iter()
        .filter(|r| r.status == RunStatus::Ran)
        .collect();
    if ran.is_empty() {
        return Ok(());
    }
    let id = &c.case.id;
    let mut defl = Chart::new(
        &format!("{id}: deflection along the span"),
        "x (mm)",
        "downward displacement of the bottom layer (mm)",
    );
    for (k, r) in ran.iter().enumerate() {
        let pts = r
            .deflection_profile
            .iter()
            .map(|&(x, d)| (x * 1e3, d * 1e3))
            .collect();
        defl = defl.series(
            &r.engine,
            pts,
            if k == 0 { Mark::Line } else { Mark::Points },
        );
    }
    defl.write_svg(&dir.join(crate::names::path_component(&format!(
        "{id}_deflection.svg"
    ))))?;

    let mut sig = Chart::new(
        &format!("{id}: sigma11 through the depth at midspan"),
        "sigma11 (kPa)",
        "height above mid-plane z (mm)",
    );
    if let Some(t) = &c.theory {
        // Eq. 8 gives the outer fibre; beam theory is linear in z.
        let h = t.height_m;
        sig = sig.series(
            "Eq. 8, linear in z",
            vec![
                (-t.eq8_pa * 1e-3, -h / 2.0 * 1e3),
                (t.eq8_pa * 1e-3, h / 2.0 * 1e3),
            ],
            Mark::DashedLine,
        );
    }
    for r in &ran {
        let pts = r
            .sigma11_layers_pa
            .iter()
            .zip(&r.layer_z_m)
            .map(|(&s, &z)| (s * 1e-3, z * 1e3))
            .collect();
        sig = sig.series(&r.engine, pts, Mark::LineAndPoints);
    }
    sig.write_svg(&dir.join(crate::names::path_component(&format!("{id}_sigma11.svg"))))?;

    // Error of the deflection against the case's reference, over the run's wall time.
    // Linear: the small-strain solve; full: a native geometrically exact run, else any.
    let exact = |r: &RunRecord| r.kinematics == Some(Kinematics::GeometricallyExact);
    let native =
        |r: &RunRecord| crate::engine::capabilities(&r.engine).is_some_and(|c| !c.external);
    let reference = match c.case.regime {
        Regime::Linear => ran
            .iter()
            .find(|r| r.kinematics == Some(Kinematics::Linear)),
        Regime::Full => ran
            .iter()
            .find(|r| exact(r) && native(r))
            .or_else(|| ran.iter().find(|r| exact(r))),
    }
    .and_then(|r| r.deflection_m);
    let mut te = Chart::new(
        &format!("{id}: time against error"),
        "wall time (s)",
        "|deflection - reference| / reference",
    )
    .log_y();
    let mut any = false;
    if let Some(reference) = reference {
        for r in &ran {
            let (Some(steps), Some(wall)) = (r.steps, r.wall_time_s) else {
                if let (Some(d), Some(wall)) = (r.deflection_m, r.wall_time_s) {
                    let e = ((d - reference) / reference).abs().max(1e-16);
                    te = te.series(
                        &format!("{} (direct)", r.engine),
                        vec![(wall, e)],
                        Mark::Points,
                    );
                    any = true;
                }
                continue;
            };
            let per_step = wall / steps.max(1) as f64;
            let pts: Vec<(f64, f64)> = r
                .history
                .iter()
                .map(|&(step, d)| {
                    (
                        step as f64 * per_step,
                        ((d - reference) / reference).abs().max(1e-16),
                    )
                })
                .collect();
            if !pts.is_empty() {
                te = te.series(&r.engine, pts, Mark::Line);
                any = true;
            }
        }
    }
    if any {
        te.write_svg(&dir.join(crate::names::path_component(&format!(
            "{id}_time_error.svg"
        ))))?;
    }
    Ok(())
}
