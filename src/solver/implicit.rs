//! Exact small-strain statics: assemble K of the bonded network, eliminate the fixed DOFs,
//! factor K = L L^T with faer's supernodal sparse Cholesky, solve.
//!
//! The matrix is assembled directly in nested-dissection order (see `ordering`), and scaled to
//! unit diagonal (D K D y = D f, u = D y): translational and rotational DOFs differ by R^2 in
//! stiffness, and a unit diagonal makes the singularity test a plain pivot threshold.

use super::ordering::{nested_dissection, Graph};
use crate::bond_law::{self, bond_stiffness_matrix};
use crate::error::{Error, Result};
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
use rayon::prelude::*;

const FIXED: usize = usize::MAX;

/// A pivot below this fraction of its (unit) diagonal means the DOF has no stiffness of its own
/// once the DOFs before it are eliminated: the matrix is singular to working precision.
const PIVOT_TOLERANCE: f64 = 1e-10;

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
    dof_of: Vec<[usize; 6]>,
    scale: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    pub stats: FactorStats,
    pub timings_s: Vec<(String, f64)>,
}

impl Factored {
    /// Assembles and factors the constrained stiffness of `model`.
    pub fn new(model: &Model) -> Result<Factored> {
        super::constraints::check_rigid_modes(model)?;
        let mut timer = Timer::start();
        let graph = Graph::from_pairs(
            model.particles.len(),
            model.bonds.iter().map(|b| (b.i, b.j)),
        );
        let positions: Vec<[f64; 3]> = model.particles.iter().map(|p| p.position_m).collect();
        let order = nested_dissection(&positions, &graph);
        timer.lap("order");

        let ndof = model.dofs_per_particle();
        let mut dof_of = vec![[FIXED; 6]; model.particles.len()];
        let mut n = 0;
        for &p in &order {
            for a in 0..ndof {
                if !model.fixed[p][a] {
                    dof_of[p][a] = n;
                    n += 1;
                }
            }
        }
        let (col_ptr, row_idx, values, scale) = assemble(model, &graph, &order, &dof_of, n);
        timer.lap("assemble");

        let symbolic_mat = SymbolicSparseColMat::<usize>::new_checked(n, n, col_ptr, None, row_idx);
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

        let par = Par::rayon(0);
        let mut l_values = vec![0.0f64; symbolic.len_val()];
        let mut mem =
            MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()));
        let a = SparseColMatRef::<usize, f64>::new(symbolic_mat.as_ref(), &values);
        let regularization = LltRegularization {
            // Clamp a collapsed pivot to a huge value so that the factorization finishes and the
            // collapsed DOFs can be listed; any such DOF makes the solve an error below.
            dynamic_regularization_delta: 1e30,
            dynamic_regularization_epsilon: PIVOT_TOLERANCE,
        };
        symbolic
            .factorize_numeric_llt(
                &mut l_values,
                a,
                Side::Lower,
                regularization,
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| Error::Numerical(format!("Cholesky factorization failed: {e:?}")))?;
        timer.lap("factor");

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
        let f = Factored {
            dof_of,
            scale,
            symbolic,
            l_values,
            stats,
            timings_s: timer.into_phases(),
        };
        f.check_pivots(model)?;
        Ok(f)
    }

    /// Refuses a factorization in which some pivot collapsed (a mechanism).
    fn check_pivots(&self, model: &Model) -> Result<()> {
        let collapsed = self.collapsed_dofs();
        if collapsed.is_empty() {
            return Ok(());
        }
        let mut by_dof: Vec<(usize, usize)> = Vec::new();
        for (p, dofs) in self.dof_of.iter().enumerate() {
            for (a, &k) in dofs.iter().enumerate() {
                if k != FIXED && collapsed.binary_search(&k).is_ok() {
                    by_dof.push((p, a));
                }
            }
        }
        let shown: Vec<String> = by_dof
            .iter()
            .take(8)
            .map(|&(p, a)| format!("{} of {}", DOF_NAMES[a], model.describe_particle(p)))
            .collect();
        Err(Error::Singular(format!(
            "the stiffness matrix is singular: {} DOF(s) have no stiffness independent of the others \
             (zero-energy modes, a mechanism{}); free DOFs: {}{}",
            by_dof.len(),
            if model.bond_model == crate::model::BondModel::Central {
                ": central springs need the face diagonals to carry shear"
            } else {
                ""
            },
            shown.join(", "),
            if by_dof.len() > shown.len() { ", ..." } else { "" }
        )))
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

    /// Solves K u = f for the model's loads scaled by `load_scale`, with every stiffness scaled
    /// by `stiffness_scale`. Returns (displacements, rotations) per particle.
    pub fn solve(
        &self,
        model: &Model,
        load_scale: f64,
        stiffness_scale: f64,
    ) -> (Vec<[f64; 3]>, Option<Vec<[f64; 3]>>) {
        let n = self.stats.free_dofs;
        let mut rhs = vec![0.0f64; n];
        for &(p, f) in &model.loads {
            for a in 0..3 {
                let k = self.dof_of[p][a];
                if k != FIXED {
                    rhs[k] += f[a] * load_scale * self.scale[k];
                }
            }
        }
        let par = Par::rayon(0);
        let llt = LltRef::<usize, f64>::new(&self.symbolic, &self.l_values);
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, par));
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut rhs, n, 1),
            par,
            MemStack::new(&mut mem),
        );
        let ndof = model.dofs_per_particle();
        let unscale = |k: usize| -> f64 {
            if k == FIXED {
                0.0
            } else {
                rhs[k] * self.scale[k] / stiffness_scale
            }
        };
        let disp: Vec<[f64; 3]> = self
            .dof_of
            .iter()
            .map(|d| [unscale(d[0]), unscale(d[1]), unscale(d[2])])
            .collect();
        let rot = (ndof == 6).then(|| {
            self.dof_of
                .iter()
                .map(|d| [unscale(d[3]), unscale(d[4]), unscale(d[5])])
                .collect()
        });
        (disp, rot)
    }
}

