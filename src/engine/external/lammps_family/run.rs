//! The family's hooks of the runner (`engine::external::OutsideCode`), one for both codes: the
//! command line `[mpirun -np N] [stdbuf -oL -eL] EXE -in DECK -log none [extra]`, the chunk lines
//! of the screen as progress, and the screen and dumps read back in SI.

use super::*;
use crate::engine::external::{self, Answer, Finished, Launch, Network, OutsideCode, Progress};

/// A code of the family with the executables it was given (None: its environment variable,
/// then PATH).
pub struct Family {
    pub code: &'static Code,
    pub executable: Option<PathBuf>,
    pub mpirun: Option<PathBuf>,
}

/// What a run of the family is set up with before anything is written.
pub struct Job {
    pub plan: Plan,
    /// Atom and bond types, in the deck's units.
    pub types: Types,
    /// The displacement each atom starts at (m), for a warm start; None: at rest.
    pub start: Option<Vec<[f64; 3]>>,
}

impl Family {
    fn engine_error(&self, message: impl Into<String>) -> Error {
        engine_error(*self.code, message)
    }

    /// The command line; every executable absolute. Refuses when the code (or, for more than
    /// one rank, mpirun) is not installed.
    fn command(&self, ranks: usize) -> Result<(Vec<std::ffi::OsString>, PathBuf)> {
        let c = self.code;
        let exe = external::locate(
            self.executable.as_deref(),
            c.executable_env,
            c.executable,
            c.install,
        )
        .map_err(|m| self.engine_error(m))?;
        let mut argv = Vec::new();
        if ranks > 1 {
            let mpirun = external::locate(
                self.mpirun.as_deref(),
                MPIRUN_ENV,
                "mpirun",
                "apt-get install openmpi-bin",
            )
            .map_err(|m| self.engine_error(format!("--mpi {ranks} needs mpirun: {m}")))?;
            argv = external::mpirun_argv(&mpirun, ranks);
        }
        // Line-buffered, so that an MPI abort cannot swallow the ERROR line.
        if let Some(stdbuf) = external::on_path("stdbuf") {
            argv.extend([stdbuf.into(), "-oL".into(), "-eL".into()]);
        }
        argv.push(exe.clone().into());
        // The screen is the log (SCREEN_FILE); the deck echoes its own setup.
        for a in ["-in", DECK_FILE, "-log", "none"]
            .iter()
            .chain(c.extra_args)
        {
            argv.push(a.into());
        }
        Ok((argv, exe))
    }
}

impl OutsideCode for Family {
    type Job = Job;
    type Output = Answer;

