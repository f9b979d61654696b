//! Bonds regrouped for fast, vectorisable force loops.
//!
//! A *family* is a set of bonds with the same id shift s = j - i, the same reference vector
//! D = X_j - X_i, the same stiffness and the same radii. In a lattice numbered like ours every bond
//! direction is one family, and its bonds have i in long runs: slot k of a family is the pair
//! (lo + k, lo + k + s). Gaps in a run (balls on a boundary with no neighbour that way) are kept as
//! *ghost* slots with a zero mask, so that every loop runs over contiguous particle ranges. A gap
//! longer than `MAX_GAP` starts a new family instead.

use crate::error::{Error, Result};
use crate::model::stiffness::BondStiffness;
use crate::model::Model;
use std::collections::HashMap;

/// Longest run of ghost slots kept inside one family.
const MAX_GAP: usize = 64;

/// Marks a ghost slot in `Family::bond`.
pub const GHOST: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub struct Family {
    /// j - i of every slot.
    pub shift: usize,
    /// Particle i of the first slot.
    pub lo: usize,
    /// Number of slots (bonds and ghosts).
    pub len: usize,
    /// Reference bond vector X_j - X_i (m) and its length r0 (m).
    pub d: [f64; 3],
    pub r0: f64,
    pub stiffness: BondStiffness,
    pub radius_i_m: f64,
    pub radius_j_m: f64,
    /// 1 for a bond, 0 for a ghost slot.
    pub mask: Vec<f64>,
    /// Model bond index of each slot, GHOST for a ghost.
    pub bond: Vec<u32>,
}

impl Family {
    /// Particle range of the i ends, [lo, lo + len).
    pub fn i_end(&self) -> (usize, usize) {
        (self.lo, self.lo + self.len)
    }
    /// Particle range of the j ends.
    pub fn j_end(&self) -> (usize, usize) {
        (self.lo + self.shift, self.lo + self.len + self.shift)
    }
}

#[derive(Debug, Clone)]
pub struct Layout {
    pub families: Vec<Family>,
    pub max_shift: usize,
    pub slots: usize,
}

impl Layout {
    pub fn of(model: &Model) -> Result<Layout> {
        let n = model.particles.len();
        if n >= GHOST as usize || model.bonds.len() >= GHOST as usize {
            return Err(Error::Other(format!(
                "native-explicit handles at most {} particles and bonds",
                GHOST - 1
            )));
        }
        // Group the bonds by what a family shares. Reference vectors are compared after rounding
        // to 1e-9 of their length: lattice positions computed as (ix + 1/2) d differ in the last
        // bits from one ix to the next.
        type Key = (usize, [i64; 3], [u64; 4], [u64; 2]);
        let mut groups: HashMap<Key, Vec<usize>> = HashMap::new();
        let mut order: Vec<Key> = Vec::new();
        for (b, bond) in model.bonds.iter().enumerate() {
            if bond.i >= bond.j || bond.j >= n {
                return Err(Error::Other(format!(
                    "bond {b} joins particles {} and {}: native-explicit needs i < j < {n}",
                    bond.i, bond.j
                )));
            }
            let (xi, xj) = (
                model.particles[bond.i].position_m,
                model.particles[bond.j].position_m,
            );
            let d = [xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if len <= 0.0 || !len.is_finite() {
                return Err(Error::Other(format!(
                    "bond {b}: its particles {} and {} sit at the same point",
                    bond.i, bond.j
                )));
            }
            let q = 1e-9 * len;
            let k = bond.stiffness;
            let key: Key = (
                bond.j - bond.i,
                [
                    (d[0] / q).round() as i64,
                    (d[1] / q).round() as i64,
                    (d[2] / q).round() as i64,
                ],
                [
                    k.kn_n_per_m.to_bits(),
                    k.ks_n_per_m.to_bits(),
                    k.kb_nm_per_rad.to_bits(),
                    k.kt_nm_per_rad.to_bits(),
                ],
                [
                    model.particles[bond.i].radius_m.to_bits(),
                    model.particles[bond.j].radius_m.to_bits(),
                ],
            );
            groups
                .entry(key)
                .or_insert_with(|| {
                    order.push(key);
                    Vec::new()
                })
                .push(b);
        }
        let mut families = Vec::new();
        for key in &order {
            let mut pending = groups[key].clone();
            // Duplicated pairs cannot share a slot: each pass takes one bond per i.
            while !pending.is_empty() {
                pending.sort_by_key(|&b| (model.bonds[b].i, b));
                let mut repeat = Vec::new();
                let mut run: Vec<usize> = Vec::new();
                for &b in &pending {
                    let i = model.bonds[b].i;
                    match run.last().map(|&l| model.bonds[l].i) {
                        Some(last) if last == i => repeat.push(b),
                        Some(last) if i - last > MAX_GAP + 1 => {
                            families.push(family(model, &run));
                            run = vec![b];
                        }
                        _ => run.push(b),
                    }
                }
                if !run.is_empty() {
                    families.push(family(model, &run));
                }
                pending = repeat;
            }
        }
        let slots = families.iter().map(|f| f.len).sum();
        let max_shift = families.iter().map(|f| f.shift).max().unwrap_or(0);
        Ok(Layout {
            families,
            max_shift,
            slots,
        })
    }
}

/// One family from bonds sorted by i, with distinct i and gaps of at most MAX_GAP.
fn family(model: &Model, run: &[usize]) -> Family {
    let first = &model.bonds[run[0]];
    let lo = first.i;
    let len = model.bonds[run[run.len() - 1]].i - lo + 1;
    let mut mask = vec![0.0; len];
    let mut bond = vec![GHOST; len];
    // The family's reference vector is that of its first bond; the others agree to 1e-9 of r0.
    let (xi, xj) = (
        model.particles[first.i].position_m,
        model.particles[first.j].position_m,
    );
    let d = [xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]];
    for &b in run {
        let k = model.bonds[b].i - lo;
        mask[k] = 1.0;
        bond[k] = b as u32;
    }
    Family {
        shift: first.j - first.i,
        lo,
        len,
        d,
        r0: (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt(),
        stiffness: first.stiffness,
        radius_i_m: model.particles[first.i].radius_m,
        radius_j_m: model.particles[first.j].radius_m,
        mask,
        bond,
    }
}
