//! `bbr-dem fail SCENE`: load a beam with bond strengths through its loading history to failure;
//! write the load-deflection curve, the broken bonds and the energy balance.

use crate::engine::RunOptions;
use crate::error::{Error, Result};
use crate::model::spec::Scene;
use crate::model::Model;
use crate::report::failure::{self as failure_output, FailureFile};
use crate::solver::failure::{self, FailureSettings};
use clap::Args;
use std::path::PathBuf;

/// What `bbr-dem fail --help` says beyond the one-line summary.
pub const LONG_ABOUT: &str = "Runs the explicit solver's failure path on a scene with a [strength] table (bond \
                  strengths, friction) and/or a loading history in [load] (control = \"force\" with \
                  rate_n_per_s, or control = \"displacement\" with rate_m_per_s; end at \
                  final_displacement_m and/or steps). See src/scene.rs for the fields.\n\n\
                  Under a static load (no loading history) the load is applied whole at step 0 and \
                  the summary gives the final state instead of a peak.\n\n\
                  Writes into --out: failure.json (peak load or final state, first break: bond, position, load, \
                  step; energy terms; neighbour-search cost), load_deflection.csv and .svg, \
                  breaks.csv (one row per broken part), broken_per_step.csv, broken_bonds.vtk \
                  (break points with their step: the crack path in ParaView) and beam.vtk (final \
                  state).\n\n\
                  Settings (--set key=value): those of native-explicit (damping: local by default \
                  here, viscous or none; local_coefficient 0.8; dt_safety 0.5 by default here; \
                  mass_scaling false by default here; tolerance; max_steps) and skin (neighbour \
                  search skin as a fraction of the largest ball diameter, 0.2), stop_below_peak \
                  (end once the load has fallen below this fraction of its peak after a break; 0: \
                  off), samples (most curve points kept, 2000), start_periods (the displacement \
                  drive speeds up from rest over this many periods of the estimated lowest bending \
                  mode, 2), stop_after_breaks (end once this many bond parts broke; 0: off).";

#[derive(Args)]
pub struct FailArgs {
    /// Scene file (TOML) with [strength] and/or a loading history, e.g.
    /// compare/scenes/strength_parallel.toml.
    pub scene: PathBuf,
    /// Output directory (created).
    #[arg(long, default_value = "out/fail")]
    pub out: PathBuf,
    /// Wall-clock limit (s).
    #[arg(long, default_value_t = 3600.0)]
    pub time_limit: f64,
    /// Setting, repeatable: --set key=value (see above).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Exit 0 even when the run ended before its criterion (the time limit, max_steps, or a
    /// static load that never came to rest); the files are written and marked either way.
    #[arg(long)]
    pub accept_unconverged: bool,
}

pub fn main(a: FailArgs) -> Result<i32> {
    // Checked and made before any work (see `out_dir`).
    let out = crate::report::out_dir::OutDir::prepare(&a.out)?;
    if !a.time_limit.is_finite() || a.time_limit <= 0.0 {
        return Err(Error::input(
            "--time-limit",
            "time_limit",
            format!("{} is out of range (accepted: > 0 s)", a.time_limit),
        ));
    }
    let start = std::time::Instant::now();
    let scene = Scene::load(&a.scene)?;
    let model = Model::from_scene(&scene)?;
    if !failure::applies(&model) {
        return Err(Error::input(
            a.scene.display().to_string(),
            "strength",
            "this scene has neither a [strength] table nor a loading history in [load] \
             (accepted: [strength] with at least one strength, or load.control with a rate); \
             a static scene runs with `bbr-dem run`",
        ));
    }
    let opts = RunOptions {
        time_limit_s: a.time_limit,
        progress: !a.quiet,
        settings: crate::settings::SettingMap::parse(&a.settings)?,
        ..Default::default()
    };
    let fs = FailureSettings::from_settings(&opts.settings)?;
    let run = failure::run(&model, &fs, &opts.control())?;
    let file = FailureFile::new(&model, &run, start.elapsed().as_secs_f64());
    failure_output::write_all(out.path(), &model, &run, &file)?;
    let replaced = out.commit()?;
    print!("{}", file.summary());
    println!("  files in {}", a.out.display());
    if let Some(note) = replaced {
        eprintln!("{note}");
    }
    Ok(super::convergence_exit(
        &run.result.convergence,
        a.accept_unconverged,
    ))
}
