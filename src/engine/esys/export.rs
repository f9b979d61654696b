//! Writing the run directory the driver reads: settings.json, balls.csv, bonds.csv, groups.csv
//! and the driver itself.

use super::*;

/// One wall of settings.json: a plane whose bonded springs hold (or pull) the tagged balls
/// along its normal.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Wall {
    pub name: String,
    pub point_m: [f64; 3],
    pub normal: [f64; 3],
    pub stiffness_n_per_m: f64,
    pub tag: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct LoadWall {
    /// Downward positive (N).
    pub total_force_n: f64,
    pub ids: Vec<usize>,
    pub wall_distance_m: f64,
}

/// ESyS rebuilds its neighbour table when a ball has moved half the Verlet distance, and the
/// rebuild drops the bonded wall interactions (measured: on the R = 1 mm paper row the load
/// wall's force fell to 0 once the midspan deflection passed 0.2 mm, half of a 0.4 mm Verlet
/// distance). Bonds between balls survive it, walls do not; so the Verlet distance is this
/// share of the beam's largest extent, far above any small-strain displacement, and the driver
/// stops the run, named, before a ball reaches half of it.
pub const VERLET_EXTENT_FRACTION: f64 = 0.05;

/// What the driver reads from settings.json.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DriverSettings {
    pub format: u32,
    pub model: String,
    pub particles: usize,
    pub bonds: usize,
    pub workers: usize,
    pub dt_s: f64,
    pub viscosity_per_s: f64,
    pub decay_rate_per_s: f64,
    /// Run undamped to the first peak of the kinetic energy, read every `kinetic_interval`
    /// steps, stop every ball there and turn the damping on (the driver's `kinetic_phase`); it
    /// gives up the search after `kinetic_max_steps`.
    #[serde(default)]
    pub kinetic_start: bool,
    #[serde(default)]
    pub kinetic_interval: u64,
    #[serde(default)]
    pub kinetic_max_steps: u64,
    pub tolerance: f64,
    pub max_steps: u64,
    pub check_interval: u64,
    pub grid_spacing_m: f64,
    pub verlet_distance_m: f64,
    pub domain_min_m: [f64; 3],
    pub domain_max_m: [f64; 3],
    pub walls: Vec<Wall>,
    pub load: LoadWall,
    pub deflection_ids: Vec<usize>,
    /// The support rows whose mean u_z the driver records at every check (`support_history`),
    /// so that its history is settled as the final answer is (output.rs).
    #[serde(default)]
    pub support_left_ids: Vec<usize>,
    #[serde(default)]
    pub support_right_ids: Vec<usize>,
    /// The balls start at start.csv's displacements (a warm start; the central lattice only):
    /// bonds and walls are made on the undeformed geometry, the balls moved after one step there.
    #[serde(default)]
    pub warm_start: bool,
    /// The mass balls.csv gives each ball (kg), [`Plan::ball_mass_kg`]; empty: the physical one.
    #[serde(skip)]
    pub ball_mass_kg: Vec<f64>,
}

/// The driver's settings for `model` as `carry` maps it.
pub fn driver_settings(
    model: &Model,
    carry: &Carry,
    settings: &Settings,
    plan: &Plan,
    workers: usize,
) -> DriverSettings {
    let r_max = model
        .particles
        .iter()
        .map(|p| p.radius_m)
        .fold(0.0, f64::max);
    let l_max = model
        .bonds
        .iter()
        .map(|b| b.rest_length_m)
        .fold(0.0, f64::max);
    let reach = (2.0 * r_max).max(l_max);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &model.particles {
        for a in 0..3 {
            lo[a] = lo[a].min(p.position_m[a] - 10.0 * reach);
            hi[a] = hi[a].max(p.position_m[a] + 10.0 * reach);
        }
    }
    let extent = (0..3)
        .map(|a| hi[a] - lo[a] - 20.0 * reach)
        .fold(0.0, f64::max);
    let verlet = (0.2 * reach).max(VERLET_EXTENT_FRACTION * extent);
    let mut walls = Vec::new();
    let axes = [
        (TAG_X, "pin_x", 0),
        (TAG_Y, "pin_y", 1),
        (TAG_Z, "support_z", 2),
    ];
    for (tag, name, axis) in axes {
        let members: Vec<usize> = (0..carry.tags.len())
            .filter(|&p| carry.tags[p] & tag != 0)
            .collect();
        if !members.is_empty() {
            let mut normal = [0.0; 3];
            normal[axis] = 1.0;
            walls.push(Wall {
                name: name.into(),
                point_m: centroid(model, &members),
                normal,
                stiffness_n_per_m: plan.wall_stiffness_n_per_m,
                tag,
            });
        }
    }
    let n_load = carry.load_ids.len() as f64;
    walls.push(Wall {
        name: "load".into(),
        point_m: centroid(model, &carry.load_ids),
        normal: [0.0, 0.0, 1.0],
        // Pulled `distance` away, each spring pulls its ball with the load per ball.
        stiffness_n_per_m: carry.load_per_ball_n.abs() / settings.load_wall_distance_m,
        tag: TAG_LOAD,
    });
    DriverSettings {
        format: 1,
        model: model.bond_model.name().into(),
        particles: model.particles.len(),
        bonds: model.bonds.len(),
        workers,
        dt_s: plan.dt_s,
        viscosity_per_s: plan.viscosity_per_s,
        decay_rate_per_s: plan.decay_rate_per_s,
        kinetic_start: settings.kinetic_start,
        kinetic_interval: settings.kinetic_interval,
        kinetic_max_steps: 4 * plan.quarter_period_steps,
        tolerance: settings.tolerance,
        max_steps: plan.max_steps,
        check_interval: settings.check_interval,
        grid_spacing_m: 2.3 * reach + verlet,
        verlet_distance_m: verlet,
        domain_min_m: lo,
        domain_max_m: hi,
        walls,
        load: LoadWall {
            total_force_n: carry.load_per_ball_n * n_load,
            ids: carry.load_ids.clone(),
            wall_distance_m: settings.load_wall_distance_m,
        },
        deflection_ids: model.groups.deflection.clone(),
        support_left_ids: support_rows(model).left,
        support_right_ids: support_rows(model).right,
        warm_start: false,
        ball_mass_kg: plan.ball_mass_kg.clone(),
    }
}