impl Factored {
    /// Solves K u = f for any forces (N) and moments (N m) per particle, with every stiffness
    /// scaled by `stiffness_scale`: the step of a viscoelastic creep run, whose load is the
    /// external force plus the bonds' remembered forces. Entries on fixed DOFs are reactions and
    /// are ignored; `moments` is ignored for 3-DOF models. Returns (displacements, rotations).
    pub fn solve_forces(
        &self,
        model: &Model,
        forces_n: &[[f64; 3]],
        moments_nm: Option<&[[f64; 3]]>,
        stiffness_scale: f64,
    ) -> (Vec<[f64; 3]>, Option<Vec<[f64; 3]>>) {
        let n = self.stats.free_dofs;
        let ndof = model.dofs_per_particle();
        let mut rhs = vec![0.0f64; n];
        for (p, dofs) in self.dof_of.iter().enumerate() {
            for a in 0..3 {
                let k = dofs[a];
                if k != FIXED {
                    rhs[k] += forces_n[p][a] * self.scale[k];
                }
            }
            if let (6, Some(m)) = (ndof, moments_nm) {
                for a in 0..3 {
                    let k = dofs[3 + a];
                    if k != FIXED {
                        rhs[k] += m[p][a] * self.scale[k];
                    }
                }
            }
        }
        let par = Par::rayon(0);
        let llt = LltRef::<usize, f64>::new(&self.symbolic, &self.l_values);
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, par));
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut rhs, n, 1),
            par,
            MemStack::new(&mut mem),
        );
        let unscale = |k: usize| -> f64 {
            if k == FIXED {
                0.0
            } else {
                rhs[k] * self.scale[k] / stiffness_scale
            }
        };
        let disp = self
            .dof_of
            .iter()
            .map(|d| [unscale(d[0]), unscale(d[1]), unscale(d[2])])
            .collect();
        let rot = (ndof == 6).then(|| {
            self.dof_of
                .iter()
                .map(|d| [unscale(d[3]), unscale(d[4]), unscale(d[5])])
                .collect()
        });
        (disp, rot)
    }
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

