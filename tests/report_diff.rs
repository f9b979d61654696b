//! `crosscheck diff`: two reports of one suite, one of them with an engine's answer moved by a
//! known amount (the fixture is made here from a real report: the deflection times (1 + delta)),
//! give exactly that change, a drift flag above a tenth of the tolerance and none below it, and
//! name the provenance that changed with it; identical reports give no drift; reports of
//! different suites are refused. The command's exit status follows `--fail-on-drift`.

use bbr_dem::crosscheck::{self, diff, suite::Suite, CrosscheckOptions, Report};
use std::path::Path;
use std::process::Command;

const SUITE: &str = r#"
name = "drift"
[[case]]
id = "lin"
scene = "beam.toml"
engines = ["native-explicit", "native-implicit"]
regime = "linear"
load_scale = 1e-3
tolerance = { deflection = 1e-5, sigma11_bottom = 1e-4 }
"#;

const SCENE: &str = "name = \"beam\"\n[lattice]\nnx = 11\nny = 2\nnz = 3\nspacing_m = 0.001\n\
    [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\nmodel = \"central\"\n\
    [load]\ntotal_force_n = 0.05\n";

fn run(dir: &Path) -> Report {
    std::fs::write(dir.join("beam.toml"), SCENE).unwrap();
    run_suite(dir, SUITE)
}

/// The suite `text` (its scenes written into `dir`) run into `dir`/out.
fn run_suite(dir: &Path, text: &str) -> Report {
    let suite = Suite::from_toml(text, "drift.toml", dir).unwrap();
    let out = dir.join("out");
    crosscheck::run_suite(
        &suite,
        &CrosscheckOptions {
            out: out.clone(),
            final_out: out,
            jobs: 1,
            shard: None,
            keep: false,
            progress: false,
        },
    )
    .unwrap()
}

/// `rep` with native-explicit's deflection on case lin times (1 + delta).
fn moved(rep: &Report, delta: f64) -> Report {
    let mut new = rep.clone();
    let r = new.cases[0]
        .records
        .iter_mut()
        .find(|r| r.engine == "native-explicit")
        .unwrap();
    r.deflection_m = r.deflection_m.map(|d| d * (1.0 + delta));
    new
}

fn entry<'a>(d: &'a diff::Diff, engine: &str) -> &'a diff::Entry {
    d.entries
        .iter()
        .find(|e| e.case == "lin" && e.engine == engine)
        .unwrap()
}

#[test]
fn a_moved_answer_gives_its_change_and_drift_above_a_tenth_of_its_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let old = run(dir.path());
    // The deflection's tolerance is 1e-5: drift above 1e-6.
    for (delta, drift) in [(3e-6, true), (5e-7, false), (-2e-6, true)] {
        let d = diff::diff(&old, &moved(&old, delta)).unwrap();
        let e = entry(&d, "native-explicit");
        let defl = e
            .measures
            .iter()
            .find(|m| m.measure == "deflection")
            .unwrap();
        let change = defl.relative_change.unwrap();
        assert!((change - delta).abs() < 1e-15, "{change} vs {delta}");
        assert_eq!(defl.tolerance, Some(1e-5));
        assert_eq!(defl.drift, drift, "{delta}");
        assert_eq!(e.drift, drift);
        assert_eq!(d.has_drift(), drift);
        // Nothing else moved.
        for m in e.measures.iter().filter(|m| m.measure != "deflection") {
            assert_eq!(m.relative_change, Some(0.0), "{}", m.measure);
            assert!(!m.drift);
        }
        assert!(!entry(&d, "native-implicit").drift);
        assert_eq!(e.old_steps, e.new_steps);
        assert_eq!(e.wall_time_ratio, Some(1.0));
        assert!(e.provenance.is_empty() && d.run_provenance.is_empty());
        let md = diff::markdown(&d);
        assert_eq!(md.contains("## Drift"), drift, "{md}");
    }
}

#[test]
fn the_provenance_that_changed_with_a_drift_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let old = run(dir.path());
    let mut new = moved(&old, 4e-6);
    new.provenance[0].git_commit = Some("0123456789ab".into());
    new.provenance[0].cpu_model = "Another CPU".into();
    let r = new.cases[0]
        .records
        .iter_mut()
        .find(|r| r.engine == "native-explicit")
        .unwrap();
    r.provenance.as_mut().unwrap().version = "9.9.9".into();
    let d = diff::diff(&old, &new).unwrap();
    let fields: Vec<&str> = d.run_provenance.iter().map(|c| c.field.as_str()).collect();
    assert_eq!(fields, ["git_commit", "cpu_model"]);
    let e = entry(&d, "native-explicit");
    assert!(e.drift);
    assert_eq!(e.provenance.len(), 1);
    assert_eq!(e.provenance[0].field, "version");
    assert_eq!(e.provenance[0].new, "9.9.9");
    let with = diff::changed_with(e);
    for want in [
        "version",
        "9.9.9",
        "git_commit",
        "0123456789ab",
        "Another CPU",
    ] {
        assert!(with.contains(want), "{want}: {with}");
    }
    // The engine that did not move has no drift but the run's change all the same.
    let other = entry(&d, "native-implicit");
    assert!(!other.drift && other.provenance.is_empty() && other.run_provenance.len() == 2);
}

