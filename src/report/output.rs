//! Files of one run: result.json (measures, theory, errors, timings), particles.csv, bonds.csv and
//! beam.vtk (balls with displacement, rotation and stress, for ParaView).

use crate::error::{Error, Result};
use crate::measure::{self, Measures};
use crate::model::loadcase::CaseValues;
use crate::model::Model;
use crate::result::{Convergence, Kinematics, OutsideRun, Provenance, Reduced, RunResult};
use crate::theory::loadcase::CaseTheory;
use crate::theory::{relative_error, Theory};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// A relative error, or, where it has no value, why: result.json then holds
/// `{"not_defined": "because ..."}` in place of the number (never a NaN or a null).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RelativeError {
    Value(f64),
    NotDefined { not_defined: String },
}

impl RelativeError {
    /// (measured - expected) / expected, or why it is not defined.
    pub fn of(measured: f64, expected: f64, zero_because: &str) -> RelativeError {
        let why = if expected == 0.0 {
            format!("because the expected value is 0: {zero_because}")
        } else if !expected.is_finite() {
            format!("because the expected value is {expected}")
        } else if !measured.is_finite() {
            format!("because the measured value is {measured}")
        } else {
            return RelativeError::Value(relative_error(measured, expected));
        };
        RelativeError::NotDefined { not_defined: why }
    }

    pub fn value(&self) -> Option<f64> {
        match self {
            RelativeError::Value(v) => Some(*v),
            RelativeError::NotDefined { .. } => None,
        }
    }

    /// As a percentage for the terminal, or "not defined (why)".
    pub fn percent(&self) -> String {
        match self {
            RelativeError::Value(v) => format!("{:+.3} %", 100.0 * v),
            RelativeError::NotDefined { not_defined } => format!("not defined ({not_defined})"),
        }
    }
}

/// Relative errors, (measured - expected) / expected.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Errors {
    pub deflection_vs_euler_bernoulli: RelativeError,
    pub deflection_vs_timoshenko: RelativeError,
    pub deflection_vs_timoshenko_discrete: RelativeError,
    pub sigma11_bottom_vs_eq8: RelativeError,
    pub sigma11_bottom_vs_eq8_discrete: RelativeError,
    /// Top layer against -Eq. 8 * n/(n+1).
    pub sigma11_top_vs_eq8_discrete: RelativeError,
    /// Eq. 14 stiffness against the homogenised E_x.
    pub stiffness_eq14_vs_e_x: RelativeError,
    /// (R_left + R_right - P) / P.
    pub reactions_vs_load: RelativeError,
    /// Against the discrete beam theory of the section (docs/BEAM_THEORY.md).
    pub deflection_vs_discrete: RelativeError,
    pub sigma11_bottom_vs_discrete: RelativeError,
    /// Top layer against the discrete beam theory without the load's local compression.
    pub sigma11_top_vs_discrete: RelativeError,
}

impl Errors {
    /// Every error not defined: the three-point theory these hold the measures to does not
    /// apply to load case `case` (its own theory is `ResultFile::load_case`).
    fn not_applicable(case: &str) -> Errors {
        let n = || RelativeError::NotDefined {
            not_defined: format!(
                "the three-point bending theory does not apply to load case \"{case}\" \
                 (see load_case)"
            ),
        };
        Errors {
            deflection_vs_euler_bernoulli: n(),
            deflection_vs_timoshenko: n(),
            deflection_vs_timoshenko_discrete: n(),
            sigma11_bottom_vs_eq8: n(),
            sigma11_bottom_vs_eq8_discrete: n(),
            sigma11_top_vs_eq8_discrete: n(),
            stiffness_eq14_vs_e_x: n(),
            reactions_vs_load: n(),
            deflection_vs_discrete: n(),
            sigma11_bottom_vs_discrete: n(),
            sigma11_top_vs_discrete: n(),
        }
    }
}

