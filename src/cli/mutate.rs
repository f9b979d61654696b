//! `bbr-dem mutate SUITE [--faults LIST] [--engines LIST] [--out DIR]`: the suite run once per
//! planted fault, and the table of what it caught (`crosscheck::mutate`). `bbr-dem plant` is
//! the wrapper that plants a fault in a run directory and runs the real code; `mutate` writes
//! the scripts that call it.

use crate::crosscheck::mutate::{self, plant, run, Fault, FaultSpec, DEFAULT_FAULTS};
use crate::error::{Error, Result};
use clap::Args;
use std::ffi::OsString;
use std::path::PathBuf;

#[derive(Args)]
pub struct MutateArgs {
    /// Suite file (e.g. compare/mutations.toml).
    pub suite: PathBuf,
    /// Faults to plant, comma-separated (default: the full list; `none`, the untouched run, is
    /// always run first): none, stiffness:FAMILY[+FAMILY]:SIZE (FAMILY normal, shear, bending,
    /// twisting, axis, diagonal), load:SIZE, remove-bond, halve-bond, halve-bond:across,
    /// free-support, displacements:E, early-stop, move-ball; SIZE a relative error (1e-4) or a
    /// multiple of the engine's threshold (2thr).
    #[arg(long, value_delimiter = ',')]
    pub faults: Option<Vec<String>>,
    /// Outside engines to plant faults in (default: every one the suite runs).
    #[arg(long, value_delimiter = ',')]
    pub engines: Option<Vec<String>>,
    /// Output directory: one folder per fault (its suite run) and mutations.md, mutations.json
    /// (default reports/mutate).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Engine runs at once within each suite run (default: one per core).
    #[arg(long, allow_negative_numbers = true, value_parser = super::jobs)]
    pub jobs: Option<usize>,
    /// Run only the suite's case with this id (repeatable).
    #[arg(long = "case", value_name = "ID")]
    pub cases: Vec<String>,
}

pub fn main(a: MutateArgs) -> Result<i32> {
    let out_dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("reports/mutate"));
    let faults = a
        .faults
        .clone()
        .unwrap_or_else(|| DEFAULT_FAULTS.iter().map(|s| s.to_string()).collect());
    let exe = std::env::current_exe()
        .map_err(|e| Error::Other(format!("cannot find the bbr-dem executable: {e}")))?;
    // Every fault is read before anything is written or run.
    for f in &faults {
        FaultSpec::parse(f).map_err(|why| Error::input("mutate", "faults", why))?;
    }
    check_out(&out_dir)?;
    let rep = run::run(&run::Options {
        suite: a.suite.clone(),
        faults: faults.clone(),
        engines: a.engines.clone(),
        cases: a.cases.clone(),
        out: out_dir.clone(),
        exe,
        jobs: a.jobs.unwrap_or_else(crate::model::limits::cores),
    })?;
    let mut command = format!("bbr-dem mutate {}", a.suite.display());
    if a.faults.is_some() {
        command += &format!(" --faults {}", faults.join(","));
    }
    if let Some(e) = &a.engines {
        command += &format!(" --engines {}", e.join(","));
    }
    for c in &a.cases {
        command += &format!(" --case {c}");
    }
    mutate::write(&out_dir, &rep, &command)?;
    println!(
        "{}; table in {}",
        rep.headline(),
        out_dir.join("mutations.md").display()
    );
    for f in &rep.faults {
        for c in f.cells.iter().filter(|c| c.outcome.is_problem()) {
            println!("  {} on {} ({}): {}", f.spec, c.engine, c.case, c.detail);
        }
    }
    Ok(if rep.passed { 0 } else { 1 })
}

/// `--out` must be new, empty, or a mutation run's own (mutations.* and NN-fault folders, which
/// the new run replaces): the fault folders hold whole suite runs, kept where the table points.
fn check_out(dir: &std::path::Path) -> Result<()> {
    if !dir.exists() {
        return std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e));
    }
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for e in entries {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let ours = name.starts_with("mutations.")
            || (name.len() > 3
                && name.as_bytes()[..2].iter().all(u8::is_ascii_digit)
                && name.as_bytes()[2] == b'-');
        if !ours {
            return Err(Error::input(
                "mutate",
                "out",
                format!(
                    "{} holds {name}, which a mutation run did not write (accepted: a new or \
                     empty directory, or an earlier mutation run's)",
                    dir.display()
                ),
            ));
        }
    }
    Ok(())
}

#[derive(Args)]
pub struct PlantArgs {
    /// The engine whose run directory this is: lammps, liggghts, yade or esys.
    #[arg(long)]
    pub family: String,
    /// The fault, as JSON (written by `bbr-dem mutate`).
    #[arg(long)]
    pub fault: String,
    /// The real program to run after planting.
    #[arg(long)]
    pub real: PathBuf,
    /// Its arguments.
    #[arg(last = true)]
    pub args: Vec<OsString>,
}

pub fn plant_main(a: PlantArgs) -> Result<i32> {
    let family = plant::Family::of_engine(&a.family).ok_or_else(|| {
        Error::input(
            "plant",
            "family",
            format!(
                "\"{}\" (accepted: {})",
                a.family,
                plant::Family::ALL.map(|f| f.engine()).join(", ")
            ),
        )
    })?;
    let fault: Fault = serde_json::from_str(&a.fault)
        .map_err(|e| Error::input("plant", "fault", format!("not a fault ({e}): {}", a.fault)))?;
    Ok(plant::run(family, &fault, &a.real, &a.args))
}
