//! How far an unbalanced force can move each measure: the bound a verdict's tolerance is derived
//! from when an engine stops at a residual.
//!
//! A run that stops with the unbalanced force R on its free DOFs is off the static answer by
//! du = K^-1 R (small strain; the tangent of a geometrically exact problem differs from K by the
//! geometric effect, ~1e-3 at the paper's load). A measure linear in the displacements,
//! m = g . u, is then off by dm = g . K^-1 R = z . R with z = K^-1 g (one adjoint solve on the
//! exact factorization), and for any R (Cauchy-Schwarz, in the residual's own norm: forces, and
//! moments over the ball radius)
//!   |dm| / |m| <= S_m |R| / |f|,  S_m = |(z_u, R z_theta)| |f| / |m|.
//! The bound is sharp for a residual shaped like z; a damped relaxation's residual is dominated
//! by its slowest mode, the first bending mode, which is close to it for the deflection.
//!
//! A run that stops on a change of displacement instead (ESyS's distance to rest: an estimate r
//! of max |du_i| / max |u_i| over the displacement components) bounds the same linear measures by
//! |dm| = |g_u . du| <= |g_u|_1 max |du_i|, so
//!   |dm| / |m| <= D_m r,  D_m = |g_u|_1 max |u_i| / |m|,
//! for a measure whose gradient has no rotation part (the deflection; sigma11 of a layer, whose
//! section bonds run along x so that their x force is their normal force; the load cases'
//! section kinematics: tip deflection, curvature, elongation, strains, twist); None otherwise.

use crate::error::Result;
use crate::model::law::{self, bond_stiffness_matrix};
use crate::model::Model;
use crate::solver::implicit::{load_forces, Factored};
use serde::{Deserialize, Serialize};

/// Per measure, the bound S_m above (None where the measure is zero at this load, so that no
/// relative bound exists).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Sensitivity {
    pub deflection: Option<f64>,
    pub sigma11_bottom: Option<f64>,
    pub sigma11_top: Option<f64>,
    /// S of Eq. 14 is inversely proportional to the deflection: the same relative bound.
    pub stiffness_eq14: Option<f64>,
    /// The largest |u_j - u_i| / L0 over the bonds of the small-strain answer at the model's
    /// load: the size of the second-order terms small strain leaves out (relative).
    pub strain_size: f64,
    /// Per measure, D_m above: the bound per unit relative change of displacement.
    #[serde(default)]
    pub per_displacement: PerDisplacement,
    /// S_m of the load case's measures that are linear in the displacements
    /// (`loadcase::displacement_gradient`); None for the others (root sigma11, torque) and
    /// where the case does not define the measure.
    #[serde(
        default,
        skip_serializing_if = "crate::model::loadcase::CaseValues::is_empty"
    )]
    pub case: crate::model::loadcase::CaseValues,
}

/// D_m per measure (None: the measure is zero, or its gradient has a rotation part).
pub type PerDisplacement = super::PerMeasure;

impl Sensitivity {
    /// The bound of a measure.
    pub fn of_measure(&self, m: super::Measure) -> Option<f64> {
        use super::Measure::*;
        match m {
            Deflection => self.deflection,
            Sigma11Bottom => self.sigma11_bottom,
            Sigma11Top => self.sigma11_top,
            StiffnessEq14 => self.stiffness_eq14,
            m => m.of_case(&self.case),
        }
    }

    /// The bounds of `model` at its load: one factorization of its small-strain stiffness, the
    /// static answer and one adjoint solve per measure.
    pub fn of(model: &Model) -> Result<Sensitivity> {
        Ok(Sensitivity::of_factored(model, &Factored::new(model)?))
    }

