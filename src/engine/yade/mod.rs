//! The YADE engine (`--engine yade`): Debian's YADE 2023.02a runs the exact beam bbr-dem built.
//!
//! The model is exported into a run directory (balls, bonds with their own kn, ks, kr, ktw,
//! blocked DOFs, loads, solver settings), `yade_scripts/bbr_yade_driver.py` builds exactly those
//! interactions in YADE's library imported into plain python3 (the `yade` launcher would open
//! network ports), relaxes the beam (kinetic damping on native-explicit's scaled masses by
//! default, or Cundall local damping) until the residual of the free DOFs meets the tolerance, and writes displacements, rotations and the per-bond forces as YADE
//! holds them. This file converts those to the [`BondForce`] convention of `bond_law`; the
//! measures are computed by the same Rust code as for every engine.
//!
//! Sign conventions of YADE, measured with a two-ball test (and checked bond by bond against the
//! exact solve in `tests/yade_crosscheck.rs`): the normal of interaction (id1, id2) points from
//! id1 to id2; `normalForce` is compression-positive along it; YADE applies
//! -(normalForce + shearForce) to id1 and the opposite to id2; the bending and twisting spring
//! moment on id1 is -(moment_bending + moment_twist) and the opposite on id2.
//!
//! Settings (`--set key=value`): scheme (local | kinetic), mass_scaling, tolerance, max_steps,
//! damping, dt_safety, check_interval, threads (see [`Settings`]). The python and the library path can be overridden with the
//! environment variables [`PYTHON_ENV`] and [`LIB_ENV`].
//!
//! Files: this one (the engine and its registry row), run.rs (its hooks of the runner,
//! `engine::external::OutsideCode`), settings.rs (`--set`), physics.rs (the time step, blocked
//! DOFs), export.rs (the run directory's inputs), output.rs (reading the driver's output),
//! failure.rs (the failure cross-check's run, on the same runner); tests.rs.

use super::external::{self, Answer, DriverExits, Launch, Network, OutsideCode};
use super::{work, Capabilities, Engine, RunOptions};
use crate::error::{Error, Result};
use crate::model::law::BondForce;
use crate::model::modes::bound::max_frequency_bound_rad_s;
use crate::model::{BondModel, Model};
use crate::result::{Kinematics, ParallelLaw, RunResult, Stop};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Environment variable naming the python interpreter that runs the driver.
pub const PYTHON_ENV: &str = "BBR_DEM_YADE_PYTHON";
/// Environment variable naming the directory that holds YADE's python package `yade/`.
pub const LIB_ENV: &str = "BBR_DEM_YADE_LIB";
pub const DEFAULT_PYTHON: &str = "/usr/bin/python3";
pub const DEFAULT_LIB: &str = "/usr/lib/x86_64-linux-gnu/yade-double/py";

const ENGINE: &str = "yade";
const DRIVER_SOURCE: &str = include_str!("../../../yade_scripts/bbr_yade_driver.py");
pub const DRIVER_FILE: &str = "bbr_yade_driver.py";
/// What both drivers set up alike, written beside them (`import bbr_yade_common`).
const COMMON_SOURCE: &str = include_str!("../../../yade_scripts/bbr_yade_common.py");
pub const COMMON_FILE: &str = "bbr_yade_common.py";

/// Writes a driver and the common module it imports into the run directory.
pub(crate) fn write_driver(dir: &Path, file: &str, source: &str) -> Result<()> {
    export::write_file(&dir.join(COMMON_FILE), COMMON_SOURCE.as_bytes())?;
    export::write_file(&dir.join(file), source.as_bytes())
}
/// The exit statuses of both drivers: 4 when `import yade` fails, 1 on a Python exception.
const EXITS: DriverExits = DriverExits {
    not_installed: 4,
    exception: 1,
};
const INSTALL: &str = "apt-get install yade";
const INSTALL_HINT: &str = "install it with `apt-get install yade`";

/// What the driver writes and [`read_output`] reads (status.json last).
pub const OUTPUT_FILES: &[&str] = &["status.json", "displacements.csv", "bond_forces.csv"];