#[test]
fn identical_reports_give_no_drift_and_other_suites_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let old = run(dir.path());
    let d = diff::diff(&old, &old).unwrap();
    assert!(!d.has_drift());
    assert!(d.entries.iter().all(|e| !e.drift && !e.lost));
    assert!(diff::headline(&d).starts_with("NO DRIFT"));
    let mut other = old.clone();
    other.suite = "another".into();
    let e = diff::diff(&old, &other).unwrap_err().to_string();
    assert!(
        e.contains("different suites") && e.contains("another"),
        "{e}"
    );
    // An answer that is gone is lost, and counts as drift.
    let mut lost = old.clone();
    lost.cases[0]
        .records
        .retain(|r| r.engine != "native-explicit");
    let d = diff::diff(&old, &lost).unwrap();
    assert!(entry(&d, "native-explicit").lost && d.has_drift());
}

#[test]
fn the_command_exits_non_zero_on_drift_only_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let old = run(dir.path());
    let write = |name: &str, rep: &Report| {
        let p = dir.path().join(name);
        std::fs::write(&p, serde_json::to_string(rep).unwrap()).unwrap();
        p
    };
    let a = write("old.json", &old);
    let b = write("new.json", &moved(&old, 3e-6));
    let exe = env!("CARGO_BIN_EXE_bbr-dem");
    let diff_cmd = |x: &Path, y: &Path, extra: &[&str]| {
        let o = Command::new(exe)
            .args(["crosscheck", "diff"])
            .arg(x)
            .arg(y)
            .args(extra)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr),
        )
    };
    let (code, text) = diff_cmd(&a, &b, &["--fail-on-drift"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.starts_with("DRIFT") && text.contains("lin / native-explicit"),
        "{text}"
    );
    let (code, text) = diff_cmd(&a, &b, &[]);
    assert_eq!(code, Some(0), "{text}");
    let (code, text) = diff_cmd(&a, &a, &["--fail-on-drift"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.starts_with("NO DRIFT"), "{text}");
    // The diff's files.
    let out = dir.path().join("diff");
    let (code, text) = diff_cmd(&a, &b, &["--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{text}");
    let md = std::fs::read_to_string(out.join("diff.md")).unwrap();
    assert!(
        md.contains("| lin | native-explicit | deflection |"),
        "{md}"
    );
    let json: diff::Diff =
        serde_json::from_str(&std::fs::read_to_string(out.join("diff.json")).unwrap()).unwrap();
    assert!(json.has_drift());
    // Refused: other suites (exit 2, named), one report only.
    let mut other = old.clone();
    other.suite = "another".into();
    let c = write("other.json", &other);
    let (code, text) = diff_cmd(&a, &c, &[]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("different suites"), "{text}");
    let o = Command::new(exe)
        .args(["crosscheck", "diff"])
        .arg(&a)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("two report.json files"));
}

/// A load case's own measures are diffed too: a torsion beam's twist moved by a known amount
/// is its change and drift above a tenth of its tolerance, and the markdown names it.
#[test]
fn a_load_cases_own_measure_is_diffed_and_drifts() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("twist.toml"),
        "name = \"twist\"\n[lattice]\nnx = 11\nny = 3\nnz = 3\nspacing_m = 0.001\n\
         [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\nmodel = \"parallel-bond\"\n\
         alpha = 1.0\n[load]\ncase = \"torsion\"\ntorque_nm = 1e-5\n",
    )
    .unwrap();
    let old = run_suite(
        dir.path(),
        "name = \"twist\"\n[[case]]\nid = \"t\"\nscene = \"twist.toml\"\n\
         engines = [\"native-explicit\", \"native-implicit\"]\nregime = \"linear\"\n\
         load_scale = 1e-3\ntolerance = { twist_angle = 1e-5, twist_rate = 1e-5, torque = 1e-6 }\n",
    );
    let mut new = old.clone();
    let r = new.cases[0]
        .records
        .iter_mut()
        .find(|r| r.engine == "native-explicit")
        .unwrap();
    let twist = r.case_measures.twist_angle_rad.unwrap();
    r.case_measures.twist_angle_rad = Some(twist * (1.0 + 4e-6));
    let d = diff::diff(&old, &new).unwrap();
    let e = d
        .entries
        .iter()
        .find(|e| e.case == "t" && e.engine == "native-explicit")
        .unwrap();
    let names: Vec<&str> = e.measures.iter().map(|m| m.measure.as_str()).collect();
    for want in ["twist_angle", "twist_rate", "torque"] {
        assert!(names.contains(&want), "{names:?}");
    }
    let m = e
        .measures
        .iter()
        .find(|m| m.measure == "twist_angle")
        .unwrap();
    assert!((m.relative_change.unwrap() - 4e-6).abs() < 1e-12, "{m:?}");
    assert_eq!(m.tolerance, Some(1e-5));
    assert!(m.drift && e.drift && d.has_drift());
    for m in e.measures.iter().filter(|m| m.measure != "twist_angle") {
        assert!(!m.drift, "{m:?}");
    }
    let md = diff::markdown(&d);
    assert!(
        md.contains("| twist_angle |") && md.contains("twist_angle +4.000e-6"),
        "{md}"
    );
}
