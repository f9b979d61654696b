//! The mutation suite: faults planted in what each outside code is given or returns, through
//! the files it reads and writes (never a path of bbr-dem's own), each run through the whole
//! suite, and a table of which faults the suite catches on which engine, which it misses, and
//! which cannot change the answer at all.
//!
//! Files: `fault` (what can be planted), `beam` (which bond or ball a fault targets, one rule for
//! the files and the Model), `files` (comma tables and JSON), one file per family of run
//! directories (`lammps_family`, `yade`, `esys`), `log` (what a wrapper planted), `plant` (the wrapper's work and
//! the engine families), `predict` (what a fault should do, from the Model), `outcome` (each verdict
//! judged, the table), `run` (one suite run per fault).

pub mod beam;
pub mod esys;
pub mod fault;
pub mod files;
pub mod lammps_family;
pub mod log;
pub mod outcome;
pub mod plant;
pub mod predict;
pub mod run;
pub mod yade;

pub use fault::{Fault, FaultSpec, DEFAULT_FAULTS};

use crate::error::{Error, Result};
use std::path::Path;

/// Writes mutations.json and mutations.md into `dir`.
pub fn write(dir: &Path, rep: &outcome::MutationReport, command: &str) -> Result<()> {
    crate::report::output::write_json(&dir.join("mutations.json"), rep)?;
    let md = dir.join("mutations.md");
    std::fs::write(&md, rep.markdown(command)).map_err(|e| Error::io(&md, e))
}
