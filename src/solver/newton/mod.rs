//! Geometrically exact statics: Newton-Raphson on the bonded network's total (hyperelastic) bond
//! laws (`law`), with their consistent tangent, load increments and a line search.
//!
//! The unknowns are the displacements and total rotation vectors of the balls (Q_i =
//! exp([theta_i]x)); the loads are dead forces on translations, so the problem is the stationary
//! point of Pi(q) = sum_b U_b(q) - f.u, whose gradient is the residual and whose Hessian (the
//! consistent tangent, symmetric: the laws are derivatives of energies) is assembled and factored
//! with the exact small-strain solver's pieces (`implicit::Factored`): the same METIS
//! nested-dissection ordering and symbolic Cholesky factorization (once), a numeric factorization
//! per iteration, one step of iterative refinement per linear solve.
//!
//! Which law: the central spring U = k (|r| - L0)^2 / 2 (hyperelastic: the equilibrium that
//! LIGGGHTS's harmonic bonds, YADE with ks = kr = 0 and native-explicit reach); for the parallel
//! bond the total law of `law` (shear on the rotated initial contact points, bending and twist on
//! the relative rotation). The explicit engine's parallel bond is incremental (path-dependent);
//! the two agree in small strain, and their gap at full load is measured in tests/newton.rs.
//!
//! Reductions, all exact under large displacement as well: the midspan and mid-width mirrors (each
//! bond energy is invariant under a reflection of the configuration, rotations transforming as
//! pseudovectors, so a symmetric beam under a symmetric load has a symmetric equilibrium, the one
//! reached from the symmetric unloaded state), and the plane row of the parallel-bond lattice (a
//! bond along y between balls of one row moving alike has r = D, psi = 0 and, theta being about y,
//! (Q - I) D = 0: no energy at any in-plane motion; every other bond lies in an x-z plane, whose
//! reflection leaves it unchanged, so it exerts no out-of-plane force). Bonds equal under the
//! reduction (same representatives, signs and geometry: the rows of the plane problem) are
//! evaluated once. Pins dropped by the reduction are restored by the rigid translation that zeroes
//! them, as in the small-strain solve.
//!
//! Stop: |residual| / |load| <= tolerance on the free DOFs of the full model (moments over the
//! ball radius), per load increment.

pub mod esys_law;
pub mod forces;
pub mod incremental;
pub mod incremental_law;
pub mod jet;
pub mod law;

mod network;

use super::implicit::{load_forces, Factored, Refinement};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use network::Network;

/// The engine name.
pub const NAME: &str = "native-newton";

/// How the Newton solve runs.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Relative residual |R| / |f| to stop at, per load increment.
    pub tolerance: f64,
    /// Equal load increments up to the full load.
    pub increments: usize,
    /// Newton iterations allowed per increment.
    pub max_iterations: usize,
    /// Solve on the symmetry-reduced model where the model allows.
    pub reduce: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            tolerance: 1e-12,
            increments: 1,
            max_iterations: 30,
            reduce: true,
        }
    }
}

/// One Newton iteration, for the report and the convergence tests.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Iteration {
    pub increment: usize,
    pub load_fraction: f64,
    pub iteration: usize,
    /// Relative residual at the start of the iteration.
    pub residual: f64,
    /// The rounding floor of the residual at the iterate: eps/2 |K_kk x_k| per DOF, normed as the
    /// residual (relative to the load).
    pub rounding_floor: f64,
    /// Step length the line search took (1 = full Newton step).
    pub step: f64,
    pub linear_solve: Refinement,
}

/// A converged (or not) Newton solve.
pub struct Solution {
    pub result: RunResult,
    pub iterations: Vec<Iteration>,
    /// Relative residual after the last iteration.
    pub residual: f64,
}

/// The geometrically exact static answer of `model`.
pub fn solve(model: &Model, settings: &Settings) -> Result<RunResult> {
    Ok(solve_detailed(model, settings)?.result)
}

