//! `bbr-dem crosscheck SUITE --out DIR`: every scene of a suite on every engine named for it, and
//! the agreement report. `bbr-dem crosscheck merge A/report.json B/report.json --out DIR` joins
//! shard reports.

use crate::crosscheck::{self, report, suite, CrosscheckOptions, Report};
use crate::error::{Error, Result};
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
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only shard I of N (cases taken round robin), e.g. --shard 1/3.
    #[arg(long)]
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
        report::write_all(&a.out, &merged)?;
        merged
    } else {
        if !a.reports.is_empty() {
            return Err(Error::input(
                "crosscheck",
                "reports",
                "extra arguments are only accepted after `merge`",
            ));
        }
        let suite = suite::Suite::load(&a.suite)?;
        let shard = a.shard.as_deref().map(suite::parse_shard).transpose()?;
        let jobs = match a.jobs {
            Some(0) => {
                return Err(Error::input(
                    "--jobs",
                    "jobs",
                    "0 is out of range (accepted: >= 1)",
                ))
            }
            Some(n) => n,
            None => std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
        };
        crosscheck::run_suite(
            &suite,
            &CrosscheckOptions {
                out: a.out.clone(),
                jobs,
                shard,
                keep: a.keep,
                progress: true,
            },
        )?
    };
    let rows: Vec<_> = report.rows().collect();
    let fails = rows
        .iter()
        .filter(|r| r.verdict == crosscheck::compare::Verdict::Fail)
        .count();
    println!(
        "{}: {} rows, {} FAIL, {} cases; report in {}",
        if report.passed { "PASS" } else { "FAIL" },
        rows.len(),
        fails,
        report.cases.len(),
        a.out.join("report.md").display()
    );
    Ok(if report.passed { 0 } else { 1 })
}
