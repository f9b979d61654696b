//! Running outside codes (YADE, LIGGGHTS and the engines after them): one copy of the run
//! directory, the process, its time limit and the errors, for every external engine.
//!
//! - [`RunDir`]: a temp directory (deleted on success unless `--keep`) or the one the caller
//!   named; kept on every failure, and the error names it ([`RunDir::finish`]).
//! - [`clear_outputs`] removes what an earlier run left under the names this run will read, and
//!   [`check_written`] refuses a file older than this run's start stamp (the mtime of
//!   `command.txt`, written just before the start, on the same clock as the outputs' mtimes).
//! - [`Process`]: the engine starts in its own process group with stdin closed and stdout and
//!   stderr going to files in the run directory (no pipe, so nothing can block on one). When the
//!   engine's first process ends, whatever it left behind in its group is killed; on the time
//!   limit, an error, a drop or an interrupt the whole group gets SIGTERM, then SIGKILL after a
//!   grace period.
//! - Every process is started with Open MPI's transports bound to loopback and shared memory
//!   ([`MPI_LOOPBACK_ENV`]), so an `mpirun` started here opens nothing beyond loopback.
//! - SIGINT / SIGTERM while an external process runs: the wait loop sees the flag the handler
//!   sets, stops every running engine's process group, prints each run directory (kept) and
//!   exits with 128 + the signal number. Outside an external run the signals keep their default
//!   action.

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

/// Open MPI settings given to every process started here: byte transports self (same rank)
/// and vader (shared memory) only, so the ranks open no TCP listener (without this each rank
/// listens on 0.0.0.0 and [::], ports 1024 upward), and the out-of-band channel on `lo`.
/// Open MPI 4.1.4's out-of-band listener binds to 0.0.0.0 and [::] whatever its interface
/// settings say, which is why an MPI run also gets its own network namespace
/// ([`Network::LoopbackOnly`]).
pub const MPI_LOOPBACK_ENV: &[(&str, &str)] = &[
    ("OMPI_MCA_btl", "self,vader"),
    ("OMPI_MCA_btl_tcp_if_include", "lo"),
    ("OMPI_MCA_oob_tcp_if_include", "lo"),
];

/// The network an engine's processes see.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Network {
    /// The machine's network (an engine that opens no socket: YADE's library, one LIGGGHTS).
    Host,
    /// A new network namespace whose only interface is loopback (up): whatever the engine
    /// binds, even 0.0.0.0 and [::], is reachable from this machine only. For every `mpirun`.
    /// Needs user namespaces (or root); where the kernel refuses them the run falls back to
    /// the host network with [`MPI_LOOPBACK_ENV`] only, and says so on stderr and in
    /// `info.network`.
    LoopbackOnly,
}

/// Seconds between SIGTERM and SIGKILL when a process group is stopped.
const GRACE: Duration = Duration::from_secs(2);
/// How often the wait loop looks at the process, the interrupt flag and the output.
const POLL: Duration = Duration::from_millis(50);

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
    /// (`--keep`) or named by the caller, and `info.run_dir` says where; on failure it is always
    /// kept and the error names it.
    pub fn finish(self, outcome: Result<RunResult>, keep: bool) -> Result<RunResult> {
        let engine = self.engine;
        match outcome {
            Ok(mut result) => {
                if keep || matches!(self.at, Where::Named(_)) {
                    let kept = self.keep();
                    result
                        .info
                        .insert("run_dir".into(), kept.display().to_string().into());
                }
                Ok(result)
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

/// The first executable `name` on PATH.
pub fn on_path(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(name))
            .find(|p| is_executable(p))
    })
}

/// The executable: an explicit path, else the environment variable `env`, else `name` on PATH;
/// the error says how to install it (`install`) or where to point `env`.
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
        Some((path, _)) if is_executable(&path) => Ok(path),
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

// ---- interrupts -------------------------------------------------------------------------------

/// The signal that interrupted the run (0: none).
static INTERRUPT: AtomicI32 = AtomicI32::new(0);
/// External processes running now; outside them SIGINT and SIGTERM keep their default action.
static RUNNING: AtomicUsize = AtomicUsize::new(0);
/// Set by the one thread that stops everything and exits after an interrupt.
static STOPPING: AtomicBool = AtomicBool::new(false);

