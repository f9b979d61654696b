//! `bbr-dem bench explicit`: throughput and time-to-tolerance of the explicit solver, on the
//! 102x12x6 beam (d = 1 mm, 102 x 12 x 6 mm, the paper's E(60 s) and load) and on the paper beam,
//! for both bond models. Deterministic (no random input); prints medians of several runs.
//!
//! Throughput: ns per bond update per core = wall time of the time stepping * threads /
//! (steps * bonds), undamped steps. Time to tolerance: steps after which the midspan deflection
//! stays within `--error` of the converged answer (the same solver at `--reference-tolerance`).

use crate::engine::external::Receipt;
use crate::engine::RunOptions;
use crate::error::{Error, Result};
use crate::model::spec::Scene;
use crate::model::Model;
use crate::settings::SettingMap;
use crate::solver::explicit::{self, Damping, Settings};
use crate::solver::Control;
use clap::{Args, Subcommand};
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Subcommand)]
pub enum BenchWhat {
    /// The explicit solver: ns per bond update, steps and time to a deflection error.
    Explicit(ExplicitArgs),
}

#[derive(Args, Clone)]
pub struct ExplicitArgs {
    /// Runs per figure (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Undamped steps per throughput run on the 102x12x6 beam (the paper beam runs a fifth).
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    /// Relative deflection error for the time-to-tolerance table.
    #[arg(long, default_value_t = 1e-4)]
    pub error: f64,
    /// Residual tolerance of the converged reference.
    #[arg(long, default_value_t = 1e-11)]
    pub reference_tolerance: f64,
    /// Step limit of each time-to-tolerance run.
    #[arg(long, default_value_t = 100_000)]
    pub max_steps: u64,
    /// Skip the paper beam (66,300 balls).
    #[arg(long)]
    pub no_paper: bool,
    /// Skip the throughput table.
    #[arg(long)]
    pub no_throughput: bool,
    /// Skip the time-to-tolerance table.
    #[arg(long)]
    pub no_convergence: bool,
    /// Also time LIGGGHTS (bond_style harmonic, damped relaxation, one process) on the 102x12x6
    /// central lattice for the same number of steps, and print the native/LIGGGHTS ratio of
    /// this run: on a shared machine the ratio holds better than either figure.
    #[arg(long)]
    pub liggghts: bool,
    /// Also time YADE (CohFrict law, one thread) on the 102x12x6 parallel-bond beam for half
    /// the steps, and print the native/YADE ratio of this run, each YADE run paired with a
    /// native one.
    #[arg(long)]
    pub yade: bool,
    /// Only the beams whose name contains this text, e.g. "parallel" or "102x12x6 central".
    #[arg(long)]
    pub only: Option<String>,
    /// Paper scene file (for the paper beam).
    #[arg(long, default_value = "compare/scenes/paper.toml")]
    pub paper: std::path::PathBuf,
}

pub fn main(a: BenchArgs) -> Result<i32> {
    match a.what {
        BenchWhat::Explicit(e) => explicit_suite(&e),
    }
}

/// The 102x12x6 beam of `model` ("central" or "parallel-bond").
pub fn beam_102(model: &str) -> Result<Model> {
    let bond = if model == "central" {
        "model = \"central\"".to_string()
    } else {
        "model = \"parallel-bond\"\nalpha = 1.0941".to_string()
    };
    let s = Scene::from_toml(
        &format!(
            "name = \"beam-102x12x6-{model}\"\n[lattice]\nnx = 102\nny = 12\nnz = 6\nspacing_m = 0.001\n\
             [material]\nyoungs_modulus_pa = 192.8e6\ndensity_kg_m3 = 1030.0\n[bond]\n{bond}\n\
             [load]\ntotal_force_n = 0.98\n"
        ),
        "bench",
    )?;
    Model::from_scene(&s)
}

/// The paper beam with the given bond model.
pub fn paper_beam(path: &std::path::Path, model: &str) -> Result<Model> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let text = if model == "central" {
        let mut out = String::new();
        let mut in_bond = false;
        for line in text.lines() {
            let t = line.trim_start();
            if t.starts_with('[') {
                in_bond = t.starts_with("[bond]");
                out.push_str(line);
                out.push('\n');
                if in_bond {
                    out.push_str("model = \"central\"\n");
                }
                continue;
            }
            if !in_bond {
                out.push_str(line);
                out.push('\n');
            }
        }
        out
    } else {
        text
    };
    Model::from_scene(&Scene::from_toml(&text, &path.display().to_string())?)
}

