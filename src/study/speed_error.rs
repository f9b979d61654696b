//! `study speed-error`: wall time, peak memory and error of every engine and setting of a suite,
//! each run as a child `bbr-dem run` process, against the family's finest exact answer and
//! against beam theory; a table (CSV, JSON, markdown) and a time-against-error SVG per family
//! with the Pareto front marked.
//!
//! Error measures (relative, absolute value):
//! - `error_vs_reference`: S of Eq. 14 against S of the exact static solve of the same kinematics
//!   at the finest resolution (native-newton for the geometrically exact engines, so that at full
//!   load the error is the engine's convergence and not the geometric effect; the small-strain
//!   solve for the small-strain ones, or where the family has no native-newton run). S divides
//!   out the beam's dimensions, which differ between resolutions (12.5 x 6.5 mm do not divide into
//!   2 mm balls), so this is the error of reading the paper beam's S from this run;
//! - `error_vs_exact_same_r`: the same against that static solve at this run's own resolution
//!   (the solver's own error, without the discretisation's); `reference_engine` names it;
//! - `error_vs_theory`: midspan deflection against Timoshenko with the lattice's discrete
//!   section and bond bending (`theory::Theory::timoshenko_discrete_m`).

use super::child;
use super::suite::{CaseSpec, Family, Suite};
use crate::engine;
use crate::error::{Error, Result};
use crate::model::spec::Scene;
use crate::report::plot::{Chart, Mark};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Errors below this are drawn at it on the log axis (the exact solves agree to round-off).
pub const PLOT_FLOOR: f64 = 1e-12;

/// A run is killed this long after its own time limit (the engines stop themselves at it).
const KILL_GRACE_S: f64 = 60.0;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    pub id: String,
    pub family: String,
    pub engine: String,
    pub label: String,
    pub radius_mm: f64,
    pub particles: usize,
    pub full_model: bool,
    /// ok | not converged | failed | killed | skipped
    pub status: String,
    pub reason: String,
    /// Child process wall time, spawn to exit (s).
    pub wall_s: Option<f64>,
    /// The engine's own wall time from result.json (s).
    pub engine_wall_s: Option<f64>,
    pub peak_rss_mib: Option<f64>,
    pub steps: Option<u64>,
    pub residual: Option<f64>,
    pub deflection_m: Option<f64>,
    pub stiffness_eq14_pa: Option<f64>,
    pub error_vs_reference: Option<f64>,
    pub error_vs_exact_same_r: Option<f64>,
    /// The static solve the two errors above are against (`reference_for`).
    #[serde(default)]
    pub reference_engine: String,
    pub error_vs_theory: Option<f64>,
    /// On the family's Pareto front of (wall_s, error_vs_reference).
    pub pareto: bool,
    pub time_limit_s: f64,
    /// A native static solve (small strain or geometrically exact) with the default settings and
    /// the reduced model: the reference of its kinematics at its R.
    pub exact_default: bool,
}

