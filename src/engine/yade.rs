//! The YADE engine (`--engine yade`): Debian's YADE 2023.02a runs the exact beam bbr-dem built.
//!
//! The model is exported into a run directory (balls, bonds with their own kn, ks, kr, ktw,
//! blocked DOFs, loads, solver settings), `yade_scripts/bbr_yade_driver.py` builds exactly those
//! interactions in YADE's library imported into plain python3 (the `yade` launcher would open
//! network ports), relaxes the beam with Cundall local damping until the residual of the free
//! DOFs meets the tolerance, and writes displacements, rotations and the per-bond forces as YADE
//! holds them. This file converts those to the [`BondForce`] convention of `bond_law`; the
//! measures are computed by the same Rust code as for every engine.
//!
//! Sign conventions of YADE, measured with a two-ball test (and checked bond by bond against the
//! exact solve in `tests/yade_crosscheck.rs`): the normal of interaction (id1, id2) points from
//! id1 to id2; `normalForce` is compression-positive along it; YADE applies
//! -(normalForce + shearForce) to id1 and the opposite to id2; the bending and twisting spring
//! moment on id1 is -(moment_bending + moment_twist) and the opposite on id2.
//!
//! Settings (`--set key=value`): tolerance, max_steps, damping, dt_safety, check_interval,
//! threads (see [`Settings`]). The python and the library path can be overridden with the
//! environment variables [`PYTHON_ENV`] and [`LIB_ENV`].

use super::external::{self, Ended, Network, Process, RunDir, Tail};
use super::{Engine, RunOptions};
use crate::bond_law::{bond_stiffness_matrix, BondForce};
use crate::error::{Error, Result};
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Environment variable naming the python interpreter that runs the driver.
pub const PYTHON_ENV: &str = "BBR_DEM_YADE_PYTHON";
/// Environment variable naming the directory that holds YADE's python package `yade/`.
pub const LIB_ENV: &str = "BBR_DEM_YADE_LIB";
pub const DEFAULT_PYTHON: &str = "/usr/bin/python3";
pub const DEFAULT_LIB: &str = "/usr/lib/x86_64-linux-gnu/yade-double/py";

const ENGINE: &str = "yade";
const DRIVER_SOURCE: &str = include_str!("../../yade_scripts/bbr_yade_driver.py");
pub const DRIVER_FILE: &str = "bbr_yade_driver.py";
/// Exit status of the driver when `import yade` fails.
const EXIT_NO_YADE: i32 = 4;
const INSTALL_HINT: &str = "install it with `apt-get install yade`";

/// What the driver writes and [`read_output`] reads (status.json last).
pub const OUTPUT_FILES: &[&str] = &["status.json", "displacements.csv", "bond_forces.csv"];

/// Names accepted by `--set` for this engine.
pub const SETTING_KEYS: &[&str] = &[
    "tolerance",
    "max_steps",
    "damping",
    "dt_safety",
    "check_interval",
    "threads",
];

/// The YADE engine, with the interpreter and library it runs.
#[derive(Debug, Clone)]
pub struct Yade {
    pub python: PathBuf,
    pub lib_dir: PathBuf,
}

impl Yade {
    /// The Debian paths, overridden by [`PYTHON_ENV`] and [`LIB_ENV`] when set.
    pub fn from_env() -> Yade {
        let var = |k: &str, d: &str| {
            std::env::var_os(k)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from(d))
        };
        Yade {
            python: var(PYTHON_ENV, DEFAULT_PYTHON),
            lib_dir: var(LIB_ENV, DEFAULT_LIB),
        }
    }

    /// Refuses early, with the install command, when the interpreter or YADE's package is absent.
    pub fn check_installed(&self) -> Result<()> {
        if !self.python.is_file() {
            return Err(engine_error(
                format!(
                    "YADE is not installed: no python interpreter at {} (set {PYTHON_ENV} to another one); {INSTALL_HINT}",
                    self.python.display()
                ),
                None,
            ));
        }
        if !self.lib_dir.join("yade").join("__init__.py").is_file() {
            return Err(engine_error(
                format!(
                    "YADE is not installed: no python package yade/ in {} (set {LIB_ENV} to the directory that holds it); {INSTALL_HINT}",
                    self.lib_dir.display()
                ),
                None,
            ));
        }
        Ok(())
    }
}

