//! Fill-reducing order of the particles for the sparse Cholesky: METIS nested dissection of the
//! particle graph (each particle's DOFs stay together).
//!
//! On the paper beam METIS (3 separators tried per level, 50 % imbalance allowed) gives a factor
//! of 3.3e8 nonzeros and 7.3e11 flops, against 4.1e8 / 1.0e12 for AMD on the DOF matrix and
//! 5.4e8 / 1.3e12 for plain coordinate bisection.

use crate::error::{Error, Result};

/// Particle adjacency in compressed rows (neighbours of p: `adj[start[p]..start[p+1]]`).
pub struct Graph {
    pub start: Vec<usize>,
    pub adj: Vec<usize>,
    /// Index of the edge (bond) each adjacency entry came from.
    pub edge: Vec<usize>,
}

impl Graph {
    /// Undirected graph of `n` nodes from edges (i, j); self-loops are left out.
    pub fn from_pairs(n: usize, pairs: impl Iterator<Item = (usize, usize)> + Clone) -> Graph {
        let mut deg = vec![0usize; n + 1];
        for (i, j) in pairs.clone() {
            if i != j {
                deg[i] += 1;
                deg[j] += 1;
            }
        }
        let mut start = vec![0usize; n + 1];
        for p in 0..n {
            start[p + 1] = start[p] + deg[p];
        }
        let mut fill = start.clone();
        let mut adj = vec![0usize; start[n]];
        let mut edge = vec![0usize; start[n]];
        for (k, (i, j)) in pairs.enumerate() {
            if i == j {
                continue;
            }
            adj[fill[i]] = j;
            edge[fill[i]] = k;
            fill[i] += 1;
            adj[fill[j]] = i;
            edge[fill[j]] = k;
            fill[j] += 1;
        }
        Graph { start, adj, edge }
    }

    pub fn len(&self) -> usize {
        self.start.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// (neighbour, edge index) pairs of node p.
    pub fn neighbours(&self, p: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let r = self.start[p]..self.start[p + 1];
        self.adj[r.clone()]
            .iter()
            .copied()
            .zip(self.edge[r].iter().copied())
    }
}

/// METIS_NodeND order: `order[k]` is the node eliminated k-th. Deterministic (fixed seed).
pub fn nested_dissection(graph: &Graph) -> Result<Vec<usize>> {
    use metis_sys::{
        idx_t, moptions_et_METIS_OPTION_NSEPS as NSEPS, moptions_et_METIS_OPTION_UFACTOR as UFACTOR,
    };
    let n = graph.len();
    if n <= 2 {
        return Ok((0..n).collect());
    }
    // METIS wants a simple graph: drop repeated neighbours (mirror images of one bond).
    let mut xadj: Vec<idx_t> = Vec::with_capacity(n + 1);
    let mut adjncy: Vec<idx_t> = Vec::with_capacity(graph.adj.len());
    xadj.push(0);
    let mut row = Vec::new();
    for p in 0..n {
        row.clear();
        row.extend(graph.neighbours(p).map(|(q, _)| q as idx_t));
        row.sort_unstable();
        row.dedup();
        adjncy.extend_from_slice(&row);
        xadj.push(adjncy.len() as idx_t);
    }
    let mut nvtxs = n as idx_t;
    let mut perm = vec![0 as idx_t; n];
    let mut iperm = vec![0 as idx_t; n];
    let mut options = [0 as idx_t; metis_sys::METIS_NOPTIONS as usize];
    // SAFETY: the arrays outlive the call and have the sizes METIS_NodeND documents
    // (xadj n+1, adjncy xadj[n], perm and iperm n); METIS does not keep the pointers.
    let status = unsafe {
        metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr());
        options[NSEPS as usize] = 3;
        options[UFACTOR as usize] = 500;
        metis_sys::METIS_NodeND(
            &mut nvtxs,
            xadj.as_mut_ptr(),
            adjncy.as_mut_ptr(),
            std::ptr::null_mut(),
            options.as_mut_ptr(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    if status != metis_sys::rstatus_et_METIS_OK {
        return Err(Error::Numerical(format!(
            "METIS_NodeND failed with status {status}"
        )));
    }
    // METIS: row i of the permuted matrix is row perm[i] of the original.
    Ok(perm.into_iter().map(|p| p as usize).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_a_permutation() {
        let (nx, ny) = (40, 5);
        let pairs: Vec<(usize, usize)> = (0..nx * ny)
            .flat_map(|k| {
                let mut v = vec![];
                if k % ny + 1 < ny {
                    v.push((k, k + 1));
                }
                if k + ny < nx * ny {
                    v.push((k, k + ny));
                }
                v
            })
            .collect();
        let g = Graph::from_pairs(nx * ny, pairs.iter().copied());
        let mut order = nested_dissection(&g).unwrap();
        order.sort();
        assert_eq!(order, (0..nx * ny).collect::<Vec<_>>());
    }
}
