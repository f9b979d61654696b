//! The exact static answer of the incremental parallel bond (`incremental_law`: native-explicit's
//! and YADE's law) on its quasi-static path: the load ramped from zero through equilibria.
//!
//! The incremental law has a state (each bond's shear force), so its static answer depends on
//! the path; this is the answer of the slowest loading, the one a quasi-static test (PFC's or
//! YADE's, the load ramped slowly with heavy damping) approaches. The path is cut into N equal
//! load increments; each is an equilibrium solve in which every bond's shear force is carried
//! from the previous converged increment by the law's update (the explicit kernel's over one
//! step), and the increment error, first order in 1/N, is removed by Richardson extrapolation
//! over N, 2N and 4N increments (assuming error terms in 1/N and 1/N^2; the observed order of
//! the differences is reported). Levels are doubled until the extrapolated answer moves by less
//! than the error target from the one of the levels before.
//!
//! Each increment's equations are solved by modified Newton: the unbalanced force of the
//! incremental law, with a symmetric positive definite iteration matrix on the exact solver's
//! factorization: the small-strain stiffness, replaced by the total law's consistent tangent
//! (`network`) where the iterations contract slowly. The incremental law's own Jacobian is not
//! symmetric; these differ from it by terms of the order of the geometric effect of the load,
//! which is what each iteration contracts the residual by (1e-3 at the paper's load). The midspan and mid-width mirrors and the plane row stay exact: the law is built of
//! vector operations that a reflection maps onto themselves (rotations as pseudovectors), and a
//! bond along the width between balls moving alike never shears.

use super::incremental_law::{
    generalized_forces, incremental_bond, End, IncrementalConst, IncrementalOut,
};
use super::network::Network;
use crate::error::{Error, Result};
use crate::model::law::BondForce;
use crate::model::{BondModel, Model};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use crate::solver::implicit::{load_forces, Factored};
use rayon::prelude::*;

/// A parallel-bond law the path solver equilibrates: the bond's force and moments at the end of
/// an increment from its ends at the start and end and the state it carried (its shear force;
/// unused by a law without state). Central springs are the solver's own (no state).
pub trait PathLaw: Sync {
    /// Its name in result.json.
    fn describe(&self) -> &'static str;
    /// Whether the answer depends on the path (a state carried between increments): then the
    /// path is solved at several increment sizes and extrapolated; without state one level of
    /// `first_increments` increments is the exact answer.
    fn stateful(&self) -> bool;
    fn bond(
        &self,
        c: &IncrementalConst,
        start: [End; 2],
        end: [End; 2],
        shear: [f64; 3],
    ) -> IncrementalOut;
}

/// The incremental parallel bond (`incremental_law`): native-explicit's and YADE's.
pub struct Incremental;

impl PathLaw for Incremental {
    fn describe(&self) -> &'static str {
        "incremental parallel bond (native-explicit's and YADE's): shear carried with the bond, \
         on its quasi-static path (solver::newton::incremental)"
    }
    fn stateful(&self) -> bool {
        true
    }
    fn bond(
        &self,
        c: &IncrementalConst,
        start: [End; 2],
        end: [End; 2],
        shear: [f64; 3],
    ) -> IncrementalOut {
        incremental_bond(c, start, end, shear)
    }
}

/// How the path is solved.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Increments of the coarsest level (the levels are N, 2N, 4N, ...).
    pub first_increments: usize,
    /// Most increments of the finest level.
    pub max_increments: usize,
    /// Stop when the extrapolation's estimated relative error of the deflection and of the bond
    /// forces is below this.
    pub error_target: f64,
    /// |R| / |f| to stop each increment's iteration at (or the rounding floor where higher).
    pub tolerance: f64,
    /// Iterations allowed per increment.
    pub max_iterations: usize,
    /// Solve on the symmetry-reduced model where the model allows.
    pub reduce: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            first_increments: 2,
            max_increments: 1024,
            error_target: 1e-9,
            tolerance: 1e-12,
            max_iterations: 60,
            reduce: true,
        }
    }
}

