//! The runner on a toy code of a few shell lines: what it decides by itself (convergence from
//! the stop, the receipt, the time limit, stale outputs), each against a value set here by hand.

use super::*;
use crate::engine::native;
use crate::model::spec::Scene;

/// A registry row for the toy (its `make` is never called).
const TOY: Capabilities = Capabilities {
    name: "toy",
    make: || Box::new(native::Implicit),
    kinematics: crate::result::Kinematics::GeometricallyExact,
    bond_models: &[],
    reduces_itself: false,
    runs_failure_scenes: false,
    uses_mpi: false,
    external: true,
    static_solve: false,
    parallel_law: None,
    warm_start: true,
    warm_start_rotations: false,
};

/// A code that runs `script` under /bin/sh and reads `out.txt` ("STEPS") back as a run of
/// zero displacements stopped by max_steps.
struct Toy {
    script: &'static str,
    time_limit_s: f64,
}

impl OutsideCode for Toy {
    type Job = ();
    type Output = Answer;
    fn capabilities(&self) -> &'static Capabilities {
        &TOY
    }
    fn label(&self) -> &'static str {
        "Toy"
    }
    fn install_hint(&self) -> &'static str {
        "apt-get install toy"
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["out.txt"]
    }
    fn prepare(&self, _model: &Model, _opts: &RunOptions) -> Result<Launch<()>> {
        Ok(Launch {
            job: (),
            argv: vec!["/bin/sh".into(), "-c".into(), self.script.into()],
            env: vec![("TOY_SAYS", "hello".into())],
            network: Network::Host,
            time_limit_s: self.time_limit_s,
            progress_steps: None,
            executable: "/bin/sh".into(),
            package_file: "/nonexistent/toy".into(),
            threads: 3,
            mpi_ranks: 1,
        })
    }
    fn write_inputs(&self, _job: &(), _model: &Model, dir: &Path) -> Result<()> {
        std::fs::write(dir.join("in.txt"), "toy input").map_err(|e| Error::io(dir, e))
    }
    fn progress(&self, _job: &(), line: &str) -> Option<Progress> {
        let step = line.strip_prefix("progress ")?.parse().ok()?;
        Some(Progress {
            step,
            residual: 0.5,
            deflection_m: 0.0,
            change: None,
        })
    }
    fn reported(&self, _job: &(), _model: &Model, dir: &Path) -> Reported {
        Reported {
            version: tail(&dir.join("stdout.log"), 1, "", None),
            ns_per_bond_step: Some(42.0),
        }
    }
    fn classify_exit(
        &self,
        _job: &(),
        status: ExitStatus,
        _dir: &Path,
    ) -> std::result::Result<(), String> {
        status
            .success()
            .then_some(())
            .ok_or_else(|| format!("toy ended with {}", describe_status(status)))
    }
    fn read(&self, _job: &(), model: &Model, dir: &Path, ended: &Finished) -> Result<Answer> {
        let text = std::fs::read_to_string(dir.join("out.txt"))
            .map_err(|e| engine_error("toy", format!("toy wrote no out.txt ({e})")))?;
        let steps = text
            .trim()
            .parse()
            .map_err(|_| engine_error("toy", "out.txt"))?;
        Ok(Answer {
            displacement_m: vec![[0.0; 3]; model.particles.len()],
            rotation_rad: None,
            bond_forces: vec![Default::default(); model.bonds.len()],
            stop: Stop::MaxSteps,
            steps,
            residual: ended.last.map(|p| p.residual),
            residual_kind: crate::result::ResidualKind::Force,
            history: Vec::new(),
            criterion: format!("toy{}", stop_note(Stop::MaxSteps, steps, "")),
            phases_s: vec![("toy inside".into(), 0.0)],
            last_relative_change: None,
            start_residual: None,
            info: shown(serde_json::json!({ "shown": 1, "absent": null })),
        })
    }
}

fn model() -> Model {
    let s = Scene::from_toml(
        "[lattice]\nnx = 4\nny = 1\nnz = 2\nspacing_m = 0.001\n[material]\n\
         youngs_modulus_pa = 1e8\n[bond]\nmodel = \"central\"\n[load]\ntotal_force_n = 1.0\n",
        "toy",
    )
    .unwrap();
    Model::from_scene(&s).unwrap()
}

