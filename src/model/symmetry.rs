//! Symmetry: a scene symmetric about the midspan and mid-width planes is solved on one half or
//! quarter of its particles, and a scene that is the same in every row across the width, whose
//! bonds either lie in an x-z plane or point exactly across it (the parallel-bond lattice), is
//! solved on one row of balls: a plane problem. Both are exact.
//!
//! Why the plane problem is exact: with loads and supports the same in every row, the field with
//! u_y = theta_x = theta_z = 0 and the same (u_x, u_z, theta_y) in every row leaves the bonds along
//! y unstrained (equal displacements, no relative rotation, and n x theta = 0 for n = y and theta
//! along y), and bonds in an x-z plane produce no force out of it; so the in-plane answer of one
//! row satisfies equilibrium of the whole beam and, the solution being unique, is the answer.
//! A central lattice fails the check (its face diagonals cross rows at an angle).
//!
//! The symmetric load of a symmetric beam has a symmetric answer (up to the rigid motion the pins
//! fix), so every particle's DOFs are its representative's with a sign: a reflection across the
//! plane normal to axis a flips translation a and the two rotations about the other axes. The
//! reduced stiffness is the full one restricted to that subspace, sum_b T_b^T K_b T_b over every
//! bond b of the full model: nothing is approximated. Pins that are not themselves symmetric
//! (they only remove rigid-body motion and carry no reaction) are dropped and restored afterwards
//! by the rigid motion that zeroes them.

use crate::model::Model;
use serde::Serialize;
use std::collections::HashMap;

/// A map from the full model's DOFs to the DOFs actually solved for.
#[derive(Debug, Clone, Serialize)]
pub struct Reduction {
    /// Full particle -> representative index.
    #[serde(skip)]
    pub rep_of: Vec<usize>,
    /// Full particle -> sign of each DOF (ux uy uz rx ry rz) relative to its representative's.
    #[serde(skip)]
    pub sign: Vec<[f64; 6]>,
    /// Representative index -> full particle id.
    #[serde(skip)]
    pub reps: Vec<usize>,
    /// Per representative: DOFs held at zero (supports, kept pins, DOFs a mirror forces to zero).
    #[serde(skip)]
    pub fixed: Vec<[bool; 6]>,
    /// Mirror planes used, in words.
    pub planes: Vec<String>,
    /// Pins dropped from the reduced problem and restored by a rigid-body correction.
    pub dropped_pins: Vec<(usize, usize)>,
    /// Why a plane was not used, when a check failed.
    pub notes: Vec<String>,
    pub representatives: usize,
}

impl Reduction {
    /// No reduction: every particle is its own representative.
    pub fn identity(model: &Model) -> Reduction {
        let n = model.particles.len();
        Reduction {
            rep_of: (0..n).collect(),
            sign: vec![[1.0; 6]; n],
            reps: (0..n).collect(),
            fixed: model.fixed.clone(),
            planes: Vec::new(),
            dropped_pins: Vec::new(),
            notes: Vec::new(),
            representatives: n,
        }
    }

    pub fn is_identity(&self) -> bool {
        self.planes.is_empty()
    }

    /// Uses every mirror plane (midspan x, then mid-width y) under which the whole model (positions,
    /// radii, bonds and their stiffness, supports, loads) is symmetric.
    pub fn analyse(model: &Model) -> Reduction {
        let mut notes = Vec::new();
        let mut mirrors: Vec<Mirror> = Vec::new();
        match Mirror::find(model, 0) {
            Ok(m) => mirrors.push(m),
            Err(why) => notes.push(format!("{} plane not used: {why}", AXIS_PLANE[0])),
        }
        // Across the width: one row if the scene is a plane problem, else the mid-width mirror.
        // Either alone would leave the x pin's rigid mode free: use them only with the midspan plane.
        if !mirrors.is_empty() {
            match Mirror::uniform_rows(model) {
                Ok(m) => mirrors.push(m),
                Err(why) => {
                    notes.push(format!("plane problem not used: {why}"));
                    match Mirror::find(model, 1) {
                        Ok(m) => mirrors.push(m),
                        Err(why) => notes.push(format!("{} plane not used: {why}", AXIS_PLANE[1])),
                    }
                }
            }
        }
        if mirrors.is_empty() {
            let mut r = Reduction::identity(model);
            r.notes = notes;
            return r;
        }
        let n = model.particles.len();
        let mut rep_of = vec![usize::MAX; n];
        let mut sign = vec![[1.0; 6]; n];
        let mut reps = Vec::new();
        let mut rep_particle = vec![usize::MAX; n];
        for p in 0..n {
            // Walk p into the representative region (lower half along each mirror's axis).
            let mut q = p;
            let mut s = [1.0; 6];
            for m in &mirrors {
                if !m.keeps[q] {
                    q = m.image[q];
                    for a in 0..6 {
                        s[a] *= m.sign[a];
                    }
                }
            }
            if rep_particle[q] == usize::MAX {
                rep_particle[q] = reps.len();
                reps.push(q);
            }
            rep_of[p] = rep_particle[q];
            sign[p] = s;
        }
        // Pins whose mirror images are pins too stay; the others are dropped.
        let pin_set: std::collections::HashSet<(usize, usize)> =
            model.groups.pins.iter().copied().collect();
        let dropped_pins: Vec<(usize, usize)> = model
            .groups
            .pins
            .iter()
            .copied()
            .filter(|&(p, a)| mirrors.iter().any(|m| !pin_set.contains(&(m.image[p], a))))
            .collect();
        let mut fixed = vec![[false; 6]; reps.len()];
        for (r, &p) in reps.iter().enumerate() {
            fixed[r] = model.fixed[p];
            for &(q, a) in &dropped_pins {
                if q == p {
                    fixed[r][a] = false;
                }
            }
            // A particle on a mirror plane is its own image: DOFs the mirror flips vanish. A plane
            // problem has no out-of-plane DOFs at all.
            for m in &mirrors {
                for a in 0..6 {
                    if m.forced_zero[a] || (m.image[p] == p && m.sign[a] < 0.0) {
                        fixed[r][a] = true;
                    }
                }
            }
        }
        let representatives = reps.len();
        Reduction {
            rep_of,
            sign,
            reps,
            fixed,
            planes: mirrors.iter().map(|m| m.label.clone()).collect(),
            dropped_pins,
            notes,
            representatives,
        }
    }
}

