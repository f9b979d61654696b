//! Running outside codes (YADE, LIGGGHTS, LAMMPS, ESyS-Particle and the ones after them): one
//! runner for every code ([`run`], runner.rs), which a code drives through the small hooks of
//! [`OutsideCode`], and the plumbing it uses:
//!
//! - [`RunDir`]: a temp directory (deleted on success unless `--keep`) or the one the caller
//!   named; kept on every failure, and the error names it ([`RunDir::finish`]).
//! - [`clear_outputs`] removes what an earlier run left under the names this run will read, and
//!   [`check_written`] refuses a file older than this run's start stamp (the mtime of
//!   `command.txt`, written just before the start, on the same clock as the outputs' mtimes).
//! - [`locate`] and [`on_path`] find an executable and make it absolute ([`absolute`]): the
//!   process starts in its run directory, where a relative path would not resolve.
//! - [`Process`]: the engine starts in its own process group with stdin closed, stdout and
//!   stderr going to files in the run directory (no pipe, so nothing can block on one) and
//!   TMPDIR inside the run directory ([`RUN_TMPDIR`]). When the engine's first process ends,
//!   whatever it left behind in its group is killed; on the time limit, an error, a drop or an
//!   interrupt the whole group gets SIGTERM, then SIGKILL after a grace period.
//! - Every process is started with Open MPI's byte transports on shared memory and its
//!   out-of-band channel on `lo` ([`MPI_LOOPBACK_ENV`]), and every `mpirun` in a network
//!   namespace of its own that holds only loopback ([`Network::LoopbackOnly`], netns.rs): Open
//!   MPI 4.1.4's out-of-band listener binds to 0.0.0.0 and [::] whatever it is told.
//! - SIGINT / SIGTERM while an external process runs: the wait loop sees the flag the handler
//!   sets, stops every running engine's process group, prints each run directory (kept) and
//!   exits with 128 + the signal number. Outside an external run the signals keep their default
//!   action (signals.rs).
//!
//! docs/ENGINES.md ("Running outside codes") has the measurements behind each of these.

use super::RunOptions;
use crate::error::{Error, Result};
use crate::result::RunResult;
use std::ffi::OsString;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime};

/// The file written just before the engine starts: its command line, and by its mtime the
/// start stamp that every output read back must not predate.
pub const COMMAND_FILE: &str = "command.txt";

pub mod floor;
pub mod lammps_family;
mod netns;
mod process;
mod runner;
mod signals;
pub use netns::*;
pub use process::*;
pub use runner::*;
pub use signals::{at_interrupt, forget_at_interrupt, group_alive, group_members, AtInterrupt};

// ---- the run directory ------------------------------------------------------------------------

enum Where {
    Temp(tempfile::TempDir),
    Named(PathBuf),
}

/// The run directory of one external run.
pub struct RunDir {
    engine: &'static str,
    at: Where,
}

impl RunDir {
    /// `opts.run_dir` (created) or a new temp dir named `prefix...`.
    pub fn create(engine: &'static str, opts: &RunOptions, prefix: &str) -> Result<RunDir> {
        let at = match &opts.run_dir {
            Some(d) => {
                std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
                Where::Named(d.clone())
            }
            None => Where::Temp(
                tempfile::Builder::new()
                    .prefix(prefix)
                    .tempdir()
                    .map_err(|e| Error::io(std::env::temp_dir(), e))?,
            ),
        };
        Ok(RunDir { engine, at })
    }

    pub fn path(&self) -> &Path {
        match &self.at {
            Where::Temp(t) => t.path(),
            Where::Named(p) => p,
        }
    }

    /// Keeps the directory (a temp dir is no longer deleted) and returns its path.
    pub fn keep(self) -> PathBuf {
        match self.at {
            Where::Temp(t) => t.keep(),
            Where::Named(p) => p,
        }
    }

    /// The end of a run done in this directory: on success the directory is kept when asked
    /// (`--keep`) or named by the caller, and its path comes back; on failure it is always kept
    /// and the error names it.
    pub fn finish<T>(self, outcome: Result<T>, keep: bool) -> Result<(T, Option<PathBuf>)> {
        let engine = self.engine;
        match outcome {
            Ok(value) => {
                let kept = (keep || matches!(self.at, Where::Named(_))).then(|| self.keep());
                Ok((value, kept))
            }
            Err(e) => Err(with_run_dir(engine, e, &self.keep())),
        }
    }
}

/// Attaches the kept run directory to an error raised inside it (an engine error that names
/// one already keeps it).
pub fn with_run_dir(engine: &str, e: Error, dir: &Path) -> Error {
    match e {
        Error::Engine {
            engine,
            message,
            run_dir: None,
        } => Error::Engine {
            engine,
            message,
            run_dir: Some(dir.to_path_buf()),
        },
        Error::Engine { .. } => e,
        other => Error::Engine {
            engine: engine.into(),
            message: other.to_string(),
            run_dir: Some(dir.to_path_buf()),
        },
    }
}

/// An engine error without a run directory (attached later by [`RunDir::finish`]).
pub fn engine_error(engine: &str, message: impl Into<String>) -> Error {
    Error::Engine {
        engine: engine.into(),
        message: message.into(),
        run_dir: None,
    }
}

