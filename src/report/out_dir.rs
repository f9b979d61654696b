//! The output directory of a command (`--out`): checked and made before any work, written as a
//! hidden sibling and renamed into place when the command is done, so that `--out` always holds
//! one whole run: the previous one until the new one is complete, never a mix of both.
//!
//! A directory bbr-dem wrote carries a marker file ([`MARKER`]); a re-run replaces such a
//! directory as a whole. A non-empty directory without the marker (someone else's files) is
//! refused before any work, with its entries named.
//!
//! The staging sibling is `.NAME.partial-PID`. It never outlives its command unnamed:
//! - an error before the commit removes it (drop), and so does SIGINT or SIGTERM (the signal
//!   path runs no drop: it is registered with `engine::external::at_interrupt`);
//! - a command whose partial results are worth keeping ([`OutDir::keep_partial`]: the
//!   cross-check, the speed-error study) keeps it on an error or a signal and says where; the
//!   next run into the same `--out` that completes removes it;
//! - a staging directory whose command ended without either (SIGKILL, an allocation abort) is
//!   removed by the next run into the same `--out` as soon as it starts. Whether its command
//!   has ended is read from the lock every live command holds on its marker file.

use crate::engine::external::{at_interrupt, forget_at_interrupt, AtInterrupt};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The file that marks a directory as one bbr-dem run (it holds the command line).
pub const MARKER: &str = ".bbr-dem-run";

/// The file that marks a staging directory as partial results kept on purpose
/// ([`OutDir::keep_partial`]); it never reaches `--out`.
pub const KEPT_MARKER: &str = ".bbr-dem-partial";

/// An output directory being written.
#[derive(Debug)]
pub struct OutDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
    /// Remove the staging directory when dropped uncommitted (an error before any result).
    discard_on_drop: bool,
    /// The marker file, held open with an exclusive lock while the command lives: how a later
    /// run tells a dead command's staging directory from a running one's.
    _lock: Option<std::fs::File>,
}

fn refuse(out: &Path, why: String) -> Error {
    Error::input(
        "--out",
        "out",
        format!(
            "{}: {why} (accepted: a new directory, an empty one, or one an earlier bbr-dem run wrote)",
            out.display()
        ),
    )
}

/// The staging and the set-aside siblings of `--out` named `name`, with their pids.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sibling {
    Partial(u32),
    Old(u32),
}

fn sibling_of(name: &str, entry: &str) -> Option<Sibling> {
    let rest = entry.strip_prefix('.')?.strip_prefix(name)?;
    if let Some(pid) = rest.strip_prefix(".partial-") {
        return pid.parse().ok().map(Sibling::Partial);
    }
    rest.strip_prefix(".old-")?.parse().ok().map(Sibling::Old)
}

/// Takes an exclusive lock on `file` without waiting; true when it was free.
fn try_lock(file: &std::fs::File) -> bool {
    use std::os::fd::AsRawFd;
    // SAFETY: flock has no memory-safety preconditions; the fd is open for the call.
    unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) == 0 }
}

/// Whether the command that made sibling `dir` (pid `pid`) has ended: nobody holds the lock
/// on its marker, or, without a marker (a command stopped before it wrote one), no such
/// process exists.
fn owner_ended(dir: &Path, pid: u32) -> bool {
    if pid == std::process::id() {
        return false;
    }
    match std::fs::File::open(dir.join(MARKER)) {
        Ok(f) => try_lock(&f),
        Err(_) => {
            // SAFETY: kill with signal 0 only checks that the process exists.
            let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
            r != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH)
        }
    }
}

