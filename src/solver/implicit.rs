//! Exact small-strain statics: assemble K of the bonded network, eliminate the fixed DOFs,
//! factor K = L L^T with faer's supernodal sparse Cholesky, solve.
//!
//! The matrix is assembled directly in nested-dissection order (see `ordering`), and scaled to
//! unit diagonal (D K D y = D f, u = D y): translational and rotational DOFs differ by R^2 in
//! stiffness, and a unit diagonal makes the singularity test a plain pivot threshold.

use super::assembly::{assemble, BondMatrix, ReducedBond, FIXED};
use super::ordering::{nested_dissection, Graph};
use crate::error::{Error, Result};
use crate::model::law::{self, bond_stiffness_matrix};
use crate::model::symmetry::Reduction;
use crate::model::{Model, DOF_NAMES};
use crate::result::{Convergence, Kinematics, RunResult, Timer};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

/// A pivot below this fraction of its (unit) diagonal means the DOF has no stiffness of its own
/// once the DOFs before it are eliminated: the matrix is singular to working precision.
const PIVOT_TOLERANCE: f64 = 1e-10;

/// Rotations per particle (rad), None for 3-DOF models.
pub type Rotations = Option<Vec<[f64; 3]>>;

/// Statistics of one factorization.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct FactorStats {
    pub free_dofs: usize,
    pub matrix_nonzeros_lower: usize,
    pub factor_nonzeros: usize,
    /// Multiply-add count of the numeric factorization (2 flops each, as usually quoted).
    pub factor_flops: f64,
    pub supernodal: bool,
}

/// A factored stiffness matrix. Solves for any load on the same model and, because every bond
/// stiffness scales with E, for any uniform stiffness scaling too (u scales by 1/s).
pub struct Factored {
    reduction: Reduction,
    /// Per representative, the index of each DOF in the factored system (FIXED if held).
    dof_of: Vec<[usize; 6]>,
    scale: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    /// What re-assembling needs: the bonds seen from the representatives, their graph, the
    /// bonds joining a representative to itself, the elimination order, and the assembled
    /// (scaled, lower) matrix itself, kept for the residual of iterative refinement.
    pattern: Pattern,
    pub stats: FactorStats,
    pub timings_s: Vec<(String, f64)>,
}

struct Pattern {
    bonds: Vec<ReducedBond>,
    graph: Graph,
    self_loops: Vec<Vec<usize>>,
    order: Vec<usize>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
}

/// How one linear solve went: the relative residual |b - K x| / |b| of the scaled system before
/// and after one step of iterative refinement on the same factorization.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Refinement {
    pub residual_before: f64,
    pub residual_after: f64,
}

impl Factored {
    /// Assembles and factors the constrained stiffness of `model`, on its symmetry-reduced form
    /// when `reduce` is true and the model is symmetric.
    pub fn new(model: &Model) -> Result<Factored> {
        Factored::with_reduction(model, true)
    }

    pub fn with_reduction(model: &Model, reduce: bool) -> Result<Factored> {
        super::constraints::check_rigid_modes(model)?;
        super::constraints::check_gear_modes(model)?;
        if reduce {
            let reduction = Reduction::analyse(model);
            if !reduction.is_identity() {
                return Factored::build(model, reduction);
            }
            let mut f = Factored::build(model, Reduction::identity(model))?;
            f.reduction.notes = reduction.notes;
            return Ok(f);
        }
        let mut f = Factored::build(model, Reduction::identity(model))?;
        f.reduction.notes = vec!["model reduction turned off (--full-model)".into()];
        Ok(f)
    }

