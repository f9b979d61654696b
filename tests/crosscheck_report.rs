//! The agreement report as a reader meets it: per case a summary with one column per engine and
//! each engine's difference to the case's reference run, the difference to the reference along
//! the span as a plot, and a report that says it is partial while cases are missing.
//!
//! The differences the summary shows are recomputed here from the runs' own numbers in
//! report.json ((a - b) / b); the reference is chosen by what the engines are (the exact
//! small-strain solve in the linear regime, the native geometrically exact static solve at full
//! load), not read back from the report.

use bbr_dem::crosscheck::{self, report, suite::Suite, CrosscheckOptions, Report};
use std::path::Path;

const SUITE: &str = r#"
name = "report"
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

/// A central-force beam of 11 x 2 x 3 balls of 1 mm (central: hyperelastic, so the explicit
/// engine's full-load answer is the Newton one, whatever the path).
const SCENE: &str = "name = \"beam\"\n[lattice]\nnx = 11\nny = 2\nnz = 3\nspacing_m = 0.001\n\
    [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\nmodel = \"central\"\n\
    [load]\ntotal_force_n = 0.05\n";

fn run(dir: &Path) -> Report {
    std::fs::write(dir.join("beam.toml"), SCENE).unwrap();
    let suite = Suite::from_toml(SUITE, "report.toml", dir).unwrap();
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

fn deflection(rep: &Report, case: &str, engine: &str) -> f64 {
    rep.cases
        .iter()
        .find(|c| c.case.id == case)
        .and_then(|c| c.records.iter().find(|r| r.engine == engine))
        .and_then(|r| r.deflection_m)
        .unwrap_or_else(|| panic!("{case}/{engine} has no deflection"))
}

/// The section of report.md about one case.
fn section<'a>(md: &'a str, case: &str) -> &'a str {
    let start = md
        .find(&format!("## {case}\n"))
        .unwrap_or_else(|| panic!("no section {case}"));
    let rest = &md[start + 3..];
    &md[start..start + 3 + rest.find("\n## ").unwrap_or(rest.len())]
}

#[test]
fn summary_columns_differences_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let rep = run(dir.path());
    assert!(rep.passed, "{}", report::markdown(&rep));
    let out = dir.path().join("out");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(!md.contains("PARTIAL"), "{md}");

    for (case, reference, other) in [
        ("lin", "native-implicit", "native-explicit"),
        ("full", "native-newton", "native-explicit"),
    ] {
        let sec = section(&md, case);
        assert!(
            sec.contains(&format!("Summary (reference: {reference})")),
            "{case}: {sec}"
        );
        // One column per engine, in the suite's order.
        assert!(
            sec.contains("| | native-explicit | ") && sec.contains(&format!(" {reference} |")),
            "{case}: {sec}"
        );
        let (a, b) = (
            deflection(&rep, case, other),
            deflection(&rep, case, reference),
        );
        let row = sec
            .lines()
            .skip_while(|l| !l.starts_with("| deflection (m) |"))
            .nth(1)
            .unwrap_or_else(|| panic!("{case}: no difference row: {sec}"));
        // Columns: explicit first, then the reference.
        assert_eq!(
            row,
            format!("|   vs reference | {:+.2e} | reference |", (a - b) / b),
            "{case}"
        );
        assert!(sec.contains("| verdict | PASS | PASS |"), "{case}: {sec}");
        // The plot of the difference along the span exists and names the engine drawn in it.
        let svg = std::fs::read_to_string(out.join(format!("{case}_deflection_difference.svg")))
            .unwrap_or_else(|e| panic!("{case}: {e}"));
        assert!(svg.contains(other) && svg.contains(reference), "{case}");
        assert!(sec.contains(&format!("({case}_deflection_difference.svg)")));
    }
}

#[test]
fn a_report_with_a_missing_case_says_it_is_partial() {
    let dir = tempfile::tempdir().unwrap();
    let mut rep = run(dir.path());
    // As while the suite runs: the second case has its first engine only.
    let c = &mut rep.cases[1];
    c.records.truncate(1);
    c.rows = crosscheck::case_rows(c);
    c.complete = false;
    rep.refresh_verdict();
    let progress = dir.path().join("progress");
    std::fs::create_dir_all(&progress).unwrap();
    report::write_progress(&progress, &rep, 1).unwrap();
    let md = std::fs::read_to_string(progress.join("report.md")).unwrap();
    assert!(
        md.contains("**PARTIAL REPORT: 1 of 2 cases complete.**"),
        "{md}"
    );
    assert!(md.contains("**INCOMPLETE**"), "{md}");
    assert!(!md.contains("**PASS**"), "{md}");
    let sec = section(&md, "full");
    assert!(sec.contains("| verdict | pending |"), "{sec}");
    assert!(progress.join("report.json").is_file());
}
