//! `bbr-dem run --load-steps N`: the load-deflection curve, one static answer per load level
//! (1/N, 2/N, ..., 1 of the load), each solved from the unloaded state by the run's engine, with
//! the exact small-strain line (linear in the load) to show the geometric stiffening.

use crate::engine::{self, Engine, RunOptions};
use crate::error::Result;
use crate::measure::Measures;
use crate::model::Model;
use crate::report::load_curve::{self, LoadPoint};
use crate::result::RunResult;
use std::fmt::Write as _;
use std::path::Path;

fn point(
    fraction: f64,
    model: &Model,
    result: &RunResult,
    m: &Measures,
    small_strain_full_m: f64,
    wall_time_s: f64,
) -> LoadPoint {
    let small = small_strain_full_m * fraction;
    LoadPoint {
        load_fraction: fraction,
        load_n: model.total_load_n,
        deflection_m: m.deflection_m,
        small_strain_deflection_m: small,
        geometric_effect: LoadPoint::effect(m.deflection_m, small),
        sigma11_bottom_pa: m.sigma11_bottom_pa,
        sigma11_top_pa: m.sigma11_top_pa,
        converged: result.convergence.converged,
        steps: result.convergence.steps,
        residual: result.convergence.residual,
        wall_time_s,
    }
}

/// The curve's points, the full load's (`full`: the run already made, its measures and wall
/// time) last. The small-strain line comes from one exact small-strain solve at the full load
/// (on the reduced model: a fraction of the cost of one point).
pub fn run_curve(
    model: &Model,
    eng: &dyn Engine,
    opts: &RunOptions,
    steps: usize,
    full: (&RunResult, &Measures, f64),
) -> Result<Vec<LoadPoint>> {
    let linear_engine = (engine::small_strain_reference().make)();
    let linear_opts = RunOptions {
        progress: false,
        full_model: false,
        ..RunOptions::default()
    };
    let linear = engine::run(linear_engine.as_ref(), model, &linear_opts)?;
    let small_full = Measures::of(model, &linear).deflection_m;
    let mut points = Vec::with_capacity(steps);
    for k in 1..steps {
        let fraction = k as f64 / steps as f64;
        let m = model.with_load_scale(fraction);
        eprintln!(
            "load step {k}/{steps}: {:.6e} N ({} from the unloaded state)",
            m.total_load_n,
            eng.name()
        );
        let start = std::time::Instant::now();
        let result = engine::run(eng, &m, opts)?;
        let wall = start.elapsed().as_secs_f64();
        let measures = Measures::of(&m, &result);
        points.push(point(fraction, &m, &result, &measures, small_full, wall));
    }
    let (result, measures, wall) = full;
    points.push(point(1.0, model, result, measures, small_full, wall));
    Ok(points)
}

/// load_deflection.csv and load_deflection.svg into `dir`.
pub fn write(dir: &Path, model: &Model, engine: &str, points: &[LoadPoint]) -> Result<()> {
    load_curve::write_csv(&dir.join("load_deflection.csv"), points)?;
    load_curve::write_svg(
        &dir.join("load_deflection.svg"),
        &model.name,
        engine,
        points,
    )
}

/// The curve as a few lines of the summary.
pub fn table(points: &[LoadPoint]) -> String {
    let mut s = String::from(
        "  load-deflection      load (N)        deflection (m)   small strain (m)  geometric effect\n",
    );
    for p in points {
        let _ = writeln!(
            s,
            "                       {:<15.6e} {:<16.9e} {:<17.9e} {:+.4e}{}",
            p.load_n,
            p.deflection_m,
            p.small_strain_deflection_m,
            p.geometric_effect,
            if p.converged { "" } else { "  NOT CONVERGED" }
        );
    }
    s.push_str("  curve in load_deflection.csv and load_deflection.svg\n");
    s
}
