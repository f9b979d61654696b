//! Engines: one trait, one file per engine. Each receives the same Model and returns a RunResult
//! that the shared `measure` code reads.

pub mod native;

use crate::error::{Error, Result};
use crate::model::Model;
use crate::result::RunResult;
use std::path::PathBuf;

/// Settings common to every engine run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Keep the run directory of an external engine even on success.
    pub keep: bool,
    /// Where to put an external engine's run directory (a temp dir when None).
    pub run_dir: Option<PathBuf>,
    /// Wall-clock limit for one run (s).
    pub time_limit_s: f64,
    /// Show a progress bar on long runs.
    pub progress: bool,
    /// MPI ranks for engines that can use them (LIGGGHTS); 1 runs without mpirun.
    pub mpi_ranks: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            keep: false,
            run_dir: None,
            time_limit_s: 3600.0,
            progress: false,
            mpi_ranks: 1,
        }
    }
}

pub trait Engine: Sync {
    fn name(&self) -> &'static str;
    /// Ok when this engine can run the model; otherwise the reason it cannot.
    fn supports(&self, model: &Model) -> std::result::Result<(), String>;
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult>;
}

/// Names accepted by `--engine`.
pub const ENGINE_NAMES: &[&str] = &["native-implicit"];

pub fn by_name(name: &str) -> Result<Box<dyn Engine>> {
    match name {
        "native-implicit" => Ok(Box::new(native::Implicit)),
        other => Err(Error::input(
            "--engine",
            "engine",
            format!(
                "unknown engine \"{other}\" (accepted: {})",
                ENGINE_NAMES.join(", ")
            ),
        )),
    }
}

/// Runs an engine after checking that it supports the model.
pub fn run(engine: &dyn Engine, model: &Model, opts: &RunOptions) -> Result<RunResult> {
    engine.supports(model).map_err(|why| Error::Engine {
        engine: engine.name().into(),
        message: format!("cannot run this scene: {why}"),
        run_dir: None,
    })?;
    engine.run(model, opts)
}