/// As [`solve`], with the iteration history.
pub fn solve_detailed(model: &Model, settings: &Settings) -> Result<Solution> {
    if settings.increments == 0 || settings.max_iterations == 0 {
        return Err(Error::input(
            "--set",
            "increments",
            "increments and max_iterations must be at least 1",
        ));
    }
    // The first factorization's phases (order, assemble, symbolic, factor) are its own.
    let mut factored = Factored::with_reduction(model, settings.reduce)?;
    let mut timings = factored.timings_s.clone();
    let mut timer = Timer::start();
    let net = Network::new(model, &factored)?;
    timer.lap("bond classes");
    let n = factored.stats.free_dofs;
    let full_load = net.reduced_load(&factored, &load_forces(model, 1.0));
    let load_norm = net.load_norm(model);
    let mut x = vec![0.0f64; n];
    let mut iterations = Vec::new();
    // The state is evaluated where the tangent is needed; at q = 0 the gradient is zero and the
    // first factorization is the tangent there (the small-strain matrix).
    let mut state: Option<network::State> = None;
    let mut gradient = vec![0.0f64; n];
    let mut converged = true;
    let mut residual = 0.0;
    let mut floor = 0.0;
    for inc in 1..=settings.increments {
        let lambda = inc as f64 / settings.increments as f64;
        let scale = lambda * load_norm;
        let rhs_of = |grad: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|k| lambda * full_load[k] - grad[k])
                .collect::<Vec<f64>>()
        };
        let mut r = rhs_of(&gradient);
        residual = net.residual_norm(&r) / scale;
        let mut stalls = 0;
        for it in 0.. {
            floor = net.floor_norm(&factored.diagonal(), &x) / scale;
            if residual <= settings.tolerance.max(floor) {
                break;
            }
            if it == settings.max_iterations || stalls == 2 {
                converged = false;
                break;
            }
            if let Some(st) = &state {
                factored.refactor(model, &|k| net.tangent(st, k))?;
            }
            timer.lap("tangent and factorization");
            let (dx, linear) = factored.solve_refined(&r);
            timer.lap("solve");
            let (step, new_x, new_state) = line_search(model, &net, &x, &dx, &r, &rhs_of)?;
            timer.lap("internal forces and tangent");
            iterations.push(Iteration {
                increment: inc,
                load_fraction: lambda,
                iteration: it + 1,
                residual,
                rounding_floor: floor,
                step,
                linear_solve: linear,
            });
            x = new_x;
            gradient = new_state.gradient.clone();
            state = Some(new_state);
            r = rhs_of(&gradient);
            let new_res = net.residual_norm(&r) / scale;
            // Stagnation near the floor ends the increment; far from it Newton may go up first.
            let near_floor = residual < 1e3 * settings.tolerance.max(floor);
            stalls = if new_res > 0.5 * residual && near_floor {
                stalls + 1
            } else {
                0
            };
            residual = new_res;
        }
        if !converged {
            break;
        }
    }
    let state = match state {
        Some(s) => s,
        None => net.evaluate(model, &x)?,
    };
    let (disp, rot) = factored.expand(model, &x, true);
    let forces = net.bond_forces(model, &state);
    timer.lap("bond forces");
    timings.extend(timer.into_phases());
    let mut info = factored.info();
    info.insert("bond_classes".into(), net.summary());
    info.insert(
        "iterations".into(),
        serde_json::to_value(&iterations).unwrap_or_default(),
    );
    info.insert(
        "law".into(),
        match model.bond_model {
            crate::model::BondModel::Central => "central spring k (|r| - L0)^2 / 2".into(),
            crate::model::BondModel::ParallelBond => {
                "total parallel bond: shear on the rotated initial contact points, bending and \
                 twist on the relative rotation (solver::newton::law)"
                    .into()
            }
        },
    );
    let result = RunResult {
        engine: NAME.into(),
        kinematics: Kinematics::GeometricallyExact,
        displacement_m: disp,
        rotation_rad: rot,
        bond_forces: forces,
        convergence: Convergence {
            converged,
            steps: Some(iterations.len() as u64),
            residual: Some(residual),
            history: Vec::new(),
            criterion: format!(
                "Newton-Raphson, {} load increment(s), |R|/|f| <= {:e} on the free DOFs \
                 (moments over R), or <= the rounding floor of the displacements ({floor:.1e}: \
                 eps/2 |K_kk u_k| per DOF) where that is higher",
                settings.increments, settings.tolerance
            ),
            residual_kind: crate::result::ResidualKind::Force,
            error_estimate: None,
        },
        timings_s: timings,
        info,
        reduction: Some(factored.reduction().into()),
        outside: None,
        provenance: None,
    };
    if let Some(what) = result.first_non_finite() {
        return Err(Error::Numerical(format!(
            "the Newton solve produced a non-finite {what}"
        )));
    }
    Ok(Solution {
        result,
        iterations,
        residual,
    })
}

/// Crisfield's line search on the slope of the energy along the Newton direction,
/// g(s) = dx . R(x + s dx): the full step when |g(1)| <= 0.8 g(0), else up to four secant steps
/// toward g = 0, keeping the best. A trial outside the rotation parametrisation's range is cut
/// back by four.
fn line_search(
    model: &Model,
    net: &Network,
    x: &[f64],
    dx: &[f64],
    r: &[f64],
    rhs_of: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Result<(f64, Vec<f64>, network::State)> {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
    let g0 = dot(dx, r);
    let mut best: Option<(f64, f64, Vec<f64>, network::State)> = None;
    let mut s = 1.0f64;
    let mut last_err = None;
    for _ in 0..6 {
        let trial: Vec<f64> = x.iter().zip(dx).map(|(a, d)| a + s * d).collect();
        match net.evaluate(model, &trial) {
            Err(e) => {
                last_err = Some(e);
                s *= 0.25;
                continue;
            }
            Ok(st) => {
                let g = dot(dx, &rhs_of(&st.gradient));
                let good = g.abs() <= 0.8 * g0.abs();
                if best.as_ref().is_none_or(|b| g.abs() < b.1.abs()) {
                    best = Some((s, g, trial, st));
                }
                if good {
                    break;
                }
                // Root of the line through (0, g0) and (s, g), kept within [0.1, 1.5].
                let next = if (g0 - g).abs() > 0.0 {
                    s * g0 / (g0 - g)
                } else {
                    0.5 * s
                };
                s = next.clamp(0.1, 1.5);
            }
        }
    }
    match best {
        Some((s, _, trial, st)) => Ok((s, trial, st)),
        None => Err(last_err.unwrap_or_else(|| Error::Numerical("line search failed".into()))),
    }
}
