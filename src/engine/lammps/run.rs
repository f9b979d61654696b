//! Running LAMMPS through `engine::external`: the command line, the run with its progress and
//! time limit, the checks of its screen, the result scaled back to SI, and the `Engine` impl.

use super::*;

/// The LAMMPS engine. `executable` and `mpirun` override the environment variables BBR_LAMMPS
/// and BBR_MPIRUN, which override the search on PATH.
#[derive(Debug, Clone, Default)]
pub struct Lammps {
    pub executable: Option<PathBuf>,
    pub mpirun: Option<PathBuf>,
}

fn engine_error(message: impl Into<String>) -> Error {
    lammps_family::engine_error(CODE, message)
}

/// How a run ended, when it ended by itself.
struct Exit {
    status: std::process::ExitStatus,
    wall_s: f64,
}

impl Lammps {
    /// The command line: [mpirun -np N] [stdbuf -oL -eL] lmp -in DECK -log none -nocite.
    fn command(&self, ranks: usize) -> Result<Command> {
        let lmp = external::locate(
            self.executable.as_deref(),
            EXECUTABLE_ENV,
            "lmp",
            "apt-get install lammps",
        )
        .map_err(engine_error)?;
        let mut argv: Vec<std::ffi::OsString> = if ranks > 1 {
            let mpirun = external::locate(
                self.mpirun.as_deref(),
                MPIRUN_ENV,
                "mpirun",
                "apt-get install openmpi-bin",
            )
            .map_err(|m| engine_error(format!("--mpi {ranks} needs mpirun: {m}")))?;
            external::mpirun_argv(&mpirun, ranks)
        } else {
            Vec::new()
        };
        // Line-buffered, so that an MPI abort cannot swallow the ERROR line.
        if let Some(stdbuf) = external::on_path("stdbuf") {
            argv.extend([stdbuf.into(), "-oL".into(), "-eL".into()]);
        }
        argv.push(lmp.into());
        // The screen is the log (SCREEN_FILE); no log.cite in the run directory.
        argv.extend(["-in", DECK_FILE, "-log", "none", "-nocite"].map(Into::into));
        Ok(external::command(&argv))
    }

