//! `bbr-dem fit DATA.csv`: fits viscoelastic models to BBR data (Table 3) and writes the
//! parameters, R^2 and RMSE, the data and curves, and a chart of the data against every model
//! (Figs. 6-7).

use crate::bbr::data::{self, BbrData, BeamDimensions, StiffnessSource};
use crate::bbr::fit::{self, FitModel, FitOptions, FitResult, Weighting};
use crate::bbr::viscoelastic::NamedMaterial;
use crate::error::{Error, Result};
use crate::report::out_dir::OutDir;
use crate::report::output;
use crate::report::plot::{Chart, Mark};
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args)]
pub struct FitArgs {
    /// CSV of "Time (s)" and "Stiffness (MPa)", or of "Time (s)", "Force (mN)" and
    /// "Deflection (mm)" (any of the units s/ms/min, Pa/kPa/MPa/GPa, N/mN/kN/gf, m/mm/um).
    pub data: PathBuf,
    /// Models, repeatable or comma-separated: gm5, burgers, kelvin6 (also gm3, gm7, kelvin8...).
    #[arg(long, value_delimiter = ',', default_values_t = ["gm5".to_string(), "burgers".to_string(), "kelvin6".to_string()])]
    pub model: Vec<String>,
    /// Span between the supports, for Eq. 14 with force and deflection data (mm).
    #[arg(long, default_value_t = 102.0)]
    pub span_mm: f64,
    /// Beam width b (mm).
    #[arg(long, default_value_t = 12.5)]
    pub width_mm: f64,
    /// Beam height h (mm).
    #[arg(long, default_value_t = 6.25)]
    pub height_mm: f64,
    /// Leave out the rows before this time (s), e.g. a t = 0 row or the seating transient.
    #[arg(long, allow_negative_numbers = true)]
    pub from_time: Option<f64>,
    /// Residual weighting: absolute (minimises Table 3's RMSE) or relative.
    #[arg(long, default_value = "absolute")]
    pub weighting: String,
    /// Log axes on the chart.
    #[arg(long)]
    pub log_axes: bool,
    /// Output directory (created).
    #[arg(long, default_value = "out/fit")]
    pub out: PathBuf,
}

#[derive(Serialize)]
struct FitFile<'a> {
    data: &'a BbrData,
    fits: &'a [FitResult],
}

pub fn main(a: FitArgs) -> Result<i32> {
    let weighting = match a.weighting.as_str() {
        "absolute" => Weighting::Absolute,
        "relative" => Weighting::Relative,
        other => {
            return Err(Error::input(
                "--weighting",
                "weighting",
                format!("unknown weighting \"{other}\" (accepted: absolute, relative)"),
            ))
        }
    };
    let models: Vec<FitModel> = a
        .model
        .iter()
        .map(|m| FitModel::parse(m.trim()))
        .collect::<Result<_>>()?;
    if let Some(t) = a.from_time {
        if !t.is_finite() || t < 0.0 {
            return Err(Error::input(
                "--from-time",
                "from_time",
                format!("{t} is out of range (accepted: a finite time >= 0 s)"),
            ));
        }
    }
    let out = OutDir::prepare(&a.out)?;
    let dims = BeamDimensions {
        span_m: a.span_mm * 1e-3,
        width_m: a.width_mm * 1e-3,
        height_m: a.height_mm * 1e-3,
    };
    let data = data::read(&a.data, dims, a.from_time)?;
    let opts = FitOptions {
        weighting,
        ..Default::default()
    };
    let fits: Vec<FitResult> = models
        .iter()
        .enumerate()
        .map(|(k, &m)| {
            let n = data.times_s.len();
            let thinned = if n > fit::MAX_FIT_POINTS {
                format!(
                    " (searched on {} means of runs of {} consecutive points; R^2 and RMSE on all)",
                    n.div_ceil(n.div_ceil(fit::MAX_FIT_POINTS)),
                    n.div_ceil(fit::MAX_FIT_POINTS)
                )
            } else {
                String::new()
            };
            eprint!(
                "[{}/{}] fitting {} to {n} points{thinned} ... ",
                k + 1,
                models.len(),
                m.name()
            );
            let start = std::time::Instant::now();
            let f = fit::fit(&data.times_s, &data.stiffness_pa, m, &opts)
                .map_err(|e| in_file(e, &data.file));
            eprintln!("{:.2} s", start.elapsed().as_secs_f64());
            f
        })
        .collect::<Result<_>>()?;

    output::write_json(
        &out.path().join("fit.json"),
        &FitFile {
            data: &data,
            fits: &fits,
        },
    )?;
    for f in &fits {
        let named = NamedMaterial {
            name: f.model.clone(),
            source: Some(format!(
                "bbr-dem fit of {} ({} points, R^2 = {:.4}, RMSE = {:.3} MPa)",
                data.file,
                f.points,
                f.r_squared,
                f.rmse_pa * 1e-6
            )),
            model: f.material.clone(),
        };
        output::write_json(
            &out.path()
                .join(crate::names::path_component(&format!("{}.json", f.model))),
            &named,
        )?;
    }
    write_csv(&out.path().join("fit.csv"), &data, &fits)?;
    chart(&data, &fits, a.log_axes).write_svg(&out.path().join("fit.svg"))?;
    let replaced = out.commit()?;
    print!("{}", summary(&data, &fits));
    println!(
        "  files in {} (fit.json, fit.csv, fit.svg, <model>.json for `bbr-dem bbr --model`)",
        a.out.display()
    );
    if let Some(note) = replaced {
        eprintln!("{note}");
    }
    Ok(0)
}

