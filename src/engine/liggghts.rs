//! LIGGGHTS-PUBLIC 3.8.0 (Debian's `liggghts`) as an engine for the central-force lattice.
//!
//! This LIGGGHTS has no rotational bond (only `bond_style harmonic`, energy K (r - r0)^2, so
//! K = k/2), so it runs the central-force lattice and refuses the parallel-bond model.
//!
//! One run: bbr-dem writes into a run directory the data file (atoms `id mol type x y z`, masses,
//! bond types with their coefficients at full precision, bonds), a groups file (atom types ->
//! supports, loads, deflection balls) and the deck filled in from
//! `liggghts_inputs/bbr_static.in.template`; it runs `liggghts` (under `mpirun -np N` for more
//! than one rank) with the screen kept line-buffered in `screen.txt`, and reads back the
//! positions and the per-bond forces, both dumped with 17 digits.
//!
//! Two static methods (`--set method=relax|minimize`):
//! - `relax`: velocity Verlet (`fix nve`) with viscous damping (`fix viscous`) tuned to a
//!   fraction of critical for the first bending mode, at a fraction of the critical time step;
//! - `minimize`: conjugate gradients (`min_style cg`, `min_modify line quadratic`, the load's
//!   energy counted through `fix_modify energy yes`).
//!
//! LIGGGHTS has no usable convergence criterion here (see ENGINES.md), so the deck runs the
//! solve in chunks and stops when the relative change of the midspan deflection over one chunk
//! has been below its tolerance for two chunks in a row and fnorm/|load| is below its own. The
//! reported residual is recomputed in Rust from the dumped state: |sum of bond forces + loads on
//! the free DOFs| / |load|, with each bond force along its current direction (LIGGGHTS is
//! geometrically exact).

use super::external::{self, Ended, Network, Process, RunDir, Tail};
use super::{Engine, RunOptions};
use crate::bond_law::{self, BondForce};
use crate::error::{Error, Result};
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use crate::theory::{self, Theory};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};
use std::time::Duration;

pub const ENGINE_NAME: &str = "liggghts";
/// Path of the `liggghts` executable, overriding the search on PATH.
pub const EXECUTABLE_ENV: &str = "BBR_LIGGGHTS";
/// Path of `mpirun`, overriding the search on PATH.
pub const MPIRUN_ENV: &str = "BBR_MPIRUN";

const TEMPLATE: &str = include_str!("../../liggghts_inputs/bbr_static.in.template");
pub const DECK_FILE: &str = "bbr.in";
pub const DATA_FILE: &str = "beam.data";
pub const GROUPS_FILE: &str = "groups.in";
pub const POSITIONS_FILE: &str = "positions.dump";
pub const BONDS_FILE: &str = "bonds.dump";
pub const SCREEN_FILE: &str = "screen.txt";
pub const STDERR_FILE: &str = "stderr.txt";

/// Keys accepted by `--set`.
pub const SETTING_KEYS: &[&str] = &[
    "method",
    "tolerance",
    "residual",
    "damping",
    "dt_factor",
    "chunk",
    "max_steps",
    "dmax_m",
];

/// The static method LIGGGHTS runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Damped relaxation: `fix nve` + `fix viscous`.
    Relax,
    /// Conjugate-gradient energy minimisation: `minimize` with `min_style cg`.
    Minimize,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Relax => "relax",
            Method::Minimize => "minimize",
        }
    }
}

/// Validated `--set` values.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub method: Method,
    /// Stop when |change of the midspan deflection over one chunk| / deflection is below this
    /// for two chunks in a row.
    pub tolerance: f64,
    /// ... and fnorm / |load| is below this.
    pub residual_tolerance: f64,
    /// Viscous damping as a fraction of critical for the first bending mode (relax).
    pub damping_ratio: f64,
    /// Time step as a fraction of the critical step 2/omega_max (relax).
    pub dt_factor: f64,
    /// Steps (relax) or iterations (minimize) per convergence check; None: automatic.
    pub chunk: Option<u64>,
    /// Steps or iterations after which the run stops unconverged.
    pub max_steps: u64,
    /// Largest displacement of one line-search step (m, minimize); None: automatic.
    pub dmax_m: Option<f64>,
}

impl Settings {
    pub fn from_options(opts: &RunOptions) -> Result<Settings> {
        opts.check_setting_keys(ENGINE_NAME, SETTING_KEYS)?;
        let method = match opts
            .setting_choice("method", "relax", &["relax", "minimize"])?
            .as_str()
        {
            "minimize" => Method::Minimize,
            _ => Method::Relax,
        };
        let only_for = |key: &str, m: Method| -> Result<()> {
            if opts.settings.contains_key(key) && method != m {
                return Err(Error::input(
                    "--set",
                    key,
                    format!(
                        "applies only to method={} (this run: method={})",
                        m.name(),
                        method.name()
                    ),
                ));
            }
            Ok(())
        };
        only_for("damping", Method::Relax)?;
        only_for("dt_factor", Method::Relax)?;
        only_for("dmax_m", Method::Minimize)?;
        let integer = |key: &str, default: u64, hi: f64| -> Result<Option<u64>> {
            if !opts.settings.contains_key(key) {
                return Ok(None);
            }
            let v = opts.setting_f64(key, default as f64, 1.0, hi)?;
            if v.fract() != 0.0 {
                return Err(Error::input(
                    "--set",
                    key,
                    format!("{v} is not a whole number (accepted: integer 1 <= {key} <= {hi:e})"),
                ));
            }
            Ok(Some(v as u64))
        };
        Ok(Settings {
            method,
            // CG runs into the round-off floor of the residual sooner than damped relaxation
            // and then creeps: its default change per chunk is looser.
            tolerance: opts.setting_f64(
                "tolerance",
                match method {
                    Method::Relax => 1e-9,
                    Method::Minimize => 1e-8,
                },
                1e-15,
                0.1,
            )?,
            residual_tolerance: opts.setting_f64("residual", 1e-3, 1e-15, 1.0)?,
            damping_ratio: opts.setting_f64("damping", 0.9, 0.01, 10.0)?,
            dt_factor: opts.setting_f64("dt_factor", 0.9, 0.01, 1.0)?,
            chunk: integer("chunk", 1, 1e9)?,
            max_steps: integer("max_steps", 1, 1e12)?.unwrap_or(1_000_000),
            dmax_m: if opts.settings.contains_key("dmax_m") {
                Some(opts.setting_f64("dmax_m", 1e-6, 1e-15, 1.0)?)
            } else {
                None
            },
        })
    }
}

/// The numbers a run is set up with, derived from the model and the settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub settings: Settings,
    /// Estimate of the first bending mode (rad/s), from a simply supported Timoshenko beam.
    pub first_mode_rad_s: f64,
    /// Power-iteration estimate of the highest mode of M^-1 K on the free DOFs (rad/s).
    pub highest_mode_rad_s: f64,
    /// Time step (s), relax only.
    pub dt_s: Option<f64>,
    /// `fix viscous` gamma for the reference mass (kg/s), relax only.
    pub gamma_kg_per_s: Option<f64>,
    /// Steps or iterations per convergence check.
    pub chunk: u64,
    /// Line-search limit (m), minimize only.
    pub dmax_m: Option<f64>,
    /// |load| = sqrt(sum over loaded balls of |F|^2) (N): the residual's denominator.
    pub load_norm_n: f64,
    /// [`residual_floor_estimate`] of this model and load.
    pub residual_floor: f64,
}

impl Plan {
    pub fn of(model: &Model, settings: &Settings) -> Result<Plan> {
        let omega1 = first_bending_mode_rad_s(model);
        // A 5 % margin over the power-iteration estimate, which approaches omega_max from below.
        let omega_max = 1.05 * highest_mode_rad_s(model);
        let load_norm_n = model
            .loads
            .iter()
            .map(|(_, f)| bond_law::dot(*f, *f))
            .sum::<f64>()
            .sqrt();
        let reference_mass = reference_mass_kg(model);
        let residual_floor = residual_floor_estimate(model, load_norm_n);
        match settings.method {
            Method::Relax => {
                let drag_rate = 2.0 * settings.damping_ratio * omega1;
                let dt = settings.dt_factor * critical_time_step_s(omega_max, drag_rate);
                // A quarter of the first period: the change over a chunk is then ~3/4 of the
                // remaining error of the slowest mode. At least 20 steps, so that tiny beams do
                // not spend their time between chunks.
                let auto_chunk = (2.0 * std::f64::consts::PI / omega1 / (4.0 * dt)).ceil();
                Ok(Plan {
                    settings: settings.clone(),
                    first_mode_rad_s: omega1,
                    highest_mode_rad_s: omega_max,
                    dt_s: Some(dt),
                    gamma_kg_per_s: Some(drag_rate * reference_mass),
                    chunk: settings.chunk.unwrap_or(auto_chunk.max(20.0) as u64),
                    dmax_m: None,
                    load_norm_n,
                    residual_floor,
                })
            }
            Method::Minimize => {
                // A line-search step of the order of the expected deflection, and well inside
                // half the neighbour skin (larger steps left LAMMPS's CG stuck, making no
                // progress at all, on a beam whose deflection was 0.2 d).
                let d = model.lattice.spacing_m;
                let limit = 0.5 * SKIN_OVER_SPACING * d;
                let expected = Theory::of(model).timoshenko_discrete_m;
                let auto_dmax = if expected.is_finite() && expected > 0.0 {
                    expected.min(0.2 * limit)
                } else {
                    0.2 * limit
                };
                if let Some(v) = settings.dmax_m.filter(|&v| v > limit) {
                    return Err(Error::input(
                        "--set",
                        "dmax_m",
                        format!(
                            "{v} m is out of range (accepted: 0 < dmax_m <= {limit:e} m, half the \
                             neighbour skin of this lattice)"
                        ),
                    ));
                }
                // CG needs of the order of omega_max/omega_1 iterations; a chunk restarts it.
                let auto_chunk = (omega_max / omega1).ceil().max(200.0);
                Ok(Plan {
                    settings: settings.clone(),
                    first_mode_rad_s: omega1,
                    highest_mode_rad_s: omega_max,
                    dt_s: None,
                    gamma_kg_per_s: None,
                    chunk: settings.chunk.unwrap_or(auto_chunk as u64),
                    dmax_m: Some(settings.dmax_m.unwrap_or(auto_dmax)),
                    load_norm_n,
                    residual_floor,
                })
            }
        }
    }
}