/// Ok when every row across the width is a copy of row 0 with bonds inside x-z planes or along
/// y (a plane problem); otherwise why not.
pub fn plane_problem(model: &Model) -> Result<(), String> {
    Mirror::uniform_rows(model).map(|_| ())
}

const AXIS_PLANE: [&str; 3] = ["midspan (x)", "mid-width (y)", "mid-height (z)"];

struct Mirror {
    label: String,
    /// Mirror image of each particle.
    image: Vec<usize>,
    /// Whether the particle lies in the representative half (coordinate <= the plane).
    keeps: Vec<bool>,
    /// DOF signs of the reflection.
    sign: [f64; 6],
    /// DOFs that vanish everywhere (the out-of-plane DOFs of a plane problem).
    forced_zero: [bool; 6],
}

impl Mirror {
    /// The reflection across the mid-plane normal to `axis`, if the model is symmetric under it.
    fn find(model: &Model, axis: usize) -> Result<Mirror, String> {
        let n = model.particles.len();
        let (lo, hi) = model
            .particles
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.position_m[axis]), hi.max(p.position_m[axis]))
            });
        let c = 0.5 * (lo + hi);
        let tol = 1e-9 * model.lattice.spacing_m;
        let key =
            |x: [f64; 3]| -> [i64; 3] { std::array::from_fn(|k| (x[k] / tol).round() as i64) };
        let by_pos: HashMap<[i64; 3], usize> = model
            .particles
            .iter()
            .enumerate()
            .map(|(i, p)| (key(p.position_m), i))
            .collect();
        let mut image = vec![0usize; n];
        for (i, p) in model.particles.iter().enumerate() {
            let mut x = p.position_m;
            x[axis] = 2.0 * c - x[axis];
            let j = *by_pos
                .get(&key(x))
                .ok_or_else(|| format!("{} has no mirror image", model.describe_particle(i)))?;
            if model.particles[j].radius_m != p.radius_m {
                return Err(format!(
                    "{} and its image differ in radius",
                    model.describe_particle(i)
                ));
            }
            image[i] = j;
        }
        let mut sign = [1.0; 6];
        for a in 0..3 {
            if a == axis {
                sign[a] = -1.0;
            } else {
                sign[3 + a] = -1.0;
            }
        }
        let bonds: HashMap<(usize, usize), usize> = model
            .bonds
            .iter()
            .enumerate()
            .map(|(k, b)| ((b.i, b.j), k))
            .collect();
        for b in &model.bonds {
            let (i, j) = (image[b.i], image[b.j]);
            let k = bonds
                .get(&(i.min(j), i.max(j)))
                .ok_or_else(|| format!("bond {}-{} has no mirror image", b.i, b.j))?;
            let s = (&model.bonds[*k].stiffness, &b.stiffness);
            let same = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs());
            if !(same(s.0.kn_n_per_m, s.1.kn_n_per_m)
                && same(s.0.ks_n_per_m, s.1.ks_n_per_m)
                && same(s.0.kb_nm_per_rad, s.1.kb_nm_per_rad)
                && same(s.0.kt_nm_per_rad, s.1.kt_nm_per_rad))
            {
                return Err(format!(
                    "bond {}-{} and its image differ in stiffness",
                    b.i, b.j
                ));
            }
        }
        supports_alike(model, &image, &[0, 1, 2, 3, 4, 5], "is not mirrored")?;
        let load = loads_per_particle(model);
        for p in 0..n {
            for a in 0..3 {
                let want = sign[a] * load[p][a];
                if (load[image[p]][a] - want).abs() > 1e-12 * model.total_load_n.abs() {
                    return Err(format!(
                        "load on {} is not mirrored",
                        model.describe_particle(p)
                    ));
                }
            }
        }
        let keeps = model
            .particles
            .iter()
            .map(|p| p.position_m[axis] <= c + tol)
            .collect();
        Ok(Mirror {
            label: AXIS_PLANE[axis].to_string(),
            image,
            keeps,
            sign,
            forced_zero: [false; 6],
        })
    }

    /// Every row across the width (iy) a copy of row 0, and every bond either inside an x-z plane
    /// or exactly along y: the scene is a plane problem, solved on row 0.
    fn uniform_rows(model: &Model) -> Result<Mirror, String> {
        let n = model.particles.len();
        let d = model.lattice.spacing_m;
        let tol = 1e-9 * d;
        let g = crate::model::lattice::Grid::of(&model.lattice);
        if g.len() != n {
            return Err("the particles are not the scene's lattice".into());
        }
        let image: Vec<usize> = model
            .particles
            .iter()
            .map(|p| g.id(p.grid[0], 0, p.grid[2]))
            .collect();
        for (i, p) in model.particles.iter().enumerate() {
            let q = &model.particles[image[i]];
            if (p.position_m[0] - q.position_m[0]).abs() > tol
                || (p.position_m[2] - q.position_m[2]).abs() > tol
            {
                return Err(format!(
                    "{} is not a copy of its row-0 ball",
                    model.describe_particle(i)
                ));
            }
            if p.radius_m != q.radius_m {
                return Err(format!(
                    "{} differs in radius from its row-0 ball",
                    model.describe_particle(i)
                ));
            }
        }
        // The copies are row 0's bonds: only those are looked up.
        let in_row_0 = |p: usize| model.particles[p].grid[1] == 0;
        let bonds: HashMap<(usize, usize), usize> = model
            .bonds
            .iter()
            .enumerate()
            .filter(|(_, b)| in_row_0(b.i) && in_row_0(b.j))
            .map(|(k, b)| ((b.i, b.j), k))
            .collect();
        for b in &model.bonds {
            let nv = model.bond_normal(b);
            let across = model.particles[b.i].grid[1] != model.particles[b.j].grid[1];
            if across {
                if nv[0].abs() > 1e-12 || nv[2].abs() > 1e-12 {
                    return Err(format!(
                        "bond {}-{} crosses rows at an angle (face diagonals couple the rows)",
                        b.i, b.j
                    ));
                }
                continue;
            }
            if nv[1].abs() > 1e-12 {
                return Err(format!("bond {}-{} leaves its x-z plane", b.i, b.j));
            }
            let (i, j) = (image[b.i], image[b.j]);
            let k = bonds
                .get(&(i.min(j), i.max(j)))
                .ok_or_else(|| format!("bond {}-{} has no copy in row 0", b.i, b.j))?;
            if model.bonds[*k].stiffness != b.stiffness {
                return Err(format!(
                    "bond {}-{} differs in stiffness from its row-0 copy",
                    b.i, b.j
                ));
            }
        }
        supports_alike(model, &image, &[0, 2, 4], "differs from its row-0 ball")?;
        let load = loads_per_particle(model);
        let small = 1e-12 * model.total_load_n.abs();
        for p in 0..n {
            if load[p][1].abs() > small
                || (0..3).any(|a| (load[p][a] - load[image[p]][a]).abs() > small)
            {
                return Err(format!(
                    "load on {} differs from its row-0 ball",
                    model.describe_particle(p)
                ));
            }
        }
        Ok(Mirror {
            label: "rows across the width (plane problem)".to_string(),
            keeps: model.particles.iter().map(|p| p.grid[1] == 0).collect(),
            image,
            sign: [1.0; 6],
            forced_zero: [false, true, false, true, false, true],
        })
    }
}

