//! Reading what the driver wrote (status.json, displacements.csv) in bbr-dem's conventions, and
//! its progress lines.

use super::*;

/// How the driver's relaxation ended (status.json's `outcome`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Converged,
    /// max_steps reached.
    NotConverged,
    NonFinite,
    /// A ball moved near half the Verlet distance, where ESyS's rebuild would drop the wall
    /// bonds.
    VerletExceeded,
}

/// status.json, written last by the driver.
#[derive(Debug, Clone, Deserialize, Serialize)]
pub struct Status {
    pub format: u32,
    pub outcome: Outcome,
    pub converged: bool,
    pub steps: u64,
    /// Distance to rest: the relative change of the displacements over the last interval, over
    /// the share of the error the first mode's decay removes in it.
    pub residual: Option<f64>,
    /// |m a + c m v| (moments over R) / |load|: ESyS's accelerations stall near 1e-4 (measured),
    /// so this is reported, not the stop.
    #[serde(default)]
    pub force_residual: Option<f64>,
    pub particles: usize,
    pub bonds: usize,
    pub workers: usize,
    pub dt_s: f64,
    #[serde(default)]
    pub esys_version: String,
    /// Force ESyS reports on the load wall (N), the load's own check.
    pub load_wall_force_n: [f64; 3],
    /// (step, midspan deflection in m); None where it was not finite. The driver writes ESyS's
    /// own, the soft supports' settlement included; [`read_output`] removes that settlement
    /// from it with `support_history`, as from the final displacements, so that the history is
    /// the answer's own measure at every step.
    pub history: Vec<(u64, Option<f64>)>,
    /// (step, mean u_z of the left support row, of the right one) in m, at the steps of
    /// `history` (rows of [`support_rows`]).
    #[serde(default)]
    pub support_history: Vec<(u64, Option<f64>, Option<f64>)>,
    /// For a warm start: the unbalanced force of the first step from rest at the start, on the
    /// free components (the velocities it left, m v (1 + c dt) / dt), over |load|.
    #[serde(default)]
    pub start_residual: Option<f64>,
    pub setup_time_s: f64,
    pub relax_time_s: f64,
    pub wall_time_s: f64,
    /// With a kinetic start: the step at which every ball was stopped and the damping turned on.
    #[serde(default)]
    pub kinetic_reset_step: Option<u64>,
    /// Set with outcome verlet-exceeded (m).
    #[serde(default)]
    pub largest_displacement_m: Option<f64>,
}

/// What a finished run directory holds, in bbr-dem's conventions.
#[derive(Debug, Clone)]
pub struct Output {
    pub status: Status,
    /// As ESyS left them: the soft supports' settlement included.
    pub displacement_m: Vec<[f64; 3]>,
    pub rotation_rad: Vec<[f64; 3]>,
    /// |force on the load wall| / load - 1.
    pub load_error: f64,
}

/// Largest relative error of the load the load wall may carry (it is u / distance).
pub const LOAD_TOLERANCE: f64 = 1e-8;