/// Neighbour skin of the deck in lattice spacings.
const SKIN_OVER_SPACING: f64 = 0.1;

/// Rough floor of the relative residual that double-precision absolute coordinates allow: each
/// bond force k (r - r0) carries an error of about k eps |x|max, and these add up at random over
/// the balls. Measured residuals at the floor were 0.2-2 times this.
pub fn residual_floor_estimate(model: &Model, load_norm_n: f64) -> f64 {
    let xmax = model
        .particles
        .iter()
        .flat_map(|p| p.position_m)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let mut ksum = vec![0.0; model.particles.len()];
    for b in &model.bonds {
        ksum[b.i] += b.stiffness.kn_n_per_m;
        ksum[b.j] += b.stiffness.kn_n_per_m;
    }
    let noise = 0.5 * f64::EPSILON * xmax * ksum.iter().map(|k| k * k).sum::<f64>().sqrt();
    noise / load_norm_n.max(f64::MIN_POSITIVE)
}

/// Mass the viscous gamma is given for; other atom types get `scale` = their mass over it.
fn reference_mass_kg(model: &Model) -> f64 {
    model.particles.first().map(|p| p.mass_kg).unwrap_or(1.0)
}

/// First bending mode of the beam as a simply supported Timoshenko beam (no rotary inertia):
/// omega^2 = (pi/l)^4 E I / mu / (1 + (pi/l)^2 E I / (kappa G A)), with the lattice's
/// homogenised E_x and G, I of the discrete layers (DESIGN.md) and mu the mass per length.
/// An estimate: short lattice beams are softer (support and load indentation), so their true
/// first mode is lower.
pub fn first_bending_mode_rad_s(model: &Model) -> f64 {
    let b = model.beam;
    let h = model.homogenised;
    let l = b.span_m;
    let ei = h.e_x_pa * b.width_m * b.height_m.powi(3) / 12.0
        * theory::discrete_inertia_factor(b.layers);
    let mass: f64 = model.particles.iter().map(|p| p.mass_kg).sum();
    let mu = mass / b.length_m;
    let q = (std::f64::consts::PI / l).powi(2);
    let shear = if h.g_pa > 0.0 {
        q * ei / (theory::TIMOSHENKO_KAPPA * h.g_pa * b.width_m * b.height_m)
    } else {
        0.0
    };
    (q * q * ei / mu / (1.0 + shear)).sqrt()
}

/// Spectral radius of one LIGGGHTS velocity-Verlet step for the mode x'' = -omega^2 x - c x',
/// in the step's units (w = omega dt, g = c dt). `fix viscous` applies its drag -c v after the
/// force computation, with the half-step velocity: v_h = v + a/2, x' = x + v_h,
/// a' = -w^2 x' - g v_h, v' = v_h + a'/2 (v and a scaled by dt and dt^2).
pub fn verlet_amplification(w: f64, g: f64) -> f64 {
    let step = |x: f64, v: f64, a: f64| {
        let vh = v + 0.5 * a;
        let x1 = x + vh;
        let a1 = -w * w * x1 - g * vh;
        [x1, vh + 0.5 * a1, a1]
    };
    let cols = [
        step(1.0, 0.0, 0.0),
        step(0.0, 1.0, 0.0),
        step(0.0, 0.0, 1.0),
    ];
    let m = nalgebra::Matrix3::from_fn(|r, c| cols[c][r]);
    m.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// Largest stable time step (s) of velocity Verlet with viscous drag rate `drag_rate` (c =
/// gamma/m, 1/s) for the highest mode `omega_max` (rad/s): 2/omega_max without drag, less with
/// it (it matters on tiny beams, whose first mode is not far below their highest).
pub fn critical_time_step_s(omega_max: f64, drag_rate: f64) -> f64 {
    let stable = |dt: f64| verlet_amplification(omega_max * dt, drag_rate * dt) <= 1.0 + 1e-12;
    let (mut lo, mut hi) = (0.0, 2.0 / omega_max);
    if stable(hi) {
        return hi;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Highest natural frequency of the central-force lattice (rad/s): power iteration on
/// M^-1/2 K M^-1/2 over the free DOFs, K = sum over bonds of kn n n^T (initial geometry).
pub fn highest_mode_rad_s(model: &Model) -> f64 {
    let n = model.particles.len();
    let inv_sqrt_m: Vec<f64> = model
        .particles
        .iter()
        .map(|p| 1.0 / p.mass_kg.sqrt())
        .collect();
    let free = |p: usize, a: usize| !model.fixed[p][a];
    // Deterministic pseudo-random start (xorshift64), so that runs are reproducible.
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut v: Vec<[f64; 3]> = (0..n)
        .map(|p| {
            let mut x = [0.0; 3];
            for a in 0..3 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let r = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                x[a] = if free(p, a) { r } else { 0.0 };
            }
            x
        })
        .collect();
    let mut lambda = 0.0;
    for _ in 0..150 {
        let mut w = vec![[0.0; 3]; n];
        for b in &model.bonds {
            let nv = model.bond_normal(b);
            let (si, sj) = (inv_sqrt_m[b.i], inv_sqrt_m[b.j]);
            let stretch = bond_law::dot(
                nv,
                bond_law::sub(bond_law::scale(v[b.j], sj), bond_law::scale(v[b.i], si)),
            );
            let f = bond_law::scale(nv, b.stiffness.kn_n_per_m * stretch);
            // Gradient of kn s^2 / 2 with respect to the scaled coordinates of i and j.
            w[b.i] = bond_law::sub(w[b.i], bond_law::scale(f, si));
            w[b.j] = bond_law::add(w[b.j], bond_law::scale(f, sj));
        }
        let (mut vw, mut vv, mut ww) = (0.0, 0.0, 0.0);
        for p in 0..n {
            for a in 0..3 {
                if !free(p, a) {
                    w[p][a] = 0.0;
                }
                vw += v[p][a] * w[p][a];
                vv += v[p][a] * v[p][a];
                ww += w[p][a] * w[p][a];
            }
        }
        if vv == 0.0 || ww == 0.0 {
            break;
        }
        lambda = vw / vv;
        let s = 1.0 / ww.sqrt();
        for p in 0..n {
            for a in 0..3 {
                v[p][a] = w[p][a] * s;
            }
        }
    }
    lambda.max(0.0).sqrt()
}

// ---- the input files ---------------------------------------------------------------------------

/// What a ball is to LIGGGHTS; balls alike share one atom type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtomKind {
    /// ux, uy, uz held at zero.
    pub held: [bool; 3],
    /// External force (N).
    pub load_n: [f64; 3],
    pub mass_kg: f64,
    /// Counted in the midspan deflection (the deck's stopping rule).
    pub deflection: bool,
}

/// Atom types (1-based in LIGGGHTS) and bond types, each grouping exactly equal values.
#[derive(Debug, Clone)]
pub struct Types {
    pub atom_kinds: Vec<AtomKind>,
    /// Per particle, index into `atom_kinds` (LIGGGHTS type - 1).
    pub atom_type: Vec<usize>,
    /// Per bond type: (K = k/2 in J/m^2, r0 in m).
    pub bond_coeffs: Vec<(f64, f64)>,
    /// Per bond, index into `bond_coeffs`.
    pub bond_type: Vec<usize>,
}

impl Types {
    /// Groups balls by (held DOFs, load, mass, deflection ball) and bonds by (k, r0), both by
    /// exact equality: the coefficients LIGGGHTS gets are the Model's to the last bit. On a
    /// simple cubic lattice the rest lengths take a handful of distinct doubles (rounding of
    /// the positions), so exact grouping gives few types.
    pub fn of(model: &Model) -> Types {
        let in_deflection: std::collections::HashSet<usize> =
            model.groups.deflection.iter().copied().collect();
        let mut load = vec![[0.0; 3]; model.particles.len()];
        for &(p, f) in &model.loads {
            load[p] = bond_law::add(load[p], f);
        }
        type AtomKey = ([bool; 3], [u64; 3], u64, bool);
        let mut atom_index: HashMap<AtomKey, usize> = HashMap::new();
        let mut atom_kinds = Vec::new();
        let mut atom_type = Vec::with_capacity(model.particles.len());
        for (p, part) in model.particles.iter().enumerate() {
            let kind = AtomKind {
                held: [model.fixed[p][0], model.fixed[p][1], model.fixed[p][2]],
                load_n: load[p],
                mass_kg: part.mass_kg,
                deflection: in_deflection.contains(&p),
            };
            let key = (
                kind.held,
                kind.load_n.map(f64::to_bits),
                kind.mass_kg.to_bits(),
                kind.deflection,
            );
            let t = *atom_index.entry(key).or_insert_with(|| {
                atom_kinds.push(kind);
                atom_kinds.len() - 1
            });
            atom_type.push(t);
        }
        let mut bond_index: HashMap<(u64, u64), usize> = HashMap::new();
        let mut bond_coeffs = Vec::new();
        let mut bond_type = Vec::with_capacity(model.bonds.len());
        for b in &model.bonds {
            // Harmonic energy K (r - r0)^2 gives the force 2 K (r - r0): K = k/2 (exact in binary).
            let coeff = (0.5 * b.stiffness.kn_n_per_m, b.rest_length_m);
            let t = *bond_index
                .entry((coeff.0.to_bits(), coeff.1.to_bits()))
                .or_insert_with(|| {
                    bond_coeffs.push(coeff);
                    bond_coeffs.len() - 1
                });
            bond_type.push(t);
        }
        Types {
            atom_kinds,
            atom_type,
            bond_coeffs,
            bond_type,
        }
    }
}

/// Shortest decimal that reads back to the same double (Rust's `{:e}`), which LIGGGHTS's atof
/// reads exactly; the deck's own variables would keep only 15 digits.
fn num(v: f64) -> String {
    format!("{v:e}")
}

/// The data file: atom_style molecular, ids 1-based, all balls in molecule 1.
pub fn data_file(model: &Model, types: &Types) -> String {
    let n = model.particles.len();
    let mut out = String::with_capacity(80 * (n + model.bonds.len()) + 1024);
    let _ = writeln!(
        out,
        "bbr-dem beam \"{}\": central-force lattice for LIGGGHTS (atom_style molecular)\n",
        model.name.replace('\n', " ")
    );
    let _ = writeln!(out, "{n} atoms");
    let _ = writeln!(out, "{} bonds", model.bonds.len());
    let _ = writeln!(out, "{} atom types", types.atom_kinds.len());
    let _ = writeln!(out, "{} bond types\n", types.bond_coeffs.len());
    let d = model.lattice.spacing_m;
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let lo = model
            .particles
            .iter()
            .map(|p| p.position_m[a])
            .fold(f64::INFINITY, f64::min);
        let hi = model
            .particles
            .iter()
            .map(|p| p.position_m[a])
            .fold(f64::NEG_INFINITY, f64::max);
        let _ = writeln!(out, "{} {} {name}lo {name}hi", num(lo - d), num(hi + d));
    }
    out += "\nMasses\n\n";
    for (t, k) in types.atom_kinds.iter().enumerate() {
        let _ = writeln!(out, "{} {}", t + 1, num(k.mass_kg));
    }
    out += "\nBond Coeffs\n\n";
    for (t, (k, r0)) in types.bond_coeffs.iter().enumerate() {
        let _ = writeln!(out, "{} {} {}", t + 1, num(*k), num(*r0));
    }
    out += "\nAtoms\n\n";
    for (p, part) in model.particles.iter().enumerate() {
        let x = part.position_m;
        let _ = writeln!(
            out,
            "{} 1 {} {} {} {}",
            p + 1,
            types.atom_type[p] + 1,
            num(x[0]),
            num(x[1]),
            num(x[2])
        );
    }
    out += "\nBonds\n\n";
    for (k, b) in model.bonds.iter().enumerate() {
        let _ = writeln!(
            out,
            "{} {} {} {}",
            k + 1,
            types.bond_type[k] + 1,
            b.i + 1,
            b.j + 1
        );
    }
    out
}

