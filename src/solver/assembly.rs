//! Assembly of a bonded network's constrained stiffness for the sparse Cholesky factorization:
//! the lower triangle of D K D in CSC with its columns in elimination order, and D (unit-diagonal
//! scaling). The bond matrices are given by the caller: the small-strain law's (`implicit`) or a
//! consistent tangent at the current configuration (`newton`).

use super::ordering::Graph;
use crate::model::Model;
use rayon::prelude::*;

/// The index of a held DOF in `dof_of` tables.
pub const FIXED: usize = usize::MAX;

/// One bond of the full model seen from the representatives: its ends' representatives and the
/// DOF signs that map them onto the bond's own ends.
pub struct ReducedBond {
    pub bond: usize,
    pub rep: [usize; 2],
    pub sign: [[f64; 6]; 2],
}

/// A bond's 12 x 12 matrix in (u_i, theta_i, u_j, theta_j), or in the leading (u_i, u_j) 6 x 6
/// for 3-DOF models (`bond_law::bond_stiffness_matrix`'s layout), by the model's bond index.
pub type BondMatrix<'a> = dyn Fn(usize) -> [[f64; 12]; 12] + Sync + 'a;

/// Lower triangle of D K D in CSC, columns in elimination order, plus D. Rows and columns are
/// the representatives' free DOFs; every bond of the full model adds T^T K_b T.
#[allow(clippy::too_many_arguments)]
pub fn assemble(
    model: &Model,
    bond_matrix: &BondMatrix,
    bonds: &[ReducedBond],
    graph: &Graph,
    self_loops: &[Vec<usize>],
    order: &[usize],
    dof_of: &[[usize; 6]],
    n: usize,
) -> (Vec<usize>, Vec<usize>, Vec<f64>, Vec<f64>) {
    let ndof = model.dofs_per_particle();
    let np = order.len();
    let mut rank = vec![0usize; np];
    for (r, &p) in order.iter().enumerate() {
        rank[p] = r;
    }
    let free = |p: usize| -> Vec<usize> { (0..ndof).filter(|&a| dof_of[p][a] != FIXED).collect() };
    // Lower neighbours of each representative, by rank.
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
    // Column pointers, and where each representative's columns start in the value array.
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0usize);
    let mut node_start = vec![0usize; np];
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

    // Each representative owns a contiguous slice of both arrays: fill them in parallel.
    let mut slices: Vec<(usize, &mut [usize], &mut [f64])> = Vec::with_capacity(np);
    {
        let mut rest_r: &mut [usize] = &mut row_idx;
        let mut rest_v: &mut [f64] = &mut values;
        for (k, &p) in order.iter().enumerate() {
            let end = order
                .get(k + 1)
                .map(|&next| node_start[next])
                .unwrap_or(nnz);
            let len = end - node_start[p];
            let (r, rr) = std::mem::take(&mut rest_r).split_at_mut(len);
            let (v, vv) = std::mem::take(&mut rest_v).split_at_mut(len);
            slices.push((p, r, v));
            rest_r = rr;
            rest_v = vv;
        }
    }
    slices.into_par_iter().for_each(|(p, rows, vals)| {
        let fp = free(p);
        let k = fp.len();
        let below: usize = lower[p].iter().map(|&q| nfree[q]).sum();
        // Offset of column t inside this slice, and of neighbour block q within a column.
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
        // Adds sum over end pairs (row end, column end) of the signed bond matrix into the block
        // of rows `row_free` (starting at `row_base(t)` in column t); the diagonal block keeps
        // only its lower triangle.
        let mut add_block = |rb: &ReducedBond,
                             kb: &[[f64; 12]; 12],
                             row_ends: &[usize],
                             col_ends: &[usize],
                             row_free: &[usize],
                             row_base: &dyn Fn(usize) -> usize,
                             diagonal: bool| {
            for t in 0..k {
                let a = fp[t];
                let first = if diagonal { t } else { 0 };
                for (s, &b) in row_free.iter().enumerate().skip(first) {
                    let mut v = 0.0;
                    for &er in row_ends {
                        for &ec in col_ends {
                            v += rb.sign[er][b] * rb.sign[ec][a] * kb[er * ndof + b][ec * ndof + a];
                        }
                    }
                    vals[row_base(t) + s] += v;
                }
            }
        };
        // In column t the diagonal block's rows fp[t..] start at col_off(t).
        let diag_base = |t: usize| col_off(t) - t;
        for &e in &self_loops[p] {
            let rb = &bonds[e];
            let kb = bond_matrix(rb.bond);
            add_block(rb, &kb, &[0, 1], &[0, 1], &fp, &diag_base, true);
        }
        for (q, e) in graph.neighbours(p) {
            let rb = &bonds[e];
            let kb = bond_matrix(rb.bond);
            let ep = if rb.rep[0] == p { 0 } else { 1 };
            add_block(rb, &kb, &[ep], &[ep], &fp, &diag_base, true);
            if rank[q] > rank[p] {
                let Ok(qi) = lower[p].binary_search_by_key(&rank[q], |&x| rank[x]) else {
                    continue;
                };
                let off_base = |t: usize| col_off(t) + (k - t) + block_off[qi];
                add_block(rb, &kb, &[1 - ep], &[ep], &free(q), &off_base, false);
            }
        }
    });

    // Unit-diagonal scaling.
    let diag: Vec<f64> = (0..n).map(|c| values[col_ptr[c]]).collect();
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
