//! The failure path against YADE's CohFrict with fragile cohesion: the same beam driven down at
//! midspan, the first bond to break, the step and the load at which it breaks. Runs with
//! `cargo test --features crosscheck --test failure_crosscheck` (under half a minute each).
//!
//! Both codes integrate the same beam with the same time step from the same start, so the first
//! break is resolved to the step: the break steps may differ by one (a bond that reaches its
//! strength within round-off of a step boundary), and the loads at the break by less than the
//! load one step adds (the slope of bbr-dem's own curve just before the break), or the step
//! agreement says nothing. Each run prints both.
#![cfg(feature = "crosscheck")]

use bbr_dem::engine::yade::failure as yade_failure;
use bbr_dem::engine::RunOptions;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::solver::explicit;
use bbr_dem::solver::failure::{self, FailureSettings};

fn compare(scene: &str) {
    let model = Model::from_scene(&Scene::load(std::path::Path::new(scene)).unwrap()).unwrap();
    let mut opts = RunOptions::default();
    opts.settings.insert("stop_after_breaks".into(), "1".into());
    let fs = FailureSettings::from_settings(&opts.settings).unwrap();
    let plan = explicit::plan(&model, &fs.base).unwrap();
    let ours = failure::run(&model, &fs, &opts.control()).unwrap();
    let b = ours.breaks.first().expect("bbr-dem: a bond broke");
    let dir = tempfile::Builder::new()
        .prefix("bbr-dem-yade-failure-")
        .tempdir()
        .unwrap()
        .keep();
    let start_s = failure::drive_start_s(&fs, &plan);
    let yade = yade_failure::first_break(
        &model,
        plan.dt_s,
        fs.base.local_coefficient,
        start_s,
        b.step * 2 + 1000,
        &dir,
    )
    .unwrap();
    let y = yade.first_break.expect("YADE: a bond broke");
    let ours_at_step: Vec<usize> = ours
        .breaks
        .iter()
        .filter(|x| x.step == b.step)
        .map(|x| x.bond)
        .collect();
    let yade_bonds: Vec<usize> = y.bonds.iter().map(|x| x.0).collect();
    eprintln!(
        "{scene}: bbr-dem first break bonds {ours_at_step:?} at step {} load {:.6e} N; YADE bonds {yade_bonds:?} at step {} load {:.6e} N ({:.1} s); run dir {}",
        b.step, b.load_n, y.step, y.load_n, yade.wall_s, dir.display()
    );
    // The beam is symmetric about midspan: a mirror pair of bonds reaches its strength in the
    // same step, and round-off decides whether one or both break in it. The first breaks must
    // share a bond.
    assert!(
        yade_bonds.iter().any(|k| ours_at_step.contains(k)),
        "YADE broke {yade_bonds:?}, bbr-dem {ours_at_step:?}"
    );
    assert!(
        y.step.abs_diff(b.step) <= 1,
        "step {} vs {}: more than one step apart",
        y.step,
        b.step
    );
    // The load one step adds just before the break, from the last two points of bbr-dem's
    // curve up to it (the break step's point is always kept).
    let before: Vec<_> = ours.curve.iter().filter(|c| c.step <= b.step).collect();
    let (p1, p2) = (before[before.len() - 2], before[before.len() - 1]);
    let per_step_n = (p2.load_n - p1.load_n) / (p2.step - p1.step) as f64;
    let gap_n = (y.load_n - b.load_n).abs();
    eprintln!(
        "{scene}: load gap {gap_n:.3e} N ({:.2e} relative), one step adds {per_step_n:.3e} N \
         ({:.2e})",
        gap_n / b.load_n,
        per_step_n / b.load_n
    );
    assert!(
        per_step_n > 0.0 && gap_n < per_step_n,
        "load {} vs {} N: {gap_n:e} N apart, one step adds {per_step_n:e} N",
        y.load_n,
        b.load_n
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn yade_breaks_the_same_first_parallel_bond_model_bond_at_the_same_load() {
    compare("compare/scenes/crosscheck_failure_parallel.toml");
}

#[test]
fn yade_breaks_the_same_first_central_spring_at_the_same_load() {
    compare("compare/scenes/crosscheck_failure_central.toml");
}
