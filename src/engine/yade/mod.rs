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
//! Files: this one (the engine, the driver's run through `engine::external`), settings.rs
//! (`--set`), physics.rs (the time step, blocked DOFs), export.rs (the run directory's inputs),
//! output.rs (reading the driver's output), failure.rs (the failure cross-check's run); tests.rs.

use super::external::{self, Ended, Network, Process, RunDir, Tail};
use super::{work, Capabilities, Engine, RunOptions};
use crate::error::{Error, Result};
use crate::model::law::BondForce;
use crate::model::modes::bound::max_frequency_bound_rad_s;
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, ParallelLaw, RunResult, Timer};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;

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
/// Exit status of the driver when `import yade` fails.
const EXIT_NO_YADE: i32 = 4;
const INSTALL_HINT: &str = "install it with `apt-get install yade`";

/// What the driver writes and [`read_output`] reads (status.json last).
pub const OUTPUT_FILES: &[&str] = &["status.json", "displacements.csv", "bond_forces.csv"];

/// Names accepted by `--set` for this engine.
pub const SETTING_KEYS: &[&str] = &[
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

    /// Refuses early, with the install command, when the interpreter or YADE's package is absent.
    pub fn check_installed(&self) -> Result<()> {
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
        Ok(())
    }
}

mod export;
pub mod failure;
mod output;
mod physics;
mod settings;
pub use export::*;
pub use output::*;
pub use physics::*;
pub use settings::*;

fn engine_error(message: impl Into<String>, run_dir: Option<&Path>) -> Error {
    let e = external::engine_error(ENGINE, message);
    match run_dir {
        Some(d) => external::with_run_dir(ENGINE, e, d),
        None => e,
    }
}

/// The last `lines` lines of a text file (empty when unreadable).
fn tail(path: &Path, lines: usize) -> String {
    external::tail(path, lines, "\n", None)
}

/// How the driver process ended.
struct Finished {
    wall_s: f64,
    last: Option<Progress>,
}