/// The content of result.json.
#[derive(Debug, Clone, Serialize)]
pub struct ResultFile {
    pub scene: String,
    pub engine: String,
    pub model: String,
    pub kinematics: Kinematics,
    pub particles: usize,
    pub bonds: usize,
    pub dofs: usize,
    pub free_dofs: usize,
    pub load_n: f64,
    pub youngs_modulus_pa: f64,
    pub deflection_m: f64,
    pub sigma11_layers_pa: Vec<f64>,
    pub sigma11_bottom_pa: f64,
    pub sigma11_top_pa: f64,
    /// Eq. 8 and Eq. 14: three-point bending's; absent for the other load cases.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eq8_pa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_eq14_pa: Option<f64>,
    pub reaction_left_n: f64,
    pub reaction_right_n: f64,
    pub theory: Theory,
    pub errors: Errors,
    pub convergence: Convergence,
    /// "converged", or "NOT converged: why" (the answer is then no static one; `run` exits 3).
    pub verdict: String,
    pub timings_s: serde_json::Map<String, serde_json::Value>,
    pub wall_time_s: f64,
    pub info: serde_json::Map<String, serde_json::Value>,
    /// What was solved in place of the whole model, if anything.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reduction: Option<Reduced>,
    /// An outside code's run: its stop, run directory and wall time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outside: Option<OutsideRun>,
    /// The outside code that produced the answer, as it reported itself.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
    pub deflection_profile: Vec<(f64, f64)>,
    /// A load case other than three-point bending: its measures, theory and errors.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_case: Option<CaseResult>,
}

/// A load case's part of result.json (docs/LOAD_CASES.md).
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    pub case: &'static str,
    /// The case's own measures (only those it defines).
    pub measured: CaseValues,
    pub theory: CaseTheory,
    /// (measured - theory) / theory of each measure both define.
    pub relative_error: CaseValues,
    /// Midspan deflection and sigma11 against the case's theory, where it has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deflection_vs_theory: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma11_bottom_vs_theory: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma11_top_vs_theory: Option<f64>,
}

impl CaseResult {
    pub fn new(measures: &Measures, theory: CaseTheory) -> CaseResult {
        let rel = |m: Option<f64>, t: Option<f64>| match (m, t) {
            (Some(m), Some(t)) if t != 0.0 => Some((m - t) / t),
            _ => None,
        };
        let (m, e) = (&measures.case, &theory.expected);
        CaseResult {
            case: theory.case,
            measured: *m,
            relative_error: CaseValues {
                tip_deflection_m: rel(m.tip_deflection_m, e.tip_deflection_m),
                root_sigma11_bottom_pa: rel(m.root_sigma11_bottom_pa, e.root_sigma11_bottom_pa),
                root_sigma11_top_pa: rel(m.root_sigma11_top_pa, e.root_sigma11_top_pa),
                curvature_per_m: rel(m.curvature_per_m, e.curvature_per_m),
                elongation_m: rel(m.elongation_m, e.elongation_m),
                axial_strain_m_per_m: rel(m.axial_strain_m_per_m, e.axial_strain_m_per_m),
                lateral_strain_m_per_m: rel(m.lateral_strain_m_per_m, e.lateral_strain_m_per_m),
                twist_angle_rad: rel(m.twist_angle_rad, e.twist_angle_rad),
                twist_rate_rad_per_m: rel(m.twist_rate_rad_per_m, e.twist_rate_rad_per_m),
                torque_nm: rel(m.torque_nm, e.torque_nm),
            },
            deflection_vs_theory: rel(Some(measures.deflection_m), theory.deflection_m),
            sigma11_bottom_vs_theory: rel(
                Some(measures.sigma11_bottom_pa),
                theory.sigma11_bottom_pa,
            ),
            sigma11_top_vs_theory: rel(Some(measures.sigma11_top_pa), theory.sigma11_top_pa),
            theory,
        }
    }