    fn capabilities(&self) -> &'static Capabilities {
        self.code.capabilities
    }
    fn label(&self) -> &'static str {
        self.code.label
    }
    fn install_hint(&self) -> &'static str {
        self.code.install
    }
    fn log_files(&self) -> (&'static str, &'static str) {
        (SCREEN_FILE, STDERR_FILE)
    }
    fn outputs(&self) -> &'static [&'static str] {
        &[POSITIONS_FILE, BONDS_FILE]
    }

    fn prepare(&self, model: &Model, opts: &RunOptions) -> Result<Launch<Job>> {
        let settings = Settings::for_engine(self.code.engine, opts)?;
        check_run_options(opts)?;
        // Nothing to run without the code (and mpirun): said before anything else.
        let (argv, exe) = self.command(opts.mpi_ranks)?;
        let units = (self.code.units)(model)?;
        let mut plan = Plan::of(model, &settings)?;
        if let Some(w) = &opts.warm_start {
            plan = plan.started_at(w.watched_m(model));
        }
        let start = opts.warm_start.as_ref().map(|w| w.displacement_m.clone());
        Ok(Launch {
            argv,
            env: Vec::new(),
            // Every mpirun in a network of its own that holds only loopback.
            network: if opts.mpi_ranks > 1 {
                Network::LoopbackOnly
            } else {
                Network::Host
            },
            time_limit_s: opts.time_limit_s,
            progress_steps: None,
            package_file: exe.clone(),
            executable: exe,
            threads: 1,
            mpi_ranks: opts.mpi_ranks,
            job: Job {
                plan,
                types: Types::in_units(model, units),
                start,
            },
        })
    }

    fn write_inputs(&self, job: &Job, model: &Model, dir: &Path) -> Result<()> {
        let (plan, types) = (&job.plan, &job.types);
        for (name, text) in [
            (
                DATA_FILE,
                data_file_from(model, types, job.start.as_deref()),
            ),
            (
                GROUPS_FILE,
                groups_file(types, plan.settings.method == Method::Minimize),
            ),
            (DECK_FILE, (self.code.deck)(model, plan, types)?),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, text).map_err(|e| Error::io(path, e))?;
        }
        Ok(())
    }

    fn progress(&self, job: &Job, line: &str) -> Option<Progress> {
        parse_chunk(line).map(|c| Progress {
            step: c.step,
            residual: c.residual,
            deflection_m: c.deflection_m * job.types.units.length_m,
            change: Some(c.change),
        })
    }

    fn reported(&self, _job: &Job, model: &Model, dir: &Path) -> external::Reported {
        let screen = Screen::read(dir).unwrap_or_default();
        external::Reported {
            ns_per_bond_step: screen.ns_per_bond_step(model.bonds.len()),
            version: screen.version.unwrap_or_default(),
        }
    }

    fn classify_exit(
        &self,
        _job: &Job,
        _status: ExitStatus,
        _dir: &Path,
    ) -> std::result::Result<(), String> {
        // The screen says more than the exit status (an ERROR line first): `read` checks both.
        Ok(())
    }

    fn read(&self, job: &Job, model: &Model, dir: &Path, ended: &Finished) -> Result<Answer> {
        let (plan, types) = (&job.plan, &job.types);
        let c = self.code;
        let screen_path = dir.join(SCREEN_FILE);
        let text = std::fs::read_to_string(&screen_path).map_err(|e| Error::io(&screen_path, e))?;
        let screen = Screen::parse(&text);
        check_screen(*c, &screen, ended.status, model, plan.residual_floor, dir)?;
        let read = |name: &str| -> Result<String> {
            std::fs::read_to_string(dir.join(name)).map_err(|e| {
                self.engine_error(format!(
                    "{} wrote no {name} ({e}); last screen lines: {}",
                    c.label,
                    last_lines(&screen_path, 4)
                ))
            })
        };
        let u = types.units;
        let positions: Vec<[f64; 3]> = parse_positions(&read(POSITIONS_FILE)?, model)
            .map_err(|m| self.engine_error(m))?
            .into_iter()
            .map(|x| x.map(|v| v * u.length_m))
            .collect();
        let bond_forces = parse_bond_forces(&read(BONDS_FILE)?, model, types, &positions)
            .map_err(|m| self.engine_error(m))?;
        let displacement_m = positions
            .iter()
            .zip(&model.particles)
            .map(|(x, p)| law::sub(*x, p.position_m))
            .collect();
        let residual = law::relative_residual(model, false, &bond_forces);
        let (stop, steps) = screen
            .done
            .ok_or_else(|| self.engine_error("the deck's loop did not finish"))?;
        let s = &plan.settings;
        let last = screen.chunks.last();
        let mut info = external::shown(serde_json::json!({
            "method": s.method.name(),
            "stop": stop,
            "chunk": plan.chunk,
            "tolerance": s.tolerance,
            "residual_tolerance": s.residual_tolerance,
            "max_steps": s.max_steps,
            "first_mode_estimate_rad_s": plan.first_mode_rad_s,
            "highest_mode_estimate_rad_s": plan.highest_mode_rad_s,
            "time_step_s": plan.dt_s,
            "dt_factor": plan.dt_s.map(|_| s.dt_factor),
            "viscous_gamma_kg_per_s": plan.gamma_kg_per_s,
            "damping_ratio": plan.gamma_kg_per_s.map(|_| s.damping_ratio),
            "dmax_m": plan.dmax_m,
            "force_evaluations": screen.force_evaluations,
            "residual_floor_estimate": plan.residual_floor,
            "atom_types": types.atom_kinds.len(),
            "bond_types": types.bond_coeffs.len(),
            "units": {
                "length_m": u.length_m,
                "force_n": u.force_n,
                "mass_kg": u.mass_kg,
                "time_s": u.time_s(),
            },
            "fnorm_over_load": last.map(|c| c.residual),
            "loop_time_s": screen.loop_time_s,
            "warnings": screen.warnings,
        }));
        info.insert(
            format!("{}_version", c.engine),
            screen.version.clone().unwrap_or_default().into(),
        );
        let unit = match s.method {
            Method::Relax => "steps",
            Method::Minimize => "CG iterations",
        };
        let scaled = u != Units::SI;
        let criterion = format!(
            "{} {}{} in chunks of {} {unit}: stop when the relative change of the midspan \
             deflection over a chunk < {:e} and fnorm/|load| < {:e}; residual recomputed{} from \
             the dumps",
            c.label,
            s.method.name(),
            if scaled { " (scaled units)" } else { "" },
            plan.chunk,
            s.tolerance,
            s.residual_tolerance,
            if scaled { " in SI" } else { "" }
        );
        Ok(Answer {
            displacement_m,
            rotation_rad: None,
            bond_forces,
            stop,
            steps,
            residual: Some(residual),
            residual_kind: crate::result::ResidualKind::Force,
            history: screen
                .chunks
                .iter()
                .map(|c| (c.step, c.deflection_m * u.length_m))
                .collect(),
            criterion,
            phases_s: Vec::new(),
            last_relative_change: last.map(|c| c.change),
            start_residual: screen.start_residual,
            info,
        })
    }
}
