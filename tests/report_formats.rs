//! The report as a nightly job's users meet it: its provenance (what ran it: bbr-dem's version
//! and commit, the machine, each engine's code), report.junit.xml (one test case per case and
//! engine, checked against the JUnit schema) and report.html (one self-contained page, parsed
//! here: every case and engine of report.json is in it, every plot inline).
//!
//! The expected values come from outside the report: the commit from `git rev-parse`, the OS
//! from /etc/os-release, the cores from the standard library, which engine a FAIL row belongs
//! to from the suite (the linear regime holds every engine against native-implicit), the rows
//! and times from report.json itself, re-read.

use bbr_dem::crosscheck::{self, record::RunRecord, report, suite::Suite, CrosscheckOptions};
use bbr_dem::crosscheck::{compare::Verdict, Report};
use bbr_dem::result::Provenance;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const SUITE: &str = r#"
name = "formats"
description = "Two small cases <of one beam> & a tolerance too tight to meet."
[[case]]
id = "lin"
scene = "beam.toml"
engines = ["native-explicit", "native-implicit"]
not_applicable = { yade = "a reason with <markup> & \"quotes\"" }
regime = "linear"
load_scale = 1e-3
tolerance = { deflection = 1e-5 }

[[case]]
id = "tight"
scene = "beam.toml"
engines = ["native-explicit", "native-implicit"]
regime = "linear"
load_scale = 1e-3
tolerance = { deflection = 1e-14 }
settings.native-explicit = { tolerance = "1e-4" }
"#;

/// A central-force beam of 11 x 2 x 3 balls of 1 mm.
const SCENE: &str = "name = \"beam\"\n[lattice]\nnx = 11\nny = 2\nnz = 3\nspacing_m = 0.001\n\
    [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\nmodel = \"central\"\n\
    [load]\ntotal_force_n = 0.05\n";

fn run(dir: &Path) -> (Report, PathBuf) {
    std::fs::write(dir.join("beam.toml"), SCENE).unwrap();
    let suite = Suite::from_toml(SUITE, "formats.toml", dir).unwrap();
    let out = dir.join("out");
    let rep = crosscheck::run_suite(
        &suite,
        &CrosscheckOptions {
            out: out.clone(),
            final_out: out.clone(),
            jobs: 1,
            shard: None,
            keep: false,
            progress: false,
        },
    )
    .unwrap();
    (rep, out)
}

fn parse(text: &str) -> roxmltree::Document<'_> {
    roxmltree::Document::parse_with_options(
        text,
        roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("not well-formed: {e}"))
}

#[test]
fn provenance_of_the_run_and_of_every_engine_that_ran() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = run(dir.path());
    // As a reader of report.json gets it.
    let rep = crosscheck::read_report(&out.join("report.json")).unwrap();
    assert_eq!(rep.provenance.len(), 1);
    let p = &rep.provenance[0];
    assert_eq!(p.bbr_dem_version, env!("CARGO_PKG_VERSION"));
    let head = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let head = String::from_utf8(head.stdout).unwrap().trim().to_string();
    let commit = p.git_commit.as_deref().expect("built from a git checkout");
    let short = commit.trim_end_matches("-dirty");
    assert!(
        short.len() >= 7 && head.starts_with(short),
        "commit {commit}, HEAD {head}"
    );
    let os = std::fs::read_to_string("/etc/os-release").unwrap();
    let pretty = os
        .lines()
        .find_map(|l| l.strip_prefix("PRETTY_NAME="))
        .unwrap()
        .trim_matches('"');
    assert_eq!(p.os, pretty);
    assert_eq!(p.cores, std::thread::available_parallelism().unwrap().get());
    for (name, v) in [
        ("kernel", &p.kernel),
        ("cpu_model", &p.cpu_model),
        ("vector_unit", &p.vector_unit),
    ] {
        assert!(!v.is_empty() && v != "unknown", "{name}: {v:?}");
    }
    assert!(p.threads >= 1 && p.jobs == 1);
    // ISO 8601 UTC, the end not before the start (the same width: strings compare as times).
    for t in [&p.start_utc, &p.end_utc] {
        assert_eq!(t.len(), 20, "{t}");
        assert!(t.ends_with('Z') && t.as_bytes()[10] == b'T', "{t}");
    }
    assert!(p.start_utc <= p.end_utc);

    let mut engines = BTreeSet::new();
    for r in rep.cases.iter().flat_map(|c| c.records.iter()) {
        if r.status != crosscheck::record::RunStatus::Ran {
            assert!(r.provenance.is_none(), "{} did not run", r.engine);
            continue;
        }
        let e = r
            .provenance
            .as_ref()
            .unwrap_or_else(|| panic!("{}", r.engine));
        assert_eq!(e.code, "bbr-dem");
        assert!(e.version.starts_with(env!("CARGO_PKG_VERSION")), "{e:?}");
        assert!(e.version.contains(commit), "{e:?}");
        assert!(Path::new(&e.executable).is_file(), "{e:?}");
        assert!(e.threads >= 1 && e.mpi_ranks == 1, "{e:?}");
        engines.insert(r.engine.clone());
    }
    // One line per engine in report.md, under the run's own.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains(&format!(
        "- bbr-dem {} (commit {commit});",
        p.bbr_dem_version
    )));
    for e in &engines {
        let lines = md
            .lines()
            .filter(|l| l.starts_with(&format!("- {e}: bbr-dem ")))
            .count();
        assert_eq!(lines, 1, "{e}: {md}");
    }
}