/// Writes the run directory. Numbers are written in Rust's shortest round-trip form, so python
/// reads the same doubles.
pub fn export(model: &Model, carry: &Carry, driver: &DriverSettings, dir: &Path) -> Result<()> {
    export_from(model, carry, driver, None, dir)
}

/// The warm start's displacements, beside balls.csv.
pub const START_FILE: &str = "start.csv";

/// [`export`], with start.csv (`id,ux_m,uy_m,uz_m`, one row per ball) when the run starts at
/// the displacements `start` (m); settings.json then says `warm_start`.
pub fn export_from(
    model: &Model,
    carry: &Carry,
    driver: &DriverSettings,
    start: Option<&[[f64; 3]]>,
    dir: &Path,
) -> Result<()> {
    external::clear_outputs(dir, OUTPUT_FILES)?;
    let driver = &DriverSettings {
        warm_start: start.is_some(),
        // From a warm start the balls begin near their equilibrium: no first mode to catch.
        kinetic_start: driver.kinetic_start && start.is_none(),
        ..driver.clone()
    };
    if let Some(u) = start {
        let mut s = String::from("id,ux_m,uy_m,uz_m\n");
        for (id, x) in u.iter().enumerate() {
            s += &format!("{id},{:?},{:?},{:?}\n", x[0], x[1], x[2]);
        }
        write_file(&dir.join(START_FILE), s.as_bytes())?;
    }
    let json = serde_json::to_string_pretty(driver).map_err(|e| Error::Other(e.to_string()))?;
    write_file(&dir.join("settings.json"), json.as_bytes())?;
    let mut s = String::from("id,x_m,y_m,z_m,radius_m,mass_kg,tag\n");
    for (id, p) in model.particles.iter().enumerate() {
        let [x, y, z] = p.position_m;
        s += &format!(
            "{id},{x:?},{y:?},{z:?},{:?},{:?},{}\n",
            p.radius_m,
            driver.ball_mass_kg.get(id).copied().unwrap_or(p.mass_kg),
            carry.tags[id]
        );
    }
    write_file(&dir.join("balls.csv"), s.as_bytes())?;
    let mut s = String::from("bond,i,j,group\n");
    for (k, (b, g)) in model.bonds.iter().zip(&carry.bond_group).enumerate() {
        s += &format!("{k},{},{},{g}\n", b.i, b.j);
    }
    write_file(&dir.join("bonds.csv"), s.as_bytes())?;
    let mut s = String::from("group,normal_k,shear_k,torsion_k,bending_k\n");
    for (k, g) in carry.groups.iter().enumerate() {
        s += &format!(
            "{k},{:?},{:?},{:?},{:?}\n",
            g.normal_k, g.shear_k, g.torsion_k, g.bending_k
        );
    }
    write_file(&dir.join("groups.csv"), s.as_bytes())?;
    write_file(&dir.join(DRIVER_FILE), DRIVER_SOURCE.as_bytes())
}

/// Mean position of some balls: a point of the plane of the wall that holds them.
fn centroid(model: &Model, ids: &[usize]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for &p in ids {
        for a in 0..3 {
            c[a] += model.particles[p].position_m[a] / ids.len() as f64;
        }
    }
    c
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}
