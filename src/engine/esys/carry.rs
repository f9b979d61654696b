//! What ESyS can carry of a Model, in its own terms: bond groups (one per distinct stiffness),
//! particle tags, the walls that stand for supports, pins and the load. Everything it cannot
//! carry is refused here, with the reason, before any work.

use super::*;

/// Tag bits of a ball: held along z, x, y by a wall spring; loaded.
pub const TAG_Z: u32 = 1;
pub const TAG_X: u32 = 2;
pub const TAG_Y: u32 = 4;
pub const TAG_LOAD: u32 = 8;
/// More bond groups than this is refused (one ESyS interaction group per distinct stiffness).
pub const MAX_GROUPS: usize = 64;

/// One interaction group: ESyS's own inputs (scaling off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Group {
    pub normal_k: f64,
    pub shear_k: f64,
    pub torsion_k: f64,
    /// ESyS's bendingK: twice the model's KB (its law applies half the spring, docs/ENGINES.md).
    pub bending_k: f64,
}

/// The model in ESyS's terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Carry {
    pub tags: Vec<u32>,
    pub groups: Vec<Group>,
    /// Per bond, its group.
    pub bond_group: Vec<usize>,
    /// Downward force on each loaded ball (N), the same on all (negative: upward).
    pub load_per_ball_n: f64,
    pub load_ids: Vec<usize>,
    /// Rotations held by the plane's mirror symmetry (the plane row), not by ESyS.
    pub rotations_by_symmetry: bool,
}

/// ESyS's inputs of one bond: (normalK, shearK, torsionK, bendingK).
pub fn group_of(model: &Model, b: &Bond) -> Group {
    let s = &b.stiffness;
    if model.bond_model == BondModel::Central {
        Group {
            normal_k: s.kn_n_per_m,
            shear_k: 0.0,
            torsion_k: 0.0,
            bending_k: 0.0,
        }
    } else {
        Group {
            normal_k: s.kn_n_per_m,
            shear_k: s.ks_n_per_m,
            torsion_k: s.kt_nm_per_rad,
            bending_k: 2.0 * s.kb_nm_per_rad,
        }
    }
}

/// The model in ESyS's terms, or why ESyS cannot carry it.
pub fn carry(model: &Model) -> std::result::Result<Carry, String> {
    let central = model.bond_model == BondModel::Central;
    let mut groups: Vec<Group> = Vec::new();
    let mut bond_group = Vec::with_capacity(model.bonds.len());
    for (k, b) in model.bonds.iter().enumerate() {
        let (pi, pj) = (&model.particles[b.i], &model.particles[b.j]);
        let touch = pi.radius_m + pj.radius_m;
        // RotBond's rest length is R1 + R2 (docs/ENGINES.md); the central bonds take the
        // initial distance.
        if !central && (b.rest_length_m - touch).abs() > 1e-12 * touch {
            return Err(format!(
                "bond {k} is {:e} m long but its balls' radii add up to {touch:e} m: ESyS's \
                 rotational bond rests at R1 + R2, so its balls must touch",
                b.rest_length_m
            ));
        }
        let g = group_of(model, b);
        let id = match groups.iter().position(|h| *h == g) {
            Some(id) => id,
            None => {
                groups.push(g);
                groups.len() - 1
            }
        };
        bond_group.push(id);
    }
    if groups.len() > MAX_GROUPS {
        return Err(format!(
            "the bonds have {} distinct stiffnesses; ESyS runs one interaction group per \
             stiffness and this driver takes at most {MAX_GROUPS}",
            groups.len()
        ));
    }
    let planar = {
        let y0 = model
            .particles
            .first()
            .map(|p| p.position_m[1])
            .unwrap_or(0.0);
        model.particles.iter().all(|p| p.position_m[1] == y0)
            && model.loads.iter().all(|(_, f)| f[1] == 0.0)
    };
    let mut tags = vec![0u32; model.particles.len()];
    let mut rotations_by_symmetry = false;
    for (p, f) in model.fixed.iter().enumerate() {
        for (a, bit) in [TAG_X, TAG_Y, TAG_Z].into_iter().enumerate() {
            if f[a] {
                tags[p] |= bit;
            }
        }
        if !central && (f[3] || f[4] || f[5]) {
            // The plane row holds rx and rz of every ball: zero by mirror symmetry in y when
            // every ball lies in one plane y = const and no load has a y component.
            if f[3] && f[5] && !f[4] && planar {
                rotations_by_symmetry = true;
            } else {
                return Err(format!(
                    "{} has a held rotation ({}), which ESyS cannot hold (no per-component \
                     fixity; only the plane row's rx and rz, held by its symmetry)",
                    model.describe_particle(p),
                    (3..6)
                        .filter(|&a| f[a])
                        .map(|a| crate::model::DOF_NAMES[a])
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
        }
    }
    let mut load_ids = Vec::new();
    let mut per_ball: Option<f64> = None;
    for (p, f) in &model.loads {
        let fz = -f[2];
        if f[0] != 0.0 || f[1] != 0.0 || fz == 0.0 || per_ball.is_some_and(|q| q != fz) {
            return Err(format!(
                "the load on {} is {f:?} N: ESyS carries the load as one wall spring pulling \
                 every loaded ball along z with the same force",
                model.describe_particle(*p)
            ));
        }
        per_ball = Some(fz);
        tags[*p] |= TAG_LOAD;
        load_ids.push(*p);
    }
    let Some(load_per_ball_n) = per_ball else {
        return Err("the model has no load".into());
    };
    Ok(Carry {
        tags,
        groups,
        bond_group,
        load_per_ball_n,
        load_ids,
        rotations_by_symmetry,
    })
}