impl Row {
    fn has_answer(&self) -> bool {
        self.status == "ok" || self.status == "not converged"
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    pub suite: String,
    /// This process's own peak resident set (MiB): a child's figure cannot be below it (a
    /// spawned process starts from its parent's high-water mark).
    pub study_peak_rss_mib: f64,
    pub description: String,
    pub command: String,
    pub host_threads: usize,
    pub families: Vec<Family>,
    pub left_out: Vec<String>,
    pub rows: Vec<Row>,
}

pub struct StudyOptions {
    pub out: PathBuf,
    /// The bbr-dem executable each case runs.
    pub exe: PathBuf,
    /// `--threads` for every child (None: all cores).
    pub threads: Option<usize>,
    pub command: String,
    /// Run only cases whose id contains this.
    pub only: Option<String>,
}

fn case_id(cs: &CaseSpec, radius_mm: f64) -> String {
    let mut id = format!("{}_{}_r{}mm", cs.family, cs.engine, radius_mm);
    for (k, v) in &cs.settings {
        id.push_str(&format!("_{k}-{v}"));
    }
    if cs.full_model {
        id.push_str("_full");
    }
    crate::names::path_component(&id)
}

/// Runs every case of `suite`; writes the report files after each run.
pub fn run_suite(suite: &Suite, opts: &StudyOptions) -> Result<Report> {
    std::fs::create_dir_all(opts.out.join("cases")).map_err(|e| Error::io(&opts.out, e))?;
    let mut rep = Report {
        suite: suite.name.clone(),
        study_peak_rss_mib: 0.0,
        description: suite.description.clone(),
        command: opts.command.clone(),
        host_threads: std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        families: suite.families.clone(),
        left_out: suite
            .cases
            .iter()
            .filter_map(|cs| {
                cs.left_out
                    .as_ref()
                    .map(|w| format!("{} {} ({}): {w}", cs.family, cs.engine, cs.label))
            })
            .collect(),
        rows: Vec::new(),
    };
    let runs: Vec<(&CaseSpec, f64)> = suite
        .cases
        .iter()
        .flat_map(|cs| cs.radii_mm.iter().map(move |&r| (cs, r)))
        .filter(|(cs, r)| {
            opts.only
                .as_ref()
                .is_none_or(|o| case_id(cs, *r).contains(o.as_str()))
        })
        .collect();
    for (k, (cs, radius_mm)) in runs.iter().enumerate() {
        let fam = suite
            .families
            .iter()
            .find(|f| f.id == cs.family)
            .expect("validated family");
        let res = fam
            .resolutions
            .iter()
            .find(|r| r.radius_mm == *radius_mm)
            .expect("validated radius");
        // Only the scene here, never the model: a child's peak memory (wait4's ru_maxrss) starts
        // from this process's high-water mark, so this one must stay small.
        let particles = Scene::load(&res.scene)?.lattice.particle_count();
        let id = case_id(cs, *radius_mm);
        eprint!("[{}/{}] {id} ({particles} balls) ... ", k + 1, runs.len());
        let row = run_one(
            cs,
            &id,
            res.scene.as_path(),
            *radius_mm,
            fam.load_scale,
            particles,
            opts,
        )?;
        eprintln!(
            "{}{}",
            row.status,
            row.wall_s
                .map(|w| format!(", {w:.2} s"))
                .unwrap_or_default()
        );
        rep.rows.push(row);
        rep.study_peak_rss_mib = own_peak_rss_mib();
        finish(&mut rep);
        write_all(&opts.out, &rep)?;
    }
    Ok(rep)
}

fn run_one(
    cs: &CaseSpec,
    id: &str,
    scene: &Path,
    radius_mm: f64,
    load_scale: f64,
    particles: usize,
    opts: &StudyOptions,
) -> Result<Row> {
    let mut row = Row {
        id: id.to_string(),
        family: cs.family.clone(),
        engine: cs.engine.clone(),
        label: cs.label.clone(),
        radius_mm,
        particles,
        full_model: cs.full_model,
        status: String::new(),
        reason: String::new(),
        wall_s: None,
        engine_wall_s: None,
        peak_rss_mib: None,
        steps: None,
        residual: None,
        deflection_m: None,
        stiffness_eq14_pa: None,
        error_vs_reference: None,
        error_vs_exact_same_r: None,
        reference_engine: String::new(),
        error_vs_theory: None,
        pareto: false,
        time_limit_s: cs.time_limit_s,
        exact_default: cs.is_reference_solver(),
    };
    engine::by_name(&cs.engine)?;
    // The child's --out must be new or empty: it is its own run (the log sits beside it).
    let dir = opts.out.join("cases").join(id);
    let mut cmd = Command::new(&opts.exe);
    if let Some(t) = opts.threads {
        cmd.arg("--threads").arg(t.to_string());
    }
    cmd.arg("run")
        .arg(scene)
        .arg("--engine")
        .arg(&cs.engine)
        .arg("--out")
        .arg(&dir)
        .arg("--no-fields")
        .arg("--time-limit")
        .arg(cs.time_limit_s.to_string())
        .arg("--mpi")
        .arg(cs.mpi_ranks.to_string())
        .arg("--load-scale")
        .arg(load_scale.to_string());
    if cs.full_model {
        cmd.arg("--full-model");
    }
    for (k, v) in &cs.settings {
        cmd.arg("--set").arg(format!("{k}={v}"));
    }
    let log = opts.out.join("cases").join(format!("{id}.log.txt"));
    let ran = child::run(cmd, &log, cs.time_limit_s + KILL_GRACE_S)
        .map_err(|e| Error::io(&opts.exe, e))?;
    row.wall_s = Some(ran.wall_s);
    row.peak_rss_mib = Some(ran.peak_rss_mib);
    let log_text = std::fs::read_to_string(&log).unwrap_or_default();
    if ran.killed {
        row.status = "killed".into();
        row.reason = format!(
            "still running {KILL_GRACE_S} s past its time limit of {} s; log: {}",
            cs.time_limit_s,
            log.display()
        );
        return Ok(row);
    }
    // A run that did not converge still writes its result (marked); it is read below.
    if ran.exit_code != Some(0) && ran.exit_code != Some(crate::result::EXIT_NOT_CONVERGED) {
        let last = log_text
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("(no output)")
            .trim()
            .to_string();
        if log_text.contains("is not installed") {
            row.status = "skipped".into();
            row.reason = format!("engine missing: {last}");
        } else if let Some(why) = last.split_once("cannot run this scene: ") {
            row.status = "skipped".into();
            row.reason = format!("not applicable: {}", why.1);
        } else {
            row.status = "failed".into();
            row.reason = format!("{last} (log: {})", log.display());
        }
        return Ok(row);
    }
    let path = dir.join("result.json");
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Input {
        file: path.display().to_string(),
        field: "(json)".into(),
        message: e.to_string(),
    })?;
    let f = |p: &str| v.pointer(p).and_then(|x| x.as_f64());
    row.engine_wall_s = f("/wall_time_s");
    row.deflection_m = f("/deflection_m");
    row.stiffness_eq14_pa = f("/stiffness_eq14_pa");
    row.residual = f("/convergence/residual");
    row.steps = v.pointer("/convergence/steps").and_then(|x| x.as_u64());
    row.error_vs_theory = f("/errors/deflection_vs_timoshenko_discrete").map(f64::abs);
    let converged = v
        .pointer("/convergence/converged")
        .and_then(|x| x.as_bool())
        .unwrap_or(false);
    if converged {
        row.status = "ok".into();
    } else {
        row.status = "not converged".into();
        row.reason = v
            .pointer("/convergence/criterion")
            .and_then(|x| x.as_str())
            .unwrap_or("")
            .to_string();
    }
    Ok(row)
}