    /// The case's lines of the terminal summary.
    pub fn summary(&self) -> String {
        let mut s = format!("  load case {}:\n", self.case);
        let pct = |x: Option<f64>| match x {
            Some(v) => format!("{:+.4} %", 100.0 * v),
            None => "no theory".into(),
        };
        let e = self.theory.expected.named();
        let r = self.relative_error.named();
        for (k, (name, v)) in self.measured.named().into_iter().enumerate() {
            if let Some(v) = v {
                s += &format!(
                    "    {name:<24} {v:.6e}   vs theory {}: {}\n",
                    e[k].1.map(|t| format!("{t:.6e}")).unwrap_or("-".into()),
                    pct(r[k].1)
                );
            }
        }
        for (name, t, r) in [
            (
                "midspan deflection_m",
                self.theory.deflection_m,
                self.deflection_vs_theory,
            ),
            (
                "midspan sigma11_bottom_pa",
                self.theory.sigma11_bottom_pa,
                self.sigma11_bottom_vs_theory,
            ),
            (
                "midspan sigma11_top_pa",
                self.theory.sigma11_top_pa,
                self.sigma11_top_vs_theory,
            ),
        ] {
            if let Some(t) = t {
                s += &format!("    {name:<24} vs theory {t:.6e}: {}\n", pct(r));
            }
        }
        let t = &self.theory;
        for (name, v) in [
            ("EI_d (N m^2)", t.bending_stiffness_nm2),
            ("GA_d (N)", t.shear_stiffness_n),
            ("EA_d (N)", t.axial_stiffness_n),
            ("GJ_d (N m^2)", t.torsional_stiffness_nm2),
            (
                "GJ homogenised (N m^2)",
                t.homogenised_torsional_stiffness_nm2,
            ),
        ] {
            if let Some(v) = v {
                s += &format!("    {name} {v:.6e}\n");
            }
        }
        s
    }
}

impl ResultFile {
    pub fn new(
        model: &Model,
        result: &RunResult,
        measures: &Measures,
        extra_timings: &[(String, f64)],
    ) -> Self {
        let theory = Theory::of(model);
        let three_point = model.load_case.is_three_point();
        let one_layer = if theory.layers <= 1 {
            "the beam has one layer (lattice.nz = 1): no top and bottom layers, and the lattice \
             carries no layer forces for Eq. 8 x n/(n+1) to compare with"
        } else {
            "the closed form gives 0 for this beam"
        };
        let no_load = "the beam carries no static load";
        let errors = Errors {
            deflection_vs_euler_bernoulli: RelativeError::of(
                measures.deflection_m,
                theory.euler_bernoulli_m,
                no_load,
            ),
            deflection_vs_timoshenko: RelativeError::of(
                measures.deflection_m,
                theory.timoshenko_m,
                no_load,
            ),
            deflection_vs_timoshenko_discrete: RelativeError::of(
                measures.deflection_m,
                theory.timoshenko_discrete_m,
                no_load,
            ),
            sigma11_bottom_vs_eq8: RelativeError::of(
                measures.sigma11_bottom_pa,
                theory.eq8_pa,
                no_load,
            ),
            sigma11_bottom_vs_eq8_discrete: RelativeError::of(
                measures.sigma11_bottom_pa,
                theory.eq8_discrete_pa,
                one_layer,
            ),
            sigma11_top_vs_eq8_discrete: RelativeError::of(
                measures.sigma11_top_pa,
                -theory.eq8_discrete_pa,
                one_layer,
            ),
            stiffness_eq14_vs_e_x: RelativeError::of(
                measures.stiffness_eq14_pa,
                theory.e_x_pa,
                "the homogenised modulus is 0",
            ),
            reactions_vs_load: RelativeError::of(
                measures.reaction_left_n + measures.reaction_right_n,
                model.total_load_n,
                no_load,
            ),
            deflection_vs_discrete: RelativeError::of(
                measures.deflection_m,
                theory.discrete.deflection_m,
                no_load,
            ),
            sigma11_bottom_vs_discrete: RelativeError::of(
                measures.sigma11_bottom_pa,
                theory.discrete.sigma11_bottom_pa,
                one_layer,
            ),
            sigma11_top_vs_discrete: RelativeError::of(
                measures.sigma11_top_pa,
                theory.discrete.sigma11_top_pa,
                one_layer,
            ),
        };
        let errors = if three_point {
            errors
        } else {
            Errors::not_applicable(model.load_case.name())
        };
        let mut timings = serde_json::Map::new();
        let mut wall = 0.0;
        for (phase, t) in extra_timings.iter().chain(&result.timings_s) {
            let prev = timings.get(phase).and_then(|v| v.as_f64()).unwrap_or(0.0);
            timings.insert(phase.clone(), (prev + t).into());
            wall += t;
        }
        ResultFile {
            scene: model.name.clone(),
            engine: result.engine.clone(),
            model: model.bond_model.name().into(),
            kinematics: result.kinematics,
            particles: model.particles.len(),
            bonds: model.bonds.len(),
            dofs: model.dofs(),
            free_dofs: model.free_dofs(),
            load_n: model.total_load_n,
            youngs_modulus_pa: model.youngs_modulus_pa,
            deflection_m: measures.deflection_m,
            sigma11_layers_pa: measures.sigma11_layers_pa.clone(),
            sigma11_bottom_pa: measures.sigma11_bottom_pa,
            sigma11_top_pa: measures.sigma11_top_pa,
            eq8_pa: three_point.then_some(theory.eq8_pa),
            stiffness_eq14_pa: three_point.then_some(measures.stiffness_eq14_pa),
            reaction_left_n: measures.reaction_left_n,
            reaction_right_n: measures.reaction_right_n,
            theory,
            errors,
            convergence: result.convergence.clone(),
            verdict: match result.convergence.not_converged_reason() {
                None => "converged".into(),
                Some(why) => format!("NOT converged: {why}"),
            },
            timings_s: timings,
            wall_time_s: wall,
            info: result.info.clone(),
            reduction: result.reduction.clone(),
            outside: result.outside.clone(),
            provenance: result.provenance.clone(),
            deflection_profile: measures.deflection_profile.clone(),
            load_case: CaseTheory::of(model).map(|t| CaseResult::new(measures, t)),
        }
    }

