//! One case as a child process, so that its wall time and peak memory are its own.

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What the child process did.
#[derive(Debug, Clone)]
pub struct ChildRun {
    /// Exit status, None when a signal ended it.
    pub exit_code: Option<i32>,
    /// Wall time from spawn to exit (s).
    pub wall_s: f64,
    /// Peak resident set of the child or of the largest descendant it waited for (MiB), from
    /// wait4's rusage (ru_maxrss, KiB on Linux).
    pub peak_rss_mib: f64,
    /// The study killed it after `kill_after_s`.
    pub killed: bool,
}

/// Runs `cmd` (stdout and stderr to `log`) in its own process group; kills the group after
/// `kill_after_s`.
pub fn run(mut cmd: Command, log: &Path, kill_after_s: f64) -> std::io::Result<ChildRun> {
    let file = std::fs::File::create(log)?;
    cmd.stdin(Stdio::null())
        .stdout(file.try_clone()?)
        .stderr(file)
        .process_group(0);
    let start = Instant::now();
    let child = cmd.spawn()?;
    let pid = child.id() as libc::pid_t;
    let mut killed = false;
    loop {
        let mut status: libc::c_int = 0;
        // SAFETY: rusage is plain data; wait4 fills it for our own child `pid`.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        let flags = if killed { 0 } else { libc::WNOHANG };
        let r = unsafe { libc::wait4(pid, &mut status, flags, &mut usage) };
        if r == pid {
            let exit_code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
            return Ok(ChildRun {
                exit_code,
                wall_s: start.elapsed().as_secs_f64(),
                peak_rss_mib: usage.ru_maxrss as f64 / 1024.0,
                killed,
            });
        }
        if r < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
        if !killed && start.elapsed().as_secs_f64() > kill_after_s {
            // SAFETY: signals our child's own process group.
            unsafe {
                libc::kill(-pid, libc::SIGKILL);
            }
            killed = true;
            continue;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
