//! Reading what the driver wrote (status.json, displacements.csv, bond_forces.csv) in bbr-dem's
//! conventions, and its progress lines.

use super::*;

/// How the driver's relaxation ended (status.json's `outcome`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Converged,
    /// max_steps reached.
    NotConverged,
    /// The residual at its round-off floor (no new best over the last quarter of the run).
    Stalled,
    NonFinite,
    /// YADE held another number of interactions than the model has bonds.
    InteractionCount,
}

impl Outcome {
    /// The stop of a run that has an answer; None for the outcomes that are errors.
    pub fn stop(self) -> Option<Stop> {
        match self {
            Outcome::Converged => Some(Stop::Converged),
            Outcome::NotConverged => Some(Stop::MaxSteps),
            Outcome::Stalled => Some(Stop::Stalled),
            Outcome::NonFinite | Outcome::InteractionCount => None,
        }
    }
}

/// status.json, written last by the driver.
#[derive(Debug, Clone, Deserialize, Serialize)]
pub struct Status {
    pub format: u32,
    pub outcome: Outcome,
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
    /// Restarts of kinetic damping (velocities zeroed at a kinetic-energy peak); 0 under local
    /// damping, absent when the run ended before relaxing.
    #[serde(default)]
    pub kinetic_restarts: Option<u64>,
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
    if status.outcome == Outcome::NonFinite {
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
pub(super) fn read_rows(path: &Path, columns: usize, expected: usize) -> Result<Vec<Vec<f64>>> {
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
