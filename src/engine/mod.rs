//! Engines: one trait, one registry of what each can do ([`ENGINES`]), one file or folder per
//! engine. Each receives the same Model and returns a RunResult
//! that the shared `measure` code reads.

pub mod esys;
pub mod esys_law;
pub mod external;
pub mod incremental;
pub mod lammps;
pub mod liggghts;
pub mod native;
pub mod newton;
pub mod plane;
pub mod warm;
pub mod work;
pub mod yade;

use crate::error::{Error, Result};
use crate::model::{BondModel, Model};
use crate::result::{Kinematics, ParallelLaw, Reduced, RunResult};
use crate::settings::SettingMap;
use std::path::PathBuf;
pub use warm::WarmStart;

/// Settings common to every engine run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Keep the run directory of an external engine even on success.
    pub keep: bool,
    /// Where to put an external engine's run directory (a temp dir when None).
    pub run_dir: Option<PathBuf>,
    /// Wall-clock limit for one run (s).
    pub time_limit_s: f64,
    /// Show a progress bar on long runs.
    pub progress: bool,
    /// MPI ranks for engines that can use them (capability `uses_mpi`: LIGGGHTS, LAMMPS; ESyS
    /// workers); 1 runs LIGGGHTS and LAMMPS without mpirun.
    pub mpi_ranks: usize,
    /// Solve the full model even where a symmetry-reduced one gives the same answer.
    pub full_model: bool,
    /// Engine-specific settings (`--set key=value`), read and validated by the engine.
    pub settings: SettingMap,
    /// Start at this configuration instead of at rest (capability `warm_start`); None: cold.
    pub warm_start: Option<WarmStart>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            keep: false,
            run_dir: None,
            time_limit_s: 3600.0,
            progress: false,
            mpi_ranks: 1,
            full_model: false,
            settings: SettingMap::default(),
            warm_start: None,
        }
    }
}

impl RunOptions {
    /// How a native solver runs under these options.
    pub fn control(&self) -> crate::solver::Control {
        crate::solver::Control {
            progress: self.progress,
            time_limit_s: self.time_limit_s,
        }
    }
}

pub trait Engine: Sync {
    /// The engine's row of the registry ([`ENGINES`]): its name and what it can do.
    fn capabilities(&self) -> &'static Capabilities;
    fn name(&self) -> &'static str {
        self.capabilities().name
    }
    /// Ok when this engine can run the model; otherwise the reason it cannot.
    fn supports(&self, model: &Model) -> std::result::Result<(), String>;
    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult>;
}

/// What an engine is and can do: one row of the registry. Behaviour is chosen from these,
/// never from an engine's name.
#[derive(Debug, Clone, Copy)]
pub struct Capabilities {
    /// The name `--engine` and the suites accept.
    pub name: &'static str,
    /// Builds the engine (reading its environment overrides).
    pub make: fn() -> Box<dyn Engine>,
    /// What its answer is: small strain (linear in the load) or geometrically exact.
    pub kinematics: Kinematics,
    /// The bond models it can run (its `supports` says why not, per model).
    pub bond_models: &'static [BondModel],
    /// It reduces the model itself (mirrors and the plane problem); the others are given the
    /// plane problem's one row by [`run`].
    pub reduces_itself: bool,
    /// It follows bond strengths and a loading history (failure scenes).
    pub runs_failure_scenes: bool,
    /// It can run under mpirun (`--mpi N`).
    pub uses_mpi: bool,
    /// It runs an outside code (through [`external`]); the native solvers do not.
    pub external: bool,
    /// It solves the static equilibrium directly (a factorization, Newton's method), not by
    /// stepping in time: a native one is the reference of its kinematics ([`static_reference`]).
    pub static_solve: bool,
    /// The parallel-bond law it runs (None where it runs no parallel bond, or in small strain
    /// where the laws agree): at full load its answer is that law's.
    pub parallel_law: Option<ParallelLaw>,
    /// It can start from a given configuration (`RunOptions::warm_start`): its balls placed at
    /// the displacements (and rotations) given, at rest, with the bonds' rest state the
    /// undeformed lattice.
    pub warm_start: bool,
    /// It can also start balls turned (the parallel bond's rotations); without this a warm start
    /// of a model with rotational DOFs is refused.
    pub warm_start_rotations: bool,
}

