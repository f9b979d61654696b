//! `bbr-dem calibrate SCENE`: the alpha calibration of Fig. 3 under every reading of Eqs. 6-7
//! and of Eq. 14's dimensions, with the homogenised closed form beside it.

use crate::bbr::calibrate::{self, Calibration, CalibrationSpec};
use crate::error::{Error, Result};
use crate::model::spec::{ParallelRadius, Scene};
use crate::report::output;
use crate::report::plot::{Chart, Mark};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct CalibrateArgs {
    /// Scene file (TOML) with model = "parallel-bond"; its alpha and Eqs. 6-7 reading are
    /// replaced by the grid's. Use a small beam for quick looks: the paper beam costs one
    /// factorization (~30 s) per alpha and reading.
    pub scene: PathBuf,
    /// The coarse grid (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.5, 1.0, 1.5, 2.0])]
    pub alphas: Vec<f64>,
    /// Step of the finer grid over the coarse grid's range; 0 for none.
    #[arg(long, default_value_t = 0.1)]
    pub fine_step: f64,
    /// No extra solves to find the zero of the error between grid points.
    #[arg(long)]
    pub no_refine: bool,
    /// Readings of Eqs. 6-7: ball-radius, literal-eq6 (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = ["ball-radius".to_string(), "literal-eq6".to_string()])]
    pub readings: Vec<String>,
    /// Number of random moduli.
    #[arg(long, default_value_t = 15)]
    pub moduli: usize,
    /// Seed of the random moduli.
    #[arg(long, default_value_t = 10941)]
    pub seed: u64,
    /// Height for Eq. 14's "Table 1" reading (mm); default: the modelled height times
    /// 6.25/6.5 (6.25 mm for the paper beam).
    #[arg(long)]
    pub nominal_height_mm: Option<f64>,
    /// Output directory (created).
    #[arg(long, default_value = "out/calibrate")]
    pub out: PathBuf,
    #[arg(long)]
    pub quiet: bool,
}

pub fn main(a: CalibrateArgs) -> Result<i32> {
    // Checked and made before any work (see `out_dir`).
    let out = crate::report::out_dir::OutDir::prepare(&a.out)?;
    let readings: Vec<ParallelRadius> = a
        .readings
        .iter()
        .map(|r| match r.trim() {
            "ball-radius" => Ok(ParallelRadius::BallRadius),
            "literal-eq6" => Ok(ParallelRadius::LiteralEq6),
            other => Err(Error::input(
                "--readings",
                "readings",
                format!("unknown reading \"{other}\" (accepted: ball-radius, literal-eq6)"),
            )),
        })
        .collect::<Result<_>>()?;
    if !a.fine_step.is_finite() || a.fine_step < 0.0 {
        return Err(Error::input(
            "--fine-step",
            "fine_step",
            format!("{} is out of range (accepted: >= 0)", a.fine_step),
        ));
    }
    if let Some(h) = a.nominal_height_mm {
        if !h.is_finite() || h <= 0.0 || h > 1e3 {
            return Err(Error::input(
                "--nominal-height-mm",
                "nominal_height_mm",
                format!("{h} is out of range (accepted: 0 < h <= 1000 mm)"),
            ));
        }
    }
    let (lo, hi) = a
        .alphas
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    let fine_alphas = if a.fine_step > 0.0 && hi > lo {
        let n = ((hi - lo) / a.fine_step).round() as usize;
        (0..=n)
            .map(|k| lo + (hi - lo) * k as f64 / n as f64)
            .collect()
    } else {
        Vec::new()
    };
    let spec = CalibrationSpec {
        alphas: a.alphas.clone(),
        fine_alphas,
        refine: !a.no_refine,
        moduli: a.moduli,
        seed: a.seed,
        readings,
        nominal_height_m: a.nominal_height_mm.map(|h| h * 1e-3),
        ..Default::default()
    };
    let scene = Scene::load(&a.scene)?;
    let t0 = std::time::Instant::now();
    let cal = calibrate::run(&scene, &spec, !a.quiet)?;
    let wall = t0.elapsed().as_secs_f64();
    output::write_json(&out.path().join("calibrate.json"), &cal)?;
    write_csv(&out.path().join("calibrate.csv"), &cal)?;
    chart(&cal).write_svg(&out.path().join("calibrate.svg"))?;
    let replaced = out.commit()?;
    print!("{}", summary(&cal));
    println!(
        "  {} factorizations in {wall:.1} s; files in {} (calibrate.json, calibrate.csv, calibrate.svg)",
        cal.factorizations,
        a.out.display()
    );
    if let Some(note) = replaced {
        eprintln!("{note}");
    }
    Ok(0)
}

