//! LIGGGHTS-PUBLIC 3.8.0 (Debian's `liggghts`) as an engine for the central-force lattice.
//!
//! This LIGGGHTS has no rotational bond (only `bond_style harmonic`, energy K (r - r0)^2, so
//! K = k/2), so it runs the central-force lattice and refuses the parallel-bond model.
//!
//! One run: bbr-dem writes into a run directory the data file (atoms `id mol type x y z`, masses,
//! bond types with their coefficients at full precision, bonds), a groups file (atom types ->
//! supports, loads, deflection balls) and the deck filled in from
//! `liggghts_inputs/bbr_static.in.template`; it runs `liggghts` (under `mpirun -np N` for more
//! than one rank) with the screen kept line-buffered in `screen.txt`, and reads back the
//! positions and the per-bond forces, both dumped with 17 digits.
//!
//! Two static methods (`--set method=relax|minimize`):
//! - `relax`: velocity Verlet (`fix nve`) with viscous damping (`fix viscous`) tuned to a
//!   fraction of critical for the first bending mode, at a fraction of the critical time step;
//! - `minimize`: conjugate gradients (`min_style cg`, `min_modify line quadratic`, the load's
//!   energy counted through `fix_modify energy yes`).
//!
//! LIGGGHTS has no usable convergence criterion here (see docs/ENGINES.md), so the deck runs the
//! solve in chunks and stops when the relative change of the midspan deflection over one chunk
//! has been below its tolerance for two chunks in a row and fnorm/|load| is below its own. The
//! reported residual is recomputed in Rust from the dumped state: |sum of bond forces + loads on
//! the free DOFs| / |load|, with each bond force along its current direction (LIGGGHTS is
//! geometrically exact).
//!
//! Files: settings.rs (`--set` and the plan), physics.rs (the estimates the plan uses), deck.rs
//! (the deck; the data and groups files, the screen and the dumps are
//! `engine::external::lammps_family`'s, shared with LAMMPS), process.rs (the run, through
//! `engine::external`, and the `Engine` impl); tests.rs.

use super::external::{self, Ended, Network, Process, RunDir, Tail};
use super::{Capabilities, Engine, RunOptions};
use crate::error::{Error, Result};
use crate::model::law;
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use crate::theory::{self, Theory};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};

pub const ENGINE_NAME: &str = "liggghts";
/// Path of the `liggghts` executable, overriding the search on PATH.
pub const EXECUTABLE_ENV: &str = "BBR_LIGGGHTS";
/// Path of `mpirun`, overriding the search on PATH.
pub const MPIRUN_ENV: &str = "BBR_MPIRUN";

const TEMPLATE: &str = include_str!("../../../liggghts_inputs/bbr_static.in.template");
/// LIGGGHTS in the messages of the code it shares with LAMMPS (`external::lammps_family`).
pub const CODE: Code = Code {
    engine: ENGINE_NAME,
    label: "LIGGGHTS",
    ghost_cutoff_command: "communicate single cutoff",
};

// The data file, the groups file, the screen and the dumps are the LAMMPS family's.
pub use super::external::lammps_family::{
    data_file, dump_rows, groups_file, num, number, parse_bond_forces, parse_chunk,
    parse_positions, types_by, AtomKind, Chunk, Code, Screen, Types, Units, BONDS_FILE, DATA_FILE,
    DECK_FILE, GROUPS_FILE, POSITIONS_FILE, SCREEN_FILE, STDERR_FILE,
};

mod deck;
mod physics;
mod process;
mod settings;
pub use deck::*;
pub use physics::*;
pub use process::*;
pub use settings::*;

#[cfg(test)]
mod tests;
