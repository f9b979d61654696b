//! The ESyS-Particle engine (`--engine esys`): Debian's ESyS-Particle 2.3.5 runs the exact beam
//! bbr-dem built, both bond models.
//!
//! The model is written into a run directory in ESyS's terms (carry.rs: one interaction group per
//! distinct bond stiffness, walls for supports, pins and the load), and
//! `esys_scripts/bbr_esys_driver.py` runs it under `mpirun -np (W+1) esysparticle` (rank 0 the
//! master, W workers: `--mpi W`), always in the loopback-only network of `engine::external`.
//! It relaxes the beam with viscous damping tuned to the first bending mode until the distance
//! to rest meets the tolerance, and writes every ball's displacement and rotation. ESyS's own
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
//! Files: this one (the engine and its run through `engine::external`), settings.rs (`--set`),
//! carry.rs (what ESyS can carry), plan.rs (time step, damping, estimates), export.rs (the run
//! directory's inputs), output.rs (reading the driver's output). Tests: tests/esys_engine.rs, tests/esys_crosscheck.rs.

use super::external::{self, Ended, Network, Process, RunDir, Tail};
use super::{Capabilities, Engine, RunOptions};
use crate::error::{Error, Result};
use crate::model::modes::bound::max_frequency_bound_rad_s;
use crate::model::modes::first::lowest_bending_omega;
use crate::model::{Bond, BondModel, Model};
use crate::result::{Convergence, Kinematics, ParallelLaw, RunResult, Timer};
use crate::solver::newton::forces::total_bond_forces;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod carry;
mod export;
mod output;
mod plan;
mod settings;
pub use carry::*;
pub use export::*;
pub use output::*;
pub use plan::*;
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
const INSTALL_HINT: &str = "apt-get install esys-particle";

/// What the driver writes and [`read_output`] reads (status.json last).
pub const OUTPUT_FILES: &[&str] = &["status.json", "displacements.csv"];

