//! `bbr-dem study speed-error SUITE --out DIR` and `bbr-dem study stability --out DIR`.

use crate::error::{Error, Result};
use crate::report::out_dir::OutDir;
use crate::study::{speed_error, stability, suite::Suite};
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Args)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub which: Which,
}

#[derive(Subcommand)]
pub enum Which {
    /// Wall time, peak memory and error of every engine and setting of a suite (each run a child
    /// `bbr-dem run`), against the finest exact answer and theory; writes speed_error.{csv,json,md}
    /// and speed_error_<family>.svg (time against error, Pareto front dashed).
    SpeedError(SpeedErrorArgs),
    /// The stability cases (time step at the bound, stiffness contrast, slender and one-layer
    /// beams, polydisperse balls, 100x load, rigid-body modes, mechanisms, precision), each with
    /// its defined outcome checked; writes stability.json and stability.md.
    Stability(StabilityArgs),
}

#[derive(Args)]
pub struct SpeedErrorArgs {
    /// Suite file, e.g. compare/studies/paper.toml.
    pub suite: PathBuf,
    #[arg(long, default_value = "reports/speed-error")]
    pub out: PathBuf,
    /// Run only the cases whose id contains this text (ids: FAMILY_ENGINE_rRmm_SETTINGS).
    #[arg(long)]
    pub only: Option<String>,
    /// Run nothing: redraw the table and SVGs from OUT/speed_error.json.
    #[arg(long)]
    pub replot: bool,
}

#[derive(Args)]
pub struct StabilityArgs {
    #[arg(long, default_value = "reports/stability")]
    pub out: PathBuf,
    /// Run only this case (repeatable); default: all.
    #[arg(long = "case")]
    pub cases: Vec<String>,
}

pub fn main(a: StudyArgs, threads: Option<usize>) -> Result<i32> {
    match a.which {
        Which::SpeedError(s) if s.replot => {
            let mut rep = speed_error::read_report(&s.out.join("speed_error.json"))?;
            speed_error::finish(&mut rep);
            speed_error::write_all(&s.out, &rep)?;
            println!("redrew {}", s.out.display());
            Ok(0)
        }
        Which::SpeedError(s) => {
            let suite = Suite::load(&s.suite)?;
            let exe = std::env::current_exe().map_err(|e| Error::io("bbr-dem executable", e))?;
            let command = std::env::args().collect::<Vec<_>>().join(" ");
            let mut out = OutDir::prepare(&s.out)?;
            out.keep_partial();
            let mut rep = speed_error::run_suite(
                &suite,
                &speed_error::StudyOptions {
                    out: out.path().to_path_buf(),
                    exe,
                    threads,
                    command,
                    only: s.only,
                },
            )?;
            // Log paths in the report name where the files will be.
            for r in &mut rep.rows {
                r.reason = out.final_text(&r.reason);
            }
            speed_error::write_all(out.path(), &rep)?;
            if let Some(note) = out.commit()? {
                eprintln!("{note}");
            }
            print!("{}", speed_error::markdown(&rep));
            println!("\nfiles in {}", s.out.display());
            Ok(0)
        }
        Which::Stability(s) => {
            let ids: Vec<String> = if s.cases.is_empty() {
                stability::CASES
                    .iter()
                    .map(|(c, _)| c.to_string())
                    .collect()
            } else {
                s.cases
            };
            let out = OutDir::prepare(&s.out)?;
            let mut outcomes = Vec::new();
            for id in &ids {
                eprint!("{id} ... ");
                // A case whose scene cannot even be set up is a failed case, not the end of the report.
                let o = stability::run_case(id).unwrap_or_else(|e| stability::Outcome {
                    id: id.clone(),
                    description: String::new(),
                    expected: String::new(),
                    observed: format!("error setting up the case: {e}"),
                    passed: false,
                    values: Default::default(),
                });
                eprintln!("{}", if o.passed { "PASS" } else { "FAIL" });
                outcomes.push(o);
            }
            crate::report::output::write_json(&out.path().join("stability.json"), &outcomes)?;
            let md = stability::markdown(&outcomes);
            let md_path = out.path().join("stability.md");
            std::fs::write(&md_path, &md).map_err(|e| Error::io(&md_path, e))?;
            if let Some(note) = out.commit()? {
                eprintln!("{note}");
            }
            print!("{md}");
            println!("\nfiles in {}", s.out.display());
            Ok(if outcomes.iter().all(|o| o.passed) {
                0
            } else {
                1
            })
        }
    }
}