fn settings(pairs: &[(&str, String)]) -> Result<(Settings, Control)> {
    let map: SettingMap = pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    Ok((
        Settings::from_settings(&map, explicit::NAME)?,
        Control::default(),
    ))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// CPU time of all threads of this process so far (ns), from /proc (Linux); None elsewhere.
/// On a shared machine it counts the work done, not the time spent waiting for a core.
pub fn process_cpu_ns() -> Option<u64> {
    let mut total = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let path = task.ok()?.path().join("schedstat");
        let text = std::fs::read_to_string(path).ok()?;
        total += text.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

/// Median ns per bond update per core of `steps` undamped steps: (by wall time * threads, by
/// CPU time).
pub fn throughput(model: &Model, steps: u64, repeats: usize) -> Result<(f64, f64)> {
    let (s, opts) = settings(&[
        ("damping", "none".into()),
        ("max_steps", steps.to_string()),
        ("energy_every", "1000000".into()),
    ])?;
    let threads = rayon::current_num_threads() as f64;
    let mut ns = Vec::new();
    let mut cpu = Vec::new();
    let per = steps as f64 * model.bonds.len() as f64;
    // The setup (bounds, masses) is not a bond update: a one-step run measures it, and its CPU
    // time is subtracted.
    let (one, _) = settings(&[("damping", "none".into()), ("max_steps", "1".into())])?;
    for _ in 0..repeats {
        let c0 = process_cpu_ns();
        explicit::solve(model, &one, &opts)?;
        let c1 = process_cpu_ns();
        let r = explicit::solve(model, &s, &opts)?;
        let c2 = process_cpu_ns();
        if let (Some(a), Some(b), Some(c)) = (c0, c1, c2) {
            // Run of `steps` minus a run of one step: the bond updates alone.
            cpu.push(((c - b) as f64 - (b - a) as f64) / (per - model.bonds.len() as f64));
        }
        let t = r
            .timings_s
            .iter()
            .find(|(k, _)| k == "time stepping")
            .map(|(_, t)| *t)
            .unwrap_or(f64::NAN);
        ns.push(t * threads * 1e9 / per);
    }
    Ok((median(ns), median(cpu)))
}

/// `repeats` runs of another engine's ns per bond update on `m`, each followed by a native
/// throughput run of `a.steps` on the same beam: the median of theirs and of the ratios
/// native / theirs.
fn paired(
    m: &Model,
    a: &ExplicitArgs,
    mut theirs: impl FnMut() -> Result<f64>,
) -> Result<(f64, f64)> {
    let (mut ns, mut ratios) = (Vec::new(), Vec::new());
    for _ in 0..a.repeats.max(1) {
        let t = theirs()?;
        let (ours, _) = throughput(m, a.steps, 1)?;
        ns.push(t);
        ratios.push(ours / t);
    }
    Ok((median(ns), median(ratios)))
}

/// LIGGGHTS's ns per bond update (its loop time over steps and bonds) on the 102x12x6 central
/// lattice, median of `repeats` runs, each followed by the native solver on the same beam.
fn liggghts_reference(a: &ExplicitArgs) -> Result<()> {
    let m = beam_102("central")?;
    let engine = crate::engine::by_name("liggghts")?;
    let mut opts = RunOptions::default();
    opts.settings
        .insert("max_steps".into(), a.steps.to_string());
    // Never converged within the steps: every run times the same number of steps.
    opts.settings.insert("tolerance".into(), "1e-15".into());
    let (ns, ratio) = paired(&m, a, || {
        // The run stops at max_steps unconverged, which the engine reports as an error: its
        // own time per bond update is read from the receipt the runner leaves in every run
        // directory, here one the bench owns.
        let dir = tempfile::Builder::new()
            .prefix("bbr-bench-liggghts-")
            .tempdir()
            .map_err(|e| Error::io(std::env::temp_dir(), e))?;
        opts.run_dir = Some(dir.path().to_path_buf());
        let outcome = engine.run(&m, &opts);
        let ns = Receipt::read(dir.path()).and_then(|r| r.ns_per_bond_step);
        ns.ok_or_else(|| {
            let kept = dir.keep();
            Error::Other(format!(
                "LIGGGHTS printed no loop time (run directory kept: {}){}",
                kept.display(),
                outcome.err().map(|e| format!(": {e}")).unwrap_or_default()
            ))
        })
    })?;
    println!(
        "
LIGGGHTS 102x12x6 central, {} steps, one process: {ns:.2} ns per bond update \
         (median of {}); native / LIGGGHTS = {ratio:.3} (median of the paired runs; the target \
         3.5 ns is 0.5 of LIGGGHTS's 7 ns)",
        a.steps,
        a.repeats.max(1)
    );
    Ok(())
}

/// YADE's ns per bond update on the 102x12x6 parallel-bond beam, each run paired with a native
/// run of the same beam, and the median ratio: the parallel-bond target (10 ns against YADE's
/// 200 ns on the machine it was set on) in a form that holds on other machines.
fn yade_reference(a: &ExplicitArgs) -> Result<()> {
    let m = beam_102("parallel-bond")?;
    let engine = crate::engine::by_name("yade")?;
    // Half the steps: a YADE step is about 20 x slower, and a run shorter than a few seconds
    // wanders more.
    let steps = (a.steps / 2).max(10);
    let mut opts = RunOptions::default();
    for (k, v) in [
        ("max_steps", steps.to_string()),
        // Never converged within the steps, and no residual check before the end.
        ("tolerance", "1e-15".into()),
        ("check_interval", steps.to_string()),
        ("threads", "1".into()),
    ] {
        opts.settings.insert(k.into(), v);
    }
    let (ns, ratio) = paired(&m, a, || {
        engine
            .run(&m, &opts)?
            .outside
            .and_then(|o| o.ns_per_bond_step)
            .ok_or_else(|| Error::Other("the YADE run reported no step time".into()))
    })?;
    println!(
        "
YADE 102x12x6 parallel-bond, {steps} steps, one thread: {ns:.1} ns per bond update (median \
         of {}); native / YADE = {ratio:.4} (median of the paired runs; the target 10 ns is 0.05 \
         of YADE's 200 ns)",
        a.repeats.max(1)
    );
    Ok(())
}

/// (steps, seconds) until the deflection stays within `error` of `reference`, for one damping.
pub fn time_to_error(
    model: &Model,
    pairs: &[(&str, String)],
    reference: f64,
    error: f64,
    repeats: usize,
) -> Result<(u64, f64, u64)> {
    let (s, opts) = settings(pairs)?;
    let mut steps_out = 0;
    let mut total_steps = 0;
    let mut secs = Vec::new();
    for _ in 0..repeats.max(1) {
        let mut last_out: Option<u64> = None;
        let mut obs = |x: &explicit::Sample| {
            if ((x.deflection_m - reference) / reference).abs() > error {
                last_out = Some(x.step);
            }
        };
        let t0 = Instant::now();
        let r = explicit::solve_observed(model, &s, &opts, &mut obs)?;
        let wall = t0.elapsed().as_secs_f64();
        let steps = r.convergence.steps.unwrap_or(0);
        steps_out = last_out.map(|s| s + 1).unwrap_or(0);
        total_steps = steps;
        let stepping = r
            .timings_s
            .iter()
            .find(|(k, _)| k == "time stepping")
            .map(|(_, t)| *t)
            .unwrap_or(wall);
        let setup: f64 = r
            .timings_s
            .iter()
            .filter(|(k, _)| k == "setup")
            .map(|(_, t)| *t)
            .sum();
        secs.push(setup + stepping * steps_out as f64 / steps.max(1) as f64);
    }
    Ok((steps_out, median(secs), total_steps))
}

pub fn explicit_suite(a: &ExplicitArgs) -> Result<i32> {
    let threads = rayon::current_num_threads();
    println!(
        "bbr-dem bench explicit: {threads} thread(s), {} vector unit, medians of {} runs",
        crate::solver::explicit::vector_unit(),
        a.repeats
    );
    if !a.no_throughput {
        let mut beams: Vec<(String, Model)> = vec![
            ("102x12x6 central".into(), beam_102("central")?),
            ("102x12x6 parallel-bond".into(), beam_102("parallel-bond")?),
        ];
        if !a.no_paper {
            beams.push(("paper central".into(), paper_beam(&a.paper, "central")?));
            beams.push((
                "paper parallel-bond".into(),
                paper_beam(&a.paper, "parallel-bond")?,
            ));
        }
        if let Some(only) = &a.only {
            beams.retain(|(name, _)| name.contains(only.as_str()));
            if beams.is_empty() {
                return Err(Error::Other(format!(
                    "--only {only:?} matches no beam (102x12x6 central, 102x12x6 parallel-bond, \
                     paper central, paper parallel-bond)"
                )));
            }
        }
        println!(
            "\n| beam | balls | bonds | steps | ns per bond update per core (wall x threads) | (CPU time) |"
        );
        println!("|---|---:|---:|---:|---:|---:|");
        for (name, m) in &beams {
            let steps = if name.starts_with("paper") {
                (a.steps / 5).max(10)
            } else {
                a.steps
            };
            let (ns, cpu) = throughput(m, steps, a.repeats)?;
            println!(
                "| {name} | {} | {} | {steps} | {ns:.2} | {cpu:.2} |",
                m.particles.len(),
                m.bonds.len()
            );
        }
    }
    if a.liggghts {
        liggghts_reference(a)?;
    }
    if a.yade {
        yade_reference(a)?;
    }
    if !a.no_convergence {
        let central = beam_102("central")?;
        let m = &central;
        let (s, opts) = settings(&[
            ("damping", "fire2".into()),
            ("tolerance", format!("{:e}", a.reference_tolerance)),
            ("max_steps", (10 * a.max_steps).to_string()),
        ])?;
        let r = explicit::solve(m, &s, &opts)?;
        let reference = crate::measure::Measures::of(m, &r).deflection_m;
        println!(
            "\n102x12x6 central, deflection within {:e} of the converged {reference:.9e} m \
             (fire2 to residual {:e}, {} steps)",
            a.error,
            a.reference_tolerance,
            r.convergence.steps.unwrap_or(0)
        );
        println!("\n| damping | steps to error | wall s to error | steps to residual 1e-7 |");
        println!("|---|---:|---:|---:|");
        for d in Damping::NAMES.iter().filter(|d| **d != "none") {
            let (steps, secs, total) = time_to_error(
                m,
                &[
                    ("damping", d.to_string()),
                    ("tolerance", "1e-7".into()),
                    ("max_steps", a.max_steps.to_string()),
                ],
                reference,
                a.error,
                a.repeats,
            )?;
            println!("| {d} | {steps} | {secs:.3} | {total} |");
        }
    }
    Ok(0)
}
