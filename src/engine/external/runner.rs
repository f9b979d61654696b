//! One run of an outside code, the same for every code: [`OutsideCode`] holds what differs from
//! code to code as small hooks, [`run`] (and [`execute`], for a run that is not an engine's)
//! does the rest once.
//!
//! A run, in order:
//! 1. `prepare`: the settings, the model's refusals, the executables found and made absolute,
//!    the plan. Nothing is written yet, so a refusal leaves nothing behind.
//! 2. The run directory ([`RunDir`]), the outputs an earlier run may have left there cleared
//!    ([`clear_outputs`]), then `write_inputs`.
//! 3. The process ([`Process`]): its own process group, stdin closed, stdout and stderr into
//!    the run directory, its own TMPDIR there, Open MPI on loopback (and every mpirun in a
//!    loopback-only network), the time limit, the interrupt; `progress` reads its stdout between
//!    polls for the progress line and for the time-limit message.
//! 4. `reported` (the version the code printed, its own time per bond update) into
//!    [`RECEIPT_FILE`], whatever the outcome; `classify_exit`; every output it wrote checked
//!    against the start stamp ([`check_written`]); `read`.
//! 5. [`run`] makes the [`RunResult`]: convergence from the code's [`Stop`] (the only place an
//!    outside code's stop decides it), the typed [`OutsideRun`], the [`Provenance`], the check
//!    that every number is finite.
//!
//! Any error from step 2 on keeps the run directory and names it.

use super::*;
use crate::engine::{Capabilities, RunOptions};
use crate::model::law::BondForce;
use crate::model::Model;
use crate::result::{Convergence, OutsideRun, Provenance, ResidualKind, Stop, Timer};
use serde::{Deserialize, Serialize};

/// What `prepare` works out before anything is written.
pub struct Launch<J> {
    /// The code's own plan (settings, time step, units, ...), for the later hooks.
    pub job: J,
    /// The command line, program first; every executable in it an absolute path (a relative
    /// one would not resolve in the run directory, where the process starts).
    pub argv: Vec<OsString>,
    /// Environment variables of the code (the runner adds Open MPI's loopback settings and
    /// TMPDIR).
    pub env: Vec<(&'static str, OsString)>,
    /// [`Network::LoopbackOnly`] for every run under mpirun.
    pub network: Network,
    /// The run's wall-clock limit (s).
    pub time_limit_s: f64,
    /// Steps the progress bar counts up to; None draws a spinner.
    pub progress_steps: Option<u64>,
    /// The executable the provenance names (absolute): the code's binary, or the interpreter
    /// that runs its driver.
    pub executable: PathBuf,
    /// A file of the code's installation whose Debian package is the code's own (its binary,
    /// YADE's python package).
    pub package_file: PathBuf,
    /// Threads per process the code is given.
    pub threads: usize,
    /// MPI ranks the command starts (1 without mpirun).
    pub mpi_ranks: usize,
}

/// One progress line of a code, in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub step: u64,
    pub residual: f64,
    pub deflection_m: f64,
    /// Relative change of the deflection over the last chunk (the LAMMPS family's stop).
    pub change: Option<f64>,
}

/// How the code's process ended by itself (the time limit is the runner's error).
pub struct Finished {
    pub status: ExitStatus,
    /// Wall time of the process, start to exit (s).
    pub wall_s: f64,
    /// The last progress line it printed.
    pub last: Option<Progress>,
    /// It ran in a loopback-only network namespace.
    pub loopback_namespace: bool,
}

/// The raw answer a code wrote, read back in bbr-dem's conventions, and how its loop ended.
pub struct Answer {
    pub displacement_m: Vec<[f64; 3]>,
    pub rotation_rad: Option<Vec<[f64; 3]>>,
    pub bond_forces: Vec<BondForce>,
    pub stop: Stop,
    pub steps: u64,
    pub residual: Option<f64>,
    /// What `residual` measures (an unbalanced force unless the code says otherwise).
    pub residual_kind: ResidualKind,
    /// (step, midspan deflection in m).
    pub history: Vec<(u64, f64)>,
    /// The code's convergence criterion in words.
    pub criterion: String,
    /// The code's own phases inside its process (s), as its timers give them; the runner adds
    /// the rest of the process's wall time as "`label` process". Empty: one phase, the process.
    pub phases_s: Vec<(String, f64)>,
    /// Relative change of the deflection over its last chunk (the LAMMPS family).
    pub last_relative_change: Option<f64>,
    /// What is only shown (result.json's `info`).
    pub info: serde_json::Map<String, serde_json::Value>,
}