/// Solver settings of one YADE run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settings {
    /// Stop when |unbalanced force on free DOFs| / |load| (moments over R) falls to this.
    pub tolerance: f64,
    /// Give up (not converged) after this many time steps.
    pub max_steps: u64,
    /// Cundall local damping coefficient D of YADE's NewtonIntegrator.
    pub damping: f64,
    /// Time step as a fraction of the bound in [`stable_time_step_s`].
    pub dt_safety: f64,
    /// Steps between two residual checks (and history samples).
    pub check_interval: u64,
    /// OpenMP threads of YADE (OMP_NUM_THREADS).
    pub threads: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            tolerance: 1e-8,
            max_steps: 5_000_000,
            damping: 0.8,
            dt_safety: 0.95,
            check_interval: 200,
            threads: 1,
        }
    }
}

impl Settings {
    /// Reads and validates `--set` values; every rejection names the key and the accepted range.
    pub fn from_options(opts: &RunOptions) -> Result<Settings> {
        opts.check_setting_keys(ENGINE, SETTING_KEYS)?;
        let d = Settings::default();
        Ok(Settings {
            tolerance: opts.setting_f64("tolerance", d.tolerance, 1e-15, 1e-1)?,
            max_steps: setting_count(opts, "max_steps", d.max_steps, 1, 1_000_000_000)?,
            damping: opts.setting_f64("damping", d.damping, 0.0, 0.99)?,
            dt_safety: opts.setting_f64("dt_safety", d.dt_safety, 1e-3, 4.0)?,
            check_interval: setting_count(opts, "check_interval", d.check_interval, 1, 1_000_000)?,
            threads: setting_count(opts, "threads", d.threads, 1, 256)?,
        })
    }
}

/// An integer setting within [lo, hi], or `default` when not given.
fn setting_count(opts: &RunOptions, key: &str, default: u64, lo: u64, hi: u64) -> Result<u64> {
    let Some(text) = opts.settings.get(key) else {
        return Ok(default);
    };
    let range = format!("accepted: integer {lo} <= {key} <= {hi}");
    // Accept 1e6 as well as 1000000, but only whole numbers.
    let v: f64 = text.trim().parse().map_err(|_| {
        Error::input(
            "--set",
            key,
            format!("\"{text}\" is not a number ({range})"),
        )
    })?;
    if !v.is_finite() || v.fract() != 0.0 || v < lo as f64 || v > hi as f64 {
        return Err(Error::input(
            "--set",
            key,
            format!("{text} is out of range ({range})"),
        ));
    }
    Ok(v as u64)
}

/// Upper bound of the highest angular frequency (rad/s) of the free DOFs, rotations included:
/// Gershgorin's circle theorem on M^-1/2 K M^-1/2, summing |K_ab| bond by bond (which can only
/// overestimate), with the ball mass for translations and its moment of inertia for rotations.
pub fn max_frequency_bound_rad_s(model: &Model) -> f64 {
    let ndof = model.dofs_per_particle();
    let mut row_sum = vec![0.0f64; model.particles.len() * ndof];
    let inertia = |p: usize, a: usize| {
        if a < 3 {
            model.particles[p].mass_kg
        } else {
            model.particles[p].inertia_kg_m2
        }
    };
    for b in &model.bonds {
        let k = bond_stiffness_matrix(model, b, ndof);
        let dof = |local: usize| -> (usize, usize) {
            if local < ndof {
                (b.i, local)
            } else {
                (b.j, local - ndof)
            }
        };
        for r in 0..2 * ndof {
            let (pr, ar) = dof(r);
            if model.fixed[pr][ar] {
                continue;
            }
            let mr = inertia(pr, ar);
            for c in 0..2 * ndof {
                let (pc, ac) = dof(c);
                if model.fixed[pc][ac] {
                    continue;
                }
                row_sum[pr * ndof + ar] += k[r][c].abs() / (mr * inertia(pc, ac)).sqrt();
            }
        }
    }
    row_sum.iter().cloned().fold(0.0, f64::max).sqrt()
}

/// A stable time step (s) for YADE's leapfrog with local damping D: the undamped bound 2/omega_max
/// shrunk by sqrt(1 + D), because local damping can amplify a force by up to (1 + D) (ENGINES.md),
/// times the safety factor.
pub fn stable_time_step_s(model: &Model, damping: f64, safety: f64) -> f64 {
    let omega = max_frequency_bound_rad_s(model);
    safety * 2.0 / omega / (1.0 + damping).sqrt()
}

