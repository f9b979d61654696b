//! Writing the run directory the driver reads: settings.json, balls.csv, bonds.csv, loads.csv and
//! the driver.

use super::*;

/// What the driver reads from settings.json.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DriverSettings {
    pub format: u32,
    pub model: String,
    pub particles: usize,
    pub bonds: usize,
    pub dt_s: f64,
    /// "local" or "kinetic".
    pub scheme: String,
    pub mass_scaling: bool,
    pub damping: f64,
    pub tolerance: f64,
    pub max_steps: u64,
    pub check_interval: u64,
    /// Balls whose mean downward displacement is the midspan deflection (history only).
    pub deflection_ids: Vec<usize>,
    /// The load's smooth ramp (s): t/T - sin(2 pi t/T)/(2 pi) of it at time t < T; 0 applies it
    /// at once.
    #[serde(default)]
    pub ramp_s: f64,
}

/// Writes the run directory: settings.json, balls.csv, bonds.csv, loads.csv and the driver.
/// Numbers are written in Rust's shortest round-trip form, so python reads the same doubles.
/// The balls carry `step`'s masses and inertias (physical or scaled), settings.json its step.
pub fn export(
    model: &Model,
    settings: &Settings,
    step: &Step,
    ramp_s: f64,
    dir: &Path,
) -> Result<()> {
    // A named run directory may hold the output of an earlier run: never read that back.
    external::clear_outputs(dir, OUTPUT_FILES)?;
    let central = model.bond_model == BondModel::Central;
    let driver = DriverSettings {
        format: 1,
        model: model.bond_model.name().into(),
        particles: model.particles.len(),
        bonds: model.bonds.len(),
        dt_s: step.dt_s,
        scheme: settings.scheme.name().into(),
        mass_scaling: settings.mass_scaling,
        damping: settings.damping,
        tolerance: settings.tolerance,
        max_steps: settings.max_steps,
        check_interval: settings.check_interval,
        deflection_ids: model.groups.deflection.clone(),
        ramp_s,
    };
    let json = serde_json::to_string_pretty(&driver).map_err(|e| Error::Other(e.to_string()))?;
    write_file(&dir.join("settings.json"), json.as_bytes())?;

    let mut s = String::from("id,x_m,y_m,z_m,radius_m,mass_kg,inertia_kg_m2,blocked\n");
    for (id, p) in model.particles.iter().enumerate() {
        let [x, y, z] = p.position_m;
        s += &format!(
            "{id},{x:?},{y:?},{z:?},{:?},{:?},{:?},{}\n",
            p.radius_m,
            step.mass_kg[id],
            step.inertia_kg_m2[id],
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
    write_driver(dir, DRIVER_FILE, DRIVER_SOURCE)
}

pub(super) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}
