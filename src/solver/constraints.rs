//! Rigid-body modes the supports leave free, found before any factorization so that an
//! unsupported scene is refused with the modes named.

use crate::error::{Error, Result};
use crate::model::Model;
use nalgebra::{Matrix6, SymmetricEigen};

const MODE_NAMES: [&str; 6] = [
    "translation along x",
    "translation along y",
    "translation along z",
    "rotation about x",
    "rotation about y",
    "rotation about z",
];

/// Connected components of the bond graph (particle lists).
pub fn components(model: &Model) -> Vec<Vec<usize>> {
    let n = model.particles.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    for b in &model.bonds {
        let (ra, rb) = (find(&mut parent, b.i), find(&mut parent, b.j));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut by_root: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for p in 0..n {
        let r = find(&mut parent, p);
        by_root.entry(r).or_default().push(p);
    }
    by_root.into_values().collect()
}

/// Refuses a model whose supports leave a rigid-body mode of some component free.
pub fn check_rigid_modes(model: &Model) -> Result<()> {
    let ndof = model.dofs_per_particle();
    for comp in components(model) {
        let free = free_rigid_modes(model, &comp, ndof);
        if !free.is_empty() {
            let what = if comp.len() == model.particles.len() {
                "the beam".to_string()
            } else {
                format!(
                    "a group of {} particle(s) not bonded to the rest, starting at {}",
                    comp.len(),
                    model.describe_particle(comp[0])
                )
            };
            // One ball wide, the supports and pins all lie on one line along x: the beam turns
            // about it, whatever the supports. Name the field that causes it.
            let cause = if model.lattice.ny == 1 && comp.len() == model.particles.len() {
                "lattice.ny = 1: a beam one ball wide has all its supports on one line and turns \
                 about it (accepted: lattice.ny >= 2). "
            } else {
                ""
            };
            return Err(Error::Singular(format!(
                "{cause}{what} can move as a rigid body; free rigid-body modes: {}. Supports must hold every mode \
                 (the convention: u_z = 0 under both end columns, u_x = u_y = 0 at ball (0,0,0), u_y = 0 at \
                 ball (nx-1,0,0))",
                free.join("; ")
            )));
        }
    }
    Ok(())
}

/// A bending spring below this fraction of KS rho_i rho_j leaves the gear mode without stiffness
/// to working precision (the exact solve's pivot threshold on its unit-diagonal matrix).
const GEAR_TOLERANCE: f64 = 1e-10;

/// Refuses a parallel-bond model whose bonds have no bending stiffness to speak of: neighbouring
/// balls turning in opposite directions by the same angle (a checkerboard of rotations about one
/// axis, uniform along it) move their shared contact point alike, so the normal and shear springs
/// do not see it and only the bending springs hold it. Without them the lattice is a mechanism,
/// whatever part of it is solved: the verdict must not depend on a symmetry reduction, which
/// removes such modes of one parity only.
pub fn check_gear_modes(model: &Model) -> Result<()> {
    let crate::model::spec::BondSpec::ParallelBond {
        alpha,
        parallel_radius,
        parallel_shear_ratio,
    } = model.spec
    else {
        return Ok(());
    };
    let ratio = |kb: f64, b: &crate::model::Bond| -> f64 {
        let (ri, rj) = crate::model::law::contact_arms(model, b);
        kb / (crate::model::law::shear_stiffness(model, b) * ri * rj)
    };
    let worst = model
        .bonds
        .iter()
        .map(|b| ratio(b.stiffness.kb_nm_per_rad, b))
        .fold(0.0f64, f64::max);
    if model.bonds.is_empty() || worst >= GEAR_TOLERANCE {
        return Ok(());
    }
    let b = &model.bonds[0];
    let (ri, rj) = (model.particles[b.i].radius_m, model.particles[b.j].radius_m);
    let held = crate::model::stiffness::parallel_bond_model_stiffness(
        model.youngs_modulus_pa,
        alpha.max(f64::MIN_POSITIVE),
        ri,
        rj,
        crate::model::spec::ParallelRadius::BallRadius,
        parallel_shear_ratio,
    );
    let mut with_ball_radius = *b;
    with_ball_radius.stiffness = held;
    let hold = if alpha > 0.0 {
        format!(
            "reading (i), parallel_radius = \"ball-radius\", gives {:.2} here (alpha = {alpha})",
            ratio(held.kb_nm_per_rad, &with_ball_radius)
        )
    } else {
        "a parallel bond (alpha > 0) with parallel_radius = \"ball-radius\" gives that".into()
    };
    let reading = match parallel_radius {
        crate::model::spec::ParallelRadius::LiteralEq6 => {
            "parallel_radius = \"literal-eq6\" (reading (ii) of Eqs. 6-7: a parallel bond 2.5e-4 R \
             wide, its bending spring scaling with the width to the fourth power)"
        }
        crate::model::spec::ParallelRadius::BallRadius if alpha == 0.0 => {
            "alpha = 0 (no parallel bond)"
        }
        crate::model::spec::ParallelRadius::BallRadius => "these bond stiffnesses",
    };
    Err(Error::Singular(format!(
        "the lattice is a mechanism: with {reading} every bending spring is at most {worst:.1e} of \
         KS R_i R_j, so neighbouring balls counter-rotating like gears (a checkerboard of opposite \
         rotations) strain no bond; this holds on the full model and on every reduced one (a mirror \
         removes such modes of one parity only). A bending spring of at least {GEAR_TOLERANCE:e} of \
         KS R_i R_j per bond would hold it: {hold}"
    )))
}

/// Refuses a central-spring model that is a mechanism by counting alone, before any step: a
/// spring constrains one DOF, so fewer springs than free DOFs leave at least the difference as
/// zero-energy modes (Maxwell's counting rule; J. C. Maxwell, Phil. Mag. 27, 294 (1864)), and a
/// ball whose springs and supports span fewer than three directions is free across them. A
/// parallel bond constrains all six relative DOFs of its pair, so a connected bonded beam passes
/// both tests; it is checked by `check_rigid_modes` alone. The count is necessary, not
/// sufficient: the exact solve's pivot check (`implicit`) still catches the rest.
pub fn check_mechanism(model: &Model) -> Result<()> {
    if model.bond_model != crate::model::BondModel::Central {
        return Ok(());
    }
    let free = model.free_dofs();
    let springs = model.bonds.len();
    let no_diagonals = !model
        .bonds
        .iter()
        .any(|b| b.kind == crate::model::lattice::BondKind::FaceDiagonal);
    if springs < free {
        let modes = if no_diagonals {
            "shear of every lattice cell in the xy, xz and yz planes (there are no face-diagonal \
             springs to resist it: central springs need the face diagonals to carry shear)"
        } else {
            "internal deformations the springs do not stretch"
        };
        return Err(Error::Singular(format!(
            "the central-spring lattice is a mechanism: {springs} springs for {free} free DOFs leave at \
             least {} zero-energy modes (Maxwell's count); free modes: {modes}",
            free - springs
        )));
    }
    // Per ball: the directions its springs and supports hold, sum n n^T + sum e_a e_a^T.
    let mut local = vec![nalgebra::Matrix3::<f64>::zeros(); model.particles.len()];
    for b in &model.bonds {
        let (xi, xj) = (
            model.particles[b.i].position_m,
            model.particles[b.j].position_m,
        );
        let d = nalgebra::Vector3::new(xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]);
        let n = d / d.norm().max(1e-300);
        let nn = n * n.transpose();
        local[b.i] += nn;
        local[b.j] += nn;
    }
    for (p, m) in local.iter_mut().enumerate() {
        for a in 0..3 {
            if model.fixed[p][a] {
                m[(a, a)] += 1.0;
            }
        }
        let eig = SymmetricEigen::new(*m);
        if let Some(k) = (0..3).find(|&k| eig.eigenvalues[k] < 1e-9) {
            let v = eig.eigenvectors.column(k);
            return Err(Error::Singular(format!(
                "the central-spring lattice is a mechanism: {} is free to move along \
                 ({:.3}, {:.3}, {:.3}), a direction none of its springs or supports holds; free \
                 modes: translation of that ball along it",
                model.describe_particle(p),
                v[0],
                v[1],
                v[2]
            )));
        }
    }
    Ok(())
}