/// YADE's blockedDOFs string of a particle: x y z for held translations, X Y Z for held
/// rotations; all rotations of the central model (3 DOF per ball) are held.
pub fn blocked_dofs(model: &Model, p: usize) -> String {
    let f = &model.fixed[p];
    let mut s = String::new();
    for (a, c) in ['x', 'y', 'z'].iter().enumerate() {
        if f[a] {
            s.push(*c);
        }
    }
    for (a, c) in ['X', 'Y', 'Z'].iter().enumerate() {
        if model.bond_model == BondModel::Central || f[3 + a] {
            s.push(*c);
        }
    }
    s
}

/// What the driver reads from settings.json.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DriverSettings {
    pub format: u32,
    pub model: String,
    pub particles: usize,
    pub bonds: usize,
    pub dt_s: f64,
    pub damping: f64,
    pub tolerance: f64,
    pub max_steps: u64,
    pub check_interval: u64,
    /// Balls whose mean downward displacement is the midspan deflection (history only).
    pub deflection_ids: Vec<usize>,
}

/// Writes the run directory: settings.json, balls.csv, bonds.csv, loads.csv and the driver.
/// Numbers are written in Rust's shortest round-trip form, so python reads the same doubles.
pub fn export(model: &Model, settings: &Settings, dt_s: f64, dir: &Path) -> Result<()> {
    // A named run directory may hold the output of an earlier run: never read that back.
    external::clear_outputs(dir, OUTPUT_FILES)?;
    let central = model.bond_model == BondModel::Central;
    let driver = DriverSettings {
        format: 1,
        model: model.bond_model.name().into(),
        particles: model.particles.len(),
        bonds: model.bonds.len(),
        dt_s,
        damping: settings.damping,
        tolerance: settings.tolerance,
        max_steps: settings.max_steps,
        check_interval: settings.check_interval,
        deflection_ids: model.groups.deflection.clone(),
    };
    let json = serde_json::to_string_pretty(&driver).map_err(|e| Error::Other(e.to_string()))?;
    write_file(&dir.join("settings.json"), json.as_bytes())?;

    let mut s = String::from("id,x_m,y_m,z_m,radius_m,mass_kg,inertia_kg_m2,blocked\n");
    for (id, p) in model.particles.iter().enumerate() {
        let [x, y, z] = p.position_m;
        s += &format!(
            "{id},{x:?},{y:?},{z:?},{:?},{:?},{:?},{}\n",
            p.radius_m,
            p.mass_kg,
            p.inertia_kg_m2,
            blocked_dofs(model, id)
        );
    }
    write_file(&dir.join("balls.csv"), s.as_bytes())?;

    let mut s = String::from("bond,i,j,kn_n_per_m,ks_n_per_m,kr_nm_per_rad,ktw_nm_per_rad\n");
    for (k, b) in model.bonds.iter().enumerate() {
        let st = &b.stiffness;
        // The central lattice is normal springs only, whatever else a stiffness might hold.
        let (ks, kr, ktw) = if central {
            (0.0, 0.0, 0.0)
        } else {
            (st.ks_n_per_m, st.kb_nm_per_rad, st.kt_nm_per_rad)
        };
        s += &format!(
            "{k},{},{},{:?},{ks:?},{kr:?},{ktw:?}\n",
            b.i, b.j, st.kn_n_per_m
        );
    }
    write_file(&dir.join("bonds.csv"), s.as_bytes())?;

    let mut s = String::from("id,fx_n,fy_n,fz_n\n");
    for (id, f) in &model.loads {
        s += &format!("{id},{:?},{:?},{:?}\n", f[0], f[1], f[2]);
    }
    write_file(&dir.join("loads.csv"), s.as_bytes())?;
    write_file(&dir.join(DRIVER_FILE), DRIVER_SOURCE.as_bytes())
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// status.json, written last by the driver.
#[derive(Debug, Clone, Deserialize, Serialize)]
pub struct Status {
    pub format: u32,
    /// converged | not-converged (max_steps reached) | stalled (residual at its round-off floor)
    /// | non-finite | interaction-count
    pub outcome: String,
    pub converged: bool,
    pub steps: u64,
    pub residual: Option<f64>,
    pub particles: usize,
    pub bonds: usize,
    pub interactions_created: usize,
    pub interactions_final: usize,
    pub dt_s: f64,
    #[serde(default)]
    pub yade_version: String,
    /// (step, midspan deflection in m); None where it was not finite.
    pub history: Vec<(u64, Option<f64>)>,
    #[serde(default)]
    pub residual_history: Vec<(u64, Option<f64>)>,
    pub setup_time_s: f64,
    pub relax_time_s: f64,
    pub wall_time_s: f64,
}

/// What a finished run directory holds, converted to bbr-dem's conventions.
#[derive(Debug, Clone)]
pub struct Output {
    pub status: Status,
    pub displacement_m: Vec<[f64; 3]>,
    pub rotation_rad: Vec<[f64; 3]>,
    pub bond_forces: Vec<BondForce>,
}

/// One row of bond_forces.csv: the interaction's vectors as YADE holds them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YadeBond {
    pub id1: usize,
    pub id2: usize,
    pub normal_force_n: [f64; 3],
    pub shear_force_n: [f64; 3],
    pub moment_bending_nm: [f64; 3],
    pub moment_twist_nm: [f64; 3],
}

