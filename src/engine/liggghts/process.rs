//! Running LIGGGHTS through `engine::external`: the command line, the run, the checks of its screen
//! and the result.

use super::*;

// ---- running LIGGGHTS ------------------------------------------------------------------------

/// The LIGGGHTS engine. `executable` and `mpirun` override the environment variables
/// BBR_LIGGGHTS and BBR_MPIRUN, which override the search on PATH.
#[derive(Debug, Clone, Default)]
pub struct Liggghts {
    pub executable: Option<PathBuf>,
    pub mpirun: Option<PathBuf>,
}

pub(super) fn engine_error(message: impl Into<String>) -> Error {
    external::engine_error(ENGINE_NAME, message)
}

/// The last `n` lines of a file, for error messages.
pub(super) fn last_lines(path: &Path, n: usize) -> String {
    external::tail(path, n, " | ", Some("Histogram"))
}

pub(super) struct Finished {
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
        let bar = external::lammps_family::progress_line(opts.progress);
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
            .map(|(x, p)| law::sub(*x, p.position_m))
            .collect();
        let residual = crate::model::law::relative_residual(model, false, &forces);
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
        if let Some(ns) = screen.ns_per_bond_step(model.bonds.len()) {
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
                residual_kind: crate::result::ResidualKind::Force,
                error_estimate: None,
            },
            timings_s: Vec::new(),
            info,
            provenance: None,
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
pub(super) fn check_screen(
    screen: &Screen,
    status: ExitStatus,
    model: &Model,
    residual_floor: f64,
    dir: &Path,
) -> Result<()> {
    external::lammps_family::check_screen(CODE, screen, status, model, residual_floor, dir)
}

/// LIGGGHTS's registry row.
pub const CAPABILITIES: Capabilities = Capabilities {
    name: ENGINE_NAME,
    make: || Box::new(Liggghts::default()),
    kinematics: Kinematics::GeometricallyExact,
    bond_models: &[BondModel::Central],
    reduces_itself: false,
    runs_failure_scenes: false,
    uses_mpi: true,
    external: true,
    static_solve: false,
    parallel_law: None,
};

impl Engine for Liggghts {
    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }

    fn supports(&self, model: &Model) -> std::result::Result<(), String> {
        external::lammps_family::supports_central(
            model,
            "LIGGGHTS-PUBLIC 3.8.0 has none (only bond_style harmonic, a central spring)",
        )
    }

    fn run(&self, model: &Model, opts: &RunOptions) -> Result<RunResult> {
        let settings = Settings::from_options(opts)?;
        external::lammps_family::check_run_options(opts)?;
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
