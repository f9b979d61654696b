//! What a scene will need in memory, estimated from its sizes before anything is allocated, and
//! held against what this process can still get: a scene that cannot fit is refused with its
//! fields and the estimate, instead of running for minutes or aborting on an allocation.
//!
//! What the process can get is the smallest of three (each where it is known):
//! - the machine's free memory, MemAvailable of /proc/meminfo;
//! - the address space left under the process's limit (RLIMIT_AS, `ulimit -v`): the limit less
//!   the process's virtual size now (VmSize of /proc/self/status);
//! - the memory left to its control group (a CI container's limit): cgroup v2's memory.max, or
//!   v1's memory.limit_in_bytes, less what the group uses now without its page cache (which the
//!   kernel reclaims before it refuses), for the group and each group above it.

use super::lattice::Pair;
use super::spec::LatticeSpec;
use super::{Bond, Particle};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// A bound on the memory this process can still get.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// Bytes left.
    pub free_bytes: f64,
    /// What sets it, in words for the message.
    pub source: String,
}

/// Memory the kernel can give without swapping (bytes), from /proc/meminfo; None where unknown.
pub fn machine_free_bytes() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    kib_field(&text, "MemAvailable:")
}

/// A "Name:   N kB" line's N, in bytes.
fn kib_field(text: &str, name: &str) -> Option<f64> {
    let line = text.lines().find(|l| l.starts_with(name))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// The address space left under RLIMIT_AS (bytes); None without a limit.
pub fn address_space_free_bytes() -> Option<f64> {
    // SAFETY: getrlimit writes only the struct we own.
    let mut lim: libc::rlimit = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut lim) } != 0
        || lim.rlim_cur == libc::RLIM_INFINITY
    {
        return None;
    }
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let used = kib_field(&status, "VmSize:").unwrap_or(0.0);
    Some((lim.rlim_cur as f64 - used).max(0.0))
}

/// A memory-controller mount of /proc/self/mountinfo: where it is, the cgroup path at its root,
/// and whether it is cgroup v2.
#[derive(Debug, Clone, PartialEq)]
struct CgroupMount {
    root: String,
    mount_point: PathBuf,
    v2: bool,
}

/// The memory-controller mounts listed in `mountinfo` (the text of /proc/self/mountinfo).
fn cgroup_mounts(mountinfo: &str) -> Vec<CgroupMount> {
    let mut out = Vec::new();
    for line in mountinfo.lines() {
        // id parent major:minor root mount-point options [optional...] - fstype source super
        let Some((head, tail)) = line.split_once(" - ") else {
            continue;
        };
        let h: Vec<&str> = head.split_whitespace().collect();
        let t: Vec<&str> = tail.split_whitespace().collect();
        if h.len() < 5 || t.is_empty() {
            continue;
        }
        let v2 = t[0] == "cgroup2";
        let v1_memory = t[0] == "cgroup"
            && t.get(2)
                .is_some_and(|o| o.split(',').any(|x| x == "memory"));
        if v2 || v1_memory {
            out.push(CgroupMount {
                root: h[3].to_string(),
                mount_point: PathBuf::from(h[4]),
                v2,
            });
        }
    }
    out
}

/// This process's cgroup path under the v2 hierarchy and under v1's memory controller, from
/// `cgroup` (the text of /proc/self/cgroup).
fn cgroup_paths(cgroup: &str) -> (Option<String>, Option<String>) {
    let (mut v2, mut v1) = (None, None);
    for line in cgroup.lines() {
        let mut f = line.splitn(3, ':');
        let (Some(id), Some(ctl), Some(path)) = (f.next(), f.next(), f.next()) else {
            continue;
        };
        if id == "0" && ctl.is_empty() {
            v2 = Some(path.to_string());
        } else if ctl.split(',').any(|c| c == "memory") {
            v1 = Some(path.to_string());
        }
    }
    (v2, v1)
}