impl YadeBond {
    /// The force and spring moment on the bond's particle i (module doc for YADE's signs).
    pub fn to_bond_force(&self, i: usize, central: bool) -> BondForce {
        let on_id1 = |a: [f64; 3], b: [f64; 3]| [-(a[0] + b[0]), -(a[1] + b[1]), -(a[2] + b[2])];
        let mut force = on_id1(self.normal_force_n, self.shear_force_n);
        let mut moment = if central {
            [0.0; 3]
        } else {
            on_id1(self.moment_bending_nm, self.moment_twist_nm)
        };
        if self.id1 != i {
            for c in 0..3 {
                force[c] = -force[c];
                moment[c] = -moment[c];
            }
        }
        BondForce {
            force_on_i_n: force,
            moment_on_i_nm: moment,
        }
    }
}

fn engine_error(message: impl Into<String>, run_dir: Option<&Path>) -> Error {
    let e = external::engine_error(ENGINE, message);
    match run_dir {
        Some(d) => external::with_run_dir(ENGINE, e, d),
        None => e,
    }
}

/// Reads a finished run directory: status.json, displacements.csv, bond_forces.csv. Refuses
/// missing or truncated files, a wrong interaction count and any non-finite value, each with its
/// own message.
pub fn read_output(model: &Model, dir: &Path) -> Result<Output> {
    let status_path = dir.join("status.json");
    let text = std::fs::read_to_string(&status_path).map_err(|e| {
        engine_error(
            format!(
                "missing output: the driver wrote no {} ({e}); see stdout.log and stderr.log",
                status_path.display()
            ),
            None,
        )
    })?;
    let status: Status = serde_json::from_str(&text).map_err(|e| {
        engine_error(
            format!(
                "truncated or malformed output: {}: {e}",
                status_path.display()
            ),
            None,
        )
    })?;
    let n = model.particles.len();
    let m = model.bonds.len();
    if status.particles != n || status.bonds != m {
        return Err(engine_error(
            format!(
                "status.json is for {} particles and {} bonds, the model has {n} and {m}",
                status.particles, status.bonds
            ),
            None,
        ));
    }
    if status.interactions_created != m || status.interactions_final != m {
        return Err(engine_error(
            format!(
                "interaction count differs from the bond count: YADE held {} interactions after \
                 creating the bonds and {} at the end, the model has {m} bonds",
                status.interactions_created, status.interactions_final
            ),
            None,
        ));
    }
    if status.outcome == "non-finite" {
        return Err(engine_error(
            format!(
                "non-finite values: the run diverged by step {} (time step {:e} s); lower \
                 --set dt_safety",
                status.steps, status.dt_s
            ),
            None,
        ));
    }

    let rows = read_rows(&dir.join("displacements.csv"), 7, n)?;
    let mut displacement_m = Vec::with_capacity(n);
    let mut rotation_rad = Vec::with_capacity(n);
    for (k, r) in rows.iter().enumerate() {
        if r[0] != k as f64 {
            return Err(engine_error(
                format!(
                    "truncated or malformed output: displacements.csv row {} has id {} (expected {k})",
                    k + 1,
                    r[0]
                ),
                None,
            ));
        }
        let v = [r[1], r[2], r[3], r[4], r[5], r[6]];
        if v.iter().any(|x| !x.is_finite()) {
            return Err(engine_error(
                format!(
                    "non-finite values: displacement or rotation of {} is {v:?}",
                    model.describe_particle(k)
                ),
                None,
            ));
        }
        displacement_m.push([v[0], v[1], v[2]]);
        rotation_rad.push([v[3], v[4], v[5]]);
    }

    let rows = read_rows(&dir.join("bond_forces.csv"), 15, m)?;
    let central = model.bond_model == BondModel::Central;
    let mut bond_forces = Vec::with_capacity(m);
    for (k, (r, b)) in rows.iter().zip(&model.bonds).enumerate() {
        let yb = YadeBond {
            id1: r[1] as usize,
            id2: r[2] as usize,
            normal_force_n: [r[3], r[4], r[5]],
            shear_force_n: [r[6], r[7], r[8]],
            moment_bending_nm: [r[9], r[10], r[11]],
            moment_twist_nm: [r[12], r[13], r[14]],
        };
        let same_pair = (yb.id1 == b.i && yb.id2 == b.j) || (yb.id1 == b.j && yb.id2 == b.i);
        if r[0] != k as f64 || !same_pair {
            return Err(engine_error(
                format!(
                    "truncated or malformed output: bond_forces.csv row {} is bond {} between {} \
                     and {}, expected bond {k} between {} and {}",
                    k + 1,
                    r[0],
                    r[1],
                    r[2],
                    b.i,
                    b.j
                ),
                None,
            ));
        }
        if r[3..].iter().any(|x| !x.is_finite()) {
            return Err(engine_error(
                format!(
                    "non-finite values: force or moment of bond {k} ({} - {})",
                    model.describe_particle(b.i),
                    model.describe_particle(b.j)
                ),
                None,
            ));
        }
        bond_forces.push(yb.to_bond_force(b.i, central));
    }
    if let Some(r) = status.residual {
        if !r.is_finite() {
            return Err(engine_error("non-finite values: residual", None));
        }
    } else {
        return Err(engine_error(
            "non-finite values: the driver reported no finite residual",
            None,
        ));
    }
    Ok(Output {
        status,
        displacement_m,
        rotation_rad,
        bond_forces,
    })
}

