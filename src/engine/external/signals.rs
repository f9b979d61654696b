//! Process groups and interrupts: who is running, SIGINT / SIGTERM while they run, and the
//! group's members read from /proc.

use super::*;

// ---- interrupts -------------------------------------------------------------------------------

/// The signal that interrupted the run (0: none).
pub(super) static INTERRUPT: AtomicI32 = AtomicI32::new(0);
/// External processes running now; outside them SIGINT and SIGTERM keep their default action.
pub(super) static RUNNING: AtomicUsize = AtomicUsize::new(0);
/// Set by the one thread that stops everything and exits after an interrupt.
pub(super) static STOPPING: AtomicBool = AtomicBool::new(false);

/// The process groups running now: (leader pid = group id, engine, run directory).
pub(super) static GROUPS: Mutex<Vec<(libc::pid_t, &'static str, PathBuf)>> = Mutex::new(Vec::new());

pub(super) extern "C" fn on_signal(sig: libc::c_int) {
    if RUNNING.load(Ordering::SeqCst) == 0 && REGISTERED.load(Ordering::SeqCst) == 0 {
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
pub(super) fn install_handler() {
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

pub(super) fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// After an interrupt: stops every running engine's process group, names each kept run
/// directory and exits with 128 + the signal. Inside a cross-check the suite would otherwise go
/// on to its next case, so the interrupt ends the whole bbr-dem process here.
pub(super) fn stop_everything_and_exit(sig: i32) -> ! {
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
    let leaders: Vec<libc::pid_t> = groups.iter().map(|(g, _, _)| *g).collect();
    stop_runs(&leaders, GRACE, || {
        for &l in &leaders {
            reap(l);
        }
    });
    for (pgid, engine, dir) in &groups {
        eprintln!(
            "bbr-dem: interrupted by {}: stopped {engine} (process group {pgid}); run \
             directory kept: {}",
            signal_name(sig),
            dir.display()
        );
    }
    settle_registered(sig);
    std::process::exit(128 + sig);
}

// ---- the process ------------------------------------------------------------------------------

/// Sends `sig` to every process of the group.
pub(super) fn signal_group(pgid: libc::pid_t, sig: i32) {
    // SAFETY: kill has no memory-safety preconditions; pgid is a group we created.
    unsafe {
        libc::kill(-pgid, sig);
    }
}

/// Reaps the group leader if it has ended (it is our child).
pub(super) fn reap(pid: libc::pid_t) {
    let mut status = 0;
    // SAFETY: waitpid writes only the status int we own.
    unsafe {
        libc::waitpid(pid, &mut status, libc::WNOHANG);
    }
}

/// A live (not zombie) process: pid, parent, process group.
#[derive(Debug, Clone, Copy)]
struct Proc {
    pid: libc::pid_t,
    ppid: libc::pid_t,
    pgrp: libc::pid_t,
}

/// Every live process, from /proc/<pid>/stat. Zombies, which only wait to be reaped, are left
/// out: in a container nobody may ever reap an orphan.
fn live_processes() -> Vec<Proc> {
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
        if w.len() > 2 && w[0] != "Z" && w[0] != "X" {
            if let (Ok(ppid), Ok(pgrp)) = (w[1].parse(), w[2].parse()) {
                out.push(Proc { pid, ppid, pgrp });
            }
        }
    }
    out
}

/// The live processes of group `pgid`.
pub fn group_members(pgid: libc::pid_t) -> Vec<libc::pid_t> {
    live_processes()
        .into_iter()
        .filter(|p| p.pgrp == pgid)
        .map(|p| p.pid)
        .collect()
}

/// Whether any process of group `pgid` is still alive.
pub fn group_alive(pgid: libc::pid_t) -> bool {
    !group_members(pgid).is_empty()
}

/// Adds to `known` the live processes of the runs led by `leaders`: their groups' members and
/// the leaders' descendants (mpirun puts each rank in a group of its own); returns whether any
/// process in `known` is still alive.
fn collect_runs(
    leaders: &[libc::pid_t],
    known: &mut std::collections::BTreeSet<libc::pid_t>,
) -> bool {
    let procs = live_processes();
    let parent: std::collections::HashMap<libc::pid_t, libc::pid_t> =
        procs.iter().map(|p| (p.pid, p.ppid)).collect();
    let descends = |mut pid: libc::pid_t| {
        for _ in 0..64 {
            if leaders.contains(&pid) {
                return true;
            }
            match parent.get(&pid) {
                Some(&pp) if pp > 1 => pid = pp,
                _ => return false,
            }
        }
        false
    };
    for p in &procs {
        if leaders.contains(&p.pgrp) || descends(p.pid) {
            known.insert(p.pid);
        }
    }
    procs.iter().any(|p| known.contains(&p.pid))
}

/// Stops the runs led by `leaders`: SIGTERM to their groups (mpirun passes it on to its
/// ranks), up to `grace` for them to end, then SIGKILL to the groups and to every process of
/// theirs seen meanwhile (ranks in groups of their own included). `reap` is called while
/// waiting, so an ended leader does not linger as a zombie.
pub(super) fn stop_runs(leaders: &[libc::pid_t], grace: Duration, mut reap: impl FnMut()) {
    let mut known = std::collections::BTreeSet::new();
    collect_runs(leaders, &mut known);
    for &l in leaders {
        signal_group(l, libc::SIGTERM);
    }
    let until = Instant::now() + grace;
    while Instant::now() < until {
        reap();
        if !collect_runs(leaders, &mut known) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    for &l in leaders {
        signal_group(l, libc::SIGKILL);
    }
    let live: Vec<libc::pid_t> = live_processes().iter().map(|p| p.pid).collect();
    for pid in known.iter().filter(|p| live.contains(p)) {
        // SAFETY: kill has no memory-safety preconditions; the pid was one of the run's
        // processes a moment ago and is still alive.
        unsafe {
            libc::kill(*pid, libc::SIGKILL);
        }
    }
    reap();
    // SIGKILL cannot be ignored; a process in uninterruptible sleep dies when it wakes.
    let until = Instant::now() + Duration::from_secs(1);
    while collect_runs(leaders, &mut known) && Instant::now() < until {
        reap();
        std::thread::sleep(Duration::from_millis(20));
    }
}

// ---- paths settled on an interrupt ------------------------------------------------------------

/// What becomes of a path registered with [`at_interrupt`] when SIGINT or SIGTERM ends bbr-dem.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AtInterrupt {
    /// Removed: a staging directory that holds nothing worth keeping.
    Remove,
    /// Kept, and this line printed on stderr to say where (partial results).
    Name(String),
}

/// The paths to settle on an interrupt, in registration order.
static AT_INTERRUPT: Mutex<Vec<(PathBuf, AtInterrupt)>> = Mutex::new(Vec::new());
/// How many paths are registered while the watcher runs: the handler reads it (it cannot take
/// a lock) and leaves the signal to the watcher when it is not 0.
static REGISTERED: AtomicUsize = AtomicUsize::new(0);
/// Whether the watcher thread runs (started once, by the first registration).
static WATCHING: AtomicBool = AtomicBool::new(false);
static WATCHER: std::sync::Once = std::sync::Once::new();

/// Registers `path` to be settled (removed, or named as kept) if SIGINT or SIGTERM ends
/// bbr-dem before [`forget_at_interrupt`]: an output directory's staging copy, which no drop
/// cleans up on that path. While a path is registered the signals no longer end the process
/// at once: a watcher thread settles the paths and exits with 128 + the signal, as an
/// interrupt of an outside run does (whose wait loop settles them too).
pub fn at_interrupt(path: &Path, what: AtInterrupt) {
    WATCHER.call_once(|| {
        let spawned = std::thread::Builder::new()
            .name("bbr-dem-interrupt".into())
            .spawn(watch_interrupts);
        // Without a watcher the signals keep their default action outside an outside run.
        WATCHING.store(spawned.is_ok(), Ordering::SeqCst);
    });
    let mut g = AT_INTERRUPT.lock().unwrap_or_else(|p| p.into_inner());
    g.retain(|(p, _)| p != path);
    g.push((path.to_path_buf(), what));
    publish(g.len());
    drop(g);
    install_handler();
}

/// Withdraws a registration of [`at_interrupt`] (the directory was moved into place, or
/// removed by its owner).
pub fn forget_at_interrupt(path: &Path) {
    let mut g = AT_INTERRUPT.lock().unwrap_or_else(|p| p.into_inner());
    g.retain(|(p, _)| p != path);
    publish(g.len());
}

fn publish(registered: usize) {
    let n = if WATCHING.load(Ordering::SeqCst) {
        registered
    } else {
        0
    };
    REGISTERED.store(n, Ordering::SeqCst);
}

/// Removes or names every registered path; called once, by the thread that ends the process.
fn settle_registered(sig: i32) {
    let paths = std::mem::take(&mut *AT_INTERRUPT.lock().unwrap_or_else(|p| p.into_inner()));
    for (path, what) in paths {
        match what {
            AtInterrupt::Remove => {
                if std::fs::remove_dir_all(&path).is_ok() {
                    eprintln!(
                        "bbr-dem: interrupted by {}: removed the unfinished output {}",
                        signal_name(sig),
                        path.display()
                    );
                }
            }
            AtInterrupt::Name(line) => {
                eprintln!("bbr-dem: interrupted by {}: {line}", signal_name(sig))
            }
        }
    }
}

/// The watcher: an interrupt while no outside run is being waited for (whose wait loop would
/// act on it) ends the process here, after settling the registered paths.
fn watch_interrupts() {
    loop {
        std::thread::sleep(Duration::from_millis(20));
        let sig = INTERRUPT.load(Ordering::SeqCst);
        if sig != 0 && RUNNING.load(Ordering::SeqCst) == 0 {
            stop_everything_and_exit(sig);
        }
    }
}