/// One level of the path: its end state.
struct Level {
    increments: usize,
    x: Vec<f64>,
    /// Per class: force on i (N) and spring moment on i (N m).
    forces: Vec<BondForce>,
    deflection_m: f64,
    iterations: usize,
    residual: f64,
}

/// What the extrapolation reports, per level and overall.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PathReport {
    /// (increments, midspan deflection in m, Newton iterations, final relative residual).
    pub levels: Vec<(usize, f64, usize, f64)>,
    /// log2 of the ratio of successive differences of the deflection (1 for a first-order
    /// scheme); None when the differences are at round-off.
    pub observed_order: Option<f64>,
    /// Estimated relative error of the extrapolated deflection and bond forces.
    pub error_estimate: f64,
}

/// The quasi-static answer of `model` under the incremental law, as a RunResult of `engine`.
pub fn solve(model: &Model, settings: &Settings, engine: &str) -> Result<RunResult> {
    solve_law(model, settings, engine, &Incremental)
}

/// The quasi-static answer of `model` under the parallel-bond law `law` (the central lattice's
/// springs on the central model), as a RunResult of `engine`.
pub fn solve_law(
    model: &Model,
    settings: &Settings,
    engine: &str,
    law: &dyn PathLaw,
) -> Result<RunResult> {
    let check = |ok: bool, field: &str, why: &str| {
        if ok {
            Ok(())
        } else {
            Err(Error::input("--set", field, why.to_string()))
        }
    };
    check(
        settings.first_increments >= 1 && settings.first_increments <= settings.max_increments,
        "first_increments",
        "first_increments must be at least 1 and at most max_increments",
    )?;
    check(
        settings.max_increments >= 8 * settings.first_increments,
        "max_increments",
        "max_increments must allow four levels (at least 8 x first_increments)",
    )?;
    let mut factored = Factored::with_reduction(model, settings.reduce)?;
    let mut timings = factored.timings_s.clone();
    let mut timer = Timer::start();
    let net = Network::new(model, &factored)?;
    let consts = constants(model, &net);
    timer.lap("bond classes");
    let mut levels: Vec<Level> = Vec::new();
    let mut iteration = IterationMatrix::new(&factored);
    let mut n_inc = settings.first_increments;
    // The law has no state on the central lattice: every level is the same total solve.
    let stateful = model.bond_model == BondModel::ParallelBond && law.stateful();
    let (report, x, forces, converged) = loop {
        let level = path(
            law,
            model,
            &net,
            &consts,
            &mut factored,
            &mut iteration,
            n_inc,
            settings,
        )?;
        timer.lap(&format!("path of {n_inc} increments"));
        levels.push(level);
        if !stateful {
            let last = levels.last().expect("a level");
            break (
                report_of(&levels, 0.0, None),
                last.x.clone(),
                last.forces.clone(),
                true,
            );
        }
        if levels.len() >= 4 {
            let (x, forces, err, order) = extrapolate(&levels);
            let done = err <= settings.error_target;
            if done || 2 * n_inc > settings.max_increments {
                break (report_of(&levels, err, order), x, forces, done);
            }
        }
        n_inc *= 2;
    };
    let (disp, rot) = factored.expand(model, &x, true);
    let bond_forces: Vec<BondForce> = (0..model.bonds.len())
        .map(|k| net.class_of(k).map(|c| forces[c]).unwrap_or_default())
        .collect();
    timer.lap("bond forces");
    timings.extend(timer.into_phases());
    let mut info = factored.info();
    info.insert("bond_classes".into(), net.summary());
    info.insert(
        "tangent_factorizations".into(),
        (iteration.refactorizations + 1).into(),
    );
    info.insert(
        "path".into(),
        serde_json::to_value(&report).unwrap_or_default(),
    );
    info.insert(
        "law".into(),
        if model.bond_model == BondModel::ParallelBond {
            law.describe().into()
        } else {
            "central spring k (|r| - L0)^2 / 2 (no state: the path does not matter)".into()
        },
    );
    let finest = report.levels.last().copied().unwrap_or_default();
    let history = path_history(model, &report.levels, &disp);
    let result = RunResult {
        engine: engine.into(),
        kinematics: Kinematics::GeometricallyExact,
        displacement_m: disp,
        rotation_rad: rot,
        bond_forces,
        convergence: Convergence {
            converged,
            steps: Some(report.levels.iter().map(|l| l.2 as u64).sum()),
            residual: Some(finest.3),
            history,
            criterion: format!(
                "quasi-static path in {} levels of load increments ({}); each increment to \
                 |R|/|f| <= {:e}; Richardson-extrapolated error {:.1e} (target {:e}){}",
                report.levels.len(),
                report
                    .levels
                    .iter()
                    .map(|l| l.0.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                settings.tolerance,
                report.error_estimate,
                settings.error_target,
                if converged {
                    ""
                } else {
                    "; NOT converged: the extrapolation did not reach its target within \
                     max_increments, or an increment's iteration stalled"
                }
            ),
            residual_kind: crate::result::ResidualKind::Force,
            error_estimate: Some(report.error_estimate),
        },
        timings_s: timings,
        info,
        reduction: Some(factored.reduction().into()),
        outside: None,
        provenance: None,
    };
    if let Some(what) = result.first_non_finite() {
        return Err(Error::Numerical(format!(
            "the incremental path produced a non-finite {what}"
        )));
    }
    Ok(result)
}

/// (iterations so far, deflection) at the end of each level but the finest, then the
/// extrapolated answer's deflection at the run's total iterations: the run's history ends at the
/// answer it returns (its levels, by increments, are in `info.path`).
fn path_history(
    model: &Model,
    levels: &[(usize, f64, usize, f64)],
    disp: &[[f64; 3]],
) -> Vec<(u64, f64)> {
    let group = &model.groups.deflection;
    let deflection = -group.iter().map(|&p| disp[p][2]).sum::<f64>() / group.len().max(1) as f64;
    let mut steps = 0u64;
    let mut out: Vec<(u64, f64)> = levels
        .iter()
        .map(|l| {
            steps += l.2 as u64;
            (steps, l.1)
        })
        .collect();
    out.pop();
    out.push((steps, deflection));
    out
}

fn report_of(levels: &[Level], error_estimate: f64, observed_order: Option<f64>) -> PathReport {
    PathReport {
        levels: levels
            .iter()
            .map(|l| (l.increments, l.deflection_m, l.iterations, l.residual))
            .collect(),
        observed_order,
        error_estimate,
    }
}

/// Per class, the incremental law's constants.
fn constants(model: &Model, net: &Network) -> Vec<IncrementalConst> {
    (0..net.class_count())
        .map(|c| IncrementalConst::of(model, &model.bonds[net.class_bond(c)]))
        .collect()
}

/// Midspan deflection (m, down positive) of the reduced unknowns `x`.
fn deflection_of(model: &Model, factored: &Factored, x: &[f64]) -> f64 {
    let (disp, _) = factored.expand(model, x, true);
    let g = &model.groups.deflection;
    if g.is_empty() {
        return 0.0;
    }
    -g.iter().map(|&p| disp[p][2]).sum::<f64>() / g.len() as f64
}

/// The incremental law over one increment for every class: generalized forces and the bonds'
/// new state (`End` pairs at the start `x0` and the end `x` of the increment). Central springs
/// (3 DOFs per ball) have no state: their force is the total law's.
#[allow(clippy::too_many_arguments)]
fn evaluate(
    law: &dyn PathLaw,
    net: &Network,
    consts: &[IncrementalConst],
    rotations: bool,
    x0: &[f64],
    x: &[f64],
    shear0: &[[f64; 3]],
) -> (Vec<[f64; 12]>, Vec<IncrementalOut>) {
    (0..net.class_count())
        .into_par_iter()
        .map(|c| {
            let at = |x: &[f64]| -> [End; 2] {
                [0, 1].map(|e| {
                    let (u, theta) = net.end_state(c, e, x);
                    End { u, theta }
                })
            };
            let end = at(x);
            let k = &consts[c];
            if !rotations {
                let du = crate::model::law::sub(end[1].u, end[0].u);
                let (f, _) = super::law::central(k.d, k.l0, k.kn, du);
                let mut g = [0.0; 12];
                for a in 0..3 {
                    g[a] = -f[a];
                    g[3 + a] = f[a];
                }
                let out = IncrementalOut {
                    force_on_i: f,
                    ..Default::default()
                };
                return (g, out);
            }
            let out = law.bond(k, at(x0), end, shear0[c]);
            (generalized_forces(end, &out), out)
        })
        .unzip()
}

/// A residual that falls by less than this factor in one iteration asks for a fresh tangent.
const CONTRACTION: f64 = 0.1;

/// The matrix the iterations solve with: the small-strain stiffness at first (the exact
/// solver's factorization), then the total law's tangent wherever the iterations contract
/// slowly; kept across increments and levels.
struct IterationMatrix {
    /// Its diagonal (for the rounding floor of the residual).
    diagonal: Vec<f64>,
    /// Factorizations made after the first.
    refactorizations: usize,
}

impl IterationMatrix {
    fn new(factored: &Factored) -> Self {
        IterationMatrix {
            diagonal: factored.diagonal(),
            refactorizations: 0,
        }
    }

    fn refactor(
        &mut self,
        model: &Model,
        net: &Network,
        factored: &mut Factored,
        x: &[f64],
    ) -> Result<()> {
        let st = net.evaluate(model, x)?;
        factored.refactor(model, &|k| net.tangent(&st, k))?;
        self.diagonal = factored.diagonal();
        self.refactorizations += 1;
        Ok(())
    }
}

/// The path in `n_inc` equal load increments from the unloaded beam.
#[allow(clippy::too_many_arguments)]
fn path(
    law: &dyn PathLaw,
    model: &Model,
    net: &Network,
    consts: &[IncrementalConst],
    factored: &mut Factored,
    iteration: &mut IterationMatrix,
    n_inc: usize,
    settings: &Settings,
) -> Result<Level> {
    let n = factored.stats.free_dofs;
    let full_load = net.reduced_load(factored, &load_forces(model, 1.0));
    let load_norm = net.load_norm(model);
    let classes = net.class_count();
    let rotations = model.bond_model == BondModel::ParallelBond;
    let mut x0 = vec![0.0; n];
    let mut x_prev = vec![0.0; n];
    let mut shear0 = vec![[0.0; 3]; classes];
    let mut iterations = 0;
    let mut residual = 0.0;
    let mut outs = Vec::new();
    for inc in 1..=n_inc {
        let lambda = inc as f64 / n_inc as f64;
        // Linear predictor from the last two equilibria (equal increments).
        let mut x: Vec<f64> = (0..n)
            .map(|k| {
                if inc > 1 {
                    2.0 * x0[k] - x_prev[k]
                } else {
                    0.0
                }
            })
            .collect();
        let scale = lambda * load_norm;
        let mut converged = false;
        let mut last = f64::INFINITY;
        let mut slow = 0;
        for _ in 0..settings.max_iterations {
            let (g, o) = evaluate(law, net, consts, rotations, &x0, &x, &shear0);
            let grad = net.assemble(&g, n);
            let r: Vec<f64> = (0..n).map(|k| lambda * full_load[k] - grad[k]).collect();
            residual = net.residual_norm(&r) / scale;
            outs = o;
            let floor = net.floor_norm(&iteration.diagonal, &x) / scale;
            if residual <= settings.tolerance.max(4.0 * floor) {
                converged = true;
                break;
            }
            // A stale iteration matrix contracts slowly: take the total law's tangent here.
            if residual > CONTRACTION * last {
                slow += 1;
                if slow > 3 {
                    break;
                }
                iteration.refactor(model, net, factored, &x)?;
            }
            last = residual;
            let (dx, _) = factored.solve_refined(&r);
            for k in 0..n {
                x[k] += dx[k];
            }
            iterations += 1;
        }
        if !converged {
            return Err(Error::Numerical(format!(
                "the incremental path's increment {inc} of {n_inc} did not converge (|R|/|f| \
                 {residual:.3e} after {iterations} iterations in all): the load is too large \
                 for this law's path at this increment size"
            )));
        }
        x_prev = std::mem::replace(&mut x0, x);
        for (s, o) in shear0.iter_mut().zip(&outs) {
            *s = o.shear;
        }
    }
    let forces = outs
        .iter()
        .map(|o| BondForce {
            force_on_i_n: o.force_on_i,
            moment_on_i_nm: o.spring,
        })
        .collect();
    Ok(Level {
        increments: n_inc,
        deflection_m: deflection_of(model, factored, &x0),
        x: x0,
        forces,
        iterations,
        residual,
    })
}

/// Richardson extrapolation for error terms in 1/N and 1/N^2 of three levels N, 2N, 4N:
/// C = (8 A_4N - 6 A_2N + A_N) / 3, whose error is third order in 1/N.
fn richardson(p: f64, q: f64, r: f64) -> f64 {
    (8.0 * r - 6.0 * q + p) / 3.0
}

/// The extrapolated answer of the last three levels, its estimated relative error and the
/// observed order of the deflection's differences. The error estimate is the change of the
/// extrapolated value from the three levels before (|C_4N - C_2N|: the error of C_2N, seven times
/// that of C_4N for a third-order remainder), over the size of the quantity: the deflection, and
/// the largest bond force and moment.
fn extrapolate(levels: &[Level]) -> (Vec<f64>, Vec<BondForce>, f64, Option<f64>) {
    let k = levels.len();
    let [a0, a1, a2, a3] = [
        &levels[k - 4],
        &levels[k - 3],
        &levels[k - 2],
        &levels[k - 1],
    ];
    let x: Vec<f64> = (0..a3.x.len())
        .map(|i| richardson(a1.x[i], a2.x[i], a3.x[i]))
        .collect();
    let mut err = [0.0f64; 2];
    let mut size = [0.0f64; 2];
    let mut extrapolated = |kind: usize, v: [&[f64; 3]; 4]| -> [f64; 3] {
        std::array::from_fn(|a| {
            let now = richardson(v[1][a], v[2][a], v[3][a]);
            let before = richardson(v[0][a], v[1][a], v[2][a]);
            err[kind] = err[kind].max((now - before).abs());
            size[kind] = size[kind].max(now.abs());
            now
        })
    };
    let forces: Vec<BondForce> = (0..a3.forces.len())
        .map(|i| {
            let f = [a0, a1, a2, a3].map(|l| &l.forces[i]);
            BondForce {
                force_on_i_n: extrapolated(0, f.map(|b| &b.force_on_i_n)),
                moment_on_i_nm: extrapolated(1, f.map(|b| &b.moment_on_i_nm)),
            }
        })
        .collect();
    let d = [a0, a1, a2, a3].map(|l| l.deflection_m);
    let now = richardson(d[1], d[2], d[3]);
    let before = richardson(d[0], d[1], d[2]);
    let rel = |e: f64, m: f64| if m > 0.0 { e / m } else { 0.0 };
    let error = rel((now - before).abs(), now.abs())
        .max(rel(err[0], size[0]))
        .max(rel(err[1], size[1]));
    let (d12, d23) = (d[1] - d[2], d[2] - d[3]);
    let roundoff = 1e-13 * now.abs();
    let order = (d12.abs() > roundoff && d23.abs() > roundoff).then(|| (d12 / d23).abs().log2());
    (x, forces, error, order)
}
