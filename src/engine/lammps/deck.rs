//! The units LAMMPS runs in and its deck, filled in from `lammps_inputs/bbr_static.in.template`.

use super::*;

/// The stiffest bond's stiffness in the deck's units: high enough that the minimizer's absolute
/// energy threshold (1e-8 in LAMMPS's line search) is far below the energy changes of a line
/// search on this beam. Measured: in these units damped dynamics and CG agree with an
/// independent solve to ~1e-9 (docs/ENGINES.md).
pub const SCALED_STIFFNESS: f64 = 1e8;

/// The deck's units for `model`: length the power of two nearest the lattice spacing d, force
/// the power of two nearest k_max d / [`SCALED_STIFFNESS`] (so P / (k d) is kept), mass the
/// power of two nearest the first ball's mass. Error when the model has no usable scale.
pub fn units_of(model: &Model) -> Result<Units> {
    let d = model.lattice.spacing_m;
    let k_max = model
        .bonds
        .iter()
        .map(|b| b.stiffness.kn_n_per_m)
        .fold(0.0, f64::max);
    let mass = model.particles.first().map(|p| p.mass_kg).unwrap_or(0.0);
    for (what, v) in [
        ("lattice spacing (m)", d),
        ("largest bond stiffness (N/m)", k_max),
        ("ball mass (kg)", mass),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::Other(format!(
                "LAMMPS: the model's {what} is {v}; the deck's units need it finite and > 0"
            )));
        }
    }
    Ok(Units {
        length_m: Units::power_of_two_near(d),
        force_n: Units::power_of_two_near(k_max * d / SCALED_STIFFNESS),
        mass_kg: Units::power_of_two_near(mass),
    })
}

/// The deck: the template with every `{{key}}` filled in, the plan's SI values converted to
/// `types.units`.
pub fn deck(model: &Model, plan: &Plan, types: &Types) -> Result<String> {
    let u = types.units;
    let time = u.time_s();
    let max_r0 = model
        .bonds
        .iter()
        .map(|b| b.rest_length_m)
        .fold(0.0, f64::max);
    let d = model.lattice.spacing_m;
    let s = &plan.settings;
    let (method_setup, advance) = match s.method {
        Method::Relax => {
            let reference = types.atom_kinds.first().map(|k| k.mass_kg).unwrap_or(1.0);
            // Mass-proportional damping: every atom type gets gamma scaled by its mass.
            let scale: String = types
                .atom_kinds
                .iter()
                .enumerate()
                .filter(|(_, k)| k.mass_kg != reference)
                .map(|(t, k)| format!(" scale {} {}", t + 1, num(k.mass_kg / reference)))
                .collect();
            let gamma = plan.gamma_kg_per_s.unwrap_or(0.0) * time / u.mass_kg;
            let dt = plan.dt_s.unwrap_or(0.0) / time;
            (
                format!(
                    "fix             bbr_integrate all nve\n\
                     fix             bbr_damping all viscous {}{scale}\n\
                     timestep        {}",
                    num(gamma),
                    num(dt)
                ),
                format!("run             {} pre no post no", plan.chunk),
            )
        }
        Method::Minimize => (
            // LAMMPS defines thermo_pe itself; the loads' energy enters it by fix_modify.
            format!(
                "neigh_modify    delay 0 every 1 check yes\n\
                 min_style       cg\n\
                 min_modify      line quadratic dmax {}",
                num(plan.dmax_m.unwrap_or(1e-6) / u.length_m)
            ),
            format!(
                "minimize        0.0 0.0 {} {}",
                plan.chunk,
                plan.chunk.saturating_mul(10)
            ),
        ),
    };
    let watch = crate::model::loadcase::Watch::of(model);
    let values: Vec<(&str, String)> = vec![
        ("method", s.method.name().to_string()),
        ("deck_file", DECK_FILE.into()),
        ("data_file", DATA_FILE.into()),
        ("groups_file", GROUPS_FILE.into()),
        ("positions_file", POSITIONS_FILE.into()),
        ("bonds_file", BONDS_FILE.into()),
        ("length_unit_m", num(u.length_m)),
        ("force_unit_n", num(u.force_n)),
        ("mass_unit_kg", num(u.mass_kg)),
        ("chunk", plan.chunk.to_string()),
        ("tolerance", num(s.tolerance)),
        ("residual_tolerance", num(s.residual_tolerance)),
        ("max_steps", s.max_steps.to_string()),
        // Beyond the longest bond with room for its stretch: LAMMPS warns below 1.5 r0 + skin.
        ("ghost_cutoff", num(2.0 * max_r0.max(d) / u.length_m)),
        // The skin LIGGGHTS's deck uses, on which the plan bounds the line-search step.
        ("skin", num(0.1 * d / u.length_m)),
        ("load_norm", num(plan.load_norm_n / u.force_n)),
        (
            "start_deflection",
            num(plan.start_deflection_m / u.length_m),
        ),
        // The watched displacement (`model::loadcase::Watch`): component and sign.
        ("watch_axis", (watch.axis + 1).to_string()),
        (
            "watch_sign",
            if watch.sign < 0.0 { "-" } else { "" }.to_string(),
        ),
        ("method_setup", method_setup),
        ("advance", advance),
    ];
    lammps_family::fill_template(TEMPLATE, "lammps_inputs/bbr_static.in.template", &values)
}
