//! The failure modes of running an outside code, each with a fake install (a shell script in
//! place of `liggghts` or YADE's python): a child that ignores SIGTERM and keeps the output
//! open, a wrapper that leaves such a child behind, stale dumps in a reused run directory, and
//! SIGINT / SIGTERM to bbr-dem during a run. Needs only /bin/sh (and /proc, Linux).

use bbr_dem::engine::liggghts::{self, Liggghts};
use bbr_dem::engine::{Engine, RunOptions};
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

const SCENE: &str = "[lattice]\nnx = 6\nny = 2\nnz = 2\nspacing_m = 0.001\n[material]\n\
                     youngs_modulus_pa = 1e8\n[bond]\nmodel = \"central\"\n[load]\n\
                     total_force_n = 1.0\n";

/// A YADE package that imports (the fake python never runs it).
const FAKE_YADE_LIB: &str = "tests/fixtures/yade/fake_lib/sleeps";

fn model() -> Model {
    Model::from_scene(&Scene::from_toml(SCENE, "test").unwrap()).unwrap()
}

/// An executable shell script `name` in `dir`.
fn script(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{body}")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// A fake engine that starts a child ignoring SIGTERM, which inherits stdout and sleeps 60 s;
/// the wrapper writes its own pid and the child's (`$!`, before it goes on) into the run
/// directory (the working directory). With `wait` the wrapper (ignoring SIGTERM too) waits for
/// the child; without it, the wrapper exits at once. (The child once wrote its own pid: a
/// wrapper that exited at once could be killed with its group before the child had written it.)
fn hanging_engine(dir: &Path, wait: bool) -> PathBuf {
    script(
        dir,
        "fake-engine",
        &format!(
            "trap '' TERM\necho $$ > wrapper.pid\n\
             sh -c 'exec sleep 60' &\n\
             echo $! > child.pid\n\
             echo started\n{}",
            if wait { "wait\n" } else { "exit 0\n" }
        ),
    )
}

/// The live (not zombie) processes of process group `pgid`, read from /proc by this test.
fn live_in_group(pgid: i32) -> Vec<i32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        let rest = &stat[stat.rfind(')').unwrap() + 1..];
        let w: Vec<&str> = rest.split_whitespace().collect();
        if w[0] != "Z" && w[0] != "X" && w[2].parse::<i32>().unwrap() == pgid {
            out.push(pid);
        }
    }
    out
}

/// Whether `pid` is still a live process (a zombie waits only to be reaped: not live).
fn alive(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => {
            let state = stat[stat.rfind(')').unwrap() + 1..]
                .split_whitespace()
                .next();
            !matches!(state, Some("Z") | Some("X"))
        }
        Err(_) => false,
    }
}

fn pid_in(dir: &Path, name: &str) -> i32 {
    std::fs::read_to_string(dir.join(name))
        .unwrap_or_else(|e| panic!("{name} in {}: {e}", dir.display()))
        .trim()
        .parse()
        .unwrap()
}

/// The run directory an error message names.
fn kept_dir(text: &str) -> PathBuf {
    let start = text
        .find("run directory kept: ")
        .unwrap_or_else(|| panic!("no kept run directory in: {text}"))
        + "run directory kept: ".len();
    let end = text[start..]
        .find([')', '\n'])
        .map_or(text.len(), |k| k + start);
    PathBuf::from(&text[start..end])
}

/// Asserts that the fake's wrapper and child, and everything in the wrapper's process group,
/// are gone.
fn assert_all_stopped(run_dir: &Path) {
    let wrapper = pid_in(run_dir, "wrapper.pid");
    let child = pid_in(run_dir, "child.pid");
    // SIGKILL is delivered at once, but the kernel may take a moment to tear a process down.
    let until = Instant::now() + Duration::from_secs(2);
    while (alive(child) || !live_in_group(wrapper).is_empty()) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(!alive(wrapper), "wrapper {wrapper} still runs");
    assert!(!alive(child), "child {child} (ignores SIGTERM) still runs");
    assert_eq!(
        live_in_group(wrapper),
        Vec::<i32>::new(),
        "left in group {wrapper}"
    );
}

