//! `bbr-dem run SCENE`: one scene, one engine, the result files and a summary.

use crate::engine::{self, RunOptions};
use crate::error::{Error, Result};
use crate::measure::Measures;
use crate::model::spec::Scene;
use crate::model::Model;
use crate::report::out_dir::OutDir;
use crate::report::output::{self, ResultFile};
use crate::result::Timer;
use clap::Args;
use std::path::PathBuf;

/// Above this many bonds `run` says so before the engine starts (its first minutes are silent).
const LARGE_BONDS: usize = 1_000_000;

#[derive(Args)]
pub struct RunArgs {
    /// Scene file (TOML), e.g. compare/scenes/paper.toml.
    pub scene: PathBuf,
    /// Engine: native-implicit (exact small-strain solve), native-explicit, native-newton
    /// (geometrically exact static solve), or an outside code.
    #[arg(long, default_value = "native-implicit",
          value_parser = clap::builder::PossibleValuesParser::new(crate::engine::ENGINE_NAMES))]
    pub engine: String,
    /// Output directory (created).
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Multiply the scene's load by this factor (e.g. 1e-3 for the linear regime).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub load_scale: f64,
    /// Keep an external engine's run directory (it is always kept on failure).
    #[arg(long)]
    pub keep: bool,
    /// Wall-clock limit for the engine (s).
    #[arg(long, default_value_t = 3600.0, allow_negative_numbers = true)]
    pub time_limit: f64,
    /// MPI ranks for LIGGGHTS or LAMMPS (under mpirun when > 1), or ESyS workers (ESyS always runs
    /// under mpirun, with one master rank besides them).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = super::mpi_ranks)]
    pub mpi: usize,
    /// Engine setting, repeatable: --set key=value (each engine lists the keys it accepts).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
    /// Solve the full model even when the scene's symmetry allows a half or quarter model with the
    /// same answer.
    #[arg(long)]
    pub full_model: bool,
    /// Skip particles.csv, bonds.csv and beam.vtk (result.json only).
    #[arg(long)]
    pub no_fields: bool,
    /// Print result.json to stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Also solve at 1/N, 2/N, ... of the load, each from the unloaded state, and write the
    /// load-deflection curve (load_deflection.csv and .svg) with the small-strain line beside it
    /// (with native-newton: the exact curve and its geometric stiffening). 1 to 1000.
    #[arg(long, allow_negative_numbers = true)]
    pub load_steps: Option<i64>,
    /// Run this engine first (its default settings) and start --engine at its answer instead of
    /// at rest (e.g. native-newton); the engine must take a warm start (docs/WARM_START.md).
    #[arg(long, value_name = "ENGINE",
          value_parser = clap::builder::PossibleValuesParser::new(crate::engine::ENGINE_NAMES))]
    pub warm_from: Option<String>,
    /// Exit 0 even when the engine's convergence criterion is not met (a fixed number of steps,
    /// a dynamics run); the result is marked not converged either way. Without it such a run
    /// exits with status 3.
    #[arg(long)]
    pub accept_unconverged: bool,
}

