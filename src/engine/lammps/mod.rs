//! LAMMPS (Debian's `lammps` 20220106, binary `lmp`, "29 Sep 2021 Update 2") as an engine for the
//! central-force lattice.
//!
//! This LAMMPS has no BPM package: its bond styles are central springs (`bond_style harmonic`,
//! energy K (r - r0)^2, so K = k/2), so it runs the central-force lattice and refuses the
//! parallel-bond model, naming the reason.
//!
//! LAMMPS is the parent of LIGGGHTS, and the two share (`engine::external::lammps_family`) the
//! data file, the groups file, the screen of the chunked loop, the dumps, the `--set` settings,
//! the plan (time step, damping, chunks, line-search limit) and the run. What is LAMMPS's own:
//! its deck (`lammps_inputs/bbr_static.in.template`, LAMMPS syntax), its executable and the
//! units. The minimizer's line search has absolute thresholds (energy and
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
//! Files: this one (the engine, its `Code` of the LAMMPS family and its registry row), deck.rs
//! (the units and the deck); the run is `engine::external::lammps_family`'s. Tests:
//! tests/lammps_engine.rs (no LAMMPS needed), tests/lammps_crosscheck.rs.

use super::external;
use super::external::lammps_family::{
    self, num, Code, Family, Method, Plan, Types, Units, BONDS_FILE, DATA_FILE, DECK_FILE,
    GROUPS_FILE, POSITIONS_FILE,
};
use super::{Capabilities, Engine, RunOptions};
use crate::error::{Error, Result};
use crate::model::{BondModel, Model};
use crate::result::{Kinematics, RunResult};
use std::path::PathBuf;

pub const ENGINE_NAME: &str = "lammps";
/// Path of the `lmp` executable, overriding the search on PATH.
pub const EXECUTABLE_ENV: &str = "BBR_LAMMPS";
pub use lammps_family::MPIRUN_ENV;

const TEMPLATE: &str = include_str!("../../../lammps_inputs/bbr_static.in.template");

/// LAMMPS as a code of the LAMMPS family.
pub const CODE: Code = Code {
    engine: ENGINE_NAME,
    capabilities: &CAPABILITIES,
    label: "LAMMPS",
    ghost_cutoff_command: "comm_modify cutoff",
    executable: "lmp",
    executable_env: EXECUTABLE_ENV,
    install: "apt-get install lammps",
    // No log.cite in the run directory.
    extra_args: &["-nocite"],
    units: units_of,
    deck,
    no_rotational_bond: "Debian's LAMMPS 20220106 (29 Sep 2021) predates the BPM package that \
                         has them: its bond styles are central springs only (bond_style harmonic)",
};

mod deck;
pub use deck::*;

/// The LAMMPS engine. `executable` and `mpirun` override the environment variables BBR_LAMMPS
/// and BBR_MPIRUN, which override the search on PATH.
#[derive(Debug, Clone, Default)]
pub struct Lammps {
    pub executable: Option<PathBuf>,
    pub mpirun: Option<PathBuf>,
}

/// LAMMPS's registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: ENGINE_NAME,
    make: || Box::new(Lammps::default()),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::Central],
    reduces_itself: false,
    runs_failure_scenes: false,
    uses_mpi: true,
    external: true,
    static_solve: false,
    parallel_law: None,
    warm_start: true,
    warm_start_rotations: false,
};

impl Engine for Lammps {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }

    fn supports(&self, model: &Model) -> std::result::Result<(), String> {
        lammps_family::supports_central(model, CODE.no_rotational_bond)
    }

    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        let family = Family {
            code: &CODE,
            executable: self.executable.clone(),
            mpirun: self.mpirun.clone(),
        };
        external::run(&family, model, opts)
    }
}