/// Descriptions of the rigid modes of `comp` that no fixed DOF resists.
fn free_rigid_modes(model: &Model, comp: &[usize], ndof: usize) -> Vec<String> {
    let mut c = [0.0; 3];
    for &p in comp {
        for k in 0..3 {
            c[k] += model.particles[p].position_m[k] / comp.len() as f64;
        }
    }
    let scale = model.lattice.spacing_m.max(1e-300);
    // Mode k evaluated at DOF (p, a): translations e_k; rotations e_k x (x - c) (and theta = e_k
    // times a length scale, so that both kinds weigh alike).
    let value = |mode: usize, p: usize, a: usize| -> f64 {
        let x = model.particles[p].position_m;
        let r = [
            (x[0] - c[0]) / scale,
            (x[1] - c[1]) / scale,
            (x[2] - c[2]) / scale,
        ];
        if mode < 3 {
            return if a == mode { 1.0 } else { 0.0 };
        }
        let e = mode - 3;
        if a < 3 {
            let mut ev = [0.0; 3];
            ev[e] = 1.0;
            let u = crate::model::law::cross(ev, r);
            u[a]
        } else if a - 3 == e {
            1.0
        } else {
            0.0
        }
    };
    let mut all = Matrix6::<f64>::zeros();
    let mut held = Matrix6::<f64>::zeros();
    for &p in comp {
        for a in 0..ndof {
            let v: [f64; 6] = std::array::from_fn(|m| value(m, p, a));
            for r in 0..6 {
                for s in 0..6 {
                    all[(r, s)] += v[r] * v[s];
                    if model.fixed[p][a] {
                        held[(r, s)] += v[r] * v[s];
                    }
                }
            }
        }
    }
    // Work in the span of the modes that exist for this component (a lone ball of the central
    // model has no rotation mode), orthonormalised by `all`.
    let eig = SymmetricEigen::new(all);
    let top = eig.eigenvalues.max();
    let mut basis = Vec::new();
    for k in 0..6 {
        let l = eig.eigenvalues[k];
        if l > 1e-10 * top {
            basis.push(eig.eigenvectors.column(k) / l.sqrt());
        }
    }
    let m = basis.len();
    let mut reduced = nalgebra::DMatrix::<f64>::zeros(m, m);
    for r in 0..m {
        for s in 0..m {
            reduced[(r, s)] = (basis[r].transpose() * held * basis[s])[(0, 0)];
        }
    }
    let red = SymmetricEigen::new(reduced);
    let mut out = Vec::new();
    for k in 0..m {
        if red.eigenvalues[k] < 1e-9 {
            let w = red.eigenvectors.column(k);
            let mut coeff = nalgebra::Vector6::<f64>::zeros();
            for r in 0..m {
                coeff += basis[r] * w[r];
            }
            let norm = coeff.amax();
            let parts: Vec<String> = (0..6)
                .filter(|&i| coeff[i].abs() > 1e-6 * norm)
                .map(|i| {
                    let f = coeff[i] / norm;
                    if (f - 1.0).abs() < 1e-9 {
                        MODE_NAMES[i].to_string()
                    } else {
                        format!("{f:.3} x {}", MODE_NAMES[i])
                    }
                })
                .collect();
            out.push(parts.join(" + "));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;

    fn model(text_extra: &str) -> Model {
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx=6\nny=2\nnz=2\nspacing_m=0.001\n[material]\nyoungs_modulus_pa=1e8\n\
                 [bond]\n{text_extra}\n[load]\ntotal_force_n=1.0\n"
            ),
            "t",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    #[test]
    fn central_springs_without_diagonals_are_a_mechanism() {
        let err = check_mechanism(&model("model=\"central\"\ndiagonals=false"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("mechanism") && err.contains("shear"), "{err}");
        check_mechanism(&model("model=\"central\"")).unwrap();
        check_mechanism(&model("model=\"parallel-bond\"\nalpha=1.0")).unwrap();
    }

    #[test]
    fn the_convention_holds_every_mode() {
        check_rigid_modes(&model("model=\"central\"")).unwrap();
        check_rigid_modes(&model("model=\"parallel-bond\"\nalpha=1.0")).unwrap();
    }

    #[test]
    fn removing_the_x_pin_frees_translation_along_x() {
        let mut m = model("model=\"central\"");
        m.fixed[0][0] = false;
        let err = check_rigid_modes(&m).unwrap_err().to_string();
        assert!(err.contains("translation along x"), "{err}");
    }

    #[test]
    fn removing_one_y_pin_frees_rotation_about_z() {
        let mut m = model("model=\"parallel-bond\"\nalpha=1.0");
        let last = m
            .particles
            .iter()
            .position(|p| p.grid == [5, 0, 0])
            .unwrap();
        m.fixed[last][1] = false;
        let err = check_rigid_modes(&m).unwrap_err().to_string();
        assert!(err.contains("rotation about z"), "{err}");
    }
}