/// Every engine, in the order `--engine` lists them. Adding an engine is one line here.
pub const ENGINES: &[&Capabilities] = &[
    &native::IMPLICIT,
    &native::EXPLICIT,
    &newton::CAPABILITIES,
    &incremental::CAPABILITIES,
    &esys_law::CAPABILITIES,
    &yade::CAPABILITIES,
    &liggghts::CAPABILITIES,
    &lammps::CAPABILITIES,
    &esys::CAPABILITIES,
];

/// Names accepted by `--engine` (and by the suites), from [`ENGINES`].
pub const ENGINE_NAMES: [&str; ENGINES.len()] = {
    let mut names = [""; ENGINES.len()];
    let mut k = 0;
    while k < ENGINES.len() {
        names[k] = ENGINES[k].name;
        k += 1;
    }
    names
};

/// The registry row of engine `name`.
pub fn capabilities(name: &str) -> Option<&'static Capabilities> {
    ENGINES.iter().copied().find(|c| c.name == name)
}

/// The engine whose answer is the exact small-strain solve: the reference of the linear regime.
pub fn small_strain_reference() -> &'static Capabilities {
    static_reference(Kinematics::Linear).expect("the registry holds a native small-strain solve")
}

/// The native static solve of `kinematics` (the exact answer the time-stepping engines of that
/// kinematics converge to), if the registry has one.
pub fn static_reference(kinematics: Kinematics) -> Option<&'static Capabilities> {
    ENGINES
        .iter()
        .copied()
        .find(|c| c.kinematics == kinematics && c.static_solve && !c.external)
}

pub fn by_name(name: &str) -> Result<Box<dyn Engine>> {
    match capabilities(name) {
        Some(c) => Ok((c.make)()),
        None => Err(Error::input(
            "--engine",
            "engine",
            format!(
                "unknown engine \"{name}\" (accepted: {})",
                ENGINE_NAMES.join(", ")
            ),
        )),
    }
}

/// Runs an engine after checking that it supports the model. Unless `opts.full_model`, a plane
/// problem is run as its one row (exact; see [`plane`]) and the answer spread over the beam.
pub fn run(engine: &dyn Engine, model: &Model, opts: &RunOptions) -> Result<RunResult> {
    let caps = engine.capabilities();
    if model.is_failure_scene() && !caps.runs_failure_scenes {
        let able: Vec<&str> = ENGINES
            .iter()
            .filter(|c| c.runs_failure_scenes)
            .map(|c| c.name)
            .collect();
        return Err(Error::Engine {
            engine: engine.name().into(),
            message: format!(
                "cannot run this scene: it has bond strengths or a loading history, which \
                 only {}'s failure path follows (run it with `bbr-dem fail`)",
                able.join(", ")
            ),
            run_dir: None,
        });
    }
    if opts.mpi_ranks > 1 && !caps.uses_mpi {
        let able: Vec<&str> = ENGINES
            .iter()
            .filter(|c| c.uses_mpi)
            .map(|c| c.name)
            .collect();
        return Err(Error::input(
            "--mpi",
            "mpi",
            format!(
                "{} does not run under MPI (accepted for it: 1; engines that do: {})",
                engine.name(),
                able.join(", ")
            ),
        ));
    }
    engine.supports(model).map_err(|why| Error::Engine {
        engine: engine.name().into(),
        message: format!("cannot run this scene: {why}"),
        run_dir: None,
    })?;
    let checked;
    let opts = match &opts.warm_start {
        Some(w) => {
            refuse_warm_start(caps, model)?;
            checked = RunOptions {
                warm_start: Some(w.checked_for(model, caps.name)?),
                ..opts.clone()
            };
            &checked
        }
        None => opts,
    };
    if opts.full_model || caps.reduces_itself {
        return engine.run(model, opts);
    }
    match plane::RowModel::of(model) {
        Ok(row) => {
            let row_opts = RunOptions {
                warm_start: opts.warm_start.as_ref().map(|w| row.warm_start(w)),
                ..opts.clone()
            };
            let result = engine.run(&row.model, &row_opts)?;
            Ok(row.expand(model, result))
        }
        Err(why) => {
            let mut result = engine.run(model, opts)?;
            result.reduction = Some(Reduced {
                planes: Vec::new(),
                representatives: model.particles.len(),
                bonds_stepped: None,
                notes: vec![format!("plane problem not used: {why}")],
            });
            Ok(result)
        }
    }
}