fn liggghts_at(exe: &Path) -> Liggghts {
    Liggghts {
        executable: Some(exe.to_path_buf()),
        mpirun: None,
    }
}

/// Runs `engine` on the fake set up in `tmp` with a time limit, in the run directory
/// `tmp/run`; returns the error message and the seconds it took to come back.
fn failed_run(engine: &dyn Engine, tmp: &Path, time_limit_s: f64) -> (String, f64) {
    let opts = RunOptions {
        time_limit_s,
        run_dir: Some(tmp.join("run")),
        ..Default::default()
    };
    let start = Instant::now();
    let e = engine.run(&model(), &opts).unwrap_err();
    (e.to_string(), start.elapsed().as_secs_f64())
}

#[test]
fn a_child_ignoring_sigterm_does_not_hold_the_run_past_its_time_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = hanging_engine(tmp.path(), true);
    let (msg, took) = failed_run(&liggghts_at(&exe), tmp.path(), 1.0);
    assert!(msg.contains("time limit of 1 s reached"), "{msg}");
    // 1 s limit, 2 s between SIGTERM and SIGKILL: the child's 60 s sleep plays no part.
    assert!(took < 6.0, "returned after {took:.1} s: {msg}");
    assert_eq!(kept_dir(&msg), tmp.path().join("run"), "{msg}");
    assert_all_stopped(&tmp.path().join("run"));
}

#[test]
fn a_wrapper_that_leaves_a_child_behind_returns_at_once_and_the_child_is_killed() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = hanging_engine(tmp.path(), false);
    let (msg, took) = failed_run(&liggghts_at(&exe), tmp.path(), 30.0);
    // The wrapper printed no screen of a LIGGGHTS run: refused, not waited for.
    assert!(
        msg.contains("did not finish") || msg.contains("wrote no"),
        "{msg}"
    );
    assert!(took < 5.0, "returned after {took:.1} s: {msg}");
    assert_all_stopped(&tmp.path().join("run"));
}

#[test]
fn yade_driver_with_a_child_ignoring_sigterm_is_stopped_at_its_time_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let engine = bbr_dem::engine::yade::Yade {
        python: hanging_engine(tmp.path(), true),
        lib_dir: Path::new(env!("CARGO_MANIFEST_DIR")).join(FAKE_YADE_LIB),
    };
    let (msg, took) = failed_run(&engine, tmp.path(), 1.0);
    assert!(msg.contains("time limit of 1 s"), "{msg}");
    assert!(took < 6.0, "returned after {took:.1} s: {msg}");
    assert_eq!(kept_dir(&msg), tmp.path().join("run"), "{msg}");
    assert_all_stopped(&tmp.path().join("run"));
}

/// Dumps of the undeformed beam with zero bond forces, in the formats the deck writes: a
/// complete, readable result that this run did not compute.
fn write_dumps(dir: &Path, m: &Model) {
    let mut pos = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS mm mm mm\n0 1\n0 1\n0 1\n\
         ITEM: ATOMS id x y z\n",
        m.particles.len()
    );
    for (k, p) in m.particles.iter().enumerate() {
        let [x, y, z] = p.position_m;
        pos += &format!("{} {x:?} {y:?} {z:?}\n", k + 1);
    }
    std::fs::write(dir.join(liggghts::POSITIONS_FILE), pos).unwrap();
    let types = liggghts::Types::of(m);
    let mut bonds = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n{}\nITEM: BOX BOUNDS mm mm mm\n0 1\n0 1\n0 1\n\
         ITEM: ENTRIES c_b[1] c_b[2] c_b[3] c_d[1] c_d[2]\n",
        m.bonds.len()
    );
    for (k, b) in m.bonds.iter().enumerate() {
        let (pi, pj) = (m.particles[b.i].position_m, m.particles[b.j].position_m);
        let d: f64 = (0..3).map(|a| (pj[a] - pi[a]).powi(2)).sum::<f64>().sqrt();
        bonds += &format!(
            "{} {} {} {d:?} 0\n",
            b.i + 1,
            b.j + 1,
            types.bond_type[k] + 1
        );
    }
    std::fs::write(dir.join(liggghts::BONDS_FILE), bonds).unwrap();
}