    /// As [`Sensitivity::of`], on a factorization of the model already made.
    pub fn of_factored(model: &Model, factored: &Factored) -> Sensitivity {
        let rotations = model.dofs_per_particle() == 6;
        let f = load_forces(model, 1.0);
        let load_norm = f
            .iter()
            .map(|v| law::dot(*v, *v))
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE);
        let (u, rot) = factored.solve_forces(model, &f, None, 1.0);
        let forces = law::bond_forces(model, &u, rot.as_deref());
        let layers = super::sigma11_layers(model, &forces);
        let nz = layers.len();
        let deflection = super::midspan_deflection_m(model, &u);
        let bound = |g: &Gradient, value: f64| -> Option<f64> {
            if value == 0.0 || !value.is_finite() {
                return None;
            }
            let (z, zr) = factored.solve_forces(model, &g.force, Some(&g.moment), 1.0);
            let mut sq = 0.0;
            for (p, zp) in z.iter().enumerate() {
                sq += law::dot(*zp, *zp);
                if let Some(zr) = &zr {
                    let r = model.particles[p].radius_m;
                    sq += r * r * law::dot(zr[p], zr[p]);
                }
            }
            Some(sq.sqrt() * load_norm / value.abs())
        };
        let largest_u = u
            .iter()
            .flat_map(|v| v.iter())
            .fold(0.0f64, |a, x| a.max(x.abs()));
        let per_displacement = |g: &Gradient, value: f64| -> Option<f64> {
            let l1 = |v: &[[f64; 3]]| {
                v.iter()
                    .flat_map(|x| x.iter())
                    .map(|x| x.abs())
                    .sum::<f64>()
            };
            let (gu, gt) = (l1(&g.force), l1(&g.moment));
            if value == 0.0 || !value.is_finite() || gt > 1e-9 * gu {
                return None;
            }
            Some(gu * largest_u / value.abs())
        };
        let (gd, gb, gt) = (
            deflection_gradient(model),
            sigma11_gradient(model, 0, rotations),
            sigma11_gradient(model, nz - 1, rotations),
        );
        let d = bound(&gd, deflection);
        let dd = per_displacement(&gd, deflection);
        let strain_size = model
            .bonds
            .iter()
            .map(|b| {
                let du = law::sub(u[b.j], u[b.i]);
                law::dot(du, du).sqrt() / b.rest_length_m
            })
            .fold(0.0f64, f64::max);
        let mut case = crate::model::loadcase::CaseValues::default();
        let mut case_per_displacement = crate::model::loadcase::CaseValues::default();
        let (mut values, mut per_u): (Vec<Option<f64>>, Vec<Option<f64>>) = (vec![], vec![]);
        for m in super::Measure::CASE {
            let (s, dm) = super::loadcase::displacement_gradient(model, m)
                .map(|force| {
                    let value: f64 = force.iter().zip(&u).map(|(g, x)| law::dot(*g, *x)).sum();
                    let g = Gradient {
                        moment: vec![[0.0; 3]; force.len()],
                        force,
                    };
                    (bound(&g, value), per_displacement(&g, value))
                })
                .unwrap_or((None, None));
            values.push(s);
            per_u.push(dm);
        }
        case.set_named(&values);
        case_per_displacement.set_named(&per_u);
        Sensitivity {
            case,
            deflection: d,
            sigma11_bottom: bound(&gb, layers[0]),
            sigma11_top: bound(&gt, layers[nz - 1]),
            stiffness_eq14: d,
            strain_size,
            per_displacement: PerDisplacement {
                case: case_per_displacement,
                deflection: dd,
                sigma11_bottom: per_displacement(&gb, layers[0]),
                sigma11_top: per_displacement(&gt, layers[nz - 1]),
                stiffness_eq14: dd,
            },
        }
    }
}

/// dm/dq of a measure as generalized forces per particle.
pub(crate) struct Gradient {
    pub(crate) force: Vec<[f64; 3]>,
    pub(crate) moment: Vec<[f64; 3]>,
}

impl Gradient {
    fn zero(model: &Model) -> Gradient {
        let n = model.particles.len();
        Gradient {
            force: vec![[0.0; 3]; n],
            moment: vec![[0.0; 3]; n],
        }
    }
}

/// The midspan deflection is -mean(u_z) over the deflection group.
pub(crate) fn deflection_gradient(model: &Model) -> Gradient {
    let mut g = Gradient::zero(model);
    let group = &model.groups.deflection;
    for &p in group {
        g.force[p][2] -= 1.0 / group.len() as f64;
    }
    g
}

