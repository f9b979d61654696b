//! Plots that show the verdict's numbers: the last point of every curve of the time-against-error
//! plot is the run's own difference to the reference, the number its summary column shows
//! ((a - b) / b of report.json's deflections, recomputed here, the reference chosen by what
//! the engines are); a history that ends elsewhere than at its run's measured answer is flagged
//! and drawn as its final answer only. With `--features crosscheck`, every engine's history
//! ends at its measured deflection (YADE, LIGGGHTS, LAMMPS, ESyS: the real codes).

use bbr_dem::crosscheck::plots::{history_end, time_error_series, HistoryEnd};
use bbr_dem::crosscheck::{self, record::RunStatus, report, suite::Suite, CaseReport};
use bbr_dem::crosscheck::{CrosscheckOptions, Report};
use std::path::Path;

const SUITE: &str = r#"
name = "history"
[[case]]
id = "lin"
scene = "beam.toml"
engines = ["native-explicit", "native-implicit"]
regime = "linear"
load_scale = 1e-3
tolerance = { deflection = 1e-5 }

[[case]]
id = "full"
scene = "beam.toml"
engines = ["native-explicit", "native-newton"]
regime = "full"
tolerance = { deflection = 1e-5 }
settings.native-explicit = { tolerance = "1e-10" }
"#;

const SCENE: &str = "name = \"beam\"\n[lattice]\nnx = 11\nny = 2\nnz = 3\nspacing_m = 0.001\n\
    [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\nmodel = \"central\"\n\
    [load]\ntotal_force_n = 0.05\n";

fn run_suite(suite: &Suite, out: &Path) -> Report {
    crosscheck::run_suite(
        suite,
        &CrosscheckOptions {
            out: out.to_path_buf(),
            final_out: out.to_path_buf(),
            jobs: 1,
            shard: None,
            keep: false,
            progress: false,
        },
    )
    .unwrap()
}

/// The reference of a case by what its engines are: the exact small-strain solve in the linear
/// regime, the native geometrically exact static solve at full load.
fn reference_engine(c: &CaseReport) -> &'static str {
    match c.case.regime {
        crosscheck::suite::Regime::Linear => "native-implicit",
        crosscheck::suite::Regime::Full => "native-newton",
    }
}

/// Every curve ends at |(d - d_ref) / d_ref| of its run's measured deflection.
fn assert_curves_end_at_the_rows(c: &CaseReport, reference: &str) {
    let d_ref = c
        .records
        .iter()
        .find(|r| r.engine == reference)
        .and_then(|r| r.deflection_m)
        .unwrap_or_else(|| panic!("{}: no {reference}", c.case.id));
    let series = time_error_series(c);
    for r in c.records.iter().filter(|r| r.status == RunStatus::Ran) {
        let s = series
            .iter()
            .find(|s| s.engine == r.engine)
            .unwrap_or_else(|| panic!("{}/{}: no curve", c.case.id, r.engine));
        let want = ((r.deflection_m.unwrap() - d_ref) / d_ref).abs().max(1e-16);
        let (t, last) = *s.points.last().unwrap();
        assert_eq!(last, want, "{}/{}", c.case.id, r.engine);
        // At the run's own wall time: the final state.
        assert!((t - r.wall_time_s.unwrap()).abs() <= 1e-12 * t.max(1.0));
    }
}

#[test]
fn every_curve_ends_at_the_difference_its_summary_shows() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("beam.toml"), SCENE).unwrap();
    let suite = Suite::from_toml(SUITE, "history.toml", dir.path()).unwrap();
    let rep = run_suite(&suite, &dir.path().join("out"));
    for c in &rep.cases {
        assert_curves_end_at_the_rows(c, reference_engine(c));
        let explicit = c
            .records
            .iter()
            .find(|r| r.engine == "native-explicit")
            .unwrap();
        assert!(explicit.history.len() > 2);
        assert_eq!(history_end(explicit), HistoryEnd::Matches, "{}", c.case.id);
        // The summary's column: the same number, as report.md prints it.
        let md = report::markdown(&rep);
        let d_ref = c
            .records
            .iter()
            .find(|r| r.engine == reference_engine(c))
            .and_then(|r| r.deflection_m)
            .unwrap();
        let rel = (explicit.deflection_m.unwrap() - d_ref) / d_ref;
        assert!(
            md.contains(&format!("|   vs reference | {rel:+.2e} |")),
            "{md}"
        );
    }
}

