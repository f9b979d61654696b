//! The wrapper's work (`bbr-dem plant`): named by an engine's executable override, it edits the
//! run directory the code is about to read, runs the real code, edits what the code wrote when
//! the fault is in its answer, and leaves a log (`mutation.json`) of what it planted. Nothing in
//! bbr-dem's engines knows it is there: the engine runs an executable, as always.

use super::log::{Log, Skip};
use super::{esys, lammps_family, yade, Fault};
use crate::engine::external;
use serde::{Deserialize, Serialize};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// The outside engines whose inputs a fault can be planted in, one row per family of files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    Lammps,
    Liggghts,
    Yade,
    Esys,
}

impl Family {
    pub const ALL: [Family; 4] = [Family::Lammps, Family::Liggghts, Family::Yade, Family::Esys];

    /// The engine's registry name.
    pub fn engine(self) -> &'static str {
        match self {
            Family::Lammps => crate::engine::lammps::ENGINE_NAME,
            Family::Liggghts => crate::engine::liggghts::ENGINE_NAME,
            Family::Yade => "yade",
            Family::Esys => "esys",
        }
    }

    pub fn of_engine(engine: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|f| f.engine() == engine)
    }

    /// The executable override the wrapper is named by: the code itself, or for ESyS the mpirun
    /// that starts its ranks (the files must be edited once, not once per rank).
    pub fn env(self) -> &'static str {
        match self {
            Family::Lammps => crate::engine::lammps::EXECUTABLE_ENV,
            Family::Liggghts => crate::engine::liggghts::EXECUTABLE_ENV,
            Family::Yade => crate::engine::yade::PYTHON_ENV,
            Family::Esys => crate::engine::esys::MPIRUN_ENV,
        }
    }

    /// The wrapper's file name: the real program's, so that a check on the name (mpirun gets a
    /// loopback-only network) sees the same name.
    pub fn program(self) -> &'static str {
        match self {
            Family::Lammps => "lmp",
            Family::Liggghts => "liggghts",
            Family::Yade => "python3",
            Family::Esys => "mpirun",
        }
    }

    /// The real program: the override's value when it is set, else what the engine would find.
    pub fn real_program(self) -> Result<PathBuf, String> {
        if let Some(v) = std::env::var_os(self.env()).filter(|v| !v.is_empty()) {
            return Ok(PathBuf::from(v));
        }
        match self {
            Family::Yade => Ok(PathBuf::from(crate::engine::yade::DEFAULT_PYTHON)),
            _ => external::on_path(self.program()).ok_or_else(|| {
                format!(
                    "{} is not installed (no `{}` on PATH, {} unset)",
                    self.engine(),
                    self.program(),
                    self.env()
                )
            }),
        }
    }

    /// Whether bbr-dem computes this engine's bond forces from its displacements with the
    /// Model's own stiffness (ESyS writes forces to 6 digits only), instead of reading the code's.
    pub fn forces_from_displacements(self) -> bool {
        self == Family::Esys
    }

    /// Whether the code takes rest lengths from bond types, so that a moved initial position
    /// cannot change its static answer.
    pub fn rest_lengths_from_types(self) -> bool {
        matches!(self, Family::Lammps | Family::Liggghts)
    }

    fn before(self, fault: &Fault, dir: &Path, log: &mut Log) -> Result<(), Skip> {
        match self {
            Family::Lammps | Family::Liggghts => lammps_family::before(fault, dir, log),
            Family::Yade => yade::before(fault, dir, log),
            Family::Esys => esys::before(fault, dir, log),
        }
    }

    fn edits_outputs(self, fault: &Fault, log: &Log) -> bool {
        match self {
            Family::Lammps | Family::Liggghts => lammps_family::edits_outputs(fault, log),
            Family::Yade | Family::Esys => matches!(fault, Fault::Displacements { .. }),
        }
    }

    fn after(self, fault: &Fault, dir: &Path, log: &mut Log) -> Result<(), String> {
        match self {
            Family::Lammps | Family::Liggghts => lammps_family::after(fault, dir, log),
            Family::Yade => yade::after(fault, dir, log),
            Family::Esys => esys::after(fault, dir, log),
        }
    }
}

/// Plants `fault` in the run directory (the current one), then runs `real` with `args` and
/// returns its exit status (128 + the signal that ended it).
pub fn run(family: Family, fault: &Fault, real: &Path, args: &[OsString]) -> i32 {
    use std::os::unix::process::CommandExt;
    let dir = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
    let mut log = Log {
        family: Some(family.engine().to_string()),
        fault: Some(fault.clone()),
        ..Log::default()
    };
    match family.before(fault, &dir, &mut log) {
        Ok(()) => log.planted = *fault != Fault::None,
        Err(Skip::NotApplicable(why)) => log.not_applicable = Some(why),
        Err(Skip::Error(why)) => log.error = Some(why),
    }
    log.write(&dir);
    let mut cmd = std::process::Command::new(real);
    cmd.args(args);
    if !(log.planted && family.edits_outputs(fault, &log)) {
        let e = cmd.exec();
        eprintln!("bbr-dem plant: cannot start {}: {e}", real.display());
        return 127;
    }
    // The code dies with its wrapper, as the wrapper dies with bbr-dem.
    // SAFETY: prctl has no preconditions; the closure touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    let status = match cmd.status() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("bbr-dem plant: cannot start {}: {e}", real.display());
            return 127;
        }
    };
    if status.success() {
        match family.after(fault, &dir, &mut log) {
            Ok(()) => log.outputs_edited = true,
            Err(why) => log.error = Some(why),
        }
        log.write(&dir);
    }
    use std::os::unix::process::ExitStatusExt;
    status
        .code()
        .unwrap_or_else(|| 128 + status.signal().unwrap_or(0))
}

/// A shell script that runs `exe plant` for `family` with `fault`, in front of `real`.
pub fn wrapper_script(exe: &Path, family: Family, fault: &Fault, real: &Path) -> String {
    let q = |s: &str| format!("'{}'", s.replace('\'', "'\\''"));
    let fault_json = serde_json::to_string(fault).unwrap_or_default();
    format!(
        "#!/bin/sh\n# Written by `bbr-dem mutate`: plants a fault in the run directory, then runs \
         the real program.\nexec {} plant --family {} --fault {} --real {} -- \"$@\"\n",
        q(&exe.display().to_string()),
        family.engine(),
        q(&fault_json),
        q(&real.display().to_string()),
    )
}
