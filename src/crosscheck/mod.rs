//! The cross-check: every scene of a suite on every engine named for it, measured by one piece of
//! Rust code, compared engine against engine and against theory, written as an agreement report.

pub mod case;
pub mod compare;
pub mod diff;
pub mod html;
pub mod junit;
pub mod mutate;
pub mod plots;
pub mod power;
pub mod provenance;
pub mod record;
pub mod reference;
pub mod report;
pub mod schedule;
pub mod suite;
pub mod summary;
pub mod tolerance;
pub mod warm;

use crate::engine::{self, RunOptions};
use crate::error::{Error, Result};
use crate::measure::sensitivity::Sensitivity;
use crate::model::spec::Scene;
use crate::model::{BondModel, Model};
use crate::theory::Theory;
use compare::{Row, Verdict};
use record::{RunRecord, RunStatus};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use suite::{Case, Suite};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseReport {
    pub case: Case,
    pub scene_name: String,
    pub bond_model: String,
    pub particles: usize,
    pub bonds: usize,
    pub load_n: f64,
    pub theory: Option<Theory>,
    /// How far an unbalanced force can move each measure: what derived tolerances are made of.
    #[serde(default)]
    pub sensitivity: Option<Sensitivity>,
    /// What a PASS rules out: the measures' sensitivities to each stiffness family and the
    /// load, and per engine held the smallest error its tolerances catch (`power`).
    #[serde(default)]
    pub power: Option<power::CasePower>,
    /// References the case's engines are held to that it does not name (run all the same).
    #[serde(default)]
    pub added_engines: Vec<String>,
    pub records: Vec<RunRecord>,
    pub rows: Vec<Row>,
    /// Whether every engine of the case has finished (rows are final).
    pub complete: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    pub suite: String,
    pub description: String,
    /// (I, N) when this report covers one shard.
    pub shard: Option<(usize, usize)>,
    /// The suite file's fingerprint (`suite::fingerprint`): shards of one suite share it.
    #[serde(default)]
    pub suite_hash: String,
    /// Every case id of the whole suite, in its order (a shard holds some of them).
    #[serde(default)]
    pub suite_cases: Vec<String>,
    /// The shards merged into this report (empty unless it is a merge).
    #[serde(default)]
    pub merged_shards: Vec<(usize, usize)>,
    pub cases: Vec<CaseReport>,
    /// Every row passed, and every case is complete.
    pub passed: bool,
    pub wall_time_s: f64,
    /// What ran the suite: one entry for a run, one per shard for a merge (empty in a report of
    /// an older bbr-dem).
    #[serde(default)]
    pub provenance: Vec<provenance::RunProvenance>,
}

impl Report {
    pub fn rows(&self) -> impl Iterator<Item = &Row> {
        self.cases.iter().flat_map(|c| c.rows.iter())
    }

    /// PASS needs every case complete, no FAIL row, and in every case at least one row held to
    /// a tolerance and passed: a case whose rows are all informational checked nothing.
    pub fn refresh_verdict(&mut self) {
        self.passed = !self.cases.is_empty()
            && self.cases.iter().all(|c| {
                c.complete
                    && c.rows.iter().all(|r| r.verdict != Verdict::Fail)
                    && c.rows.iter().any(|r| r.verdict == Verdict::Pass)
            });
    }

