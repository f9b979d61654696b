//! Running a suite once per fault: the wrappers written, `bbr-dem crosscheck` started with the
//! engines' executable overrides pointing at them, its report read back and every cell judged.
//! The untouched run comes first, through the same wrappers: it is the baseline every fault is
//! measured from and it gives the thresholds that sizes in `thr` are multiples of.

use super::fault::FaultSpec;
use super::outcome::{blind_terms, cell, FaultRow, Inputs, MutationReport};
use super::plant::{wrapper_script, Family};
use super::predict::effect;
use crate::crosscheck::reference::engines_to_run;
use crate::crosscheck::suite::Suite;
use crate::crosscheck::{case_model, read_report, Report};
use crate::error::{Error, Result};
use crate::measure::power::Term;
use crate::model::Model;
use std::path::{Path, PathBuf};

pub struct Options {
    pub suite: PathBuf,
    /// Fault specs (`FaultSpec::parse`); "none" is run first whether listed or not.
    pub faults: Vec<String>,
    /// The outside engines to plant faults in (None: every one the suite runs).
    pub engines: Option<Vec<String>>,
    /// Only these cases of the suite (empty: all).
    pub cases: Vec<String>,
    /// Where each fault's suite run and the table go.
    pub out: PathBuf,
    /// The bbr-dem executable that runs the suites and stands behind the wrappers.
    pub exe: PathBuf,
    pub jobs: usize,
}

/// The outside engines of `suite` that a fault can be planted in, restricted to `wanted`.
fn families(suite: &Suite, models: &[Model], wanted: &Option<Vec<String>>) -> Result<Vec<Family>> {
    let mut present = Vec::new();
    for (c, m) in suite.cases.iter().zip(models) {
        for e in engines_to_run(c, m.bond_model) {
            if let Some(f) = Family::of_engine(&e) {
                if !present.contains(&f) {
                    present.push(f);
                }
            }
        }
    }
    let Some(wanted) = wanted else {
        return Ok(present);
    };
    let names: Vec<&str> = present.iter().map(|f| f.engine()).collect();
    wanted
        .iter()
        .map(|w| {
            Family::of_engine(w)
                .filter(|f| present.contains(f))
                .ok_or_else(|| {
                    Error::input(
                        "mutate",
                        "engines",
                        format!(
                            "\"{w}\" is not an outside engine of this suite (accepted: {})",
                            crate::names::accepted_list(&names)
                        ),
                    )
                })
        })
        .collect()
}

/// The smallest threshold of `term` for `engine` over the untouched report's cases.
fn threshold(base: &Report, engine: &str, term: Term) -> Option<f64> {
    base.cases
        .iter()
        .filter_map(|c| c.power.as_ref())
        .flat_map(|p| p.engines.iter().filter(|e| e.engine == engine))
        .flat_map(|e| e.terms.iter().filter(|t| t.term == term))
        .filter_map(|t| t.threshold)
        .min_by(f64::total_cmp)
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

/// Runs the suite with `wrapped` engines behind wrappers planting their fault; returns its
/// report (None when it wrote none).
fn run_suite_with(
    opts: &Options,
    dir: &Path,
    wrapped: &[(Family, super::Fault, PathBuf)],
) -> Result<Option<Report>> {
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(io(dir))?;
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut cmd = std::process::Command::new(&opts.exe);
    let report_dir = dir.join("report");
    cmd.arg("crosscheck")
        .arg(&opts.suite)
        .arg("--out")
        .arg(&report_dir)
        .arg("--keep")
        .arg("--jobs")
        .arg(opts.jobs.to_string());
    for case in &opts.cases {
        cmd.arg("--case").arg(case);
    }
    for (family, fault, real) in wrapped {
        let bin = dir.join("bin").join(family.engine());
        std::fs::create_dir_all(&bin).map_err(io(&bin))?;
        let path = bin.join(family.program());
        std::fs::write(&path, wrapper_script(&opts.exe, *family, fault, real))
            .map_err(io(&path))?;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755))
            .map_err(io(&path))?;
        cmd.env(family.env(), &path);
    }
    let log_path = dir.join("crosscheck.log");
    let log = std::fs::File::create(&log_path).map_err(io(&log_path))?;
    let err = log.try_clone().map_err(io(&log_path))?;
    cmd.stdout(log)
        .stderr(err)
        .stdin(std::process::Stdio::null());
    // The suite dies with this command.
    // SAFETY: prctl has no preconditions; the closure touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    cmd.status()
        .map_err(|e| Error::Other(format!("cannot start {}: {e}", opts.exe.display())))?;
    let json = report_dir.join("report.json");
    json.is_file().then(|| read_report(&json)).transpose()
}