    /// The three-point bending lines of the summary: each measure against its theory.
    fn three_point_summary(&self) -> String {
        let t = &self.theory;
        let e = &self.errors;
        let pct = |x: &RelativeError| x.percent();
        let mut s = String::new();
        s += &format!(
            "  midspan deflection   {:.6e} m   vs Timoshenko (discrete I + bond bending) {:.6e} m: {}   (EB {:.6e}: {}, Timoshenko {:.6e}: {})\n",
            self.deflection_m,
            t.timoshenko_discrete_m,
            pct(&e.deflection_vs_timoshenko_discrete),
            t.euler_bernoulli_m,
            pct(&e.deflection_vs_euler_bernoulli),
            t.timoshenko_m,
            pct(&e.deflection_vs_timoshenko)
        );
        s += &format!(
            "  sigma11 bottom layer {:.6e} Pa  vs Eq. 8 {:.6e} Pa: {}   vs Eq. 8 x n/(n+1) x {:.5} (bond-force share) = {:.6e} Pa: {}\n",
            self.sigma11_bottom_pa,
            t.eq8_pa,
            pct(&e.sigma11_bottom_vs_eq8),
            t.force_share,
            t.eq8_discrete_pa,
            pct(&e.sigma11_bottom_vs_eq8_discrete)
        );
        s += &format!(
            "  sigma11 top layer    {:.6e} Pa  vs the same, negative: {}\n",
            self.sigma11_top_pa,
            pct(&e.sigma11_top_vs_eq8_discrete)
        );
        let db = &t.discrete;
        s += &format!(
            "  discrete beam (EI_d {:.4e} N m^2, GA_d {:.4e} N): deflection {:.6e} m: {}   sigma11 bottom {:.6e} Pa (Eq. 8 x {:.5}): {}   top {:.6e} Pa: {}\n",
            db.bending_stiffness_nm2,
            db.shear_stiffness_n,
            db.deflection_m,
            pct(&e.deflection_vs_discrete),
            db.sigma11_bottom_pa,
            db.eq8_factor,
            pct(&e.sigma11_bottom_vs_discrete),
            db.sigma11_top_pa,
            pct(&e.sigma11_top_vs_discrete)
        );
        if let Some(note) = db.range_note() {
            s += &format!("    {note}\n");
        }
        s += &format!(
            "  S (Eq. 14)           {:.6e} Pa  vs homogenised E_x {:.6e} Pa: {}   (G = {:.6e} Pa)\n",
            self.stiffness_eq14_pa.unwrap_or(f64::NAN),
            t.e_x_pa,
            pct(&e.stiffness_eq14_vs_e_x),
            t.g_pa
        );
        s += &format!(
            "  reactions {:.6e} + {:.6e} N = load {}\n",
            self.reaction_left_n,
            self.reaction_right_n,
            pct(&e.reactions_vs_load)
        );
        s
    }

