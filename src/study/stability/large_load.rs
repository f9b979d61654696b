//! The large-load cases of the stability suite: 100 x the BBR load (deflection / span ~ 0.28),
//! where the geometrically exact engines part from small strain by ~10 %, held to native-newton:
//! the incremental parallel bond within its measured gap to the total law, the hyperelastic
//! central lattice within the residual's error bound.

use super::{
    at_bbr_load, beam, deflection, explicit_run, large_deflection_tolerance, options, tol_pairs,
    Outcome, CENTRAL, ERROR_PER_RESIDUAL, PARALLEL, RESIDUAL_TOLERANCE,
};
use crate::engine;
use crate::error::Result;
use crate::measure::Measures;
use crate::model::Model;
use crate::result::RunResult;
use crate::solver::implicit;

/// The largest relative deflection gap, at 100 x the BBR load (deflection / span ~ 0.28), between
/// the incremental parallel bond (native-explicit, three dampings) and the total law native-newton
/// solves: the two agree in small strain and differ at second order in the bond rotations
/// (src/solver/newton/law.rs). Measured on 2026-12-22: 1.1e-4 (the dampings among themselves:
/// 6e-6); the bound is about 3x that.
pub const INCREMENTAL_TOTAL_GAP_100X: f64 = 3e-4;

/// The geometrically exact static answer (native-newton, default settings).
fn newton_run(model: &Model) -> Result<RunResult> {
    let eng = engine::by_name(crate::solver::newton::NAME)?;
    engine::run(eng.as_ref(), model, &options(&[]))
}

/// The central lattice at 100 x its BBR load: hyperelastic, so the explicit engine's answer is
/// native-newton's whatever the damping, within the residual's error bound.
pub fn load_100x_central() -> Result<Outcome> {
    let model = at_bbr_load(&beam(24, 3, 3, CENTRAL, "")?, 100.0)?;
    let mut o = Outcome::new(
        "load_100x_central",
        "24 x 3 x 3 central-spring beam at 100 x its BBR load, native-explicit (fire2 with mass \
         scaling, and local damping) against native-newton",
        format!(
            "both converge; the lattice is hyperelastic, so each explicit answer is the Newton \
             equilibrium within {ERROR_PER_RESIDUAL} x the residual tolerance"
        ),
    );
    let tolerance = ERROR_PER_RESIDUAL * RESIDUAL_TOLERANCE;
    o.value("tolerance", tolerance);
    let newton = newton_run(&model)?;
    let d_newton = deflection(&model, &newton);
    o.value("newton_deflection_m", d_newton);
    o.value(
        "deflection_over_small_strain",
        d_newton / deflection(&model, &implicit::solve(&model)?),
    );
    let mut ok = newton.convergence.converged;
    let mut notes = vec![format!(
        "native-newton {d_newton:.9e} m in {} iterations",
        newton.convergence.steps.unwrap_or(0)
    )];
    let mut worst = 0.0f64;
    for damping in ["fire2", "local"] {
        let r = explicit_run(
            &model,
            &tol_pairs(&[("damping", damping.into()), ("max_steps", "5000000".into())]),
        )?;
        let d = deflection(&model, &r);
        let err = (d / d_newton - 1.0).abs();
        worst = worst.max(err);
        ok &= r.convergence.converged;
        o.value(&format!("{damping}_deflection_m"), d);
        notes.push(format!(
            "{damping}: {} in {} steps, {d:.9e} m, {err:.1e} from native-newton",
            if r.convergence.converged {
                "converged"
            } else {
                "NOT converged"
            },
            r.convergence.steps.unwrap_or(0)
        ));
    }
    o.value("relative_error", worst);
    o.passed = ok && worst <= tolerance;
    o.observed = notes.join("; ");
    Ok(o)
}

