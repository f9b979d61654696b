//! `study stability`: hard cases for the solvers, each with a defined outcome that is checked:
//! the run converges to the exact answer within a stated tolerance, or it stops with a named
//! error before producing a number. `tests/stability.rs` asserts every case; the subcommand
//! writes the same outcomes as a report.
//!
//! Tolerances (derived, not fitted):
//! - The explicit run stops at a relative residual r = |unbalanced force| / |load| <= tol. The
//!   displacement error is K^-1 times that force; the load excites mainly the lowest mode, whose
//!   compliance is the beam's, so the relative deflection error is about r. The bound used is
//!   `ERROR_PER_RESIDUAL` = 10 times r (higher modes in the residual have smaller compliance).
//! - A residual force on a ball held only by soft bonds moves it more: the bound is multiplied by
//!   the spread of the bonds' normal stiffness, k_max / k_min (1 for a uniform beam).
//! - The explicit engine is geometrically exact, the exact solve small-strain: they differ at first
//!   order in the bonds' relative displacement |u_j - u_i| / L0 (strain and rotation of the bond),
//!   taken at its largest over the bonds of the exact answer. Linear-regime cases run at
//!   `LINEAR_LOAD` of the BBR load, where it is ~1e-7 for a uniform beam, and add it to the
//!   tolerance.
//! - Force balance at large deflection: the bond forces cancel in pairs, so the support
//!   reactions minus the load equal the sum of the z residuals on the free balls, at most
//!   sqrt(free DOFs) * r * |load| (Cauchy-Schwarz).

mod large_load;

use crate::engine::{self, RunOptions};
use crate::error::{Error, Result};
use crate::measure::Measures;
use crate::model::spec::Scene;
use crate::model::Model;
use crate::result::RunResult;
use crate::solver::{explicit, implicit};
use serde::Serialize;
use std::collections::BTreeMap;

/// Midspan deflection over span of the paper beam at its 0.98 N (exact solve, README: 2.8808e-4
/// m over 101.5 mm): the "BBR load" of any beam is the load that bends it this far.
pub const BBR_DEFLECTION_PER_SPAN: f64 = 2.838e-3;

/// Factor on the BBR load for comparisons with the small-strain exact solve.
pub const LINEAR_LOAD: f64 = 1e-5;

/// Residual tolerance of the explicit runs.
pub const RESIDUAL_TOLERANCE: f64 = 1e-9;

/// Relative deflection error allowed per unit of residual (see the module doc).
pub const ERROR_PER_RESIDUAL: f64 = 10.0;

/// Case ids, in report order.
/// A case's runner.
pub type Runner = fn() -> Result<Outcome>;

/// Every case, in report order, with its runner: a case cannot be listed without one.
pub const CASES: &[(&str, Runner)] = &[
    ("dt_0.9_fire2", || dt_case("dt_0.9_fire2", 0.9, "fire2")),
    ("dt_1.0_fire2", || dt_case("dt_1.0_fire2", 1.0, "fire2")),
    ("dt_1.1_fire2", || dt_case("dt_1.1_fire2", 1.1, "fire2")),
    ("dt_0.9_local", || dt_case("dt_0.9_local", 0.9, "local")),
    ("dt_1.0_local", || dt_case("dt_1.0_local", 1.0, "local")),
    ("dt_1.1_local", || dt_case("dt_1.1_local", 1.1, "local")),
    ("contrast_1e3", || contrast_case("contrast_1e3", 1e3)),
    ("contrast_1e6", || contrast_case("contrast_1e6", 1e6)),
    ("slender_l_over_h_100", slender_case),
    ("one_layer_parallel", one_layer_parallel),
    ("one_layer_central", one_layer_central),
    ("polydisperse_ratio_3", polydisperse),
    ("load_100x", large_load::load_100x),
    ("load_100x_central", large_load::load_100x_central),
    ("rigid_body_mode", rigid_body_mode),
    ("mechanism_central", mechanism_central),
    ("single_precision", single_precision),
];

#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    pub id: String,
    pub description: String,
    /// What must happen, in words.
    pub expected: String,
    /// What happened.
    pub observed: String,
    pub passed: bool,
    /// The numbers behind the verdict.
    pub values: BTreeMap<String, f64>,
}