    fn build(model: &Model, reduction: Reduction) -> Result<Factored> {
        let mut timer = Timer::start();
        let nrep = reduction.representatives;
        crate::model::budget::check(
            &format!(
                "the exact solve of {nrep} balls ({} DOFs each, after the reductions)",
                model.dofs_per_particle()
            ),
            "lattice.nx, lattice.ny, lattice.nz",
            crate::model::budget::cholesky_bytes((nrep * model.dofs_per_particle()) as f64),
        )?;
        let bonds: Vec<ReducedBond> = model
            .bonds
            .iter()
            .enumerate()
            .map(|(k, b)| ReducedBond {
                bond: k,
                rep: [reduction.rep_of[b.i], reduction.rep_of[b.j]],
                sign: [reduction.sign[b.i], reduction.sign[b.j]],
            })
            .collect();
        let graph = Graph::from_pairs(nrep, bonds.iter().map(|b| (b.rep[0], b.rep[1])));
        let order = nested_dissection(&graph)?;
        timer.lap("order");

        let ndof = model.dofs_per_particle();
        let mut dof_of = vec![[FIXED; 6]; nrep];
        let mut n = 0;
        for &r in &order {
            for a in 0..ndof {
                if !reduction.fixed[r][a] {
                    dof_of[r][a] = n;
                    n += 1;
                }
            }
        }
        let mut self_loops: Vec<Vec<usize>> = vec![Vec::new(); nrep];
        for (k, b) in bonds.iter().enumerate() {
            if b.rep[0] == b.rep[1] {
                self_loops[b.rep[0]].push(k);
            }
        }
        let linear = |k: usize| bond_stiffness_matrix(model, &model.bonds[k], ndof);
        let (col_ptr, row_idx, values, scale) = assemble(
            model,
            &linear,
            &bonds,
            &graph,
            &self_loops,
            &order,
            &dof_of,
            n,
        );
        timer.lap("assemble");
        let symbolic_mat = SymbolicSparseColMat::<usize>::new_checked(
            n,
            n,
            col_ptr.clone(),
            None,
            row_idx.clone(),
        );
        // The matrix is already in elimination order; faer's Identity ordering expects the upper
        // triangle, so the order is passed as an explicit (identity) permutation instead.
        let identity: Vec<usize> = (0..n).collect();
        let perm = faer::perm::PermRef::new_checked(&identity, &identity, n);
        let symbolic = factorize_symbolic_cholesky(
            symbolic_mat.as_ref(),
            Side::Lower,
            SymmetricOrdering::Custom(perm),
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| Error::Numerical(format!("symbolic factorization failed: {e:?}")))?;
        timer.lap("symbolic");

        let supernodal = matches!(
            symbolic.raw(),
            faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Supernodal(_)
        );
        let stats = FactorStats {
            free_dofs: n,
            matrix_nonzeros_lower: values.len(),
            factor_nonzeros: symbolic.len_val(),
            factor_flops: factor_flops(&symbolic),
            supernodal,
        };
        let mut f = Factored {
            reduction,
            dof_of,
            scale,
            l_values: vec![0.0f64; symbolic.len_val()],
            symbolic,
            pattern: Pattern {
                bonds,
                graph,
                self_loops,
                order,
                col_ptr,
                row_idx,
                values,
            },
            stats,
            timings_s: Vec::new(),
        };
        f.factor_numeric(model)?;
        timer.lap("factor");
        f.timings_s = timer.into_phases();
        Ok(f)
    }

    /// Assembles the matrix again from `bond_matrix` (per bond of the model, in the layout of
    /// `law::bond_stiffness_matrix`) on the same pattern and ordering, and factors it on the
    /// same symbolic factorization: one Newton iteration's tangent.
    pub fn refactor(&mut self, model: &Model, bond_matrix: &BondMatrix) -> Result<()> {
        let p = &self.pattern;
        let (_, _, values, scale) = assemble(
            model,
            bond_matrix,
            &p.bonds,
            &p.graph,
            &p.self_loops,
            &p.order,
            &self.dof_of,
            self.stats.free_dofs,
        );
        self.pattern.values = values;
        self.scale = scale;
        self.factor_numeric(model)
    }

