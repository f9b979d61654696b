//! `bbr-dem crosscheck SUITE --out DIR`: every scene of a suite on every engine named for it, and
//! the agreement report. `bbr-dem crosscheck merge A/report.json B/report.json --out DIR` joins
//! shard reports. `bbr-dem crosscheck diff OLD/report.json NEW/report.json [--out DIR]
//! [--fail-on-drift]` says what moved between two reports of one suite.

use crate::crosscheck::{self, diff, report, suite, CrosscheckOptions, Report};
use crate::error::{Error, Result};
use crate::report::out_dir::OutDir;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct CrosscheckArgs {
    /// Suite file (e.g. compare/quick.toml), `merge` followed by shard report.json files, or
    /// `diff` followed by an old and a new report.json.
    pub suite: PathBuf,
    /// With `merge`: the report.json files to join; with `diff`: OLD and NEW.
    pub reports: Vec<PathBuf>,
    /// Output directory for report.md, report.html, report.junit.xml, report.json, CSVs and
    /// SVGs (default reports/crosscheck); with `diff`, for diff.md and diff.json (default: none,
    /// the summary is printed).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// With `diff`: exit with status 1 when an answer moved by more than a tenth of its
    /// tolerance, or ran before and does not now.
    #[arg(long)]
    pub fail_on_drift: bool,
    /// Engine runs at once (default: 2 on this kind of machine, one per core).
    #[arg(long, allow_negative_numbers = true, value_parser = super::jobs)]
    pub jobs: Option<usize>,
    /// Run only shard I of N (cases taken round robin), e.g. --shard 1/3.
    #[arg(long, allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Keep every external engine's run directory (failed runs always keep theirs).
    #[arg(long)]
    pub keep: bool,
    /// Run only the case with this id (repeatable; e.g. --case central_full); the report says
    /// which cases it holds.
    #[arg(long = "case", value_name = "ID")]
    pub cases: Vec<String>,
}

/// `crosscheck diff OLD NEW`: prints the verdict line and every drift, writes diff.md and
/// diff.json into `--out` when given.
fn diff_main(a: &CrosscheckArgs) -> Result<i32> {
    let [old, new] = a.reports.as_slice() else {
        return Err(Error::input(
            "crosscheck diff",
            "reports",
            format!(
                "give two report.json files, OLD and NEW ({} given)",
                a.reports.len()
            ),
        ));
    };
    let (old_rep, new_rep) = (crosscheck::read_report(old)?, crosscheck::read_report(new)?);
    let d = diff::diff(&old_rep, &new_rep)?;
    if let Some(dir) = &a.out {
        let out = OutDir::prepare(dir)?;
        crate::report::output::write_json(&out.path().join("diff.json"), &d)?;
        let md = out.path().join("diff.md");
        std::fs::write(&md, diff::markdown(&d)).map_err(|e| Error::io(&md, e))?;
        if let Some(note) = out.commit()? {
            eprintln!("{note}");
        }
    }
    println!("{}", diff::headline(&d));
    for e in d.entries.iter().filter(|e| e.drift || e.lost) {
        let moved: Vec<String> = e
            .measures
            .iter()
            .filter(|m| m.drift)
            .map(|m| {
                format!(
                    "{} {:+.3e} (tolerance {:.0e})",
                    m.measure,
                    m.relative_change.unwrap_or(f64::NAN),
                    m.tolerance.unwrap_or(f64::NAN)
                )
            })
            .collect();
        println!(
            "  {} / {}: {}; changed with it: {}",
            e.case,
            e.engine,
            if e.lost {
                "answer lost".to_string()
            } else {
                moved.join(", ")
            },
            diff::changed_with(e)
        );
    }
    if let Some(dir) = &a.out {
        println!("diff in {}", dir.join("diff.md").display());
    }
    Ok(if a.fail_on_drift && d.has_drift() {
        1
    } else {
        0
    })
}

pub fn main(a: CrosscheckArgs) -> Result<i32> {
    if a.suite.as_os_str() == "diff" {
        return diff_main(&a);
    }
    if a.fail_on_drift {
        return Err(Error::input(
            "crosscheck",
            "fail-on-drift",
            "--fail-on-drift is only accepted with `diff`",
        ));
    }
    let out_dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("reports/crosscheck"));
    let report = if a.suite.as_os_str() == "merge" {
        if a.reports.is_empty() {
            return Err(Error::input(
                "crosscheck merge",
                "reports",
                "give the shard report.json files to join",
            ));
        }
        let parts = a
            .reports
            .iter()
            .map(|p| crosscheck::read_report(p))
            .collect::<Result<Vec<Report>>>()?;
        let merged = Report::merge(parts)?;
        let out = OutDir::prepare(&out_dir)?;
        report::write_all(out.path(), &merged)?;
        if let Some(note) = out.commit()? {
            eprintln!("{note}");
        }
        merged
    } else {
        if !a.reports.is_empty() {
            return Err(Error::input(
                "crosscheck",
                "reports",
                "extra arguments are only accepted after `merge` or `diff`",
            ));
        }
        let shard = a.shard.as_deref().map(suite::parse_shard).transpose()?;
        let suite = suite::Suite::load(&a.suite)?.only(&a.cases)?;
        let jobs = a.jobs.unwrap_or_else(crate::model::limits::cores);
        let mut out = OutDir::prepare(&out_dir)?;
        // An interrupted suite keeps what it has (report.json after every engine run) there.
        out.keep_partial();
        eprintln!(
            "writing into {} until the suite is done, then moving it to {}",
            out.path().display(),
            out_dir.display()
        );
        let rep = crosscheck::run_suite(
            &suite,
            &CrosscheckOptions {
                out: out.path().to_path_buf(),
                final_out: out_dir.clone(),
                jobs,
                shard,
                keep: a.keep,
                progress: true,
            },
        )?;
        if let Some(note) = out.commit()? {
            eprintln!("{note}");
        }
        rep
    };
    let rows: Vec<_> = report.rows().collect();
    let fails = rows
        .iter()
        .filter(|r| r.verdict == crosscheck::compare::Verdict::Fail)
        .count();
    let checked = rows
        .iter()
        .filter(|r| r.verdict == crosscheck::compare::Verdict::Pass)
        .count();
    println!(
        "{}: {} rows, {checked} PASS, {} FAIL, {} cases{}; report in {} (and report.html, report.junit.xml)",
        if report.passed { "PASS" } else { "FAIL" },
        rows.len(),
        fails,
        report.cases.len(),
        match (report.shard, report.merged_shards.len()) {
            (Some((i, n)), _) => format!(" (shard {i}/{n} only)"),
            (None, k) if k > 0 => format!(" (merged from {k} shards)"),
            _ => String::new(),
        },
        out_dir.join("report.md").display()
    );
    Ok(if report.passed { 0 } else { 1 })
}