/// Removes what earlier commands that ended unfinished left beside `out` (named `name` in
/// `parent`): their staging directories, and partial results kept on purpose when
/// `kept_too`. An earlier run set aside by a commit that was stopped halfway is put back when
/// `out` is missing. Returns a line per directory for the user.
fn sweep(parent: &Path, name: &str, out: &Path, kept_too: bool) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return Vec::new();
    };
    let mut notes = Vec::new();
    for e in entries.flatten() {
        let entry = e.file_name().to_string_lossy().into_owned();
        let Some(sibling) = sibling_of(name, &entry) else {
            continue;
        };
        let dir = e.path();
        let (Sibling::Partial(pid) | Sibling::Old(pid)) = sibling;
        if !dir.is_dir() || !owner_ended(&dir, pid) {
            continue;
        }
        if sibling == Sibling::Old(pid) && !out.exists() {
            if std::fs::rename(&dir, out).is_ok() {
                notes.push(format!(
                    "put back the earlier run in {} (set aside by bbr-dem pid {pid}, which                      ended before replacing it)",
                    out.display()
                ));
            }
            continue;
        }
        let kept = dir.join(KEPT_MARKER).exists();
        if kept && !kept_too {
            continue;
        }
        if std::fs::remove_dir_all(&dir).is_ok() {
            notes.push(format!(
                "removed {} ({} of bbr-dem pid {pid}, which ended unfinished)",
                dir.display(),
                if kept {
                    "the partial results"
                } else {
                    "the unfinished output"
                }
            ));
        }
    }
    notes.sort();
    notes
}

impl OutDir {
    /// Checks `out` and makes the staging directory next to it, before any work: an existing
    /// file, a directory of foreign files or an unwritable parent is refused here. Staging
    /// directories of earlier commands into `out` that ended unfinished are removed (see the
    /// module doc), each named on stderr.
    pub fn prepare(out: &Path) -> Result<OutDir> {
        if out.as_os_str().is_empty() {
            return Err(refuse(out, "empty path".into()));
        }
        let name = out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .ok_or_else(|| {
                refuse(
                    out,
                    "names no directory (it ends in `..` or is a root)".into(),
                )
            })?;
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        check_target(out)?;
        for note in sweep(&parent, &name, out, false) {
            eprintln!("{note}");
        }
        std::fs::create_dir_all(&parent)
            .map_err(|e| refuse(out, format!("cannot create its parent: {e}")))?;
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        }
        std::fs::create_dir(&staging)
            .map_err(|e| refuse(out, format!("cannot write next to it: {e}")))?;
        at_interrupt(&staging, AtInterrupt::Remove);
        let mut dir = OutDir {
            target: out.to_path_buf(),
            staging,
            committed: false,
            discard_on_drop: true,
            _lock: None,
        };
        let command: Vec<String> = std::env::args().collect();
        let marker = dir.staging.join(MARKER);
        std::fs::write(&marker, format!("{}\n", command.join(" ")))
            .map_err(|e| refuse(out, format!("cannot write next to it: {e}")))?;
        dir._lock = std::fs::File::open(&marker).ok().filter(try_lock);
        Ok(dir)
    }

    /// Where the files go while the command runs.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Where they will be once the command is done (`--out`).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Keep the staging directory (and say where it is) if the command stops before
    /// [`commit`](Self::commit), by an error or by SIGINT / SIGTERM: for commands whose partial
    /// results are worth keeping. The next run into the same `--out` that completes removes it.
    pub fn keep_partial(&mut self) {
        self.discard_on_drop = false;
        let _ = std::fs::write(self.staging.join(KEPT_MARKER), "");
        at_interrupt(&self.staging, AtInterrupt::Name(self.kept_note()));
    }

    fn kept_note(&self) -> String {
        format!(
            "partial results kept in {} ({} is unchanged)",
            self.staging.display(),
            self.target.display()
        )
    }

    /// `text` with the staging path replaced by the target path (for paths written into files).
    pub fn final_text(&self, text: &str) -> String {
        let (s, t) = (
            self.staging.display().to_string(),
            self.target.display().to_string(),
        );
        text.replace(&s, &t)
    }

    /// Moves the finished run into place; an earlier run there is removed as a whole, and so
    /// are partial results that earlier unfinished commands kept beside it. Returns a note for
    /// the user when an earlier run was replaced.
    pub fn commit(mut self) -> Result<Option<String>> {
        let mut notes = Vec::new();
        let name = self
            .target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let old = self
            .staging
            .with_file_name(format!(".{name}.old-{}", std::process::id()));
        let _ = std::fs::remove_file(self.staging.join(KEPT_MARKER));
        if self.target.exists() {
            let what = std::fs::read_to_string(self.target.join(MARKER)).unwrap_or_default();
            std::fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
            notes.push(format!(
                "replaced the earlier run in {}{}",
                self.target.display(),
                match what.trim() {
                    "" => String::new(),
                    w => format!(" (it was `{w}`)"),
                }
            ));
        }
        std::fs::rename(&self.staging, &self.target).map_err(|e| Error::io(&self.target, e))?;
        self.committed = true;
        forget_at_interrupt(&self.staging);
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
        }
        let parent = self.staging.parent().unwrap_or(Path::new("."));
        notes.extend(sweep(parent, &name, &self.target, true));
        Ok((!notes.is_empty()).then(|| notes.join("\n")))
    }
}