fn own_peak_rss_mib() -> f64 {
    // SAFETY: getrusage fills a plain struct for this process.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    usage.ru_maxrss as f64 / 1024.0
}

/// The static solve a row's errors are measured against: the native static solve of the row
/// engine's own kinematics (native-newton for the geometrically exact engines, the small-strain
/// solve for the small-strain ones) where the family ran it at `radius_mm`, else the small-strain
/// solve. Returns its engine name and S (Eq. 14).
fn reference_for<'a>(
    exact: &'a [(String, f64, String, f64)],
    family: &str,
    radius_mm: f64,
    engine_name: &str,
) -> Option<(&'a str, f64)> {
    let at = |name: &str| {
        exact
            .iter()
            .find(|(f, r, e, _)| f == family && *r == radius_mm && e == name)
            .map(|(_, _, e, s)| (e.as_str(), *s))
    };
    let own = engine::capabilities(engine_name)
        .and_then(|c| engine::static_reference(c.kinematics))
        .and_then(|c| at(c.name));
    own.or_else(|| at(engine::small_strain_reference().name))
}

/// Fills the errors against the exact answers and marks the Pareto fronts.
pub fn finish(rep: &mut Report) {
    let exact: Vec<(String, f64, String, f64)> = rep
        .rows
        .iter()
        .filter(|r| r.exact_default && r.status == "ok")
        .filter_map(|r| {
            Some((
                r.family.clone(),
                r.radius_mm,
                r.engine.clone(),
                r.stiffness_eq14_pa?,
            ))
        })
        .collect();
    for fam in &rep.families {
        let finest = fam.finest().radius_mm;
        for row in rep.rows.iter_mut().filter(|r| r.family == fam.id) {
            let Some(s) = row.stiffness_eq14_pa.filter(|_| row.has_answer()) else {
                continue;
            };
            let same_r = reference_for(&exact, &fam.id, row.radius_mm, &row.engine);
            row.reference_engine = same_r.map(|r| r.0.to_string()).unwrap_or_default();
            row.error_vs_reference = reference_for(&exact, &fam.id, finest, &row.engine)
                .map(|(_, s_ref)| (s / s_ref - 1.0).abs());
            row.error_vs_exact_same_r = same_r.map(|(_, s_ref)| (s / s_ref - 1.0).abs());
        }
        let points: Vec<(usize, f64, f64)> = rep
            .rows
            .iter()
            .enumerate()
            .filter(|(_, r)| r.family == fam.id && r.status == "ok")
            .filter_map(|(k, r)| Some((k, r.wall_s?, r.error_vs_reference?)))
            .collect();
        let front = pareto_front(&points.iter().map(|p| (p.1, p.2)).collect::<Vec<_>>());
        for (k, on) in points.iter().zip(front) {
            rep.rows[k.0].pareto = on;
        }
    }
}