    /// Runs the deck in `dir` with a progress line and the time limit.
    fn execute(
        &self,
        cmd: Command,
        dir: &Path,
        plan: &Plan,
        units: Units,
        opts: &RunOptions,
    ) -> Result<Exit> {
        let network = if opts.mpi_ranks > 1 {
            Network::LoopbackOnly
        } else {
            Network::Host
        };
        let mut process = Process::start(
            ENGINE_NAME,
            cmd,
            network,
            dir,
            SCREEN_FILE,
            STDERR_FILE,
            "install LAMMPS with `apt-get install lammps`",
        )?;
        let bar = lammps_family::progress_line(opts.progress);
        let method = plan.settings.method.name();
        bar.set_message(format!(
            "LAMMPS {method} ({} ranks): reading the beam",
            opts.mpi_ranks
        ));
        let mut tail = Tail::new(dir.join(SCREEN_FILE));
        let mut last = None;
        let ended = process.wait(opts.time_limit_s, || {
            for c in tail.new_lines().iter().filter_map(|l| parse_chunk(l)) {
                bar.set_message(format!(
                    "LAMMPS {method}: step {} | deflection {:.9e} m | change {:.2e} | residual {:.2e}",
                    c.step,
                    c.deflection_m * units.length_m,
                    c.change,
                    c.residual
                ));
                last = Some(c);
            }
        })?;
        bar.finish_and_clear();
        match ended {
            Ended::Exited(status) => Ok(Exit {
                status,
                wall_s: process.elapsed_s(),
            }),
            Ended::TimeLimit => Err(engine_error(format!(
                "time limit of {} s reached {}; LAMMPS was stopped (raise --time-limit)",
                opts.time_limit_s,
                match last {
                    Some(c) => format!(
                        "at step {} (last relative change {:.3e}, residual {:.3e})",
                        c.step, c.change, c.residual
                    ),
                    None => "before the first chunk finished".into(),
                }
            ))),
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
        let types = Types::in_units(model, units_of(model)?);
        // A reused run directory may hold an earlier run's dumps: never read those back.
        external::clear_outputs(dir, &[POSITIONS_FILE, BONDS_FILE])?;
        write_inputs(dir, model, plan, &types)?;
        timer.lap("write LAMMPS input");
        let exit = self.execute(cmd, dir, plan, types.units, opts)?;
        timer.lap("LAMMPS");
        let screen_path = dir.join(SCREEN_FILE);
        let text = std::fs::read_to_string(&screen_path).map_err(|e| Error::io(&screen_path, e))?;
        let screen = Screen::parse(&text);
        check_screen(CODE, &screen, exit.status, model, plan.residual_floor, dir)?;
        let mut result = read_result(dir, model, plan, &types, &screen)?;
        timer.lap("read LAMMPS output");
        let info = &mut result.info;
        info.insert("mpi_ranks".into(), opts.mpi_ranks.into());
        info.insert("lammps_wall_s".into(), exit.wall_s.into());
        result.timings_s = timer.into_phases();
        Ok(result)
    }
}

/// The dumps of a finished run in `dir`, scaled back to SI, as a RunResult with what the screen
/// says about the run.
pub fn read_result(
    dir: &Path,
    model: &Model,
    plan: &Plan,
    types: &Types,
    screen: &Screen,
) -> Result<RunResult> {
    let read = |name: &str| -> Result<String> {
        let path = dir.join(name);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            engine_error(format!(
                "LAMMPS wrote no {name} ({e}); last screen lines: {}",
                last_lines(&dir.join(SCREEN_FILE), 4)
            ))
        })?;
        external::check_written(dir, name).map_err(engine_error)?;
        Ok(text)
    };
    let u = types.units;
    let positions: Vec<[f64; 3]> = parse_positions(&read(POSITIONS_FILE)?, model)
        .map_err(engine_error)?
        .into_iter()
        .map(|x| x.map(|v| v * u.length_m))
        .collect();
    let forces =
        parse_bond_forces(&read(BONDS_FILE)?, model, types, &positions).map_err(engine_error)?;
    let displacement_m = positions
        .iter()
        .zip(&model.particles)
        .map(|(x, p)| law::sub(*x, p.position_m))
        .collect();
    let residual = law::relative_residual(model, false, &forces);
    let (stop, steps) = screen.done.clone().unwrap_or_default();
    let s = &plan.settings;
    let mut info = serde_json::Map::new();
    let mut put = |k: &str, v: serde_json::Value| {
        info.insert(k.into(), v);
    };
    put("method", s.method.name().into());
    put("stop", stop.clone().into());
    put("chunk", plan.chunk.into());
    put("tolerance", s.tolerance.into());
    put("residual_tolerance", s.residual_tolerance.into());
    put("max_steps", s.max_steps.into());
    put("length_unit_m", u.length_m.into());
    put("force_unit_n", u.force_n.into());
    put("mass_unit_kg", u.mass_kg.into());
    put("time_unit_s", u.time_s().into());
    put("time_step_s", plan.dt_s.into());
    put("viscous_gamma_kg_per_s", plan.gamma_kg_per_s.into());
    put("dmax_m", plan.dmax_m.into());
    put("force_evaluations", screen.force_evaluations.into());
    put("residual_floor_estimate", plan.residual_floor.into());
    put("atom_types", types.atom_kinds.len().into());
    put("bond_types", types.bond_coeffs.len().into());
    if let Some(c) = screen.chunks.last() {
        put("last_relative_change", c.change.into());
        put("lammps_fnorm_over_load", c.residual.into());
    }
    put("lammps_loop_time_s", screen.loop_time_s.into());
    if let Some(ns) = screen.ns_per_bond_step(model.bonds.len()) {
        put("ns_per_bond_step", ns.into());
    }
    put("warnings", screen.warnings.into());
    if let Some(v) = &screen.version {
        put("lammps_version", v.clone().into());
    }
    let unit = match s.method {
        Method::Relax => "steps",
        Method::Minimize => "CG iterations",
    };
    let result = RunResult {
        engine: ENGINE_NAME.into(),
        kinematics: Kinematics::GeometricallyExact,
        displacement_m,
        rotation_rad: None,
        bond_forces: forces,
        convergence: Convergence {
            converged: stop == "converged",
            steps: Some(steps),
            residual: Some(residual),
            history: screen
                .chunks
                .iter()
                .map(|c| (c.step, c.deflection_m * u.length_m))
                .collect(),
            criterion: format!(
                "LAMMPS {} (scaled units) in chunks of {} {unit}: stop when the relative change \
                 of the midspan deflection over a chunk < {:e} and fnorm/|load| < {:e}; residual \
                 recomputed in SI from the dumps",
                s.method.name(),
                plan.chunk,
                s.tolerance,
                s.residual_tolerance
            ),
            residual_kind: crate::result::ResidualKind::Force,
            error_estimate: None,
        },
        timings_s: Vec::new(),
        info,
        provenance: None,
    };
    match result.first_non_finite() {
        Some(what) => Err(engine_error(format!("LAMMPS produced a non-finite {what}"))),
        None => Ok(result),
    }
}

/// LAMMPS's registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: ENGINE_NAME,
    make: || Box::new(Lammps::default()),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::Central],
    reduces_itself: false,
    runs_failure_scenes: false,
    uses_mpi: true,
    external: true,
    static_solve: false,
    parallel_law: None,
};

impl Engine for Lammps {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }

    fn supports(&self, model: &Model) -> std::result::Result<(), String> {
        lammps_family::supports_central(
            model,
            "Debian's LAMMPS 20220106 (29 Sep 2021) predates the BPM package that has them: its \
             bond styles are central springs only (bond_style harmonic)",
        )
    }

    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        let settings = Settings::for_engine(ENGINE_NAME, opts)?;
        lammps_family::check_run_options(opts)?;
        // Nothing to run without lmp (and mpirun): say so before writing anything.
        let cmd = self.command(opts.mpi_ranks)?;
        units_of(model)?;
        let mut timer = Timer::start();
        let plan = Plan::of(model, &settings)?;
        timer.lap("plan LAMMPS run");
        let dir = RunDir::create(ENGINE_NAME, opts, "bbr-lammps-")?;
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