/// Distinct values of `key` over the atom kinds, each with the (1-based) types that have it.
fn types_by<K: PartialEq + Copy>(types: &Types, key: impl Fn(&AtomKind) -> K) -> Vec<(K, String)> {
    let mut out: Vec<(K, Vec<usize>)> = Vec::new();
    for (t, kind) in types.atom_kinds.iter().enumerate() {
        let k = key(kind);
        match out.iter_mut().find(|(v, _)| *v == k) {
            Some((_, list)) => list.push(t + 1),
            None => out.push((k, vec![t + 1])),
        }
    }
    out.into_iter()
        .map(|(k, list)| {
            let list: Vec<String> = list.iter().map(|t| t.to_string()).collect();
            (k, list.join(" "))
        })
        .collect()
}

/// The groups file: the deflection group, one `fix setforce` per pattern of held DOFs and one
/// `fix addforce` per distinct load (with its energy for the minimizer).
pub fn groups_file(types: &Types, method: Method) -> String {
    let mut out = String::new();
    out += "# Written by bbr-dem. Atom types and what they stand for:\n";
    for (t, k) in types.atom_kinds.iter().enumerate() {
        let held: String = ["x", "y", "z"]
            .iter()
            .zip(k.held)
            .filter(|(_, h)| *h)
            .map(|(a, _)| *a)
            .collect();
        let _ = writeln!(
            out,
            "#   type {}: held {}, load ({}, {}, {}) N, mass {} kg{}",
            t + 1,
            if held.is_empty() { "-" } else { &held },
            num(k.load_n[0]),
            num(k.load_n[1]),
            num(k.load_n[2]),
            num(k.mass_kg),
            if k.deflection {
                ", deflection ball"
            } else {
                ""
            }
        );
    }
    let deflection: Vec<String> = types
        .atom_kinds
        .iter()
        .enumerate()
        .filter(|(_, k)| k.deflection)
        .map(|(t, _)| (t + 1).to_string())
        .collect();
    let _ = writeln!(out, "group deflection type {}", deflection.join(" "));
    out += "# Supports: the force on a held DOF is zeroed (the balls start at rest).\n";
    for (held, list) in types_by(types, |k| k.held) {
        if !held.iter().any(|&h| h) {
            continue;
        }
        let name: String = ["x", "y", "z"]
            .iter()
            .zip(held)
            .filter(|(_, h)| *h)
            .map(|(a, _)| *a)
            .collect();
        let comp = held.map(|h| if h { "0.0" } else { "NULL" });
        let _ = writeln!(out, "group held_{name} type {list}");
        let _ = writeln!(
            out,
            "fix hold_{name} held_{name} setforce {} {} {}",
            comp[0], comp[1], comp[2]
        );
    }
    out += "# Loads, written at full precision.\n";
    let mut n = 0;
    for (load, list) in types_by(types, |k| k.load_n.map(f64::to_bits)) {
        if load.iter().all(|&b| f64::from_bits(b) == 0.0) {
            continue;
        }
        n += 1;
        let f = load.map(f64::from_bits);
        let _ = writeln!(out, "group load_{n} type {list}");
        let _ = writeln!(
            out,
            "fix load_{n} load_{n} addforce {} {} {}",
            num(f[0]),
            num(f[1]),
            num(f[2])
        );
        if method == Method::Minimize {
            // The minimizer sees the load only through its potential energy -F.x.
            let _ = writeln!(out, "fix_modify load_{n} energy yes");
        }
    }
    out
}

/// The deck: the template with every `{{key}}` filled in.
pub fn deck(model: &Model, plan: &Plan, types: &Types) -> Result<String> {
    let max_r0 = model
        .bonds
        .iter()
        .map(|b| b.rest_length_m)
        .fold(0.0, f64::max);
    let d = model.lattice.spacing_m;
    let s = &plan.settings;
    let (method_setup, advance) = match s.method {
        Method::Relax => {
            let reference = reference_mass_kg(model);
            let mut scale = String::new();
            for (t, k) in types.atom_kinds.iter().enumerate() {
                if k.mass_kg != reference {
                    // Mass-proportional damping keeps the tuning of every mode the same.
                    let _ = write!(scale, " scale {} {}", t + 1, num(k.mass_kg / reference));
                }
            }
            (
                format!(
                    "fix             bbr_integrate all nve\n\
                     fix             bbr_damping all viscous {}{scale}\n\
                     timestep        {}",
                    num(plan.gamma_kg_per_s.unwrap_or(0.0)),
                    num(plan.dt_s.unwrap_or(0.0))
                ),
                // Setup only before the first chunk: the state carries over unchanged.
                format!("run             {} pre no post no", plan.chunk),
            )
        }
        Method::Minimize => (
            format!(
                "compute         thermo_pe all pe\n\
                 neigh_modify    delay 0 every 1 check yes\n\
                 min_style       cg\n\
                 min_modify      line quadratic dmax {}",
                num(plan.dmax_m.unwrap_or(1e-6))
            ),
            // Up to ten force evaluations per iteration for the line search.
            format!(
                "minimize        0.0 0.0 {} {}",
                plan.chunk,
                plan.chunk.saturating_mul(10)
            ),
        ),
    };
    let values: Vec<(&str, String)> = vec![
        ("method", s.method.name().to_string()),
        ("deck_file", DECK_FILE.into()),
        ("data_file", DATA_FILE.into()),
        ("groups_file", GROUPS_FILE.into()),
        ("positions_file", POSITIONS_FILE.into()),
        ("bonds_file", BONDS_FILE.into()),
        ("chunk", plan.chunk.to_string()),
        ("tolerance", num(s.tolerance)),
        ("residual_tolerance", num(s.residual_tolerance)),
        ("max_steps", s.max_steps.to_string()),
        // Beyond the longest bond with room for its stretch.
        ("ghost_cutoff_m", num(1.5 * max_r0.max(d))),
        ("skin_m", num(SKIN_OVER_SPACING * d)),
        ("load_norm_n", num(plan.load_norm_n)),
        ("method_setup", method_setup),
        ("advance", advance),
    ];
    let mut text = TEMPLATE.to_string();
    for (key, value) in &values {
        text = text.replace(&format!("{{{{{key}}}}}"), value);
    }
    if let Some(at) = text.find("{{") {
        let rest: String = text[at..].chars().take(40).collect();
        return Err(Error::Other(format!(
            "liggghts_inputs/bbr_static.in.template has a placeholder bbr-dem does not fill: {rest}"
        )));
    }
    Ok(text)
}

/// Writes the data file, the groups file and the deck into `dir`.
pub fn write_inputs(dir: &Path, model: &Model, plan: &Plan, types: &Types) -> Result<()> {
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|e| Error::io(path, e))
    };
    write(DATA_FILE, &data_file(model, types))?;
    write(GROUPS_FILE, &groups_file(types, plan.settings.method))?;
    write(DECK_FILE, &deck(model, plan, types)?)
}

// ---- reading the output --------------------------------------------------------------------------

/// One line `BBR-CHUNK step deflection residual change` of the deck's loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chunk {
    pub step: u64,
    pub deflection_m: f64,
    pub residual: f64,
    pub change: f64,
}

/// What the screen output says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Screen {
    pub version: Option<String>,
    /// Lines starting with ERROR, in order.
    pub errors: Vec<String>,
    pub warnings: usize,
    pub chunks: Vec<Chunk>,
    /// (reason, step) of `BBR-DONE`: converged, max-steps or stalled.
    pub done: Option<(String, u64)>,
    /// `BBR-END`: the deck ran to its last line.
    pub ended: bool,
    /// Counts read_data reports.
    pub atoms: Option<usize>,
    pub bonds: Option<usize>,
    /// Sum of the `Loop time of T on P procs for N steps` lines.
    pub loop_time_s: f64,
    pub loop_steps: u64,
    pub procs: Option<usize>,
    /// Sum of the minimizer's `Iterations, force evaluations = I E`.
    pub force_evaluations: u64,
}

/// A number as LIGGGHTS prints it, non-finite ones included (`nan`, `-nan`, `inf`).
fn number(token: &str) -> Option<f64> {
    let t = token.to_ascii_lowercase();
    if t.contains("nan") {
        return Some(f64::NAN);
    }
    if t.contains("inf") {
        return Some(if t.starts_with('-') {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        });
    }
    t.parse().ok()
}