    /// Joins the shard reports of one suite run into the whole suite's report. Refused unless
    /// they add up to the suite: one suite file (same fingerprint), shards 1..N of one N each
    /// given once, and every case of the suite present exactly once.
    pub fn merge(parts: Vec<Report>) -> Result<Report> {
        let refuse = |why: String| Error::input("crosscheck merge", "reports", why);
        let first = parts
            .first()
            .ok_or_else(|| refuse("no reports given".into()))?;
        if first.suite_hash.is_empty() || first.suite_cases.is_empty() {
            return Err(refuse(format!(
                "report of suite \"{}\" carries no suite fingerprint or case list (written by an \
                 older bbr-dem): re-run its shards",
                first.suite
            )));
        }
        let mut out = Report {
            suite: first.suite.clone(),
            description: first.description.clone(),
            shard: None,
            suite_hash: first.suite_hash.clone(),
            suite_cases: first.suite_cases.clone(),
            merged_shards: Vec::new(),
            cases: Vec::new(),
            passed: false,
            wall_time_s: 0.0,
            provenance: Vec::new(),
        };
        let mut shard_count = None;
        for p in parts {
            if p.suite_hash != out.suite_hash || p.suite_cases != out.suite_cases {
                return Err(refuse(format!(
                    "reports of different suite files (\"{}\" {} and \"{}\" {})",
                    out.suite, out.suite_hash, p.suite, p.suite_hash
                )));
            }
            let Some((i, n)) = p.shard else {
                return Err(refuse(format!(
                    "a report of the whole suite \"{}\" (no --shard) is not a shard to merge",
                    p.suite
                )));
            };
            if *shard_count.get_or_insert(n) != n {
                return Err(refuse(format!(
                    "shards of different splits ({i}/{n} and one of /{})",
                    shard_count.unwrap_or(n)
                )));
            }
            if out.merged_shards.contains(&(i, n)) {
                return Err(refuse(format!("shard {i}/{n} is given twice")));
            }
            out.merged_shards.push((i, n));
            out.wall_time_s = out.wall_time_s.max(p.wall_time_s);
            out.provenance.extend(p.provenance);
            for c in p.cases {
                if out.cases.iter().any(|o| o.case.id == c.case.id) {
                    return Err(refuse(format!(
                        "case \"{}\" appears in two reports",
                        c.case.id
                    )));
                }
                out.cases.push(c);
            }
        }
        let n = shard_count.unwrap_or(0);
        let missing_shards: Vec<String> = (1..=n)
            .filter(|i| !out.merged_shards.contains(&(*i, n)))
            .map(|i| format!("{i}/{n}"))
            .collect();
        let missing_cases: Vec<&str> = out
            .suite_cases
            .iter()
            .filter(|id| !out.cases.iter().any(|c| &c.case.id == *id))
            .map(String::as_str)
            .collect();
        if !missing_shards.is_empty() || !missing_cases.is_empty() {
            return Err(refuse(format!(
                "the reports do not add up to suite \"{}\": shard(s) {} missing; case(s) {} missing",
                out.suite,
                if missing_shards.is_empty() { "none".into() } else { missing_shards.join(", ") },
                if missing_cases.is_empty() { "none".into() } else { missing_cases.join(", ") },
            )));
        }
        if let Some(extra) = out
            .cases
            .iter()
            .find(|c| !out.suite_cases.contains(&c.case.id))
        {
            return Err(refuse(format!(
                "case \"{}\" is not in the suite's case list",
                extra.case.id
            )));
        }
        // The suite's order, whatever order the shards came in.
        let mut cases = std::mem::take(&mut out.cases);
        let ids = &out.suite_cases;
        cases.sort_by_key(|c| ids.iter().position(|x| *x == c.case.id));
        out.cases = cases;
        out.merged_shards.sort_unstable();
        out.provenance.sort_by_key(|p| p.shard);
        out.refresh_verdict();
        Ok(out)
    }
}

pub struct CrosscheckOptions {
    /// Where the report is written while the suite runs.
    pub out: PathBuf,
    /// Where `out` will be once the suite is done (it is renamed there): paths in the final
    /// report name this directory.
    pub final_out: PathBuf,
    /// Engine runs at once.
    pub jobs: usize,
    pub shard: Option<(usize, usize)>,
    pub keep: bool,
    pub progress: bool,
}

/// Cases of a suite that belong to a shard (round robin over the case list).
pub fn shard_cases(suite: &Suite, shard: Option<(usize, usize)>) -> Vec<&Case> {
    suite
        .cases
        .iter()
        .enumerate()
        .filter(|(k, _)| shard.is_none_or(|(i, n)| k % n == i - 1))
        .map(|(_, c)| c)
        .collect()
}

/// The model a case runs: its scene with the case's load scale.
pub fn case_model(case: &Case) -> Result<Model> {
    let scene = Scene::load(&case.scene)?;
    let model = Model::from_scene(&scene)?;
    crate::model::limits::effective_load_n(
        &model,
        case.load_scale,
        &format!("case {} load_scale", case.id),
    )?;
    Ok(if case.load_scale != 1.0 {
        model.with_load_scale(case.load_scale)
    } else {
        model
    })
}

/// Runs one engine on one case; never fails: a failure becomes a record with its reason. A warm
/// start (`warm_from`) runs its source first, for this run alone.
pub fn run_engine(
    case: &Case,
    model: &Model,
    engine_name: &str,
    run_dir: Option<PathBuf>,
    keep: bool,
) -> RunRecord {
    run_engine_from(
        case,
        model,
        engine_name,
        run_dir,
        keep,
        &warm::Source::new(),
    )
}

