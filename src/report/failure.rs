//! The files of a failure run (`bbr-dem fail`): the load-deflection curve (CSV, SVG), the
//! summary (failure.json), the broken bonds (one row per break, and per step) and a VTK of the
//! break points so that the crack path opens in ParaView next to the final beam.vtk.

use crate::error::{Error, Result};
use crate::model::spec::{LoadHistory, Strength};
use crate::model::Model;
use crate::report::plot::{Chart, Mark};
use crate::solver::failure::{BreakEvent, Energy, FailureRun, Peak, SearchStats};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// failure.json.
#[derive(Debug, Serialize)]
pub struct FailureFile {
    pub scene: String,
    pub bond_model: &'static str,
    pub particles: usize,
    pub bonds: usize,
    pub strength: Option<Strength>,
    pub loading: Option<LoadHistory>,
    /// The peak of the load-deflection curve; None under a static load (no loading history),
    /// which is applied whole at step 0: its largest load is the load itself, at no deflection.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak: Option<Peak>,
    /// The state the run ended in: under a static load that breaks nothing, the answer.
    pub final_state: FinalState,
    /// The first part to break (None: nothing broke).
    pub first_break: Option<BreakEvent>,
    pub broken_parts: usize,
    /// Bonds with every part broken.
    pub fully_broken_bonds: usize,
    pub energy: Energy,
    pub neighbour_search: SearchStats,
    pub steps: u64,
    pub dt_s: f64,
    pub simulated_time_s: f64,
    pub stop: String,
    pub wall_time_s: f64,
    /// (phase, wall seconds) of the solver: setup, time stepping.
    pub timings_s: Vec<(String, f64)>,
    pub damping: String,
}

/// The last point of the load-deflection curve.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct FinalState {
    pub step: u64,
    pub load_n: f64,
    pub deflection_m: f64,
    pub load_point_displacement_m: f64,
    pub broken_parts: usize,
    /// Whether the run met its criterion there (under a static load: static, its residual
    /// below the tolerance).
    pub converged: bool,
}

impl FailureFile {
    pub fn new(model: &Model, run: &FailureRun, wall_time_s: f64) -> FailureFile {
        let info = &run.result.info;
        let mut parts_per_bond = std::collections::HashMap::<usize, usize>::new();
        for b in &run.breaks {
            *parts_per_bond.entry(b.bond).or_default() += 1;
        }
        let need = if model.bond_model == crate::model::BondModel::ParallelBond {
            2
        } else {
            1
        };
        FailureFile {
            scene: model.name.clone(),
            bond_model: model.bond_model.name(),
            particles: model.particles.len(),
            bonds: model.bonds.len(),
            strength: model.strength,
            loading: model.history,
            peak: model.history.is_some().then_some(run.peak),
            final_state: final_state(run),
            first_break: run.breaks.first().copied(),
            broken_parts: run.breaks.len(),
            fully_broken_bonds: parts_per_bond.values().filter(|&&k| k >= need).count(),
            energy: run.energy,
            neighbour_search: run.search,
            steps: run.steps,
            dt_s: run.dt_s,
            simulated_time_s: info
                .get("simulated_time_s")
                .and_then(|v| v.as_f64())
                .unwrap_or(0.0),
            stop: run.stop.clone(),
            wall_time_s,
            timings_s: run.result.timings_s.clone(),
            damping: info
                .get("damping")
                .and_then(|v| v.as_str())
                .unwrap_or("")
                .to_string(),
        }
    }

