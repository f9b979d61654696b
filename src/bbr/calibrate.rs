//! The alpha calibration of Fig. 3: for each alpha of a grid, 15 seeded random moduli E in
//! [1e8, 9e8] Pa, the time-independent BBR run, S by Eq. 14, and the stiffness error
//! (S - E) / E; the alpha of least error. Done under each reading of Eqs. 6-7
//! ([`ParallelRadius`]) and of the dimensions Eq. 14 is evaluated with (h = 6.5 mm modelled or
//! 6.25 mm of Table 1; l = the span between the support columns or the model's length, Table 1's
//! L = 0.102 m), and compared with the closed form of the homogenised lattice.
//!
//! The model is linear and every bond stiffness is proportional to E, so S/E does not depend on
//! E: the 15 random moduli give one and the same relative error (reported as `spread`, which is
//! round-off), and one factorization per alpha serves all of them.

use crate::error::{Error, Result};
use crate::measure;
use crate::model::spec::{BondSpec, Material, ParallelRadius, Scene};
use crate::model::stiffness;
use crate::model::{Beam, Model};
use crate::solver::implicit::Factored;
use crate::theory;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;

/// Which height Eq. 14 is evaluated with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HeightReading {
    /// The modelled height nz d (6.5 mm for the paper beam).
    Modelled,
    /// The nominal height: Table 1's 6.25 mm for the paper's 6.5 mm model, i.e. the modelled
    /// height times 6.25/6.5 unless a height is given.
    Nominal,
}

/// Which length Eq. 14 is evaluated with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LengthReading {
    /// The span between the support columns, (nx - 1) d (101.5 mm), as `measure` uses.
    Span,
    /// The model's length nx d (102 mm, Table 1's L).
    Length,
}

#[derive(Debug, Clone)]
pub struct CalibrationSpec {
    /// The coarse grid (the paper's 0, 0.5, 1, 1.5, 2).
    pub alphas: Vec<f64>,
    /// More alphas for the finer grid.
    pub fine_alphas: Vec<f64>,
    /// Find the zero of the error between grid points by further solves (secant).
    pub refine: bool,
    pub refine_tolerance: f64,
    pub moduli: usize,
    pub modulus_range_pa: (f64, f64),
    pub seed: u64,
    pub readings: Vec<ParallelRadius>,
    /// Nominal height of Eq. 14 (m); None: the modelled height times [`TABLE1_HEIGHT_RATIO`].
    pub nominal_height_m: Option<f64>,
}

impl Default for CalibrationSpec {
    fn default() -> Self {
        CalibrationSpec {
            alphas: vec![0.0, 0.5, 1.0, 1.5, 2.0],
            fine_alphas: (0..=20).map(|k| 0.1 * k as f64).collect(),
            refine: true,
            refine_tolerance: 1e-5,
            moduli: 15,
            modulus_range_pa: (1e8, 9e8),
            seed: 1_0941,
            readings: vec![ParallelRadius::BallRadius, ParallelRadius::LiteralEq6],
            nominal_height_m: None,
        }
    }
}

/// The error at one alpha under one reading of Eq. 14, over the random moduli.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GridPoint {
    pub alpha: f64,
    /// Mean of (S - E)/E.
    pub mean_error: f64,
    /// Mean of |S - E|/E.
    pub mean_abs_error: f64,
    /// max - min of (S - E)/E over the moduli: zero but for round-off, since S/E does not
    /// depend on E in a linear model.
    pub spread: f64,
    /// Whether this alpha was on the coarse grid.
    pub coarse: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct ReadingResult {
    pub parallel_radius: ParallelRadius,
    pub height: HeightReading,
    pub length: LengthReading,
    pub eq14_length_m: f64,
    pub eq14_height_m: f64,
    /// Every alpha solved, sorted.
    pub grid: Vec<GridPoint>,
    /// The grid alpha of least mean |error|.
    pub best_on_grid: GridPoint,
    /// Vertex of the least-squares parabola through the coarse grid's mean |error| (how a
    /// minimum such as 1.0941 is read off five points), if the parabola opens upward.
    pub coarse_parabola_vertex: Option<f64>,
    /// Alpha at which the DEM's mean error is zero (found by solves), if the grid brackets one.
    pub zero_error_alpha: Option<f64>,
    /// The same from the homogenised lattice and beam theory (closed form, no solve).
    pub homogenised_zero_error_alpha: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    pub scene: String,
    pub particles: usize,
    pub moduli_pa: Vec<f64>,
    pub factorizations: usize,
    /// Solves whose bending/twisting stiffness was floored at `ROTATION_FLOOR_RATIO`
    /// R^2 ks (see [`floor_rotational_stiffness`]): (reading, alpha).
    pub rotation_floor_ratio: f64,
    pub floored: Vec<(ParallelRadius, f64)>,
    pub results: Vec<ReadingResult>,
    /// Bulk homogenised calibration per reading of Eqs. 6-7: the alpha with E_x = E (closed form
    /// E_x/E = (2 + pi lambda^2 alpha / 4) / (1 + alpha)), and the input modulus that makes
    /// E_x equal the scene's modulus at the scene's alpha.
    pub homogenised: Vec<HomogenisedCalibration>,
}

