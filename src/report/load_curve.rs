//! The load-deflection curve of `bbr-dem run --load-steps N`: load_deflection.csv (one row per
//! load level) and load_deflection.svg (the engine's curve against the small-strain line, whose
//! distance is the geometric stiffening).

use crate::error::{Error, Result};
use crate::report::plot::{Chart, Mark};
use serde::Serialize;
use std::path::Path;

/// One static answer of the curve: the scene's load times `load_fraction`, solved from the
/// unloaded state.
#[derive(Debug, Clone, Serialize)]
pub struct LoadPoint {
    pub load_fraction: f64,
    pub load_n: f64,
    pub deflection_m: f64,
    /// The exact small-strain deflection at this load (linear in the load).
    pub small_strain_deflection_m: f64,
    /// deflection / small-strain deflection - 1 (negative: the beam stiffens).
    pub geometric_effect: f64,
    pub sigma11_bottom_pa: f64,
    pub sigma11_top_pa: f64,
    pub converged: bool,
    /// Time steps or Newton iterations (None for a direct solve).
    pub steps: Option<u64>,
    pub residual: Option<f64>,
    pub wall_time_s: f64,
}

impl LoadPoint {
    /// `geometric_effect` from the two deflections.
    pub fn effect(deflection_m: f64, small_strain_deflection_m: f64) -> f64 {
        deflection_m / small_strain_deflection_m - 1.0
    }
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> Error + '_ {
    move |e| Error::Other(format!("{}: {e}", path.display()))
}

fn num(v: f64) -> String {
    ryu::Buffer::new().format(v).to_string()
}

/// load_deflection.csv: every point at full precision.
pub fn write_csv(path: &Path, points: &[LoadPoint]) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(csv_err(path))?;
    w.write_record([
        "load_fraction",
        "load_n",
        "deflection_m",
        "small_strain_deflection_m",
        "geometric_effect",
        "sigma11_bottom_pa",
        "sigma11_top_pa",
        "converged",
        "steps",
        "residual",
        "wall_time_s",
    ])
    .map_err(csv_err(path))?;
    for p in points {
        w.write_record([
            num(p.load_fraction),
            num(p.load_n),
            num(p.deflection_m),
            num(p.small_strain_deflection_m),
            num(p.geometric_effect),
            num(p.sigma11_bottom_pa),
            num(p.sigma11_top_pa),
            p.converged.to_string(),
            p.steps.map(|s| s.to_string()).unwrap_or_default(),
            p.residual.map(num).unwrap_or_default(),
            num(p.wall_time_s),
        ])
        .map_err(csv_err(path))?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// load_deflection.svg: load against midspan deflection for `engine`, with the small-strain line.
pub fn write_svg(path: &Path, scene: &str, engine: &str, points: &[LoadPoint]) -> Result<()> {
    let mm = |d: f64| d * 1e3;
    let mut curve = vec![(0.0, 0.0)];
    curve.extend(points.iter().map(|p| (mm(p.deflection_m), p.load_n)));
    let mut line = vec![(0.0, 0.0)];
    line.extend(
        points
            .iter()
            .map(|p| (mm(p.small_strain_deflection_m), p.load_n)),
    );
    Chart::new(
        &format!("{scene}: load-deflection ({engine}, each point a static solve)"),
        "midspan deflection (mm)",
        "load (N)",
    )
    .series("small strain (linear)", line, Mark::DashedLine)
    .series(engine, curve, Mark::LineAndPoints)
    .write_svg(path)
}