/// For each (cost, error) point, whether no other point is at least as good in both and better
/// in one.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    points
        .iter()
        .map(|&(t, e)| {
            !points
                .iter()
                .any(|&(t2, e2)| t2 <= t && e2 <= e && (t2 < t || e2 < e))
        })
        .collect()
}

/// Reads a report written by `write_all` (to redraw it with `--replot`).
pub fn read_report(path: &Path) -> Result<Report> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::Input {
        file: path.display().to_string(),
        field: "(json)".into(),
        message: e.to_string(),
    })
}

pub fn write_all(dir: &Path, rep: &Report) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::report::output::write_json(&dir.join("speed_error.json"), rep)?;
    let path = dir.join("speed_error.csv");
    let mut w = csv::Writer::from_path(&path)
        .map_err(|e| Error::io(&path, std::io::Error::other(e.to_string())))?;
    for r in &rep.rows {
        w.serialize(r)
            .map_err(|e| Error::io(&path, std::io::Error::other(e.to_string())))?;
    }
    w.flush().map_err(|e| Error::io(&path, e))?;
    let md = dir.join("speed_error.md");
    std::fs::write(&md, markdown(rep)).map_err(|e| Error::io(&md, e))?;
    for fam in &rep.families {
        let svg = dir.join(crate::names::path_component(&format!(
            "speed_error_{}.svg",
            fam.id
        )));
        let c = chart(rep, fam);
        // Until the reference and one other run are in, there is nothing to draw.
        if c.series.iter().any(|s| !s.points.is_empty()) {
            c.write_svg(&svg)?;
        }
    }
    Ok(())
}

/// Time against error for one family: a line per engine, the Pareto front dashed.
pub fn chart(rep: &Report, fam: &Family) -> Chart {
    let mut chart = Chart::new(
        &format!(
            "{}: wall time against error of S (Eq. 14), reference exact R = {} mm",
            fam.id,
            fam.finest().radius_mm
        ),
        "wall time per run, process (s)",
        &format!("|S / S_reference - 1| (drawn at >= {PLOT_FLOOR:e})"),
    )
    .log_x()
    .log_y()
    .legend_lower_left();
    let ok: Vec<&Row> = rep
        .rows
        .iter()
        .filter(|r| r.family == fam.id && r.status == "ok")
        .collect();
    let point = |r: &Row| -> Option<(f64, f64)> {
        Some((r.wall_s?, r.error_vs_reference?.max(PLOT_FLOOR)))
    };
    // One line per engine; the full model of the exact solve is a line of its own, since it is
    // the same answer at another cost.
    for eng in crate::crosscheck::suite::SUITE_ENGINES {
        for full in [false, true] {
            let mut pts: Vec<(f64, f64)> = ok
                .iter()
                .filter(|r| r.engine == *eng && r.full_model == full)
                .filter_map(|r| point(r))
                .collect();
            if pts.is_empty() {
                continue;
            }
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let label = if full {
                format!("{eng} --full-model")
            } else {
                eng.to_string()
            };
            chart = chart.series(&label, pts, Mark::LineAndPoints);
        }
    }
    let mut front: Vec<(f64, f64)> = ok
        .iter()
        .filter(|r| r.pareto)
        .filter_map(|r| point(r))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    if !front.is_empty() {
        chart = chart.series("Pareto front", front, Mark::DashedLine);
    }
    chart
}