/// Runs every fault of `opts` on the suite and judges every cell.
pub fn run(opts: &Options) -> Result<MutationReport> {
    let start = std::time::Instant::now();
    let suite = Suite::load(&opts.suite)?.only(&opts.cases)?;
    let mut specs = Vec::new();
    for f in &opts.faults {
        let spec = FaultSpec::parse(f).map_err(|why| Error::input("mutate", "faults", why))?;
        specs.push((f.trim().to_string(), spec));
    }
    specs.retain(|(_, s)| *s != FaultSpec::None);
    specs.insert(0, ("none".to_string(), FaultSpec::None));
    let models = suite
        .cases
        .iter()
        .map(case_model)
        .collect::<Result<Vec<Model>>>()?;
    let families = families(&suite, &models, &opts.engines)?;
    if families.is_empty() {
        return Err(Error::input(
            "mutate",
            "suite",
            "the suite runs no outside engine (accepted: a suite naming lammps, liggghts, yade \
             or esys)",
        ));
    }
    let reals = families
        .iter()
        .map(|f| {
            let real = f
                .real_program()
                .map(|p| std::fs::canonicalize(&p).unwrap_or(p));
            real.map_err(|why| {
                Error::input(
                    "mutate",
                    "engines",
                    format!("{why} (leave it out with --engines)"),
                )
            })
        })
        .collect::<Result<Vec<PathBuf>>>()?;
    std::fs::create_dir_all(&opts.out).map_err(io(&opts.out))?;
    // The wrappers are named by absolute paths: the engines run them from their run directories.
    let out = std::fs::canonicalize(&opts.out).map_err(io(&opts.out))?;
    let suite_path = std::fs::canonicalize(&opts.suite).map_err(io(&opts.suite))?;
    let opts = &Options {
        suite: suite_path,
        faults: opts.faults.clone(),
        engines: opts.engines.clone(),
        cases: opts.cases.clone(),
        out,
        exe: opts.exe.clone(),
        jobs: opts.jobs,
    };
    let mut rows = Vec::new();
    let mut base: Option<Report> = None;
    for (k, (text, spec)) in specs.iter().enumerate() {
        let dir = opts
            .out
            .join(format!("{k:02}-{}", crate::names::path_component(text)));
        let faults: Vec<Option<super::Fault>> = families
            .iter()
            .map(|f| spec.resolve(|t| base.as_ref().and_then(|b| threshold(b, f.engine(), t))))
            .collect();
        let wrapped: Vec<(Family, super::Fault, PathBuf)> = families
            .iter()
            .zip(&faults)
            .zip(&reals)
            .filter_map(|((f, fault), real)| Some((*f, fault.clone()?, real.clone())))
            .collect();
        let t0 = std::time::Instant::now();
        let report = run_suite_with(opts, &dir, &wrapped)?;
        let mut cells = Vec::new();
        let reference = if k == 0 {
            report.as_ref()
        } else {
            base.as_ref()
        };
        if let Some(reference) = reference {
            for (ci, cr) in reference.cases.iter().enumerate() {
                let model = &models[ci];
                for (fi, family) in families.iter().enumerate() {
                    let in_case = cr.records.iter().any(|r| {
                        r.engine == family.engine()
                            && r.status != crate::crosscheck::record::RunStatus::NotApplicable
                    });
                    if !in_case {
                        continue;
                    }
                    let effect = match &faults[fi] {
                        Some(f) => effect(f, *family, model)?,
                        None => super::predict::Effect::NotApplicable(String::new()),
                    };
                    let run = report
                        .as_ref()
                        .and_then(|r| r.cases.iter().find(|c| c.case.id == cr.case.id));
                    cells.push(cell(&Inputs {
                        fault: faults[fi].as_ref(),
                        family: *family,
                        effect: &effect,
                        base: cr,
                        run,
                        particles: model.particles.len(),
                    }));
                }
            }
        }
        eprintln!(
            "bbr-dem mutate: [{}/{}] {text}: {} ({:.0} s)",
            k + 1,
            specs.len(),
            match &report {
                Some(r) if r.passed => "suite PASS",
                Some(_) => "suite FAIL",
                None => "no report",
            },
            t0.elapsed().as_secs_f64()
        );
        rows.push(FaultRow {
            spec: text.clone(),
            cells,
            dir: dir.display().to_string(),
        });
        if k == 0 {
            if report.is_none() {
                return Err(Error::Other(format!(
                    "the untouched run wrote no report; see {}",
                    dir.join("crosscheck.log").display()
                )));
            }
            base = report;
        }
    }
    let mut rep = MutationReport {
        suite: suite.name.clone(),
        engines: families.iter().map(|f| f.engine().to_string()).collect(),
        faults: rows,
        blind: base.as_ref().map(blind_terms).unwrap_or_default(),
        passed: false,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    rep.refresh();
    Ok(rep)
}
