//! What LIGGGHTS and LAMMPS (its parent) share: the data file (atoms `id mol type x y z`,
//! masses, harmonic bond coefficients, bonds, every value as the shortest decimal that reads
//! back to the same double), the groups file (supports by `fix setforce`, loads by `fix
//! addforce`), the deck template's placeholders, the screen of the deck's chunked loop and the
//! position and bond-force dumps, and the checks of a finished run's screen.
//!
//! Each engine keeps its own deck template, command line, plan and `Engine` impl
//! (src/engine/liggghts/, src/engine/lammps/). Values are written in the deck's [`Units`]: SI for
//! LIGGGHTS; scaled for LAMMPS, whose minimizer has absolute thresholds (docs/ENGINES.md).
//!
//! Files: data.rs (units, types, the data and groups files, the template), output.rs (the screen
//! and the dumps), check.rs (what a finished run's screen must show).

use crate::engine::RunOptions;
use crate::error::{Error, Result};
use crate::model::law::{self, BondForce};
use crate::model::Model;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitStatus;

pub const DECK_FILE: &str = "bbr.in";
pub const DATA_FILE: &str = "beam.data";
pub const GROUPS_FILE: &str = "groups.in";
pub const POSITIONS_FILE: &str = "positions.dump";
pub const BONDS_FILE: &str = "bonds.dump";
pub const SCREEN_FILE: &str = "screen.txt";
pub const STDERR_FILE: &str = "stderr.txt";

/// Which code of the family ran, for its messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Code {
    /// The engine's registry name (errors are the engine's).
    pub engine: &'static str,
    /// How the code names itself ("LIGGGHTS", "LAMMPS").
    pub label: &'static str,
    /// The deck command that sets the ghost-atom cutoff, named when bonds reach beyond it.
    pub ghost_cutoff_command: &'static str,
}

mod check;
mod data;
mod output;
pub use check::*;
pub use data::*;
pub use output::*;