/// [`run_engine`] with the case's shared warm-start source: the source's answer is computed by
/// the first run that needs it and reused by the others (the source's own record included).
pub fn run_engine_from(
    case: &Case,
    model: &Model,
    engine_name: &str,
    run_dir: Option<PathBuf>,
    keep: bool,
    source: &warm::Source,
) -> RunRecord {
    let bond_model = model.bond_model.name();
    if let Some(why) = case.not_applicable.get(engine_name) {
        return RunRecord::not_run(
            &case.id,
            engine_name,
            bond_model,
            RunStatus::NotApplicable,
            why.clone(),
        );
    }
    let fail =
        |msg: String| RunRecord::not_run(&case.id, engine_name, bond_model, RunStatus::Failed, msg);
    let start = warm::start_of(
        case,
        model.bond_model,
        model.is_failure_scene(),
        engine_name,
    );
    let source_answer = |name: &str, run_dir: Option<PathBuf>, keep: bool| {
        source.answer(|| run_caught(case, model, name, run_dir, keep, None).map_err(|(msg, _)| msg))
    };
    let warm_start = match &start {
        warm::Start::Source => {
            return match source_answer(engine_name, run_dir, keep) {
                Ok((result, wall)) => RunRecord::ran(&case.id, model, result, *wall),
                Err(msg) => fail(msg.clone()),
            };
        }
        warm::Start::WarmFrom(from) => match source_answer(from, None, false) {
            Ok((result, _)) => Some(engine::WarmStart::of(result)),
            Err(msg) => return fail(format!("its start, {from}'s answer, failed: {msg}")),
        },
        warm::Start::Rest | warm::Start::RestBecause(_) => None,
    };
    match run_caught(case, model, engine_name, run_dir, keep, warm_start.clone()) {
        Ok((result, wall)) => {
            let mut record = RunRecord::ran(&case.id, model, &result, wall);
            record.warm = warm_start.map(|w| warm::record_of(&w, &result, model));
            if let warm::Start::RestBecause(why) = start {
                record.cold_because = Some(why);
            }
            record
        }
        Err((msg, dir)) => {
            let mut r = fail(msg);
            r.run_dir = dir;
            r
        }
    }
}

/// Runs `engine_name` on the case's model with the case's options, from `warm_start` or at
/// rest: its answer and wall time (s), or the failure's message and kept run directory.
fn run_caught(
    case: &Case,
    model: &Model,
    engine_name: &str,
    run_dir: Option<PathBuf>,
    keep: bool,
    warm_start: Option<engine::WarmStart>,
) -> std::result::Result<(crate::result::RunResult, f64), (String, Option<String>)> {
    let eng = engine::by_name(engine_name)
        .map_err(|e| (format!("engine not available in this build: {e}"), None))?;
    eng.supports(model)
        .map_err(|why| (format!("cannot run this scene: {why}"), None))?;
    let opts = RunOptions {
        keep,
        run_dir,
        time_limit_s: case.time_limit_s,
        progress: false,
        mpi_ranks: 1,
        full_model: case.full_model,
        settings: case
            .settings
            .get(engine_name)
            .map(|m| m.clone().into_iter().collect())
            .unwrap_or_default(),
        warm_start,
    };
    let start = std::time::Instant::now();
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        engine::run(eng.as_ref(), model, &opts)
    }));
    let wall = start.elapsed().as_secs_f64();
    match outcome {
        Ok(Ok(result)) => Ok((result, wall)),
        Ok(Err(e)) => {
            let dir = match &e {
                Error::Engine {
                    run_dir: Some(d), ..
                } => Some(d.display().to_string()),
                _ => None,
            };
            Err((e.to_string(), dir))
        }
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err((format!("engine panicked: {msg}"), None))
        }
    }
}

/// The bond model a case report is of (None when its scene could not be read).
pub fn bond_model_of(cr: &CaseReport) -> Option<BondModel> {
    match cr.bond_model.as_str() {
        "parallel-bond" => Some(BondModel::ParallelBond),
        "central" => Some(BondModel::Central),
        _ => None,
    }
}

/// The engines a case runs (its own, then the references they need), then those it marks not
/// applicable.
pub fn all_engines(case: &Case, bond_model: BondModel) -> Vec<String> {
    let mut v = reference::engines_to_run(case, bond_model);
    v.extend(
        case.not_applicable
            .keys()
            .filter(|e| !v.contains(e))
            .cloned()
            .collect::<Vec<_>>(),
    );
    v
}