    /// A few lines for the terminal.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        s += &format!(
            "{} | engine {} | model {} ({:?})\n",
            self.scene, self.engine, self.model, self.kinematics
        );
        s += &format!(
            "  balls {} | bonds {} | DOFs {} ({} free) | load {:.6} N\n",
            self.particles, self.bonds, self.dofs, self.free_dofs, self.load_n
        );
        if let Some(case) = &self.load_case {
            s += &format!(
                "  midspan deflection   {:.6e} m   sigma11 bottom layer {:.6e} Pa   top layer {:.6e} Pa\n",
                self.deflection_m, self.sigma11_bottom_pa, self.sigma11_top_pa
            );
            s += &case.summary();
            s += &format!(
                "  reactions {:.6e} (ix = 0) + {:.6e} (ix = nx - 1) N along z\n",
                self.reaction_left_n, self.reaction_right_n
            );
        } else {
            s += &self.three_point_summary();
        }
        if let Some(red) = &self.reduction {
            if red.planes.is_empty() {
                s += "  full model solved\n";
            } else {
                s += &format!(
                    "  solved on {} of {} balls by symmetry: {} (exact; --full-model solves them all)\n",
                    red.representatives,
                    self.particles,
                    red.planes.join(", ")
                );
            }
            for note in &red.notes {
                s += &format!("    {note}\n");
            }
        }
        if let Some(r) = self.convergence.residual {
            s += &format!(
                "  residual {:.3e}{}{}\n",
                r,
                self.convergence
                    .steps
                    .map(|n| format!(" after {n} steps"))
                    .unwrap_or_default(),
                if self.convergence.converged {
                    ""
                } else {
                    " (NOT converged)"
                }
            );
        }
        let phases: Vec<String> = self
            .timings_s
            .iter()
            .map(|(k, v)| format!("{k} {:.3}", v.as_f64().unwrap_or(0.0)))
            .collect();
        s += &format!(
            "  wall time {:.3} s: {}\n",
            self.wall_time_s,
            phases.join(", ")
        );
        s
    }
}

/// Shortest text that reads back to the same f64 (full precision, and fast).
fn num(v: f64) -> String {
    ryu::Buffer::new().format(v).to_string()
}

fn push_num(out: &mut String, v: f64) {
    out.push_str(ryu::Buffer::new().format(v));
}

fn create(path: &Path) -> Result<std::io::BufWriter<std::fs::File>> {
    let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    Ok(std::io::BufWriter::new(f))
}

pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut w = create(path)?;
    serde_json::to_writer_pretty(&mut w, value)
        .map_err(|e| Error::Other(format!("{}: {e}", path.display())))?;
    writeln!(w).map_err(|e| Error::io(path, e))?;
    w.flush().map_err(|e| Error::io(path, e))
}

