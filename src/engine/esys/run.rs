//! ESyS's hooks of the runner (`engine::external::OutsideCode`): the plan and the command line
//! (`mpirun -np (W+1) esysparticle bbr_esys_driver.py`, loopback only), the driver's progress
//! lines, its exit statuses, and its output as an `Answer` (the soft supports' rigid motion
//! removed, the bond forces recomputed by the total laws).

use super::*;

/// What an ESyS run is set up with before anything is written.
pub struct Job {
    pub settings: Settings,
    pub carry: Carry,
    pub plan: Plan,
    pub workers: usize,
    pub driver: DriverSettings,
    /// The run's limit as asked (`--time-limit`), named beside the plan's.
    pub asked_time_limit_s: f64,
    /// The displacement each ball starts at (m), for a warm start; None: at rest.
    pub start: Option<Vec<[f64; 3]>>,
}

impl Esys {
    /// `esysparticle` and `mpirun`, absolute; refuses early when either is not installed.
    fn executables(&self) -> Result<(PathBuf, PathBuf)> {
        let esys = external::locate(
            self.executable.as_deref(),
            EXECUTABLE_ENV,
            "esysparticle",
            INSTALL_HINT,
        )
        .map_err(|m| engine_error(format!("ESyS-Particle is not installed: {m}"), None))?;
        let mpirun = external::locate(
            self.mpirun.as_deref(),
            MPIRUN_ENV,
            "mpirun",
            "apt-get install openmpi-bin",
        )
        .map_err(|m| engine_error(format!("ESyS-Particle needs mpirun: {m}"), None))?;
        Ok((esys, mpirun))
    }
}

impl OutsideCode for Esys {
    type Job = Job;
    type Output = Answer;