/// A record of `engine` (an outside code's name) with the answer of a native-implicit run and
/// the given provenance, as the engine would return it.
fn outside_record(provenance: Option<Provenance>) -> RunRecord {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("beam.toml"), SCENE).unwrap();
    let scene = bbr_dem::model::spec::Scene::load(&dir.path().join("beam.toml")).unwrap();
    let model = bbr_dem::model::Model::from_scene(&scene).unwrap();
    let engine = bbr_dem::engine::by_name("native-implicit").unwrap();
    let mut result = bbr_dem::engine::run(engine.as_ref(), &model, &Default::default()).unwrap();
    result.engine = "yade".into();
    result.provenance = provenance;
    RunRecord::ran("lin", &model, &result, 1.0)
}

#[test]
fn an_outside_engine_reporting_a_version_shows_it_and_one_reporting_none_says_so() {
    let fake = Provenance {
        code: "FakeYADE".into(),
        version: "2099.01a-test".into(),
        package_version: Some("2099.01a-1".into()),
        executable: "/opt/fake/bin/yade".into(),
        threads: 3,
        mpi_ranks: 1,
    };
    let dir = tempfile::tempdir().unwrap();
    let (mut rep, _) = run(dir.path());
    let with = outside_record(Some(fake.clone()));
    assert_eq!(with.provenance.as_ref(), Some(&fake));
    // In place of the suite's "not applicable" record of yade, as if it had run.
    rep.cases[0].records.retain(|r| r.engine != "yade");
    rep.cases[0].records.push(with);
    let md = report::markdown(&rep);
    let line = "- yade: FakeYADE 2099.01a-test (Debian package 2099.01a-1), /opt/fake/bin/yade, \
                3 threads, 1 MPI rank";
    assert!(md.contains(line), "{md}");
    let html = bbr_dem::crosscheck::html::html(&rep).unwrap();
    assert!(html.contains("FakeYADE 2099.01a-test"), "html");
    let junit = bbr_dem::crosscheck::junit::junit_xml(&rep);
    assert!(junit.contains("FakeYADE 2099.01a-test"), "junit");

    // An outside code that reported nothing is not given bbr-dem's provenance.
    rep.cases[0].records.pop();
    let without = outside_record(None);
    assert!(without.provenance.is_none());
    rep.cases[0].records.push(without);
    assert!(report::markdown(&rep).contains("- yade: not reported by the engine"));
}

/// The engines answerable for the FAIL rows of a linear-regime case: each row holds an engine
/// against native-implicit, the reference, so the row is the other engine's.
fn failing_engines(rep: &Report, case: &str) -> BTreeSet<String> {
    let c = rep.cases.iter().find(|c| c.case.id == case).unwrap();
    c.rows
        .iter()
        .filter(|r| r.verdict == Verdict::Fail)
        .map(|r| {
            if r.b == "native-implicit" {
                r.a.clone()
            } else {
                r.b.clone()
            }
        })
        .collect()
}