/// A fake LIGGGHTS whose screen says it read the beam, converged and reached the deck's end,
/// running `extra` (shell) in the run directory; it writes no dumps of its own.
fn converging_engine(dir: &Path, m: &Model, extra: &str) -> PathBuf {
    script(
        dir,
        "fake-liggghts",
        &format!(
            "echo 'LIGGGHTS (Version fake)'\necho '  {} atoms'\necho '  {} bonds'\n\
             echo 'BBR-CHUNK 100 1e-4 1e-9 1e-12'\necho 'BBR-CHUNK 200 1e-4 1e-9 1e-12'\n\
             echo 'BBR-DONE converged 200'\n{extra}\necho 'BBR-END'\n",
            m.particles.len(),
            m.bonds.len()
        ),
    )
}

#[test]
fn stale_dumps_in_a_reused_run_directory_are_not_read_as_this_runs_result() {
    let m = model();
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    write_dumps(&run, &m);
    let exe = converging_engine(tmp.path(), &m, "");
    let opts = RunOptions {
        run_dir: Some(run.clone()),
        ..Default::default()
    };
    let e = liggghts_at(&exe).run(&m, &opts).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("wrote no positions.dump"), "{msg}");
    assert_eq!(kept_dir(&msg), run, "{msg}");
}

#[test]
fn dumps_older_than_the_run_are_refused() {
    let m = model();
    let tmp = tempfile::tempdir().unwrap();
    let stash = tmp.path().join("stash");
    std::fs::create_dir_all(&stash).unwrap();
    write_dumps(&stash, &m);
    // An hour old, as if another run had written them; the fake copies them keeping the time.
    let old = SystemTime::now() - Duration::from_secs(3600);
    for f in [liggghts::POSITIONS_FILE, liggghts::BONDS_FILE] {
        let file = std::fs::File::options()
            .write(true)
            .open(stash.join(f))
            .unwrap();
        file.set_modified(old).unwrap();
    }
    let exe = converging_engine(
        tmp.path(),
        &m,
        &format!("cp -p {}/*.dump .", stash.display()),
    );
    let opts = RunOptions {
        run_dir: Some(tmp.path().join("run")),
        ..Default::default()
    };
    let e = liggghts_at(&exe).run(&m, &opts).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("was not written by this run"), "{msg}");
    // The same dumps written fresh are read: the refusal is about their age, nothing else.
    let exe = converging_engine(tmp.path(), &m, &format!("cp {}/*.dump .", stash.display()));
    let r = liggghts_at(&exe).run(&m, &opts).unwrap();
    assert!(r.displacement_m.iter().all(|u| *u == [0.0; 3]));
}