impl Screen {
    pub fn parse(text: &str) -> Screen {
        let mut s = Screen::default();
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with("ERROR") {
                s.errors.push(t.to_string());
            } else if t.starts_with("WARNING") {
                s.warnings += 1;
            } else if let Some(chunk) = parse_chunk(t) {
                s.chunks.push(chunk);
            } else if let Some(rest) = t.strip_prefix("BBR-DONE ") {
                let mut w = rest.split_whitespace();
                if let (Some(reason), Some(step)) =
                    (w.next(), w.next().and_then(|v| v.parse().ok()))
                {
                    s.done = Some((reason.to_string(), step));
                }
            } else if t == "BBR-END" {
                s.ended = true;
            } else if t.starts_with("LIGGGHTS (") && s.version.is_none() {
                s.version = Some(t.to_string());
            } else if let Some(rest) = t.strip_prefix("Loop time of ") {
                // "Loop time of T on P procs for N steps with A atoms ..."
                let w: Vec<&str> = rest.split_whitespace().collect();
                if w.len() >= 6 && w[1] == "on" && w[3] == "procs" && w[4] == "for" {
                    if let (Ok(time), Ok(procs), Ok(steps)) =
                        (w[0].parse::<f64>(), w[2].parse(), w[5].parse::<u64>())
                    {
                        s.loop_time_s += time;
                        s.loop_steps += steps;
                        s.procs = Some(procs);
                    }
                }
            } else if let Some(rest) = t.strip_prefix("Iterations, force evaluations =") {
                if let Some(e) = rest
                    .split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<u64>().ok())
                {
                    s.force_evaluations += e;
                }
            } else {
                let w: Vec<&str> = t.split_whitespace().collect();
                if w.len() == 2 {
                    if let Ok(n) = w[0].parse::<usize>() {
                        match w[1] {
                            "atoms" if s.atoms.is_none() => s.atoms = Some(n),
                            "bonds" if s.bonds.is_none() => s.bonds = Some(n),
                            _ => {}
                        }
                    }
                }
            }
        }
        s
    }
}

/// `BBR-CHUNK step deflection residual change`; the echoed `print "BBR-CHUNK ${...}"` command
/// does not start with the marker and is skipped.
pub fn parse_chunk(line: &str) -> Option<Chunk> {
    let rest = line.trim().strip_prefix("BBR-CHUNK ")?;
    let w: Vec<&str> = rest.split_whitespace().collect();
    if w.len() != 4 {
        return None;
    }
    Some(Chunk {
        step: w[0].parse().ok()?,
        deflection_m: number(w[1])?,
        residual: number(w[2])?,
        change: number(w[3])?,
    })
}

/// The rows of a LAMMPS-style dump after `ITEM: <section>`, with the count given after
/// `ITEM: NUMBER OF <count_item>`.
fn dump_rows<'a>(
    text: &'a str,
    file: &str,
    count_item: &str,
    section: &str,
) -> std::result::Result<(usize, Vec<&'a str>), String> {
    let mut lines = text.lines();
    let mut count = None;
    while let Some(line) = lines.next() {
        if line.starts_with(&format!("ITEM: NUMBER OF {count_item}")) {
            count = lines.next().and_then(|l| l.trim().parse::<usize>().ok());
        } else if line.starts_with(&format!("ITEM: {section}")) {
            let count = count.ok_or_else(|| {
                format!("{file} is malformed: no number of {count_item} before its rows")
            })?;
            let rows: Vec<&str> = lines.filter(|l| !l.trim().is_empty()).collect();
            return Ok((count, rows));
        }
    }
    Err(format!(
        "{file} is truncated or malformed: no `ITEM: {section}` section"
    ))
}

/// Final positions (m) in model order from the `id x y z` dump.
pub fn parse_positions(text: &str, model: &Model) -> std::result::Result<Vec<[f64; 3]>, String> {
    let n = model.particles.len();
    let (count, rows) = dump_rows(text, POSITIONS_FILE, "ATOMS", "ATOMS")?;
    if count != n {
        return Err(format!(
            "atom count differs: LIGGGHTS dumped {count} atoms, the model has {n}"
        ));
    }
    if rows.len() < count {
        return Err(format!(
            "{POSITIONS_FILE} is truncated: {} of {count} atom rows",
            rows.len()
        ));
    }
    let mut x = vec![[f64::NAN; 3]; n];
    let mut seen = vec![false; n];
    for (k, row) in rows.iter().enumerate() {
        let w: Vec<&str> = row.split_whitespace().collect();
        let bad = || format!("{POSITIONS_FILE} row {}: cannot read `{row}`", k + 1);
        if w.len() != 4 {
            return Err(bad());
        }
        let id: usize = w[0].parse().map_err(|_| bad())?;
        if id == 0 || id > n || seen[id - 1] {
            return Err(format!(
                "{POSITIONS_FILE} row {}: atom id {id} is out of range or repeated",
                k + 1
            ));
        }
        seen[id - 1] = true;
        for a in 0..3 {
            let v = number(w[1 + a]).ok_or_else(bad)?;
            if !v.is_finite() {
                return Err(format!(
                    "non-finite position in {POSITIONS_FILE} ({} = {}) of {}: the run blew up",
                    ["x", "y", "z"][a],
                    w[1 + a],
                    model.describe_particle(id - 1)
                ));
            }
            x[id - 1][a] = v;
        }
    }
    Ok(x)
}

/// Per-bond forces in model order from the `batom1 batom2 btype dist force` dump, with the
/// BondForce convention of `bond_law`: the force on particle i (the lower id), tension pulling
/// i toward j along the current bond direction. LIGGGHTS's force is -dE/dr, negative in tension.
pub fn parse_bond_forces(
    text: &str,
    model: &Model,
    types: &Types,
    positions: &[[f64; 3]],
) -> std::result::Result<Vec<BondForce>, String> {
    let nb = model.bonds.len();
    let (count, rows) = dump_rows(text, BONDS_FILE, "ENTRIES", "ENTRIES")?;
    if count != nb {
        return Err(format!(
            "bond count differs: LIGGGHTS dumped {count} bonds, the model has {nb}"
        ));
    }
    if rows.len() < count {
        return Err(format!(
            "{BONDS_FILE} is truncated: {} of {count} bond rows",
            rows.len()
        ));
    }
    let index: HashMap<(usize, usize), usize> = model
        .bonds
        .iter()
        .enumerate()
        .map(|(k, b)| ((b.i, b.j), k))
        .collect();
    let mut forces = vec![BondForce::default(); nb];
    let mut seen = vec![false; nb];
    for (row_no, row) in rows.iter().enumerate() {
        let w: Vec<&str> = row.split_whitespace().collect();
        let bad = || format!("{BONDS_FILE} row {}: cannot read `{row}`", row_no + 1);
        if w.len() != 5 {
            return Err(bad());
        }
        let a: usize = w[0].parse().map_err(|_| bad())?;
        let b: usize = w[1].parse().map_err(|_| bad())?;
        let btype: usize = w[2].parse().map_err(|_| bad())?;
        let (i, j) = (a.min(b).wrapping_sub(1), a.max(b).wrapping_sub(1));
        let k = *index.get(&(i, j)).ok_or_else(|| {
            format!(
                "{BONDS_FILE} row {}: LIGGGHTS has a bond {a}-{b} that the model does not",
                row_no + 1
            )
        })?;
        if seen[k] {
            return Err(format!(
                "{BONDS_FILE}: bond {a}-{b} appears twice (the model has it once)"
            ));
        }
        seen[k] = true;
        if btype != types.bond_type[k] + 1 {
            return Err(format!(
                "{BONDS_FILE}: bond {a}-{b} has type {btype} in LIGGGHTS, {} in the data file",
                types.bond_type[k] + 1
            ));
        }
        let dist = number(w[3]).ok_or_else(bad)?;
        let force = number(w[4]).ok_or_else(bad)?;
        if !dist.is_finite() || !force.is_finite() {
            return Err(format!(
                "non-finite value in {BONDS_FILE} (length {}, force {}) of bond {a}-{b}: the run blew up",
                w[3], w[4]
            ));
        }
        let rij = bond_law::sub(positions[j], positions[i]);
        let len = bond_law::dot(rij, rij).sqrt();
        if (len - dist).abs() > 1e-9 * model.bonds[k].rest_length_m {
            return Err(format!(
                "{BONDS_FILE}: bond {a}-{b} is {dist} m long there but {len} m from {POSITIONS_FILE}"
            ));
        }
        let tension = -force;
        forces[k].force_on_i_n = bond_law::scale(rij, tension / len);
    }
    Ok(forces)
}

// ---- running LIGGGHTS ------------------------------------------------------------------------

/// The LIGGGHTS engine. `executable` and `mpirun` override the environment variables
/// BBR_LIGGGHTS and BBR_MPIRUN, which override the search on PATH.
#[derive(Debug, Clone, Default)]
pub struct Liggghts {
    pub executable: Option<PathBuf>,
    pub mpirun: Option<PathBuf>,
}

fn engine_error(message: impl Into<String>) -> Error {
    external::engine_error(ENGINE_NAME, message)
}

/// The last `n` lines of a file, for error messages.
fn last_lines(path: &Path, n: usize) -> String {
    external::tail(path, n, " | ", Some("Histogram"))
}

struct Finished {
    status: ExitStatus,
    wall_s: f64,
}

impl Liggghts {
    /// The command line: [mpirun -np N] [stdbuf -oL -eL] liggghts -in DECK -log none.
    fn command(&self, ranks: usize) -> Result<Command> {
        let liggghts = external::locate(
            self.executable.as_deref(),
            EXECUTABLE_ENV,
            "liggghts",
            "apt-get install liggghts",
        )
        .map_err(engine_error)?;
        let mut argv: Vec<std::ffi::OsString> = Vec::new();
        if ranks > 1 {
            let mpirun = external::locate(
                self.mpirun.as_deref(),
                MPIRUN_ENV,
                "mpirun",
                "apt-get install openmpi-bin",
            )
            .map_err(|m| engine_error(format!("--mpi {ranks} needs mpirun: {m}")))?;
            argv = external::mpirun_argv(&mpirun, ranks);
        }
        // Line-buffered: an MPI abort then cannot swallow the ERROR line.
        if let Some(stdbuf) = external::on_path("stdbuf") {
            argv.push(stdbuf.into());
            argv.push("-oL".into());
            argv.push("-eL".into());
        }
        argv.push(liggghts.into());
        // The screen is the log (kept in SCREEN_FILE); the deck echoes its own setup.
        for a in ["-in", DECK_FILE, "-log", "none"] {
            argv.push(a.into());
        }
        Ok(external::command(&argv))
    }

