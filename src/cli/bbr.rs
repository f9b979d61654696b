//! `bbr-dem bbr SCENE --model PRESET|params.json`: the simulated BBR test. The paper's key-time
//! method (one elastic solve per time with E(t), all from one factorization), and the true
//! creep run of the same beam, with S(t), m(60), the Superpave check and the deflection window.

use crate::bbr::creep::{self, CreepOptions};
use crate::bbr::keytime::{self as bbr, Curve, KeyModulus, MValue, Superpave};
use crate::bbr::viscoelastic::NamedMaterial;
use crate::error::{Error, Result};
use crate::measure;
use crate::model::spec::Scene;
use crate::model::Model;
use crate::report::output;
use crate::report::plot::{Chart, Mark};
use crate::result::Timer;
use crate::solver::implicit::Factored;
use crate::theory::Theory;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args)]
pub struct BbrArgs {
    /// Scene file (TOML), e.g. compare/scenes/paper.toml. Its modulus only sets the reference
    /// at which the beam is factored; the material's E(t) sets every bond.
    pub scene: PathBuf,
    /// Materials, repeatable or comma-separated: a Table 2 preset (gm5, burgers, kelvin6) or a
    /// JSON file written by `bbr-dem fit`. All share one factorization.
    #[arg(long, value_delimiter = ',', default_values_t = ["gm5".to_string()])]
    pub model: Vec<String>,
    /// Times besides the standard 8, 15, 30, 60, 120, 240 s (comma-separated, s).
    #[arg(long, value_delimiter = ',')]
    pub times: Vec<f64>,
    /// Bond modulus of the key-time method: relaxation (E(t), the paper) or inverse-creep (1/D(t)).
    #[arg(long, default_value = "relaxation")]
    pub key_modulus: String,
    /// Skip the creep run.
    #[arg(long)]
    pub no_creep: bool,
    /// Steps per decade of time in the creep run.
    #[arg(long, default_value_t = 100)]
    pub creep_steps_per_decade: usize,
    /// Output directory (created).
    #[arg(long, default_value = "out/bbr")]
    pub out: PathBuf,
    /// Hide the progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// One method's answer for one material.
#[derive(Serialize)]
pub struct Method {
    pub curve: Curve,
    pub m_value: MValue,
    pub superpave: Superpave,
    pub warnings: Vec<String>,
}

impl Method {
    fn of(curve: Curve) -> Result<Method> {
        let m_value = bbr::m_value(&curve.times_s, &curve.stiffness_pa, bbr::CHECK_TIME_S)?;
        let s60 = curve
            .stiffness_at(bbr::CHECK_TIME_S)
            .ok_or_else(|| Error::Other("60 s is missing from the times".into()))?;
        Ok(Method {
            superpave: bbr::superpave(s60, m_value.m),
            warnings: curve.deflection_warnings(),
            curve,
            m_value,
        })
    }
}

#[derive(Serialize)]
pub struct CreepMethod {
    #[serde(flatten)]
    pub method: Method,
    pub steps: usize,
    pub max_relative_residual: f64,
    /// Largest |delta_creep / (delta_el(E_ref) E_ref D(t)) - 1| over the times: the run against
    /// the correspondence principle of a homogeneous beam.
    pub max_deviation_from_correspondence: f64,
    /// S_key(t) / S_creep(t) - 1 per time, and m_key - m_creep at 60 s.
    pub key_time_stiffness_excess: Vec<f64>,
    pub key_time_m_minus_creep_m: f64,
}

#[derive(Serialize)]
pub struct MaterialRun {
    pub material: NamedMaterial,
    pub key_modulus: KeyModulus,
    pub key_time: Method,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub creep: Option<CreepMethod>,
}

#[derive(Serialize)]
struct BbrFile<'a> {
    scene: &'a str,
    particles: usize,
    bonds: usize,
    bond_model: &'a str,
    reference_modulus_pa: f64,
    /// Eq. 14 uses the modelled dimensions.
    eq14_span_m: f64,
    eq14_width_m: f64,
    eq14_height_m: f64,
    load_n: f64,
    timings_s: serde_json::Map<String, serde_json::Value>,
    materials: &'a [MaterialRun],
}

