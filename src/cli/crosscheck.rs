//! `bbr-dem crosscheck SUITE --out DIR`: every scene of a suite on every engine named for it, and
//! the agreement report. `bbr-dem crosscheck merge A/report.json B/report.json --out DIR` joins
//! shard reports.

use crate::crosscheck::{self, report, suite, CrosscheckOptions, Report};
use crate::error::{Error, Result};
use crate::report::out_dir::OutDir;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct CrosscheckArgs {
    /// Suite file (e.g. compare/quick.toml), or `merge` followed by shard report.json files.
    pub suite: PathBuf,
    /// With `merge`: the report.json files to join.
    pub reports: Vec<PathBuf>,
    /// Output directory for report.md, report.json, CSVs and SVGs.
    #[arg(long, default_value = "reports/crosscheck")]
    pub out: PathBuf,
    /// Engine runs at once (default: 2 on this kind of machine, one per core).
    #[arg(long, allow_negative_numbers = true, value_parser = super::jobs)]
    pub jobs: Option<usize>,
    /// Run only shard I of N (cases taken round robin), e.g. --shard 1/3.
    #[arg(long, allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Keep every external engine's run directory (failed runs always keep theirs).
    #[arg(long)]
    pub keep: bool,
}

pub fn main(a: CrosscheckArgs) -> Result<i32> {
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
        let out = OutDir::prepare(&a.out)?;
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
                "extra arguments are only accepted after `merge`",
            ));
        }
        let shard = a.shard.as_deref().map(suite::parse_shard).transpose()?;
        let suite = suite::Suite::load(&a.suite)?;
        let jobs = a.jobs.unwrap_or_else(crate::model::limits::cores);
        let mut out = OutDir::prepare(&a.out)?;
        // An interrupted suite keeps what it has (report.json after every engine run) there.
        out.keep_partial();
        eprintln!(
            "writing into {} until the suite is done, then moving it to {}",
            out.path().display(),
            a.out.display()
        );
        let rep = crosscheck::run_suite(
            &suite,
            &CrosscheckOptions {
                out: out.path().to_path_buf(),
                final_out: a.out.clone(),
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
        "{}: {} rows, {checked} PASS, {} FAIL, {} cases{}; report in {}",
        if report.passed { "PASS" } else { "FAIL" },
        rows.len(),
        fails,
        report.cases.len(),
        match (report.shard, report.merged_shards.len()) {
            (Some((i, n)), _) => format!(" (shard {i}/{n} only)"),
            (None, k) if k > 0 => format!(" (merged from {k} shards)"),
            _ => String::new(),
        },
        a.out.join("report.md").display()
    );
    Ok(if report.passed { 0 } else { 1 })
}
