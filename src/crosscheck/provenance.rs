//! What produced a report: the run-wide part (bbr-dem's version and git commit, the OS, kernel,
//! CPU and its vector unit, cores, threads, start and end time) and, for the native engines, the
//! per-run [`Provenance`] that is bbr-dem's own. The outside codes report theirs in
//! `RunResult.provenance`; a record carries it into the report unchanged.

use crate::result::Provenance;
use serde::{Deserialize, Serialize};
use std::time::{SystemTime, UNIX_EPOCH};

/// bbr-dem's version (Cargo.toml).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git commit bbr-dem was built from (build.rs; "-dirty" appended when the sources it
/// compiles differed from the commit), None when it was not built from a git checkout.
pub fn git_commit() -> Option<&'static str> {
    option_env!("BBR_DEM_GIT_COMMIT").filter(|c| !c.is_empty())
}

/// The run-wide provenance of a report (one per shard of a merged report).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunProvenance {
    /// The shard this part covers (None for a whole-suite run).
    pub shard: Option<(usize, usize)>,
    pub bbr_dem_version: String,
    /// None when bbr-dem was not built from a git checkout.
    pub git_commit: Option<String>,
    /// PRETTY_NAME of /etc/os-release ("unknown" where it cannot be read).
    pub os: String,
    /// The kernel release (/proc/sys/kernel/osrelease).
    pub kernel: String,
    /// "model name" of /proc/cpuinfo.
    pub cpu_model: String,
    /// The widest vector unit the CPU reports among its flags (avx512f, avx2, avx, sse2, asimd).
    pub vector_unit: String,
    pub cores: usize,
    /// Worker threads of bbr-dem's pool (the native engines use it).
    pub threads: usize,
    /// Engine runs at once (`--jobs`).
    pub jobs: usize,
    /// UTC, ISO 8601 (`2026-01-31T02:17:00Z`).
    pub start_utc: String,
    /// Empty while the run goes on.
    pub end_utc: String,
}

impl RunProvenance {
    /// This machine and this build, starting now.
    pub fn start(shard: Option<(usize, usize)>, jobs: usize) -> RunProvenance {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        RunProvenance {
            shard,
            bbr_dem_version: VERSION.to_string(),
            git_commit: git_commit().map(str::to_string),
            os: std::fs::read_to_string("/etc/os-release")
                .ok()
                .and_then(|t| os_pretty_name(&t))
                .unwrap_or_else(|| format!("unknown ({})", std::env::consts::OS)),
            kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
                .map(|k| k.trim().to_string())
                .ok()
                .filter(|k| !k.is_empty())
                .unwrap_or_else(|| "unknown".into()),
            cpu_model: cpu_model(&cpuinfo).unwrap_or_else(|| "unknown".into()),
            vector_unit: vector_unit(&cpuinfo).unwrap_or_else(|| "unknown".into()),
            cores: crate::model::limits::cores(),
            threads: rayon::current_num_threads(),
            jobs,
            start_utc: utc_now(),
            end_utc: String::new(),
        }
    }

    pub fn finish(&mut self) {
        self.end_utc = utc_now();
    }

    /// "bbr-dem 0.1.0 (commit 1a2b3c4d5e6f)" or "bbr-dem 0.1.0 (not built from a git checkout)".
    pub fn bbr_dem(&self) -> String {
        match &self.git_commit {
            Some(c) => format!("bbr-dem {} (commit {c})", self.bbr_dem_version),
            None => format!(
                "bbr-dem {} (not built from a git checkout)",
                self.bbr_dem_version
            ),
        }
    }

    /// One line: build, machine, threads and times.
    pub fn line(&self) -> String {
        format!(
            "{}{}; {}, kernel {}; CPU {} ({}), {} cores; {} threads, {} engine runs at once; \
             {} to {}",
            self.shard
                .map(|(i, n)| format!("shard {i}/{n}: "))
                .unwrap_or_default(),
            self.bbr_dem(),
            self.os,
            self.kernel,
            self.cpu_model,
            self.vector_unit,
            self.cores,
            self.threads,
            self.jobs,
            self.start_utc,
            if self.end_utc.is_empty() {
                "(running)"
            } else {
                &self.end_utc
            }
        )
    }

    /// (field, value) pairs, in a fixed order: what a diff compares and a JUnit file lists.
    /// The times and the shard are left out (they differ between any two runs).
    pub fn fields(&self) -> Vec<(&'static str, String)> {
        vec![
            ("bbr_dem_version", self.bbr_dem_version.clone()),
            (
                "git_commit",
                self.git_commit.clone().unwrap_or_else(|| "-".into()),
            ),
            ("os", self.os.clone()),
            ("kernel", self.kernel.clone()),
            ("cpu_model", self.cpu_model.clone()),
            ("vector_unit", self.vector_unit.clone()),
            ("cores", self.cores.to_string()),
            ("threads", self.threads.to_string()),
            ("jobs", self.jobs.to_string()),
        ]
    }
}

/// The run-wide provenance of the run that holds case `case_id` of `rep`: the report's only one,
/// or in a merge the shard's the case belongs to (cases go to shards round robin in the suite's
/// order, `crosscheck::shard_cases`).
pub fn of_case<'a>(rep: &'a super::Report, case_id: &str) -> Option<&'a RunProvenance> {
    if let [only] = rep.provenance.as_slice() {
        return Some(only);
    }
    let k = rep.suite_cases.iter().position(|c| c == case_id)?;
    rep.provenance
        .iter()
        .find(|p| p.shard.is_some_and(|(i, n)| n > 0 && k % n + 1 == i))
}

