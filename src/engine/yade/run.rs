//! YADE's hooks of the runner (`engine::external::OutsideCode`): the plan and the command line,
//! the driver's progress lines, its exit statuses, and its output as an `Answer`.

use super::*;

/// What a YADE run is set up with before anything is written.
pub struct Job {
    pub settings: Settings,
    /// The tolerance the settings asked for, where the round-off floor raised it.
    pub requested_tolerance: Option<f64>,
    /// The load's ramp (s), 0 without one.
    pub ramp_s: f64,
    pub step: Step,
    /// The bound of the highest frequency (rad/s), shown in `info`.
    pub omega_max_bound_rad_s: f64,
    pub work: work::Work,
    /// YADE's library directory (absolute), named when `import yade` fails.
    pub lib_dir: PathBuf,
}

impl Yade {
    /// The launch of a driver `script` on `job`: `python script .` with YADE's library and
    /// the job's threads; the interpreter and the library absolute.
    pub(crate) fn launch<J>(
        &self,
        script: &str,
        job: J,
        threads: u64,
        time_limit_s: f64,
        progress_steps: Option<u64>,
    ) -> Result<Launch<J>> {
        let (python, lib_dir) = self.check_installed()?;
        Ok(Launch {
            argv: vec![python.clone().into(), script.into(), ".".into()],
            env: vec![
                ("BBR_YADE_LIB", lib_dir.clone().into()),
                ("OMP_NUM_THREADS", threads.to_string().into()),
            ],
            network: Network::Host,
            time_limit_s,
            progress_steps,
            executable: python,
            package_file: lib_dir.join("yade").join("__init__.py"),
            threads: threads as usize,
            mpi_ranks: 1,
            job,
        })
    }
}

/// The exit of either driver (`python script`), with YADE's library named when it cannot be
/// imported.
pub(crate) fn driver_exit(
    status: std::process::ExitStatus,
    dir: &Path,
    lib_dir: &Path,
) -> std::result::Result<(), String> {
    external::driver_exit("YADE", status, dir, "stderr.log", EXITS, || {
        format!(
            "YADE is not installed: python cannot import it from {}; {INSTALL_HINT}",
            lib_dir.display()
        )
    })
}

