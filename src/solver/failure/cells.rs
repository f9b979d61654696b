//! Neighbour search on a cell list: balls binned into cubic cells of side 2 R_max + skin, each
//! ball compared with the balls of its own and the 13 forward neighbouring cells. Returns every
//! pair closer than Ri + Rj + skin, i < j; with a rebuild whenever some ball has moved more than
//! skin / 2 since the last one, no pair can start touching unseen in between (a Verlet list).

use std::collections::HashMap;

/// Pairs (i, j), i < j, with |x_j - x_i| < R_i + R_j + skin.
pub fn near_pairs(x: &[[f64; 3]], radius: &[f64], skin_m: f64) -> Vec<(usize, usize)> {
    let n = x.len();
    if n < 2 {
        return Vec::new();
    }
    let r_max = radius.iter().cloned().fold(0.0, f64::max);
    let cell = 2.0 * r_max + skin_m;
    let mut lo = [f64::INFINITY; 3];
    for p in x {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
        }
    }
    let key = |p: &[f64; 3]| -> [i64; 3] {
        std::array::from_fn(|a| ((p[a] - lo[a]) / cell).floor() as i64)
    };
    let mut cells: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (p, xp) in x.iter().enumerate() {
        cells.entry(key(xp)).or_default().push(p);
    }
    let mut keys: Vec<&[i64; 3]> = cells.keys().collect();
    keys.sort();
    let mut out = Vec::new();
    let close = |i: usize, j: usize| -> bool {
        let d2: f64 = (0..3).map(|a| (x[j][a] - x[i][a]).powi(2)).sum();
        let reach = radius[i] + radius[j] + skin_m;
        d2 < reach * reach
    };
    for k in keys {
        let own = &cells[k];
        for (a, &i) in own.iter().enumerate() {
            for &j in &own[a + 1..] {
                if close(i, j) {
                    out.push((i.min(j), i.max(j)));
                }
            }
        }
        for off in FORWARD {
            let nk = [k[0] + off[0], k[1] + off[1], k[2] + off[2]];
            if let Some(other) = cells.get(&nk) {
                for &i in own {
                    for &j in other {
                        if close(i, j) {
                            out.push((i.min(j), i.max(j)));
                        }
                    }
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// Half of the 26 neighbour offsets: each pair of cells is visited once.
const FORWARD: [[i64; 3]; 13] = [
    [1, 0, 0],
    [1, 1, 0],
    [0, 1, 0],
    [-1, 1, 0],
    [0, 0, 1],
    [1, 0, 1],
    [-1, 0, 1],
    [0, 1, 1],
    [0, -1, 1],
    [1, 1, 1],
    [-1, 1, 1],
    [1, -1, 1],
    [-1, -1, 1],
];

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn finds_the_same_pairs_as_the_brute_force_search() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 300;
        let x: Vec<[f64; 3]> = (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(0.0..0.01)))
            .collect();
        let r: Vec<f64> = (0..n).map(|_| rng.random_range(2e-4..5e-4)).collect();
        let skin = 1e-4;
        let mut brute = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let d: f64 = (0..3)
                    .map(|a| (x[j][a] - x[i][a]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                if d < r[i] + r[j] + skin {
                    brute.push((i, j));
                }
            }
        }
        assert!(!brute.is_empty());
        assert_eq!(near_pairs(&x, &r, skin), brute);
    }
}