/// Starts `bbr-dem run` on a fake engine that hangs, sends `signal` once the fake's child runs,
/// and returns (exit code, stderr, the run directory the fake ran in).
fn interrupted_run(engine: &str, signal: i32) -> (Option<i32>, String, PathBuf) {
    let tmp = tempfile::tempdir().unwrap().keep();
    let exe = hanging_engine(&tmp, true);
    let scene = tmp.join("beam.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let runs = tmp.join("tmp");
    std::fs::create_dir_all(&runs).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bbr-dem"));
    cmd.arg("run")
        .arg(&scene)
        .args([
            "--engine",
            engine,
            "--no-fields",
            "--time-limit",
            "120",
            "--out",
        ])
        .arg(tmp.join("out"))
        .env("TMPDIR", &runs)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if engine == "liggghts" {
        cmd.env(liggghts::EXECUTABLE_ENV, &exe);
    } else {
        let lib = Path::new(env!("CARGO_MANIFEST_DIR")).join(FAKE_YADE_LIB);
        cmd.env(bbr_dem::engine::yade::PYTHON_ENV, &exe)
            .env(bbr_dem::engine::yade::LIB_ENV, lib);
    }
    let mut child = cmd.spawn().unwrap();
    // Wait until the fake's child runs in a run directory under TMPDIR.
    let until = Instant::now() + Duration::from_secs(60);
    let run_dir = loop {
        let found = std::fs::read_dir(&runs)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .find(|p| p.join("child.pid").is_file() && p.join("wrapper.pid").is_file());
        if let Some(d) = found {
            break d;
        }
        assert!(Instant::now() < until, "the fake engine never started");
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(100));
    // SAFETY: kill on our own child's pid.
    unsafe {
        libc::kill(child.id() as i32, signal);
    }
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(15) {
            let _ = child.kill();
            panic!("bbr-dem did not end within 15 s of the signal");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    (status.code(), err, run_dir)
}

#[test]
fn sigint_during_a_liggghts_run_stops_its_group_and_names_the_kept_run_directory() {
    let (code, err, run_dir) = interrupted_run("liggghts", libc::SIGINT);
    assert_eq!(code, Some(128 + libc::SIGINT), "{err}");
    assert!(err.contains("interrupted by SIGINT"), "{err}");
    assert_eq!(kept_dir(&err), run_dir, "{err}");
    assert!(run_dir.join(liggghts::DECK_FILE).is_file());
    assert_all_stopped(&run_dir);
    // The run directory sits in <test dir>/tmp/: remove the whole test dir.
    std::fs::remove_dir_all(run_dir.parent().unwrap().parent().unwrap()).unwrap();
}

#[test]
fn sigterm_during_a_yade_run_stops_its_group_and_names_the_kept_run_directory() {
    let (code, err, run_dir) = interrupted_run("yade", libc::SIGTERM);
    assert_eq!(code, Some(128 + libc::SIGTERM), "{err}");
    assert!(err.contains("interrupted by SIGTERM"), "{err}");
    assert_eq!(kept_dir(&err), run_dir, "{err}");
    assert!(run_dir.join("balls.csv").is_file());
    assert_all_stopped(&run_dir);
    // The run directory sits in <test dir>/tmp/: remove the whole test dir.
    std::fs::remove_dir_all(run_dir.parent().unwrap().parent().unwrap()).unwrap();
}

// ---- every executable absolute; each run its own TMPDIR ------------------------------------------

fn fixtures(code: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(code)
}

/// Copies `files` of tests/fixtures/`code` into `dir` (the fakes find their data beside them).
fn copy_fixtures(code: &str, files: &[&str], dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    for f in files {
        let to = dir.join(f);
        std::fs::copy(fixtures(code).join(f), &to).unwrap();
    }
}

/// `bbr-dem run SCENE --engine ENGINE` in `cwd` with `env`; (exit code, stderr).
fn run_in(cwd: &Path, scene: &Path, engine: &str, env: &[(&str, &str)]) -> (i32, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bbr-dem"));
    cmd.current_dir(cwd)
        .arg("run")
        .arg(scene)
        .args(["--engine", engine, "--no-fields", "--out", "out"])
        .stdout(Stdio::null());
    if engine == "yade" {
        // The hand-written three-ball fixture is one ball wide: it has no first mode (it turns
        // about its axis) to time the parallel bond's default load ramp by.
        cmd.args(["--set", "ramp_periods=0"]);
    }
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The fake LIGGGHTS or LAMMPS that replays the stored run of tiny.toml, copied into
/// `tmp/fakebin` as `name`; returns the scene.
fn replaying_fake(code: &str, script: &str, name: &str, tmp: &Path) -> PathBuf {
    let bin = tmp.join("fakebin");
    copy_fixtures(
        code,
        &["tiny.screen.txt", "tiny.positions.dump", "tiny.bonds.dump"],
        &bin,
    );
    std::fs::copy(fixtures(code).join(script), bin.join(name)).unwrap();
    fixtures(code).join("tiny.toml")
}

#[test]
fn a_relative_engine_path_is_resolved_where_it_is_given() {
    // Issue 32: the path was checked against the working directory, then run from the run
    // directory, where it does not resolve (LIGGGHTS and LAMMPS exited 127 from stdbuf).
    let tmp = tempfile::tempdir().unwrap();
    let scene = replaying_fake("liggghts", "fake_liggghts_ok.sh", "liggghts", tmp.path());
    let (code, err) = run_in(
        tmp.path(),
        &scene,
        "liggghts",
        &[(liggghts::EXECUTABLE_ENV, "fakebin/liggghts")],
    );
    assert_eq!(code, 0, "{err}");
    assert!(tmp.path().join("out/result.json").is_file(), "{err}");

    let tmp = tempfile::tempdir().unwrap();
    let scene = replaying_fake("lammps", "fake_lmp_ok.sh", "lmp", tmp.path());
    let (code, err) = run_in(
        tmp.path(),
        &scene,
        "lammps",
        &[(bbr_dem::engine::lammps::EXECUTABLE_ENV, "fakebin/lmp")],
    );
    assert_eq!(code, 0, "{err}");
}

#[test]
fn a_relative_path_entry_finds_an_engine_that_then_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = replaying_fake("liggghts", "fake_liggghts_ok.sh", "liggghts", tmp.path());
    let path = format!("fakebin:{}", std::env::var("PATH").unwrap_or_default());
    let (code, err) = run_in(tmp.path(), &scene, "liggghts", &[("PATH", &path)]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn relative_yade_and_esys_paths_are_resolved_where_they_are_given() {
    // YADE: a relative interpreter and library ("cannot start ... (YADE is not installed)").
    let tmp = tempfile::tempdir().unwrap();
    let bin = tmp.path().join("fakebin");
    copy_fixtures("yade", &["fake_python_ok"], &bin);
    copy_fixtures(
        "yade/three_balls",
        &["status.json", "displacements.csv", "bond_forces.csv"],
        &bin.join("three_balls"),
    );
    copy_fixtures(
        "yade/fake_lib/sleeps/yade",
        &["__init__.py"],
        &tmp.path().join("lib/yade"),
    );
    let scene = fixtures("yade/three_balls").join("scene.toml");
    let (code, err) = run_in(
        tmp.path(),
        &scene,
        "yade",
        &[
            (bbr_dem::engine::yade::PYTHON_ENV, "fakebin/fake_python_ok"),
            (bbr_dem::engine::yade::LIB_ENV, "lib"),
        ],
    );
    assert_eq!(code, 0, "{err}");
    // ESyS: relative esysparticle and mpirun (it ended "exit status 132 (killed or crashed)").
    let tmp = tempfile::tempdir().unwrap();
    copy_fixtures(
        "esys",
        &["fake_esysparticle", "fake_mpirun"],
        &tmp.path().join("fakebin"),
    );
    let (code, err) = run_in(
        tmp.path(),
        &scene,
        "esys",
        &[
            (
                bbr_dem::engine::esys::EXECUTABLE_ENV,
                "fakebin/fake_esysparticle",
            ),
            (bbr_dem::engine::esys::MPIRUN_ENV, "fakebin/fake_mpirun"),
            ("BBR_FAKE_ESYS_MODE", "ok"),
        ],
    );
    assert_eq!(code, 0, "{err}");
}

#[test]
fn a_killed_mpirun_leaves_its_session_directory_in_the_run_directory() {
    // Open MPI puts its session directory under $TMPDIR (ompi.HOST.UID/pid.N) and leaves it when
    // killed. A fake mpirun does the same, then hangs past the time limit.
    let tmp = tempfile::tempdir().unwrap();
    let mpirun = script(
        tmp.path(),
        "fake-mpirun",
        "echo \"$TMPDIR\" > tmpdir.txt\nmkdir -p \"$TMPDIR/ompi.fake.0/pid.$$\"\nexec sleep 60\n",
    );
    let engine = Liggghts {
        executable: Some(hanging_engine(tmp.path(), true)),
        mpirun: Some(mpirun),
    };
    let opts = RunOptions {
        time_limit_s: 1.0,
        mpi_ranks: 2,
        run_dir: Some(tmp.path().join("run")),
        ..Default::default()
    };
    let msg = engine.run(&model(), &opts).unwrap_err().to_string();
    assert!(msg.contains("time limit of 1 s reached"), "{msg}");
    let run = tmp.path().join("run");
    let tmpdir = PathBuf::from(
        std::fs::read_to_string(run.join("tmpdir.txt"))
            .unwrap()
            .trim(),
    );
    // Its own TMPDIR, absolute, inside the kept run directory: the session directory went there.
    assert_eq!(tmpdir, run.join("tmp"));
    let sessions: Vec<_> = std::fs::read_dir(tmpdir.join("ompi.fake.0"))
        .unwrap()
        .flatten()
        .collect();
    assert_eq!(sessions.len(), 1, "{sessions:?}");
}