/// What either driver's status.json says of YADE (its version, its time per interaction
/// update), read leniently: a run that failed may have written part of it.
pub(crate) fn reported(model: &Model, dir: &Path) -> external::Reported {
    #[derive(Deserialize, Default)]
    #[serde(default)]
    struct Partial {
        yade_version: String,
        steps: u64,
        relax_time_s: f64,
    }
    let p: Partial = std::fs::read_to_string(dir.join("status.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    external::Reported {
        version: p.yade_version,
        ns_per_bond_step: (p.steps > 0 && !model.bonds.is_empty())
            .then(|| p.relax_time_s * 1e9 / (p.steps as f64 * model.bonds.len() as f64)),
    }
}

impl OutsideCode for Yade {
    type Job = Job;
    type Output = Answer;

    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn label(&self) -> &'static str {
        "YADE"
    }
    fn install_hint(&self) -> &'static str {
        INSTALL
    }
    fn outputs(&self) -> &'static [&'static str] {
        OUTPUT_FILES
    }

    fn prepare(&self, model: &Model, opts: &RunOptions) -> Result<Launch<Job>> {
        let mut settings = Settings::for_model(opts, model)?;
        let (_, lib_dir) = self.check_installed()?;
        let load_norm_n = model
            .loads
            .iter()
            .map(|(_, f)| crate::model::law::dot(*f, *f))
            .sum::<f64>()
            .sqrt();
        let floor = FLOOR_FACTOR * external::floor::residual_floor_estimate(model, load_norm_n);
        let requested_tolerance = (settings.tolerance < floor).then_some(settings.tolerance);
        settings.tolerance = settings.tolerance.max(floor);
        let step = Step::of(model, &settings);
        let ramp_s = if settings.ramp_periods > 0.0 {
            let mode = crate::solver::modes::lowest_symmetric_omega(
                model,
                &step.mass_kg,
                &step.inertia_kg_m2,
            )?;
            settings.ramp_periods * 2.0 * std::f64::consts::PI / mode.omega_rad_s
        } else {
            0.0
        };
        let work = work_estimate(model, &settings, &step);
        let time_limit_s = work.time_limit_s(opts.time_limit_s);
        if opts.progress {
            eprintln!(
                "yade: {} interactions, estimated {} (time limit {:.0} s)",
                model.bonds.len(),
                work.describe(),
                time_limit_s
            );
        }
        let job = Job {
            settings,
            requested_tolerance,
            ramp_s,
            step,
            omega_max_bound_rad_s: max_frequency_bound_rad_s(model),
            work,
            lib_dir,
        };
        self.launch(
            DRIVER_FILE,
            job,
            settings.threads,
            time_limit_s,
            Some(settings.max_steps),
        )
    }

    fn write_inputs(&self, job: &Job, model: &Model, dir: &Path) -> Result<()> {
        export(model, &job.settings, &job.step, job.ramp_s, dir)
    }

    fn progress(&self, _job: &Job, line: &str) -> Option<external::Progress> {
        parse_progress(line).map(|p| external::Progress {
            step: p.step,
            residual: p.residual,
            deflection_m: p.deflection_m,
            change: None,
        })
    }

    fn time_limit_advice(&self, job: &Job) -> String {
        format!(
            " or loosen --set tolerance, now {:e}",
            job.settings.tolerance
        )
    }

    fn reported(&self, _job: &Job, model: &Model, dir: &Path) -> external::Reported {
        reported(model, dir)
    }

    fn classify_exit(
        &self,
        job: &Job,
        status: std::process::ExitStatus,
        dir: &Path,
    ) -> std::result::Result<(), String> {
        driver_exit(status, dir, &job.lib_dir)
    }

    fn read(
        &self,
        job: &Job,
        model: &Model,
        dir: &Path,
        ended: &external::Finished,
    ) -> Result<Answer> {
        let out = read_output(model, dir)?;
        let st = &out.status;
        let settings = &job.settings;
        let stop = st.outcome.stop().ok_or_else(|| {
            engine_error(
                format!("the driver ended with outcome {:?}", st.outcome),
                None,
            )
        })?;
        let write_s = (st.wall_time_s - st.setup_time_s - st.relax_time_s).max(0.0);
        let ns_per_bond_step = (st.steps > 0)
            .then(|| st.relax_time_s * 1e9 / (st.steps as f64 * model.bonds.len().max(1) as f64));
        let info = serde_json::json!({
            "yade_version": st.yade_version,
            "outcome": st.outcome,
            "dt_s": job.step.dt_s,
            "omega_max_bound_rad_s": job.omega_max_bound_rad_s,
            "scheme": settings.scheme.name(),
            "mass_scaling": settings.mass_scaling,
            "damping": settings.integrator_damping(),
            "kinetic_restarts": st.kinetic_restarts,
            "dt_safety": settings.dt_safety,
            "tolerance": settings.tolerance,
            "tolerance_requested": job.requested_tolerance,
            "ramp_s": job.ramp_s,
            "ramp_periods": settings.ramp_periods,
            "max_steps": settings.max_steps,
            "check_interval": settings.check_interval,
            "threads": settings.threads,
            "interactions": st.interactions_final,
            "estimated_steps": job.work.steps,
            "estimated_s": job.work.seconds(),
            "ns_per_interaction_step": ns_per_bond_step,
            "last_check_step": ended.last.map(|p| p.step),
        });
        let criterion = format!(
            "|unbalanced force on free DOFs| / |load| (moments over R) <= {:e}{}{}, checked every \
             {} steps (YADE, {}{}){}",
            settings.tolerance,
            match job.requested_tolerance {
                Some(t) => format!(
                    " (raised from {t:e} to {FLOOR_FACTOR} x the residual's round-off floor at \
                     this load)"
                ),
                None => String::new(),
            },
            if job.ramp_s > 0.0 {
                format!(", the load ramped over {:.3e} s", job.ramp_s)
            } else {
                String::new()
            },
            settings.check_interval,
            match settings.scheme {
                Scheme::Local => format!("local damping {}", settings.damping),
                Scheme::Kinetic => "kinetic damping".into(),
            },
            if settings.mass_scaling {
                ", scaled masses"
            } else {
                ""
            },
            external::stop_note(
                stop,
                settings.max_steps,
                "the residual stalled (no new best over the last quarter of the run), its \
                 round-off floor at this load: loosen --set tolerance or raise the load"
            )
        );
        Ok(Answer {
            displacement_m: out.displacement_m,
            rotation_rad: (model.bond_model == BondModel::ParallelBond).then_some(out.rotation_rad),
            bond_forces: out.bond_forces,
            stop,
            steps: st.steps,
            residual: st.residual,
            residual_kind: crate::result::ResidualKind::Force,
            history: st
                .history
                .iter()
                .filter_map(|&(s, d)| d.map(|d| (s, d)))
                .collect(),
            criterion,
            phases_s: vec![
                ("yade setup".into(), st.setup_time_s),
                ("yade relax".into(), st.relax_time_s),
                ("yade write".into(), write_s),
            ],
            last_relative_change: None,
            info: external::shown(info),
        })
    }
}