impl Yade {
    /// Runs the driver in `dir`, enforcing the time limit and drawing progress.
    fn run_driver(
        &self,
        dir: &Path,
        settings: &Settings,
        opts: &RunOptions,
        time_limit_s: f64,
    ) -> Result<Finished> {
        let stderr_path = dir.join("stderr.log");
        let mut cmd = Command::new(&self.python);
        cmd.arg(DRIVER_FILE)
            .arg(".")
            .env("BBR_YADE_LIB", &self.lib_dir)
            .env("OMP_NUM_THREADS", settings.threads.to_string());
        // Progress lines go to stdout.log, read back between polls.
        let mut process = Process::start(
            ENGINE,
            cmd,
            Network::Host,
            dir,
            "stdout.log",
            "stderr.log",
            &format!("YADE is not installed: {INSTALL_HINT}"),
        )?;
        let bar = if opts.progress {
            indicatif::ProgressBar::with_draw_target(
                Some(settings.max_steps),
                indicatif::ProgressDrawTarget::stderr(),
            )
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "yade {elapsed_precise} [{bar:30}] step {pos}/{len} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_message("building the beam in YADE");

        let mut log = Tail::new(dir.join("stdout.log"));
        let mut last: Option<Progress> = None;
        let ended = process.wait(time_limit_s, || {
            for p in log.new_lines().iter().filter_map(|l| parse_progress(l)) {
                bar.set_position(p.step);
                bar.set_message(format!(
                    "residual {:.2e} (tolerance {:.0e}), deflection {:.6e} m",
                    p.residual, settings.tolerance, p.deflection_m
                ));
                last = Some(p);
            }
        })?;
        let status = match ended {
            Ended::Exited(status) => status,
            Ended::TimeLimit => {
                bar.abandon();
                return Err(engine_error(
                    format!(
                        "time limit of {} s hit {}; raise --time-limit or loosen --set tolerance",
                        time_limit_s,
                        match last {
                            Some(p) => format!(
                                "after {} steps (residual {:.3e}, tolerance {:.0e})",
                                p.step, p.residual, settings.tolerance
                            ),
                            None => "before the first residual check".into(),
                        }
                    ),
                    None,
                ));
            }
        };
        bar.finish_and_clear();
        let wall_s = process.elapsed_s();
        match status.code() {
            Some(0) => Ok(Finished { wall_s, last }),
            Some(EXIT_NO_YADE) => Err(engine_error(
                format!(
                    "YADE is not installed: python cannot import it from {}; {INSTALL_HINT}\n{}",
                    self.lib_dir.display(),
                    tail(&stderr_path, 5)
                ),
                None,
            )),
            Some(1) => Err(engine_error(
                format!(
                    "the YADE driver raised a Python exception; end of stderr.log:\n{}",
                    tail(&stderr_path, 15)
                ),
                None,
            )),
            _ => Err(engine_error(
                format!(
                    "the YADE driver ended with {}; end of stderr.log:\n{}",
                    external::describe_status(status),
                    tail(&stderr_path, 15)
                ),
                None,
            )),
        }
    }

    fn run_in(
        &self,
        dir: &Path,
        model: &Model,
        opts: &RunOptions,
        settings: &Settings,
    ) -> Result<RunResult> {
        let mut timer = Timer::start();
        let omega = max_frequency_bound_rad_s(model);
        let step = Step::of(model, settings);
        let dt = step.dt_s;
        export(model, settings, &step, dir)?;
        let work = work_estimate(model, settings, &step);
        let time_limit_s = work.time_limit_s(opts.time_limit_s);
        if opts.progress {
            eprintln!(
                "yade: {} interactions, estimated {} (time limit {:.0} s)",
                model.bonds.len(),
                work.describe(),
                time_limit_s
            );
        }
        timer.lap("export");
        let finished = self.run_driver(dir, settings, opts, time_limit_s)?;
        for name in OUTPUT_FILES {
            if dir.join(name).exists() {
                external::check_written(dir, name).map_err(|m| engine_error(m, None))?;
            }
        }
        let mut after = Timer::start();
        let out = read_output(model, dir)?;
        after.lap("read output");
        let st = &out.status;

        let mut timings = timer.into_phases();
        let write_s = (st.wall_time_s - st.setup_time_s - st.relax_time_s).max(0.0);
        timings.push(("yade setup".into(), st.setup_time_s));
        timings.push(("yade relax".into(), st.relax_time_s));
        timings.push(("yade write".into(), write_s));
        timings.push((
            "yade process".into(),
            (finished.wall_s - st.wall_time_s).max(0.0),
        ));
        timings.extend(after.into_phases());

        let mut info = serde_json::Map::new();
        let mut put = |k: &str, v: serde_json::Value| {
            info.insert(k.into(), v);
        };
        put("yade_version", st.yade_version.clone().into());
        put("outcome", st.outcome.clone().into());
        put("dt_s", dt.into());
        put("omega_max_bound_rad_s", omega.into());
        put("scheme", settings.scheme.name().into());
        put("mass_scaling", settings.mass_scaling.into());
        put("damping", settings.integrator_damping().into());
        if let Some(r) = st.kinetic_restarts {
            put("kinetic_restarts", r.into());
        }
        put("dt_safety", settings.dt_safety.into());
        put("tolerance", settings.tolerance.into());
        put("max_steps", settings.max_steps.into());
        put("check_interval", settings.check_interval.into());
        put("threads", settings.threads.into());
        put("interactions", st.interactions_final.into());
        put("estimated_steps", work.steps.into());
        put("estimated_s", work.seconds().into());
        put("time_limit_s", time_limit_s.into());
        if st.steps > 0 {
            let ns = st.relax_time_s * 1e9 / (st.steps as f64 * model.bonds.len().max(1) as f64);
            put("ns_per_interaction_step", ns.into());
        }
        if let Some(p) = finished.last {
            put("last_check_step", p.step.into());
        }

        let result = RunResult {
            engine: ENGINE.into(),
            kinematics: Kinematics::GeometricallyExact,
            displacement_m: out.displacement_m,
            rotation_rad: (model.bond_model == BondModel::ParallelBond).then_some(out.rotation_rad),
            bond_forces: out.bond_forces,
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
                    "|unbalanced force on free DOFs| / |load| (moments over R) <= {:e}, checked every {} steps (YADE, {}{}){}",
                    settings.tolerance,
                    settings.check_interval,
                    match settings.scheme {
                        Scheme::Local => format!("local damping {}", settings.damping),
                        Scheme::Kinetic => "kinetic damping".into(),
                    },
                    if settings.mass_scaling { ", scaled masses" } else { "" },
                    match st.outcome.as_str() {
                        "converged" => String::new(),
                        "stalled" => "; stopped NOT converged: the residual stalled (no new \
                                      best over the last quarter of the run), its round-off \
                                      floor at this load: loosen --set tolerance or raise the load"
                            .into(),
                        _ => format!(
                            "; stopped NOT converged after max_steps = {}",
                            settings.max_steps
                        ),
                    }
                ),
                residual_kind: crate::result::ResidualKind::Force,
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
};

impl Engine for Yade {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        let settings = Settings::from_options(opts)?;
        self.check_installed()?;
        let dir = RunDir::create(ENGINE, opts, "bbr-dem-yade-")?;
        let outcome = self.run_in(dir.path(), model, opts, &settings);
        dir.finish(outcome, opts.keep)
    }
}

#[cfg(test)]
mod tests;
