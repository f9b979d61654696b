//! Fill-reducing order of the particles for the sparse Cholesky: geometric nested dissection.
//!
//! The beam is long and slender, so bisecting its longest extent again and again gives separators
//! of one cross-section (or smaller), the optimal pattern for a lattice; AMD, which knows no
//! geometry, makes a much larger factor on these matrices.

/// Particle adjacency in compressed rows (neighbours of p: `adj[start[p]..start[p+1]]`).
pub struct Graph {
    pub start: Vec<usize>,
    pub adj: Vec<usize>,
    /// Bond index of each adjacency entry.
    pub bond: Vec<usize>,
}

impl Graph {
    pub fn from_pairs(n: usize, pairs: impl Iterator<Item = (usize, usize)> + Clone) -> Graph {
        let mut deg = vec![0usize; n + 1];
        for (i, j) in pairs.clone() {
            deg[i] += 1;
            deg[j] += 1;
        }
        let mut start = vec![0usize; n + 1];
        for p in 0..n {
            start[p + 1] = start[p] + deg[p];
        }
        let mut fill = start.clone();
        let mut adj = vec![0usize; start[n]];
        let mut bond = vec![0usize; start[n]];
        for (k, (i, j)) in pairs.enumerate() {
            adj[fill[i]] = j;
            bond[fill[i]] = k;
            fill[i] += 1;
            adj[fill[j]] = i;
            bond[fill[j]] = k;
            fill[j] += 1;
        }
        Graph { start, adj, bond }
    }

    pub fn neighbours(&self, p: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let r = self.start[p]..self.start[p + 1];
        self.adj[r.clone()]
            .iter()
            .copied()
            .zip(self.bond[r].iter().copied())
    }
}

/// Parts below this size are ordered as they come (they are dense enough already).
const LEAF: usize = 48;

/// Nested-dissection order: `order[k]` is the particle eliminated k-th.
pub fn nested_dissection(positions: &[[f64; 3]], graph: &Graph) -> Vec<usize> {
    let n = positions.len();
    let mut order = Vec::with_capacity(n);
    // Marks which part a particle belongs to while that part is split (u32::MAX: outside).
    let mut part = vec![u32::MAX; n];
    let mut stack: Vec<Task> = vec![Task::Split((0..n).collect())];
    let mut next_label = 0u32;
    while let Some(task) = stack.pop() {
        match task {
            Task::Emit(nodes) => order.extend(nodes),
            Task::Split(nodes) => {
                if nodes.len() <= LEAF {
                    order.extend(nodes);
                    continue;
                }
                let (left, right, sep) = bisect(positions, graph, &nodes, &mut part, next_label);
                next_label = next_label.wrapping_add(2);
                // Processed in stack order: left, then right, then the separator last.
                stack.push(Task::Emit(sep));
                stack.push(Task::Split(right));
                stack.push(Task::Split(left));
            }
        }
    }
    debug_assert_eq!(order.len(), n);
    order
}

enum Task {
    Split(Vec<usize>),
    Emit(Vec<usize>),
}

/// Splits `nodes` at the median of their longest extent. The separator is the side of the cut
/// with fewer nodes touching the other side.
fn bisect(
    x: &[[f64; 3]],
    graph: &Graph,
    nodes: &[usize],
    part: &mut [u32],
    label: u32,
) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &p in nodes {
        for k in 0..3 {
            lo[k] = lo[k].min(x[p][k]);
            hi[k] = hi[k].max(x[p][k]);
        }
    }
    let axis = (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0);
    let mut coords: Vec<f64> = nodes.iter().map(|&p| x[p][axis]).collect();
    let mid = coords.len() / 2;
    coords.select_nth_unstable_by(mid, f64::total_cmp);
    let cut = coords[mid];
    let (a_label, b_label) = (label, label.wrapping_add(1));
    for &p in nodes {
        part[p] = if x[p][axis] < cut { a_label } else { b_label };
    }
    // When every node sits at or beyond the median (ties), split by count instead.
    if nodes.iter().all(|&p| part[p] == b_label) {
        for &p in &nodes[..mid] {
            part[p] = a_label;
        }
    }
    let touches =
        |p: usize, other: u32, part: &[u32]| graph.neighbours(p).any(|(q, _)| part[q] == other);
    let a_boundary = nodes
        .iter()
        .filter(|&&p| part[p] == a_label && touches(p, b_label, part))
        .count();
    let b_boundary = nodes
        .iter()
        .filter(|&&p| part[p] == b_label && touches(p, a_label, part))
        .count();
    let (sep_label, other) = if b_boundary <= a_boundary {
        (b_label, a_label)
    } else {
        (a_label, b_label)
    };
    let mut sep = Vec::new();
    let mut left = Vec::new();
    let mut right = Vec::new();
    for &p in nodes {
        if part[p] == sep_label && touches(p, other, part) {
            sep.push(p);
        } else if part[p] == a_label {
            left.push(p);
        } else {
            right.push(p);
        }
    }
    for &p in nodes {
        part[p] = u32::MAX;
    }
    (left, right, sep)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_a_permutation_and_separators_separate() {
        let (nx, ny) = (40, 5);
        let pos: Vec<[f64; 3]> = (0..nx * ny)
            .map(|k| [(k / ny) as f64, (k % ny) as f64, 0.0])
            .collect();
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
        let order = nested_dissection(&pos, &g);
        let mut seen = order.clone();
        seen.sort();
        assert_eq!(seen, (0..nx * ny).collect::<Vec<_>>());
        // The last ny nodes are the top separator: one column of the strip.
        let top: std::collections::BTreeSet<usize> =
            order[order.len() - ny..].iter().map(|&p| p / ny).collect();
        assert_eq!(top.len(), 1);
    }
}