/// sigma11 of `layer` is a sum of the section bonds' x-forces on their left balls over the layer's
/// area (`sigma11_layers`); in small strain the force on i is -(K_b q)[0..3], so its gradient is
/// minus the x row of each bond's stiffness matrix.
pub(crate) fn sigma11_gradient(model: &Model, layer: usize, rotations: bool) -> Gradient {
    let mut g = Gradient::zero(model);
    let d = model.lattice.spacing_m;
    let area = model.lattice.ny as f64 * d * d;
    let dofs = model.dofs_per_particle();
    for s in &model.groups.section {
        let w: f64 = s
            .shares
            .iter()
            .filter(|(k, _)| *k == layer)
            .map(|(_, w)| *w)
            .sum();
        if w == 0.0 {
            continue;
        }
        let b = &model.bonds[s.bond];
        let sign = if s.left == b.i { 1.0 } else { -1.0 };
        let kb = bond_stiffness_matrix(model, b, dofs);
        let c = -sign * w / area;
        // Columns of row 0 (the x force on i): (u_i, theta_i, u_j, theta_j), or (u_i, u_j).
        for a in 0..3 {
            if rotations {
                g.force[b.i][a] += c * kb[0][a];
                g.moment[b.i][a] += c * kb[0][3 + a];
                g.force[b.j][a] += c * kb[0][6 + a];
                g.moment[b.j][a] += c * kb[0][9 + a];
            } else {
                g.force[b.i][a] += c * kb[0][a];
                g.force[b.j][a] += c * kb[0][3 + a];
            }
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;

    fn beam(bond: &str) -> Model {
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx = 12\nny = 2\nnz = 3\nspacing_m = 0.001\n[material]\n\
                 youngs_modulus_pa = 1e8\n[bond]\n{bond}\n[load]\ntotal_force_n = 0.01\n"
            ),
            "test",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    /// The bound must hold for residuals of any shape: solve with a random unbalanced force added
    /// to the load and compare the measure's change with S |R| / |f|; the bound must also be
    /// reached within a factor of a few by the worst shape (R = z itself).
    #[test]
    fn a_residual_moves_each_measure_by_at_most_the_bound() {
        use rand::{RngExt, SeedableRng};
        for bond in [
            "model = \"central\"",
            "model = \"parallel-bond\"\nalpha = 1.0",
        ] {
            let m = beam(bond);
            let s = Sensitivity::of(&m).unwrap();
            let factored = Factored::with_reduction(&m, false).unwrap();
            let f = load_forces(&m, 1.0);
            let fnorm = f.iter().map(|v| law::dot(*v, *v)).sum::<f64>().sqrt();
            let (u0, r0) = factored.solve_forces(&m, &f, None, 1.0);
            let base = super::super::midspan_deflection_m(&m, &u0);
            let layers0 =
                super::super::sigma11_layers(&m, &law::bond_forces(&m, &u0, r0.as_deref()));
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            for _ in 0..20 {
                let n = m.particles.len();
                let mut rf = vec![[0.0; 3]; n];
                let mut rm = vec![[0.0; 3]; n];
                let mut norm2 = 0.0;
                for p in 0..n {
                    for a in 0..3 {
                        if !m.fixed[p][a] {
                            rf[p][a] = rng.random_range(-1.0..1.0);
                            norm2 += rf[p][a] * rf[p][a];
                        }
                        if m.dofs_per_particle() == 6 && !m.fixed[p][3 + a] {
                            let r = m.particles[p].radius_m;
                            rm[p][a] = rng.random_range(-1.0..1.0) * r;
                            norm2 += (rm[p][a] / r).powi(2);
                        }
                    }
                }
                let rel = norm2.sqrt() / fnorm;
                let (du, dr) = factored.solve_forces(&m, &rf, Some(&rm), 1.0);
                let dd = super::super::midspan_deflection_m(&m, &du) / base;
                assert!(
                    dd.abs() <= s.deflection.unwrap() * rel * (1.0 + 1e-9),
                    "{bond}: deflection moved {dd:e}, bound {:e}",
                    s.deflection.unwrap() * rel
                );
                let layers =
                    super::super::sigma11_layers(&m, &law::bond_forces(&m, &du, dr.as_deref()));
                let nz = layers.len();
                for (k, bound) in [(0, s.sigma11_bottom), (nz - 1, s.sigma11_top)] {
                    let moved = layers[k] / layers0[k];
                    assert!(
                        moved.abs() <= bound.unwrap() * rel * (1.0 + 1e-9),
                        "{bond}: layer {k} moved {moved:e}, bound {:e}",
                        bound.unwrap() * rel
                    );
                }
            }
            // The deflection's worst residual is its own adjoint z: the bound is attained.
            let g = deflection_gradient(&m);
            let (z, zr) = factored.solve_forces(&m, &g.force, Some(&g.moment), 1.0);
            let mut rf = z.clone();
            let mut rm = zr.clone().unwrap_or_else(|| vec![[0.0; 3]; z.len()]);
            let mut norm2 = 0.0;
            for p in 0..z.len() {
                let r = m.particles[p].radius_m;
                for a in 0..3 {
                    if m.fixed[p][a] {
                        rf[p][a] = 0.0;
                    }
                    norm2 += rf[p][a] * rf[p][a];
                    if m.dofs_per_particle() == 6 {
                        if m.fixed[p][3 + a] {
                            rm[p][a] = 0.0;
                        }
                        // R z_theta in the weighted norm: a moment r^2 z_theta has weight 1/r.
                        rm[p][a] *= r * r;
                        norm2 += (rm[p][a] / r).powi(2);
                    }
                }
            }
            let (du, _) = factored.solve_forces(&m, &rf, Some(&rm), 1.0);
            let dd = (super::super::midspan_deflection_m(&m, &du) / base).abs();
            let bound = s.deflection.unwrap() * norm2.sqrt() / fnorm;
            assert!(
                dd >= 0.99 * bound && dd <= 1.01 * bound,
                "{bond}: attained {dd:e}, bound {bound:e}"
            );
        }
    }

    /// The displacement bound must hold for a change of any shape with max |du_i| = r max |u_i|
    /// (rotations changed at will), and be attained by du = r max |u| sign(g).
    #[test]
    fn a_change_of_displacement_moves_each_measure_by_at_most_its_bound() {
        use rand::{RngExt, SeedableRng};
        for bond in [
            "model = \"central\"",
            "model = \"parallel-bond\"\nalpha = 1.0",
        ] {
            let m = beam(bond);
            let s = Sensitivity::of(&m).unwrap();
            let factored = Factored::with_reduction(&m, false).unwrap();
            let (u0, r0) = factored.solve_forces(&m, &load_forces(&m, 1.0), None, 1.0);
            let largest = u0
                .iter()
                .flat_map(|v| v.iter())
                .fold(0.0f64, |a, x| a.max(x.abs()));
            let measures = |u: &[[f64; 3]], r: Option<&[[f64; 3]]>| {
                let layers = super::super::sigma11_layers(&m, &law::bond_forces(&m, u, r));
                [
                    super::super::midspan_deflection_m(&m, u),
                    layers[0],
                    layers[layers.len() - 1],
                ]
            };
            let base = measures(&u0, r0.as_deref());
            let p = &s.per_displacement;
            let bounds = [p.deflection, p.sigma11_bottom, p.sigma11_top].map(Option::unwrap);
            let r = 1e-3;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
            for _ in 0..20 {
                let du: Vec<[f64; 3]> = u0
                    .iter()
                    .map(|_| [0; 3].map(|_| rng.random_range(-1.0..1.0) * r * largest))
                    .collect();
                let dr: Option<Vec<[f64; 3]>> = r0.as_ref().map(|r0| {
                    r0.iter()
                        .map(|_| [0; 3].map(|_| rng.random_range(-1.0..1.0)))
                        .collect()
                });
                let moved = measures(&du, dr.as_deref());
                for k in 0..3 {
                    assert!(
                        (moved[k] / base[k]).abs() <= bounds[k] * r * (1.0 + 1e-9),
                        "{bond}: measure {k} moved {:e}, bound {:e}",
                        moved[k] / base[k],
                        bounds[k] * r
                    );
                }
            }
            // The deflection's worst change: every ball of its group down by r max |u|.
            let mut du = vec![[0.0; 3]; u0.len()];
            for &q in &m.groups.deflection {
                du[q][2] = -(r * largest * base[0].signum());
            }
            let moved = measures(&du, None)[0] / base[0];
            assert!(
                (moved.abs() / (bounds[0] * r) - 1.0).abs() < 1e-9,
                "{bond}: {moved:e}"
            );
        }
    }
}