/// A case's report before any engine has run: its model's figures, the theory and the
/// sensitivities its derived tolerances are made of.
pub fn case_report(case: &Case, model: &Model) -> CaseReport {
    // One factorization for the residual bounds and the parameter sensitivities.
    let factored = crate::solver::implicit::Factored::new(model).ok();
    CaseReport {
        case: case.clone(),
        scene_name: model.name.clone(),
        bond_model: model.bond_model.name().into(),
        particles: model.particles.len(),
        bonds: model.bonds.len(),
        load_n: model.total_load_n,
        theory: Some(Theory::of(model)),
        sensitivity: factored
            .as_ref()
            .map(|f| Sensitivity::of_factored(model, f)),
        power: factored
            .as_ref()
            .map(|f| power::CasePower::of_factored(model, f)),
        added_engines: reference::added_references(case, model.bond_model),
        records: Vec::new(),
        rows: Vec::new(),
        complete: false,
    }
}

/// Rows of a case from the records it has so far: each run that failed or did not converge,
/// each engine against its reference (`reference`), the other pairs as information, and the
/// theory rows.
pub fn case_rows(cr: &CaseReport) -> Vec<Row> {
    let find = |e: &str| cr.records.iter().find(|r| r.engine == e);
    let mut rows = Vec::new();
    for r in &cr.records {
        if let Some(f) = compare::failure_row(&cr.case, r) {
            rows.push(f);
        }
    }
    if let Some(bond_model) = bond_model_of(cr) {
        let (held, shown) = reference::pairs(&cr.case, bond_model);
        for (e, reference) in held {
            if let (Some(ra), Some(rb)) = (find(&e), find(reference.engine)) {
                let path = reference::steps_a_path(&cr.case, bond_model, &e)
                    .then(|| (reference::path_free_reference().and_then(find), Some(rb)));
                let hold = compare::Hold::Reference {
                    sensitivity: cr.sensitivity.as_ref(),
                    reference,
                    path,
                };
                rows.extend(compare::engine_rows(&cr.case, ra, rb, &hold));
            }
        }
        for (a, b) in shown {
            if let (Some(ra), Some(rb)) = (find(&a), find(&b)) {
                rows.extend(compare::engine_rows(
                    &cr.case,
                    ra,
                    rb,
                    &compare::Hold::Shown,
                ));
            }
        }
    }
    if let Some(t) = &cr.theory {
        for r in &cr.records {
            rows.extend(compare::theory_rows(&cr.case, r, t));
        }
    }
    rows
}

/// The report of a case whose scene could not be read: every engine a failed record with the
/// reason.
fn unreadable_case(c: &Case, e: &Error) -> CaseReport {
    let records = c
        .engines
        .iter()
        .map(|eng| RunRecord::not_run(&c.id, eng, "?", RunStatus::Failed, format!("scene: {e}")))
        .collect();
    let mut cr = CaseReport {
        case: c.clone(),
        scene_name: c.scene.display().to_string(),
        bond_model: "?".into(),
        particles: 0,
        bonds: 0,
        load_n: 0.0,
        theory: None,
        sensitivity: None,
        power: None,
        added_engines: Vec::new(),
        records,
        rows: Vec::new(),
        complete: true,
    };
    cr.rows = case_rows(&cr);
    cr
}

/// Every engine run of the cases whose scene was read, (case index, engine), longest first by
/// `estimates` so that the slots end together, with each run's estimate (s) for the ETA.
/// Engines the suite marks not applicable get a record (with the reason) like the others.
fn scheduled_jobs(
    cases: &[&Case],
    models: &[Option<Model>],
    estimates: &schedule::Estimates,
) -> (Vec<(usize, String)>, Vec<f64>) {
    let mut timed: Vec<((usize, String), f64)> = cases
        .iter()
        .enumerate()
        .filter_map(|(k, c)| models[k].as_ref().map(|m| (k, c, m)))
        .flat_map(|(k, c, m)| {
            all_engines(c, m.bond_model).into_iter().map(move |e| {
                let t = estimates.of(c, m, &e);
                ((k, e), t)
            })
        })
        .collect();
    schedule::longest_first(&mut timed);
    let estimate_s = timed.iter().map(|j| j.1).collect();
    (timed.into_iter().map(|j| j.0).collect(), estimate_s)
}

