//! The output directory of a command (`--out`): checked and made before any work, written as a
//! hidden sibling and renamed into place when the command is done, so that `--out` always holds
//! one whole run: the previous one until the new one is complete, never a mix of both.
//!
//! A directory bbr-dem wrote carries a marker file ([`MARKER`]); a re-run replaces such a
//! directory as a whole. A non-empty directory without the marker (someone else's files) is
//! refused before any work, with its entries named.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The file that marks a directory as one bbr-dem run (it holds the command line).
pub const MARKER: &str = ".bbr-dem-run";

/// An output directory being written.
#[derive(Debug)]
pub struct OutDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
    /// Remove the staging directory when dropped uncommitted (an error before any result).
    discard_on_drop: bool,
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

impl OutDir {
    /// Checks `out` and makes the staging directory next to it, before any work: an existing
    /// file, a directory of foreign files or an unwritable parent is refused here.
    pub fn prepare(out: &Path) -> Result<OutDir> {
        if out.as_os_str().is_empty() {
            return Err(refuse(out, "empty path".into()));
        }
        if let Ok(meta) = std::fs::symlink_metadata(out) {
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
        std::fs::create_dir_all(&parent)
            .map_err(|e| refuse(out, format!("cannot create its parent: {e}")))?;
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        }
        std::fs::create_dir(&staging)
            .map_err(|e| refuse(out, format!("cannot write next to it: {e}")))?;
        let command: Vec<String> = std::env::args().collect();
        let marker = staging.join(MARKER);
        std::fs::write(&marker, format!("{}\n", command.join(" ")))
            .map_err(|e| refuse(out, format!("cannot write next to it: {e}")))?;
        Ok(OutDir {
            target: out.to_path_buf(),
            staging,
            committed: false,
            discard_on_drop: true,
        })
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
    /// [`commit`](Self::commit): for commands whose partial results are worth keeping.
    pub fn keep_partial(&mut self) {
        self.discard_on_drop = false;
    }

    /// `text` with the staging path replaced by the target path (for paths written into files).
    pub fn final_text(&self, text: &str) -> String {
        let (s, t) = (
            self.staging.display().to_string(),
            self.target.display().to_string(),
        );
        text.replace(&s, &t)
    }

    /// Moves the finished run into place; an earlier run there is removed as a whole. Returns a
    /// note for the user when an earlier run was replaced.
    pub fn commit(mut self) -> Result<Option<String>> {
        let mut note = None;
        let old = self.staging.with_file_name(format!(
            ".{}.old-{}",
            self.target
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            std::process::id()
        ));
        if self.target.exists() {
            let what = std::fs::read_to_string(self.target.join(MARKER)).unwrap_or_default();
            std::fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
            note = Some(format!(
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
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
        }
        Ok(note)
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        if self.discard_on_drop {
            let _ = std::fs::remove_dir_all(&self.staging);
        } else {
            eprintln!(
                "partial results kept in {} ({} is unchanged)",
                self.staging.display(),
                self.target.display()
            );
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