#[derive(Debug, Clone, Serialize)]
pub struct HomogenisedCalibration {
    pub parallel_radius: ParallelRadius,
    /// E_x / E as a function of alpha is (2 + k alpha) / (1 + alpha) with this k = pi lambda^2/4.
    pub k: f64,
    /// alpha with E_x = E; None when no alpha >= 0 gives it.
    pub alpha_for_e_x_equal_e: Option<f64>,
    pub scene_alpha: f64,
    pub e_x_over_e_at_scene_alpha: f64,
    /// Input modulus that gives E_x = the scene's modulus at the scene's alpha (Pa).
    pub input_modulus_for_target_pa: f64,
    pub target_modulus_pa: f64,
}

/// Bending and twisting stiffness below `ratio` R_i R_j ks are raised to it. Without a parallel
/// bond (alpha = 0) or with reading (ii)'s radius 2.5e-4 R (kb ~ 1e-16 R^2 ks), neighbouring
/// balls can counter-rotate like gears at no energy: the stiffness matrix is singular (or
/// singular to working precision), though the load does not excite that mode. A floor of 1e-8
/// removes the mode and moves the deflection by about that fraction (see the tests); PFC's
/// explicit runs never excite the mode either. Returns the number of bonds raised.
pub fn floor_rotational_stiffness(model: &mut Model, ratio: f64) -> usize {
    let mut raised = 0;
    for b in &mut model.bonds {
        let (ri, rj) = (model.particles[b.i].radius_m, model.particles[b.j].radius_m);
        let floor = ratio * ri * rj * b.stiffness.ks_n_per_m;
        let k = &mut b.stiffness;
        if k.kb_nm_per_rad < floor || k.kt_nm_per_rad < floor {
            k.kb_nm_per_rad = k.kb_nm_per_rad.max(floor);
            k.kt_nm_per_rad = k.kt_nm_per_rad.max(floor);
            raised += 1;
        }
    }
    raised
}

/// The floor ratio the calibration uses.
pub const ROTATION_FLOOR_RATIO: f64 = 1e-8;

fn scene_with(scene: &Scene, alpha: f64, radius: ParallelRadius, shear: f64) -> Scene {
    let mut s = scene.clone();
    s.bond = BondSpec::ParallelBond {
        alpha,
        parallel_radius: radius,
        parallel_shear_ratio: shear,
    };
    s
}

/// The random moduli of the calibration, seeded.
pub fn random_moduli(n: usize, range: (f64, f64), seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(range.0..range.1)).collect()
}

/// Table 1's h over the paper's modelled h: 6.25 mm / 6.5 mm.
pub const TABLE1_HEIGHT_RATIO: f64 = 6.25 / 6.5;

/// Eq. 14's (l, h) under the readings, for a beam.
fn eq14_dims(b: &Beam, h: HeightReading, l: LengthReading, nominal_h: Option<f64>) -> (f64, f64) {
    (
        match l {
            LengthReading::Span => b.span_m,
            LengthReading::Length => b.length_m,
        },
        match h {
            HeightReading::Modelled => b.height_m,
            HeightReading::Nominal => nominal_h.unwrap_or(b.height_m * TABLE1_HEIGHT_RATIO),
        },
    )
}

const EQ14_READINGS: [(HeightReading, LengthReading); 4] = [
    (HeightReading::Modelled, LengthReading::Span),
    (HeightReading::Modelled, LengthReading::Length),
    (HeightReading::Nominal, LengthReading::Span),
    (HeightReading::Nominal, LengthReading::Length),
];

/// Deflection per unit modulus scale at one alpha: solving once at the scene's E gives every E.
struct Solver<'a> {
    scene: &'a Scene,
    shear: f64,
    bar: ProgressBar,
    factorizations: usize,
    /// (reading, alpha bits) -> (beam, load, deflection at the scene's E)
    cache: BTreeMap<(u8, u64), (Beam, f64, f64)>,
    particles: usize,
    /// (reading, alpha) whose rotational stiffness was floored.
    floored: Vec<(ParallelRadius, f64)>,
}

