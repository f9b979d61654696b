//! Screen errors and runs of fake LIGGGHTS executables.

use super::*;

fn exit(code: i32) -> ExitStatus {
    ExitStatus::from_raw(code << 8)
}

fn screen_error(text: &str, code: i32) -> String {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(SCREEN_FILE), text).unwrap();
    check_screen(&Screen::parse(text), exit(code), &tiny(), 1e-9, dir.path())
        .unwrap_err()
        .to_string()
}

#[test]
fn screen_problems_each_have_their_own_message() {
    let good = fixture("tiny.screen.txt");
    let m = tiny();
    check_screen(&Screen::parse(&good), exit(0), &m, 1e-9, Path::new(".")).unwrap();
    let e = screen_error("ERROR: Unknown command: bogus 1 (./src/input.cpp:252)\n", 1);
    assert!(e.contains("\"ERROR: Unknown command: bogus 1"), "{e}");
    let e = screen_error(
            "ERROR on proc 0: Bond atoms 25 37 missing on proc 0 at step 10 (./src/neigh_bond.cpp:95)\n",
            1,
        );
    assert!(
        e.contains("Bond atoms 25 37 missing") && e.contains("ghost cutoff"),
        "{e}"
    );
    assert!(e.contains("blow-up"), "{e}");
    let e = screen_error("BBR-CHUNK 50 nan -nan inf\nERROR: Invalid Boolean\n", 1);
    assert!(e.contains("non-finite values at step 50"), "{e}");
    let e = screen_error("Reading data file ...\n", 137);
    assert!(
        e.contains("no ERROR line") && e.contains("Reading data file"),
        "{e}"
    );
    let e = screen_error(&good.replace("  16 atoms", "  15 atoms"), 0);
    assert!(e.contains("atom count differs: LIGGGHTS read 15"), "{e}");
    let e = screen_error(&good.replace("  60 bonds", "  59 bonds"), 0);
    assert!(e.contains("bond count differs: LIGGGHTS read 59"), "{e}");
    let cut: String = good.lines().take(60).collect::<Vec<_>>().join("\n");
    let e = screen_error(&cut, 0);
    assert!(e.contains("truncated"), "{e}");
    let e = screen_error(&good.replace("BBR-DONE converged", "BBR-DONE max-steps"), 0);
    assert!(
        e.contains("not converged") && e.contains("max_steps"),
        "{e}"
    );
    let e = screen_error(&good.replace("BBR-DONE converged", "BBR-DONE stalled"), 0);
    assert!(
        e.contains("not converged") && e.contains("dmax_m") && e.contains("1.0e-9"),
        "{e}"
    );
    let e = screen_error(&good.replace("BBR-END", ""), 0);
    assert!(e.contains("never reached its end"), "{e}");
}

fn fake(name: &str) -> Liggghts {
    Liggghts {
        executable: Some(fixtures().join(name)),
        mpirun: None,
    }
}

/// Runs a fake LIGGGHTS; on failure returns the message and removes the kept run directory.
fn fake_failure(name: &str, opts: &RunOptions) -> String {
    match fake(name).run(&tiny(), opts).unwrap_err() {
        Error::Engine {
            message,
            run_dir: Some(dir),
            ..
        } => {
            for f in [DECK_FILE, DATA_FILE, GROUPS_FILE, SCREEN_FILE] {
                assert!(dir.join(f).is_file(), "{f} kept in {}", dir.display());
            }
            std::fs::remove_dir_all(&dir).unwrap();
            message
        }
        other => panic!("expected an engine error with its run directory, got {other}"),
    }
}