    /// Runs the deck in `dir`, showing progress and enforcing the time limit.
    fn execute(
        &self,
        cmd: Command,
        dir: &Path,
        plan: &Plan,
        opts: &RunOptions,
    ) -> Result<Finished> {
        let mut process = Process::start(
            ENGINE_NAME,
            cmd,
            // Every mpirun in a network of its own that holds only loopback.
            if opts.mpi_ranks > 1 {
                Network::LoopbackOnly
            } else {
                Network::Host
            },
            dir,
            SCREEN_FILE,
            STDERR_FILE,
            "install LIGGGHTS with `apt-get install liggghts`",
        )?;
        let bar = if opts.progress {
            let bar = indicatif::ProgressBar::new_spinner();
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            bar.enable_steady_tick(Duration::from_millis(200));
            bar
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_message(format!(
            "LIGGGHTS {} ({} rank{}): reading the beam",
            plan.settings.method.name(),
            opts.mpi_ranks,
            if opts.mpi_ranks == 1 { "" } else { "s" }
        ));
        let mut tail = Tail::new(dir.join(SCREEN_FILE));
        let unit = match plan.settings.method {
            Method::Relax => "step",
            Method::Minimize => "iteration",
        };
        let mut last: Option<Chunk> = None;
        let ended = process.wait(opts.time_limit_s, || {
            for line in tail.new_lines() {
                if let Some(c) = parse_chunk(&line) {
                    bar.set_message(format!(
                        "LIGGGHTS {}: {unit} {} | deflection {:.9e} m | change {:.2e} | residual {:.2e}",
                        plan.settings.method.name(),
                        c.step,
                        c.deflection_m,
                        c.change,
                        c.residual
                    ));
                    last = Some(c);
                }
            }
        })?;
        bar.finish_and_clear();
        match ended {
            Ended::Exited(status) => Ok(Finished {
                status,
                wall_s: process.elapsed_s(),
            }),
            Ended::TimeLimit => {
                let at = last
                    .map(|c| {
                        format!(
                            " at {unit} {} (last relative change {:.3e}, residual {:.3e})",
                            c.step, c.change, c.residual
                        )
                    })
                    .unwrap_or_else(|| " before the first chunk finished".into());
                Err(engine_error(format!(
                    "time limit of {} s reached{at}; LIGGGHTS was stopped (raise --time-limit)",
                    opts.time_limit_s
                )))
            }
        }
    }

    /// Everything after the run directory exists; errors leave it for the caller to keep.
    fn run_in(
        &self,
        cmd: Command,
        dir: &Path,
        model: &Model,
        plan: &Plan,
        opts: &RunOptions,
    ) -> Result<RunResult> {
        let mut timer = Timer::start();
        let types = Types::of(model);
        // A reused run directory may hold an earlier run's dumps: never read those back.
        external::clear_outputs(dir, &[POSITIONS_FILE, BONDS_FILE])?;
        write_inputs(dir, model, plan, &types)?;
        timer.lap("write LIGGGHTS input");
        let finished = self.execute(cmd, dir, plan, opts)?;
        timer.lap("LIGGGHTS");
        let screen_path = dir.join(SCREEN_FILE);
        let text = std::fs::read_to_string(&screen_path).map_err(|e| Error::io(&screen_path, e))?;
        let screen = Screen::parse(&text);
        check_screen(&screen, finished.status, model, plan.residual_floor, dir)?;
        let result = self.read_result(dir, model, plan, &types, &screen, finished.wall_s, opts)?;
        timer.lap("read LIGGGHTS output");
        let mut result = result;
        result.timings_s = timer.into_phases();
        Ok(result)
    }

    #[allow(clippy::too_many_arguments)]
    fn read_result(
        &self,
        dir: &Path,
        model: &Model,
        plan: &Plan,
        types: &Types,
        screen: &Screen,
        wall_s: f64,
        opts: &RunOptions,
    ) -> Result<RunResult> {
        let read = |name: &str| {
            let path = dir.join(name);
            let text = std::fs::read_to_string(&path).map_err(|e| {
                engine_error(format!(
                    "LIGGGHTS wrote no {name} ({e}); last screen lines: {}",
                    last_lines(&dir.join(SCREEN_FILE), 4)
                ))
            })?;
            external::check_written(dir, name).map_err(engine_error)?;
            Ok::<_, Error>(text)
        };
        let positions = parse_positions(&read(POSITIONS_FILE)?, model).map_err(engine_error)?;
        let forces = parse_bond_forces(&read(BONDS_FILE)?, model, types, &positions)
            .map_err(engine_error)?;
        let displacement: Vec<[f64; 3]> = positions
            .iter()
            .zip(&model.particles)
            .map(|(x, p)| bond_law::sub(*x, p.position_m))
            .collect();
        let residual =
            crate::solver::implicit::relative_residual(model, &displacement, None, &forces);
        let (reason, steps) = screen.done.clone().unwrap_or_default();
        let last = screen.chunks.last().copied();
        let s = &plan.settings;
        let unit = match s.method {
            Method::Relax => "steps",
            Method::Minimize => "CG iterations",
        };
        let mut info = serde_json::Map::new();
        let mut put = |k: &str, v: serde_json::Value| {
            info.insert(k.into(), v);
        };
        put("method", s.method.name().into());
        put("stop", reason.clone().into());
        put("mpi_ranks", opts.mpi_ranks.into());
        put("chunk", plan.chunk.into());
        put("tolerance", s.tolerance.into());
        put("residual_tolerance", s.residual_tolerance.into());
        put("max_steps", s.max_steps.into());
        put("first_mode_estimate_rad_s", plan.first_mode_rad_s.into());
        put(
            "highest_mode_estimate_rad_s",
            plan.highest_mode_rad_s.into(),
        );
        if let Some(dt) = plan.dt_s {
            put("time_step_s", dt.into());
            put("dt_factor", s.dt_factor.into());
        }
        if let Some(g) = plan.gamma_kg_per_s {
            put("viscous_gamma_kg_per_s", g.into());
            put("damping_ratio", s.damping_ratio.into());
        }
        if let Some(d) = plan.dmax_m {
            put("dmax_m", d.into());
            put("force_evaluations", screen.force_evaluations.into());
        }
        put("residual_floor_estimate", plan.residual_floor.into());
        put("atom_types", types.atom_kinds.len().into());
        put("bond_types", types.bond_coeffs.len().into());
        if let Some(c) = last {
            put("last_relative_change", c.change.into());
            put("liggghts_fnorm_over_load", c.residual.into());
        }
        put("liggghts_wall_s", wall_s.into());
        put("liggghts_loop_time_s", screen.loop_time_s.into());
        if screen.loop_steps > 0 && !model.bonds.is_empty() {
            let ns =
                screen.loop_time_s * 1e9 / (screen.loop_steps as f64 * model.bonds.len() as f64);
            put("ns_per_bond_step", ns.into());
        }
        put("warnings", screen.warnings.into());
        if let Some(v) = &screen.version {
            put("liggghts_version", v.clone().into());
        }
        let history = screen
            .chunks
            .iter()
            .map(|c| (c.step, c.deflection_m))
            .collect();
        let criterion = format!(
            "LIGGGHTS {} in chunks of {} {unit}: stop when the relative change of the midspan \
             deflection over a chunk < {:e} and fnorm/|load| < {:e}; residual recomputed from the dumps",
            s.method.name(),
            plan.chunk,
            s.tolerance,
            s.residual_tolerance
        );
        let result = RunResult {
            engine: ENGINE_NAME.into(),
            kinematics: Kinematics::GeometricallyExact,
            displacement_m: displacement,
            rotation_rad: None,
            bond_forces: forces,
            convergence: Convergence {
                converged: reason == "converged",
                steps: Some(steps),
                residual: Some(residual),
                history,
                criterion,
            },
            timings_s: Vec::new(),
            info,
        };
        if let Some(what) = result.first_non_finite() {
            return Err(engine_error(format!(
                "LIGGGHTS produced a non-finite {what}"
            )));
        }
        Ok(result)
    }
}

/// Turns what the screen says into the first error that applies, if any.
fn check_screen(
    screen: &Screen,
    status: ExitStatus,
    model: &Model,
    residual_floor: f64,
    dir: &Path,
) -> Result<()> {
    if let Some(c) = screen
        .chunks
        .iter()
        .find(|c| !c.deflection_m.is_finite() || !c.residual.is_finite())
    {
        return Err(engine_error(format!(
            "non-finite values at step {} (deflection {}, residual {}): the run blew up; lower \
             --set dt_factor",
            c.step, c.deflection_m, c.residual
        )));
    }
    if let Some(e) = screen.errors.iter().find(|e| e.contains("Bond atoms")) {
        return Err(engine_error(format!(
            "\"{e}\": bonded atoms left the reach of their partner, either a blow-up (time step \
             too large: lower --set dt_factor) or bonds longer than the ghost cutoff \
             (`communicate single cutoff` in {DECK_FILE})"
        )));
    }
    if let Some(e) = screen.errors.first() {
        return Err(engine_error(format!("LIGGGHTS stopped with \"{e}\"")));
    }
    if !status.success() {
        return Err(engine_error(format!(
            "LIGGGHTS exited with {status} and no ERROR line; last lines of {SCREEN_FILE}: {}; \
             of {STDERR_FILE}: {}",
            last_lines(&dir.join(SCREEN_FILE), 3),
            last_lines(&dir.join(STDERR_FILE), 3)
        )));
    }
    if let Some(n) = screen.atoms.filter(|&n| n != model.particles.len()) {
        return Err(engine_error(format!(
            "atom count differs: LIGGGHTS read {n} atoms, the model has {}",
            model.particles.len()
        )));
    }
    if let Some(n) = screen.bonds.filter(|&n| n != model.bonds.len()) {
        return Err(engine_error(format!(
            "bond count differs: LIGGGHTS read {n} bonds, the model has {}",
            model.bonds.len()
        )));
    }
    match &screen.done {
        None => Err(engine_error(format!(
            "the deck's loop did not finish (no BBR-DONE line in {SCREEN_FILE}: truncated output); \
             last lines: {}",
            last_lines(&dir.join(SCREEN_FILE), 3)
        ))),
        Some((reason, step)) if reason != "converged" => {
            let last = screen
                .chunks
                .last()
                .map(|c| {
                    format!(
                        "last relative change {:.3e}, fnorm/|load| {:.3e}",
                        c.change, c.residual
                    )
                })
                .unwrap_or_default();
            let what = if reason == "stalled" {
                "the minimizer stopped making progress (try a smaller --set dmax_m)"
            } else {
                "max_steps reached (raise --set max_steps)"
            };
            Err(engine_error(format!(
                "not converged after {step} steps: {what}; {last}. The residual cannot fall much \
                 below ~{residual_floor:.1e} at this load (double-precision absolute coordinates): \
                 loosen --set residual or raise --load-scale if it is stuck there"
            )))
        }
        Some(_) if !screen.ended => Err(engine_error(format!(
            "output is truncated: the deck converged but never reached its end (no BBR-END in \
             {SCREEN_FILE})"
        ))),
        Some(_) => Ok(()),
    }
}

impl Engine for Liggghts {
    fn name(&self) -> &'static str {
        ENGINE_NAME
    }