impl Solver<'_> {
    fn deflection(&mut self, radius: ParallelRadius, alpha: f64) -> Result<(Beam, f64, f64)> {
        let key = (radius as u8, alpha.to_bits());
        if !self.cache.contains_key(&key) {
            self.bar
                .set_message(format!("{radius:?}, alpha = {alpha:.5}"));
            let mut model = Model::from_scene(&scene_with(self.scene, alpha, radius, self.shear))?;
            if floor_rotational_stiffness(&mut model, ROTATION_FLOOR_RATIO) > 0 {
                self.floored.push((radius, alpha));
            }
            let factored = Factored::new(&model)?;
            let (u, _) = factored.solve(&model, 1.0, 1.0);
            let d = measure::midspan_deflection_m(&model, &u);
            if !d.is_finite() || d <= 0.0 {
                return Err(Error::Numerical(format!(
                    "deflection {d} m at alpha = {alpha} ({radius:?})"
                )));
            }
            self.factorizations += 1;
            self.particles = model.particles.len();
            self.bar.inc(1);
            self.cache.insert(key, (model.beam, model.total_load_n, d));
        }
        Ok(self.cache[&key])
    }

    /// The grid point of one (reading, Eq. 14 reading, alpha), over `moduli`.
    fn point(
        &mut self,
        radius: ParallelRadius,
        alpha: f64,
        eq14: (HeightReading, LengthReading),
        moduli: &[f64],
        nominal_h: Option<f64>,
    ) -> Result<GridPoint> {
        let e_scene = self.scene.material.youngs_modulus_pa;
        let (beam, p, d_scene) = self.deflection(radius, alpha)?;
        let (l, h) = eq14_dims(&beam, eq14.0, eq14.1, nominal_h);
        let errors: Vec<f64> = moduli
            .iter()
            .map(|&e| {
                // u scales by 1/s for stiffness scale s = E/E_scene: the factorization's solve.
                let d = d_scene * e_scene / e;
                let s = theory::stiffness_eq14_pa(p, l, beam.width_m, h, d);
                (s - e) / e
            })
            .collect();
        let n = errors.len() as f64;
        let (lo, hi) = errors
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        Ok(GridPoint {
            alpha,
            mean_error: errors.iter().sum::<f64>() / n,
            mean_abs_error: errors.iter().map(|e| e.abs()).sum::<f64>() / n,
            spread: hi - lo,
            coarse: false,
        })
    }
}

/// Vertex of the least-squares parabola y = a + b x + c x^2 through the points, if c > 0.
pub fn parabola_vertex(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 3 {
        return None;
    }
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut aty = nalgebra::Vector3::<f64>::zeros();
    for &(x, y) in points {
        let r = nalgebra::Vector3::new(1.0, x, x * x);
        ata += r * r.transpose();
        aty += r * y;
    }
    let c = ata.lu().solve(&aty)?;
    (c[2] > 0.0).then(|| -c[1] / (2.0 * c[2]))
}

/// The homogenised lattice and beam theory's prediction of (S - E)/E: E_x and G of the bulk
/// lattice (closed forms of `stiffness::homogenised`), bending with the discrete-layer inertia
/// I (1 - 1/n^2) plus Timoshenko shear, read through Eq. 14 with the given (l, h).
pub fn homogenised_error(
    beam: &Beam,
    alpha: f64,
    radius: ParallelRadius,
    shear: f64,
    eq14_l_m: f64,
    eq14_h_m: f64,
) -> f64 {
    let e = 1.0; // S/E is independent of E
    let spec = BondSpec::ParallelBond {
        alpha,
        parallel_radius: radius,
        parallel_shear_ratio: shear,
    };
    let hom = stiffness::homogenised(
        &spec,
        &Material {
            youngs_modulus_pa: e,
            density_kg_m3: 1.0,
        },
        beam.spacing_m,
    );
    let b = beam;
    let p = 1.0;
    let inertia = b.width_m * b.height_m.powi(3) / 12.0 * theory::discrete_inertia_factor(b.layers);
    let d = theory::euler_bernoulli_m(p, b.span_m, hom.e_x_pa, inertia)
        + theory::timoshenko_shear_m(p, b.span_m, hom.g_pa, b.width_m * b.height_m);
    theory::stiffness_eq14_pa(p, eq14_l_m, b.width_m, eq14_h_m, d) / e - 1.0
}

