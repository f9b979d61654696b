//! Warm starts in a suite. A case with `warm_from = "native-newton"` starts each of its engines
//! that can be given a start, and whose law there is total, at that engine's answer instead of
//! at rest; the rest start at rest and their records say why. The start only shortens the run:
//! where the law is total (hyperelastic) the static answer does not depend on where the balls
//! start (docs/WARM_START.md), and the verdict compares the final state exactly as a cold run's.
//! An incremental parallel bond, and an engine that cannot turn balls, are never warm-started
//! (`engine::warm_start_refusal`).
//!
//! The source's answer is computed once per case, by the first run that needs it (the source's
//! own record included), and shared by the case's other runs.

use super::case::Case;
use super::record::WarmRecord;
use super::reference;
use crate::engine::{self, WarmStart};
use crate::model::{BondModel, Model};
use crate::result::RunResult;
use std::sync::OnceLock;

/// How one engine of a case starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// At rest: the case names no `warm_from`.
    Rest,
    /// At rest, in a case with `warm_from`, for this reason.
    RestBecause(String),
    /// At the answer of this engine.
    WarmFrom(String),
    /// It is the case's source: its answer starts the others.
    Source,
}

/// How `engine` starts on `case` with a model of `bond_model` (a failure scene where `failure`).
pub fn start_of(case: &Case, bond_model: BondModel, failure: bool, engine: &str) -> Start {
    let Some(source) = &case.warm_from else {
        return Start::Rest;
    };
    if source == engine {
        return Start::Source;
    }
    let Some(caps) = engine::capabilities(engine) else {
        return Start::RestBecause(format!("{engine} is not in this build's registry"));
    };
    if caps.static_solve {
        return Start::RestBecause(format!(
            "{engine} solves the static equilibrium directly: it has no run to shorten"
        ));
    }
    match engine::warm_start_refusal(caps, bond_model, failure) {
        Some(why) => Start::RestBecause(why),
        None => Start::WarmFrom(source.clone()),
    }
}

/// Why the case's `warm_from` cannot start anything (None: it can, or the case names none). The
/// source must be a native static solve the case runs (so its answer is in the report) and at
/// least one other engine must be able to start from it.
pub fn unusable_source(case: &Case, bond_model: BondModel) -> Option<String> {
    let source = case.warm_from.as_deref()?;
    let sources: Vec<&str> = engine::ENGINES
        .iter()
        .filter(|c| c.static_solve && !c.external)
        .map(|c| c.name)
        .collect();
    if !sources.contains(&source) {
        return Some(format!(
            "\"{source}\" is not a native static solve (accepted: {})",
            sources.join(", ")
        ));
    }
    let runs = reference::engines_to_run(case, bond_model);
    if !runs.iter().any(|e| e == source) {
        return Some(format!(
            "\"{source}\" does not run in this case, so its answer would not be in the report \
             (accepted: one of {})",
            runs.join(", ")
        ));
    }
    let warm = runs
        .iter()
        .any(|e| matches!(start_of(case, bond_model, false, e), Start::WarmFrom(_)));
    if !warm {
        let why: Vec<String> = runs
            .iter()
            .filter_map(|e| match start_of(case, bond_model, false, e) {
                Start::RestBecause(why) => Some(format!("{e}: {why}")),
                _ => None,
            })
            .collect();
        return Some(format!(
            "no engine of this case can start from \"{source}\"'s answer ({}; accepted: a case \
             with an engine that can, or no warm_from)",
            why.join("; ")
        ));
    }
    None
}

/// A source's answer and the wall time it took (s), or why it failed.
pub type Answer = std::result::Result<(RunResult, f64), String>;

/// The answer of a case's `warm_from` engine, run once by the first caller.
#[derive(Debug, Default)]
pub struct Source {
    answer: OnceLock<Answer>,
}

impl Source {
    pub fn new() -> Source {
        Source::default()
    }

    /// The source's answer on `model`, running it with `run` on the first call; later callers
    /// wait for that run and share its answer.
    pub fn answer(&self, run: impl FnOnce() -> Answer) -> &Answer {
        self.answer.get_or_init(run)
    }
}

/// What a warm-started run's record says about its start: the source, the code's own residual at
/// the start (outside codes that report it) and how far it moved from there.
pub fn record_of(start: &WarmStart, result: &RunResult, model: &Model) -> WarmRecord {
    let moved = if result.displacement_m.len() == model.particles.len() {
        start.moved_from_start(&result.displacement_m)
    } else {
        None
    };
    WarmRecord {
        from_engine: start.from_engine.clone(),
        start_residual: result.outside.as_ref().and_then(|o| o.start_residual),
        moved_from_start: moved,
    }
}