    fn supports(&self, model: &Model) -> std::result::Result<(), String> {
        if model.bond_model != BondModel::Central {
            return Err(format!(
                "the {} model needs rotational bonds (shear, bending, twisting springs), and \
                 LIGGGHTS-PUBLIC 3.8.0 has none (only bond_style harmonic, a central spring); \
                 run this scene on native-implicit or yade, or use bond model \"central\"",
                model.bond_model.name()
            ));
        }
        if let Some((k, _)) = model.bonds.iter().enumerate().find(|(_, b)| {
            let s = b.stiffness;
            s.ks_n_per_m != 0.0 || s.kb_nm_per_rad != 0.0 || s.kt_nm_per_rad != 0.0
        }) {
            return Err(format!(
                "bond {k} has shear, bending or twisting stiffness, which bond_style harmonic \
                 cannot carry"
            ));
        }
        Ok(())
    }

    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        let settings = Settings::from_options(opts)?;
        if !opts.time_limit_s.is_finite() || opts.time_limit_s <= 0.0 {
            return Err(Error::input(
                "--time-limit",
                "time_limit",
                format!("{} is out of range (accepted: > 0 s)", opts.time_limit_s),
            ));
        }
        if opts.mpi_ranks == 0 {
            return Err(Error::input(
                "--mpi",
                "mpi",
                "0 is out of range (accepted: >= 1)",
            ));
        }
        // Nothing to run without LIGGGHTS (and mpirun): say so before writing anything.
        let cmd = self.command(opts.mpi_ranks)?;
        let mut timer = Timer::start();
        let plan = Plan::of(model, &settings)?;
        timer.lap("plan LIGGGHTS run");
        let dir = RunDir::create(ENGINE_NAME, opts, "bbr-liggghts-")?;
        let outcome = self
            .run_in(cmd, dir.path(), model, &plan, opts)
            .map(|mut result| {
                let mut phases = timer.into_phases();
                phases.append(&mut result.timings_s);
                result.timings_s = phases;
                result
            });
        dir.finish(outcome, opts.keep)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use std::collections::{BTreeSet, HashSet};
    use std::os::unix::process::ExitStatusExt;