#[test]
fn junit_has_one_test_case_per_case_and_engine_with_the_failing_rows() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = run(dir.path());
    let rep = crosscheck::read_report(&out.join("report.json")).unwrap();
    assert!(!rep.passed, "the tight case must FAIL");
    assert_eq!(failing_engines(&rep, "lin"), BTreeSet::new());
    assert_eq!(
        failing_engines(&rep, "tight"),
        BTreeSet::from(["native-explicit".to_string()])
    );
    let text = std::fs::read_to_string(out.join("report.junit.xml")).unwrap();
    let doc = parse(&text);
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "testsuites");
    let suites: Vec<_> = root
        .children()
        .filter(|n| n.has_tag_name("testsuite"))
        .collect();
    assert_eq!(suites.len(), rep.cases.len());
    let (mut tests, mut failures) = (0, 0);
    for (s, c) in suites.iter().zip(&rep.cases) {
        assert_eq!(s.attribute("name"), Some(c.case.id.as_str()));
        let cases: Vec<_> = s
            .children()
            .filter(|n| n.has_tag_name("testcase"))
            .collect();
        let names: Vec<&str> = cases.iter().filter_map(|t| t.attribute("name")).collect();
        let mut want: Vec<&str> = c.case.engines.iter().map(String::as_str).collect();
        want.extend(c.case.not_applicable.keys().map(String::as_str));
        assert_eq!(names, want, "{}", c.case.id);
        let fails = failing_engines(&rep, &c.case.id);
        for t in &cases {
            let engine = t.attribute("name").unwrap();
            let child = |tag: &str| t.children().find(|n| n.has_tag_name(tag));
            let record = c.records.iter().find(|r| r.engine == engine).unwrap();
            // Time per run: the record's wall time.
            let time: f64 = t.attribute("time").unwrap().parse().unwrap();
            assert!(
                (time - record.wall_time_s.unwrap_or(0.0)).abs() <= 5e-4,
                "{engine}: {time}"
            );
            match child("failure") {
                Some(f) => {
                    assert!(fails.contains(engine), "{}/{engine} failed", c.case.id);
                    // Its failing rows, with their values as report.json has them.
                    let body = f.text().unwrap_or_default();
                    for row in c.rows.iter().filter(|r| r.verdict == Verdict::Fail) {
                        let a = format!("{:.9e}", row.value_a.unwrap());
                        assert!(body.contains(&a), "{body}");
                        assert!(f.attribute("message").unwrap().contains(&row.measure));
                    }
                }
                None => assert!(!fails.contains(engine), "{}/{engine}", c.case.id),
            }
            if engine == "yade" {
                let skipped = child("skipped").expect("not applicable is skipped");
                assert_eq!(
                    skipped.attribute("message"),
                    Some("not applicable: a reason with <markup> & \"quotes\"")
                );
            }
        }
        tests += cases.len();
        failures += fails.len();
    }
    assert_eq!(root.attribute("tests"), Some(tests.to_string().as_str()));
    assert_eq!(
        root.attribute("failures"),
        Some(failures.to_string().as_str())
    );
    assert_eq!(failures, 1);
}

/// The JUnit file validates against tests/fixtures/junit/junit.xsd by libxml2's own schema
/// validator (xmllint, Debian's libxml2-utils, which .ci/install-engines installs).
#[cfg(feature = "crosscheck")]
#[test]
fn junit_validates_against_the_schema() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = run(dir.path());
    let xsd = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/junit/junit.xsd");
    let check = |file: &Path| {
        let o = std::process::Command::new("xmllint")
            .arg("--noout")
            .arg("--schema")
            .arg(&xsd)
            .arg(file)
            .output()
            .expect("xmllint runs (apt-get install libxml2-utils)");
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (ok, log) = check(&out.join("report.junit.xml"));
    assert!(ok, "{log}");
    // The check can fail: a test case without its name does not validate.
    let text = std::fs::read_to_string(out.join("report.junit.xml")).unwrap();
    let broken = dir.path().join("broken.xml");
    std::fs::write(
        &broken,
        text.replacen("<testcase name=", "<testcase label=", 1),
    )
    .unwrap();
    let (ok, log) = check(&broken);
    assert!(!ok && log.contains("name"), "{log}");
}