/// Lower triangle of D K D in CSC, columns in elimination order, plus D.
fn assemble(
    model: &Model,
    graph: &Graph,
    order: &[usize],
    dof_of: &[[usize; 6]],
    n: usize,
) -> (Vec<usize>, Vec<usize>, Vec<f64>, Vec<f64>) {
    let ndof = model.dofs_per_particle();
    let np = model.particles.len();
    let mut rank = vec![0usize; np];
    for (r, &p) in order.iter().enumerate() {
        rank[p] = r;
    }
    let free = |p: usize| -> Vec<usize> { (0..ndof).filter(|&a| dof_of[p][a] != FIXED).collect() };
    // Lower neighbours of each particle, by rank.
    let lower: Vec<Vec<usize>> = (0..np)
        .into_par_iter()
        .map(|p| {
            let mut v: Vec<usize> = graph
                .neighbours(p)
                .map(|(q, _)| q)
                .filter(|&q| rank[q] > rank[p])
                .collect();
            v.sort_unstable_by_key(|&q| rank[q]);
            v.dedup();
            v
        })
        .collect();
    let nfree: Vec<usize> = (0..np).map(|p| free(p).len()).collect();
    // Column pointers, and where each particle's columns start in the value array.
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0usize);
    let mut node_start = vec![0usize; np + 1];
    for &p in order {
        node_start[p] = *col_ptr.last().unwrap_or(&0);
        let below: usize = lower[p].iter().map(|&q| nfree[q]).sum();
        for t in 0..nfree[p] {
            let len = (nfree[p] - t) + below;
            col_ptr.push(col_ptr.last().unwrap_or(&0) + len);
        }
    }
    let nnz = *col_ptr.last().unwrap_or(&0);
    let mut row_idx = vec![0usize; nnz];
    let mut values = vec![0.0f64; nnz];

    // Each particle owns a contiguous slice of both arrays: fill them in parallel.
    let mut slices: Vec<(usize, &mut [usize], &mut [f64])> = Vec::with_capacity(np);
    {
        let mut rest_r: &mut [usize] = &mut row_idx;
        let mut rest_v: &mut [f64] = &mut values;
        let mut offset = 0;
        for &p in order {
            let end = if let Some(&next) = order.get(rank[p] + 1) {
                node_start[next]
            } else {
                nnz
            };
            let len = end - offset;
            let (r, rr) = std::mem::take(&mut rest_r).split_at_mut(len);
            let (v, vv) = std::mem::take(&mut rest_v).split_at_mut(len);
            slices.push((p, r, v));
            rest_r = rr;
            rest_v = vv;
            offset = end;
        }
    }
    slices.into_par_iter().for_each(|(p, rows, vals)| {
        let fp = free(p);
        let k = fp.len();
        let below: usize = lower[p].iter().map(|&q| nfree[q]).sum();
        // Offset of column t inside this particle's slice, and of neighbour block q in a column.
        let col_off = |t: usize| -> usize { (0..t).map(|s| (k - s) + below).sum() };
        let mut block_off = Vec::with_capacity(lower[p].len());
        let mut acc = 0;
        for &q in &lower[p] {
            block_off.push(acc);
            acc += nfree[q];
        }
        for t in 0..k {
            let base = col_off(t);
            for (s, &a) in fp[t..].iter().enumerate() {
                rows[base + s] = dof_of[p][a];
            }
            for (qi, &q) in lower[p].iter().enumerate() {
                for (s, &b) in free(q).iter().enumerate() {
                    rows[base + (k - t) + block_off[qi] + s] = dof_of[q][b];
                }
            }
        }
        for (q, bi) in graph.neighbours(p) {
            let bond = &model.bonds[bi];
            let kb = bond_stiffness_matrix(model, bond, ndof);
            let local = |x: usize, a: usize| -> usize {
                if x == bond.i {
                    a
                } else {
                    ndof + a
                }
            };
            // Diagonal block (p, p): rows a >= column a, within p's free DOFs.
            for t in 0..k {
                let base = col_off(t);
                let a = fp[t];
                for (s, &b) in fp[t..].iter().enumerate() {
                    vals[base + s] += kb[local(p, b)][local(p, a)];
                }
            }
            // Off-diagonal block (q, p) when q comes later.
            if rank[q] > rank[p] {
                let qi = lower[p]
                    .binary_search_by_key(&rank[q], |&x| rank[x])
                    .unwrap_or(usize::MAX);
                if qi == usize::MAX {
                    continue;
                }
                let fq = free(q);
                for t in 0..k {
                    let base = col_off(t) + (k - t) + block_off[qi];
                    let a = fp[t];
                    for (s, &b) in fq.iter().enumerate() {
                        vals[base + s] += kb[local(q, b)][local(p, a)];
                    }
                }
            }
        }
    });

    // Unit-diagonal scaling.
    let mut diag = vec![0.0f64; n];
    for c in 0..n {
        // The first entry of every column is its diagonal.
        diag[c] = values[col_ptr[c]];
    }
    let scale: Vec<f64> = diag
        .iter()
        .map(|&d| if d > 0.0 { 1.0 / d.sqrt() } else { 1.0 })
        .collect();
    for c in 0..n {
        for k in col_ptr[c]..col_ptr[c + 1] {
            values[k] *= scale[c] * scale[row_idx[k]];
        }
    }
    (col_ptr, row_idx, values, scale)
}