/// Removes the files an earlier run may have left in `dir` under the names this run reads back,
/// so that a run that writes nothing is never read as one that did.
pub fn clear_outputs(dir: &Path, names: &[&str]) -> Result<()> {
    for name in names {
        let p = dir.join(name);
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::io(&p, e)),
        }
    }
    Ok(())
}

/// Modification time of a file.
fn mtime(path: &Path) -> std::io::Result<SystemTime> {
    std::fs::metadata(path)?.modified()
}

/// Ok when `name` in `dir` was written by this run: modified no earlier than [`COMMAND_FILE`],
/// which [`Process::start`] writes just before the engine starts. Both stamps come from the
/// file system's clock, so its coarse granularity cannot make a fresh file look old.
pub fn check_written(dir: &Path, name: &str) -> std::result::Result<(), String> {
    let stamp = mtime(&dir.join(COMMAND_FILE))
        .map_err(|e| format!("no start stamp {COMMAND_FILE} in the run directory ({e})"))?;
    let written = mtime(&dir.join(name)).map_err(|e| format!("{name}: {e}"))?;
    if written < stamp {
        let age = stamp
            .duration_since(written)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        return Err(format!(
            "{name} was not written by this run: it is {age:.3} s older than the run's start \
             ({COMMAND_FILE}); an earlier run left it and this one did not replace it"
        ));
    }
    Ok(())
}

/// The last `n` non-empty lines of a text file joined by `sep` (empty when unreadable), for
/// error messages. Lines starting with `skip` (if given) are left out.
pub fn tail(path: &Path, n: usize, sep: &str, skip: Option<&str>) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !skip.is_some_and(|s| l.starts_with(s)))
        .collect();
    lines[lines.len().saturating_sub(n)..].join(sep)
}

/// New complete lines of a growing file (the engine's stdout), read between polls.
pub struct Tail {
    path: PathBuf,
    offset: u64,
    partial: String,
}

impl Tail {
    pub fn new(path: impl Into<PathBuf>) -> Tail {
        Tail {
            path: path.into(),
            offset: 0,
            partial: String::new(),
        }
    }

    pub fn new_lines(&mut self) -> Vec<String> {
        let Ok(mut f) = std::fs::File::open(&self.path) else {
            return Vec::new();
        };
        if f.seek(SeekFrom::Start(self.offset)).is_err() {
            return Vec::new();
        }
        let mut buf = Vec::new();
        let Ok(n) = f.read_to_end(&mut buf) else {
            return Vec::new();
        };
        self.offset += n as u64;
        self.partial += &String::from_utf8_lossy(&buf);
        let mut lines: Vec<String> = self.partial.split('\n').map(str::to_string).collect();
        self.partial = lines.pop().unwrap_or_default();
        lines
    }
}

// ---- finding executables ----------------------------------------------------------------------

pub fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path)
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

/// `path` made absolute against the working directory (symbolic links kept: an `mpirun` is
/// known by its name). An engine starts in its run directory, where a relative path would not
/// resolve, so every executable and file handed to one goes through here where it is checked.
pub fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// The first executable `name` on PATH, as an absolute path (a relative PATH entry is read
/// against the working directory).
pub fn on_path(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(name))
            .find(|p| is_executable(p))
            .map(|p| absolute(&p))
    })
}

/// The executable, as an absolute path: an explicit path, else the environment variable `env`,
/// else `name` on PATH; the error says how to install it (`install`) or where to point `env`.
pub fn locate(
    explicit: Option<&Path>,
    env: &str,
    name: &str,
    install: &str,
) -> std::result::Result<PathBuf, String> {
    let given = explicit
        .map(|p| (p.to_path_buf(), "the engine's path".to_string()))
        .or_else(|| std::env::var_os(env).map(|v| (PathBuf::from(v), env.to_string())));
    match given {
        Some((path, _)) if is_executable(&path) => Ok(absolute(&path)),
        Some((path, from)) => Err(format!(
            "{name} not found: {} (from {from}) is not an executable file; install it with \
             `{install}` or point {env} at the executable",
            path.display()
        )),
        None => on_path(name).ok_or_else(|| {
            format!(
                "{name} is not installed (no `{name}` on PATH): install it with `{install}` \
                 (Debian/Ubuntu) or point {env} at the executable"
            )
        }),
    }
}

pub fn running_as_root() -> bool {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() == 0 }
}

/// The start of an MPI command line: `mpirun [--allow-run-as-root] --oversubscribe -np N`
/// (more ranks than cores is allowed: slow, but what `--mpi` asked for). The loopback binding
/// is added by [`Process::start`] for every process, so it is not repeated here.
pub fn mpirun_argv(mpirun: &Path, ranks: usize) -> Vec<OsString> {
    let mut argv: Vec<OsString> = vec![mpirun.into()];
    if running_as_root() {
        argv.push("--allow-run-as-root".into());
    }
    argv.push("--oversubscribe".into());
    argv.push("-np".into());
    argv.push(ranks.to_string().into());
    argv
}

/// A command from an argv (program first); run as root, Open MPI is allowed to start.
pub fn command(argv: &[OsString]) -> Command {
    let mut cmd = Command::new(&argv[0]);
    cmd.args(&argv[1..]);
    if running_as_root() {
        cmd.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    }
    cmd
}