#[test]
fn html_is_one_page_with_every_case_engine_and_plot_inline() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = run(dir.path());
    let rep = crosscheck::read_report(&out.join("report.json")).unwrap();
    let text = std::fs::read_to_string(out.join("report.html")).unwrap();
    let doc = parse(&text);
    let all: Vec<_> = doc.descendants().filter(|n| n.is_element()).collect();
    // Self-contained: no script, no style sheet or image fetched, no link out of the page.
    for n in &all {
        let tag = n.tag_name().name();
        assert!(
            !matches!(tag, "script" | "link" | "img" | "iframe" | "object"),
            "<{tag}>"
        );
        for a in n.attributes() {
            if matches!(a.name(), "src" | "href") {
                assert!(a.value().starts_with('#'), "{}={}", a.name(), a.value());
            }
        }
    }
    let verdict = all
        .iter()
        .find(|n| n.attribute("id") == Some("verdict"))
        .unwrap();
    assert_eq!(verdict.attribute("data-verdict"), Some("FAIL"));
    let sections: Vec<_> = all.iter().filter(|n| n.has_tag_name("section")).collect();
    let ids: Vec<&str> = sections
        .iter()
        .filter_map(|s| s.attribute("data-case"))
        .collect();
    let want: Vec<&str> = rep.cases.iter().map(|c| c.case.id.as_str()).collect();
    assert_eq!(ids, want);
    for (s, c) in sections.iter().zip(&rep.cases) {
        let engines: Vec<&str> = s
            .descendants()
            .filter_map(|n| n.attribute("data-engine"))
            .collect();
        let want: Vec<&str> = c.records.iter().map(|r| r.engine.as_str()).collect();
        assert_eq!(engines, want, "{}", c.case.id);
        // Every plot the report wrote for the case, inline as SVG.
        let mut files: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|f| f.starts_with(&format!("{}_", c.case.id)) && f.ends_with(".svg"))
            .collect();
        files.sort();
        let mut inline: Vec<String> = s
            .descendants()
            .filter(|n| n.has_tag_name("figure"))
            .map(|f| {
                assert!(
                    f.children().any(|n| n.tag_name().name() == "svg"),
                    "a figure without its SVG"
                );
                format!("{}_{}.svg", c.case.id, f.attribute("data-plot").unwrap())
            })
            .collect();
        inline.sort();
        assert_eq!(inline, files, "{}", c.case.id);
        assert!(files.len() >= 3, "{files:?}");
        // The failing row's verdict is there, marked.
        let fails = s
            .descendants()
            .filter(|n| n.has_tag_name("td") && n.attribute("class") == Some("fail"))
            .count();
        let want = c.rows.iter().filter(|r| r.verdict == Verdict::Fail).count();
        assert!(fails >= want, "{}: {fails} < {want}", c.case.id);
    }
}

#[test]
fn a_merged_report_keeps_each_shards_provenance_and_writes_junit_and_html() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("beam.toml"), SCENE).unwrap();
    let suite = Suite::from_toml(SUITE, "formats.toml", dir.path()).unwrap();
    let shard = |i: usize| {
        let out = dir.path().join(format!("shard{i}"));
        crosscheck::run_suite(
            &suite,
            &CrosscheckOptions {
                out: out.clone(),
                final_out: out,
                jobs: 1,
                shard: Some((i, 2)),
                keep: false,
                progress: false,
            },
        )
        .unwrap()
    };
    // Shards of one night start at different times (here within a second: set apart).
    let (one, mut two) = (shard(1), shard(2));
    two.provenance[0].start_utc = "2000-01-01T00:00:00Z".into();
    // Given in the other order: the merge sorts them.
    let merged = Report::merge(vec![two, one]).unwrap();
    let shards: Vec<_> = merged.provenance.iter().map(|p| p.shard).collect();
    assert_eq!(shards, [Some((1, 2)), Some((2, 2))]);
    // Cases go to shards round robin: lin to 1, tight to 2; each case's JUnit suite carries the
    // start time of the shard that ran it.
    let out = dir.path().join("merged");
    report::write_all(&out, &merged).unwrap();
    let text = std::fs::read_to_string(out.join("report.junit.xml")).unwrap();
    let doc = parse(&text);
    for (k, case) in ["lin", "tight"].into_iter().enumerate() {
        let s = doc
            .descendants()
            .find(|n| n.has_tag_name("testsuite") && n.attribute("name") == Some(case))
            .unwrap();
        let start = s
            .descendants()
            .find(|n| n.attribute("name") == Some("start_utc"))
            .and_then(|n| n.attribute("value"))
            .unwrap();
        assert_eq!(start, merged.provenance[k].start_utc, "{case}");
        assert_eq!(start == "2000-01-01T00:00:00Z", k == 1, "{case}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("- shard 1/2: bbr-dem ") && md.contains("- shard 2/2: bbr-dem "));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let doc = parse(&html);
    let cases: Vec<&str> = doc
        .descendants()
        .filter_map(|n| n.attribute("data-case"))
        .collect();
    assert_eq!(cases, ["lin", "tight"]);
}