    /// Numeric Cholesky factorization of the assembled matrix, refused if a pivot collapsed.
    fn factor_numeric(&mut self, model: &Model) -> Result<()> {
        let n = self.stats.free_dofs;
        let p = &self.pattern;
        let symbolic_mat = SymbolicSparseColMat::<usize>::new_checked(
            n,
            n,
            p.col_ptr.clone(),
            None,
            p.row_idx.clone(),
        );
        let par = Par::rayon(0);
        let mut mem = MemBuffer::new(
            self.symbolic
                .factorize_numeric_llt_scratch::<f64>(par, Default::default()),
        );
        let a = SparseColMatRef::<usize, f64>::new(symbolic_mat.as_ref(), &p.values);
        let regularization = LltRegularization {
            // Clamp a collapsed pivot to a huge value so that the factorization finishes and the
            // collapsed DOFs can be listed; any such DOF makes the solve an error below.
            dynamic_regularization_delta: 1e30,
            dynamic_regularization_epsilon: PIVOT_TOLERANCE,
        };
        self.symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                a,
                Side::Lower,
                regularization,
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| {
                let faer::linalg::solvers::LltError::NonPositivePivot { index } = e;
                singular_error(model, &self.reduction, &self.dof_of, &[index])
            })?;
        self.check_pivots(model)
    }

    /// What result.json's `info` reports of the factorization: its size, the ordering, the
    /// reduction and the threads.
    pub fn info(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut info = serde_json::Map::new();
        info.insert(
            "factor".into(),
            serde_json::to_value(self.stats).unwrap_or_default(),
        );
        info.insert("ordering".into(), "METIS nested dissection".into());
        info.insert(
            "reduction".into(),
            serde_json::to_value(self.reduction()).unwrap_or_default(),
        );
        info.insert("threads".into(), rayon::current_num_threads().into());
        info
    }

    /// The diagonal of the factored (unscaled) matrix, in `dof_index` numbering.
    pub fn diagonal(&self) -> Vec<f64> {
        self.scale.iter().map(|s| 1.0 / (s * s)).collect()
    }

    /// Index of DOF `a` of representative `r` in the factored system, None if it is held.
    pub fn dof_index(&self, r: usize, a: usize) -> Option<usize> {
        let k = self.dof_of[r][a];
        (k != FIXED).then_some(k)
    }

    /// Solves K x = b on the free DOFs (in `dof_index` numbering, unscaled units) with one step
    /// of iterative refinement: x += K^-1 (b - K x) on the same factorization.
    pub fn solve_refined(&self, b: &[f64]) -> (Vec<f64>, Refinement) {
        let n = self.stats.free_dofs;
        let rhs: Vec<f64> = (0..n).map(|k| b[k] * self.scale[k]).collect();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let b_norm = norm(&rhs).max(f64::MIN_POSITIVE);
        let mut y = rhs.clone();
        self.solve_scaled_in_place(&mut y);
        let mut r = self.scaled_residual(&rhs, &y);
        let before = norm(&r) / b_norm;
        self.solve_scaled_in_place(&mut r);
        for k in 0..n {
            y[k] += r[k];
        }
        let after = norm(&self.scaled_residual(&rhs, &y)) / b_norm;
        let x = (0..n).map(|k| y[k] * self.scale[k]).collect();
        (
            x,
            Refinement {
                residual_before: before,
                residual_after: after,
            },
        )
    }

    /// rhs - A y for the assembled (scaled, lower-stored symmetric) matrix A.
    fn scaled_residual(&self, rhs: &[f64], y: &[f64]) -> Vec<f64> {
        let p = &self.pattern;
        let mut r = rhs.to_vec();
        for c in 0..self.stats.free_dofs {
            for k in p.col_ptr[c]..p.col_ptr[c + 1] {
                let row = p.row_idx[k];
                let v = p.values[k];
                r[row] -= v * y[c];
                if row != c {
                    r[c] -= v * y[row];
                }
            }
        }
        r
    }

    fn solve_scaled_in_place(&self, rhs: &mut [f64]) {
        let n = self.stats.free_dofs;
        let par = Par::rayon(0);
        let llt = LltRef::<usize, f64>::new(&self.symbolic, &self.l_values);
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, par));
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            par,
            MemStack::new(&mut mem),
        );
    }

    /// Refuses a factorization in which some pivot collapsed (a mechanism).
    fn check_pivots(&self, model: &Model) -> Result<()> {
        let collapsed = self.collapsed_dofs();
        if collapsed.is_empty() {
            return Ok(());
        }
        Err(singular_error(
            model,
            &self.reduction,
            &self.dof_of,
            &collapsed,
        ))
    }

    /// Factor columns whose pivot was clamped by the regularization (sorted).
    fn collapsed_dofs(&self) -> Vec<usize> {
        let mut out = Vec::new();
        let threshold = 1e14; // L_kk^2 = 1e30 for a clamped pivot; never above 1 otherwise.
        match self.symbolic.raw() {
            faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Supernodal(sym) => {
                let llt =
                    faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef::<usize, f64>::new(
                        sym,
                        &self.l_values,
                    );
                for s in 0..sym.n_supernodes() {
                    let node = llt.supernode(s);
                    let v = node.val();
                    for k in 0..v.ncols() {
                        if v[(k, k)] * v[(k, k)] > threshold {
                            out.push(node.start() + k);
                        }
                    }
                }
            }
            faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Simplicial(sym) => {
                let col_ptr = sym.col_ptr();
                let row_idx = sym.row_idx();
                for c in 0..sym.ncols() {
                    let first = col_ptr[c];
                    if row_idx[first] == c
                        && self.l_values[first] * self.l_values[first] > threshold
                    {
                        out.push(c);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// The symmetry reduction this factorization was built on.
    pub fn reduction(&self) -> &Reduction {
        &self.reduction
    }

    /// Solves K u = f for the model's loads scaled by `load_scale`, with every stiffness scaled
    /// by `stiffness_scale`. Returns (displacements, rotations) per particle of the full model.
    pub fn solve(
        &self,
        model: &Model,
        load_scale: f64,
        stiffness_scale: f64,
    ) -> (Vec<[f64; 3]>, Option<Vec<[f64; 3]>>) {
        self.solve_forces(
            model,
            &load_forces(model, load_scale),
            None,
            stiffness_scale,
        )
    }

    /// Solves K u = f for any forces (N) and moments (N m) per particle of the full model, with
    /// every stiffness scaled by `stiffness_scale`: the step of a viscoelastic creep run, whose
    /// load is the external force plus the bonds' remembered forces. Entries on fixed DOFs are
    /// reactions and are ignored; `moments` is ignored for 3-DOF models. On a symmetry-reduced
    /// factorization the load must have the model's symmetry (the reduced system sees only its
    /// symmetric part); loads derived from the model's own symmetric answer do.
    pub fn solve_forces(
        &self,
        model: &Model,
        forces_n: &[[f64; 3]],
        moments_nm: Option<&[[f64; 3]]>,
        stiffness_scale: f64,
    ) -> (Vec<[f64; 3]>, Option<Vec<[f64; 3]>>) {
        let (disp, rot, _) =
            self.solve_forces_refined(model, forces_n, moments_nm, stiffness_scale);
        (disp, rot)
    }

    /// As [`Factored::solve_forces`], also returning how the refined linear solve went.
    pub fn solve_forces_refined(
        &self,
        model: &Model,
        forces_n: &[[f64; 3]],
        moments_nm: Option<&[[f64; 3]]>,
        stiffness_scale: f64,
    ) -> (Vec<[f64; 3]>, Rotations, Refinement) {
        let n = self.stats.free_dofs;
        let ndof = model.dofs_per_particle();
        let red = &self.reduction;
        let mut rhs = vec![0.0f64; n];
        for p in 0..model.particles.len() {
            let r = red.rep_of[p];
            for a in 0..ndof {
                let k = self.dof_of[r][a];
                if k == FIXED {
                    continue;
                }
                let v = if a < 3 {
                    forces_n[p][a]
                } else {
                    moments_nm.map(|m| m[p][a - 3]).unwrap_or(0.0)
                };
                rhs[k] += red.sign[p][a] * v;
            }
        }
        let (x, refinement) = self.solve_refined(&rhs);
        let mut scaled = x;
        for v in &mut scaled {
            *v /= stiffness_scale;
        }
        let (disp, rot) = self.expand(model, &scaled, true);
        (disp, rot, refinement)
    }

    /// The full model's displacements and rotations from values on the free DOFs (`dof_index`
    /// numbering); with `restore`, the dropped pins are brought back to zero by a rigid motion.
    pub fn expand(
        &self,
        model: &Model,
        x: &[f64],
        restore: bool,
    ) -> (Vec<[f64; 3]>, Option<Vec<[f64; 3]>>) {
        let ndof = model.dofs_per_particle();
        let red = &self.reduction;
        let value = |p: usize, a: usize| -> f64 {
            let k = self.dof_of[red.rep_of[p]][a];
            if k == FIXED {
                0.0
            } else {
                red.sign[p][a] * x[k]
            }
        };
        let np = model.particles.len();
        let mut disp: Vec<[f64; 3]> = (0..np)
            .map(|p| [value(p, 0), value(p, 1), value(p, 2)])
            .collect();
        let mut rot: Option<Vec<[f64; 3]>> = (ndof == 6).then(|| {
            (0..np)
                .map(|p| [value(p, 3), value(p, 4), value(p, 5)])
                .collect()
        });
        if restore && !red.dropped_pins.is_empty() {
            crate::model::symmetry::restore_pins(model, &mut disp, rot.as_deref_mut());
        }
        (disp, rot)
    }
}

/// The model's loads times `load_scale` as forces per particle (N).
pub fn load_forces(model: &Model, load_scale: f64) -> Vec<[f64; 3]> {
    let mut forces = vec![[0.0; 3]; model.particles.len()];
    for &(p, f) in &model.loads {
        for a in 0..3 {
            forces[p][a] += f[a] * load_scale;
        }
    }
    forces
}

/// The error for a factorization whose pivots at `columns` (sorted) collapsed or went negative.
fn singular_error(
    model: &Model,
    reduction: &Reduction,
    dof_of: &[[usize; 6]],
    columns: &[usize],
) -> Error {
    let mut by_dof: Vec<(usize, usize)> = Vec::new();
    for (r, dofs) in dof_of.iter().enumerate() {
        for (a, &k) in dofs.iter().enumerate() {
            if k != FIXED && columns.binary_search(&k).is_ok() {
                by_dof.push((reduction.reps[r], a));
            }
        }
    }
    let shown: Vec<String> = by_dof
        .iter()
        .take(8)
        .map(|&(p, a)| format!("{} of {}", DOF_NAMES[a], model.describe_particle(p)))
        .collect();
    let hint = match model.bond_model {
        crate::model::BondModel::Central => ": central springs need the face diagonals to carry shear",
        crate::model::BondModel::ParallelBond => {
            ": without bending stiffness in the bonds (alpha = 0, or parallel_radius = \"literal-eq6\" whose \
             parallel bond is 2.5e-4 R wide) neighbouring balls can counter-rotate like gears"
        }
    };
    Error::Singular(format!(
        "the stiffness matrix is singular: {} DOF(s) have no stiffness independent of the others \
         (zero-energy modes, a mechanism{hint}); free DOFs: {}{}",
        by_dof.len(),
        shown.join(", "),
        if by_dof.len() > shown.len() {
            ", ..."
        } else {
            ""
        }
    ))
}

/// Flop count of the numeric factorization from the factor's column counts.
fn factor_flops(symbolic: &SymbolicCholesky<usize>) -> f64 {
    match symbolic.raw() {
        faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Supernodal(sym) => {
            let mut flops = 0.0;
            for s in 0..sym.n_supernodes() {
                let node = sym.supernode(s);
                let w = (sym.supernode_end()[s] - sym.supernode_begin()[s]) as f64;
                let below = node.pattern().len() as f64;
                // Each column k of the supernode: (w - k + below) entries updated by the ones after.
                for k in 0..w as usize {
                    let c = w - k as f64 - 1.0 + below;
                    flops += c * c;
                }
            }
            flops
        }
        faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Simplicial(sym) => {
            let cp = sym.col_ptr();
            (0..sym.ncols())
                .map(|c| ((cp[c + 1] - cp[c]) as f64 - 1.0).powi(2))
                .sum()
        }
    }
}

/// The exact small-strain static answer of a model (symmetry-reduced where the model allows).
pub fn solve(model: &Model) -> Result<RunResult> {
    solve_with(model, true)
}

/// As [`solve`]; `reduce = false` solves the full model whatever its symmetry.
pub fn solve_with(model: &Model, reduce: bool) -> Result<RunResult> {
    let factored = Factored::with_reduction(model, reduce)?;
    let mut timer = Timer::start();
    let (disp, rot, refinement) =
        factored.solve_forces_refined(model, &load_forces(model, 1.0), None, 1.0);
    timer.lap("solve");
    let forces = law::bond_forces(model, &disp, rot.as_deref());
    timer.lap("bond forces");
    let mut timings = factored.timings_s.clone();
    timings.extend(timer.into_phases());
    let residual = law::relative_residual(model, rot.is_some(), &forces);
    let mut info = factored.info();
    info.insert(
        "linear_solve".into(),
        serde_json::to_value(refinement).unwrap_or_default(),
    );
    let result = RunResult {
        engine: "native-implicit".into(),
        kinematics: Kinematics::Linear,
        displacement_m: disp,
        rotation_rad: rot,
        bond_forces: forces,
        convergence: Convergence {
            converged: true,
            steps: None,
            residual: Some(residual),
            history: Vec::new(),
            criterion: "direct sparse Cholesky solve with one step of iterative refinement".into(),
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
            "the direct solve produced a non-finite {what}"
        )));
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(bond: &str, nx: usize, ny: usize, nz: usize) -> Model {
        crate::testkit::Beam::paper("central", nx, ny, nz)
            .bond_toml(bond)
            .youngs_modulus_pa(2e8)
            .force_n(0.5)
            .file("t")
            .model()
    }

    fn max_rel_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
        let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale
    }

    #[test]
    fn symmetry_reduced_answer_equals_the_full_model() {
        for (bond, nx, ny, nz) in [
            ("model=\"parallel-bond\"\nalpha=1.0941", 20, 5, 4),
            ("model=\"parallel-bond\"\nalpha=0.5", 21, 4, 3),
            ("model=\"central\"", 20, 4, 4),
            ("model=\"central\"", 19, 5, 3),
        ] {
            let m = model(bond, nx, ny, nz);
            let reduced = solve_with(&m, true).unwrap();
            let full = solve_with(&m, false).unwrap();
            let red_info = &reduced.info["reduction"];
            assert_eq!(
                red_info["planes"].as_array().map(|a| a.len()),
                Some(2),
                "{bond} {nx}"
            );
            let du = max_rel_diff(&reduced.displacement_m, &full.displacement_m);
            assert!(
                du < 1e-9,
                "{bond} nx={nx} ny={ny}: displacement differs by {du:e}"
            );
            if let (Some(a), Some(b)) = (&reduced.rotation_rad, &full.rotation_rad) {
                let dr = max_rel_diff(a, b);
                assert!(dr < 1e-9, "{bond}: rotation differs by {dr:e}");
            }
            // The pins hold in the reduced answer too.
            let umax = full
                .displacement_m
                .iter()
                .flatten()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            for &(p, a) in &m.groups.pins {
                assert!(reduced.displacement_m[p][a].abs() < 1e-12 * umax);
            }
        }
    }
}
