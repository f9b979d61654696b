//! The deck filled in from the template (the data and groups files are the LAMMPS family's).

use super::*;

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
    let watch = crate::model::loadcase::Watch::of(model);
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
        ("start_deflection_m", num(plan.start_deflection_m)),
        // The watched displacement (`model::loadcase::Watch`): component and sign.
        ("watch_axis", (watch.axis + 1).to_string()),
        (
            "watch_sign",
            if watch.sign < 0.0 { "-" } else { "" }.to_string(),
        ),
        ("method_setup", method_setup),
        ("advance", advance),
    ];
    external::lammps_family::fill_template(
        TEMPLATE,
        "liggghts_inputs/bbr_static.in.template",
        &values,
    )
}