fn fmt(v: Option<f64>, p: usize) -> String {
    match v {
        Some(x) => format!("{x:.p$e}"),
        None => "-".into(),
    }
}

pub fn markdown(rep: &Report) -> String {
    let mut s = format!(
        "# Speed against error: {}\n\n{}\n\nCommand: `{}` ({} hardware threads). Errors are relative \
         (absolute values): S (Eq. 14) against the exact static solve of the run's own kinematics \
         (native-newton for the geometrically exact engines where the family runs it, else the small-strain \
         solve; column `exact solve`) at the finest resolution and at the run's own resolution, and the midspan deflection against Timoshenko with the discrete section. \
         Wall time is the child process's, spawn to exit; memory its peak resident set (or its largest \
         descendant's; the study process's own {:.0} MiB is the floor of that figure). `*` marks the Pareto \
         front of each family (no other run is both faster and more accurate).\n",
        rep.suite,
        rep.description,
        rep.command,
        rep.host_threads,
        rep.study_peak_rss_mib
    );
    for fam in &rep.families {
        s += &format!(
            "\n## {}\n\n{} Load: {} x the scene's.\n\n| engine | settings | R (mm) | balls | status | wall (s) | peak mem (MiB) | steps | residual | S (Pa) | err vs finest exact | err vs exact same R | exact solve | err vs theory | front |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
            fam.id, fam.description, fam.load_scale
        );
        for r in rep.rows.iter().filter(|r| r.family == fam.id) {
            let settings = match (r.label.as_str(), r.full_model) {
                ("", false) => "default".to_string(),
                ("", true) => "--full-model".to_string(),
                (l, false) => l.to_string(),
                (l, true) => format!("{l}, --full-model"),
            };
            s += &format!(
                "| {} | {} | {} | {} | {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.engine,
                settings,
                r.radius_mm,
                r.particles,
                r.status,
                if r.reason.is_empty() || r.status == "ok" {
                    String::new()
                } else {
                    format!(": {}", r.reason)
                },
                r.wall_s.map(|w| format!("{w:.2}")).unwrap_or("-".into()),
                r.peak_rss_mib
                    .map(|m| format!("{m:.0}"))
                    .unwrap_or("-".into()),
                r.steps.map(|n| n.to_string()).unwrap_or("-".into()),
                fmt(r.residual, 1),
                fmt(r.stiffness_eq14_pa, 5),
                fmt(r.error_vs_reference, 2),
                fmt(r.error_vs_exact_same_r, 2),
                if r.reference_engine.is_empty() {
                    "-"
                } else {
                    r.reference_engine.as_str()
                },
                fmt(r.error_vs_theory, 2),
                if r.pareto { "*" } else { "" }
            );
        }
    }
    if !rep.left_out.is_empty() {
        s += "\n## Left out\n\n";
        for l in &rep.left_out {
            s += &format!("- {l}\n");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_keeps_only_undominated_points() {
        // (1, 1e-3) and (10, 1e-9) trade time for error; (5, 1e-3) is slower for the same error,
        // (20, 1e-6) slower and worse than (10, 1e-9).
        let front = pareto_front(&[(1.0, 1e-3), (5.0, 1e-3), (10.0, 1e-9), (20.0, 1e-6)]);
        assert_eq!(front, vec![true, false, true, false]);
    }

    #[test]
    fn equal_points_are_both_on_the_front() {
        assert_eq!(pareto_front(&[(1.0, 1.0), (1.0, 1.0)]), vec![true, true]);
    }
}