impl Outcome {
    fn new(id: &str, description: &str, expected: String) -> Outcome {
        Outcome {
            id: id.into(),
            description: description.into(),
            expected,
            observed: String::new(),
            passed: false,
            values: BTreeMap::new(),
        }
    }
    fn value(&mut self, k: &str, v: f64) {
        self.values.insert(k.into(), v);
    }
}

/// A beam of the paper's materials: `bond` is the [bond] table body, `extra` more TOML.
pub fn beam(nx: usize, ny: usize, nz: usize, bond: &str, extra: &str) -> Result<Model> {
    let text = format!(
        "name = \"stability\"\n[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.0005\n{extra}\n\
         [material]\nyoungs_modulus_pa = 192.8e6\ndensity_kg_m3 = 1030.0\n[bond]\n{bond}\n\
         [load]\ntotal_force_n = 1.0\n"
    );
    let scene = Scene::from_toml(&text, "stability scene")?;
    Model::from_scene(&scene)
}

/// Inserts `[[material.layer]]` tables into a scene's extra text (they must follow [material]).
fn with_layers(nx: usize, ny: usize, nz: usize, bond: &str, layers: &str) -> Result<Model> {
    let text = format!(
        "name = \"stability\"\n[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.0005\n\
         [material]\nyoungs_modulus_pa = 192.8e6\ndensity_kg_m3 = 1030.0\n{layers}\n[bond]\n{bond}\n\
         [load]\ntotal_force_n = 1.0\n"
    );
    let scene = Scene::from_toml(&text, "stability scene")?;
    Model::from_scene(&scene)
}

pub const PARALLEL: &str = "model = \"parallel-bond\"\nalpha = 1.0941";
pub const CENTRAL: &str = "model = \"central\"";

/// The model scaled to `factor` times its BBR load (see `BBR_DEFLECTION_PER_SPAN`).
pub fn at_bbr_load(model: &Model, factor: f64) -> Result<Model> {
    let r = implicit::solve(model)?;
    let d = Measures::of(model, &r).deflection_m;
    let scale = BBR_DEFLECTION_PER_SPAN * model.beam.span_m / d;
    Ok(model.with_load_scale(scale * factor))
}

pub fn options(pairs: &[(&str, String)]) -> RunOptions {
    let mut o = RunOptions {
        time_limit_s: 120.0,
        ..RunOptions::default()
    };
    for (k, v) in pairs {
        o.settings.insert(k.to_string(), v.clone());
    }
    o
}

fn deflection(model: &Model, r: &RunResult) -> f64 {
    Measures::of(model, r).deflection_m
}

/// Runs native-explicit through the engine entry (the checks a user run gets).
pub fn explicit_run(model: &Model, pairs: &[(&str, String)]) -> Result<RunResult> {
    let eng = engine::by_name(explicit::NAME)?;
    engine::run(eng.as_ref(), model, &options(pairs))
}

/// Largest over smallest normal stiffness of the bonds: a residual force on a ball held only by
/// the softest bonds moves it that much more than one on the stiffest (the compliance spread
/// that turns a residual into a displacement error).
pub fn stiffness_spread(model: &Model) -> f64 {
    let (lo, hi) = model
        .bonds
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), b| {
            let k = b.stiffness.kn_n_per_m;
            (lo.min(k), hi.max(k))
        });
    if lo > 0.0 && lo.is_finite() {
        hi / lo
    } else {
        1.0
    }
}

/// Largest |u_j - u_i| / L0 over the bonds of a small-strain answer: the size of the first-order
/// geometric terms the small-strain solve leaves out.
pub fn max_bond_relative_displacement(model: &Model, exact: &RunResult) -> f64 {
    let u = &exact.displacement_m;
    model
        .bonds
        .iter()
        .map(|b| {
            let d: f64 = (0..3).map(|a| (u[b.j][a] - u[b.i][a]).powi(2)).sum();
            d.sqrt() / b.rest_length_m
        })
        .fold(0.0, f64::max)
}

/// The tolerance of an explicit run stopped at residual `residual_tol` against the exact solve
/// of a linear-regime model: 10 r k_max / k_min + max |u_j - u_i| / L0 (see the module doc).
pub fn linear_tolerance(model: &Model, residual_tol: f64, exact: &RunResult) -> f64 {
    ERROR_PER_RESIDUAL * residual_tol * stiffness_spread(model)
        + max_bond_relative_displacement(model, exact)
}