/// Rows of a CSV file of numbers with a header, exactly `expected` rows of `columns` fields.
fn read_rows(path: &Path, columns: usize, expected: usize) -> Result<Vec<Vec<f64>>> {
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let file = std::fs::File::open(path)
        .map_err(|e| engine_error(format!("missing output: {} ({e})", path.display()), None))?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(std::io::BufReader::new(file));
    let mut out = Vec::with_capacity(expected);
    for (k, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| {
            engine_error(
                format!("truncated or malformed output: {name} row {}: {e}", k + 1),
                None,
            )
        })?;
        if rec.len() != columns {
            return Err(engine_error(
                format!(
                    "truncated or malformed output: {name} row {} has {} fields, expected {columns}",
                    k + 1,
                    rec.len()
                ),
                None,
            ));
        }
        let mut row = Vec::with_capacity(columns);
        for field in rec.iter() {
            // Python writes nan and inf for non-finite values; they parse here and are refused
            // by the caller with the particle or bond they belong to.
            let v: f64 = field.trim().parse().map_err(|_| {
                engine_error(
                    format!(
                        "truncated or malformed output: {name} row {}: \"{field}\" is not a number",
                        k + 1
                    ),
                    None,
                )
            })?;
            row.push(v);
        }
        out.push(row);
    }
    if out.len() != expected {
        return Err(engine_error(
            format!(
                "truncated output: {name} has {} rows, expected {expected}",
                out.len()
            ),
            None,
        ));
    }
    Ok(out)
}

/// One progress line of the driver: `bbr-yade progress step=.. residual=.. deflection_m=..`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub step: u64,
    pub residual: f64,
    pub deflection_m: f64,
}

