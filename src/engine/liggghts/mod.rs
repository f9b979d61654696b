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
//! Files: this one (the engine, its `Code` of the LAMMPS family and its registry row), deck.rs
//! (the deck). The settings, the plan, the data and groups files, the screen, the dumps and the
//! run are `engine::external::lammps_family`'s, shared with LAMMPS; tests.rs.

use super::external::{self, lammps_family::Family};
use super::{Capabilities, Engine, RunOptions};
use crate::error::Result;
use crate::model::{BondModel, Model};
use crate::result::{Kinematics, RunResult};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;

pub const ENGINE_NAME: &str = "liggghts";
/// Path of the `liggghts` executable, overriding the search on PATH.
pub const EXECUTABLE_ENV: &str = "BBR_LIGGGHTS";

const TEMPLATE: &str = include_str!("../../../liggghts_inputs/bbr_static.in.template");

/// LIGGGHTS as a code of the LAMMPS family (`external::lammps_family`).
pub const CODE: Code = Code {
    engine: ENGINE_NAME,
    capabilities: &CAPABILITIES,
    label: "LIGGGHTS",
    ghost_cutoff_command: "communicate single cutoff",
    executable: "liggghts",
    executable_env: EXECUTABLE_ENV,
    install: "apt-get install liggghts",
    extra_args: &[],
    units: |_| Ok(Units::SI),
    deck,
    no_rotational_bond:
        "LIGGGHTS-PUBLIC 3.8.0 has none (only bond_style harmonic, a central spring)",
};

// The settings, the plan, the data file, the groups file, the screen and the dumps are the
// LAMMPS family's.
pub use super::external::lammps_family::{
    critical_time_step_s, data_file, dump_rows, first_bending_mode_rad_s, groups_file,
    highest_mode_rad_s, num, number, parse_bond_forces, parse_chunk, parse_positions,
    reference_mass_kg, residual_floor_estimate, types_by, verlet_amplification, AtomKind, Chunk,
    Code, Method, Plan, Screen, Settings, Types, Units, BONDS_FILE, DATA_FILE, DECK_FILE,
    GROUPS_FILE, MPIRUN_ENV, POSITIONS_FILE, SCREEN_FILE, SETTING_KEYS, SKIN_OVER_SPACING,
    STDERR_FILE,
};

mod deck;
pub use deck::*;

/// The LIGGGHTS engine. `executable` and `mpirun` override the environment variables
/// BBR_LIGGGHTS and BBR_MPIRUN, which override the search on PATH.
#[derive(Debug, Clone, Default)]
pub struct Liggghts {
    pub executable: Option<PathBuf>,
    pub mpirun: Option<PathBuf>,
}

/// Turns what the screen says into the first error that applies, if any.
pub fn check_screen(
    screen: &Screen,
    status: ExitStatus,
    model: &Model,
    residual_floor: f64,
    dir: &Path,
) -> Result<()> {
    external::lammps_family::check_screen(CODE, screen, status, model, residual_floor, dir)
}

/// LIGGGHTS's registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: ENGINE_NAME,
    make: || Box::new(Liggghts::default()),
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

impl Engine for Liggghts {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }

    fn supports(&self, model: &Model) -> std::result::Result<(), String> {
        external::lammps_family::supports_central(model, CODE.no_rotational_bond)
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

#[cfg(test)]
mod tests;