pub fn load_100x() -> Result<Outcome> {
    let model = at_bbr_load(&beam(24, 3, 3, PARALLEL, "")?, 100.0)?;
    let mut o = Outcome::new(
        "load_100x",
        "24 x 3 x 3 parallel-bond beam at 100 x its BBR load (deflection / span ~ 0.28), native-explicit with \
         fire2, local and viscous damping, and native-newton (the total law)",
        "each converges; the support reactions balance the load within sqrt(free DOFs) x residual tolerance; \
         the three dampings agree within the cross-check suites' full-load tolerance (1e-4); native-newton \
         converges and its total law is within the measured incremental-total gap of them"
            .into(),
    );
    let linear = implicit::solve(&model)?;
    let d_lin = deflection(&model, &linear);
    o.value("small_strain_deflection_m", d_lin);
    let mut ds = Vec::new();
    let mut all_ok = true;
    let mut notes = Vec::new();
    for damping in ["fire2", "local", "viscous"] {
        match explicit_run(
            &model,
            &tol_pairs(&[("damping", damping.into()), ("max_steps", "5000000".into())]),
        ) {
            Ok(r) => {
                let m = Measures::of(&model, &r);
                let balance =
                    ((m.reaction_left_n + m.reaction_right_n) / model.total_load_n - 1.0).abs();
                let bound = (model.free_dofs() as f64).sqrt() * RESIDUAL_TOLERANCE;
                o.value(&format!("{damping}_deflection_m"), m.deflection_m);
                o.value(&format!("{damping}_force_balance_error"), balance);
                all_ok &= r.convergence.converged && balance <= bound;
                notes.push(format!(
                    "{damping}: {} in {} steps, deflection {:.7e} m, |reactions / load - 1| = {balance:.1e} \
                     (bound {bound:.1e})",
                    if r.convergence.converged { "converged" } else { "NOT converged" },
                    r.convergence.steps.unwrap_or(0),
                    m.deflection_m
                ));
                ds.push(m.deflection_m);
            }
            Err(e) => {
                all_ok = false;
                notes.push(format!("{damping}: error {e}"));
            }
        }
    }
    // The total law (native-newton) at the same load: its gap to the incremental law's answers.
    match newton_run(&model) {
        Ok(r) if r.convergence.converged => {
            let d_newton = deflection(&model, &r);
            o.value("newton_deflection_m", d_newton);
            let gap = ds
                .iter()
                .fold(0.0f64, |a, &d| a.max((d / d_newton - 1.0).abs()));
            o.value("incremental_total_gap", gap);
            o.value("incremental_total_gap_bound", INCREMENTAL_TOTAL_GAP_100X);
            all_ok &= ds.len() == 3 && gap <= INCREMENTAL_TOTAL_GAP_100X;
            notes.push(format!(
                "native-newton (total law) {d_newton:.7e} m, largest gap to the dampings {gap:.1e} \
                 (measured bound {INCREMENTAL_TOTAL_GAP_100X:.0e})"
            ));
        }
        Ok(r) => {
            all_ok = false;
            notes.push(format!(
                "native-newton NOT converged: {}",
                r.convergence.criterion
            ));
        }
        Err(e) => {
            all_ok = false;
            notes.push(format!("native-newton: error {e}"));
        }
    }
    if ds.len() == 3 {
        let spread = ds
            .iter()
            .fold(0.0f64, |a, &d| a.max((d / ds[0] - 1.0).abs()));
        o.value("damping_spread", spread);
        o.value("tolerance", large_deflection_tolerance());
        o.value("deflection_over_small_strain", ds[0] / d_lin);
        all_ok &= spread <= large_deflection_tolerance();
        notes.push(format!(
            "spread between dampings {spread:.1e} (required {:.0e}; path dependence of the incremental shear law); \
             geometric / small-strain deflection {:.4}",
            large_deflection_tolerance(),
            ds[0] / d_lin
        ));
    }
    o.passed = all_ok;
    o.observed = notes.join("; ");
    Ok(o)
}