#[test]
fn a_history_measured_another_way_is_flagged_not_drawn() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("beam.toml"), SCENE).unwrap();
    let suite = Suite::from_toml(SUITE, "history.toml", dir.path()).unwrap();
    let mut rep = run_suite(&suite, &dir.path().join("out"));
    let c = &mut rep.cases[1];
    let r = c
        .records
        .iter_mut()
        .find(|r| r.engine == "native-explicit")
        .unwrap();
    // As ESyS's history was: the settlement of its soft supports (5e-5 of the deflection) in it.
    let (step, last) = *r.history.last().unwrap();
    *r.history.last_mut().unwrap() = (step, last * (1.0 + 5e-5));
    assert!(matches!(history_end(r), HistoryEnd::Differs { .. }));
    let c = &rep.cases[1];
    let series = time_error_series(c);
    let s = series
        .iter()
        .find(|s| s.engine == "native-explicit")
        .unwrap();
    assert_eq!(s.points.len(), 1, "only the final answer: {s:?}");
    assert!(s.label.contains("measured another way"), "{}", s.label);
    assert_curves_end_at_the_rows(c, "native-newton");
    let md = report::markdown(&rep);
    assert!(
        md.contains("Note: native-explicit: its history ends at step"),
        "{md}"
    );
    // A history sampled before the final step ends at the final answer all the same.
    let mut rep2 = rep.clone();
    let r = rep2.cases[0]
        .records
        .iter_mut()
        .find(|r| r.engine == "native-explicit")
        .unwrap();
    r.history.pop();
    assert!(matches!(history_end(r), HistoryEnd::NotAtFinalStep { .. }));
    assert_curves_end_at_the_rows(&rep2.cases[0], "native-implicit");
}

/// The real outside codes on the quick suite's full-load cases: every engine's history ends at
/// its measured deflection, and every curve at its row's value.
#[cfg(feature = "crosscheck")]
#[test]
fn every_engine_history_ends_at_its_measured_deflection() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut suite = Suite::load(&root.join("compare/quick.toml")).unwrap();
    suite.cases.retain(|c| {
        ["parallel_full", "central_full", "central_full_esys"].contains(&c.id.as_str())
    });
    assert_eq!(suite.cases.len(), 3);
    let dir = tempfile::tempdir().unwrap();
    let rep = run_suite(&suite, &dir.path().join("out"));
    let mut seen = std::collections::BTreeSet::new();
    for c in &rep.cases {
        for r in &c.records {
            if r.status == RunStatus::NotApplicable {
                continue;
            }
            assert_eq!(
                r.status,
                RunStatus::Ran,
                "{}/{}: {:?}",
                c.case.id,
                r.engine,
                r.reason
            );
            if r.steps.is_some() && !r.history.is_empty() {
                assert_eq!(
                    history_end(r),
                    HistoryEnd::Matches,
                    "{}/{}: last {:?}, measured {:?}, steps {:?}",
                    c.case.id,
                    r.engine,
                    r.history.last(),
                    r.deflection_m,
                    r.steps
                );
                seen.insert(r.engine.clone());
            }
        }
        // The run the summary states each difference to (a native static solve).
        let reference = bbr_dem::crosscheck::compare::reference_record(&c.case, &c.records)
            .map(|r| r.engine.clone())
            .unwrap_or_else(|| panic!("{}: no reference run", c.case.id));
        assert!(reference.starts_with("native-"), "{reference}");
        assert_curves_end_at_the_rows(c, &reference);
    }
    for e in ["native-explicit", "yade", "liggghts", "lammps", "esys"] {
        assert!(seen.contains(e), "{e} has no history: {seen:?}");
    }
}