/// Runs a suite (or one shard of it), writing report.json, report.md (marked partial) and the
/// case's plots after every finished engine run, and the full report (md, json, csv, svg) at the
/// end.
pub fn run_suite(suite: &Suite, opts: &CrosscheckOptions) -> Result<Report> {
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let start = std::time::Instant::now();
    let world = provenance::RunProvenance::start(opts.shard, opts.jobs.max(1));
    let cases = shard_cases(suite, opts.shard);
    let mut models = Vec::with_capacity(cases.len());
    let mut case_reports = Vec::with_capacity(cases.len());
    for c in &cases {
        match case_model(c) {
            Ok(m) => {
                case_reports.push(case_report(c, &m));
                models.push(Some(m));
            }
            Err(e) => {
                case_reports.push(unreadable_case(c, &e));
                models.push(None);
            }
        }
    }
    let estimates = schedule::Estimates::from_previous(&opts.final_out, &suite.name);
    let (jobs, estimate_s) = scheduled_jobs(&cases, &models, &estimates);
    let left = Mutex::new(estimate_s.clone());
    // One warm-start source per case, shared by its runs (`warm`).
    let sources: Vec<warm::Source> = cases.iter().map(|_| warm::Source::new()).collect();
    let slots = opts.jobs.max(1).min(jobs.len().max(1));
    let state = Mutex::new(Report {
        suite: suite.name.clone(),
        description: suite.description.clone(),
        shard: opts.shard,
        suite_hash: suite.hash.clone(),
        suite_cases: suite.cases.iter().map(|c| c.id.clone()).collect(),
        merged_shards: Vec::new(),
        cases: case_reports,
        passed: false,
        wall_time_s: 0.0,
        provenance: vec![world],
    });
    let bar = if opts.progress {
        indicatif::ProgressBar::new(jobs.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} engine runs  {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let eta = |left: &[f64]| {
        format!(
            "ETA ~{:.0} s{}",
            schedule::eta_s(left, slots),
            if estimates.from_history() {
                " (from the last report)"
            } else {
                ""
            }
        )
    };
    let next = AtomicUsize::new(0);
    let write_error: Mutex<Option<Error>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..slots {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some((ci, engine_name)) = jobs.get(k) else {
                    break;
                };
                let case = cases[*ci];
                let Some(model) = models[*ci].as_ref() else {
                    continue;
                };
                let eta_now = eta(&left.lock().unwrap_or_else(|p| p.into_inner()));
                bar.set_message(format!("{} / {}  {eta_now}", case.id, engine_name));
                let run_dir = opts
                    .out
                    .join("runs")
                    .join(crate::names::path_component(&case.id))
                    .join(crate::names::path_component(engine_name));
                let record = run_engine_from(
                    case,
                    model,
                    engine_name,
                    Some(run_dir),
                    opts.keep,
                    &sources[*ci],
                );
                let mut rep = state.lock().unwrap_or_else(|p| p.into_inner());
                let cr = &mut rep.cases[*ci];
                cr.records.push(record);
                // Keep the suite's engine order whatever order the runs finish in.
                let all = all_engines(&cr.case, model.bond_model);
                let order = |e: &str| all.iter().position(|x| x == e).unwrap_or(usize::MAX);
                cr.records.sort_by_key(|r| order(&r.engine));
                cr.complete = cr.records.len() == all.len();
                cr.rows = case_rows(cr);
                power::refresh(cr);
                rep.wall_time_s = start.elapsed().as_secs_f64();
                rep.refresh_verdict();
                // Partial results survive an interrupted suite, readable as they come.
                if let Err(e) = report::write_progress(&opts.out, &rep, *ci) {
                    *write_error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                }
                drop(rep);
                left.lock().unwrap_or_else(|p| p.into_inner())[k] = 0.0;
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    if let Some(e) = write_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let mut rep = state.into_inner().unwrap_or_else(|p| p.into_inner());
    rep.wall_time_s = start.elapsed().as_secs_f64();
    rep.provenance.iter_mut().for_each(|p| p.finish());
    rep.refresh_verdict();
    let (from, to) = (
        opts.out.display().to_string(),
        opts.final_out.display().to_string(),
    );
    for r in rep.cases.iter_mut().flat_map(|c| c.records.iter_mut()) {
        for text in r.run_dir.iter_mut().chain(r.reason.iter_mut()) {
            *text = text.replace(&from, &to);
        }
    }
    for c in &mut rep.cases {
        c.rows = case_rows(c);
        power::refresh(c);
    }
    report::write_all(&opts.out, &rep)?;
    Ok(rep)
}

/// Reads a report.json written by `run_suite`.
pub fn read_report(path: &Path) -> Result<Report> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text)
        .map_err(|e| Error::Other(format!("{}: not a cross-check report: {e}", path.display())))
}