/// Root of f on [lo, hi] where f changes sign, by bisection (f is cheap here).
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let flo = f(lo) > 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if (f(mid) > 0.0) == flo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

pub fn run(scene: &Scene, spec: &CalibrationSpec, progress: bool) -> Result<Calibration> {
    let (shear, scene_alpha) = check_spec(scene, spec)?;
    let moduli = random_moduli(spec.moduli, spec.modulus_range_pa, spec.seed);
    let alphas = alpha_grid(spec);
    let mut solver = Solver {
        scene,
        shear,
        bar: progress_bar((alphas.len() * spec.readings.len()) as u64, progress),
        factorizations: 0,
        cache: BTreeMap::new(),
        particles: 0,
        floored: Vec::new(),
    };
    let mut results = Vec::new();
    let mut homogenised = Vec::new();
    for &radius in &spec.readings {
        for &(a, _) in &alphas {
            solver.deflection(radius, a)?;
        }
        for &eq14 in &EQ14_READINGS {
            results.push(reading_result(
                &mut solver,
                radius,
                eq14,
                &alphas,
                &moduli,
                spec,
            )?);
        }
        homogenised.push(homogenised_calibration(scene, radius, scene_alpha));
    }
    solver.bar.finish_and_clear();
    let particles = solver.particles;
    Ok(Calibration {
        scene: scene.name.clone(),
        particles,
        moduli_pa: moduli,
        factorizations: solver.factorizations,
        rotation_floor_ratio: ROTATION_FLOOR_RATIO,
        floored: solver.floored,
        results,
        homogenised,
    })
}

/// Refuses a scene or a grid the calibration cannot run; returns the scene's parallel shear
/// ratio and alpha.
fn check_spec(scene: &Scene, spec: &CalibrationSpec) -> Result<(f64, f64)> {
    let (shear, scene_alpha) = match scene.bond {
        BondSpec::ParallelBond {
            parallel_shear_ratio,
            alpha,
            ..
        } => (parallel_shear_ratio, alpha),
        BondSpec::Central { .. } => {
            return Err(Error::input(
                &scene.name,
                "bond.model",
                "the alpha calibration needs model = \"parallel-bond\"",
            ))
        }
    };
    for &a in spec.alphas.iter().chain(&spec.fine_alphas) {
        if !a.is_finite() || !(0.0..=100.0).contains(&a) {
            return Err(Error::input(
                "--alphas",
                "alphas",
                format!("{a} is out of range (accepted: 0 <= alpha <= 100)"),
            ));
        }
    }
    if spec.alphas.len() < 2 {
        return Err(Error::input(
            "--alphas",
            "alphas",
            "give at least two alphas",
        ));
    }
    let (lo, hi) = spec.modulus_range_pa;
    if !(lo > 0.0 && hi > lo && hi.is_finite()) || spec.moduli == 0 {
        return Err(Error::input(
            "--moduli",
            "moduli",
            "accepted: at least one modulus, 0 < E_min < E_max",
        ));
    }
    Ok((shear, scene_alpha))
}

/// Every alpha to solve, sorted, each with whether it is on the coarse grid.
fn alpha_grid(spec: &CalibrationSpec) -> Vec<(f64, bool)> {
    let mut alphas: Vec<(f64, bool)> = spec.alphas.iter().map(|&a| (a, true)).collect();
    for &a in &spec.fine_alphas {
        if !spec.alphas.iter().any(|&c| (c - a).abs() < 1e-12) {
            alphas.push((a, false));
        }
    }
    alphas.sort_by(|a, b| a.0.total_cmp(&b.0));
    alphas.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
    alphas
}

