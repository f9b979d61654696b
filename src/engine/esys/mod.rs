//! The ESyS-Particle engine (`--engine esys`): Debian's ESyS-Particle 2.3.5 runs the exact beam
//! bbr-dem built, both bond models.
//!
//! The model is written into a run directory in ESyS's terms (carry.rs: one interaction group per
//! distinct bond stiffness, walls for supports, pins and the load), and
//! `esys_scripts/bbr_esys_driver.py` runs it under `mpirun -np (W+1) esysparticle` (rank 0 the
//! master, W workers: `--mpi W`), always in the loopback-only network of `engine::external`.
//! It relaxes the beam with viscous damping tuned to the first bending mode until the distance
//! to rest meets the tolerance (`--set kinetic_start=true`: first undamped from rest to the first
//! peak of the kinetic energy, every ball stopped there, docs/ENGINES.md "ESyS's steps"), and
//! writes every ball's displacement and rotation. ESyS's own
//! accelerations do not make a force residual that falls (it stalls near 1e-4 at any time step,
//! measured), so the stop is the largest change of a displacement over five e-folding times of
//! the first mode's estimated decay, over the largest displacement and over the share of the
//! error that decay removes in it.
//!
//! The mapping (docs/ENGINES.md, measured): the parallel bond is ESyS's rotational bond
//! (`RotBondPrms`, scaling off) with normalK = KN, shearK = KS, torsionK = KT, bendingK = 2 KB;
//! the central lattice is `NRotShortBondPrms` (rest length the initial distance) on non-rotational
//! spheres. ESyS has no per-component fixity and no per-particle force: each held component
//! (supports u_z, pins u_x, u_y) is a normal-only soft bonded wall, [`Settings::
//! wall_stiffness_factor`] times the largest kn, whose settlement is removed afterwards as a
//! rigid motion ([`remove_support_motion`]); the load is the same kind of spring to a wall kept
//! [`Settings::load_wall_distance_m`] below the loaded balls (checked on the wall's force to
//! [`LOAD_TOLERANCE`]). ESyS writes bond forces with 6 digits only, so they are recomputed here
//! on ESyS's displacements and rotations by the total laws native-newton solves
//! (`solver::newton::forces`): the central bonds' exactly as ESyS's `NRotShortBond` has them,
//! kn (|r| - r0) along the current direction; the parallel bonds' by the total parallel-bond law,
//! which gives no force at a rigid motion of a pair, as ESyS's rotational bond does. (The
//! small-strain law read the supports' rotations as a compression: reactions +90 % and sigma11
//! 1.2e-4 off on the R = 1 mm paper row, docs/ENGINES.md.)
//!
//! Files: this one (the engine and its registry row), run.rs (its hooks of the runner,
//! `engine::external::OutsideCode`), settings.rs (`--set`),
//! carry.rs (what ESyS can carry), plan.rs (time step, damping, estimates), export.rs (the run
//! directory's inputs), output.rs (reading the driver's output). Tests: tests/esys_engine.rs, tests/esys_crosscheck.rs.

use super::external::{self, Answer, DriverExits, Launch, Network, OutsideCode};
use super::{Capabilities, Engine, RunOptions};
use crate::error::{Error, Result};
use crate::model::modes::first::lowest_bending_omega;
use crate::model::{Bond, BondModel, Model};
use crate::result::{Kinematics, ParallelLaw, RunResult, Stop};
use crate::solver::newton::forces::total_bond_forces;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod carry;
mod export;
mod output;
mod plan;
mod run;
mod settings;
pub use carry::*;
pub use export::*;
pub use output::*;
pub use plan::*;
pub use run::*;
pub use settings::*;

/// Environment variable naming the `esysparticle` executable.
pub const EXECUTABLE_ENV: &str = "BBR_DEM_ESYS";
/// Environment variable naming the `mpirun` that starts it.
pub const MPIRUN_ENV: &str = "BBR_DEM_ESYS_MPIRUN";

const ENGINE: &str = "esys";
const DRIVER_SOURCE: &str = include_str!("../../../esys_scripts/bbr_esys_driver.py");
pub const DRIVER_FILE: &str = "bbr_esys_driver.py";
/// Exit status of the driver on a Python exception (it ends the whole job, not only itself).
pub const EXIT_EXCEPTION: i32 = 3;
/// Exit status of the driver when `import esys.lsm` fails.
pub const EXIT_NO_ESYS: i32 = 4;
const EXITS: DriverExits = DriverExits {
    not_installed: EXIT_NO_ESYS,
    exception: EXIT_EXCEPTION,
};
const INSTALL_HINT: &str = "apt-get install esys-particle";

/// What the driver writes and [`read_output`] reads (status.json last).
pub const OUTPUT_FILES: &[&str] = &["status.json", "displacements.csv"];

/// Names accepted by `--set` for this engine.
pub const SETTING_KEYS: &[&str] = &[
    "tolerance",
    "max_steps",
    "damping_ratio",
    "kinetic_start",
    "kinetic_interval",
    "dt_safety",
    "check_interval",
    "wall_stiffness_factor",
    "wall_ball_mass_scaling",
    "load_wall_distance_m",
];

/// The ESyS engine; `executable` and `mpirun` override [`EXECUTABLE_ENV`] and [`MPIRUN_ENV`],
/// which override the search on PATH.
#[derive(Debug, Clone, Default)]
pub struct Esys {
    pub executable: Option<PathBuf>,
    pub mpirun: Option<PathBuf>,
}

fn engine_error(message: impl Into<String>, run_dir: Option<&Path>) -> Error {
    let e = external::engine_error(ENGINE, message);
    match run_dir {
        Some(d) => external::with_run_dir(ENGINE, e, d),
        None => e,
    }
}

/// ESyS's registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: ENGINE,
    make: || Box::new(Esys::default()),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::ParallelBond, BondModel::Central],
    reduces_itself: false,
    runs_failure_scenes: false,
    uses_mpi: true,
    external: true,
    static_solve: false,
    parallel_law: Some(ParallelLaw::EsysRotational),
    warm_start: true,
    warm_start_rotations: false,
};

impl Engine for Esys {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn supports(&self, model: &Model) -> std::result::Result<(), String> {
        carry(model).map(|_| ())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        external::run(self, model, opts)
    }
}