/// The exact small-strain static answer of a model.
pub fn solve(model: &Model) -> Result<RunResult> {
    let factored = Factored::new(model)?;
    let mut timer = Timer::start();
    let (disp, rot) = factored.solve(model, 1.0, 1.0);
    timer.lap("solve");
    let forces = bond_law::bond_forces(model, &disp, rot.as_deref());
    timer.lap("bond forces");
    let mut timings = factored.timings_s.clone();
    timings.extend(timer.into_phases());
    let residual = relative_residual(model, &disp, rot.as_deref(), &forces);
    let mut info = serde_json::Map::new();
    info.insert(
        "factor".into(),
        serde_json::to_value(factored.stats).unwrap_or_default(),
    );
    info.insert("ordering".into(), "geometric nested dissection".into());
    info.insert("threads".into(), rayon::current_num_threads().into());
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
            criterion: "direct sparse Cholesky solve".into(),
        },
        timings_s: timings,
        info,
    };
    if let Some(what) = result.first_non_finite() {
        return Err(Error::Numerical(format!(
            "the direct solve produced a non-finite {what}"
        )));
    }
    Ok(result)
}

/// |unbalanced force on the free DOFs| / |load|, forces and moments (moments over R).
pub fn relative_residual(
    model: &Model,
    _disp: &[[f64; 3]],
    rot: Option<&[[f64; 3]]>,
    forces: &[bond_law::BondForce],
) -> f64 {
    let (mut f, m) = bond_law::particle_loads(model, forces);
    for &(p, load) in &model.loads {
        f[p] = bond_law::add(f[p], load);
    }
    let mut sum = 0.0;
    for (p, fp) in f.iter().enumerate() {
        for a in 0..3 {
            if !model.fixed[p][a] {
                sum += fp[a] * fp[a];
            }
        }
        if rot.is_some() {
            let r = model.particles[p].radius_m;
            for a in 0..3 {
                if !model.fixed[p][3 + a] {
                    sum += (m[p][a] / r).powi(2);
                }
            }
        }
    }
    let load: f64 = model
        .loads
        .iter()
        .map(|(_, l)| bond_law::dot(*l, *l))
        .sum::<f64>();
    (sum / load.max(f64::MIN_POSITIVE)).sqrt()
}