fn label(r: &calibrate::ReadingResult) -> String {
    format!(
        "{:?}, Eq. 14 with l = {:.2} mm, h = {:.2} mm",
        r.parallel_radius,
        r.eq14_length_m * 1e3,
        r.eq14_height_m * 1e3
    )
}

fn write_csv(path: &std::path::Path, cal: &Calibration) -> Result<()> {
    let mut w = csv::Writer::from_path(path)
        .map_err(|e| Error::Other(format!("{}: {e}", path.display())))?;
    let err = |e: csv::Error| Error::Other(format!("{}: {e}", path.display()));
    w.write_record([
        "parallel_radius",
        "eq14_length_m",
        "eq14_height_m",
        "alpha",
        "coarse",
        "mean_error",
        "mean_abs_error",
        "spread_over_moduli",
    ])
    .map_err(err)?;
    for r in &cal.results {
        for p in &r.grid {
            w.write_record([
                format!("{:?}", r.parallel_radius),
                r.eq14_length_m.to_string(),
                r.eq14_height_m.to_string(),
                p.alpha.to_string(),
                p.coarse.to_string(),
                p.mean_error.to_string(),
                p.mean_abs_error.to_string(),
                p.spread.to_string(),
            ])
            .map_err(err)?;
        }
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// Fig. 3: the mean |error| (%) against alpha, one curve per reading.
fn chart(cal: &Calibration) -> Chart {
    let mut c = Chart::new(
        &format!("alpha calibration (Fig. 3), scene {}", cal.scene),
        "alpha (Ep / Ec)",
        "mean |S - E| / E (%)",
    );
    for r in &cal.results {
        c = c.series(
            &label(r),
            r.grid
                .iter()
                .map(|p| (p.alpha, 100.0 * p.mean_abs_error))
                .collect(),
            Mark::LineAndPoints,
        );
    }
    c
}

fn opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.4}"))
        .unwrap_or_else(|| "none".into())
}

pub fn summary(cal: &Calibration) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let max_spread = cal
        .results
        .iter()
        .flat_map(|r| r.grid.iter().map(|p| p.spread))
        .fold(0.0, f64::max);
    let _ = writeln!(
        s,
        "scene {}: {} particles; {} random moduli in [{:.3e}, {:.3e}] Pa; (S - E)/E differs between them by at most {max_spread:.1e} (S/E does not depend on E)",
        cal.scene,
        cal.particles,
        cal.moduli_pa.len(),
        cal.moduli_pa.iter().copied().fold(f64::INFINITY, f64::min),
        cal.moduli_pa.iter().copied().fold(0.0, f64::max),
    );
    let _ = writeln!(
        s,
        "{:<56} {:>9} {:>10} {:>9} {:>9} {:>12}",
        "reading", "grid best", "error (%)", "parabola", "zero DEM", "zero homog."
    );
    for r in &cal.results {
        let _ = writeln!(
            s,
            "{:<56} {:>9.3} {:>10.3} {:>9} {:>9} {:>12}",
            label(r),
            r.best_on_grid.alpha,
            100.0 * r.best_on_grid.mean_error,
            opt(r.coarse_parabola_vertex),
            opt(r.zero_error_alpha),
            opt(r.homogenised_zero_error_alpha)
        );
    }
    for h in &cal.homogenised {
        let _ = writeln!(
            s,
            "homogenised bulk, {:?}: E_x/E = (2 + {:.6} alpha)/(1 + alpha); E_x = E at alpha = {}; at the scene's alpha {} E_x/E = {:.5}, so E_input = {:.4e} Pa gives E_x = {:.4e} Pa",
            h.parallel_radius,
            h.k,
            opt(h.alpha_for_e_x_equal_e),
            h.scene_alpha,
            h.e_x_over_e_at_scene_alpha,
            h.input_modulus_for_target_pa,
            h.target_modulus_pa
        );
    }
    s
}