/// A limit file's value; None for "max" or v1's "no limit" (a number near 2^63).
fn limit_value(text: &str) -> Option<f64> {
    let v: f64 = text.trim().parse().ok()?;
    (v < 1e18).then_some(v)
}

/// The page cache of a group, from its memory.stat (`file` in v2, `total_cache` or `cache` in v1).
fn page_cache(stat: &str, v2: bool) -> f64 {
    let names: &[&str] = if v2 {
        &["file"]
    } else {
        &["total_cache", "cache"]
    };
    names
        .iter()
        .find_map(|n| {
            stat.lines()
                .find_map(|l| l.strip_prefix(n)?.strip_prefix(' ')?.trim().parse().ok())
        })
        .unwrap_or(0.0)
}

/// The least memory left to any group from `dir` (this process's group) up to `top` (the
/// mount point); None when no group on the way has a limit.
fn cgroup_free_in(dir: &Path, top: &Path, v2: bool) -> Option<f64> {
    let (limit, usage) = if v2 {
        ("memory.max", "memory.current")
    } else {
        ("memory.limit_in_bytes", "memory.usage_in_bytes")
    };
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).ok();
    let mut least: Option<f64> = None;
    let mut d = dir.to_path_buf();
    loop {
        if let Some(max) = read(&d, limit).as_deref().and_then(limit_value) {
            let used: f64 = read(&d, usage)
                .and_then(|t| t.trim().parse().ok())
                .unwrap_or(0.0);
            let cache = page_cache(&read(&d, "memory.stat").unwrap_or_default(), v2);
            let free = (max - (used - cache).max(0.0)).max(0.0);
            least = Some(least.map_or(free, |l: f64| l.min(free)));
        }
        if d == top || !d.pop() || !d.starts_with(top) {
            break;
        }
    }
    least
}

/// The memory left to this process's control group (bytes); None without a limit.
pub fn cgroup_free_bytes() -> Option<f64> {
    let mountinfo = std::fs::read_to_string("/proc/self/mountinfo").ok()?;
    let cgroup = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    cgroup_free(&cgroup_mounts(&mountinfo), &cgroup_paths(&cgroup))
}

fn cgroup_free(mounts: &[CgroupMount], paths: &(Option<String>, Option<String>)) -> Option<f64> {
    let mut least: Option<f64> = None;
    for m in mounts {
        let Some(path) = (if m.v2 { &paths.0 } else { &paths.1 }) else {
            continue;
        };
        // The group's directory: the mount point, then its path below the mount's root.
        let Some(below) = path.strip_prefix(m.root.trim_end_matches('/')) else {
            continue;
        };
        let dir = m.mount_point.join(below.trim_start_matches('/'));
        if let Some(free) = cgroup_free_in(&dir, &m.mount_point, m.v2) {
            least = Some(least.map_or(free, |l: f64| l.min(free)));
        }
    }
    least
}

/// The tightest of the bounds above; None where none is known.
pub fn limit() -> Option<Limit> {
    [
        machine_free_bytes().map(|b| (b, "this machine has")),
        address_space_free_bytes()
            .map(|b| (b, "the process's address-space limit (ulimit -v) leaves")),
        cgroup_free_bytes().map(|b| (b, "its control group's memory limit leaves")),
    ]
    .into_iter()
    .flatten()
    .min_by(|a, b| a.0.total_cmp(&b.0))
    .map(|(free_bytes, source)| Limit {
        free_bytes,
        source: source.to_string(),
    })
}

/// The memory this process can still get (bytes), the tightest bound of [`limit`].
pub fn available_bytes() -> Option<f64> {
    limit().map(|l| l.free_bytes)
}