#[test]
fn the_stop_decides_convergence_and_the_run_is_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let toy = Toy {
        script: "echo progress 7; echo \"$TOY_SAYS\" > said.txt; echo \"$TMPDIR\" > tmpdir.txt; \
                 echo 7 > out.txt; echo 'Toy 1.0'",
        time_limit_s: 30.0,
    };
    let opts = RunOptions {
        run_dir: Some(dir.clone()),
        ..Default::default()
    };
    let r = run(&toy, &model(), &opts).unwrap();
    // Stopped by max_steps: not converged, whatever else the code says.
    assert!(!r.convergence.converged);
    assert_eq!(r.convergence.steps, Some(7));
    assert_eq!(r.convergence.residual, Some(0.5));
    assert_eq!(
        r.convergence.criterion,
        "toy; stopped NOT converged after max_steps = 7"
    );
    let o = r.outside.as_ref().unwrap();
    assert_eq!(o.stop, Stop::MaxSteps);
    assert_eq!(o.ns_per_bond_step, Some(42.0));
    assert_eq!(o.run_dir.as_deref(), Some(dir.as_path()));
    assert_eq!(o.time_limit_s, 30.0);
    let p = r.provenance.as_ref().unwrap();
    assert_eq!(
        (p.code.as_str(), p.version.as_str(), p.executable.as_str()),
        ("Toy", "Toy 1.0", "/bin/sh")
    );
    assert_eq!(
        (p.threads, p.mpi_ranks, p.package_version.as_deref()),
        (3, 1, None)
    );
    // The code's environment and its own TMPDIR, which it left empty: removed.
    assert_eq!(read(&dir, "said.txt"), "hello");
    assert_eq!(
        read(&dir, "tmpdir.txt"),
        dir.join(RUN_TMPDIR).display().to_string()
    );
    assert!(!dir.join(RUN_TMPDIR).exists());
    // Phases: prepare, write input, the code's own, the rest of its process, read output.
    let names: Vec<&str> = r.timings_s.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "prepare",
            "write input",
            "toy inside",
            "Toy process",
            "read output"
        ]
    );
    // The process phase runs from before the start to after the exit: it holds the process's
    // own wall time.
    assert!(r.timings_s[3].1 >= o.process_wall_s && o.process_wall_s > 0.0);
    // Only what the run has is shown.
    assert_eq!(r.info.get("shown"), Some(&serde_json::json!(1)));
    assert!(!r.info.contains_key("absent"));
    let receipt = Receipt::read(&dir).unwrap();
    assert_eq!(receipt.ended, "exit status 0");
    assert_eq!(receipt.provenance, *p);
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name))
        .unwrap()
        .trim()
        .to_string()
}

#[test]
fn the_time_limit_names_the_last_progress_and_keeps_the_run_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let toy = Toy {
        script: "echo progress 3; exec sleep 30",
        time_limit_s: 0.3,
    };
    let opts = RunOptions {
        run_dir: Some(dir.clone()),
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let e = run(&toy, &model(), &opts).unwrap_err().to_string();
    assert!(start.elapsed().as_secs_f64() < 10.0);
    assert!(
        e.starts_with(
            "toy: time limit of 0.3 s reached at step 3 (residual 5.000e-1); Toy was stopped \
             (raise --time-limit)"
        ),
        "{e}"
    );
    assert!(
        e.contains(&format!("(run directory kept: {})", dir.display())),
        "{e}"
    );
    assert_eq!(Receipt::read(&dir).unwrap().ended, "time limit");
}

#[test]
fn an_output_an_earlier_run_left_is_never_read_as_this_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("out.txt"), "5").unwrap();
    let toy = Toy {
        script: "exit 0",
        time_limit_s: 30.0,
    };
    let opts = RunOptions {
        run_dir: Some(dir.clone()),
        ..Default::default()
    };
    let e = run(&toy, &model(), &opts).unwrap_err().to_string();
    assert!(e.contains("toy wrote no out.txt"), "{e}");
    // An exit the code calls a failure is its message, with the directory.
    let toy = Toy {
        script: "exit 3",
        time_limit_s: 30.0,
    };
    let e = run(&toy, &model(), &opts).unwrap_err().to_string();
    assert!(
        e.starts_with("toy: toy ended with exit status 3 (run directory kept: "),
        "{e}"
    );
}
