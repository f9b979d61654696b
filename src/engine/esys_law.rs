//! The exact static answer of ESyS-Particle's rotational bond as an engine
//! (`solver::newton::esys_law`, equilibrated by `solver::newton::incremental`'s path solver):
//! the reference `--engine esys` is held to.

use super::{Capabilities, Engine, RunOptions};
use crate::error::Result;
use crate::model::{BondModel, Model};
use crate::result::{Kinematics, ParallelLaw, RunResult};
use crate::solver::newton::esys_law::EsysRotational;
use crate::solver::newton::incremental::{self, Settings};

/// The engine name.
pub const NAME: &str = "native-esys-law";

/// The static solve of ESyS's law.
pub struct EsysLaw;

/// Its registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: NAME,
    make: || Box::new(EsysLaw),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::ParallelBond, BondModel::Central],
    reduces_itself: true,
    runs_failure_scenes: false,
    uses_mpi: false,
    external: false,
    static_solve: true,
    parallel_law: Some(ParallelLaw::EsysRotational),
    warm_start: false,
    warm_start_rotations: false,
};

/// `--set` keys native-esys-law reads.
pub const SETTINGS: &[&str] = &["increments", "tolerance", "max_iterations"];

impl EsysLaw {
    /// The solver settings from `--set`, each checked against its range. The law has no state:
    /// one pass of `increments` load increments is the exact answer.
    pub fn settings(opts: &RunOptions) -> Result<Settings> {
        let s = &opts.settings;
        s.check_keys(NAME, SETTINGS)?;
        let d = Settings::default();
        let increments = s.integer("increments", d.first_increments as u64, 1, 1000)? as usize;
        Ok(Settings {
            first_increments: increments,
            max_increments: d.max_increments.max(8 * increments),
            tolerance: s.real("tolerance", d.tolerance, 1e-15, 1e-6)?,
            max_iterations: s.integer("max_iterations", d.max_iterations as u64, 1, 500)? as usize,
            reduce: !opts.full_model,
            ..d
        })
    }
}

impl Engine for EsysLaw {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn supports(&self, model: &Model) -> std::result::Result<(), String> {
        if model.bond_model == BondModel::Central {
            return Ok(());
        }
        for (k, b) in model.bonds.iter().enumerate() {
            let touch = model.particles[b.i].radius_m + model.particles[b.j].radius_m;
            if (b.rest_length_m - touch).abs() > 1e-12 * touch {
                return Err(format!(
                    "bond {k} is {:e} m long but its balls' radii add up to {touch:e} m: ESyS's \
                     rotational bond rests at R1 + R2, so its balls must touch",
                    b.rest_length_m
                ));
            }
            if b.i > b.j {
                return Err(format!(
                    "bond {k} runs from ball {} to ball {}: ESyS's law measures the shear in \
                     the frame of the bond's lower id, which this solve takes to be its first \
                     ball",
                    b.i, b.j
                ));
            }
        }
        Ok(())
    }
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        incremental::solve_law(model, &EsysLaw::settings(opts)?, NAME, &EsysRotational)
    }
}