#[test]
fn missing_liggghts_says_how_to_install_it() {
    let e = fake("no-such-liggghts").run(&tiny(), &RunOptions::default());
    let msg = e.unwrap_err().to_string();
    assert!(msg.contains("apt-get install liggghts"), "{msg}");
    assert!(msg.contains(EXECUTABLE_ENV), "{msg}");
    let mpi = Liggghts {
        executable: Some(fixtures().join("fake_liggghts_ok.sh")),
        mpirun: Some(fixtures().join("no-such-mpirun")),
    };
    let msg = mpi
        .run(
            &tiny(),
            &RunOptions {
                mpi_ranks: 2,
                ..Default::default()
            },
        )
        .unwrap_err()
        .to_string();
    assert!(msg.contains("apt-get install openmpi-bin"), "{msg}");
}

#[test]
fn failing_runs_keep_their_directory_and_say_why() {
    let o = RunOptions::default();
    let e = fake_failure("fake_liggghts_error.sh", &o);
    assert!(
        e.contains("\"ERROR: Unknown command: bogus_command 1 2"),
        "{e}"
    );
    let e = fake_failure("fake_liggghts_bond_missing.sh", &o);
    assert!(e.contains("Bond atoms 122 134 missing"), "{e}");
    let e = fake_failure("fake_liggghts_crash.sh", &o);
    assert!(e.contains("no ERROR line"), "{e}");
    let e = fake_failure("fake_liggghts_truncated.sh", &o);
    assert!(e.contains("truncated"), "{e}");
    let start = Instant::now();
    let e = fake_failure(
        "fake_liggghts_hang.sh",
        &RunOptions {
            time_limit_s: 0.5,
            ..Default::default()
        },
    );
    assert!(
        e.contains("time limit of 0.5 s") && e.contains("step 100"),
        "{e}"
    );
    assert!(start.elapsed() < Duration::from_secs(10));
}

#[test]
fn a_run_reads_back_and_cleans_up_unless_kept() {
    let m = tiny();
    let engine = fake("fake_liggghts_ok.sh");
    let r = engine.run(&m, &RunOptions::default()).unwrap();
    assert_eq!(r.engine, "liggghts");
    assert_eq!(r.kinematics, Kinematics::GeometricallyExact);
    assert!(r.convergence.converged);
    assert_eq!(r.convergence.steps, Some(480));
    assert!(r.convergence.residual.unwrap() < 1e-8);
    assert!(r.run_dir().is_none());
    // The fake replays a real screen: its own time per bond update is the sum of its loop
    // times over the steps they count and the 60 bonds, added up here from the lines.
    let screen = fixture("tiny.screen.txt");
    let (mut t, mut steps) = (0.0, 0.0);
    for l in screen
        .lines()
        .filter_map(|l| l.strip_prefix("Loop time of "))
    {
        let w: Vec<&str> = l.split_whitespace().collect();
        t += w[0].parse::<f64>().unwrap();
        steps += w[5].parse::<f64>().unwrap();
    }
    assert_eq!(steps, 480.0);
    let ns = t * 1e9 / (steps * m.bonds.len() as f64);
    let outside = r.outside.as_ref().unwrap();
    let got = outside.ns_per_bond_step.unwrap();
    assert!((got - ns).abs() <= 1e-12 * ns, "{got} {ns}");
    assert_eq!(outside.stop, Stop::Converged);
    // The code as the screen names it, the fake's own path, one process.
    let p = r.provenance.as_ref().unwrap();
    let banner = screen
        .lines()
        .find(|l| l.starts_with("LIGGGHTS ("))
        .unwrap();
    assert_eq!(p.version, banner.trim());
    assert_eq!(p.code, "LIGGGHTS");
    assert_eq!(
        Path::new(&p.executable),
        fixtures().join("fake_liggghts_ok.sh")
    );
    assert_eq!(
        (p.threads, p.mpi_ranks, p.package_version.as_deref()),
        (1, 1, None)
    );
    let kept = engine
        .run(
            &m,
            &RunOptions {
                keep: true,
                ..Default::default()
            },
        )
        .unwrap();
    let dir = kept.run_dir().unwrap().to_path_buf();
    assert!(dir.join(DECK_FILE).is_file() && dir.join(POSITIONS_FILE).is_file());
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(kept.displacement_m, r.displacement_m);
}
