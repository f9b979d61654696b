//! Hostile input, one case per class of issue 20: what a verification tool must refuse, mark or
//! report instead of answering PASS or exiting 0. Every case is small (a beam of a few dozen
//! balls); the whole file runs in seconds.
//!
//! Expected values are derived, not read back: an unconverged run is one stopped long before the
//! step count its damping needs; a one-layer beam has no two layers; a constant curve has no
//! variance; a suite of one engine has no engine pair; one shard of three lacks two thirds of the
//! cases; a relative residual is the same at any load scale (the problem is linear in the load).

use bbr_dem::crosscheck::{self, suite::Suite, CrosscheckOptions, Report};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("bbr-dem runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A beam of nx x ny x nz balls of 1 mm, central bonds, `load` N.
fn scene_text(name: &str, n: [usize; 3], load: &str) -> String {
    format!(
        "name = {name:?}\n[lattice]\nnx = {}\nny = {}\nnz = {}\nspacing_m = 0.001\n\
         [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\nmodel = \"central\"\n\
         [load]\ntotal_force_n = {load}\n",
        n[0], n[1], n[2]
    )
}

fn write_scene(dir: &Path, file: &str, name: &str, n: [usize; 3], load: &str) -> PathBuf {
    let p = dir.join(file);
    std::fs::write(&p, scene_text(name, n, load)).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Every null in a JSON document, by its path (a NaN is written as null).
fn nulls(v: &Value, at: &str, out: &mut Vec<String>) {
    match v {
        Value::Null => out.push(at.to_string()),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(k, x)| nulls(x, &format!("{at}[{k}]"), out)),
        Value::Object(o) => o
            .iter()
            .for_each(|(k, x)| nulls(x, &format!("{at}.{k}"), out)),
        _ => {}
    }
}

// ---- Silent wrong answers -------------------------------------------------------------------

/// A run stopped by max_steps, by the time limit or with no damping has no static answer: it is
/// written and marked, and exits 3 unless the user accepts it.
#[test]
fn an_unconverged_run_is_marked_and_exits_non_zero() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "b.toml", "b", [12, 2, 3], "0.1");
    // FIRE 2.0 needs hundreds of steps on this beam (its lowest mode spans ~12 balls), so 7
    // steps cannot reach the 1e-7 residual; no damping never converges; a 1 ns limit stops at
    // the first check.
    for extra in [
        &["--set", "max_steps=7"][..],
        &["--set", "damping=none", "--set", "max_steps=300"][..],
        &["--time-limit", "1e-9"][..],
    ] {
        let out = dir.path().join("out");
        let mut args = vec![
            "run",
            s(&scene),
            "--engine",
            "native-explicit",
            "--no-fields",
        ];
        args.extend_from_slice(extra);
        args.extend(["--out", s(&out)]);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(3), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("NOT CONVERGED"), "{}", stderr(&o));
        let r = json(&out.join("result.json"));
        assert_eq!(r["convergence"]["converged"], false);
        assert!(r["verdict"].as_str().unwrap().starts_with("NOT converged"));
        // Accepted on request, still marked.
        args.push("--accept-unconverged");
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert_eq!(
            json(&out.join("result.json"))["convergence"]["converged"],
            false
        );
    }
}

/// The effective load (scene load x --load-scale) is bounded where the scene's own load is, and
/// both a tiny and a huge one are refused with the field named.
#[test]
fn an_effective_load_out_of_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let good = write_scene(dir.path(), "g.toml", "g", [12, 2, 2], "0.1");
    let tiny = write_scene(dir.path(), "t.toml", "t", [12, 2, 2], "1e-300");
    let out = dir.path().join("out");
    for (scene, scale) in [(&good, "1e300"), (&good, "1e-12"), (&tiny, "1")] {
        let o = run(&["run", s(scene), "--load-scale", scale, "--out", s(&out)]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("load.total_force_n x load_scale"),
            "{}",
            stderr(&o)
        );
        assert!(!out.join("result.json").exists());
    }
}