/// The provenance of a native engine's run: bbr-dem itself, with its pool's threads.
pub fn native(threads: usize) -> Provenance {
    Provenance {
        code: "bbr-dem".into(),
        version: match git_commit() {
            Some(c) => format!("{VERSION} (commit {c})"),
            None => VERSION.into(),
        },
        package_version: None,
        executable: std::env::current_exe()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| "unknown".into()),
        threads,
        mpi_ranks: 1,
    }
}

/// (field, value) pairs of one run's provenance, in a fixed order.
pub fn fields(p: &Provenance) -> Vec<(&'static str, String)> {
    vec![
        ("code", p.code.clone()),
        ("version", p.version.clone()),
        (
            "package_version",
            p.package_version.clone().unwrap_or_else(|| "-".into()),
        ),
        ("executable", p.executable.clone()),
        ("threads", p.threads.to_string()),
        ("mpi_ranks", p.mpi_ranks.to_string()),
    ]
}

/// One line: "YADE 2023.02a (Debian package 2023.02a-2), /usr/bin/yade, 1 thread, 1 rank".
pub fn line(p: &Provenance) -> String {
    format!(
        "{} {}{}, {}, {} thread{}, {} MPI rank{}",
        p.code,
        if p.version.is_empty() {
            "(no version printed)"
        } else {
            &p.version
        },
        p.package_version
            .as_ref()
            .map(|v| format!(" (Debian package {v})"))
            .unwrap_or_default(),
        p.executable,
        p.threads,
        if p.threads == 1 { "" } else { "s" },
        p.mpi_ranks,
        if p.mpi_ranks == 1 { "" } else { "s" },
    )
}

/// PRETTY_NAME of an os-release file's text, unquoted.
pub fn os_pretty_name(os_release: &str) -> Option<String> {
    os_release.lines().find_map(|l| {
        let v = l.strip_prefix("PRETTY_NAME=")?.trim();
        let v = v
            .strip_prefix('"')
            .and_then(|v| v.strip_suffix('"'))
            .unwrap_or(v);
        (!v.is_empty()).then(|| v.to_string())
    })
}

/// The first "model name" of a /proc/cpuinfo text.
pub fn cpu_model(cpuinfo: &str) -> Option<String> {
    cpuinfo.lines().find_map(|l| {
        let (key, value) = l.split_once(':')?;
        (key.trim() == "model name" && !value.trim().is_empty()).then(|| value.trim().to_string())
    })
}

/// The widest vector unit among the first "flags" (x86) or "Features" (ARM) line of a
/// /proc/cpuinfo text.
pub fn vector_unit(cpuinfo: &str) -> Option<String> {
    let flags: Vec<&str> = cpuinfo.lines().find_map(|l| {
        let (key, value) = l.split_once(':')?;
        matches!(key.trim(), "flags" | "Features").then(|| value.split_whitespace().collect())
    })?;
    ["avx512f", "avx2", "avx", "sse4_2", "sse2", "sve", "asimd"]
        .into_iter()
        .find(|u| flags.contains(u))
        .map(str::to_string)
}

/// Now, UTC, ISO 8601 to the second.
pub fn utc_now() -> String {
    let s = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    utc_iso8601(s)
}

/// Seconds since 1970-01-01T00:00:00Z as `YYYY-MM-DDTHH:MM:SSZ` (the proleptic Gregorian
/// calendar; days to a civil date by the era arithmetic of H. Hinnant's `civil_from_days`).
pub fn utc_iso8601(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        secs / 3600,
        secs % 3600 / 60,
        secs % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates_of_known_instants() {
        // Values from `date -u -d @N +%FT%TZ`.
        assert_eq!(utc_iso8601(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_iso8601(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_iso8601(1_234_567_890), "2009-02-13T23:31:30Z");
        assert_eq!(utc_iso8601(4_107_542_399), "2100-02-28T23:59:59Z");
        assert_eq!(utc_iso8601(4_107_542_400), "2100-03-01T00:00:00Z");
    }

    #[test]
    fn os_cpu_and_vector_unit_from_their_files() {
        let os = "NAME=\"Debian GNU/Linux\"\nPRETTY_NAME=\"Debian GNU/Linux 12 (bookworm)\"\n";
        assert_eq!(
            os_pretty_name(os).as_deref(),
            Some("Debian GNU/Linux 12 (bookworm)")
        );
        assert_eq!(os_pretty_name("NAME=x\n"), None);
        let cpu = "processor\t: 0\nmodel name\t: AMD EPYC 7B13\nflags\t\t: fpu sse2 avx avx2 fma\n\
                   processor\t: 1\nmodel name\t: AMD EPYC 7B13\nflags\t\t: fpu sse2 avx512f\n";
        assert_eq!(cpu_model(cpu).as_deref(), Some("AMD EPYC 7B13"));
        assert_eq!(vector_unit(cpu).as_deref(), Some("avx2"));
        let arm = "processor\t: 0\nFeatures\t: fp asimd evtstrm\n";
        assert_eq!(vector_unit(arm).as_deref(), Some("asimd"));
        assert_eq!(vector_unit("flags\t: fpu\n"), None);
    }
}