pub fn main(a: BbrArgs) -> Result<i32> {
    // Checked and made before any work (see `out_dir`).
    let out = crate::report::out_dir::OutDir::prepare(&a.out)?;
    let key_modulus = match a.key_modulus.as_str() {
        "relaxation" => KeyModulus::Relaxation,
        "inverse-creep" => KeyModulus::InverseCreep,
        other => {
            return Err(Error::input(
                "--key-modulus",
                "key_modulus",
                format!("unknown \"{other}\" (accepted: relaxation, inverse-creep)"),
            ))
        }
    };
    if a.creep_steps_per_decade == 0 || a.creep_steps_per_decade > 10_000 {
        return Err(Error::input(
            "--creep-steps-per-decade",
            "creep_steps_per_decade",
            format!(
                "{} is out of range (accepted: 1 to 10000)",
                a.creep_steps_per_decade
            ),
        ));
    }
    let times = bbr::times_with(&a.times)?;
    let materials: Vec<NamedMaterial> = a
        .model
        .iter()
        .map(|m| NamedMaterial::from_preset_or_file(m.trim()))
        .collect::<Result<_>>()?;
    let mut timer = Timer::start();
    let scene = Scene::load(&a.scene)?;
    let model = Model::from_scene(&scene)?;
    timer.lap("build model");
    let spinner = ProgressBar::new_spinner();
    if a.quiet {
        spinner.set_draw_target(ProgressDrawTarget::hidden());
    } else {
        spinner.set_draw_target(ProgressDrawTarget::stderr());
        spinner.set_message(format!(
            "factoring the stiffness of {} particles, {} bonds",
            model.particles.len(),
            model.bonds.len()
        ));
        spinner.enable_steady_tick(std::time::Duration::from_millis(200));
    }
    let factored = Factored::new(&model)?;
    spinner.finish_and_clear();
    timer.lap("factor (once)");
    let e_ref = model.youngs_modulus_pa;
    let (u_el, _) = factored.solve(&model, 1.0, 1.0);
    let d_el = measure::midspan_deflection_m(&model, &u_el);
    timer.lap("reference solve");

    let mut runs = Vec::new();
    for mat in materials {
        let relaxation = mat.model.relaxation_series();
        let compliance = mat.model.compliance_series();
        let curve = bbr::key_time(&model, &factored, &times, |t| match key_modulus {
            KeyModulus::Relaxation => relaxation.relaxation_modulus_pa(t),
            KeyModulus::InverseCreep => 1.0 / compliance.creep_compliance_per_pa(t),
        })?;
        let key_time = Method::of(curve)?;
        timer.lap(&format!("key-time solves ({})", mat.name));
        let creep = if a.no_creep {
            None
        } else {
            let opts = CreepOptions {
                steps_per_decade: a.creep_steps_per_decade,
                ..Default::default()
            };
            let run = creep::creep(&model, &factored, &relaxation, &times, &opts, !a.quiet)?;
            let max_dev = run
                .curve
                .times_s
                .iter()
                .zip(&run.curve.deflection_m)
                .map(|(&t, &d)| {
                    (d / (d_el * e_ref * compliance.creep_compliance_per_pa(t)) - 1.0).abs()
                })
                .fold(0.0, f64::max);
            let method = Method::of(run.curve)?;
            let excess = key_time
                .curve
                .stiffness_pa
                .iter()
                .zip(&method.curve.stiffness_pa)
                .map(|(k, c)| k / c - 1.0)
                .collect();
            timer.lap(&format!("creep run ({})", mat.name));
            Some(CreepMethod {
                key_time_m_minus_creep_m: key_time.m_value.m - method.m_value.m,
                method,
                steps: run.steps,
                max_relative_residual: run.max_relative_residual,
                max_deviation_from_correspondence: max_dev,
                key_time_stiffness_excess: excess,
            })
        };
        runs.push(MaterialRun {
            material: mat,
            key_modulus,
            key_time,
            creep,
        });
    }

    let theory = Theory::of(&model);
    let mut timings = serde_json::Map::new();
    for (k, v) in timer.into_phases() {
        timings.insert(k, v.into());
    }
    let file = BbrFile {
        scene: &scene.name,
        particles: model.particles.len(),
        bonds: model.bonds.len(),
        bond_model: model.bond_model.name(),
        reference_modulus_pa: e_ref,
        eq14_span_m: theory.span_m,
        eq14_width_m: theory.width_m,
        eq14_height_m: theory.height_m,
        load_n: theory.load_n,
        timings_s: timings,
        materials: &runs,
    };
    output::write_json(&out.path().join("bbr.json"), &file)?;
    write_csv(&out.path().join("bbr.csv"), &runs)?;
    charts(&runs).0.write_svg(&out.path().join("bbr.svg"))?;
    charts(&runs)
        .1
        .write_svg(&out.path().join("deflection.svg"))?;
    let replaced = out.commit()?;
    print!("{}", summary(&file));
    println!(
        "  files in {} (bbr.json, bbr.csv, bbr.svg, deflection.svg)",
        a.out.display()
    );
    if let Some(note) = replaced {
        eprintln!("{note}");
    }
    Ok(0)
}

