//! `bbr-dem study speed-error` on a tiny suite: every case a child process, errors against the
//! finest exact answer, a skipped engine with its reason, the table and the SVG.

use std::path::Path;
use std::process::Command;

fn scene(dir: &Path, name: &str, n: [usize; 3], spacing_m: f64) {
    std::fs::write(
        dir.join(name),
        format!(
            "[lattice]\nnx = {}\nny = {}\nnz = {}\nspacing_m = {spacing_m}\n[material]\nyoungs_modulus_pa = 192.8e6\n\
             [bond]\nmodel = \"parallel-bond\"\nalpha = 1.0941\n[load]\ntotal_force_n = 0.1\n",
            n[0], n[1], n[2]
        ),
    )
    .unwrap();
}

#[test]
fn a_tiny_suite_gives_errors_against_the_finest_exact_answer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    scene(d, "coarse.toml", [12, 2, 2], 0.001);
    scene(d, "fine.toml", [24, 4, 4], 0.0005);
    std::fs::write(
        d.join("suite.toml"),
        r#"
name = "tiny"
time_limit_s = 60
[[family]]
id = "beam"
load_scale = 1e-3
resolutions = [ { radius_mm = 0.5, scene = "coarse.toml" }, { radius_mm = 0.25, scene = "fine.toml" } ]
[[case]]
family = "beam"
engine = "native-implicit"
label = ""
[[case]]
family = "beam"
engine = "native-implicit"
label = ""
full_model = true
[[case]]
family = "beam"
engine = "native-explicit"
label = "fire2 tol 1e-8"
radii_mm = [0.25]
settings = { damping = "fire2", tolerance = "1e-8" }
[[case]]
family = "beam"
engine = "liggghts"
radii_mm = [0.25]
"#,
    )
    .unwrap();
    let out = d.join("out");
    let st = Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .args(["study", "speed-error"])
        .arg(d.join("suite.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("speed_error.json")).unwrap())
            .unwrap();
    let rows = rep["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6, "{rows:#?}");
    let row = |id: &str| {
        rows.iter()
            .find(|r| r["id"] == id)
            .unwrap_or_else(|| panic!("no row {id}: {rows:#?}"))
    };
    let err = |id: &str, k: &str| row(id)[k].as_f64().unwrap_or_else(|| panic!("{id}.{k}"));
    // The reference against itself, and the full model against the reduced one (tested to 1e-9).
    assert_eq!(
        err("beam_native-implicit_r0.25mm", "error_vs_reference"),
        0.0
    );
    assert!(err("beam_native-implicit_r0.25mm_full", "error_vs_reference") < 1e-9);
    // The coarse beam differs from the fine one by its discretisation, far above round-off.
    assert!(err("beam_native-implicit_r0.5mm", "error_vs_reference") > 1e-6);
    // The explicit run at 1e-3 of the load: within 10 x its residual tolerance plus the
    // geometric terms of the exact answer, of the order of the bonds' rotation 4 delta / span
    // (~3e-6 here: delta / span ~ 7e-4 at 0.1 N, times 1e-3).
    let id = "beam_native-explicit_r0.25mm_damping-fire2_tolerance-1e-8";
    assert_eq!(row(id)["status"], "ok");
    assert!(
        err(id, "error_vs_exact_same_r") < 1e-7 + 1e-5,
        "{}",
        row(id)
    );
    assert!(err(id, "peak_rss_mib") > 0.0 && err(id, "wall_s") > 0.0);
    // LIGGGHTS cannot run a parallel-bond beam: skipped, with the reason.
    let lig = row("beam_liggghts_r0.25mm");
    assert_eq!(lig["status"], "skipped");
    assert!(lig["reason"].as_str().unwrap().contains("not applicable"));
    // The exact reference has no error, so nothing dominates it: it is on the front. Every other
    // run is on it exactly when no run is both at least as fast and at least as accurate (one of
    // them strictly); which runs those are depends on the wall times, so it is derived from them.
    assert_eq!(row("beam_native-implicit_r0.25mm")["pareto"], true);
    let ok: Vec<&serde_json::Value> = rows.iter().filter(|r| r["status"] == "ok").collect();
    for r in &ok {
        let (t, e) = (
            r["wall_s"].as_f64().unwrap(),
            r["error_vs_reference"].as_f64().unwrap(),
        );
        let dominated = ok.iter().any(|o| {
            let (t2, e2) = (
                o["wall_s"].as_f64().unwrap(),
                o["error_vs_reference"].as_f64().unwrap(),
            );
            t2 <= t && e2 <= e && (t2 < t || e2 < e)
        });
        assert_eq!(r["pareto"], !dominated, "{r}");
    }
    let svg = std::fs::read_to_string(out.join("speed_error_beam.svg")).unwrap();
    assert!(svg.contains("Pareto front") && svg.contains("native-explicit"));
    let csv = std::fs::read_to_string(out.join("speed_error.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7);
}

#[test]
fn a_suite_without_a_reference_is_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    scene(d, "fine.toml", [12, 2, 2], 0.001);
    let text = r#"
[[family]]
id = "beam"
resolutions = [ { radius_mm = 0.5, scene = "fine.toml" } ]
[[case]]
family = "beam"
engine = "native-explicit"
"#;
    let err = bbr_dem::study::suite::Suite::from_toml(text, "suite.toml", d)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("case") && err.contains("no reference"),
        "{err}"
    );
}

/// At full load the geometrically exact engines are measured against native-newton at the same
/// R (their convergence error), not against the small-strain solve (which would add the
/// geometric effect of the load); the small-strain solve stays its own reference. The central
/// lattice is hyperelastic, so there the explicit engine's converged answer is the Newton one
/// whatever its path (on the parallel bond the incremental law's gap to the total one would be
/// in the error: measured 1.3e-6 on this beam).
#[test]
fn at_full_load_the_explicit_engine_is_measured_against_newton() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    scene(d, "parallel.toml", [16, 2, 3], 0.0005);
    let text = std::fs::read_to_string(d.join("parallel.toml")).unwrap();
    assert!(text.contains("\"parallel-bond\"\nalpha = 1.0941"), "{text}");
    std::fs::write(
        d.join("beam.toml"),
        text.replace("\"parallel-bond\"\nalpha = 1.0941", "\"central\""),
    )
    .unwrap();
    std::fs::write(
        d.join("suite.toml"),
        r#"
name = "full"
time_limit_s = 60
[[family]]
id = "beam"
resolutions = [ { radius_mm = 0.25, scene = "beam.toml" } ]
[[case]]
family = "beam"
engine = "native-implicit"
label = ""
[[case]]
family = "beam"
engine = "native-newton"
label = ""
[[case]]
family = "beam"
engine = "native-explicit"
label = "tol 1e-10"
settings = { tolerance = "1e-10" }
"#,
    )
    .unwrap();
    let out = d.join("out");
    let st = Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .args(["study", "speed-error"])
        .arg(d.join("suite.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("speed_error.json")).unwrap())
            .unwrap();
    let rows = rep["rows"].as_array().unwrap();
    let row = |engine: &str| {
        rows.iter()
            .find(|r| r["engine"] == engine)
            .unwrap_or_else(|| panic!("no {engine} row: {rows:#?}"))
    };
    let s = |engine: &str| row(engine)["stiffness_eq14_pa"].as_f64().unwrap();
    let (lin, newton, explicit) = (
        s("native-implicit"),
        s("native-newton"),
        s("native-explicit"),
    );
    let e = row("native-explicit");
    assert_eq!(e["reference_engine"], "native-newton", "{e}");
    assert_eq!(
        row("native-implicit")["reference_engine"],
        "native-implicit"
    );
    assert_eq!(row("native-newton")["reference_engine"], "native-newton");
    let err = e["error_vs_exact_same_r"].as_f64().unwrap();
    assert!((err - (explicit / newton - 1.0).abs()).abs() < 1e-15, "{e}");
    // The explicit answer at tolerance 1e-10 is the Newton one to its convergence, far closer
    // than the geometric effect the small-strain solve would have charged it.
    let geometric = (newton / lin - 1.0).abs();
    assert!(err < 1e-6, "explicit vs newton {err:e}");
    assert!(
        geometric > 100.0 * err,
        "geometric {geometric:e} vs {err:e}"
    );
}