/// The process groups running now: (leader pid = group id, engine, run directory).
static GROUPS: Mutex<Vec<(libc::pid_t, &'static str, PathBuf)>> = Mutex::new(Vec::new());

extern "C" fn on_signal(sig: libc::c_int) {
    if RUNNING.load(Ordering::SeqCst) == 0 {
        // No external run to stop: the default action, as if no handler were installed.
        // SAFETY: signal and raise are async-signal-safe.
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
        return;
    }
    INTERRUPT.store(sig, Ordering::SeqCst);
}

/// Installs the handler for SIGINT and SIGTERM, except where the signal is ignored (a job
/// started with it ignored stays so).
fn install_handler() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the sigaction structs are zeroed plain data, filled before use; the handler
        // only touches atomics and calls async-signal-safe functions.
        unsafe {
            let mut old: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(sig, std::ptr::null(), &mut old) != 0
                || old.sa_sigaction == libc::SIG_IGN
            {
                continue;
            }
            let mut new: libc::sigaction = std::mem::zeroed();
            new.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            new.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut new.sa_mask);
            libc::sigaction(sig, &new, std::ptr::null_mut());
        }
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// After an interrupt: stops every running engine's process group, names each kept run
/// directory and exits with 128 + the signal. Inside a cross-check the suite would otherwise go
/// on to its next case, so the interrupt ends the whole bbr-dem process here.
fn stop_everything_and_exit(sig: i32) -> ! {
    if STOPPING.swap(true, Ordering::SeqCst) {
        // Another thread is doing it and will exit the process.
        loop {
            std::thread::sleep(Duration::from_secs(1));
        }
    }
    let groups = match GROUPS.lock() {
        Ok(g) => g.clone(),
        Err(p) => p.into_inner().clone(),
    };
    for (pgid, _, _) in &groups {
        signal_group(*pgid, libc::SIGTERM);
    }
    let until = Instant::now() + GRACE;
    while Instant::now() < until && groups.iter().any(|(g, _, _)| group_alive(*g)) {
        for (pgid, _, _) in &groups {
            reap(*pgid);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    for (pgid, engine, dir) in &groups {
        signal_group(*pgid, libc::SIGKILL);
        reap(*pgid);
        eprintln!(
            "bbr-dem: interrupted by {}: stopped {engine} (process group {pgid}); run \
             directory kept: {}",
            signal_name(sig),
            dir.display()
        );
    }
    std::process::exit(128 + sig);
}

// ---- the process ------------------------------------------------------------------------------

/// Sends `sig` to every process of the group.
fn signal_group(pgid: libc::pid_t, sig: i32) {
    // SAFETY: kill has no memory-safety preconditions; pgid is a group we created.
    unsafe {
        libc::kill(-pgid, sig);
    }
}

/// Reaps the group leader if it has ended (it is our child).
fn reap(pid: libc::pid_t) {
    let mut status = 0;
    // SAFETY: waitpid writes only the status int we own.
    unsafe {
        libc::waitpid(pid, &mut status, libc::WNOHANG);
    }
}

/// Whether any process of group `pgid` is still alive (zombies, which only wait to be reaped,
/// do not count: in a container nobody may ever reap an orphan).
pub fn group_alive(pgid: libc::pid_t) -> bool {
    !group_members(pgid).is_empty()
}

/// The live (not zombie) processes of group `pgid`, from /proc/<pid>/stat.
pub fn group_members(pgid: libc::pid_t) -> Vec<libc::pid_t> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid pgrp ...: comm may hold spaces, so read after the last ')'.
        let Some(rest) = stat.rfind(')').map(|k| &stat[k + 1..]) else {
            continue;
        };
        let w: Vec<&str> = rest.split_whitespace().collect();
        if w.len() > 2 && w[0] != "Z" && w[0] != "X" && w[2].parse() == Ok(pgid) {
            out.push(pid);
        }
    }
    out
}

