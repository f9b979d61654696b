//! `--mpi 2` on real LIGGGHTS opens nothing beyond loopback: while the run goes, every process
//! it started (found by its working directory, the run directory) is looked at in /proc, and
//! every socket it listens on, read from /proc/<pid>/net/tcp and tcp6, must be on a loopback
//! address or in a network namespace whose only interface is `lo`. Needs `liggghts` and
//! `mpirun`: `cargo test --features crosscheck --test liggghts_mpi_loopback`.
#![cfg(feature = "crosscheck")]

use bbr_dem::engine::liggghts::Liggghts;
use bbr_dem::engine::{Engine, RunOptions};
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

#[test]
fn an_mpi_run_listens_on_loopback_only() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/small_central.toml");
    let model = Model::from_scene(&Scene::load(&scene).unwrap()).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let run_dir: PathBuf = tmp.path().join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    let run_dir = run_dir.canonicalize().unwrap();
    let host_ns = std::fs::read_link("/proc/self/ns/net").unwrap();
    let opts = RunOptions {
        mpi_ranks: 2,
        run_dir: Some(run_dir.clone()),
        time_limit_s: 600.0,
        ..Default::default()
    };
    let runner = std::thread::spawn(move || Liggghts::default().run(&model, &opts));
    let mut seen_processes = BTreeSet::new();
    let mut seen = BTreeSet::new();
    while !runner.is_finished() {
        for (pid, comm) in processes_in(&run_dir) {
            seen_processes.insert((pid, comm.clone()));
            seen.extend(listeners_of(pid, &comm, &host_ns));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let result = runner.join().unwrap();
    assert!(result.is_ok(), "{:?}", result.err());
    let names: BTreeSet<&str> = seen_processes.iter().map(|(_, c)| c.as_str()).collect();
    // mpirun and two LIGGGHTS ranks were looked at while they ran.
    assert!(names.contains("mpirun"), "{seen_processes:?}");
    let ranks = seen_processes
        .iter()
        .filter(|(_, c)| c == "liggghts")
        .count();
    assert!(ranks >= 2, "{seen_processes:?}");
    // mpirun always listens (its out-of-band channel): the check saw the sockets it judges.
    assert!(seen.iter().any(|l| l.process == "mpirun"), "{seen:?}");
    let beyond: Vec<&Listener> = seen
        .iter()
        .filter(|l| !l.loopback_address && (l.host_namespace || l.interfaces != ["lo"]))
        .collect();
    assert!(beyond.is_empty(), "listening beyond loopback: {beyond:#?}");
    eprintln!("listeners seen during the run: {seen:#?}");
}