/// Explicit against exact in the linear regime; the outcome passes when the run converges and
/// agrees within `linear_tolerance`.
fn converges_to_exact(
    o: &mut Outcome,
    model: &Model,
    pairs: &[(&str, String)],
) -> Result<Option<RunResult>> {
    let exact = implicit::solve(model)?;
    let d_exact = deflection(model, &exact);
    let residual_tol = pairs
        .iter()
        .find(|(k, _)| *k == "tolerance")
        .and_then(|(_, v)| v.parse::<f64>().ok())
        .unwrap_or(RESIDUAL_TOLERANCE);
    let tol = linear_tolerance(model, residual_tol, &exact);
    o.value(
        "max_bond_relative_displacement",
        max_bond_relative_displacement(model, &exact),
    );
    o.value("stiffness_spread", stiffness_spread(model));
    o.value("exact_deflection_m", d_exact);
    o.value(
        "exact_residual",
        exact.convergence.residual.unwrap_or(f64::NAN),
    );
    o.value("tolerance", tol);
    match explicit_run(model, pairs) {
        Ok(r) => {
            let d = deflection(model, &r);
            let err = (d / d_exact - 1.0).abs();
            o.value("explicit_deflection_m", d);
            o.value(
                "explicit_small_strain_residual",
                small_strain_residual(model, &r),
            );
            o.value("relative_error", err);
            o.value("steps", r.convergence.steps.unwrap_or(0) as f64);
            o.passed = r.convergence.converged && err <= tol;
            o.observed = format!(
                "{} after {} steps; deflection {d:.6e} m vs exact {d_exact:.6e} m: error {err:.2e} \
                 (tolerance {tol:.1e})",
                if r.convergence.converged {
                    "converged"
                } else {
                    "NOT converged"
                },
                r.convergence.steps.unwrap_or(0)
            );
            Ok(Some(r))
        }
        Err(e) => {
            o.observed = format!("error: {e}");
            Ok(None)
        }
    }
}

/// The small-strain residual of a run's displacements and rotations: the exact solve's measure
/// of equilibrium applied to another engine's answer.
pub fn small_strain_residual(model: &Model, r: &RunResult) -> f64 {
    let rot = r.rotation_rad.as_deref();
    let forces: Vec<_> = model
        .bonds
        .iter()
        .map(|b| crate::model::law::bond_force(model, b, &r.displacement_m, rot))
        .collect();
    crate::model::law::relative_residual(model, rot.is_some(), &forces)
}

