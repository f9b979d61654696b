//! The load cases on the outside codes (`--features crosscheck`, the codes installed):
//! compare/load_cases.toml's cases, every engine held to the exact answer of its own law on the
//! case's own measures (YADE on the eccentric, torsion and cantilever parallel-bond beams against
//! native-incremental; YADE, LIGGGHTS and LAMMPS on the central axial pull and four-point beams
//! against native-newton). Each case must PASS, and its case measures must be among the rows
//! that passed (a case whose own measures were never compared would pass vacuously).
#![cfg(feature = "crosscheck")]

use bbr_dem::crosscheck::{self, compare::Verdict, suite::Suite};
use std::path::Path;

fn check(case_id: &str, own: &[&str]) {
    let suite = Suite::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/load_cases.toml"))
        .expect("load_cases suite");
    let case = suite.cases.iter().find(|c| c.id == case_id).expect("case");
    let model = crosscheck::case_model(case).expect("scene of the case");
    let mut cr = crosscheck::case_report(case, &model);
    cr.records = crosscheck::all_engines(case, model.bond_model)
        .iter()
        .map(|e| crosscheck::run_engine(case, &model, e, None, false))
        .collect();
    cr.complete = true;
    cr.rows = crosscheck::case_rows(&cr);
    let failed: Vec<String> = cr
        .rows
        .iter()
        .filter(|r| r.verdict == Verdict::Fail)
        .map(|r| {
            format!(
                "{} vs {} {}: {:?} ({})",
                r.a, r.b, r.measure, r.relative_difference, r.note
            )
        })
        .collect();
    assert!(failed.is_empty(), "{case_id} FAILs:\n{}", failed.join("\n"));
    // Every outside code of the case is held to its reference on each of the case's measures
    // (native-newton on the parallel bond only sizes the path term: shown, not held).
    let outside = case
        .engines
        .iter()
        .filter(|e| bbr_dem::engine::capabilities(e).is_some_and(|c| c.external));
    for engine in outside {
        for m in own {
            let held = cr
                .rows
                .iter()
                .any(|r| &r.a == engine && r.measure == *m && r.verdict == Verdict::Pass);
            assert!(held, "{case_id}: {engine} has no passing {m} row");
        }
    }
}

#[test]
fn eccentric_on_yade() {
    check("eccentric_parallel_full", &["twist_angle"]);
}

#[test]
fn torsion_on_yade() {
    check(
        "torsion_parallel_full",
        &["twist_angle", "twist_rate", "torque"],
    );
}

#[test]
fn cantilever_on_yade() {
    check(
        "cantilever_parallel_full",
        &["tip_deflection", "root_sigma11_top"],
    );
}

#[test]
fn axial_pull_on_yade_liggghts_lammps() {
    check(
        "axial_pull_central_full",
        &["elongation", "axial_strain", "lateral_strain"],
    );
}

#[test]
fn four_point_on_yade_liggghts_lammps() {
    check("four_point_central_full", &["curvature", "sigma11_bottom"]);
}