/// The relative residual is scale-free: the exact solve of a linear problem at 1e-200 of the
/// load has the same relative residual as at the load itself (not 0, not NaN); the explicit
/// engine refuses a load whose square underflows instead of "converging after 0 steps".
#[test]
fn residuals_do_not_underflow() {
    let s1 =
        bbr_dem::model::spec::Scene::from_toml(&scene_text("r", [12, 2, 3], "0.1"), "r").unwrap();
    let m1 = bbr_dem::model::Model::from_scene(&s1).unwrap();
    let m2 = m1.with_load_scale(1e-200);
    let res = |m: &bbr_dem::model::Model| {
        let r = bbr_dem::solver::implicit::solve(m).unwrap();
        bbr_dem::model::law::relative_residual(m, r.rotation_rad.is_some(), &r.bond_forces)
    };
    let (a, b) = (res(&m1), res(&m2));
    assert!(
        a.is_finite() && b.is_finite() && a < 1e-8 && b < 1e-8,
        "{a} {b}"
    );
    assert!(
        b > 0.0 || a == 0.0,
        "underflow: {a} at 1 x, {b} at 1e-200 x"
    );
    let e = bbr_dem::engine::run(
        &bbr_dem::engine::native::Explicit,
        &m1.with_load_scale(1e-300),
        &bbr_dem::engine::RunOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("residual"), "{e}");
}

