//! One engine process in its own process group: start, wait with a time limit, stop.

use super::signals::{
    install_handler, signal_group, stop_everything_and_exit, stop_runs, GROUPS, INTERRUPT, RUNNING,
};
use super::*;

/// Seconds between SIGTERM and SIGKILL when a process group is stopped.
pub(super) const GRACE: Duration = Duration::from_secs(2);
/// How often the wait loop looks at the process, the interrupt flag and the output.
pub(super) const POLL: Duration = Duration::from_millis(50);

/// The TMPDIR of every process started here, inside its run directory (removed after the run
/// when the code left it empty).
pub const RUN_TMPDIR: &str = "tmp";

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
        // A TMPDIR of its own inside the run directory: what the code leaves there (Open MPI's
        // session directories `ompi.*`, even after a kill) stays with the run, not in /tmp.
        let tmp = absolute(&dir.join(RUN_TMPDIR));
        std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        cmd.env("TMPDIR", &tmp);
        // An mpirun gets the loopback-only network whatever the engine asked for.
        let program = Path::new(cmd.get_program());
        let mpi = program
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| {
                ["mpirun", "mpiexec", "orterun"]
                    .iter()
                    .any(|m| n.starts_with(m))
            });
        let isolated = (network == Network::LoopbackOnly || mpi)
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
        let child = &mut self.child;
        stop_runs(&[self.pgid], GRACE, || {
            let _ = child.try_wait();
        });
        let _ = self.child.wait();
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