/// A fit's refusal of the data (too few points, nothing to fit), which names them `data`,
/// named by the file they came from.
fn in_file(e: Error, file: &str) -> Error {
    match e {
        Error::Input {
            file: f,
            field,
            message,
        } if f == "data" => Error::Input {
            file: file.to_string(),
            field,
            message,
        },
        other => other,
    }
}

fn write_csv(path: &std::path::Path, data: &BbrData, fits: &[FitResult]) -> Result<()> {
    let mut w = csv::Writer::from_path(path)
        .map_err(|e| Error::Other(format!("{}: {e}", path.display())))?;
    let mut header = vec!["time_s".to_string(), "stiffness_data_pa".to_string()];
    header.extend(fits.iter().map(|f| format!("stiffness_{}_pa", f.model)));
    let err = |e: csv::Error| Error::Other(format!("{}: {e}", path.display()));
    w.write_record(&header).map_err(err)?;
    for (i, &t) in data.times_s.iter().enumerate() {
        let mut row = vec![t.to_string(), data.stiffness_pa[i].to_string()];
        row.extend(
            fits.iter()
                .map(|f| f.material.bbr_stiffness_pa(t).to_string()),
        );
        w.write_record(&row).map_err(err)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

fn chart(data: &BbrData, fits: &[FitResult], log: bool) -> Chart {
    let mut c = Chart::new(
        &format!(
            "BBR stiffness: data and fitted models ({})",
            short(&data.file)
        ),
        "time t (s)",
        "stiffness S(t) (MPa)",
    );
    if log {
        c = c.log_x().log_y();
    }
    c = c.series(
        "data",
        data.times_s
            .iter()
            .zip(&data.stiffness_pa)
            .map(|(&t, &s)| (t, s * 1e-6))
            .collect(),
        Mark::Points,
    );
    let (t0, t1) = (data.times_s[0], data.times_s[data.times_s.len() - 1]);
    let curve: Vec<f64> = (0..=300)
        .map(|k| t0 * (t1 / t0).powf(k as f64 / 300.0))
        .collect();
    for f in fits {
        c = c.line(
            &format!(
                "{} (R^2 = {:.3}, RMSE = {:.2} MPa)",
                f.model,
                f.r_squared,
                f.rmse_pa * 1e-6
            ),
            curve
                .iter()
                .map(|&t| (t, f.material.bbr_stiffness_pa(t) * 1e-6))
                .collect(),
        );
    }
    c
}

fn short(path: &str) -> &str {
    std::path::Path::new(path)
        .file_name()
        .and_then(|s| s.to_str())
        .unwrap_or(path)
}

/// A length in mm, rounded to the micrometre.
fn mm(m: f64) -> f64 {
    (m * 1e6).round() / 1e3
}

/// Table 3's layout, then Table 2's (MPa and MPa s).
pub fn summary(data: &BbrData, fits: &[FitResult]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let n = data.times_s.len();
    let _ = writeln!(
        s,
        "data: {}: {n} points, t = {} to {} s{}",
        data.file,
        data.times_s[0],
        data.times_s[n - 1],
        if data.dropped_rows > 0 {
            format!(
                " ({} earlier row(s) left out by --from-time)",
                data.dropped_rows
            )
        } else {
            String::new()
        }
    );
    match (data.source, data.dimensions) {
        (StiffnessSource::ForceDeflection, Some(d)) => {
            let _ = writeln!(
                s,
                "  S(t) by Eq. 14 from force and deflection, beam span {} mm, width {} mm, height {} mm",
                mm(d.span_m),
                mm(d.width_m),
                mm(d.height_m)
            );
        }
        _ => {
            let _ = writeln!(s, "  S(t) from the stiffness column ({})", data.columns[1]);
        }
    }
    let _ = writeln!(s, "{:<72} {:>8} {:>12}", "model", "R^2", "RMSE (MPa)");
    for f in fits {
        let _ = writeln!(
            s,
            "{:<72} {:>8.4} {:>12.3}",
            format!("{} [{}]", f.description, f.model),
            f.r_squared,
            f.rmse_pa * 1e-6
        );
    }
    for f in fits {
        let _ = writeln!(s, "{} parameters (+- linearised standard error):", f.model);
        for p in &f.parameters {
            let (value, unit) = if p.unit == "Pa" {
                (p.value * 1e-6, "MPa")
            } else {
                (p.value * 1e-6, "MPa s")
            };
            let se = if p.at_bound {
                "(on the search bound: the data do not determine it)".to_string()
            } else {
                p.relative_standard_error
                    .map(|e| format!("+- {:.2} %", 100.0 * e))
                    .unwrap_or_else(|| "(not identifiable: J^T J singular)".into())
            };
            let _ = writeln!(s, "  {:<6} = {:>14.4} {:<6} {}", p.name, value, unit, se);
        }
    }
    s
}