fn write_csv(path: &std::path::Path, runs: &[MaterialRun]) -> Result<()> {
    let mut w = csv::Writer::from_path(path)
        .map_err(|e| Error::Other(format!("{}: {e}", path.display())))?;
    let err = |e: csv::Error| Error::Other(format!("{}: {e}", path.display()));
    w.write_record([
        "material",
        "time_s",
        "key_modulus_pa",
        "key_deflection_m",
        "key_stiffness_pa",
        "creep_deflection_m",
        "creep_stiffness_pa",
    ])
    .map_err(err)?;
    for r in runs {
        let k = &r.key_time.curve;
        for i in 0..k.times_s.len() {
            let (cd, cs) = match &r.creep {
                Some(c) => (
                    c.method.curve.deflection_m[i].to_string(),
                    c.method.curve.stiffness_pa[i].to_string(),
                ),
                None => (String::new(), String::new()),
            };
            let e = k
                .modulus_pa
                .as_ref()
                .map(|m| m[i].to_string())
                .unwrap_or_default();
            w.write_record([
                r.material.name.clone(),
                k.times_s[i].to_string(),
                e,
                k.deflection_m[i].to_string(),
                k.stiffness_pa[i].to_string(),
                cd,
                cs,
            ])
            .map_err(err)?;
        }
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// S(t) and deflection(t), log-log, key-time (points) against creep (dashed).
fn charts(runs: &[MaterialRun]) -> (Chart, Chart) {
    let mut s = Chart::new(
        "Simulated BBR: S(t), key-time method vs creep run",
        "time t (s)",
        "stiffness S(t) by Eq. 14 (MPa)",
    )
    .log_x()
    .log_y()
    .legend_lower_left();
    let mut d = Chart::new(
        "Simulated BBR: midspan deflection",
        "time t (s)",
        "deflection (mm)",
    )
    .log_x()
    .log_y();
    let (mut t0, mut t1) = (f64::INFINITY, 0.0f64);
    for r in runs {
        let c = &r.key_time.curve;
        t0 = t0.min(c.times_s[0]);
        t1 = t1.max(c.times_s[c.times_s.len() - 1]);
        let pts = |v: &[f64], f: f64| -> Vec<(f64, f64)> {
            c.times_s.iter().zip(v).map(|(&t, &x)| (t, x * f)).collect()
        };
        s = s.series(
            &format!("{} key-time", r.material.name),
            pts(&c.stiffness_pa, 1e-6),
            Mark::LineAndPoints,
        );
        d = d.series(
            &format!("{} key-time", r.material.name),
            pts(&c.deflection_m, 1e3),
            Mark::LineAndPoints,
        );
        if let Some(cr) = &r.creep {
            s = s.series(
                &format!("{} creep", r.material.name),
                pts(&cr.method.curve.stiffness_pa, 1e-6),
                Mark::DashedLine,
            );
            d = d.series(
                &format!("{} creep", r.material.name),
                pts(&cr.method.curve.deflection_m, 1e3),
                Mark::DashedLine,
            );
        }
    }
    // A relaxed fluid's key-time S can fall by orders of magnitude: keep three decades below
    // the largest value on the chart (the files keep every number).
    let all = |f: fn(&Curve) -> &Vec<f64>| -> Vec<f64> {
        runs.iter()
            .flat_map(|r| {
                let mut v = f(&r.key_time.curve).clone();
                if let Some(c) = &r.creep {
                    v.extend(f(&c.method.curve));
                }
                v
            })
            .collect()
    };
    let stiff = all(|c| &c.stiffness_pa);
    let s_max = stiff.iter().fold(300e6, |a: f64, &b| a.max(b)) * 1e-6;
    let s_min = stiff.iter().fold(f64::INFINITY, |a: f64, &b| a.min(b)) * 1e-6;
    s = s.with_y_range((s_min * 0.8).max(s_max * 1e-3), s_max * 1.25);
    let defl = all(|c| &c.deflection_m);
    let d_max = defl.iter().fold(4e-3, |a: f64, &b| a.max(b)) * 1e3;
    d = d.with_y_range(0.05, d_max.min(50.0) * 1.25);
    s = s.series(
        "Superpave limit 300 MPa",
        vec![(t0, 300.0), (t1, 300.0)],
        Mark::DashedLine,
    );
    d = d
        .series(
            "standard window 0.08 mm",
            vec![(t0, 0.08), (t1, 0.08)],
            Mark::DashedLine,
        )
        .series(
            "standard window 4 mm",
            vec![(t0, 4.0), (t1, 4.0)],
            Mark::DashedLine,
        );
    (s, d)
}

/// Fixed decimals, or scientific notation for the huge deflections of a relaxed fluid.
fn num(x: f64, decimals: usize) -> String {
    if x.abs() >= 1e5 {
        format!("{x:.3e}")
    } else {
        format!("{x:.decimals$}")
    }
}

fn summary(f: &BbrFile) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "scene {}: {} particles, {} bonds ({}), load {} N; Eq. 14 with the modelled span {:.2} mm, width {:.2} mm, height {:.2} mm",
        f.scene,
        f.particles,
        f.bonds,
        f.bond_model,
        f.load_n,
        f.eq14_span_m * 1e3,
        f.eq14_width_m * 1e3,
        f.eq14_height_m * 1e3
    );
    for r in f.materials {
        let k = &r.key_time;
        let _ = writeln!(
            s,
            "{} ({}), key-time modulus: {:?}",
            r.material.name,
            r.material.source.as_deref().unwrap_or(""),
            r.key_modulus
        );
        let _ = writeln!(
            s,
            "  {:>7} {:>11} {:>13} {:>11} {:>14} {:>11} {:>9}",
            "t (s)",
            "E_key (MPa)",
            "defl key (mm)",
            "S key (MPa)",
            "defl creep (mm)",
            "S creep (MPa)",
            "S key/creep-1"
        );
        for i in 0..k.curve.times_s.len() {
            let e = k
                .curve
                .modulus_pa
                .as_ref()
                .map(|m| m[i] * 1e-6)
                .unwrap_or(f64::NAN);
            let (cd, cs, ex) = match &r.creep {
                Some(c) => (
                    num(c.method.curve.deflection_m[i] * 1e3, 5),
                    num(c.method.curve.stiffness_pa[i] * 1e-6, 3),
                    format!("{:+.2} %", 100.0 * c.key_time_stiffness_excess[i]),
                ),
                None => ("-".into(), "-".into(), "-".into()),
            };
            let _ = writeln!(
                s,
                "  {:>7} {:>11} {:>13} {:>11} {:>14} {:>11} {:>9}",
                k.curve.times_s[i],
                num(e, 3),
                num(k.curve.deflection_m[i] * 1e3, 5),
                num(k.curve.stiffness_pa[i] * 1e-6, 3),
                cd,
                cs,
                ex
            );
        }
        let verdict = |m: &Method| {
            format!(
                "S(60) = {:.2} MPa ({}), m(60) = {:.4} ({}): {}",
                m.superpave.s60_pa * 1e-6,
                if m.superpave.stiffness_ok {
                    "<= 300"
                } else {
                    "> 300"
                },
                m.superpave.m60,
                if m.superpave.m_value_ok {
                    ">= 0.300"
                } else {
                    "< 0.300"
                },
                if m.superpave.pass {
                    "passes Superpave"
                } else {
                    "fails Superpave"
                }
            )
        };
        let _ = writeln!(s, "  key-time: {}", verdict(k));
        if let Some(c) = &r.creep {
            let _ = writeln!(s, "  creep:    {}", verdict(&c.method));
            let _ = writeln!(
                s,
                "  creep run: {} steps, equilibrium residual <= {:.1e}, within {:.1e} of the correspondence principle; m_key - m_creep = {:+.4}",
                c.steps, c.max_relative_residual, c.max_deviation_from_correspondence, c.key_time_m_minus_creep_m
            );
            for w in &c.method.warnings {
                let _ = writeln!(s, "  warning (creep): {w}");
            }
        }
        for w in &k.warnings {
            let _ = writeln!(s, "  warning (key-time): {w}");
        }
    }
    s
}
