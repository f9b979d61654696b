//! What LIGGGHTS and LAMMPS (its parent) share: the data file (atoms `id mol type x y z`,
//! masses, harmonic bond coefficients, bonds, every value as the shortest decimal that reads
//! back to the same double), the groups file (supports by `fix setforce`, loads by `fix
//! addforce`), the deck template's placeholders, the screen of the deck's chunked loop and the
//! position and bond-force dumps, and the checks of a finished run's screen.
//!
//! The `--set` settings and the plan are one for both, and so is the run: [`Family`] is the
//! family's `OutsideCode`, and a code of the family is one [`Code`] constant (its names, its
//! executable, its units and its deck) in its own folder (src/engine/liggghts/,
//! src/engine/lammps/) with its deck template and its registry row. Values are written in the
//! deck's [`Units`]: SI for LIGGGHTS; scaled for LAMMPS, whose minimizer has absolute thresholds
//! (docs/ENGINES.md).
//!
//! Files: data.rs (units, types, the data and groups files, the template), plan.rs (`--set` and
//! the plan), physics.rs (the estimates the plan uses), output.rs (the screen and the dumps),
//! check.rs (what a finished run's screen must show), run.rs (the family's hooks of the
//! runner).

use crate::engine::{Capabilities, RunOptions};
use crate::error::{Error, Result};
use crate::model::law::{self, BondForce};
use crate::model::Model;
use crate::result::Stop;
use crate::theory::{self, Theory};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;

pub const DECK_FILE: &str = "bbr.in";
pub const DATA_FILE: &str = "beam.data";
pub const GROUPS_FILE: &str = "groups.in";
pub const POSITIONS_FILE: &str = "positions.dump";
pub const BONDS_FILE: &str = "bonds.dump";
pub const SCREEN_FILE: &str = "screen.txt";
pub const STDERR_FILE: &str = "stderr.txt";

/// Path of `mpirun` for either code, overriding the search on PATH.
pub const MPIRUN_ENV: &str = "BBR_MPIRUN";

/// A code of the family: what differs between LIGGGHTS and LAMMPS.
#[derive(Clone, Copy)]
pub struct Code {
    /// The engine's registry name (errors are the engine's).
    pub engine: &'static str,
    /// Its registry row.
    pub capabilities: &'static Capabilities,
    /// How the code names itself ("LIGGGHTS", "LAMMPS").
    pub label: &'static str,
    /// The deck command that sets the ghost-atom cutoff, named when bonds reach beyond it.
    pub ghost_cutoff_command: &'static str,
    /// The executable's name on PATH, and the environment variable that overrides it.
    pub executable: &'static str,
    pub executable_env: &'static str,
    /// The command that installs it.
    pub install: &'static str,
    /// Arguments after `-in DECK -log none`.
    pub extra_args: &'static [&'static str],
    /// The units its deck is written in, for a model (an error when the model has no scale).
    pub units: fn(&Model) -> Result<Units>,
    /// Its deck, filled in from its template.
    pub deck: fn(&Model, &Plan, &Types) -> Result<String>,
    /// Why it has no rotational bond (its `supports` names it).
    pub no_rotational_bond: &'static str,
}

impl std::fmt::Debug for Code {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Code")
            .field("engine", &self.engine)
            .finish()
    }
}

mod check;
mod data;
mod output;
mod physics;
mod plan;
mod run;
pub use check::*;
pub use data::*;
pub use output::*;
pub use physics::*;
pub use plan::*;
pub use run::*;