    /// A few lines for the terminal.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{} ({}, {} balls, {} bonds): {} steps of {:.3e} s, {:.1} s wall\n",
            self.scene,
            self.bond_model,
            self.particles,
            self.bonds,
            self.steps,
            self.dt_s,
            self.wall_time_s
        );
        let f = &self.final_state;
        match &self.peak {
            Some(p) => {
                s += &format!(
                    "  peak load {:.6e} N at midspan deflection {:.6e} m (step {})\n",
                    p.load_n, p.deflection_m, p.step
                );
            }
            None => {
                s += &format!(
                    "  static load {:.6e} N, applied whole at step 0 (no loading history in [load]): \
                     no peak to find\n",
                    f.load_n
                );
            }
        }
        s += &format!(
            "  final state (step {}{}): load {:.6e} N, midspan deflection {:.6e} m, load-point \
             displacement {:.6e} m\n",
            f.step,
            if f.converged { "" } else { ", NOT converged" },
            f.load_n,
            f.deflection_m,
            f.load_point_displacement_m
        );
        match &self.first_break {
            Some(b) => {
                let x = b.reference_position_m;
                s += &format!(
                    "  first break: bond {} ({:?} {:?}) at ({:.4e}, {:.4e}, {:.4e}) m of the undeformed beam, load {:.6e} N, step {}\n",
                    b.bond, b.part, b.mode, x[0], x[1], x[2], b.load_n, b.step
                );
            }
            None => s += "  no bond broke\n",
        }
        s += &format!(
            "  {} parts broken ({} bonds fully); energy: work {:.4e} J = stored {:.4e} + kinetic {:.4e} + dissipated {:.4e} (balance {:.2e})\n",
            self.broken_parts,
            self.fully_broken_bonds,
            self.energy.work_of_load_j,
            self.energy.stored_j,
            self.energy.kinetic_j,
            self.energy.dissipated_j,
            self.energy.balance_relative
        );
        s += &format!(
            "  neighbour search: {} runs, {:.3} s, {} contacts made\n  end: {}\n",
            self.neighbour_search.searches,
            self.neighbour_search.seconds,
            self.neighbour_search.contacts_made,
            self.stop
        );
        s
    }
}

/// The last point of the run's curve (the stepper always keeps it).
fn final_state(run: &FailureRun) -> FinalState {
    let converged = run.result.convergence.converged;
    match run.curve.last() {
        Some(c) => FinalState {
            step: c.step,
            load_n: c.load_n,
            deflection_m: c.deflection_m,
            load_point_displacement_m: c.load_point_displacement_m,
            broken_parts: c.broken_parts,
            converged,
        },
        None => FinalState {
            converged,
            ..Default::default()
        },
    }
}

fn num(v: f64) -> String {
    ryu::Buffer::new().format(v).to_string()
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> Error + '_ {
    move |e| Error::Other(format!("{}: {e}", path.display()))
}

/// load_deflection.csv
pub fn write_curve_csv(path: &Path, run: &FailureRun) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(csv_err(path))?;
    w.write_record([
        "step",
        "time_s",
        "load_n",
        "load_point_displacement_m",
        "deflection_m",
        "broken_parts",
        "kinetic_j",
        "work_of_load_j",
        "stored_j",
        "dissipated_j",
    ])
    .map_err(csv_err(path))?;
    for c in &run.curve {
        w.write_record([
            c.step.to_string(),
            num(c.time_s),
            num(c.load_n),
            num(c.load_point_displacement_m),
            num(c.deflection_m),
            c.broken_parts.to_string(),
            num(c.kinetic_j),
            num(c.work_of_load_j),
            num(c.stored_j),
            num(c.dissipated_j),
        ])
        .map_err(csv_err(path))?;
    }
    w.flush().map_err(io(path))
}

/// breaks.csv: one row per broken part.
pub fn write_breaks_csv(path: &Path, run: &FailureRun) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(csv_err(path))?;
    w.write_record([
        "step",
        "time_s",
        "bond",
        "i",
        "j",
        "part",
        "mode",
        "value",
        "strength",
        "x_m",
        "y_m",
        "z_m",
        "x0_m",
        "y0_m",
        "z0_m",
        "load_n",
        "deflection_m",
        "released_j",
    ])
    .map_err(csv_err(path))?;
    for b in &run.breaks {
        w.write_record([
            b.step.to_string(),
            num(b.time_s),
            b.bond.to_string(),
            b.i.to_string(),
            b.j.to_string(),
            word(&b.part),
            word(&b.mode),
            num(b.value),
            num(b.strength),
            num(b.position_m[0]),
            num(b.position_m[1]),
            num(b.position_m[2]),
            num(b.reference_position_m[0]),
            num(b.reference_position_m[1]),
            num(b.reference_position_m[2]),
            num(b.load_n),
            num(b.deflection_m),
            num(b.released_j),
        ])
        .map_err(csv_err(path))?;
    }
    w.flush().map_err(io(path))
}