/// Names accepted by `--set` for this engine.
pub const SETTING_KEYS: &[&str] = &[
    "tolerance",
    "max_steps",
    "damping_ratio",
    "dt_safety",
    "check_interval",
    "wall_stiffness_factor",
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

fn stderr_tail(dir: &Path) -> String {
    external::tail(&dir.join("stderr.log"), 15, "\n", None)
}

impl Esys {
    /// `mpirun -np (workers + 1) esysparticle bbr_esys_driver.py`, refusing early when either is
    /// not installed.
    fn command(&self, workers: usize) -> Result<std::process::Command> {
        let esys = external::locate(
            self.executable.as_deref(),
            EXECUTABLE_ENV,
            "esysparticle",
            INSTALL_HINT,
        )
        .map_err(|m| engine_error(format!("ESyS-Particle is not installed: {m}"), None))?;
        let mpirun = external::locate(
            self.mpirun.as_deref(),
            MPIRUN_ENV,
            "mpirun",
            "apt-get install openmpi-bin",
        )
        .map_err(|m| engine_error(format!("ESyS-Particle needs mpirun: {m}"), None))?;
        let mut argv = external::mpirun_argv(&mpirun, workers + 1);
        argv.push(esys.into());
        argv.push(DRIVER_FILE.into());
        Ok(external::command(&argv))
    }

    fn run_in(&self, dir: &Path, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        let settings = Settings::from_options(opts)?;
        let carry = carry(model).map_err(|m| engine_error(m, None))?;
        let mut timer = Timer::start();
        let plan = Plan::of(model, &settings, opts)?;
        let workers = opts.mpi_ranks.max(1);
        let driver = driver_settings(model, &carry, &settings, &plan, workers);
        let cmd = self.command(workers)?;
        export(model, &carry, &driver, dir)?;
        timer.lap("export");

        let mut process = Process::start(
            ENGINE,
            cmd,
            Network::LoopbackOnly,
            dir,
            "stdout.log",
            "stderr.log",
            &format!("ESyS-Particle is not installed: {INSTALL_HINT}"),
        )?;
        let mut log = Tail::new(dir.join("stdout.log"));
        let mut last: Option<Progress> = None;
        let ended = process.wait(plan.time_limit_s, || {
            if let Some(p) = log
                .new_lines()
                .iter()
                .filter_map(|l| parse_progress(l))
                .next_back()
            {
                last = Some(p);
            }
        })?;
        let wall_s = process.elapsed_s();
        let status = match ended {
            Ended::Exited(status) => status,
            Ended::TimeLimit => {
                return Err(engine_error(
                    format!(
                        "time limit of {:.0} s hit {} (estimate: {} steps at {:.2e} s each; the \
                         limit is the smaller of --time-limit {} s and {START_S} s + \
                         {TIME_MARGIN} x the estimate of 3x its steps); raise --time-limit or \
                         loosen --set tolerance",
                        plan.time_limit_s,
                        match last {
                            Some(p) => format!(
                                "after {} steps (residual {:.3e}, tolerance {:.0e})",
                                p.step, p.residual, settings.tolerance
                            ),
                            None => "before the first residual check".into(),
                        },
                        plan.estimated_steps,
                        plan.step_cost_s,
                        opts.time_limit_s
                    ),
                    None,
                ));
            }
        };
        match status.code() {
            Some(0) => {}
            Some(EXIT_NO_ESYS) => {
                return Err(engine_error(
                    format!(
                        "ESyS-Particle is not installed: its python package esys.lsm cannot be \
                         imported; {INSTALL_HINT}\n{}",
                        stderr_tail(dir)
                    ),
                    None,
                ))
            }
            Some(EXIT_EXCEPTION) => {
                return Err(engine_error(
                    format!(
                        "the ESyS driver raised a Python exception; end of stderr.log:\n{}",
                        stderr_tail(dir)
                    ),
                    None,
                ))
            }
            _ => {
                return Err(engine_error(
                    format!(
                        "ESyS-Particle ended with {} (killed or crashed); end of stderr.log:\n{}",
                        external::describe_status(status),
                        stderr_tail(dir)
                    ),
                    None,
                ))
            }
        }
        for name in OUTPUT_FILES {
            if dir.join(name).exists() {
                external::check_written(dir, name).map_err(|m| engine_error(m, None))?;
            }
        }
        let mut after = Timer::start();
        let out = read_output(model, dir)?;
        let central = model.bond_model == BondModel::Central;
        let mut displacement_m = out.displacement_m;
        let mut rotation_rad = out.rotation_rad;
        let (settle_left, settle_right) = remove_support_motion(
            model,
            &mut displacement_m,
            (!central).then_some(rotation_rad.as_mut_slice()),
        );
        let rotation = (!central).then_some(rotation_rad);
        let bond_forces = total_bond_forces(model, &displacement_m, rotation.as_deref());
        after.lap("read output");
        let st = &out.status;

        let mut timings = timer.into_phases();
        timings.push(("esys setup".into(), st.setup_time_s));
        timings.push(("esys relax".into(), st.relax_time_s));
        timings.push((
            "esys process".into(),
            (wall_s - st.relax_time_s - st.setup_time_s).max(0.0),
        ));
        timings.extend(after.into_phases());

        let mut info = serde_json::Map::new();
        let mut put = |k: &str, v: serde_json::Value| {
            info.insert(k.into(), v);
        };
        put("esys_version", st.esys_version.clone().into());
        put("outcome", st.outcome.clone().into());
        put("workers", workers.into());
        put("plan", serde_json::to_value(&plan).unwrap_or_default());
        put(
            "settings",
            serde_json::to_value(settings).unwrap_or_default(),
        );
        put("load_relative_error", out.load_error.into());
        put(
            "support_settlement_m",
            serde_json::json!([settle_left, settle_right]),
        );
        put(
            "bond_forces",
            if central {
                "ESyS's central law kn (|r| - r0) on the current positions"
            } else {
                "the total parallel-bond law (native-newton's, solver::newton::forces) on ESyS's \
                 displacements and rotations (ESyS's field savers write 6 digits)"
            }
            .into(),
        );
        if carry.rotations_by_symmetry {
            put(
                "held_by_symmetry",
                "rx and rz of the plane row (every ball in one plane y = const, no y load)".into(),
            );
        }
        if st.steps > 0 {
            put(
                "us_per_step",
                (st.relax_time_s * 1e6 / st.steps as f64).into(),
            );
        }
        let result = RunResult {
            engine: ENGINE.into(),
            kinematics: Kinematics::GeometricallyExact,
            displacement_m,
            rotation_rad: rotation,
            bond_forces,
            convergence: Convergence {
                converged: st.converged,
                steps: Some(st.steps),
                residual: st.residual,
                history: st
                    .history
                    .iter()
                    .filter_map(|&(s, d)| d.map(|d| (s, d)))
                    .collect(),
                criterion: format!(
                    "distance to rest <= {:e}: largest change of a displacement over five e-folding \
                     times of the first mode's estimated decay / largest displacement, checked \
                     every {} steps, under viscous damping {:.3e} 1/s = {} x critical (ESyS; its force \
                     residual {}){}",
                    settings.tolerance,
                    settings.check_interval,
                    plan.viscosity_per_s,
                    settings.damping_ratio,
                    st.force_residual
                        .map(|r| format!("{r:.2e}"))
                        .unwrap_or_else(|| "not reported".into()),
                    if st.converged {
                        String::new()
                    } else {
                        format!("; stopped NOT converged after max_steps = {}", plan.max_steps)
                    }
                ),
                residual_kind: crate::result::ResidualKind::DisplacementChange,
                error_estimate: None,
            },
            timings_s: timings,
            info,
            provenance: None,
        };
        if let Some(what) = result.first_non_finite() {
            return Err(engine_error(format!("non-finite values: {what}"), None));
        }
        Ok(result)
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
};

impl Engine for Esys {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn supports(&self, model: &Model) -> std::result::Result<(), String> {
        carry(model).map(|_| ())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        Settings::from_options(opts)?;
        // Not installed: refused before a run directory is made.
        self.command(opts.mpi_ranks.max(1))?;
        let dir = RunDir::create(ENGINE, opts, "bbr-dem-esys-")?;
        let outcome = self.run_in(dir.path(), model, opts);
        dir.finish(outcome, opts.keep)
    }
}