/// Names accepted by `--set` for this engine.
pub const SETTING_KEYS: &[&str] = &[
    "ramp_periods",
    "scheme",
    "mass_scaling",
    "tolerance",
    "max_steps",
    "damping",
    "dt_safety",
    "check_interval",
    "threads",
];

/// The YADE engine, with the interpreter and library it runs.
#[derive(Debug, Clone)]
pub struct Yade {
    pub python: PathBuf,
    pub lib_dir: PathBuf,
}

impl Yade {
    /// The Debian paths, overridden by [`PYTHON_ENV`] and [`LIB_ENV`] when set.
    pub fn from_env() -> Yade {
        let var = |k: &str, d: &str| {
            std::env::var_os(k)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from(d))
        };
        Yade {
            python: var(PYTHON_ENV, DEFAULT_PYTHON),
            lib_dir: var(LIB_ENV, DEFAULT_LIB),
        }
    }

    /// The interpreter and YADE's library directory as absolute paths (the driver runs in its
    /// run directory); refuses early, with the install command, when either is absent.
    pub fn check_installed(&self) -> Result<(PathBuf, PathBuf)> {
        if !self.python.is_file() {
            return Err(engine_error(
                format!(
                    "YADE is not installed: no python interpreter at {} (set {PYTHON_ENV} to another one); {INSTALL_HINT}",
                    self.python.display()
                ),
                None,
            ));
        }
        if !self.lib_dir.join("yade").join("__init__.py").is_file() {
            return Err(engine_error(
                format!(
                    "YADE is not installed: no python package yade/ in {} (set {LIB_ENV} to the directory that holds it); {INSTALL_HINT}",
                    self.lib_dir.display()
                ),
                None,
            ));
        }
        Ok((
            external::absolute(&self.python),
            external::absolute(&self.lib_dir),
        ))
    }
}

mod export;
pub mod failure;
mod output;
mod physics;
mod run;
mod settings;
pub use export::*;
pub use output::*;
pub use physics::*;
pub use run::*;
pub use settings::*;

fn engine_error(message: impl Into<String>, run_dir: Option<&Path>) -> Error {
    let e = external::engine_error(ENGINE, message);
    match run_dir {
        Some(d) => external::with_run_dir(ENGINE, e, d),
        None => e,
    }
}

/// Time per interaction and step assumed by the estimate (s): above the 130-230 ns measured on
/// an idle machine; `work::SLACK` covers a busy one (1.2 us measured beside four builders).
pub const SECONDS_PER_INTERACTION_STEP: f64 = 5e-7;

/// The run's work, estimated before it starts (`engine::work`): the steps of its scheme over
/// omega_1 dt, with the first bending mode of the masses it runs (scaled or not).
pub fn work_estimate(model: &Model, settings: &Settings, step: &Step) -> work::Work {
    let omega1 =
        crate::model::modes::first::lowest_bending_omega(model, &step.mass_kg, &step.inertia_kg_m2)
            .unwrap_or(f64::NAN);
    let per_radian = match settings.scheme {
        Scheme::Kinetic => work::KINETIC_STEPS_PER_RADIAN,
        Scheme::Local => work::LOCAL_STEPS_PER_RADIAN,
    };
    work::Work::relaxation(
        per_radian,
        omega1,
        step.dt_s,
        model.bonds.len(),
        SECONDS_PER_INTERACTION_STEP,
    )
}

/// YADE's registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: ENGINE,
    make: || Box::new(Yade::from_env()),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::ParallelBond, BondModel::Central],
    reduces_itself: false,
    // Its failure cross-check (failure.rs) is a separate path, not `engine::run`.
    runs_failure_scenes: false,
    uses_mpi: false,
    external: true,
    static_solve: false,
    parallel_law: Some(ParallelLaw::Incremental),
    warm_start: true,
    warm_start_rotations: false,
};

impl Engine for Yade {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        external::run(self, model, opts)
    }
}

#[cfg(test)]
mod tests;