/// Reads a finished run directory, refusing missing or truncated files, a wrong count, any
/// non-finite value and a load the wall did not carry, each with its own message.
pub fn read_output(model: &Model, dir: &Path) -> Result<Output> {
    let path = dir.join("status.json");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        engine_error(
            format!(
                "missing output: the driver wrote no {} ({e}); see stdout.log and stderr.log",
                path.display()
            ),
            None,
        )
    })?;
    let status: Status = serde_json::from_str(&text).map_err(|e| {
        engine_error(
            format!("truncated or malformed output: {}: {e}", path.display()),
            None,
        )
    })?;
    let (n, m) = (model.particles.len(), model.bonds.len());
    if status.particles != n || status.bonds != m {
        return Err(engine_error(
            format!(
                "status.json is for {} particles and {} bonds, the model has {n} and {m}",
                status.particles, status.bonds
            ),
            None,
        ));
    }
    if status.outcome == Outcome::VerletExceeded {
        return Err(engine_error(
            format!(
                "a ball moved {} m by step {}, near half of ESyS's Verlet distance \
                 ({:e} of the beam's extent, src/engine/esys/export.rs), where ESyS rebuilds its \
                 neighbour table and drops the wall bonds that carry the supports and the load: \
                 this scene moves too far for the ESyS engine",
                status
                    .largest_displacement_m
                    .map_or("?".to_string(), |u| format!("{u:e}")),
                status.steps,
                super::export::VERLET_EXTENT_FRACTION
            ),
            None,
        ));
    }
    let finite_history = status
        .history
        .iter()
        .all(|(_, d)| d.is_some_and(f64::is_finite));
    if status.outcome == Outcome::NotConverged && status.residual.is_none() && finite_history {
        // The driver writes no distance to rest until one window of its history exists.
        return Err(engine_error(
            format!(
                "the run stopped after {} steps, before its distance to rest could be measured                  (that needs one window of five e-folding times of the first mode's decay,                  bbr_esys_driver.py): raise --set max_steps",
                status.steps
            ),
            None,
        ));
    }
    if status.outcome == Outcome::NonFinite || !status.residual.is_some_and(f64::is_finite) {
        return Err(engine_error(
            format!(
                "non-finite values: the run diverged by step {} (time step {:e} s); lower \
                 --set dt_safety",
                status.steps, status.dt_s
            ),
            None,
        ));
    }
    let load: f64 = model.loads.iter().map(|(_, f)| -f[2]).sum::<f64>().abs();
    let load_error = status.load_wall_force_n[2].abs() / load - 1.0;
    if load_error.is_nan() || load_error.abs() > LOAD_TOLERANCE {
        return Err(engine_error(
            format!(
                "the load wall carried {:?} N, the model's load is {load:e} N (relative error \
                 {load_error:e}, allowed {LOAD_TOLERANCE:e})",
                status.load_wall_force_n
            ),
            None,
        ));
    }
    let rows = numbers(&dir.join("displacements.csv"), 7, n)?;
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
        if r[1..].iter().any(|x| !x.is_finite()) {
            return Err(engine_error(
                format!(
                    "non-finite values: displacement or rotation of {}",
                    model.describe_particle(k)
                ),
                None,
            ));
        }
        displacement_m.push([r[1], r[2], r[3]]);
        rotation_rad.push([r[4], r[5], r[6]]);
    }
    let mut status = status;
    if let Some(h) = settled_history(model, &status) {
        status.history = h;
    }
    Ok(Output {
        status,
        displacement_m,
        rotation_rad,
        load_error,
    })
}

/// The driver's deflection history with the soft supports' settlement at each step removed, as
/// [`remove_support_motion`] removes it from the final displacements: the midspan deflection
/// the measure reads off the settled displacements, d + mean over the deflection balls of the
/// rigid motion's u_z. None when the driver wrote no settlement for some step of the history
/// (an older driver): the history is then left as ESyS measured it.
pub fn settled_history(model: &Model, status: &Status) -> Option<Vec<(u64, Option<f64>)>> {
    let rows = support_rows(model);
    let ids = &model.groups.deflection;
    status
        .history
        .iter()
        .map(|&(step, d)| {
            let &(_, left, right) = status.support_history.iter().find(|h| h.0 == step)?;
            let settled = match (d, left, right) {
                (Some(d), Some(sl), Some(sr)) => match rows.rigid(model, sl, sr) {
                    Some(rigid) if !ids.is_empty() => {
                        let shift = ids
                            .iter()
                            .map(|&p| rigid.uz(model.particles[p].position_m[0]))
                            .sum::<f64>()
                            / ids.len() as f64;
                        Some(d + shift)
                    }
                    _ => Some(d),
                },
                _ => None,
            };
            Some((step, settled))
        })
        .collect()
}

/// The numbers of a CSV file with a header line: exactly `rows` rows of `columns` fields.
fn numbers(path: &Path, columns: usize, rows: usize) -> Result<Vec<Vec<f64>>> {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let bad =
        |msg: String| engine_error(format!("truncated or malformed output: {name} {msg}"), None);
    let text = std::fs::read_to_string(path)
        .map_err(|e| engine_error(format!("missing output: {} ({e})", path.display()), None))?;
    let mut out = Vec::with_capacity(rows);
    for (k, line) in text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .enumerate()
    {
        let row: Vec<f64> = line
            .split(',')
            .map(|f| f.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| {
                bad(format!(
                    "row {}: \"{line}\" is not {columns} numbers",
                    k + 1
                ))
            })?;
        if row.len() != columns {
            return Err(bad(format!(
                "row {} has {} fields, expected {columns}",
                k + 1,
                row.len()
            )));
        }
        out.push(row);
    }
    if out.len() != rows {
        return Err(engine_error(
            format!(
                "truncated output: {name} has {} rows, expected {rows}",
                out.len()
            ),
            None,
        ));
    }
    Ok(out)
}

