//! LAMMPS (Debian's `lammps` 20220106, binary `lmp`, "29 Sep 2021 Update 2") as an engine for the
//! central-force lattice.
//!
//! This LAMMPS has no BPM package: its bond styles are central springs (`bond_style harmonic`,
//! energy K (r - r0)^2, so K = k/2), so it runs the central-force lattice and refuses the
//! parallel-bond model, naming the reason.
//!
//! LAMMPS is the parent of LIGGGHTS, and the two share the data file, the groups file, the
//! screen of the chunked loop and the dumps (`engine::external::lammps_family`), the `--set`
//! settings and the plan (time step, damping, chunks, line-search limit: `engine::liggghts`).
//! What is LAMMPS's own: its deck (`lammps_inputs/bbr_static.in.template`, LAMMPS syntax), its
//! command line, and the units. The minimizer's line search has absolute thresholds (energy and
//! step) that make CG crawl in SI on this beam, so the deck runs in `units lj` with every value
//! scaled: lengths by the power of two nearest the lattice spacing d, forces by the power of two
//! nearest k_max d / 1e8 (the stiffest bond is then ~1e8), masses by the power of two nearest a
//! ball's mass. Powers of two make the scaling exact both ways; the plan is made in SI and its
//! time step, damping and line-search limit converted.
//!
//! Two static methods (`--set method=relax|minimize`), as for LIGGGHTS: damped relaxation (`fix
//! nve` + `fix viscous`) and conjugate gradients (`minimize`, `min_style cg`). `--mpi N` runs
//! `mpirun -np N lmp` in a network namespace holding only loopback.
//!
//! Files: deck.rs (the units and the deck), run.rs (the command, the run, the result, the
//! `Engine` impl). Tests: tests/lammps_engine.rs (no LAMMPS needed), tests/lammps_crosscheck.rs.

use super::external::lammps_family::{
    self, check_screen, last_lines, num, parse_bond_forces, parse_chunk, parse_positions, Code,
    Screen, Types, Units, BONDS_FILE, DATA_FILE, DECK_FILE, GROUPS_FILE, POSITIONS_FILE,
    SCREEN_FILE, STDERR_FILE,
};
use super::external::{self, Ended, Network, Process, RunDir, Tail};
use super::liggghts::{Method, Plan, Settings};
use super::{Capabilities, Engine, RunOptions};
use crate::error::{Error, Result};
use crate::model::law;
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use std::path::{Path, PathBuf};
use std::process::Command;

pub const ENGINE_NAME: &str = "lammps";
/// Path of the `lmp` executable, overriding the search on PATH.
pub const EXECUTABLE_ENV: &str = "BBR_LAMMPS";
/// Path of `mpirun`, overriding the search on PATH.
pub const MPIRUN_ENV: &str = "BBR_MPIRUN";

const TEMPLATE: &str = include_str!("../../../lammps_inputs/bbr_static.in.template");

/// LAMMPS in the messages of the code it shares with LIGGGHTS.
pub const CODE: Code = Code {
    engine: ENGINE_NAME,
    label: "LAMMPS",
    ghost_cutoff_command: "comm_modify cutoff",
};

mod deck;
mod run;
pub use deck::*;
pub use run::*;