/// Parses a progress line; None for any other line.
pub fn parse_progress(line: &str) -> Option<Progress> {
    let rest = line.strip_prefix("bbr-yade progress ")?;
    let mut step = None;
    let mut residual = None;
    let mut deflection = None;
    for kv in rest.split_whitespace() {
        let (k, v) = kv.split_once('=')?;
        match k {
            "step" => step = v.parse().ok(),
            "residual" => residual = v.parse().ok(),
            "deflection_m" => deflection = v.parse().ok(),
            _ => {}
        }
    }
    Some(Progress {
        step: step?,
        residual: residual?,
        deflection_m: deflection?,
    })
}

/// The last `lines` lines of a text file (empty when unreadable).
fn tail(path: &Path, lines: usize) -> String {
    external::tail(path, lines, "\n", None)
}

/// How the driver process ended.
struct Finished {
    wall_s: f64,
    last: Option<Progress>,
}

impl Yade {
    /// Runs the driver in `dir`, enforcing the time limit and drawing progress.
    fn run_driver(&self, dir: &Path, settings: &Settings, opts: &RunOptions) -> Result<Finished> {
        let stderr_path = dir.join("stderr.log");
        let mut cmd = Command::new(&self.python);
        cmd.arg(DRIVER_FILE)
            .arg(".")
            .env("BBR_YADE_LIB", &self.lib_dir)
            .env("OMP_NUM_THREADS", settings.threads.to_string());
        // Progress lines go to stdout.log, read back between polls.
        let mut process = Process::start(
            ENGINE,
            cmd,
            Network::Host,
            dir,
            "stdout.log",
            "stderr.log",
            &format!("YADE is not installed: {INSTALL_HINT}"),
        )?;
        let bar = if opts.progress {
            indicatif::ProgressBar::with_draw_target(
                Some(settings.max_steps),
                indicatif::ProgressDrawTarget::stderr(),
            )
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "yade {elapsed_precise} [{bar:30}] step {pos}/{len} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_message("building the beam in YADE");

        let mut log = Tail::new(dir.join("stdout.log"));
        let mut last: Option<Progress> = None;
        let ended = process.wait(opts.time_limit_s, || {
            for p in log.new_lines().iter().filter_map(|l| parse_progress(l)) {
                bar.set_position(p.step);
                bar.set_message(format!(
                    "residual {:.2e} (tolerance {:.0e}), deflection {:.6e} m",
                    p.residual, settings.tolerance, p.deflection_m
                ));
                last = Some(p);
            }
        })?;
        let status = match ended {
            Ended::Exited(status) => status,
            Ended::TimeLimit => {
                bar.abandon();
                return Err(engine_error(
                    format!(
                        "time limit of {} s hit {}; raise --time-limit or loosen --set tolerance",
                        opts.time_limit_s,
                        match last {
                            Some(p) => format!(
                                "after {} steps (residual {:.3e}, tolerance {:.0e})",
                                p.step, p.residual, settings.tolerance
                            ),
                            None => "before the first residual check".into(),
                        }
                    ),
                    None,
                ));
            }
        };
        bar.finish_and_clear();
        let wall_s = process.elapsed_s();
        match status.code() {
            Some(0) => Ok(Finished { wall_s, last }),
            Some(EXIT_NO_YADE) => Err(engine_error(
                format!(
                    "YADE is not installed: python cannot import it from {}; {INSTALL_HINT}\n{}",
                    self.lib_dir.display(),
                    tail(&stderr_path, 5)
                ),
                None,
            )),
            Some(1) => Err(engine_error(
                format!(
                    "the YADE driver raised a Python exception; end of stderr.log:\n{}",
                    tail(&stderr_path, 15)
                ),
                None,
            )),
            _ => Err(engine_error(
                format!(
                    "the YADE driver ended with {}; end of stderr.log:\n{}",
                    external::describe_status(status),
                    tail(&stderr_path, 15)
                ),
                None,
            )),
        }
    }

    fn run_in(
        &self,
        dir: &Path,
        model: &Model,
        opts: &RunOptions,
        settings: &Settings,
    ) -> Result<RunResult> {
        let mut timer = Timer::start();
        let omega = max_frequency_bound_rad_s(model);
        let dt = stable_time_step_s(model, settings.damping, settings.dt_safety);
        export(model, settings, dt, dir)?;
        timer.lap("export");
        let finished = self.run_driver(dir, settings, opts)?;
        for name in OUTPUT_FILES {
            if dir.join(name).exists() {
                external::check_written(dir, name).map_err(|m| engine_error(m, None))?;
            }
        }
        let mut after = Timer::start();
        let out = read_output(model, dir)?;
        after.lap("read output");
        let st = &out.status;

        let mut timings = timer.into_phases();
        let write_s = (st.wall_time_s - st.setup_time_s - st.relax_time_s).max(0.0);
        timings.push(("yade setup".into(), st.setup_time_s));
        timings.push(("yade relax".into(), st.relax_time_s));
        timings.push(("yade write".into(), write_s));
        timings.push((
            "yade process".into(),
            (finished.wall_s - st.wall_time_s).max(0.0),
        ));
        timings.extend(after.into_phases());

        let mut info = serde_json::Map::new();
        let mut put = |k: &str, v: serde_json::Value| {
            info.insert(k.into(), v);
        };
        put("yade_version", st.yade_version.clone().into());
        put("outcome", st.outcome.clone().into());
        put("dt_s", dt.into());
        put("omega_max_bound_rad_s", omega.into());
        put("damping", settings.damping.into());
        put("dt_safety", settings.dt_safety.into());
        put("tolerance", settings.tolerance.into());
        put("max_steps", settings.max_steps.into());
        put("check_interval", settings.check_interval.into());
        put("threads", settings.threads.into());
        put("interactions", st.interactions_final.into());
        if st.steps > 0 {
            let ns = st.relax_time_s * 1e9 / (st.steps as f64 * model.bonds.len().max(1) as f64);
            put("ns_per_interaction_step", ns.into());
        }
        if let Some(p) = finished.last {
            put("last_check_step", p.step.into());
        }

        let result = RunResult {
            engine: ENGINE.into(),
            kinematics: Kinematics::GeometricallyExact,
            displacement_m: out.displacement_m,
            rotation_rad: (model.bond_model == BondModel::ParallelBond).then_some(out.rotation_rad),
            bond_forces: out.bond_forces,
            convergence: Convergence {
                converged: st.converged,
                steps: Some(st.steps),
                residual: st.residual,
                history: st
                    .history
                    .iter()
                    .filter_map(|&(s, d)| d.map(|d| (s, d)))
                    .collect(),
                criterion: format!(
                    "|unbalanced force on free DOFs| / |load| (moments over R) <= {:e}, checked every {} steps (YADE, local damping {}){}",
                    settings.tolerance,
                    settings.check_interval,
                    settings.damping,
                    match st.outcome.as_str() {
                        "converged" => String::new(),
                        "stalled" => "; stopped NOT converged: the residual stalled (no new \
                                      best over the last quarter of the run), its round-off \
                                      floor at this load: loosen --set tolerance or raise the load"
                            .into(),
                        _ => format!(
                            "; stopped NOT converged after max_steps = {}",
                            settings.max_steps
                        ),
                    }
                ),
            },
            timings_s: timings,
            info,
        };
        if let Some(what) = result.first_non_finite() {
            return Err(engine_error(format!("non-finite values: {what}"), None));
        }
        Ok(result)
    }
}

impl Engine for Yade {
    fn name(&self) -> &'static str {
        ENGINE
    }
    fn supports(&self, _model: &Model) -> std::result::Result<(), String> {
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        let settings = Settings::from_options(opts)?;
        self.check_installed()?;
        let dir = RunDir::create(ENGINE, opts, "bbr-dem-yade-")?;
        let outcome = self.run_in(dir.path(), model, opts, &settings);
        dir.finish(outcome, opts.keep)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use nalgebra::DMatrix;

    fn beam(model: &str, nx: usize, ny: usize, nz: usize) -> Model {
        let bond = if model == "central" {
            "model = \"central\"".to_string()
        } else {
            "model = \"parallel-bond\"\nalpha = 1.0941".to_string()
        };
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.0005\n[material]\n\
                 youngs_modulus_pa = 192.8e6\n[bond]\n{bond}\n[load]\ntotal_force_n = 0.98\n"
            ),
            "test",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    /// Largest eigenvalue of M^-1/2 K M^-1/2 on the free DOFs, by a dense symmetric solve.
    fn exact_max_omega_sq(m: &Model) -> f64 {
        let ndof = m.dofs_per_particle();
        let mut index = vec![usize::MAX; m.particles.len() * ndof];
        let mut n = 0;
        for p in 0..m.particles.len() {
            for a in 0..ndof {
                if !m.fixed[p][a] {
                    index[p * ndof + a] = n;
                    n += 1;
                }
            }
        }
        let mut k = DMatrix::<f64>::zeros(n, n);
        for b in &m.bonds {
            let kb = bond_stiffness_matrix(m, b, ndof);
            let global = |l: usize| {
                if l < ndof {
                    b.i * ndof + l
                } else {
                    b.j * ndof + l - ndof
                }
            };
            for r in 0..2 * ndof {
                for c in 0..2 * ndof {
                    let (gr, gc) = (index[global(r)], index[global(c)]);
                    if gr != usize::MAX && gc != usize::MAX {
                        k[(gr, gc)] += kb[r][c];
                    }
                }
            }
        }
        let mut inv_sqrt_m = vec![0.0; n];
        for p in 0..m.particles.len() {
            for a in 0..ndof {
                let g = index[p * ndof + a];
                if g != usize::MAX {
                    let mass = if a < 3 {
                        m.particles[p].mass_kg
                    } else {
                        m.particles[p].inertia_kg_m2
                    };
                    inv_sqrt_m[g] = 1.0 / mass.sqrt();
                }
            }
        }
        for r in 0..n {
            for c in 0..n {
                k[(r, c)] *= inv_sqrt_m[r] * inv_sqrt_m[c];
            }
        }
        k.symmetric_eigen().eigenvalues.max()
    }

    #[test]
    fn frequency_bound_is_above_the_exact_highest_frequency_and_not_far() {
        for model in ["parallel-bond", "central"] {
            let m = beam(model, 5, 3, 3);
            let exact = exact_max_omega_sq(&m).sqrt();
            let bound = max_frequency_bound_rad_s(&m);
            assert!(bound >= exact * (1.0 - 1e-12), "{model}: {bound} < {exact}");
            // Gershgorin overestimates, but not wildly on a lattice of equal bonds.
            assert!(bound < 2.0 * exact, "{model}: {bound} vs {exact}");
            // The step for D = 0, safety 1, is within the leapfrog limit 2 / omega_max.
            assert!(stable_time_step_s(&m, 0.0, 1.0) <= 2.0 / exact);
        }
    }

    #[test]
    fn damping_shrinks_the_step_by_sqrt_one_plus_d() {
        let m = beam("parallel-bond", 4, 2, 2);
        let dt0 = stable_time_step_s(&m, 0.0, 1.0);
        let dt = stable_time_step_s(&m, 0.8, 0.5);
        assert!((dt / dt0 - 0.5 / 1.8f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn blocked_dofs_follow_the_fixed_flags() {
        let m = beam("parallel-bond", 4, 2, 2);
        for p in 0..m.particles.len() {
            let s = blocked_dofs(&m, p);
            for (a, c) in "xyzXYZ".chars().enumerate() {
                assert_eq!(s.contains(c), m.fixed[p][a], "particle {p} dof {c}");
            }
        }
        let c = beam("central", 4, 2, 2);
        assert!((0..c.particles.len()).all(|p| blocked_dofs(&c, p).ends_with("XYZ")));
    }

    #[test]
    fn progress_lines_parse_and_other_lines_do_not() {
        let p = parse_progress(
            "bbr-yade progress step=1201 max_steps=5000 residual=3.5e-07 deflection_m=1.25e-05 elapsed_s=2.000",
        )
        .unwrap();
        assert_eq!(
            p,
            Progress {
                step: 1201,
                residual: 3.5e-7,
                deflection_m: 1.25e-5
            }
        );
        assert!(parse_progress("bbr-yade phase name=setup").is_none());
        assert!(parse_progress("Using python version: 3.11").is_none());
        assert!(parse_progress("bbr-yade progress step=x residual=1 deflection_m=1").is_none());
    }

    #[test]
    fn integer_settings_accept_whole_numbers_only() {
        let mut opts = RunOptions::default();
        opts.settings.insert("max_steps".into(), "2e5".into());
        assert_eq!(Settings::from_options(&opts).unwrap().max_steps, 200_000);
        opts.settings.insert("max_steps".into(), "2.5".into());
        assert_eq!(
            Settings::from_options(&opts).unwrap_err().field(),
            Some("max_steps")
        );
        assert_eq!(
            Settings::from_options(&RunOptions::default()).unwrap(),
            Settings::default()
        );
    }
}