    fn capabilities(&self) -> &'static Capabilities {
        &CAPABILITIES
    }
    fn label(&self) -> &'static str {
        "ESyS-Particle"
    }
    fn install_hint(&self) -> &'static str {
        INSTALL_HINT
    }
    fn outputs(&self) -> &'static [&'static str] {
        OUTPUT_FILES
    }

    fn prepare(&self, model: &Model, opts: &RunOptions) -> Result<Launch<Job>> {
        let settings = Settings::from_options(opts)?;
        // Not installed: refused before anything else.
        let (esys, mpirun) = self.executables()?;
        let carry = carry(model).map_err(|m| engine_error(m, None))?;
        if opts.warm_start.is_some() && model.bond_model == BondModel::ParallelBond {
            // LsmMpi moves a particle (moveParticleTo) but has no call that turns one once
            // the bonds exist, and a rotational bond made on turned spheres would take their
            // orientation as its rest state.
            return Err(Error::input(
                crate::engine::warm::OPTION,
                crate::engine::warm::FIELD,
                "esys cannot warm-start the parallel bond: ESyS-Particle 2.3.5 sets no particle's \
                 orientation once its bonds exist (accepted: a cold start, or the central lattice)",
            ));
        }
        let plan = Plan::of_carried(model, &carry, &settings, opts)?;
        let workers = opts.mpi_ranks.max(1);
        let driver = driver_settings(model, &carry, &settings, &plan, workers);
        let mut argv = external::mpirun_argv(&mpirun, workers + 1);
        argv.push(esys.clone().into());
        argv.push(DRIVER_FILE.into());
        Ok(Launch {
            argv,
            env: Vec::new(),
            network: Network::LoopbackOnly,
            time_limit_s: plan.time_limit_s,
            progress_steps: Some(plan.max_steps),
            package_file: esys.clone(),
            executable: esys,
            threads: 1,
            mpi_ranks: workers + 1,
            job: Job {
                settings,
                carry,
                plan,
                workers,
                driver,
                asked_time_limit_s: opts.time_limit_s,
                start: opts.warm_start.as_ref().map(|w| w.displacement_m.clone()),
            },
        })
    }

    fn write_inputs(&self, job: &Job, model: &Model, dir: &Path) -> Result<()> {
        export_from(model, &job.carry, &job.driver, job.start.as_deref(), dir)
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
            " or loosen --set tolerance, now {:e}; the limit is the smaller of --time-limit {} s \
             and {START_S} s + {TIME_MARGIN} x the estimate of 3x its steps: {} steps at {:.2e} s \
             each",
            job.settings.tolerance,
            job.asked_time_limit_s,
            job.plan.estimated_steps,
            job.plan.step_cost_s
        )
    }

    fn reported(&self, _job: &Job, model: &Model, dir: &Path) -> external::Reported {
        #[derive(Deserialize, Default)]
        #[serde(default)]
        struct Partial {
            esys_version: String,
            steps: u64,
            relax_time_s: f64,
        }
        let p: Partial = std::fs::read_to_string(dir.join("status.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        external::Reported {
            version: p.esys_version,
            ns_per_bond_step: (p.steps > 0 && !model.bonds.is_empty())
                .then(|| p.relax_time_s * 1e9 / (p.steps as f64 * model.bonds.len() as f64)),
        }
    }

    fn classify_exit(
        &self,
        _job: &Job,
        status: std::process::ExitStatus,
        dir: &Path,
    ) -> std::result::Result<(), String> {
        external::driver_exit(self.label(), status, dir, "stderr.log", EXITS, || {
            format!(
                "ESyS-Particle is not installed: its python package esys.lsm cannot be imported; \
                 {INSTALL_HINT}"
            )
        })
    }

    fn read(
        &self,
        job: &Job,
        model: &Model,
        dir: &Path,
        _ended: &external::Finished,
    ) -> Result<Answer> {
        let out = read_output(model, dir)?;
        let st = &out.status;
        let stop = match st.outcome {
            Outcome::Converged => Stop::Converged,
            Outcome::NotConverged => Stop::MaxSteps,
            other => {
                return Err(engine_error(
                    format!("the driver ended with outcome {other:?}"),
                    None,
                ))
            }
        };
        let central = model.bond_model == BondModel::Central;
        let mut displacement_m = out.displacement_m;
        let mut rotation_rad = out.rotation_rad;
        let (settle_left, settle_right) = remove_support_motion(
            model,
            &mut displacement_m,
            (!central).then_some(rotation_rad.as_mut_slice()),
        );
        let rotation = (!central).then_some(rotation_rad);
        let bond_forces = total_bond_forces(model, &displacement_m, rotation.as_deref());
        let (settings, plan) = (&job.settings, &job.plan);
        let info = serde_json::json!({
            "esys_version": st.esys_version,
            "outcome": st.outcome,
            "workers": job.workers,
            "plan": plan,
            "settings": settings,
            "load_relative_error": out.load_error,
            "support_settlement_m": [settle_left, settle_right],
            "bond_forces": if central {
                "ESyS's central law kn (|r| - r0) on the current positions"
            } else {
                "the total parallel-bond law (native-newton's, solver::newton::forces) on ESyS's \
                 displacements and rotations (ESyS's field savers write 6 digits)"
            },
            "held_by_symmetry": job.carry.rotations_by_symmetry.then_some(
                "rx and rz of the plane row (every ball in one plane y = const, no y load)"
            ),
            "us_per_step": (st.steps > 0).then(|| st.relax_time_s * 1e6 / st.steps as f64),
            "kinetic_reset_step": st.kinetic_reset_step,
        });
        let criterion = format!(
            "distance to rest <= {:e}: largest change of a displacement over five e-folding \
             times of the first mode's estimated decay / largest displacement, checked every {} \
             steps, under viscous damping {:.3e} 1/s = {} x critical{} (ESyS; its force \
             residual {}){}",
            settings.tolerance,
            settings.check_interval,
            plan.viscosity_per_s,
            settings.damping_ratio,
            st.kinetic_reset_step
                .map(|k| format!(
                    ", turned on at step {k}, the first peak of the kinetic energy from rest \
                     (kinetic start: every ball stopped there)"
                ))
                .unwrap_or_default(),
            st.force_residual
                .map(|r| format!("{r:.2e}"))
                .unwrap_or_else(|| "not reported".into()),
            external::stop_note(stop, plan.max_steps, "")
        );
        Ok(Answer {
            displacement_m,
            rotation_rad: rotation,
            bond_forces,
            stop,
            steps: st.steps,
            residual: st.residual,
            residual_kind: crate::result::ResidualKind::DisplacementChange,
            history: st
                .history
                .iter()
                .filter_map(|&(s, d)| d.map(|d| (s, d)))
                .collect(),
            criterion,
            phases_s: vec![
                ("esys setup".into(), st.setup_time_s),
                ("esys relax".into(), st.relax_time_s),
            ],
            last_relative_change: None,
            start_residual: st.start_residual,
            info: external::shown(info),
        })
    }
}
