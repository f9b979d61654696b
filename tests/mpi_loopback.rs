//! `--mpi 2` on every engine of the registry that uses MPI (the `uses_mpi` capability: LIGGGHTS,
//! LAMMPS, and whichever are registered after them) opens nothing beyond loopback: while the run
//! goes, every process it started (found by its working directory, the run directory) is looked
//! at in /proc, and every socket it listens on, read from /proc/<pid>/net/tcp and tcp6, must be
//! on a loopback address or in a network namespace whose only interface is `lo`. Needs each such
//! engine installed and `mpirun`: `cargo test --features crosscheck --test mpi_loopback`.
#![cfg(feature = "crosscheck")]

use bbr_dem::engine::{Capabilities, RunOptions, ENGINES};
use bbr_dem::error::Error;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use std::collections::{BTreeMap, BTreeSet};
use std::net::{Ipv4Addr, Ipv6Addr};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A listening socket seen during the run.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Listener {
    process: String,
    address: String,
    loopback_address: bool,
    /// In the test's own network namespace (the machine's network).
    host_namespace: bool,
    /// The interfaces of the namespace it is in.
    interfaces: Vec<String>,
}

/// LISTEN entries (inode -> (address, loopback?)) of a /proc/<pid>/net/tcp or tcp6 table.
fn listening(pid: i32, v6: bool) -> BTreeMap<String, (String, bool)> {
    let name = if v6 { "tcp6" } else { "tcp" };
    let text = std::fs::read_to_string(format!("/proc/{pid}/net/{name}")).unwrap_or_default();
    let mut out = BTreeMap::new();
    for line in text.lines().skip(1) {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() < 10 || w[3] != "0A" {
            continue;
        }
        let (hex, port) = w[1].split_once(':').unwrap();
        let port = u16::from_str_radix(port, 16).unwrap();
        let (addr, lo) = if v6 {
            // Four 32-bit words, each in host (little-endian) order.
            let mut b = [0u8; 16];
            for k in 0..4 {
                let word = u32::from_str_radix(&hex[8 * k..8 * k + 8], 16).unwrap();
                b[4 * k..4 * k + 4].copy_from_slice(&word.to_le_bytes());
            }
            let a = Ipv6Addr::from(b);
            let lo = a.is_loopback() || a.to_ipv4_mapped().is_some_and(|v4| v4.is_loopback());
            (format!("[{a}]:{port}"), lo)
        } else {
            let a = Ipv4Addr::from(u32::from_str_radix(hex, 16).unwrap().to_le_bytes());
            (format!("{a}:{port}"), a.is_loopback())
        };
        out.insert(w[9].to_string(), (addr, lo));
    }
    out
}

/// The processes whose working directory is `dir`, with their command names.
fn processes_in(dir: &Path) -> Vec<(i32, String)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else {
            continue;
        };
        if std::fs::read_link(e.path().join("cwd")).ok().as_deref() == Some(dir) {
            let comm = std::fs::read_to_string(e.path().join("comm")).unwrap_or_default();
            out.push((pid, comm.trim().to_string()));
        }
    }
    out
}

/// Every socket `pid` listens on.
fn listeners_of(pid: i32, comm: &str, host_ns: &Path) -> Vec<Listener> {
    let Ok(ns) = std::fs::read_link(format!("/proc/{pid}/ns/net")) else {
        return Vec::new();
    };
    let inodes: BTreeSet<String> = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|d| {
            d.flatten()
                .filter_map(|f| std::fs::read_link(f.path()).ok())
                .filter_map(|l| {
                    let l = l.to_string_lossy().into_owned();
                    l.strip_prefix("socket:[")
                        .and_then(|r| r.strip_suffix(']'))
                        .map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default();
    let interfaces: Vec<String> = std::fs::read_to_string(format!("/proc/{pid}/net/dev"))
        .unwrap_or_default()
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next().map(|n| n.trim().to_string()))
        .collect();
    let mut out = Vec::new();
    for v6 in [false, true] {
        for (inode, (address, lo)) in listening(pid, v6) {
            if inodes.contains(&inode) {
                out.push(Listener {
                    process: comm.to_string(),
                    address,
                    loopback_address: lo,
                    host_namespace: ns == host_ns,
                    interfaces: interfaces.clone(),
                });
            }
        }
    }
    out
}

/// The MPI engines of the registry.
fn mpi_engines() -> Vec<&'static Capabilities> {
    ENGINES.iter().copied().filter(|c| c.uses_mpi).collect()
}

/// Runs `engine` under `mpirun -np 2` on the mutation suite's central beam (10 x 2 x 3 balls)
/// and judges every socket its processes listen on while it runs. A run that reaches its time
/// limit (10 s: LIGGGHTS and LAMMPS end in about 1 s, ESyS's listeners are open within 3 s of
/// its start) still counts: the sockets were seen.
fn listens_on_loopback_only(engine: &Capabilities) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/mutation_central.toml");
    let model = Model::from_scene(&Scene::load(&scene).unwrap()).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let run_dir: PathBuf = tmp.path().join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    let run_dir = run_dir.canonicalize().unwrap();
    let host_ns = std::fs::read_link("/proc/self/ns/net").unwrap();
    let opts = RunOptions {
        mpi_ranks: 2,
        run_dir: Some(run_dir.clone()),
        time_limit_s: 10.0,
        // The whole beam, as the engine would run it with --full-model.
        full_model: true,
        ..Default::default()
    };
    let make = engine.make;
    let runner = std::thread::spawn(move || {
        let e = make();
        bbr_dem::engine::run(e.as_ref(), &model, &opts)
    });
    let mut seen_processes = BTreeSet::new();
    let mut seen = BTreeSet::new();
    while !runner.is_finished() {
        for (pid, comm) in processes_in(&run_dir) {
            seen_processes.insert((pid, comm.clone()));
            seen.extend(listeners_of(pid, &comm, &host_ns));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    match runner.join().unwrap() {
        Ok(_) => {}
        Err(Error::Engine { message, .. }) if message.contains("time limit") => {}
        Err(e) => panic!("{}: {e}", engine.name),
    }
    // mpirun and two ranks were looked at while they ran.
    assert!(
        seen_processes.iter().any(|(_, c)| c == "mpirun"),
        "{}: {seen_processes:?}",
        engine.name
    );
    let ranks = seen_processes
        .iter()
        .filter(|(_, c)| c != "mpirun" && c != "sh" && c != "stdbuf")
        .count();
    assert!(ranks >= 2, "{}: {seen_processes:?}", engine.name);
    // mpirun always listens (its out-of-band channel): the check saw the sockets it judges.
    assert!(
        seen.iter().any(|l| l.process == "mpirun"),
        "{}: {seen:?}",
        engine.name
    );
    let beyond: Vec<&Listener> = seen
        .iter()
        .filter(|l| !l.loopback_address && (l.host_namespace || l.interfaces != ["lo"]))
        .collect();
    assert!(
        beyond.is_empty(),
        "{}: listening beyond loopback: {beyond:#?}",
        engine.name
    );
    eprintln!("{}: listeners seen during the run: {seen:#?}", engine.name);
}

#[test]
fn every_mpi_run_listens_on_loopback_only() {
    let engines = mpi_engines();
    // LIGGGHTS and LAMMPS at least; engines not registered on this build are simply not here.
    assert!(
        engines.len() >= 2,
        "{:?}",
        engines.iter().map(|c| c.name).collect::<Vec<_>>()
    );
    for engine in engines {
        listens_on_loopback_only(engine);
    }
}