/// Whether every ball's supports on the DOFs `axes` are those of its image (the pins, which only
/// remove rigid motion, aside); `differs` ends the message when one is not.
fn supports_alike(
    model: &Model,
    image: &[usize],
    axes: &[usize],
    differs: &str,
) -> Result<(), String> {
    let pins: std::collections::HashSet<(usize, usize)> =
        model.groups.pins.iter().copied().collect();
    for p in 0..model.particles.len() {
        for &a in axes {
            let mine = model.fixed[p][a] && !pins.contains(&(p, a));
            let theirs = model.fixed[image[p]][a] && !pins.contains(&(image[p], a));
            if mine != theirs {
                return Err(format!(
                    "support of {} {differs}",
                    model.describe_particle(p)
                ));
            }
        }
    }
    Ok(())
}

/// The external load on each ball (N).
fn loads_per_particle(model: &Model) -> Vec<[f64; 3]> {
    let mut load = vec![[0.0; 3]; model.particles.len()];
    for &(p, f) in &model.loads {
        for a in 0..3 {
            load[p][a] += f[a];
        }
    }
    load
}

/// Adds the rigid motion that brings every fixed DOF of the full model back to zero. Only the
/// dropped pins are off zero after a reduced solve; they are statically determinate, so the
/// motion exists and leaves every force unchanged.
pub fn restore_pins(model: &Model, disp: &mut [[f64; 3]], mut rot: Option<&mut [[f64; 3]]>) {
    use nalgebra::{Matrix6, Vector6};
    let ndof = model.dofs_per_particle();
    let d = model.lattice.spacing_m;
    let mut c = [0.0; 3];
    for p in &model.particles {
        for k in 0..3 {
            c[k] += p.position_m[k] / model.particles.len() as f64;
        }
    }
    // Rigid mode m at DOF (p, a); rotations scaled by d to weigh like translations.
    let mode = |m: usize, p: usize, a: usize| -> f64 {
        let x = model.particles[p].position_m;
        let r = [(x[0] - c[0]) / d, (x[1] - c[1]) / d, (x[2] - c[2]) / d];
        if m < 3 {
            return if a == m { 1.0 } else { 0.0 };
        }
        let mut e = [0.0; 3];
        e[m - 3] = 1.0;
        if a < 3 {
            crate::model::law::cross(e, r)[a]
        } else if a - 3 == m - 3 {
            1.0 / d
        } else {
            0.0
        }
    };
    let mut ata = Matrix6::<f64>::zeros();
    let mut atb = Vector6::<f64>::zeros();
    for (p, fixed) in model.fixed.iter().enumerate() {
        for a in 0..ndof {
            if !fixed[a] {
                continue;
            }
            let v: [f64; 6] = std::array::from_fn(|m| mode(m, p, a));
            let u = if a < 3 {
                disp[p][a]
            } else {
                rot.as_ref().map(|r| r[p][a - 3]).unwrap_or(0.0)
            };
            for i in 0..6 {
                atb[i] -= v[i] * u;
                for j in 0..6 {
                    ata[(i, j)] += v[i] * v[j];
                }
            }
        }
    }
    let Some(coef) = ata.cholesky().map(|ch| ch.solve(&atb)) else {
        return;
    };
    for p in 0..model.particles.len() {
        for a in 0..3 {
            disp[p][a] += (0..6).map(|m| coef[m] * mode(m, p, a)).sum::<f64>();
        }
        if let Some(rot) = rot.as_deref_mut() {
            for a in 0..3 {
                rot[p][a] += (0..6).map(|m| coef[m] * mode(m, p, 3 + a)).sum::<f64>();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{bond_table, Beam};

    fn model(nx: usize, ny: usize) -> Model {
        Beam::unit("parallel-bond", nx, ny, 3)
            .bond_toml(&bond_table("parallel-bond", 1.0))
            .file("t")
            .model()
    }

    #[test]
    fn parallel_bond_beams_are_plane_problems() {
        for (nx, ny, reps) in [(10, 4, 5 * 3), (11, 5, 6 * 3)] {
            let m = model(nx, ny);
            let r = Reduction::analyse(&m);
            assert_eq!(r.planes.len(), 2, "{:?}", r.notes);
            assert!(r.planes[1].contains("plane problem"));
            assert_eq!(r.representatives, reps);
        }
    }

    #[test]
    fn central_beams_are_quartered() {
        for (nx, ny, reps) in [(10, 4, 5 * 2 * 3), (11, 5, 6 * 3 * 3)] {
            let m = Beam::unit("central", nx, ny, 3).file("t").model();
            let r = Reduction::analyse(&m);
            assert_eq!(
                r.planes,
                vec!["midspan (x)", "mid-width (y)"],
                "{:?}",
                r.notes
            );
            assert!(r.notes[0].contains("at an angle"), "{:?}", r.notes);
            assert_eq!(r.representatives, reps);
            // Every pin is asymmetric under one of the two mirrors.
            assert_eq!(r.dropped_pins.len(), 3);
        }
    }

    #[test]
    fn an_asymmetric_load_keeps_the_full_model() {
        let mut m = model(10, 4);
        m.loads[0].1[2] *= 2.0;
        let r = Reduction::analyse(&m);
        assert!(r.is_identity());
        assert!(r.notes[0].contains("load"), "{:?}", r.notes);
    }
}