pub fn main(a: RunArgs) -> Result<i32> {
    if !a.load_scale.is_finite() || a.load_scale <= 0.0 {
        return Err(Error::input(
            "--load-scale",
            "load_scale",
            format!("{} is out of range (accepted: > 0)", a.load_scale),
        ));
    }
    if !a.time_limit.is_finite() || a.time_limit <= 0.0 {
        return Err(Error::input(
            "--time-limit",
            "time_limit",
            format!("{} is out of range (accepted: > 0 s)", a.time_limit),
        ));
    }
    let load_steps = match a.load_steps {
        None => None,
        Some(n) if (1..=1000).contains(&n) => Some(n as usize),
        Some(n) => {
            return Err(Error::input(
                "--load-steps",
                "load_steps",
                format!("{n} is out of range (accepted: 1 to 1000)"),
            ))
        }
    };
    // Checked and made before any work: an unusable --out is reported now, not after the solve.
    let out = OutDir::prepare(&a.out)?;
    let mut timer = Timer::start();
    let build_start = std::time::Instant::now();
    let scene = Scene::load(&a.scene)?;
    timer.lap("read scene");
    let mut model = Model::from_scene(&scene)?;
    crate::model::limits::effective_load_n(&model, a.load_scale, "--load-scale")?;
    if a.load_scale != 1.0 {
        model = model.with_load_scale(a.load_scale);
    }
    timer.lap("build model");
    let eng = engine::by_name(&a.engine)?;
    if model.bonds.len() > LARGE_BONDS {
        // A model this size spends minutes before the engine's own progress (symmetry, ordering).
        eprintln!(
            "{} balls, {} bonds built in {:.1} s; {} starts (symmetry, then the solve)",
            model.particles.len(),
            model.bonds.len(),
            build_start.elapsed().as_secs_f64(),
            eng.name()
        );
    }
    let mut opts = RunOptions {
        keep: a.keep,
        run_dir: None,
        time_limit_s: a.time_limit,
        progress: true,
        mpi_ranks: a.mpi,
        full_model: a.full_model,
        settings: crate::settings::SettingMap::parse(&a.settings)?,
        warm_start: None,
    };
    if let Some(from) = &a.warm_from {
        let (start, wall_s) = warm_start(from, eng.as_ref(), &model, &opts)?;
        timer.lap(&format!("warm start: {from}"));
        eprintln!(
            "warm start: {from} solved in {wall_s:.2} s; {} starts at its answer",
            eng.name()
        );
        opts.warm_start = Some(start);
    }
    let result = engine::run(eng.as_ref(), &model, &opts)?;
    let mut after = Timer::start();
    let measures = Measures::of(&model, &result);
    after.lap("measure");
    let mut phases = timer.into_phases();
    phases.extend(after.into_phases());
    let mut file = ResultFile::new(&model, &result, &measures, &phases);
    let mut write = Timer::start();
    if a.no_fields {
        output::write_json(&out.path().join("result.json"), &file)?;
    } else {
        output::write_run(out.path(), &model, &result, &file)?;
    }
    write.lap("write output");
    for (k, v) in write.into_phases() {
        file.timings_s.insert(k, v.into());
        file.wall_time_s += v;
    }
    let curve_converged = match load_steps {
        Some(n) => {
            let curve = super::load_steps::run_curve(
                &model,
                eng.as_ref(),
                &opts,
                n,
                (&result, &measures, result.total_time_s()),
            )?;
            super::load_steps::write(out.path(), &model, eng.name(), &curve)?;
            if !a.json {
                print!("{}", super::load_steps::table(&curve));
            }
            curve.iter().all(|p| p.converged)
        }
        None => true,
    };
    output::write_json(&out.path().join("result.json"), &file)?;
    let replaced = out.commit()?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&file).unwrap_or_default()
        );
    } else {
        print!("{}", file.summary());
        if let Some(line) = geometric_effect(&model, &result, &measures, a.full_model) {
            println!("{line}");
        }
        println!("  files in {}", a.out.display());
    }
    if let (Some(from), Some(o)) = (&a.warm_from, &result.outside) {
        if !a.json {
            println!(
                "  warm start           from {from}: {}'s own residual there {}, moved {} of \
                 its answer",
                eng.name(),
                o.start_residual
                    .map(|r| format!("{r:.3e}"))
                    .unwrap_or_else(|| "not reported".into()),
                o.moved_from_start
                    .map(|r| format!("{r:.3e}"))
                    .unwrap_or_else(|| "-".into())
            );
        }
    }
    if let Some(note) = replaced {
        eprintln!("{note}");
    }
    if !curve_converged {
        eprintln!(
            "NOT CONVERGED: a point of the load-deflection curve did not meet its engine's \
             criterion (load_deflection.csv, column converged)"
        );
        if !a.accept_unconverged {
            return Ok(super::EXIT_NOT_CONVERGED);
        }
    }
    Ok(super::convergence_exit(
        &result.convergence,
        a.accept_unconverged,
    ))
}

/// The start `--warm-from ENGINE` gives `target`: ENGINE's answer of `model` (run with its
/// default settings, the rest of `opts` as given) and its wall time (s). Refused before that
/// run when `target` cannot take a warm start of this model, and after it when the answer did
/// not meet its own criterion.
fn warm_start(
    from: &str,
    target: &dyn engine::Engine,
    model: &Model,
    opts: &RunOptions,
) -> Result<(engine::WarmStart, f64)> {
    engine::refuse_warm_start(target.capabilities(), model)?;
    let source = engine::by_name(from)?;
    let source_opts = RunOptions {
        keep: false,
        settings: Default::default(),
        mpi_ranks: if source.capabilities().uses_mpi {
            opts.mpi_ranks
        } else {
            1
        },
        ..opts.clone()
    };
    let clock = std::time::Instant::now();
    let answer = engine::run(source.as_ref(), model, &source_opts)?;
    let wall_s = clock.elapsed().as_secs_f64();
    if let Some(why) = answer.convergence.not_converged_reason() {
        return Err(Error::input(
            "--warm-from",
            engine::warm::FIELD,
            format!("{from}'s answer is no start: {why}"),
        ));
    }
    Ok((engine::WarmStart::of(&answer), wall_s))
}

/// For a geometrically exact answer on the reduced model: how far it is from the small-strain
/// exact solve of the same scene (a fraction of a second to a few seconds), or None when that
/// solve is not cheap (the full model) or does not apply (failure scenes).
fn geometric_effect(
    model: &Model,
    result: &crate::result::RunResult,
    measures: &Measures,
    full_model: bool,
) -> Option<String> {
    if full_model
        || model.is_failure_scene()
        || result.kinematics != crate::result::Kinematics::GeometricallyExact
    {
        return None;
    }
    let linear = crate::solver::implicit::solve(model).ok()?;
    let lin = Measures::of(model, &linear);
    let rel = |a: f64, b: f64| (a - b) / b;
    Some(format!(
        "  geometric effect     {:+.3e} in deflection, {:+.3e} in sigma11 bottom (this answer vs the \
         small-strain exact solve {:.7e} m)",
        rel(measures.deflection_m, lin.deflection_m),
        rel(measures.sigma11_bottom_pa, lin.sigma11_bottom_pa),
        lin.deflection_m
    ))
}