/// Enters a new network namespace whose only interface, loopback, is up. Runs in the child
/// between fork and exec, so it only makes system calls (no allocation): `maps` holds the
/// prepared uid_map and gid_map lines, mapping this user onto itself in a new user namespace
/// (which an unprivileged user may create); root without user namespaces gets a network
/// namespace alone.
fn enter_loopback_namespace(maps: &(Vec<u8>, Vec<u8>)) -> std::io::Result<()> {
    /// `struct ifreq`: the interface name and, for SIOC[GS]IFFLAGS, the flags (40 bytes).
    #[repr(C)]
    struct IfReq {
        name: [u8; 16],
        flags: libc::c_short,
        _rest: [u8; 22],
    }
    const SIOCGIFFLAGS: libc::c_ulong = 0x8913;
    const SIOCSIFFLAGS: libc::c_ulong = 0x8914;
    fn check(r: libc::c_int) -> std::io::Result<()> {
        if r < 0 {
            Err(std::io::Error::last_os_error())
        } else {
            Ok(())
        }
    }
    /// Writes `bytes` to the NUL-terminated `path`.
    fn write_file(path: &[u8], bytes: &[u8]) -> std::io::Result<()> {
        // SAFETY: path is NUL-terminated; bytes is a live slice; the fd is closed on every path.
        unsafe {
            let fd = libc::open(path.as_ptr().cast(), libc::O_WRONLY | libc::O_CLOEXEC);
            check(fd)?;
            let n = libc::write(fd, bytes.as_ptr().cast(), bytes.len());
            libc::close(fd);
            if n != bytes.len() as isize {
                return Err(std::io::Error::last_os_error());
            }
        }
        Ok(())
    }
    // SAFETY: unshare, socket, ioctl and close are system calls on values owned here.
    unsafe {
        if libc::unshare(libc::CLONE_NEWUSER | libc::CLONE_NEWNET) == 0 {
            write_file(b"/proc/self/setgroups\0", b"deny")?;
            write_file(b"/proc/self/uid_map\0", &maps.0)?;
            write_file(b"/proc/self/gid_map\0", &maps.1)?;
        } else {
            check(libc::unshare(libc::CLONE_NEWNET))?;
        }
        let fd = libc::socket(libc::AF_INET, libc::SOCK_DGRAM | libc::SOCK_CLOEXEC, 0);
        check(fd)?;
        let mut req = IfReq {
            name: [0; 16],
            flags: 0,
            _rest: [0; 22],
        };
        req.name[..2].copy_from_slice(b"lo");
        let up = check(libc::ioctl(fd, SIOCGIFFLAGS, &mut req)).and_then(|()| {
            req.flags |= libc::IFF_UP as libc::c_short;
            check(libc::ioctl(fd, SIOCSIFFLAGS, &req))
        });
        libc::close(fd);
        up
    }
}

/// The uid_map and gid_map lines that map this user onto itself.
fn id_maps() -> (Vec<u8>, Vec<u8>) {
    // SAFETY: getuid and getgid cannot fail.
    let (uid, gid) = unsafe { (libc::getuid(), libc::getgid()) };
    (
        format!("{uid} {uid} 1").into_bytes(),
        format!("{gid} {gid} 1").into_bytes(),
    )
}

/// Whether this system lets a child enter a loopback-only network namespace: tried once, with
/// `/bin/sh -c 'exit 0'`, and remembered.
pub fn loopback_namespace() -> std::result::Result<(), String> {
    static PROBE: std::sync::OnceLock<std::result::Result<(), String>> = std::sync::OnceLock::new();
    PROBE
        .get_or_init(|| {
            use std::os::unix::process::CommandExt;
            let maps = id_maps();
            let mut probe = Command::new("/bin/sh");
            probe
                .args(["-c", "exit 0"])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null());
            // SAFETY: the closure only makes system calls on memory prepared before the fork.
            unsafe {
                probe.pre_exec(move || enter_loopback_namespace(&maps));
            }
            match probe.status() {
                Ok(s) if s.success() => Ok(()),
                Ok(s) => Err(format!("the probe ended with {s}")),
                Err(e) => Err(e.to_string()),
            }
        })
        .clone()
}

/// How the engine's process ended.
pub enum Ended {
    Exited(ExitStatus),
    /// The time limit was reached; the process group has been stopped.
    TimeLimit,
}

/// An engine process running in its own process group, its output going to files.
pub struct Process {
    engine: &'static str,
    child: Child,
    pgid: libc::pid_t,
    start: Instant,
    done: bool,
    isolated: bool,
}