/// What a code says of itself in what it wrote, whether its run succeeded or not.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Reported {
    /// The version it printed (empty when it printed none).
    pub version: String,
    /// Its own time per bond update (ns): its timers over its steps and bonds; None when it
    /// reported none.
    pub ns_per_bond_step: Option<f64>,
}

/// What the runner writes into every run directory ([`RECEIPT_FILE`]) once the code's process
/// has ended, whatever the outcome: the code as it was started and what it reported of itself,
/// for whoever reads a kept run directory (a bench that runs a code past its convergence).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Receipt {
    pub engine: String,
    pub provenance: Provenance,
    /// "exit status N", "signal N", or "time limit".
    pub ended: String,
    pub process_wall_s: f64,
    pub time_limit_s: f64,
    pub ns_per_bond_step: Option<f64>,
}

/// The file of the [`Receipt`] in a run directory.
pub const RECEIPT_FILE: &str = "run.json";

impl Receipt {
    /// The receipt a run left in `dir`, if it left one.
    pub fn read(dir: &Path) -> Option<Receipt> {
        let text = std::fs::read_to_string(dir.join(RECEIPT_FILE)).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// An outside code as the runner drives it.
pub trait OutsideCode {
    /// What `prepare` hands the later hooks.
    type Job;
    /// What `read` returns: an [`Answer`] for an engine ([`run`]), anything for [`execute`].
    type Output;

    /// The engine's registry row: its name names every error.
    fn capabilities(&self) -> &'static Capabilities;
    /// How the code names itself, in messages and in the provenance ("YADE").
    fn label(&self) -> &'static str;
    /// The command that installs it ("apt-get install yade").
    fn install_hint(&self) -> &'static str;
    /// The files its stdout and stderr go to, in the run directory.
    fn log_files(&self) -> (&'static str, &'static str) {
        ("stdout.log", "stderr.log")
    }
    /// The files it writes and `read` reads back: cleared before the start, and each refused
    /// when older than the start.
    fn outputs(&self) -> &'static [&'static str];
    /// Settings, refusals, executables, plan: everything before the run directory.
    fn prepare(&self, model: &Model, opts: &RunOptions) -> Result<Launch<Self::Job>>;
    /// Writes its inputs (data, deck, driver) into the run directory.
    fn write_inputs(&self, job: &Self::Job, model: &Model, dir: &Path) -> Result<()>;
    /// A progress line of its stdout, if `line` is one.
    fn progress(&self, _job: &Self::Job, _line: &str) -> Option<Progress> {
        None
    }
    /// Said after "raise --time-limit" when the limit stops it.
    fn time_limit_advice(&self, _job: &Self::Job) -> String {
        String::new()
    }
    /// What it says of itself in what it wrote (read after every run, failed ones too).
    fn reported(&self, _job: &Self::Job, _model: &Model, _dir: &Path) -> Reported {
        Reported::default()
    }
    /// Ok when its exit lets its output be read; otherwise the message.
    fn classify_exit(
        &self,
        job: &Self::Job,
        status: ExitStatus,
        dir: &Path,
    ) -> std::result::Result<(), String>;
    /// Reads what it wrote.
    fn read(
        &self,
        job: &Self::Job,
        model: &Model,
        dir: &Path,
        ended: &Finished,
    ) -> Result<Self::Output>;
}

/// What the runner knows of a run besides the code's output.
pub struct Facts {
    /// (phase, s): prepare, write input, the process, read output.
    pub phases_s: Vec<(String, f64)>,
    pub process_wall_s: f64,
    pub time_limit_s: f64,
    /// The code as it was started, with the version it reported.
    pub provenance: Provenance,
    pub ns_per_bond_step: Option<f64>,
    pub loopback_namespace: bool,
}

/// The phase the process's wall time is recorded under in [`Facts::phases_s`].
const PROCESS_PHASE: &str = "process";

/// Runs `code` on `model` as an engine: [`execute`], then the [`RunResult`].
pub fn run<C: OutsideCode<Output = Answer>>(
    code: &C,
    model: &Model,
    opts: &RunOptions,
) -> Result<RunResult> {
    let (mut result, kept) = execute_with(code, model, opts, |answer, facts| {
        result_of(code, answer, facts)
    })?;
    if let Some(o) = result.outside.as_mut() {
        o.run_dir = kept;
    }
    Ok(result)
}

/// Runs `code` on `model` and returns what its `read` gave: the directory is kept on failure
/// (the error names it) and on success when asked (`opts.keep`, or named by `opts.run_dir`).
pub fn execute<C: OutsideCode>(code: &C, model: &Model, opts: &RunOptions) -> Result<C::Output> {
    execute_with(code, model, opts, |output, _| Ok(output)).map(|(output, _)| output)
}

/// [`execute`], with `finish` turning the output into what is returned inside the run
/// directory (so that its errors keep the directory too); also returns the kept directory.
fn execute_with<C: OutsideCode, T>(
    code: &C,
    model: &Model,
    opts: &RunOptions,
    finish: impl FnOnce(C::Output, Facts) -> Result<T>,
) -> Result<(T, Option<PathBuf>)> {
    let engine = code.capabilities().name;
    let mut timer = Timer::start();
    let launch = code.prepare(model, opts)?;
    let package = package_version(&launch.package_file);
    timer.lap("prepare");
    let dir = RunDir::create(engine, opts, &format!("bbr-dem-{engine}-"))?;
    let outcome = run_in(
        code,
        &launch,
        package,
        model,
        dir.path(),
        opts.progress,
        timer,
    )
    .and_then(|(output, facts)| finish(output, facts));
    dir.finish(outcome, opts.keep)
}

/// Everything after the run directory exists.
fn run_in<C: OutsideCode>(
    code: &C,
    launch: &Launch<C::Job>,
    package_version: Option<String>,
    model: &Model,
    dir: &Path,
    show_progress: bool,
    mut timer: Timer,
) -> Result<(C::Output, Facts)> {
    let engine = code.capabilities().name;
    clear_outputs(dir, &[RECEIPT_FILE])?;
    clear_outputs(dir, code.outputs())?;
    code.write_inputs(&launch.job, model, dir)?;
    timer.lap("write input");
    let ended = run_process(code, launch, dir, show_progress)?;
    timer.lap(PROCESS_PHASE);
    // Its TMPDIR, unless the code left something there (kept with the run directory).
    let _ = std::fs::remove_dir(dir.join(RUN_TMPDIR));
    let reported = code.reported(&launch.job, model, dir);
    let provenance = Provenance {
        code: code.label().into(),
        version: reported.version,
        package_version,
        executable: launch.executable.display().to_string(),
        threads: launch.threads,
        mpi_ranks: launch.mpi_ranks,
    };
    let (wall_s, how) = match &ended {
        Ran::Exited(f) => (f.wall_s, describe_status(f.status)),
        Ran::TimeLimit { wall_s, .. } => (*wall_s, "time limit".to_string()),
    };
    let receipt = Receipt {
        engine: engine.into(),
        provenance: provenance.clone(),
        ended: how,
        process_wall_s: wall_s,
        time_limit_s: launch.time_limit_s,
        ns_per_bond_step: reported.ns_per_bond_step,
    };
    let path = dir.join(RECEIPT_FILE);
    let json = serde_json::to_string_pretty(&receipt).map_err(|e| Error::Other(e.to_string()))?;
    std::fs::write(&path, json).map_err(|e| Error::io(&path, e))?;
    let finished = match ended {
        Ran::Exited(f) => f,
        Ran::TimeLimit { message, .. } => return Err(engine_error(engine, message)),
    };
    code.classify_exit(&launch.job, finished.status, dir)
        .map_err(|m| engine_error(engine, m))?;
    for name in code.outputs() {
        if dir.join(name).exists() {
            check_written(dir, name).map_err(|m| engine_error(engine, m))?;
        }
    }
    let output = code.read(&launch.job, model, dir, &finished)?;
    timer.lap("read output");
    let facts = Facts {
        phases_s: timer.into_phases(),
        process_wall_s: wall_s,
        time_limit_s: launch.time_limit_s,
        provenance,
        ns_per_bond_step: reported.ns_per_bond_step,
        loopback_namespace: finished.loopback_namespace,
    };
    Ok((output, facts))
}

/// How the process ended: by itself, or stopped at the time limit (with the message).
enum Ran {
    Exited(Finished),
    TimeLimit { wall_s: f64, message: String },
}

/// Starts the code, draws its progress, waits with the time limit.
fn run_process<C: OutsideCode>(
    code: &C,
    launch: &Launch<C::Job>,
    dir: &Path,
    show_progress: bool,
) -> Result<Ran> {
    let engine = code.capabilities().name;
    let label = code.label();
    let mut cmd = command(&launch.argv);
    for (k, v) in &launch.env {
        cmd.env(k, v);
    }
    let (stdout_file, stderr_file) = code.log_files();
    let mut process = Process::start(
        engine,
        cmd,
        launch.network,
        dir,
        stdout_file,
        stderr_file,
        &format!("install {label} with `{}`", code.install_hint()),
    )?;
    let bar = progress_bar(label, launch.progress_steps, show_progress);
    let mut tail = Tail::new(dir.join(stdout_file));
    let mut last: Option<Progress> = None;
    let ended = process.wait(launch.time_limit_s, || {
        for p in tail
            .new_lines()
            .iter()
            .filter_map(|l| code.progress(&launch.job, l))
        {
            if launch.progress_steps.is_some() {
                bar.set_position(p.step);
            }
            bar.set_message(format!(
                "step {} | residual {:.2e} | deflection {:.6e} m{}",
                p.step,
                p.residual,
                p.deflection_m,
                p.change
                    .map(|c| format!(" | change {c:.2e}"))
                    .unwrap_or_default()
            ));
            last = Some(p);
        }
    })?;
    let wall_s = process.elapsed_s();
    Ok(match ended {
        Ended::Exited(status) => {
            bar.finish_and_clear();
            Ran::Exited(Finished {
                status,
                wall_s,
                last,
                loopback_namespace: process.network_isolated(),
            })
        }
        Ended::TimeLimit => {
            bar.abandon();
            let at = match last {
                Some(p) => format!(
                    "at step {} (residual {:.3e}{})",
                    p.step,
                    p.residual,
                    p.change
                        .map(|c| format!(", last relative change {c:.3e}"))
                        .unwrap_or_default()
                ),
                None => "before its first progress line".into(),
            };
            Ran::TimeLimit {
                wall_s,
                message: format!(
                    "time limit of {} s reached {at}; {label} was stopped (raise --time-limit{})",
                    launch.time_limit_s,
                    code.time_limit_advice(&launch.job)
                ),
            }
        }
    })
}

/// A bar to `steps`, a spinner without them, or nothing.
fn progress_bar(label: &str, steps: Option<u64>, show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = match steps {
        Some(n) => indicatif::ProgressBar::with_draw_target(
            Some(n),
            indicatif::ProgressDrawTarget::stderr(),
        ),
        None => {
            let b = indicatif::ProgressBar::new_spinner();
            b.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            b.enable_steady_tick(Duration::from_millis(200));
            b
        }
    };
    let template = if steps.is_some() {
        format!("{label} {{elapsed_precise}} [{{bar:30}}] {{msg}}")
    } else {
        format!("{label} {{elapsed_precise}} {{spinner}} {{msg}}")
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(format!("starting {label}"));
    bar
}

/// The engine's RunResult from the code's answer.
fn result_of<C: OutsideCode>(code: &C, a: Answer, facts: Facts) -> Result<RunResult> {
    let caps = code.capabilities();
    let label = code.label();
    let mut timings_s = Vec::new();
    for (phase, t) in facts.phases_s {
        if phase != PROCESS_PHASE {
            timings_s.push((phase, t));
        } else if a.phases_s.is_empty() {
            timings_s.push((label.to_string(), t));
        } else {
            let inside: f64 = a.phases_s.iter().map(|(_, s)| s).sum();
            timings_s.extend(a.phases_s.iter().cloned());
            timings_s.push((format!("{label} process"), (t - inside).max(0.0)));
        }
    }
    let result = RunResult {
        engine: caps.name.into(),
        kinematics: caps.kinematics,
        displacement_m: a.displacement_m,
        rotation_rad: a.rotation_rad,
        bond_forces: a.bond_forces,
        convergence: Convergence {
            converged: a.stop.converged(),
            steps: Some(a.steps),
            residual: a.residual,
            history: a.history,
            criterion: a.criterion,
            residual_kind: a.residual_kind,
            error_estimate: None,
        },
        timings_s,
        info: a.info,
        reduction: None,
        outside: Some(OutsideRun {
            stop: a.stop,
            run_dir: None,
            process_wall_s: facts.process_wall_s,
            time_limit_s: facts.time_limit_s,
            ns_per_bond_step: facts.ns_per_bond_step,
            last_relative_change: a.last_relative_change,
            loopback_namespace: facts.loopback_namespace,
        }),
        provenance: Some(facts.provenance),
    };
    match result.first_non_finite() {
        Some(what) => Err(engine_error(
            caps.name,
            format!("{label} produced non-finite values: the {what}"),
        )),
        None => Ok(result),
    }
}

/// The map of a `serde_json::json!({...})` object, for an [`Answer`]'s `info`, without the
/// entries that are null (a value the run does not have: result.json holds no null); empty for
/// any other value.
pub fn shown(value: serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
    match value {
        serde_json::Value::Object(mut m) => {
            m.retain(|_, v| !v.is_null());
            m
        }
        _ => serde_json::Map::new(),
    }
}

/// Why the criterion was not met, for a code stopped by `stop` after `max_steps`, appended to
/// its criterion; empty when it converged. `stalled` says what a stall means for the code.
pub fn stop_note(stop: Stop, max_steps: u64, stalled: &str) -> String {
    match stop {
        Stop::Converged => String::new(),
        Stop::MaxSteps => format!("; stopped NOT converged after max_steps = {max_steps}"),
        Stop::Stalled => format!("; stopped NOT converged: {stalled}"),
    }
}

// ---- exits of a driver script -------------------------------------------------------------------

/// The exit statuses a driver script (YADE's, ESyS's) uses for itself.
#[derive(Debug, Clone, Copy)]
pub struct DriverExits {
    /// Its code's python package cannot be imported.
    pub not_installed: i32,
    /// It raised a Python exception.
    pub exception: i32,
}

/// A driver's exit: 0 lets its output be read; `not_installed` says `not_installed_message`;
/// `exception` shows the end of the traceback; anything else is a crash. Each with the end of
/// `stderr_file` in `dir`.
pub fn driver_exit(
    label: &str,
    status: ExitStatus,
    dir: &Path,
    stderr_file: &str,
    exits: DriverExits,
    not_installed_message: impl FnOnce() -> String,
) -> std::result::Result<(), String> {
    let stderr = dir.join(stderr_file);
    match status.code() {
        Some(0) => Ok(()),
        Some(c) if c == exits.not_installed => Err(format!(
            "{}\n{}",
            not_installed_message(),
            tail(&stderr, 5, "\n", None)
        )),
        Some(c) if c == exits.exception => Err(format!(
            "the {label} driver raised a Python exception; end of {stderr_file}:\n{}",
            tail(&stderr, 15, "\n", None)
        )),
        _ => Err(format!(
            "{label} ended with {} (killed or crashed); end of {stderr_file}:\n{}",
            describe_status(status),
            tail(&stderr, 15, "\n", None)
        )),
    }
}

// ---- provenance -----------------------------------------------------------------------------------

/// The version of the Debian package that holds `file` (`dpkg-query -S`, then `-W`), when a
/// package holds it. Looked up once per file and remembered (`dpkg-query -S` reads every
/// package's file list: a few tenths of a second).
pub fn package_version(file: &Path) -> Option<String> {
    type Known = std::collections::HashMap<PathBuf, Option<String>>;
    static KNOWN: Mutex<Option<Known>> = Mutex::new(None);
    if let Some(v) = KNOWN
        .lock()
        .ok()
        .and_then(|k| k.as_ref().and_then(|m| m.get(file).cloned()))
    {
        return v;
    }
    let v = query_package_version(file);
    if let Ok(mut k) = KNOWN.lock() {
        k.get_or_insert_with(Known::new)
            .insert(file.to_path_buf(), v.clone());
    }
    v
}

fn query_package_version(file: &Path) -> Option<String> {
    let query = |args: &[&std::ffi::OsStr]| -> Option<String> {
        let out = Command::new("dpkg-query")
            .args(args)
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
            .filter(|s| !s.is_empty())
    };
    let mut candidates = vec![file.to_path_buf()];
    if let Ok(real) = file.canonicalize() {
        if real != file {
            candidates.push(real);
        }
    }
    // "lammps: /usr/bin/lmp", "libyade:amd64: /usr/lib/..."; several packages: "a, b: path".
    let package = candidates.iter().find_map(|p| {
        let owner = query(&["-S".as_ref(), p.as_os_str()])?;
        let line = owner.lines().next()?;
        let (names, _) = line.rsplit_once(": ")?;
        names.split(", ").next().map(str::to_string)
    })?;
    query(&[
        "-W".as_ref(),
        "-f".as_ref(),
        "${Version}".as_ref(),
        package.as_ref(),
    ])
}

#[cfg(test)]
mod tests;