/// The serde name of a unit enum.
fn word<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// broken_per_step.csv: the steps at which parts broke, with the count and the running total.
pub fn write_per_step_csv(path: &Path, run: &FailureRun) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(csv_err(path))?;
    w.write_record([
        "step",
        "time_s",
        "load_n",
        "broken_this_step",
        "broken_total",
    ])
    .map_err(csv_err(path))?;
    let mut total = 0;
    let mut k = 0;
    while k < run.breaks.len() {
        let b = run.breaks[k];
        let m = run.breaks[k..]
            .iter()
            .take_while(|x| x.step == b.step)
            .count();
        total += m;
        w.write_record([
            b.step.to_string(),
            num(b.time_s),
            num(b.load_n),
            m.to_string(),
            total.to_string(),
        ])
        .map_err(csv_err(path))?;
        k += m;
    }
    w.flush().map_err(io(path))
}

/// broken_bonds.vtk: one vertex per broken part at its contact point, with the break step, the
/// load at the break, the part (0 contact bond, 1 parallel bond) and the mode (0 tension,
/// 1 shear).
pub fn write_breaks_vtk(path: &Path, model: &Model, run: &FailureRun) -> Result<()> {
    let n = run.breaks.len();
    let mut out = String::with_capacity(200 + n * 120);
    out += "# vtk DataFile Version 3.0\n";
    out += &format!(
        "bbr-dem {} broken bonds\nASCII\nDATASET POLYDATA\n",
        crate::names::one_line(&model.name)
    );
    out += &format!("POINTS {n} double\n");
    for b in &run.breaks {
        out += &format!(
            "{} {} {}\n",
            num(b.position_m[0]),
            num(b.position_m[1]),
            num(b.position_m[2])
        );
    }
    out += &format!("VERTICES {n} {}\n", 2 * n);
    for k in 0..n {
        out += &format!("1 {k}\n");
    }
    if n > 0 {
        out += &format!("POINT_DATA {n}\n");
        let field = |out: &mut String, name: &str, f: &dyn Fn(&BreakEvent) -> f64| {
            *out += &format!("SCALARS {name} double 1\nLOOKUP_TABLE default\n");
            for b in &run.breaks {
                *out += &num(f(b));
                out.push('\n');
            }
        };
        field(&mut out, "break_step", &|b| b.step as f64);
        field(&mut out, "break_time_s", &|b| b.time_s);
        field(&mut out, "load_at_break_n", &|b| b.load_n);
        field(&mut out, "part_parallel", &|b| {
            (b.part == crate::solver::failure::strength::Part::ParallelBond) as u8 as f64
        });
        field(&mut out, "mode_shear", &|b| {
            (b.mode == crate::solver::failure::strength::Mode::Shear) as u8 as f64
        });
    }
    let mut f = std::fs::File::create(path).map_err(io(path))?;
    f.write_all(out.as_bytes()).map_err(io(path))
}

/// load_deflection.svg: load against midspan deflection, with the peak (the final state under
/// a static load) and the first break.
pub fn write_curve_svg(path: &Path, model: &Model, run: &FailureRun) -> Result<()> {
    let pts: Vec<(f64, f64)> = run
        .curve
        .iter()
        .map(|c| (c.deflection_m, c.load_n))
        .collect();
    let mut chart = Chart::new(
        &format!("{}: load-deflection", model.name),
        "midspan deflection (m)",
        "load (N)",
    )
    .line("native-explicit", pts);
    chart = if model.history.is_some() {
        chart.series(
            "peak",
            vec![(run.peak.deflection_m, run.peak.load_n)],
            Mark::Points,
        )
    } else {
        let f = final_state(run);
        chart.series(
            "final state",
            vec![(f.deflection_m, f.load_n)],
            Mark::Points,
        )
    };
    if let Some(b) = run.breaks.first() {
        chart = chart.series(
            "first break",
            vec![(b.deflection_m, b.load_n)],
            Mark::Points,
        );
    }
    chart.write_svg(path)
}

/// Every file of a failure run into `dir`.
pub fn write_all(dir: &Path, model: &Model, run: &FailureRun, file: &FailureFile) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    crate::report::output::write_json(&dir.join("failure.json"), file)?;
    write_curve_csv(&dir.join("load_deflection.csv"), run)?;
    write_curve_svg(&dir.join("load_deflection.svg"), model, run)?;
    write_breaks_csv(&dir.join("breaks.csv"), run)?;
    write_per_step_csv(&dir.join("broken_per_step.csv"), run)?;
    write_breaks_vtk(&dir.join("broken_bonds.vtk"), model, run)?;
    crate::report::output::write_vtk(&dir.join("beam.vtk"), model, &run.result)
}