/// A one-layer beam has no top and bottom layer: the stress comparisons say why, and
/// result.json holds no null (a NaN) anywhere.
#[test]
fn a_degenerate_measure_says_why_it_is_not_defined() {
    let dir = tempfile::tempdir().unwrap();
    // Parallel bonds: a one-layer beam of central springs is a mechanism (refused as such).
    let scene = dir.path().join("one.toml");
    std::fs::write(
        &scene,
        scene_text("one", [12, 2, 1], "0.01").replace(
            "model = \"central\"",
            "model = \"parallel-bond\"\nalpha = 1.0941",
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = run(&["run", s(&scene), "--no-fields", "--out", s(&out)]);
    assert!(o.status.code().is_some(), "{}", stderr(&o));
    if o.status.code() == Some(2) {
        // Refused with the reason is the other accepted outcome.
        assert!(stderr(&o).contains("nz"), "{}", stderr(&o));
        return;
    }
    let r = json(&out.join("result.json"));
    let mut found = Vec::new();
    nulls(&r, "", &mut found);
    // A direct solve takes no steps: that null is documented, not a measure.
    found.retain(|p| p != ".convergence.steps");
    assert!(found.is_empty(), "nulls in result.json: {found:?}");
    let why = r["errors"]["sigma11_top_vs_eq8_discrete"]["not_defined"]
        .as_str()
        .unwrap_or_else(|| panic!("{}", r["errors"]));
    assert!(why.contains("nz = 1"), "{why}");
}

/// A constant stiffness curve has nothing to fit (R^2 would be -inf); a NaN start time is no
/// time. Both are refused naming the field.
#[test]
fn a_fit_with_nothing_to_fit_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("flat.csv");
    let mut text = String::from("Time (s),Stiffness (MPa)\n");
    for k in 1..=40 {
        text += &format!("{},250\n", k as f64 * 0.5);
    }
    std::fs::write(&csv, text).unwrap();
    let out = dir.path().join("out");
    let o = run(&["fit", s(&csv), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("`stiffness`"), "{}", stderr(&o));
    let o = run(&[
        "fit",
        "compare/data/bbr_synthetic_gm5.csv",
        "--from-time",
        "nan",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--from-time"), "{}", stderr(&o));
    assert!(!out.exists());
}

const CASE: &str = r#"
[[case]]
id = "ID"
scene = "b.toml"
engines = ENGINES
regime = "linear"
load_scale = 1e-3
TOL
"#;

fn suite_text(cases: &[(&str, &str, &str)]) -> String {
    let mut t = String::from("name = \"hostile\"\n");
    for (id, engines, tol) in cases {
        t += &CASE
            .replace("ID", id)
            .replace("ENGINES", engines)
            .replace("TOL", tol);
    }
    t
}

/// A suite must check what it says: a tolerance on a case of exact solves only, an engine
/// twice, and a case held to nothing are refused with the field named. One stepping engine alone
/// is a check: it is held to its reference (native-implicit in the linear regime), which the case
/// runs without naming it, to a derived tolerance when it types none.
#[test]
fn a_suite_that_compares_nothing_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    write_scene(dir.path(), "b.toml", "b", [12, 2, 2], "0.1");
    let tol = "tolerance = { deflection = 1e-5 }";
    for engines in [
        r#"["native-explicit"]"#,
        r#"["native-implicit", "native-explicit"]"#,
    ] {
        for t in [tol, ""] {
            let text = suite_text(&[("a", engines, t)]);
            let s = Suite::from_toml(&text, "s.toml", dir.path());
            assert!(s.is_ok(), "{engines} {t}: {:?}", s.err());
        }
    }
    for (engines, t, field) in [
        (r#"["native-implicit"]"#, tol, "case[0].tolerance"),
        (
            r#"["native-explicit", "native-explicit"]"#,
            tol,
            "case[0].engines",
        ),
        (r#"["native-implicit"]"#, "", "case[0].engines"),
    ] {
        let text = suite_text(&[("a", engines, t)]);
        let e = Suite::from_toml(&text, "s.toml", dir.path()).unwrap_err();
        assert_eq!(e.field(), Some(field), "{engines} {t}: {e}");
    }
}

/// `crosscheck merge` joins shards only when they add up to the suite: one shard of three, a
/// shard twice, or shards of another suite file are refused; all three merge and pass.
#[test]
fn a_merge_must_add_up_to_the_suite() {
    let dir = tempfile::tempdir().unwrap();
    write_scene(dir.path(), "b.toml", "b", [12, 2, 2], "0.1");
    // Native-implicit against Euler-Bernoulli with room (the theory rows are not what is tested
    // here; the merge is).
    let th = "theory = { euler_bernoulli = 5.0 }";
    let ids = ["c1", "c2", "c3"];
    let cases: Vec<(&str, &str, &str)> = ids
        .iter()
        .map(|id| (*id, r#"["native-implicit"]"#, th))
        .collect();
    let suite = Suite::from_toml(&suite_text(&cases), "s.toml", dir.path()).unwrap();
    let shard = |i: usize| -> Report {
        let out = dir.path().join(format!("shard{i}"));
        crosscheck::run_suite(
            &suite,
            &CrosscheckOptions {
                out: out.clone(),
                final_out: out,
                jobs: 1,
                shard: Some((i, 3)),
                keep: false,
                progress: false,
            },
        )
        .unwrap()
    };
    let parts: Vec<Report> = (1..=3).map(shard).collect();
    assert!(parts.iter().all(|p| p.cases.len() == 1));
    let e = Report::merge(vec![parts[0].clone()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2/3") && e.contains("3/3") && e.contains("c2"),
        "{e}"
    );
    let e = Report::merge(vec![parts[0].clone(), parts[0].clone(), parts[1].clone()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("twice"), "{e}");
    let other = Suite::from_toml(
        &suite_text(&cases).replace("5.0", "4.0"),
        "s.toml",
        dir.path(),
    )
    .unwrap();
    assert_ne!(other.hash, suite.hash);
    let mut foreign = parts[2].clone();
    foreign.suite_hash = other.hash.clone();
    let e = Report::merge(vec![parts[0].clone(), parts[1].clone(), foreign])
        .unwrap_err()
        .to_string();
    assert!(e.contains("different suite"), "{e}");
    let whole = Report::merge(parts.clone()).unwrap();
    let got: Vec<&str> = whole.cases.iter().map(|c| c.case.id.as_str()).collect();
    assert_eq!(got, ids);
    assert!(whole.passed);
    // A report whose rows are all informational checked nothing and does not pass.
    let mut info_only = whole.clone();
    for r in info_only.cases.iter_mut().flat_map(|c| c.rows.iter_mut()) {
        r.verdict = crosscheck::compare::Verdict::Info;
    }
    info_only.refresh_verdict();
    assert!(!info_only.passed);
}

/// A scene name with a line break stays on the VTK title line.
#[test]
fn a_name_with_a_newline_keeps_the_vtk_header_whole() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(
        dir.path(),
        "n.toml",
        "beam\nPOINTS 1 double\r",
        [12, 2, 2],
        "0.1",
    );
    let out = dir.path().join("out");
    let o = run(&["run", s(&scene), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let vtk = std::fs::read_to_string(out.join("beam.vtk")).unwrap();
    let lines: Vec<&str> = vtk.lines().take(4).collect();
    assert_eq!(lines[0], "# vtk DataFile Version 3.0");
    assert!(
        lines[1].starts_with("bbr-dem beam POINTS 1 double"),
        "{lines:?}"
    );
    assert_eq!(lines[2], "ASCII");
    assert_eq!(lines[3], "DATASET POLYDATA");
}

// ---- Results lost or mixed ------------------------------------------------------------------

/// --out is checked before the scene is even read: an existing file and a directory of foreign
/// files are refused at once, naming --out.
#[test]
fn a_bad_out_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("file");
    std::fs::write(&file, "mine").unwrap();
    let foreign = dir.path().join("thesis");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("chapter1.tex"), "mine").unwrap();
    for out in [&file, &foreign] {
        // The scene does not exist: an error about --out proves the check came first.
        let o = run(&["run", "no-such-scene.toml", "--out", s(out)]);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("--out"), "{}", stderr(&o));
    }
    assert!(
        stderr(&run(&["run", "no-such-scene.toml", "--out", s(&foreign)])).contains("chapter1.tex")
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
    assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1);
}

/// A re-run into the same --out leaves only its own files.
#[test]
fn a_rerun_leaves_no_file_of_the_earlier_run() {
    let dir = tempfile::tempdir().unwrap();
    let a = write_scene(dir.path(), "a.toml", "a", [12, 2, 2], "0.1");
    let out = dir.path().join("out");
    assert!(run(&["run", s(&a), "--out", s(&out)]).status.success());
    assert!(out.join("beam.vtk").exists());
    let o = run(&["run", s(&a), "--no-fields", "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("replaced the earlier run"),
        "{}",
        stderr(&o)
    );
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, [".bbr-dem-run", "result.json"]);
}

/// Every file a command writes lands under --out: a whole cross-check and a speed-error study
/// (whose cases are child runs) leave nothing else beside their inputs.
#[test]
fn nothing_is_written_outside_out() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_scene(d, "b.toml", "b", [12, 2, 2], "0.1");
    let suite = d.join("s.toml");
    std::fs::write(
        &suite,
        suite_text(&[(
            "c",
            r#"["native-implicit", "native-explicit"]"#,
            "tolerance = { deflection = 1e-3 }",
        )]),
    )
    .unwrap();
    let study = d.join("study.toml");
    std::fs::write(
        &study,
        "[[family]]\nid = \"beam\"\nload_scale = 1e-3\nresolutions = [ { radius_mm = 0.5, scene = \"b.toml\" } ]\n\
         [[case]]\nfamily = \"beam\"\nengine = \"native-implicit\"\n",
    )
    .unwrap();
    let before: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    let o = run(&["crosscheck", s(&suite), "--out", s(&d.join("xc"))]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run(&["study", "speed-error", s(&study), "--out", s(&d.join("se"))]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let mut after: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !before.iter().any(|b| b.to_string_lossy() == *n))
        .collect();
    after.sort();
    assert_eq!(after, ["se", "xc"]);
    // And the family id that once named a file outside --out is refused.
    let bad = std::fs::read_to_string(&study)
        .unwrap()
        .replace("\"beam\"", "\"x/../../NAME\"");
    let e = bbr_dem::study::suite::Suite::from_toml(&bad, "study.toml", d).unwrap_err();
    assert_eq!(e.field(), Some("family[0].id"), "{e}");
}

// ---- Hangs and unclear errors ---------------------------------------------------------------

/// Counts out of range, negative ones included, get the range and the flag, not clap's
/// "unexpected argument '-1'".
#[test]
fn counts_out_of_range_name_the_flag_and_range() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "b.toml", "b", [12, 2, 2], "0.1");
    let out = dir.path().join("out");
    for args in [
        vec!["--threads", "10000", "run", s(&scene), "--out", s(&out)],
        vec!["--threads", "-1", "run", s(&scene), "--out", s(&out)],
        vec!["run", s(&scene), "--mpi", "-1", "--out", s(&out)],
        vec!["crosscheck", "s.toml", "--jobs", "-1", "--out", s(&out)],
    ] {
        let o = run(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.contains("out of range") && e.contains("<="),
            "{args:?}: {e}"
        );
        assert!(!e.contains("unexpected argument"), "{e}");
    }
    let o = run(&["crosscheck", "s.toml", "--shard", "-1/3", "--out", s(&out)]);
    assert!(stderr(&o).contains("--shard"), "{}", stderr(&o));
    assert!(!out.exists());
}

/// `--set` on an engine without settings says it takes none.
#[test]
fn a_setting_for_an_engine_without_settings_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "b.toml", "b", [12, 2, 2], "0.1");
    let o = run(&[
        "run",
        s(&scene),
        "--set",
        "tolerance=1e-9",
        "--out",
        s(&dir.path().join("out")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("takes no settings") && !e.contains("(accepted: )"),
        "{e}"
    );
}

/// Every model the parser accepts fits (the largest ones had no start), and a long record is
/// thinned for the search but measured on every row. The data are the Table 2 Generalized
/// Maxwell set itself (no noise), so the gm5 fit must reproduce it: R^2 = 1 to 1e-6.
#[test]
fn every_accepted_fit_model_fits_and_long_records_are_thinned() {
    use bbr_dem::bbr::fit::{fit, FitModel, FitOptions, MAX_FIT_POINTS};
    let material = bbr_dem::bbr::viscoelastic::presets::by_name("gm5")
        .unwrap()
        .model;
    let long: Vec<f64> = (1..=20_000).map(|k| 0.012 * k as f64).collect();
    let s: Vec<f64> = long.iter().map(|&t| material.bbr_stiffness_pa(t)).collect();
    let f = fit(
        &long,
        &s,
        FitModel::parse("gm5").unwrap(),
        &FitOptions::default(),
    )
    .unwrap();
    assert_eq!(f.points, 20_000);
    assert!(f.fitted_points <= MAX_FIT_POINTS, "{}", f.fitted_points);
    assert!(f.r_squared > 1.0 - 1e-6, "R^2 = {}", f.r_squared);
    let short: Vec<f64> = (1..=60).map(|k| 4.0 * k as f64).collect();
    let s: Vec<f64> = short
        .iter()
        .map(|&t| material.bbr_stiffness_pa(t))
        .collect();
    // The largest models contain the small ones (extra elements can vanish), so each fits at
    // least as well as the smallest of its family, up to the search's tolerance.
    for (small, large) in [("gm5", "gm21"), ("kelvin6", "kelvin22")] {
        let r2 = |name: &str| {
            fit(
                &short,
                &s,
                FitModel::parse(name).unwrap(),
                &FitOptions::default(),
            )
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .r_squared
        };
        let (a, b) = (r2(small), r2(large));
        assert!(b >= a - 1e-4, "{large}: R^2 = {b} below {small}'s {a}");
    }
}

#[test]
fn an_unknown_engine_is_refused_with_the_registered_names() {
    let o = run(&["run", "compare/scenes/paper.toml", "--engine", "pfc"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("'--engine <ENGINE>'"), "{e}");
    for name in bbr_dem::engine::ENGINE_NAMES {
        assert!(e.contains(name), "{name} missing from: {e}");
    }
    let help = String::from_utf8_lossy(&run(&["run", "--help"]).stdout).into_owned();
    for name in bbr_dem::engine::ENGINE_NAMES {
        assert!(
            help.contains(name),
            "{name} missing from run --help: {help}"
        );
    }
}

// ---- Issue 32: limits, stopped runs, a static failure run, messages -------------------------

/// The hidden siblings an `--out` named `out` has in `dir`: staging and set-aside copies.
fn siblings(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".out."))
        .collect();
    v.sort();
    v
}

/// Runs `cmd` with its address space limited to `bytes` (`ulimit -v`), as a user's shell would.
fn with_address_space_limit(cmd: &mut Command, bytes: u64) -> Output {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure only calls setrlimit, which is async-signal-safe, on its own struct.
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit {
                rlim_cur: bytes,
                rlim_max: bytes,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.output().expect("bbr-dem runs")
}

/// Under `ulimit -v` a scene whose Model cannot fit in the address space left is refused before
/// anything is allocated, naming the limit: not `memory allocation of ... failed` and an abort.
/// The Model of 1000 x 100 x 50 balls with face diagonals holds 5e6 particles (72 B) and 4.4e7
/// bonds (64 B each, and the lattice's 24-byte pair list beside them while it is built): about
/// 4.5 GB, more than the 3 GB the limit allows.
#[test]
fn a_scene_beyond_the_address_space_limit_is_refused_naming_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "big.toml", "big", [1000, 100, 50], "0.98");
    let out = dir.path().join("out");
    let started = std::time::Instant::now();
    let o = with_address_space_limit(
        bin().args(["run", s(&scene), "--no-fields", "--out", s(&out)]),
        3_000_000 * 1024,
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("ulimit -v") && e.contains("lattice.nx") && e.contains("GB"),
        "{e}"
    );
    assert!(!e.contains("memory allocation"), "{e}");
    assert!(
        started.elapsed().as_secs_f64() < 30.0,
        "refused only after work"
    );
    assert!(
        siblings(dir.path()).is_empty(),
        "{:?}",
        siblings(dir.path())
    );
}

/// A run stopped by SIGINT (native-explicit: no outside process, so the signal once had its
/// default action) removes its staging directory and says so; the earlier run in --out stays.
#[test]
fn an_interrupted_native_run_leaves_no_staging_directory() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "b.toml", "b", [40, 4, 4], "0.1");
    let out = dir.path().join("out");
    assert!(run(&["run", s(&scene), "--no-fields", "--out", s(&out)])
        .status
        .success());
    // Undamped, it never converges: it runs until the signal.
    let child = bin()
        .args([
            "run",
            s(&scene),
            "--engine",
            "native-explicit",
            "--no-fields",
        ])
        .args(["--set", "damping=none", "--set", "max_steps=1000000000"])
        .args(["--out", s(&out)])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let until = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while siblings(dir.path()).is_empty() {
        assert!(std::time::Instant::now() < until, "no staging directory");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    // SAFETY: kill on our own child's pid.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(128 + libc::SIGINT), "{e}");
    assert!(e.contains("removed the unfinished output"), "{e}");
    assert!(
        siblings(dir.path()).is_empty(),
        "{:?}",
        siblings(dir.path())
    );
    assert!(out.join("result.json").is_file(), "the earlier run is gone");
}

/// SIGTERM during an outside run (a fake LIGGGHTS that hangs): the engine's run directory is
/// kept and named, the staging directory of --out is removed.
#[test]
fn an_interrupted_outside_run_keeps_its_run_directory_and_removes_the_staging() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "b.toml", "b", [6, 2, 2], "0.1");
    let exe = dir.path().join("fake-liggghts");
    std::fs::write(
        &exe,
        "#!/bin/sh\necho started > started.txt\nexec sleep 60\n",
    )
    .unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let runs = dir.path().join("tmp");
    std::fs::create_dir(&runs).unwrap();
    let child = bin()
        .args(["run", s(&scene), "--engine", "liggghts", "--no-fields"])
        .args(["--out", s(&dir.path().join("out"))])
        .env(bbr_dem::engine::liggghts::EXECUTABLE_ENV, &exe)
        .env("TMPDIR", &runs)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let until = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let started = std::fs::read_dir(&runs)
            .unwrap()
            .flatten()
            .any(|e| e.path().join("started.txt").is_file());
        if started {
            break;
        }
        assert!(std::time::Instant::now() < until, "the fake never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: kill on our own child's pid.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(128 + libc::SIGTERM), "{e}");
    assert!(e.contains("run directory kept"), "{e}");
    assert!(
        siblings(dir.path()).is_empty(),
        "{:?}",
        siblings(dir.path())
    );
}

/// A run killed outright (SIGKILL: no handler, no drop) leaves its staging directory; the next
/// run into the same --out removes it at its start and names it. Partial results a cross-check
/// kept on purpose stay until a run into that --out completes.
#[test]
fn a_dead_runs_staging_directory_is_removed_by_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "b.toml", "b", [40, 4, 4], "0.1");
    let out = dir.path().join("out");
    let mut child = bin()
        .args([
            "run",
            s(&scene),
            "--engine",
            "native-explicit",
            "--no-fields",
        ])
        .args(["--set", "damping=none", "--set", "max_steps=1000000000"])
        .args(["--out", s(&out)])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let until = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while siblings(dir.path()).is_empty() {
        assert!(std::time::Instant::now() < until, "no staging directory");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let left = siblings(dir.path());
    assert_eq!(left.len(), 1, "{left:?}");
    // Partial results of another dead command, kept on purpose (as `crosscheck` keeps them).
    let kept = dir.path().join(".out.partial-4000000");
    std::fs::create_dir(&kept).unwrap();
    std::fs::write(
        kept.join(".bbr-dem-run"),
        "bbr-dem crosscheck s.toml --out out\n",
    )
    .unwrap();
    std::fs::write(kept.join(".bbr-dem-partial"), "").unwrap();
    std::fs::write(kept.join("report.md"), "partial").unwrap();
    // A failing run (its scene does not exist) starts, sweeps and stops.
    let o = run(&["run", "no-such-scene.toml", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(&left[0]), "{}", stderr(&o));
    assert_eq!(siblings(dir.path()), [".out.partial-4000000"]);
    // A run that completes removes the kept partial results too.
    let o = run(&["run", s(&scene), "--no-fields", "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("partial results"), "{}", stderr(&o));
    assert!(
        siblings(dir.path()).is_empty(),
        "{:?}",
        siblings(dir.path())
    );
}

/// `fail` on a static load no bond can carry to its strength: the load is there whole from step
/// 0, so no peak is reported; the final state is, and it is the static answer: the exact
/// small-strain solve of the same beam (a second method) to 1e-4, far above the geometric
/// effect at 0.01 N (deflection / span ~1e-6) and the run's residual tolerance, far below the
/// dynamic overshoot a sudden load starts with (up to 2x).
#[test]
fn a_static_failure_run_that_breaks_nothing_reports_its_final_state() {
    let dir = tempfile::tempdir().unwrap();
    let text = scene_text("static", [20, 3, 3], "0.01") + "[strength]\ncontact_normal_n = 100.0\n";
    let scene = dir.path().join("static.toml");
    std::fs::write(&scene, &text).unwrap();
    let out = dir.path().join("out");
    let o = run(&["fail", s(&scene), "--quiet", "--out", s(&out)]);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(0), "{}{stdout}", stderr(&o));
    assert!(
        !stdout.contains("peak load") && stdout.contains("no peak to find"),
        "{stdout}"
    );
    assert!(stdout.contains("no bond broke"), "{stdout}");
    let f = json(&out.join("failure.json"));
    assert!(f.get("peak").is_none(), "{f}");
    let final_m = f["final_state"]["deflection_m"].as_f64().unwrap();
    assert_eq!(f["final_state"]["converged"], true);
    let csv = std::fs::read_to_string(out.join("load_deflection.csv")).unwrap();
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    assert_eq!(last[4].parse::<f64>().unwrap(), final_m, "{csv}");
    let s1 = bbr_dem::model::spec::Scene::from_toml(&scene_text("static", [20, 3, 3], "0.01"), "s")
        .unwrap();
    let m = bbr_dem::model::Model::from_scene(&s1).unwrap();
    let exact = bbr_dem::measure::Measures::of(&m, &bbr_dem::solver::implicit::solve(&m).unwrap())
        .deflection_m;
    assert!(
        (final_m / exact - 1.0).abs() < 1e-4,
        "final {final_m:e} m vs exact {exact:e} m"
    );
}

/// Messages that name the right thing: a file that is not TOML, an empty `--set` key, an
/// unknown engine under `not_applicable`, a semicolon-separated data file, a fit of too few
/// points.
#[test]
fn messages_name_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out");
    // A CSV given as a scene.
    let csv = d.join("data.csv");
    std::fs::write(&csv, "Time (s),Stiffness (MPa)\n8,300\n15,250\n").unwrap();
    let e = stderr(&run(&["run", s(&csv), "--out", s(&out)]));
    assert!(e.contains("not a TOML file") && e.contains("line 1"), "{e}");
    assert!(!e.contains("field `=`"), "{e}");
    // --set =5.
    let scene = write_scene(d, "b.toml", "b", [12, 2, 2], "0.1");
    let o = run(&[
        "run",
        s(&scene),
        "--engine",
        "native-explicit",
        "--set",
        "=5",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("key is empty"), "{}", stderr(&o));
    // not_applicable = { pfc = ... }.
    let text = suite_text(&[(
        "a",
        r#"["native-implicit", "native-explicit"]"#,
        "tolerance = { deflection = 1e-3 }\nnot_applicable = { pfc = \"not installed\" }",
    )]);
    let e = Suite::from_toml(&text, "s.toml", d).unwrap_err();
    assert_eq!(e.field(), Some("case[0].not_applicable"), "{e}");
    assert!(e.to_string().contains("pfc"), "{e}");
    // A semicolon-separated export.
    let semi = d.join("semi.csv");
    std::fs::write(&semi, "Time (s);Stiffness (MPa)\n8;300\n15;250\n30;200\n").unwrap();
    let e = stderr(&run(&["fit", s(&semi), "--out", s(&out)]));
    assert!(e.contains("separated by `;`"), "{e}");
    assert!(!e.contains("time unit"), "{e}");
    // Three points, too few for gm5: the error names the file.
    let three = d.join("three.csv");
    std::fs::write(&three, "Time (s),Stiffness (MPa)\n8,300\n15,250\n30,200\n").unwrap();
    let e = stderr(&run(&["fit", s(&three), "--out", s(&out)]));
    assert!(e.contains(s(&three)) && e.contains("too few"), "{e}");
    assert!(!e.contains("data: field"), "{e}");
    assert!(!out.exists());
}