    fn fixtures() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/liggghts")
    }

    fn fixture(name: &str) -> String {
        std::fs::read_to_string(fixtures().join(name)).unwrap()
    }

    /// The beam of the real LIGGGHTS output kept in tests/fixtures/liggghts.
    fn tiny() -> Model {
        Model::from_scene(&Scene::load(&fixtures().join("tiny.toml")).unwrap()).unwrap()
    }

    fn beam(nx: usize, ny: usize, nz: usize, bond: &str) -> Model {
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.0005\n\
                 [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\n{bond}\n[load]\ntotal_force_n = 0.98\n"
            ),
            "test",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    fn opts(pairs: &[(&str, &str)]) -> RunOptions {
        RunOptions {
            settings: pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
            ..Default::default()
        }
    }

    fn plan(model: &Model, pairs: &[(&str, &str)]) -> Plan {
        Plan::of(model, &Settings::from_options(&opts(pairs)).unwrap()).unwrap()
    }

    /// Section `name` of a LAMMPS data file: its non-empty lines up to the next section.
    fn section<'a>(text: &'a str, name: &str) -> Vec<&'a str> {
        let mut lines = text.lines().skip_while(|l| l.trim() != name).skip(1);
        let mut out = Vec::new();
        for l in lines.by_ref() {
            let t = l.trim();
            if t.is_empty() {
                if out.is_empty() {
                    continue;
                }
                break;
            }
            out.push(t);
        }
        out
    }

    #[test]
    fn data_file_gives_liggghts_the_model_to_the_last_bit() {
        let m = beam(7, 2, 3, "model = \"central\"\ndiagonal_ratio = 0.7");
        let types = Types::of(&m);
        let text = data_file(&m, &types);
        let header = |what: &str| -> usize {
            text.lines()
                .find(|l| {
                    l.trim().ends_with(what)
                        && l.split_whitespace().count() == what.split(' ').count() + 1
                })
                .and_then(|l| l.split_whitespace().next()?.parse().ok())
                .unwrap()
        };
        assert_eq!(header("atoms"), m.particles.len());
        assert_eq!(header("bonds"), m.bonds.len());
        assert_eq!(header("atom types"), types.atom_kinds.len());
        assert_eq!(header("bond types"), types.bond_coeffs.len());
        let coeffs: Vec<(f64, f64)> = section(&text, "Bond Coeffs")
            .iter()
            .map(|l| {
                let w: Vec<f64> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
                (w[1], w[2])
            })
            .collect();
        let masses: Vec<f64> = section(&text, "Masses")
            .iter()
            .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
            .collect();
        let atoms = section(&text, "Atoms");
        assert_eq!(atoms.len(), m.particles.len());
        let mut atom_type = vec![0usize; m.particles.len()];
        for l in atoms {
            let w: Vec<&str> = l.split_whitespace().collect();
            let id: usize = w[0].parse().unwrap();
            let p = &m.particles[id - 1];
            assert_eq!(w[1], "1", "molecule id");
            atom_type[id - 1] = w[2].parse().unwrap();
            for a in 0..3 {
                let x: f64 = w[3 + a].parse().unwrap();
                assert_eq!(x.to_bits(), p.position_m[a].to_bits(), "atom {id}");
            }
            assert_eq!(masses[atom_type[id - 1] - 1].to_bits(), p.mass_kg.to_bits());
        }
        let bonds = section(&text, "Bonds");
        assert_eq!(bonds.len(), m.bonds.len());
        for (k, l) in bonds.iter().enumerate() {
            let w: Vec<usize> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
            let b = &m.bonds[k];
            assert_eq!((w[0], w[2], w[3]), (k + 1, b.i + 1, b.j + 1));
            let (kk, r0) = coeffs[w[1] - 1];
            // harmonic: E = K (r - r0)^2, force 2 K (r - r0) = kn (r - r0).
            assert_eq!((2.0 * kk).to_bits(), b.stiffness.kn_n_per_m.to_bits());
            assert_eq!(r0.to_bits(), b.rest_length_m.to_bits());
        }
    }

    #[test]
    fn bond_types_are_the_distinct_coefficient_pairs() {
        let mut m = beam(9, 3, 4, "model = \"central\"\ndiagonal_ratio = 0.5");
        let distinct = |m: &Model| -> usize {
            m.bonds
                .iter()
                .map(|b| (b.stiffness.kn_n_per_m.to_bits(), b.rest_length_m.to_bits()))
                .collect::<BTreeSet<_>>()
                .len()
        };
        let before = Types::of(&m).bond_coeffs.len();
        assert_eq!(before, distinct(&m));
        // Per-bond stiffness that differs by bond: three bonds with a new k give one new type
        // each only where (k, r0) is new.
        let r0 = m.bonds[0].rest_length_m;
        let same_r0: Vec<usize> = (0..m.bonds.len())
            .filter(|&k| m.bonds[k].rest_length_m == r0)
            .take(3)
            .collect();
        for &k in &same_r0 {
            m.bonds[k].stiffness.kn_n_per_m *= 3.0;
        }
        m.bonds[same_r0[2]].stiffness.kn_n_per_m *= 2.0;
        let types = Types::of(&m);
        assert_eq!(types.bond_coeffs.len(), distinct(&m));
        assert_eq!(types.bond_coeffs.len(), before + 2);
        for (k, b) in m.bonds.iter().enumerate() {
            let (kk, r0) = types.bond_coeffs[types.bond_type[k]];
            assert_eq!(2.0 * kk, b.stiffness.kn_n_per_m);
            assert_eq!(r0, b.rest_length_m);
        }
    }

    /// Atom ids (0-based) of the groups file's `group NAME type ...` line.
    fn group_members(groups: &str, name: &str, types: &Types) -> HashSet<usize> {
        let line = groups
            .lines()
            .find(|l| l.starts_with(&format!("group {name} type ")))
            .unwrap_or_else(|| panic!("no group {name}"));
        let listed: HashSet<usize> = line
            .split_whitespace()
            .skip(3)
            .map(|t| t.parse::<usize>().unwrap() - 1)
            .collect();
        (0..types.atom_type.len())
            .filter(|p| listed.contains(&types.atom_type[*p]))
            .collect()
    }

    #[test]
    fn groups_hold_the_supports_and_carry_the_load() {
        for nx in [8, 9] {
            let m = beam(nx, 3, 3, "model = \"central\"");
            let types = Types::of(&m);
            let groups = groups_file(&types, Method::Relax);
            let with = |pattern: [bool; 3]| -> HashSet<usize> {
                (0..m.particles.len())
                    .filter(|&p| m.fixed[p][..3] == pattern)
                    .collect()
            };
            assert_eq!(
                group_members(&groups, "held_z", &types),
                with([false, false, true])
            );
            assert_eq!(
                group_members(&groups, "held_yz", &types),
                with([false, true, true])
            );
            assert_eq!(
                group_members(&groups, "held_xyz", &types),
                with([true, true, true])
            );
            assert!(groups.contains("fix hold_z held_z setforce NULL NULL 0.0"));
            assert!(groups.contains("fix hold_yz held_yz setforce NULL 0.0 0.0"));
            let deflection = group_members(&groups, "deflection", &types);
            assert_eq!(
                deflection,
                m.groups.deflection.iter().copied().collect::<HashSet<_>>()
            );
            // The addforce lines, applied to their groups, sum to the total load.
            let mut total = 0.0;
            for line in groups.lines().filter(|l| l.contains(" addforce ")) {
                let w: Vec<&str> = line.split_whitespace().collect();
                let fz: f64 = w[6].parse().unwrap();
                total += fz * group_members(&groups, w[2], &types).len() as f64;
            }
            assert!((total + m.total_load_n).abs() < 1e-15 * m.total_load_n);
            assert!(!groups.contains("energy yes"));
            assert!(groups_file(&types, Method::Minimize).contains("fix_modify load_1 energy yes"));
        }
    }

    #[test]
    fn deck_fills_every_placeholder_for_both_methods() {
        let m = beam(10, 2, 3, "model = \"central\"");
        let types = Types::of(&m);
        for method in ["relax", "minimize"] {
            let p = plan(&m, &[("method", method)]);
            let text = deck(&m, &p, &types).unwrap();
            assert!(!text.contains("{{") && !text.contains("}}"), "{text}");
            assert!(text.contains(&format!("read_data       {DATA_FILE}")));
            assert!(text.contains(&format!("include         {GROUPS_FILE}")));
            assert!(text.contains("format \"%d %.17g %.17g %.17g\""));
            assert!(text.contains("bond/local dist force"));
            if method == "relax" {
                assert!(text.contains("fix             bbr_damping all viscous "));
                assert!(text.contains("pre no post no"));
                assert!(!text.contains("minimize "));
            } else {
                assert!(text.contains("min_style       cg"));
                assert!(text.contains("min_modify      line quadratic dmax "));
                assert!(text.contains("compute         thermo_pe all pe"));
                assert!(!text.contains("viscous"));
            }
        }
    }

    #[test]
    fn settings_are_validated_and_name_the_key() {
        let bad = [
            (vec![("bogus", "1")], "bogus"),
            (vec![("method", "cg")], "method"),
            (vec![("tolerance", "0")], "tolerance"),
            (vec![("tolerance", "abc")], "tolerance"),
            (vec![("residual", "2")], "residual"),
            (vec![("damping", "-1")], "damping"),
            (vec![("dt_factor", "1.5")], "dt_factor"),
            (vec![("chunk", "2.5")], "chunk"),
            (vec![("max_steps", "0")], "max_steps"),
            (vec![("method", "minimize"), ("damping", "0.9")], "damping"),
            (vec![("method", "relax"), ("dmax_m", "1e-6")], "dmax_m"),
        ];
        for (pairs, key) in bad {
            let e = Settings::from_options(&opts(&pairs)).unwrap_err();
            assert_eq!(e.field(), Some(key), "{e}");
        }
        let s = Settings::from_options(&opts(&[
            ("method", "minimize"),
            ("chunk", "50"),
            ("dmax_m", "1e-7"),
        ]))
        .unwrap();
        assert_eq!(s.method, Method::Minimize);
        assert_eq!(s.chunk, Some(50));
        assert_eq!(s.dmax_m, Some(1e-7));
    }

    #[test]
    fn parallel_bond_scene_is_refused_not_run_as_another_model() {
        let m = beam(6, 2, 2, "model = \"parallel-bond\"\nalpha = 1.0");
        let engine = Liggghts {
            executable: Some(fixtures().join("fake_liggghts_ok.sh")),
            mpirun: None,
        };
        let e = crate::engine::run(&engine, &m, &RunOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("rotational") && msg.contains("parallel-bond"),
            "{msg}"
        );
        assert!(matches!(e, Error::Engine { run_dir: None, .. }));
        // A central model carrying shear stiffness is refused as well.
        let mut c = beam(6, 2, 2, "model = \"central\"");
        c.bonds[3].stiffness.ks_n_per_m = 1.0;
        assert!(engine.supports(&c).unwrap_err().contains("bond 3"));
    }

    /// Eigenvalues of M^-1/2 K M^-1/2 on the free DOFs, from the assembled bond matrices, and
    /// the frequency of the mode that carries most of the static deflection under the load (the
    /// first vertical bending mode; lateral and torsional modes, lower on a narrow beam, are not
    /// excited by the symmetric load).
    fn dense_modes(m: &Model) -> (Vec<f64>, f64) {
        let free: Vec<(usize, usize)> = (0..m.particles.len())
            .flat_map(|p| (0..3).map(move |a| (p, a)))
            .filter(|&(p, a)| !m.fixed[p][a])
            .collect();
        let index: HashMap<(usize, usize), usize> =
            free.iter().enumerate().map(|(k, &pa)| (pa, k)).collect();
        let n = free.len();
        let mut k = nalgebra::DMatrix::<f64>::zeros(n, n);
        for b in &m.bonds {
            let kb = bond_law::bond_stiffness_matrix(m, b, 3);
            let dofs: Vec<(usize, usize)> = (0..3)
                .map(|a| (b.i, a))
                .chain((0..3).map(|a| (b.j, a)))
                .collect();
            for (r, dr) in dofs.iter().enumerate() {
                for (c, dc) in dofs.iter().enumerate() {
                    if let (Some(&ir), Some(&ic)) = (index.get(dr), index.get(dc)) {
                        let s =
                            1.0 / (m.particles[dr.0].mass_kg * m.particles[dc.0].mass_kg).sqrt();
                        k[(ir, ic)] += kb[r][c] * s;
                    }
                }
            }
        }
        let mut f = nalgebra::DVector::<f64>::zeros(n);
        for &(p, load) in &m.loads {
            for a in 0..3 {
                if let Some(&i) = index.get(&(p, a)) {
                    f[i] += load[a] / m.particles[p].mass_kg.sqrt();
                }
            }
        }
        let eig = k.symmetric_eigen();
        let carrier = (0..n)
            .max_by(|&a, &b| {
                let share =
                    |i: usize| eig.eigenvectors.column(i).dot(&f).powi(2) / eig.eigenvalues[i];
                share(a).total_cmp(&share(b))
            })
            .unwrap();
        let bending = eig.eigenvalues[carrier].sqrt();
        let mut w: Vec<f64> = eig.eigenvalues.iter().copied().collect();
        w.sort_by(f64::total_cmp);
        (w, bending)
    }

    #[test]
    fn mode_estimates_against_the_exact_spectrum() {
        let m = beam(20, 3, 4, "model = \"central\"");
        let (w, bending) = dense_modes(&m);
        let highest = w[w.len() - 1].sqrt();
        let est = highest_mode_rad_s(&m);
        // Power iteration approaches the top from below.
        assert!(
            est <= highest * (1.0 + 1e-9) && est > 0.97 * highest,
            "{est} vs {highest}"
        );
        // The beam-theory first mode is an estimate; this stubby beam is softer than theory.
        let first = first_bending_mode_rad_s(&m);
        eprintln!("first bending mode: estimate {first:.5e}, exact {bending:.5e} rad/s");
        assert!(
            first > 0.8 * bending && first < 1.5 * bending,
            "{first} vs {bending}"
        );
    }

    #[test]
    fn verlet_step_limit_with_and_without_drag() {
        // Undamped velocity Verlet is stable up to omega dt = 2 exactly.
        assert!(verlet_amplification(1.999, 0.0) <= 1.0 + 1e-9);
        assert!(verlet_amplification(2.001, 0.0) > 1.0 + 1e-6);
        assert!((critical_time_step_s(1.0e6, 0.0) - 2.0e-6).abs() < 1e-18);
        // Drag on the half-step velocity shortens the stable step; check it against the
        // recurrence itself, iterated: bounded just below the limit, growing just above.
        let (omega, c) = (1.0e6, 3.0e5);
        let dt = critical_time_step_s(omega, c);
        assert!(dt < 2.0 / omega);
        let grow = |dt: f64| {
            let (w, g) = (omega * dt, c * dt);
            let (mut x, mut v, mut a) = (1.0f64, 0.0f64, -w * w);
            for _ in 0..20_000 {
                let vh = v + 0.5 * a;
                x += vh;
                a = -w * w * x - g * vh;
                v = vh + 0.5 * a;
            }
            x.abs() + v.abs()
        };
        assert!(grow(0.99 * dt) < 10.0, "{}", grow(0.99 * dt));
        // Above the limit the amplitude explodes (to inf or NaN within 20,000 steps).
        let above = grow(1.02 * dt);
        assert!(!above.is_finite() || above > 1e3, "{above}");
    }

    #[test]
    fn real_screen_output_is_read() {
        let s = Screen::parse(&fixture("tiny.screen.txt"));
        let m = tiny();
        assert_eq!(s.atoms, Some(m.particles.len()));
        assert_eq!(s.bonds, Some(m.bonds.len()));
        assert!(s.version.as_deref().unwrap().contains("3.8.0"));
        assert!(s.errors.is_empty() && s.ended);
        let (reason, step) = s.done.clone().unwrap();
        assert_eq!(reason, "converged");
        // Every step LIGGGHTS timed belongs to a chunk: the loop-time sum is the final step.
        assert_eq!(s.loop_steps, step);
        let last = *s.chunks.last().unwrap();
        assert_eq!(last.step, step);
        assert!(last.change < 1e-9 && last.residual < 1e-5);
        // Steps strictly increase chunk by chunk.
        assert!(s.chunks.windows(2).all(|w| w[1].step > w[0].step));
    }

    fn parse_fixture(m: &Model) -> std::result::Result<Vec<BondForce>, String> {
        let x = parse_positions(&fixture("tiny.positions.dump"), m)?;
        parse_bond_forces(&fixture("tiny.bonds.dump"), m, &Types::of(m), &x)
    }

    #[test]
    fn real_dumps_give_an_equilibrium_with_the_bond_law_convention() {
        let m = tiny();
        let x = parse_positions(&fixture("tiny.positions.dump"), &m).unwrap();
        let forces = parse_fixture(&m).unwrap();
        let u: Vec<[f64; 3]> = x
            .iter()
            .zip(&m.particles)
            .map(|(x, p)| bond_law::sub(*x, p.position_m))
            .collect();
        // Statics: the bond forces balance the loads on every free DOF.
        let r = crate::solver::implicit::relative_residual(&m, &u, None, &forces);
        assert!(r < 1e-8, "residual {r}");
        let fmax = forces
            .iter()
            .map(|f| bond_law::dot(f.force_on_i_n, f.force_on_i_n).sqrt())
            .fold(0.0, f64::max);
        for (b, f) in m.bonds.iter().zip(&forces) {
            // Harmonic spring on the current length, pulling i toward j in tension.
            let rij = bond_law::sub(x[b.j], x[b.i]);
            let len = bond_law::dot(rij, rij).sqrt();
            let tension = b.stiffness.kn_n_per_m * (len - b.rest_length_m);
            let expected = bond_law::scale(rij, tension / len);
            for a in 0..3 {
                assert!((f.force_on_i_n[a] - expected[a]).abs() < 1e-9 * fmax);
            }
        }
        let result = RunResult {
            engine: ENGINE_NAME.into(),
            kinematics: Kinematics::GeometricallyExact,
            displacement_m: u,
            rotation_rad: None,
            bond_forces: forces,
            convergence: Convergence::default(),
            timings_s: Vec::new(),
            info: Default::default(),
        };
        let me = crate::measure::Measures::of(&m, &result);
        assert!((me.reaction_left_n + me.reaction_right_n - m.total_load_n).abs() < 1e-8);
        assert!(me.sigma11_bottom_pa > 0.0 && me.sigma11_top_pa < 0.0);
        assert!(me.deflection_m > 0.0);
    }

    #[test]
    fn broken_dumps_are_refused_each_with_its_own_message() {
        let m = tiny();
        let pos = fixture("tiny.positions.dump");
        let bonds = fixture("tiny.bonds.dump");
        let x = parse_positions(&pos, &m).unwrap();
        let types = Types::of(&m);
        let drop_last = |t: &str, n: usize| {
            let lines: Vec<&str> = t.lines().collect();
            lines[..lines.len() - n].join("\n")
        };
        let e = parse_positions(&drop_last(&pos, 3), &m).unwrap_err();
        assert!(e.contains("truncated") && e.contains("13 of 16"), "{e}");
        let e = parse_positions(&pos.replace("ITEM: ATOMS", "ITEM: NOTHING"), &m).unwrap_err();
        assert!(e.contains("truncated or malformed"), "{e}");
        let other = beam(5, 2, 2, "model = \"central\"");
        let e = parse_positions(&pos, &other).unwrap_err();
        assert!(e.contains("atom count differs") && e.contains("20"), "{e}");
        let row = pos.lines().find(|l| l.starts_with("7 ")).unwrap();
        let nan_row = format!(
            "7 nan {}",
            row.split_whitespace().skip(2).collect::<Vec<_>>().join(" ")
        );
        let e = parse_positions(&pos.replace(row, &nan_row), &m).unwrap_err();
        assert!(e.contains("non-finite") && e.contains("particle 6"), "{e}");

        let e = parse_bond_forces(&drop_last(&bonds, 1), &m, &types, &x).unwrap_err();
        assert!(e.contains("truncated") && e.contains("59 of 60"), "{e}");
        let e = parse_bond_forces(
            &bonds.replace("NUMBER OF ENTRIES\n60", "NUMBER OF ENTRIES\n59"),
            &m,
            &types,
            &x,
        )
        .unwrap_err();
        assert!(e.contains("bond count differs"), "{e}");
        let first = bonds
            .lines()
            .find(|l| l.starts_with("1 5 1 "))
            .unwrap()
            .to_string();
        let e = parse_bond_forces(
            &bonds.replace(&first, &first.replacen("1 5 1 ", "1 5 2 ", 1)),
            &m,
            &types,
            &x,
        )
        .unwrap_err();
        assert!(e.contains("type 2 in LIGGGHTS"), "{e}");
        let e = parse_bond_forces(
            &bonds.replace(&first, &first.replacen("1 5 1 ", "1 16 1 ", 1)),
            &m,
            &types,
            &x,
        )
        .unwrap_err();
        assert!(e.contains("does not"), "{e}");
        let w: Vec<&str> = first.split_whitespace().collect();
        let e = parse_bond_forces(
            &bonds.replace(&first, &format!("1 5 1 {} -nan", w[3])),
            &m,
            &types,
            &x,
        )
        .unwrap_err();
        assert!(e.contains("non-finite"), "{e}");
    }

    fn exit(code: i32) -> ExitStatus {
        ExitStatus::from_raw(code << 8)
    }

    fn screen_error(text: &str, code: i32) -> String {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(SCREEN_FILE), text).unwrap();
        check_screen(&Screen::parse(text), exit(code), &tiny(), 1e-9, dir.path())
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn screen_problems_each_have_their_own_message() {
        let good = fixture("tiny.screen.txt");
        let m = tiny();
        check_screen(&Screen::parse(&good), exit(0), &m, 1e-9, Path::new(".")).unwrap();
        let e = screen_error("ERROR: Unknown command: bogus 1 (./src/input.cpp:252)\n", 1);
        assert!(e.contains("\"ERROR: Unknown command: bogus 1"), "{e}");
        let e = screen_error(
            "ERROR on proc 0: Bond atoms 25 37 missing on proc 0 at step 10 (./src/neigh_bond.cpp:95)\n",
            1,
        );
        assert!(
            e.contains("Bond atoms 25 37 missing") && e.contains("ghost cutoff"),
            "{e}"
        );
        assert!(e.contains("blow-up"), "{e}");
        let e = screen_error("BBR-CHUNK 50 nan -nan inf\nERROR: Invalid Boolean\n", 1);
        assert!(e.contains("non-finite values at step 50"), "{e}");
        let e = screen_error("Reading data file ...\n", 137);
        assert!(
            e.contains("no ERROR line") && e.contains("Reading data file"),
            "{e}"
        );
        let e = screen_error(&good.replace("  16 atoms", "  15 atoms"), 0);
        assert!(e.contains("atom count differs: LIGGGHTS read 15"), "{e}");
        let e = screen_error(&good.replace("  60 bonds", "  59 bonds"), 0);
        assert!(e.contains("bond count differs: LIGGGHTS read 59"), "{e}");
        let cut: String = good.lines().take(60).collect::<Vec<_>>().join("\n");
        let e = screen_error(&cut, 0);
        assert!(e.contains("truncated"), "{e}");
        let e = screen_error(&good.replace("BBR-DONE converged", "BBR-DONE max-steps"), 0);
        assert!(
            e.contains("not converged") && e.contains("max_steps"),
            "{e}"
        );
        let e = screen_error(&good.replace("BBR-DONE converged", "BBR-DONE stalled"), 0);
        assert!(
            e.contains("not converged") && e.contains("dmax_m") && e.contains("1.0e-9"),
            "{e}"
        );
        let e = screen_error(&good.replace("BBR-END", ""), 0);
        assert!(e.contains("never reached its end"), "{e}");
    }

    fn fake(name: &str) -> Liggghts {
        Liggghts {
            executable: Some(fixtures().join(name)),
            mpirun: None,
        }
    }

    /// Runs a fake LIGGGHTS; on failure returns the message and removes the kept run directory.
    fn fake_failure(name: &str, opts: &RunOptions) -> String {
        match fake(name).run(&tiny(), opts).unwrap_err() {
            Error::Engine {
                message,
                run_dir: Some(dir),
                ..
            } => {
                for f in [DECK_FILE, DATA_FILE, GROUPS_FILE, SCREEN_FILE] {
                    assert!(dir.join(f).is_file(), "{f} kept in {}", dir.display());
                }
                std::fs::remove_dir_all(&dir).unwrap();
                message
            }
            other => panic!("expected an engine error with its run directory, got {other}"),
        }
    }

    #[test]
    fn missing_liggghts_says_how_to_install_it() {
        let e = fake("no-such-liggghts").run(&tiny(), &RunOptions::default());
        let msg = e.unwrap_err().to_string();
        assert!(msg.contains("apt-get install liggghts"), "{msg}");
        assert!(msg.contains(EXECUTABLE_ENV), "{msg}");
        let mpi = Liggghts {
            executable: Some(fixtures().join("fake_liggghts_ok.sh")),
            mpirun: Some(fixtures().join("no-such-mpirun")),
        };
        let msg = mpi
            .run(
                &tiny(),
                &RunOptions {
                    mpi_ranks: 2,
                    ..Default::default()
                },
            )
            .unwrap_err()
            .to_string();
        assert!(msg.contains("apt-get install openmpi-bin"), "{msg}");
    }

    #[test]
    fn failing_runs_keep_their_directory_and_say_why() {
        let o = RunOptions::default();
        let e = fake_failure("fake_liggghts_error.sh", &o);
        assert!(
            e.contains("\"ERROR: Unknown command: bogus_command 1 2"),
            "{e}"
        );
        let e = fake_failure("fake_liggghts_bond_missing.sh", &o);
        assert!(e.contains("Bond atoms 122 134 missing"), "{e}");
        let e = fake_failure("fake_liggghts_crash.sh", &o);
        assert!(e.contains("no ERROR line"), "{e}");
        let e = fake_failure("fake_liggghts_truncated.sh", &o);
        assert!(e.contains("truncated"), "{e}");
        let start = Instant::now();
        let e = fake_failure(
            "fake_liggghts_hang.sh",
            &RunOptions {
                time_limit_s: 0.5,
                ..Default::default()
            },
        );
        assert!(
            e.contains("time limit of 0.5 s") && e.contains("step 100"),
            "{e}"
        );
        assert!(start.elapsed() < Duration::from_secs(10));
    }

    #[test]
    fn a_run_reads_back_and_cleans_up_unless_kept() {
        let m = tiny();
        let engine = fake("fake_liggghts_ok.sh");
        let r = engine.run(&m, &RunOptions::default()).unwrap();
        assert_eq!(r.engine, "liggghts");
        assert_eq!(r.kinematics, Kinematics::GeometricallyExact);
        assert!(r.convergence.converged);
        assert_eq!(r.convergence.steps, Some(480));
        assert!(r.convergence.residual.unwrap() < 1e-8);
        assert!(!r.info.contains_key("run_dir"));
        assert!(r.info["ns_per_bond_step"].as_f64().unwrap() > 0.0);
        let kept = engine
            .run(
                &m,
                &RunOptions {
                    keep: true,
                    ..Default::default()
                },
            )
            .unwrap();
        let dir = PathBuf::from(kept.info["run_dir"].as_str().unwrap());
        assert!(dir.join(DECK_FILE).is_file() && dir.join(POSITIONS_FILE).is_file());
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(kept.displacement_m, r.displacement_m);
    }
}