/// Why `caps` cannot start `model` from a given configuration, if it cannot: the engine cannot
/// be given one, the scene's bonds can break (a failure path), or its parallel bond is
/// incremental there (that law's answer depends on the path, so a start at another law's answer
/// is not a start on its own path). Each refusal names `warm_start`.
pub fn refuse_warm_start(caps: &Capabilities, model: &Model) -> Result<()> {
    match warm_start_refusal(caps, model.bond_model, model.is_failure_scene()) {
        Some(why) => Err(Error::input(warm::OPTION, warm::FIELD, why)),
        None => Ok(()),
    }
}

/// Why `caps` cannot start a model of `bond_model` (a failure scene where `failure`) from a given
/// configuration, if it cannot: [`refuse_warm_start`]'s reasons, for callers without a model.
pub fn warm_start_refusal(
    caps: &Capabilities,
    bond_model: BondModel,
    failure: bool,
) -> Option<String> {
    if !caps.warm_start {
        let able: Vec<&str> = ENGINES
            .iter()
            .filter(|c| c.warm_start)
            .map(|c| c.name)
            .collect();
        return Some(format!(
            "{} cannot start from a given configuration (engines that can: {})",
            caps.name,
            able.join(", ")
        ));
    }
    if failure {
        return Some(format!(
            "{} cannot warm-start a scene with bond strengths or a loading history: its answer \
             follows the path (accepted: a scene without them)",
            caps.name
        ));
    }
    if bond_model == BondModel::ParallelBond && caps.parallel_law == Some(ParallelLaw::Incremental)
    {
        return Some(format!(
            "{} runs the incremental parallel-bond law, whose answer depends on its load path: a \
             start at another answer is not on that path (docs/WARM_START.md; accepted: a cold \
             start, or the central lattice)",
            caps.name
        ));
    }
    if bond_model == BondModel::ParallelBond && !caps.warm_start_rotations {
        let able: Vec<&str> = ENGINES
            .iter()
            .filter(|c| c.warm_start_rotations)
            .map(|c| c.name)
            .collect();
        return Some(format!(
            "{} cannot set a ball's orientation at the start, only its position, so the \
             parallel bond's rotations cannot be given (engines that can: {}; accepted: a cold \
             start, or the central lattice)",
            caps.name,
            able.join(", ")
        ));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;

    fn beam(bond: &str) -> Model {
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx = 6\nny = 2\nnz = 2\nspacing_m = 0.001\n[material]\n\
                 youngs_modulus_pa = 1e8\n[bond]\n{bond}\n[load]\ntotal_force_n = 1.0\n"
            ),
            "test",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    #[test]
    fn every_registered_engine_is_built_by_its_row_and_names_are_unique() {
        for (k, c) in ENGINES.iter().enumerate() {
            let e = by_name(c.name).unwrap();
            // `make` builds the engine whose own row this is.
            assert_eq!(e.name(), c.name);
            assert_eq!(e.capabilities().kinematics, c.kinematics);
            assert_eq!(e.capabilities().external, c.external);
            assert_eq!(ENGINE_NAMES[k], c.name);
            assert!(ENGINES[k + 1..].iter().all(|d| d.name != c.name));
        }
        assert!(by_name("abaqus").is_err());
        // One native small-strain engine: the linear regime's reference.
        let linear: Vec<_> = ENGINES
            .iter()
            .filter(|c| c.kinematics == Kinematics::Linear && !c.external)
            .collect();
        assert_eq!(linear.len(), 1);
    }

    #[test]
    fn mpi_ranks_are_refused_by_an_engine_that_does_not_use_mpi() {
        let m = beam("model = \"central\"");
        let opts = RunOptions {
            mpi_ranks: 2,
            ..Default::default()
        };
        for c in ENGINES.iter().filter(|c| !c.uses_mpi) {
            let e = run((c.make)().as_ref(), &m, &opts).unwrap_err();
            assert_eq!(e.field(), Some("mpi"), "{}: {e}", c.name);
            assert!(e.to_string().contains("liggghts"), "{e}");
        }
    }

    #[test]
    fn the_bond_models_a_row_lists_are_those_its_engine_supports() {
        let models = [
            (BondModel::Central, beam("model = \"central\"")),
            (
                BondModel::ParallelBond,
                beam("model = \"parallel-bond\"\nalpha = 1.0"),
            ),
        ];
        for c in ENGINES {
            let e = (c.make)();
            for (kind, m) in &models {
                assert_eq!(
                    e.supports(m).is_ok(),
                    c.bond_models.contains(kind),
                    "{} on {kind:?}",
                    c.name
                );
            }
        }
    }
}