/// Bonds of a simple cubic lattice of `spec`: axis neighbours, and face diagonals when asked
/// (the closed form of `lattice::pairs`).
pub fn bond_count(spec: &LatticeSpec, face_diagonals: bool) -> f64 {
    let (x, y, z) = (spec.nx as f64, spec.ny as f64, spec.nz as f64);
    let axis = (x - 1.0) * y * z + x * (y - 1.0) * z + x * y * (z - 1.0);
    let diagonal =
        2.0 * ((x - 1.0) * (y - 1.0) * z + (x - 1.0) * y * (z - 1.0) + x * (y - 1.0) * (z - 1.0));
    if face_diagonals {
        axis + diagonal
    } else {
        axis
    }
}

/// The most memory `Model::from_scene` holds at once for a lattice of `spec` (bytes): per ball
/// its position, its particle, its fixed DOFs and layer factor; per bond the lattice's pair (the
/// list reserves 9 or 3 per ball) and the bond; all counted as live together.
pub fn model_bytes(spec: &LatticeSpec, face_diagonals: bool) -> f64 {
    use std::mem::size_of;
    let balls = spec.particle_count() as f64;
    let reserved_pairs = balls * if face_diagonals { 9.0 } else { 3.0 };
    let per_ball = size_of::<[f64; 3]>() + size_of::<Particle>() + size_of::<[bool; 6]>() + 8;
    balls * per_ball as f64
        + reserved_pairs * size_of::<Pair>() as f64
        + bond_count(spec, face_diagonals) * size_of::<Bond>() as f64
}

/// Nonzeros of a nested-dissection Cholesky factor of `dofs` free DOFs of a 3-D lattice:
/// c n^(4/3), with c = 15 above the measured 11.3 (paper beam, parallel bond, 397,747 DOFs,
/// 3.3e8 nonzeros) and 14.5 (paper beam, central quarter, 50,375 DOFs, 2.7e7).
pub fn cholesky_nonzeros(dofs: f64) -> f64 {
    15.0 * dofs.powf(4.0 / 3.0)
}

/// The exact solver's factorization of `dofs` free DOFs (bytes): 10 bytes per nonzero of the
/// factor, its 8-byte value and the supernodes' index and assembly share (the paper beam's full
/// model peaked at 3.0 GB for 3.3e8 nonzeros, 9.1 bytes each).
pub fn cholesky_bytes(dofs: f64) -> f64 {
    cholesky_nonzeros(dofs) * 10.0
}

/// Refuses `need` bytes for `what` when this process cannot get that much (see the module
/// doc); `fields` names what sets it.
pub fn check(what: &str, fields: &str, need: f64) -> Result<()> {
    match limit() {
        Some(l) => check_against(what, fields, need, &l),
        None => Ok(()),
    }
}

