//! Engines: one trait, one file per engine. Each receives the same Model and returns a RunResult
//! that the shared `measure` code reads.

pub mod liggghts;
pub mod native;
pub mod newton;
pub mod plane;
pub mod yade;
pub mod yade_failure;

use crate::error::{Error, Result};
use crate::model::Model;
use crate::result::RunResult;
use std::collections::BTreeMap;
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
    /// Solve the full model even where a symmetry-reduced one gives the same answer.
    pub full_model: bool,
    /// Engine-specific settings (`--set key=value`), read and validated by the engine.
    pub settings: BTreeMap<String, String>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            keep: false,
            run_dir: None,
            time_limit_s: 3600.0,
            progress: false,
            mpi_ranks: 1,
            full_model: false,
            settings: BTreeMap::new(),
        }
    }
}

pub trait Engine: Sync {
    fn name(&self) -> &'static str;
    /// Ok when this engine can run the model; otherwise the reason it cannot.
    fn supports(&self, model: &Model) -> std::result::Result<(), String>;
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult>;
    /// Whether the engine reduces the model itself (the exact solver: mirrors and the plane
    /// problem); the others are given the plane problem's one row by [`run`].
    fn reduces_itself(&self) -> bool {
        false
    }
}

/// Names accepted by `--engine`.
pub const ENGINE_NAMES: &[&str] = &[
    "native-implicit",
    "native-explicit",
    "native-newton",
    "yade",
    "liggghts",
];

pub fn by_name(name: &str) -> Result<Box<dyn Engine>> {
    match name {
        "native-implicit" => Ok(Box::new(native::Implicit)),
        "native-explicit" => Ok(Box::new(native::Explicit)),
        "native-newton" => Ok(Box::new(newton::Newton)),
        "yade" => Ok(Box::new(yade::Yade::from_env())),
        "liggghts" => Ok(Box::new(liggghts::Liggghts::default())),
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

/// Runs an engine after checking that it supports the model. Unless `opts.full_model`, a plane
/// problem is run as its one row (exact; see [`plane`]) and the answer spread over the beam.
pub fn run(engine: &dyn Engine, model: &Model, opts: &RunOptions) -> Result<RunResult> {
    if model.is_failure_scene() && engine.name() != crate::solver::explicit::NAME {
        return Err(Error::Engine {
            engine: engine.name().into(),
            message: "cannot run this scene: it has bond strengths or a loading history, which \
                      only native-explicit's failure path follows (run it with `bbr-dem fail`)"
                .into(),
            run_dir: None,
        });
    }
    engine.supports(model).map_err(|why| Error::Engine {
        engine: engine.name().into(),
        message: format!("cannot run this scene: {why}"),
        run_dir: None,
    })?;
    if opts.full_model || engine.reduces_itself() {
        return engine.run(model, opts);
    }
    match plane::RowModel::of(model) {
        Ok(row) => {
            let result = engine.run(&row.model, opts)?;
            Ok(row.expand(model, result))
        }
        Err(why) => {
            let mut result = engine.run(model, opts)?;
            result.info.insert(
                "reduction".into(),
                serde_json::json!({
                    "planes": [],
                    "representatives": model.particles.len(),
                    "notes": [format!("plane problem not used: {why}")],
                }),
            );
            Ok(result)
        }
    }
}

impl RunOptions {
    /// Refuses settings this engine does not know, naming the ones it does.
    pub fn check_setting_keys(&self, engine: &str, known: &[&str]) -> Result<()> {
        for key in self.settings.keys() {
            if !known.contains(&key.as_str()) {
                return Err(Error::input(
                    "--set",
                    key.clone(),
                    format!(
                        "unknown setting for {engine} (accepted: {})",
                        known.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// A real-valued setting within [lo, hi], or `default` when not given.
    pub fn setting_f64(&self, key: &str, default: f64, lo: f64, hi: f64) -> Result<f64> {
        match self.settings.get(key) {
            None => Ok(default),
            Some(text) => {
                let v: f64 = text.trim().parse().map_err(|_| {
                    Error::input(
                        "--set",
                        key,
                        format!("\"{text}\" is not a number (accepted: {lo} <= {key} <= {hi})"),
                    )
                })?;
                if !v.is_finite() || v < lo || v > hi {
                    return Err(Error::input(
                        "--set",
                        key,
                        format!("{v} is out of range (accepted: {lo} <= {key} <= {hi})"),
                    ));
                }
                Ok(v)
            }
        }
    }

    /// One of `accepted` words, or `default` when not given.
    pub fn setting_choice(&self, key: &str, default: &str, accepted: &[&str]) -> Result<String> {
        match self.settings.get(key) {
            None => Ok(default.to_string()),
            Some(v) if accepted.contains(&v.as_str()) => Ok(v.clone()),
            Some(v) => Err(Error::input(
                "--set",
                key,
                format!(
                    "\"{v}\" is not accepted (accepted: {})",
                    accepted.join(", ")
                ),
            )),
        }
    }
}

/// Parses `key=value` pairs given with `--set`.
pub fn parse_settings(pairs: &[String]) -> Result<BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    for p in pairs {
        let (k, v) = p.split_once('=').ok_or_else(|| {
            Error::input(
                "--set",
                p.clone(),
                "expected key=value (e.g. --set tolerance=1e-8)",
            )
        })?;
        out.insert(k.trim().to_string(), v.trim().to_string());
    }
    Ok(out)
}