impl Process {
    /// Starts `cmd` in `dir` with stdout into `stdout_file` and stderr into `stderr_file` (both
    /// in `dir`), after writing [`COMMAND_FILE`] (the start stamp). `install` is the hint given
    /// when the program cannot be started.
    pub fn start(
        engine: &'static str,
        mut cmd: Command,
        network: Network,
        dir: &Path,
        stdout_file: &str,
        stderr_file: &str,
        install: &str,
    ) -> Result<Process> {
        use std::os::unix::process::CommandExt;
        let create = |name: &str| {
            let p = dir.join(name);
            std::fs::File::create(&p).map_err(|e| Error::io(&p, e))
        };
        let stdout = create(stdout_file)?;
        let stderr = create(stderr_file)?;
        let command_path = dir.join(COMMAND_FILE);
        std::fs::write(
            &command_path,
            format!(
                "{:?} {:?}\n",
                cmd.get_program(),
                cmd.get_args().collect::<Vec<_>>()
            ),
        )
        .map_err(|e| Error::io(&command_path, e))?;
        for (k, v) in MPI_LOOPBACK_ENV {
            cmd.env(k, v);
        }
        let isolated = network == Network::LoopbackOnly
            && match loopback_namespace() {
                Ok(()) => true,
                Err(why) => {
                    eprintln!(
                        "bbr-dem: warning: {engine}: no private network namespace here ({why}); \
                         the run uses the host network with Open MPI's transports on loopback \
                         and shared memory, but its out-of-band listener binds to all interfaces"
                    );
                    false
                }
            };
        let maps = id_maps();
        cmd.current_dir(dir).stdin(Stdio::null()).process_group(0);
        // The first process also dies with bbr-dem (kill -9 of bbr-dem leaves no engine
        // running); its group is stopped explicitly in every other case.
        // SAFETY: the closure only makes system calls on memory prepared before the fork.
        unsafe {
            cmd.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                if isolated {
                    enter_loopback_namespace(&maps)?;
                }
                Ok(())
            });
        }
        cmd.stdout(stdout).stderr(stderr);
        install_handler();
        // Registered before the spawn, so an interrupt from here on is the handler's to see.
        RUNNING.fetch_add(1, Ordering::SeqCst);
        let child = match cmd.spawn() {
            Ok(c) => c,
            Err(e) => {
                RUNNING.fetch_sub(1, Ordering::SeqCst);
                return Err(engine_error(
                    engine,
                    format!("cannot start {:?}: {e} ({install})", cmd.get_program()),
                ));
            }
        };
        Ok(Process::running(engine, child, dir, isolated))
    }

    fn running(engine: &'static str, child: Child, dir: &Path, isolated: bool) -> Process {
        let pgid = child.id() as libc::pid_t;
        if let Ok(mut g) = GROUPS.lock() {
            g.push((pgid, engine, dir.to_path_buf()));
        }
        Process {
            engine,
            child,
            pgid,
            start: Instant::now(),
            done: false,
            isolated,
        }
    }

    /// Whether the engine runs in its own loopback-only network namespace.
    pub fn network_isolated(&self) -> bool {
        self.isolated
    }

    /// The process group id (the first process's pid).
    pub fn pgid(&self) -> libc::pid_t {
        self.pgid
    }

    pub fn elapsed_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Waits for the first process to end, calling `poll` between looks (progress), until
    /// `time_limit_s`. Whatever the process left running in its group is killed when it ends;
    /// on the time limit the group is stopped. Never blocks on the engine's output.
    pub fn wait(&mut self, time_limit_s: f64, mut poll: impl FnMut()) -> Result<Ended> {
        let limit = Duration::from_secs_f64(time_limit_s.max(0.0));
        loop {
            let sig = INTERRUPT.load(Ordering::SeqCst);
            if sig != 0 {
                stop_everything_and_exit(sig);
            }
            match self.exited() {
                Ok(true) => {
                    // Leftovers (a child the wrapper did not wait for) die with their leader;
                    // the leader is reaped only after that, so its pid still names the group.
                    signal_group(self.pgid, libc::SIGKILL);
                    let status = self.child.wait().map_err(|e| {
                        engine_error(self.engine, format!("lost the engine process: {e}"))
                    })?;
                    self.finish();
                    poll();
                    return Ok(Ended::Exited(status));
                }
                Ok(false) => {}
                Err(e) => {
                    self.stop();
                    return Err(engine_error(
                        self.engine,
                        format!("lost the engine process: {e}"),
                    ));
                }
            }
            poll();
            if self.start.elapsed() > limit {
                self.stop();
                return Ok(Ended::TimeLimit);
            }
            std::thread::sleep(POLL);
        }
    }

    /// Whether the first process has ended, without reaping it (waitid with WNOWAIT).
    fn exited(&self) -> std::io::Result<bool> {
        // SAFETY: siginfo_t is plain data that waitid fills.
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        // SAFETY: waitid writes only into `info`.
        let r = unsafe {
            libc::waitid(
                libc::P_PID,
                self.pgid as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOHANG | libc::WNOWAIT,
            )
        };
        if r != 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: si_pid is valid after a successful waitid; 0 means no state change yet.
        Ok(unsafe { info.si_pid() } != 0)
    }

    /// Stops the whole group: SIGTERM (mpirun forwards it to its ranks), SIGKILL after the
    /// grace period to whatever is left; reaps the first process.
    pub fn stop(&mut self) {
        if self.done {
            return;
        }
        signal_group(self.pgid, libc::SIGTERM);
        let until = Instant::now() + GRACE;
        while Instant::now() < until {
            let _ = self.child.try_wait();
            if !group_alive(self.pgid) {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        signal_group(self.pgid, libc::SIGKILL);
        let _ = self.child.wait();
        // SIGKILL cannot be ignored; a process in uninterruptible sleep dies when it wakes.
        let until = Instant::now() + Duration::from_secs(1);
        while group_alive(self.pgid) && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(20));
        }
        self.finish();
    }

    fn finish(&mut self) {
        if self.done {
            return;
        }
        self.done = true;
        if let Ok(mut g) = GROUPS.lock() {
            g.retain(|(p, _, _)| *p != self.pgid);
        }
        RUNNING.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        self.stop();
    }
}

/// How an exit status reads in a message: "exit status N" or "signal N".
pub fn describe_status(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => status.to_string(),
    }
}
