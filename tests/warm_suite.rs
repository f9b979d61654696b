//! Warm starts in a suite (`warm_from`, crosscheck::warm): what a suite may name, which engines
//! start warm and why the others start at rest, and a suite run on the native engines where
//! native-explicit starts at native-newton's answer, ends there (the central lattice's answer
//! does not depend on its start) in fewer steps than from rest, and says so in its report.

use bbr_dem::crosscheck::suite::Suite;
use bbr_dem::crosscheck::warm::{start_of, Start};
use bbr_dem::crosscheck::{self, CrosscheckOptions};
use bbr_dem::model::BondModel;
use std::path::Path;

fn compare_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("compare")
}

/// A one-case suite on `scene` with `engines` and the given `warm_from` line.
fn suite(scene: &str, engines: &str, warm_from: &str) -> bbr_dem::error::Result<Suite> {
    let text = format!(
        "name = \"w\"\n[[case]]\nid = \"c\"\nscene = \"scenes/{scene}\"\nengines = [{engines}]\n\
         regime = \"full\"\ntolerance = {{ deflection = 1e-6 }}\n{warm_from}\n"
    );
    Suite::from_toml(&text, "w.toml", &compare_dir())
}

fn refusal(scene: &str, engines: &str, warm_from: &str) -> String {
    let e = suite(scene, engines, warm_from).unwrap_err();
    assert_eq!(e.field(), Some("case[0].warm_from"), "{e}");
    e.to_string()
}

#[test]
fn a_suite_names_a_native_static_solve_the_case_runs_and_something_it_can_start() {
    let newton = "\"native-newton\", \"native-explicit\"";
    // Accepted on the central lattice.
    let ok = suite(
        "small_central.toml",
        newton,
        "warm_from = \"native-newton\"",
    )
    .unwrap();
    assert_eq!(ok.cases[0].warm_from.as_deref(), Some("native-newton"));
    // An outside code is no source, nor a stepping engine.
    let e = refusal("small_central.toml", newton, "warm_from = \"liggghts\"");
    assert!(
        e.contains("native static solve") && e.contains("native-newton"),
        "{e}"
    );
    let e = refusal(
        "small_central.toml",
        newton,
        "warm_from = \"native-explicit\"",
    );
    assert!(e.contains("native static solve"), "{e}");
    // A source the case does not run would leave its answer out of the report.
    let e = refusal(
        "small_central.toml",
        newton,
        "warm_from = \"native-implicit\"",
    );
    assert!(e.contains("does not run in this case"), "{e}");
    // On the parallel bond nothing can start warm: the incremental law's engines and ESyS.
    let e = refusal(
        "small_parallel.toml",
        "\"native-explicit\", \"yade\", \"esys\"",
        "warm_from = \"native-incremental\"",
    );
    assert!(e.contains("no engine of this case can start"), "{e}");
    assert!(e.contains("incremental"), "{e}");
    assert!(e.contains("orientation"), "{e}");
}

#[test]
fn each_engine_starts_warm_only_where_its_law_is_total_and_it_can_be_given_a_start() {
    let s = suite(
        "small_central.toml",
        "\"native-newton\", \"native-explicit\", \"yade\", \"esys\"",
        "warm_from = \"native-newton\"",
    )
    .unwrap();
    let c = &s.cases[0];
    let of = |bm, e| start_of(c, bm, false, e);
    let warm = Start::WarmFrom("native-newton".into());
    for e in ["native-explicit", "yade", "liggghts", "lammps", "esys"] {
        assert_eq!(of(BondModel::Central, e), warm, "{e}");
    }
    assert_eq!(of(BondModel::Central, "native-newton"), Start::Source);
    assert!(matches!(
        of(BondModel::Central, "native-implicit"),
        Start::RestBecause(why) if why.contains("directly")
    ));
    // The parallel bond: the incremental law and ESyS's rotations start at rest.
    for (e, word) in [
        ("native-explicit", "incremental"),
        ("yade", "incremental"),
        ("esys", "orientation"),
    ] {
        assert!(matches!(
            of(BondModel::ParallelBond, e),
            Start::RestBecause(why) if why.contains(word)
        ));
    }
    // A failure scene's bonds follow their path: never warm.
    assert!(matches!(
        start_of(c, BondModel::Central, true, "native-explicit"),
        Start::RestBecause(why) if why.contains("bond strengths")
    ));
    // Without warm_from every engine starts at rest.
    let cold = suite(
        "small_central.toml",
        "\"native-newton\", \"native-explicit\"",
        "",
    )
    .unwrap();
    assert_eq!(
        start_of(&cold.cases[0], BondModel::Central, false, "native-explicit"),
        Start::Rest
    );
}

#[test]
fn native_explicit_started_warm_in_a_suite_ends_at_its_cold_answer_in_fewer_steps() {
    let engines = "\"native-newton\", \"native-explicit\"";
    let run = |warm: &str, out: &Path| {
        let s = suite("small_central.toml", engines, warm).unwrap();
        let opts = CrosscheckOptions {
            out: out.to_path_buf(),
            final_out: out.to_path_buf(),
            jobs: 2,
            shard: None,
            keep: false,
            progress: false,
        };
        crosscheck::run_suite(&s, &opts).unwrap()
    };
    let dir = tempfile::tempdir().unwrap();
    let warm = run("warm_from = \"native-newton\"", &dir.path().join("warm"));
    let cold = run("", &dir.path().join("cold"));
    let record = |rep: &crosscheck::Report, e: &str| {
        rep.cases[0]
            .records
            .iter()
            .find(|r| r.engine == e)
            .cloned()
            .unwrap()
    };
    let (w, c, newton) = (
        record(&warm, "native-explicit"),
        record(&cold, "native-explicit"),
        record(&warm, "native-newton"),
    );
    assert!(warm.passed && cold.passed);
    let start = w.warm.as_ref().expect("a warm record");
    assert_eq!(start.from_engine, "native-newton");
    assert!(c.warm.is_none() && c.cold_because.is_none());
    // The same equilibrium: the warm run within the cold run's own distance of native-newton.
    let gap = |r: &bbr_dem::crosscheck::record::RunRecord| {
        (r.deflection_m.unwrap() - newton.deflection_m.unwrap()).abs()
            / newton.deflection_m.unwrap()
    };
    assert!(gap(&c) < 1e-6, "cold {}", gap(&c));
    assert!(
        gap(&w) <= gap(&c).max(1e-12),
        "warm {} cold {}",
        gap(&w),
        gap(&c)
    );
    assert!(start.moved_from_start.unwrap() < 1e-6, "{start:?}");
    // Fewer steps: it starts where it ends.
    assert!(
        w.steps.unwrap() * 10 < c.steps.unwrap().max(10),
        "{:?} {:?}",
        w.steps,
        c.steps
    );
    // native-newton ran once: its record is the source's answer.
    assert_eq!(
        warm.cases[0]
            .records
            .iter()
            .filter(|r| r.engine == "native-newton")
            .count(),
        1
    );
    let md = std::fs::read_to_string(dir.path().join("warm/report.md")).unwrap();
    assert!(
        md.contains("native-explicit started at native-newton's answer"),
        "{md}"
    );
}