fn tol_pairs(extra: &[(&'static str, String)]) -> Vec<(&'static str, String)> {
    let mut v = vec![("tolerance", RESIDUAL_TOLERANCE.to_string())];
    for (k, val) in extra {
        v.retain(|(k0, _)| k0 != k);
        v.push((k, val.clone()));
    }
    v
}

/// Residual tolerance of the stiffness-contrast cases: the error bound grows with the contrast,
/// so they run closer to equilibrium.
pub const CONTRAST_RESIDUAL_TOLERANCE: f64 = 1e-12;

/// The base beam of the time-step cases: 24 x 3 x 3 parallel-bond balls in the linear regime.
pub fn base_beam() -> Result<Model> {
    at_bbr_load(&beam(24, 3, 3, PARALLEL, "")?, LINEAR_LOAD)
}

/// The stability bound of `model` under `damping` (what `dt` is compared with).
pub fn dt_bound_s(model: &Model, damping: &str) -> Result<f64> {
    let s = explicit::Settings::from_settings(
        &options(&[("damping", damping.into())]).settings,
        explicit::NAME,
    )?;
    Ok(explicit::plan(model, &s)?.dt_limit_s)
}

fn dt_case(id: &str, factor: f64, damping: &str) -> Result<Outcome> {
    let model = base_beam()?;
    let bound = dt_bound_s(&model, damping)?;
    let dt = factor * bound;
    let desc = format!(
        "24 x 3 x 3 parallel-bond beam at {LINEAR_LOAD:e} of its BBR load, damping {damping}, dt = {factor} x \
         the stability bound"
    );
    let base = tol_pairs(&[("damping", damping.into()), ("dt", format!("{dt:e}"))]);
    if factor <= 1.0 {
        let mut o = Outcome::new(
            id,
            &desc,
            "converges to the exact solve within 10 x residual tolerance x stiffness spread + max bond |du|/L0".into(),
        );
        o.value("dt_s", dt);
        o.value("dt_bound_s", bound);
        converges_to_exact(&mut o, &model, &base)?;
        return Ok(o);
    }
    let mut o = Outcome::new(
        id,
        &desc,
        "refused before any step with an error naming `dt` and the stability bound; with force_dt=true \
         either a named divergence error or the exact answer, never a wrong number"
            .into(),
    );
    o.value("dt_s", dt);
    o.value("dt_bound_s", bound);
    let refused = match explicit_run(&model, &base) {
        Err(Error::Input { field, message, .. })
            if field == "dt" && message.contains("stability bound") =>
        {
            true
        }
        Err(e) => {
            o.observed = format!("unexpected error: {e}");
            return Ok(o);
        }
        Ok(_) => {
            o.observed = "ran without force_dt (should have been refused)".into();
            return Ok(o);
        }
    };
    let mut forced = base.clone();
    forced.push(("force_dt", "true".into()));
    forced.push(("max_steps", "200000".into()));
    let exact = implicit::solve(&model)?;
    let d_exact = deflection(&model, &exact);
    let tol = linear_tolerance(&model, RESIDUAL_TOLERANCE, &exact);
    o.value("tolerance", tol);
    let forced_outcome = match explicit_run(&model, &forced) {
        Err(Error::Numerical(m)) if m.contains("diverged") => Some(format!(
            "forced: diverged with a named error ({})",
            first_words(&m, 18)
        )),
        Err(e) => {
            o.observed = format!("refused; forced: unexpected error {e}");
            None
        }
        Ok(r) => {
            let err = (deflection(&model, &r) / d_exact - 1.0).abs();
            o.value("forced_relative_error", err);
            if r.convergence.converged && err <= tol {
                Some(format!(
                    "forced: stable (the bound is conservative here), converged to the exact answer, error {err:.2e}"
                ))
            } else {
                o.observed = format!(
                    "refused; forced: returned a number {} the exact answer (error {err:.2e}, converged {})",
                    if err <= tol { "at" } else { "away from" },
                    r.convergence.converged
                );
                None
            }
        }
    };
    if let (true, Some(f)) = (refused, forced_outcome) {
        o.passed = true;
        o.observed = format!("refused without force_dt (error names dt and the bound); {f}");
    }
    Ok(o)
}

fn first_words(s: &str, n: usize) -> String {
    let w: Vec<&str> = s.split_whitespace().take(n).collect();
    format!("{} ...", w.join(" "))
}

fn contrast_case(id: &str, contrast: f64) -> Result<Outcome> {
    let layers =
        format!("[[material.layer]]\niz_from = 0\niz_to = 1\nmodulus_factor = {contrast:e}");
    let model = at_bbr_load(&with_layers(24, 3, 4, PARALLEL, &layers)?, LINEAR_LOAD)?;
    let mut o = Outcome::new(
        id,
        &format!(
            "24 x 3 x 4 parallel-bond beam, the lower two layers {contrast:e} times stiffer than the upper two, \
             fire2, linear regime"
        ),
        "converges to the exact solve within 10 x residual tolerance (1e-12) x stiffness spread + max bond |du|/L0".into(),
    );
    converges_to_exact(
        &mut o,
        &model,
        &tol_pairs(&[
            ("max_steps", "3000000".into()),
            ("tolerance", CONTRAST_RESIDUAL_TOLERANCE.to_string()),
        ]),
    )?;
    Ok(o)
}

fn slender_case() -> Result<Outcome> {
    // L/h = (nx - 1) d / (nz d) = 200 / 2.
    let model = at_bbr_load(&beam(201, 2, 2, PARALLEL, "")?, LINEAR_LOAD)?;
    let mut o = Outcome::new(
        "slender_l_over_h_100",
        "201 x 2 x 2 parallel-bond beam (span / depth = 100), fire2, linear regime",
        "converges to the exact solve within 10 x residual tolerance x stiffness spread + max bond |du|/L0".into(),
    );
    o.value("span_over_depth", model.beam.span_m / model.beam.height_m);
    // The slender beam is where beam theory holds: the exact answer against the discrete
    // Timoshenko value (I (1 - 1/n^2), bond bending), a closed form independent of both solvers.
    let theory = crate::theory::Theory::of(&model);
    let exact = Measures::of(&model, &implicit::solve(&model)?).deflection_m;
    o.value(
        "exact_vs_discrete_timoshenko",
        (exact - theory.timoshenko_discrete_m) / theory.timoshenko_discrete_m,
    );
    converges_to_exact(
        &mut o,
        &model,
        &tol_pairs(&[("max_steps", "5000000".into())]),
    )?;
    Ok(o)
}

fn one_layer_parallel() -> Result<Outcome> {
    let model = at_bbr_load(&beam(24, 3, 1, PARALLEL, "")?, LINEAR_LOAD)?;
    let mut o = Outcome::new(
        "one_layer_parallel",
        "24 x 3 x 1 parallel-bond beam: one layer of balls, bending carried by the bond springs KB alone",
        "converges to the exact solve within 10 x residual tolerance x stiffness spread + max bond |du|/L0; \
         the exact solve matches bending by KB alone within d/span"
            .into(),
    );
    let theory = crate::theory::Theory::of(&model);
    let exact = implicit::solve(&model)?;
    let d_exact = deflection(&model, &exact);
    // Beam theory ignores the load's local effect, of order d / span.
    let theory_err = (d_exact / theory.timoshenko_discrete_m - 1.0).abs();
    let theory_tol = model.beam.spacing_m / model.beam.span_m;
    o.value(
        "theory_kb_bending_deflection_m",
        theory.timoshenko_discrete_m,
    );
    o.value("exact_vs_theory", theory_err);
    o.value("exact_vs_theory_tolerance", theory_tol);
    converges_to_exact(&mut o, &model, &tol_pairs(&[]))?;
    o.passed &= theory_err <= theory_tol;
    o.observed += &format!(
        "; exact vs bending by KB alone (Timoshenko, sum KB d): {theory_err:.2e} (tolerance d/span = {theory_tol:.1e})"
    );
    Ok(o)
}

fn refused_before_any_step(o: &mut Outcome, model: &Model, must_name: &[&str]) -> Result<()> {
    let s = explicit::Settings::from_settings(&options(&[]).settings, explicit::NAME)?;
    let mut steps = 0u64;
    let r = explicit::solve_observed(model, &s, &options(&[]).control(), &mut |_| steps += 1);
    o.value("force_passes_before_refusal", steps as f64);
    match r {
        Err(Error::Singular(m)) if must_name.iter().all(|w| m.contains(w)) && steps == 0 => {
            o.passed = true;
            o.observed = format!("refused before any step: {m}");
        }
        Err(e) => o.observed = format!("error after {steps} force passes: {e}"),
        Ok(r) => {
            o.observed = format!(
                "ran {} steps and returned a number",
                r.convergence.steps.unwrap_or(0)
            )
        }
    }
    Ok(())
}

fn one_layer_central() -> Result<Outcome> {
    let model = beam(24, 3, 1, CENTRAL, "")?;
    let mut o = Outcome::new(
        "one_layer_central",
        "24 x 3 x 1 central-spring lattice: one layer, no spring out of its plane",
        "refused before any step: a mechanism, naming a ball free along z".into(),
    );
    refused_before_any_step(&mut o, &model, &["mechanism", "free to move"])?;
    Ok(o)
}

fn polydisperse() -> Result<Outcome> {
    let perturbed = "perturbation_m = 2.5e-5\nradius_ratio = 3.0\nseed = 7";
    let model = at_bbr_load(&beam(24, 3, 3, PARALLEL, perturbed)?, LINEAR_LOAD)?;
    let mono = base_beam()?;
    let mut o = Outcome::new(
        "polydisperse_ratio_3",
        "24 x 3 x 3 parallel-bond beam, radii drawn in [d/6, d/2], centres moved by up to d/20, without mass \
         scaling (the smallest balls set the step)",
        "the step bound is below the equal-ball beam's, and the run converges to the exact solve within \
         10 x residual tolerance x stiffness spread + max bond |du|/L0"
            .into(),
    );
    let plain = [("mass_scaling", "false".to_string())];
    let s_poly = explicit::Settings::from_settings(&options(&plain).settings, explicit::NAME)?;
    let dt_poly = explicit::plan(&model, &s_poly)?.dt_limit_s;
    let dt_mono = explicit::plan(&mono, &s_poly)?.dt_limit_s;
    o.value("dt_bound_s", dt_poly);
    o.value("dt_bound_equal_balls_s", dt_mono);
    converges_to_exact(
        &mut o,
        &model,
        &tol_pairs(&[
            ("mass_scaling", "false".into()),
            ("max_steps", "5000000".into()),
        ]),
    )?;
    o.passed &= dt_poly < dt_mono;
    o.observed += &format!("; dt bound {dt_poly:.3e} s vs equal balls {dt_mono:.3e} s");
    Ok(o)
}

/// Agreement required between two geometrically exact runs at large deflection: the full-load
/// tolerance of the cross-check suites (compare/quick.toml). It is a requirement, not a bound
/// from the residual: the incremental shear law (YADE's, carried by rotating the accumulated
/// shear force) depends on the path, so two dampings reach equilibria that differ by more than
/// their residuals.
pub const LARGE_DEFLECTION_AGREEMENT: f64 = 1e-4;

pub fn large_deflection_tolerance() -> f64 {
    LARGE_DEFLECTION_AGREEMENT
}

fn rigid_body_mode() -> Result<Outcome> {
    let mut model = base_beam()?;
    // Remove the x pin of ball (0,0,0): the beam can slide along its axis.
    let p = model
        .particles
        .iter()
        .position(|p| p.grid == [0, 0, 0])
        .expect("ball (0,0,0)");
    model.fixed[p][0] = false;
    let mut o = Outcome::new(
        "rigid_body_mode",
        "24 x 3 x 3 parallel-bond beam with the x pin of ball (0,0,0) removed",
        "refused before any step, naming the free mode (translation along x)".into(),
    );
    refused_before_any_step(&mut o, &model, &["rigid-body modes", "translation along x"])?;
    Ok(o)
}

fn mechanism_central() -> Result<Outcome> {
    let model = beam(12, 3, 3, "model = \"central\"\ndiagonals = false", "")?;
    let mut o = Outcome::new(
        "mechanism_central",
        "12 x 3 x 3 central lattice with nearest-neighbour springs only (no face diagonals)",
        "refused before any step, naming the free modes (shear of the lattice cells)".into(),
    );
    refused_before_any_step(&mut o, &model, &["mechanism", "shear"])?;
    Ok(o)
}

fn single_precision() -> Result<Outcome> {
    let model = base_beam()?;
    let mut o = Outcome::new(
        "single_precision",
        "single precision against double",
        "not offered: every engine computes in f64; asking native-explicit for single precision is refused \
         with the accepted settings named"
            .into(),
    );
    match explicit_run(&model, &[("precision", "single".into())]) {
        Err(Error::Input { field, message, .. })
            if field == "precision" && message.contains("unknown setting") =>
        {
            let offered = explicit::Settings::KEYS
                .iter()
                .any(|k| k.contains("precision") || k.contains("f32"));
            o.passed = !offered;
            o.observed = format!("not offered: --set precision=single is refused ({message})");
        }
        Err(e) => o.observed = format!("unexpected error: {e}"),
        Ok(_) => o.observed = "a precision setting was accepted: test the f32 path instead".into(),
    }
    Ok(o)
}

/// Runs one case by id.
pub fn run_case(id: &str) -> Result<Outcome> {
    match CASES.iter().find(|(c, _)| *c == id) {
        Some((_, runner)) => runner(),
        None => Err(Error::input(
            "study stability",
            "--case",
            format!(
                "unknown case \"{id}\" (accepted: {})",
                CASES.iter().map(|(c, _)| *c).collect::<Vec<_>>().join(", ")
            ),
        )),
    }
}

/// The report: JSON of every outcome and a markdown table.
pub fn markdown(outcomes: &[Outcome]) -> String {
    let passed = outcomes.iter().filter(|o| o.passed).count();
    let mut s = format!(
        "# Stability suite\n\n{passed} of {} cases behave as defined. Residual tolerance {RESIDUAL_TOLERANCE:e}; \
         linear-regime cases at {LINEAR_LOAD:e} of the BBR load (the load that bends a beam to deflection / \
         span = {BBR_DEFLECTION_PER_SPAN}, the paper beam's at 0.98 N).\n\n\
         | case | scene | expected | observed | verdict |\n|---|---|---|---|---|\n",
        outcomes.len()
    );
    for o in outcomes {
        s += &format!(
            "| {} | {} | {} | {} | {} |\n",
            o.id,
            o.description,
            o.expected,
            o.observed.replace('|', "/").replace('\n', " "),
            if o.passed { "PASS" } else { "FAIL" }
        );
    }
    s
}