fn progress_bar(len: u64, progress: bool) -> ProgressBar {
    let bar = ProgressBar::new(len);
    if progress {
        bar.set_draw_target(ProgressDrawTarget::stderr());
        if let Ok(s) = ProgressStyle::with_template(
            "calibrate {bar:30} {pos}/{len} factorizations ({msg}), {elapsed} elapsed",
        ) {
            bar.set_style(s);
        }
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar
}

/// The grid, its best point, the zero of the error and the homogenised zero under one reading
/// of Eqs. 6-7 (`radius`) and one of Eq. 14 (`eq14`).
fn reading_result(
    solver: &mut Solver,
    radius: ParallelRadius,
    eq14: (HeightReading, LengthReading),
    alphas: &[(f64, bool)],
    moduli: &[f64],
    spec: &CalibrationSpec,
) -> Result<ReadingResult> {
    let mut grid = Vec::new();
    for &(a, coarse) in alphas {
        let mut p = solver.point(radius, a, eq14, moduli, spec.nominal_height_m)?;
        p.coarse = coarse;
        grid.push(p);
    }
    let best_on_grid = *grid
        .iter()
        .min_by(|a, b| a.mean_abs_error.total_cmp(&b.mean_abs_error))
        .expect("at least two alphas");
    let coarse_pts: Vec<(f64, f64)> = grid
        .iter()
        .filter(|p| p.coarse)
        .map(|p| (p.alpha, p.mean_abs_error))
        .collect();
    let zero = zero_of_error(solver, radius, eq14, &grid, moduli, spec)?;
    let (beam, _, _) = solver.deflection(radius, alphas[0].0)?;
    let (l, h) = eq14_dims(&beam, eq14.0, eq14.1, spec.nominal_height_m);
    let hom = |a: f64| homogenised_error(&beam, a, radius, solver.shear, l, h);
    let (a_lo, a_hi) = (alphas[0].0, alphas[alphas.len() - 1].0);
    let homogenised_zero =
        ((hom(a_lo) > 0.0) != (hom(a_hi) > 0.0)).then(|| bisect(hom, a_lo, a_hi));
    grid.sort_by(|a, b| a.alpha.total_cmp(&b.alpha));
    Ok(ReadingResult {
        parallel_radius: radius,
        height: eq14.0,
        length: eq14.1,
        eq14_length_m: l,
        eq14_height_m: h,
        coarse_parabola_vertex: parabola_vertex(&coarse_pts),
        best_on_grid,
        zero_error_alpha: zero,
        homogenised_zero_error_alpha: homogenised_zero,
        grid,
    })
}

/// Zero of the signed error: the first sign change on the grid, then (with `spec.refine`)
/// Illinois false position by further solves, which keeps the bracket and converges
/// superlinearly. None when the grid brackets no zero.
fn zero_of_error(
    solver: &mut Solver,
    radius: ParallelRadius,
    eq14: (HeightReading, LengthReading),
    grid: &[GridPoint],
    moduli: &[f64],
    spec: &CalibrationSpec,
) -> Result<Option<f64>> {
    let Some(w) = grid
        .windows(2)
        .find(|w| (w[0].mean_error > 0.0) != (w[1].mean_error > 0.0))
    else {
        return Ok(None);
    };
    let (mut a0, mut e0) = (w[0].alpha, w[0].mean_error);
    let (mut a1, mut e1) = (w[1].alpha, w[1].mean_error);
    let mut root = a0 - e0 * (a1 - a0) / (e1 - e0);
    if !spec.refine {
        return Ok(Some(root));
    }
    let mut side = 0i32;
    for _ in 0..40 {
        let e = solver
            .point(radius, root, eq14, moduli, spec.nominal_height_m)?
            .mean_error;
        if e.abs() < 1e-12 || (a1 - a0).abs() < spec.refine_tolerance {
            break;
        }
        if (e > 0.0) == (e0 > 0.0) {
            a0 = root;
            e0 = e;
            if side == -1 {
                e1 *= 0.5;
            }
            side = -1;
        } else {
            a1 = root;
            e1 = e;
            if side == 1 {
                e0 *= 0.5;
            }
            side = 1;
        }
        let next = a0 - e0 * (a1 - a0) / (e1 - e0);
        let done = (next - root).abs() < spec.refine_tolerance;
        root = next;
        if done {
            break;
        }
    }
    Ok(Some(root))
}

/// The bulk homogenised calibration under one reading of Eqs. 6-7: E_x / E = (2 + k alpha) /
/// (1 + alpha) with k = pi lambda^2 / 4.
fn homogenised_calibration(
    scene: &Scene,
    radius: ParallelRadius,
    scene_alpha: f64,
) -> HomogenisedCalibration {
    let lambda = radius.lambda();
    let k = std::f64::consts::PI * lambda * lambda / 4.0;
    let ratio = |a: f64| (2.0 + k * a) / (1.0 + a);
    let target = scene.material.youngs_modulus_pa;
    HomogenisedCalibration {
        parallel_radius: radius,
        k,
        // (2 + k a) = (1 + a)  =>  a = 1 / (1 - k), for k < 1.
        alpha_for_e_x_equal_e: (k < 1.0).then(|| 1.0 / (1.0 - k)),
        scene_alpha,
        e_x_over_e_at_scene_alpha: ratio(scene_alpha),
        input_modulus_for_target_pa: target / ratio(scene_alpha),
        target_modulus_pa: target,
    }
}

#[cfg(test)]
mod tests;