fn check_against(what: &str, fields: &str, need: f64, l: &Limit) -> Result<()> {
    if need > l.free_bytes {
        return Err(Error::input(
            "scene",
            fields,
            format!(
                "{what} needs about {:.2} GB, and {} {:.2} GB free (accepted: a scene whose \
                 estimate fits in the memory this process can get: fewer balls)",
                need / 1e9,
                l.source,
                l.free_bytes / 1e9
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_factor_estimate_bounds_the_measured_factors_from_above() {
        // Measured nonzeros of the paper beam's factors (README, "Speed of the exact solve").
        for (dofs, measured) in [(397_747.0, 3.3e8), (50_375.0, 2.7e7), (99_437.0, 5.0e7)] {
            let est = cholesky_nonzeros(dofs);
            assert!(
                est >= measured && est < 2.0 * measured,
                "{dofs}: {est:e} vs {measured:e}"
            );
        }
    }

    #[test]
    fn a_need_beyond_the_free_memory_is_refused_naming_the_fields_and_the_limit() {
        let l = Limit {
            free_bytes: 3e9,
            source: "the process's address-space limit (ulimit -v) leaves".into(),
        };
        let e = check_against("the test", "lattice.nx", 6e9, &l)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("lattice.nx") && e.contains("6.00 GB") && e.contains("ulimit -v"),
            "{e}"
        );
        check_against("the test", "lattice.nx", 1e9, &l).unwrap();
    }

    #[test]
    fn the_bond_count_is_the_lattices() {
        for (n, diagonals) in [([7, 4, 3], false), ([7, 4, 3], true), ([2, 1, 5], true)] {
            let spec = LatticeSpec::regular(n[0], n[1], n[2], 1.0);
            let listed = super::super::lattice::pairs(&spec, diagonals).len();
            assert_eq!(bond_count(&spec, diagonals), listed as f64, "{n:?}");
        }
    }

    /// The mountinfo and cgroup lines of a v1 host (this project's machine) and a v2 container,
    /// with their limit files in a directory of their own.
    #[test]
    fn a_control_groups_limit_is_read_less_its_usage_without_page_cache() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        let v1 = root.join("memory");
        let v1_group = v1.join("jobs/ci");
        std::fs::create_dir_all(&v1_group).unwrap();
        // No limit on the hierarchy's root (v1 writes 2^63 rounded to a page), 4 GB on the job.
        std::fs::write(v1.join("memory.limit_in_bytes"), "9223372036854771712\n").unwrap();
        std::fs::write(v1_group.join("memory.limit_in_bytes"), "4000000000\n").unwrap();
        std::fs::write(v1_group.join("memory.usage_in_bytes"), "1500000000\n").unwrap();
        std::fs::write(
            v1_group.join("memory.stat"),
            "cache 600000000\nrss 900000000\ntotal_cache 500000000\n",
        )
        .unwrap();
        let v2 = root.join("unified");
        let v2_group = v2.join("ci");
        std::fs::create_dir_all(&v2_group).unwrap();
        std::fs::write(v2.join("memory.max"), "max\n").unwrap();
        std::fs::write(v2_group.join("memory.max"), "2000000000\n").unwrap();
        std::fs::write(v2_group.join("memory.current"), "800000000\n").unwrap();
        std::fs::write(
            v2_group.join("memory.stat"),
            "anon 500000000\nfile 300000000\n",
        )
        .unwrap();
        let mountinfo = format!(
            "36 32 0:33 / {} rw,relatime - cgroup cgroup rw,memory\n\
             37 32 0:34 / /sys/fs/cgroup/pids rw,relatime - cgroup cgroup rw,pids\n\
             42 32 0:39 /outer {} rw,relatime - cgroup2 cgroup2 rw\n",
            v1.display(),
            v2.display()
        );
        let mounts = cgroup_mounts(&mountinfo);
        assert_eq!(mounts.len(), 2, "{mounts:?}");
        let paths = cgroup_paths("9:pids:/jobs/ci\n4:memory:/jobs/ci\n0::/outer/ci\n");
        assert_eq!(paths, (Some("/outer/ci".into()), Some("/jobs/ci".into())));
        // v1: 4e9 - (1.5e9 - 0.5e9 of total_cache) = 3e9; v2: 2e9 - (0.8e9 - 0.3e9) = 1.5e9.
        let v1_only = cgroup_free(&mounts[..1], &paths).unwrap();
        assert_eq!(v1_only, 3e9);
        assert_eq!(cgroup_free(&mounts, &paths), Some(1.5e9));
        // A group without a limit on the way up: none known.
        assert_eq!(
            cgroup_free(&mounts[..1], &(None, Some("/jobs".into()))),
            None
        );
    }

    #[test]
    fn the_model_estimate_covers_the_models_arrays() {
        // The arrays the Model of a 30 x 4 x 5 central lattice holds once built, counted from
        // the built Model, are below the estimate of its peak.
        use std::mem::size_of_val;
        let m = crate::testkit::Beam::unit("central", 30, 4, 5).model();
        let held = size_of_val(m.particles.as_slice())
            + size_of_val(m.bonds.as_slice())
            + size_of_val(m.fixed.as_slice())
            + size_of_val(m.modulus_factor.as_slice());
        let est = model_bytes(&m.lattice, true);
        assert!(
            est >= held as f64 && est < 3.0 * held as f64,
            "{est} vs {held}"
        );
    }
}