/// The two rows of support balls whose mean settlement is the soft supports' rigid motion:
/// the supports at the first and at the last x column of the lattice.
#[derive(Debug, Clone, PartialEq)]
pub struct SupportRows {
    pub left: Vec<usize>,
    pub right: Vec<usize>,
}

/// The rigid motion of two settlements: a translation in z and a rotation about y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidMotion {
    /// The left row's settlement (m) and mean position (m).
    pub left_m: f64,
    pub x_left_m: f64,
    pub z_left_m: f64,
    /// Rotation about y (rad).
    pub phi_rad: f64,
}

impl RigidMotion {
    /// u_z of the motion at x (m).
    pub fn uz(&self, x: f64) -> f64 {
        self.left_m - self.phi_rad * (x - self.x_left_m)
    }
    /// u_x of the motion at z (m).
    pub fn ux(&self, z: f64) -> f64 {
        self.phi_rad * (z - self.z_left_m)
    }
}

/// The model's support rows.
pub fn support_rows(model: &Model) -> SupportRows {
    let nx = model.lattice.nx;
    let side = |ix: usize| -> Vec<usize> {
        model
            .groups
            .supports
            .iter()
            .copied()
            .filter(|&p| model.particles[p].grid[0] == ix)
            .collect()
    };
    SupportRows {
        left: side(0),
        right: side(nx.saturating_sub(1)),
    }
}

/// The mean of `f` over some balls (0 over none).
fn mean(ids: &[usize], f: impl Fn(usize) -> f64) -> f64 {
    ids.iter().map(|&p| f(p)).sum::<f64>() / ids.len().max(1) as f64
}

impl SupportRows {
    /// The rigid motion that settles the left row by `left_m` and the right one by `right_m`;
    /// None without supports or with the rows not apart in x.
    pub fn rigid(&self, model: &Model, left_m: f64, right_m: f64) -> Option<RigidMotion> {
        let pos = |a: usize| move |p: usize| model.particles[p].position_m[a];
        let (xl, zl) = (mean(&self.left, pos(0)), mean(&self.left, pos(2)));
        let xr = mean(&self.right, pos(0));
        if model.groups.supports.is_empty() || xr <= xl {
            return None;
        }
        // Rigid motion u = t + phi e_y x (p - p_left): uz = sl - phi (x - xl), ux = phi (z - zl).
        Some(RigidMotion {
            left_m,
            x_left_m: xl,
            z_left_m: zl,
            phi_rad: -(right_m - left_m) / (xr - xl),
        })
    }
}

/// Removes the rigid motion of the soft supports: the mean settlement of the left and right
/// support rows as a translation in z and a rotation about y (what rigid supports would not
/// have let happen). Returns the (left, right) settlements (m, downward negative).
pub fn remove_support_motion(
    model: &Model,
    disp: &mut [[f64; 3]],
    rot: Option<&mut [[f64; 3]]>,
) -> (f64, f64) {
    let rows = support_rows(model);
    let sl = mean(&rows.left, |p| disp[p][2]);
    let sr = mean(&rows.right, |p| disp[p][2]);
    let Some(rigid) = rows.rigid(model, sl, sr) else {
        return (0.0, 0.0);
    };
    for (p, u) in disp.iter_mut().enumerate() {
        let [x, _, z] = model.particles[p].position_m;
        u[2] -= rigid.uz(x);
        u[0] -= rigid.ux(z);
    }
    if let Some(rot) = rot {
        for r in rot.iter_mut() {
            r[1] -= rigid.phi_rad;
        }
    }
    (sl, sr)
}

/// One progress line of the driver: `bbr-esys progress step=.. residual=.. deflection_m=..`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub step: u64,
    pub residual: f64,
    pub deflection_m: f64,
}

/// Parses a progress line; None for any other line.
pub fn parse_progress(line: &str) -> Option<Progress> {
    let rest = line.strip_prefix("bbr-esys progress ")?;
    let field = |key: &str| {
        rest.split_whitespace()
            .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
    };
    Some(Progress {
        step: field("step")?.parse().ok()?,
        residual: field("residual")?.parse().ok()?,
        deflection_m: field("deflection_m")?.parse().ok()?,
    })
}