/// Refuses an `--out` that is a file or a directory of files no bbr-dem run wrote.
fn check_target(out: &Path) -> Result<()> {
    let Ok(meta) = std::fs::symlink_metadata(out) else {
        return Ok(());
    };
    if !meta.is_dir() {
        return Err(refuse(out, "exists and is not a directory".into()));
    }
    let entries: Vec<String> = std::fs::read_dir(out)
        .map_err(|e| Error::io(out, e))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if !entries.is_empty() && !entries.iter().any(|e| e == MARKER) {
        let mut shown: Vec<&str> = entries.iter().map(String::as_str).take(5).collect();
        shown.sort_unstable();
        return Err(refuse(
            out,
            format!(
                "holds {} entries that no bbr-dem run wrote ({}{}); move them or choose another directory",
                entries.len(),
                shown.join(", "),
                if entries.len() > 5 { ", ..." } else { "" }
            ),
        ));
    }
    Ok(())
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        forget_at_interrupt(&self.staging);
        if self.discard_on_drop {
            let _ = std::fs::remove_dir_all(&self.staging);
        } else {
            eprintln!("{}", self.kept_note());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_or_foreign_directory_is_refused_before_work() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("f");
        std::fs::write(&file, "x").unwrap();
        assert_eq!(OutDir::prepare(&file).unwrap_err().field(), Some("out"));
        let foreign = tmp.path().join("d");
        std::fs::create_dir(&foreign).unwrap();
        std::fs::write(foreign.join("thesis.tex"), "x").unwrap();
        let e = OutDir::prepare(&foreign).unwrap_err();
        assert!(e.to_string().contains("thesis.tex"), "{e}");
    }

    #[test]
    fn a_rerun_replaces_the_earlier_run_as_a_whole() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let first = OutDir::prepare(&out).unwrap();
        std::fs::write(first.path().join("beam.vtk"), "old").unwrap();
        assert!(first.commit().unwrap().is_none());
        let second = OutDir::prepare(&out).unwrap();
        std::fs::write(second.path().join("result.json"), "new").unwrap();
        // Until the second run is done, the first is there, whole.
        assert!(out.join("beam.vtk").exists());
        assert!(!out.join("result.json").exists());
        assert!(second.commit().unwrap().is_some());
        assert!(
            !out.join("beam.vtk").exists(),
            "a file of the earlier run is left"
        );
        assert!(out.join("result.json").exists());
        // Nothing but `out` is left in the parent.
        let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
        assert_eq!(left.len(), 1);
    }

    #[test]
    fn an_interrupted_run_leaves_the_earlier_one_untouched() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let first = OutDir::prepare(&out).unwrap();
        std::fs::write(first.path().join("report.md"), "PASS").unwrap();
        first.commit().unwrap();
        {
            let second = OutDir::prepare(&out).unwrap();
            std::fs::write(second.path().join("report.json"), "{partial").unwrap();
            // Dropped without commit: the command failed or was stopped.
        }
        assert_eq!(
            std::fs::read_to_string(out.join("report.md")).unwrap(),
            "PASS"
        );
        assert!(!out.join("report.json").exists());
    }
}