/// id, x_m, y_m, z_m, ux_m, uy_m, uz_m[, rx_rad, ry_rad, rz_rad]
pub fn write_particles_csv(path: &Path, model: &Model, result: &RunResult) -> Result<()> {
    let io = |e: csv::Error| Error::Other(format!("{}: {e}", path.display()));
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    let mut header = vec!["id", "x_m", "y_m", "z_m", "ux_m", "uy_m", "uz_m"];
    if result.rotation_rad.is_some() {
        header.extend(["rx_rad", "ry_rad", "rz_rad"]);
    }
    w.write_record(&header).map_err(io)?;
    for (p, part) in model.particles.iter().enumerate() {
        let x = part.position_m;
        let u = result.displacement_m[p];
        let mut rec = vec![p.to_string()];
        rec.extend(x.iter().chain(&u).map(|&v| num(v)));
        if let Some(rot) = &result.rotation_rad {
            rec.extend(rot[p].iter().map(|&v| num(v)));
        }
        w.write_record(&rec).map_err(io)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// i, j, kind, normal_n (tension +), shear_n, bending_nm, twist_nm (magnitudes, initial frame),
/// and the force on i as a vector.
pub fn write_bonds_csv(path: &Path, model: &Model, result: &RunResult) -> Result<()> {
    let io = |e: csv::Error| Error::Other(format!("{}: {e}", path.display()));
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    w.write_record([
        "i",
        "j",
        "kind",
        "normal_n",
        "shear_n",
        "bending_nm",
        "twist_nm",
        "fx_on_i_n",
        "fy_on_i_n",
        "fz_on_i_n",
    ])
    .map_err(io)?;
    for (b, f) in model.bonds.iter().zip(&result.bond_forces) {
        let n = model.bond_normal(b);
        let norm = |v: [f64; 3]| crate::model::law::dot(v, v).sqrt();
        let kind = match b.kind {
            crate::model::lattice::BondKind::Axis => "axis",
            crate::model::lattice::BondKind::FaceDiagonal => "diagonal",
        };
        w.write_record([
            b.i.to_string(),
            b.j.to_string(),
            kind.to_string(),
            num(f.normal_n(n)),
            num(norm(f.shear_n(n))),
            num(norm(f.bending_nm(n))),
            num(f.twist_nm(n)),
            num(f.force_on_i_n[0]),
            num(f.force_on_i_n[1]),
            num(f.force_on_i_n[2]),
        ])
        .map_err(io)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// Legacy VTK polydata of the balls: radius, displacement, rotation, per-ball stress tensor,
/// sigma11 and |u|; open in ParaView and glyph by radius (the paper's Figs. 8-9).
pub fn write_vtk(path: &Path, model: &Model, result: &RunResult) -> Result<()> {
    let mut w = create(path)?;
    let stress = measure::ball_stress(model, &result.bond_forces);
    let n = model.particles.len();
    let mut out = String::with_capacity(n * 300);
    let line = |out: &mut String, vals: &[f64]| {
        for (k, &v) in vals.iter().enumerate() {
            if k > 0 {
                out.push(' ');
            }
            push_num(out, v);
        }
        out.push('\n');
    };
    out += "# vtk DataFile Version 3.0\n";
    out += &format!(
        "bbr-dem {} {}\nASCII\nDATASET POLYDATA\n",
        crate::names::one_line(&model.name),
        crate::names::one_line(&result.engine)
    );
    out += &format!("POINTS {n} double\n");
    for p in &model.particles {
        line(&mut out, &p.position_m);
    }
    out += &format!("VERTICES {n} {}\n", 2 * n);
    for p in 0..n {
        out += &format!("1 {p}\n");
    }
    out += &format!("POINT_DATA {n}\nSCALARS radius_m double 1\nLOOKUP_TABLE default\n");
    for p in &model.particles {
        line(&mut out, &[p.radius_m]);
    }
    out += "SCALARS sigma11_pa double 1\nLOOKUP_TABLE default\n";
    for s in &stress {
        line(&mut out, &[s[0]]);
    }
    out += "SCALARS displacement_magnitude_m double 1\nLOOKUP_TABLE default\n";
    for u in &result.displacement_m {
        line(&mut out, &[crate::model::law::dot(*u, *u).sqrt()]);
    }
    out += "VECTORS displacement_m double\n";
    for u in &result.displacement_m {
        line(&mut out, u);
    }
    if let Some(rot) = &result.rotation_rad {
        out += "VECTORS rotation_rad double\n";
        for r in rot {
            line(&mut out, r);
        }
    }
    out += "TENSORS stress_pa double\n";
    for s in &stress {
        line(&mut out, &[s[0], s[3], s[5]]);
        line(&mut out, &[s[3], s[1], s[4]]);
        line(&mut out, &[s[5], s[4], s[2]]);
    }
    w.write_all(out.as_bytes())
        .map_err(|e| Error::io(path, e))?;
    w.flush().map_err(|e| Error::io(path, e))
}

/// Writes result.json, particles.csv, bonds.csv and beam.vtk into `dir`.
pub fn write_run(dir: &Path, model: &Model, result: &RunResult, file: &ResultFile) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    write_json(&dir.join("result.json"), file)?;
    write_particles_csv(&dir.join("particles.csv"), model, result)?;
    write_bonds_csv(&dir.join("bonds.csv"), model, result)?;
    write_vtk(&dir.join("beam.vtk"), model, result)
}
