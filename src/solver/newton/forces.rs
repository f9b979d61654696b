//! Bond forces by the total laws of `law` on any displacements and rotations: for engines that
//! give back the balls' motion but not their bonds' forces to enough digits (ESyS-Particle).
//!
//! The small-strain law (`model::law`) on a finite motion is off at second order in the
//! rotations: a pair turned rigidly by theta has u_j - u_i = (Q - I) D, whose part along the bond,
//! -(1 - cos theta) L0, the small-strain law reads as a compression kn L0 theta^2/2. At the
//! supports of a beam at deflection/span 4e-3 (rotations ~1e-2 rad) that spurious force is of the
//! order of the reaction itself, and at the midspan of a beam with an odd number of columns
//! (rotations kappa d/2 either side of the middle column) it is ~1e-4 of sigma11. The total law
//! gives no force at any rigid motion of a pair.

use super::law::{self, ParallelConst};
use crate::model::law::{self as bond_law, BondForce};
use crate::model::Model;

/// Every bond's force at displacements `disp` (m) and, for the parallel bond, total rotation
/// vectors `rot` (rad): the central spring's k (|r| - L0) along r without rotations, the parallel
/// bond's -dU/du_i of `law::parallel_energy` with its spring moment (`law::spring_moment`)
/// with them. The same forces native-newton reports at its own equilibrium.
pub fn total_bond_forces(
    model: &Model,
    disp: &[[f64; 3]],
    rot: Option<&[[f64; 3]]>,
) -> Vec<BondForce> {
    use rayon::prelude::*;
    model
        .bonds
        .par_iter()
        .map(|b| {
            let n = model.bond_normal(b);
            let d = [0, 1, 2].map(|a| n[a] * b.rest_length_m);
            let u = [disp[b.i], disp[b.j]];
            match rot {
                None => {
                    let (force_on_i, _) = law::central(
                        d,
                        b.rest_length_m,
                        b.stiffness.kn_n_per_m,
                        bond_law::sub(u[1], u[0]),
                    );
                    BondForce {
                        force_on_i_n: force_on_i,
                        moment_on_i_nm: [0.0; 3],
                    }
                }
                Some(rot) => {
                    let (rho_i, rho_j) = bond_law::contact_arms(model, b);
                    let c = ParallelConst {
                        d,
                        l0: b.rest_length_m,
                        rho_i,
                        rho_j,
                        kn: b.stiffness.kn_n_per_m,
                        ks: bond_law::shear_stiffness(model, b),
                        kb: b.stiffness.kb_nm_per_rad,
                        kt: b.stiffness.kt_nm_per_rad,
                    };
                    let out = law::parallel_energy(&c, u, [rot[b.i], rot[b.j]]);
                    let g = out.energy.g;
                    BondForce {
                        force_on_i_n: [-g[0], -g[1], -g[2]],
                        moment_on_i_nm: law::spring_moment(&c, &out),
                    }
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::Beam;

    /// Rotation matrix of the rotation vector t (Rodrigues).
    fn rotate(t: [f64; 3], v: [f64; 3]) -> [f64; 3] {
        let a = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        let k = [t[0] / a, t[1] / a, t[2] / a];
        let kv = bond_law::cross(k, v);
        let kd = bond_law::dot(k, v);
        std::array::from_fn(|i| v[i] * a.cos() + kv[i] * a.sin() + k[i] * kd * (1.0 - a.cos()))
    }

    fn rigidly_turned(model: &Model, t: [f64; 3]) -> Vec<[f64; 3]> {
        model
            .particles
            .iter()
            .map(|p| {
                let x = p.position_m;
                let y = rotate(t, x);
                [y[0] - x[0], y[1] - x[1], y[2] - x[2]]
            })
            .collect()
    }

    #[test]
    fn a_rigid_rotation_of_a_parallel_bond_beam_gives_no_force_where_small_strain_does() {
        let model = Beam::unit("parallel-bond", 6, 2, 2).model();
        let t = [0.02, -0.05, 0.03];
        let disp = rigidly_turned(&model, t);
        let rot = vec![t; model.particles.len()];
        let kn = model.bonds[0].stiffness.kn_n_per_m;
        let l0 = model.bonds[0].rest_length_m;
        let theta2 = bond_law::dot(t, t);
        let total = total_bond_forces(&model, &disp, Some(&rot));
        let small = bond_law::bond_forces(&model, &disp, Some(&rot));
        let scale = kn * l0 * theta2 / 2.0;
        assert!(!model.bonds.is_empty());
        for (k, (f, s)) in total.iter().zip(&small).enumerate() {
            let norm = |v: [f64; 3]| bond_law::dot(v, v).sqrt();
            assert!(norm(f.force_on_i_n) < 1e-12 * scale, "bond {k}: {f:?}");
            assert!(
                norm(f.moment_on_i_nm) < 1e-12 * scale * l0,
                "bond {k}: {f:?}"
            );
            // Small strain reads (Q - I) D - L0 t x n0 = t x (t x D)/2 + O(theta^3): a
            // compression kn L0 (theta^2 - (t.n0)^2)/2 along the bond.
            let n0 = model.bond_normal(&model.bonds[k]);
            let tn = bond_law::dot(t, n0);
            let expected = -kn * l0 * (theta2 - tn * tn) / 2.0;
            let normal = bond_law::dot(s.force_on_i_n, n0);
            assert!(
                (normal - expected).abs() < 0.02 * expected.abs(),
                "bond {k}: small-strain normal {normal}, expected {expected}"
            );
        }
    }

    #[test]
    fn rigid_rotation_of_a_central_lattice_gives_no_force() {
        let model = Beam::unit("central", 5, 3, 3).model();
        let disp = rigidly_turned(&model, [0.3, 0.1, -0.2]);
        let kn = model.bonds[0].stiffness.kn_n_per_m;
        let l0 = model.bonds[0].rest_length_m;
        let small = bond_law::bond_forces(&model, &disp, None);
        let worst = small
            .iter()
            .map(|f| bond_law::dot(f.force_on_i_n, f.force_on_i_n).sqrt())
            .fold(0.0, f64::max);
        // The small-strain law on the same motion is off by kn L0 theta^2/2 (theta^2 = 0.14).
        assert!(worst > 0.01 * kn * l0, "{worst}");
        for f in total_bond_forces(&model, &disp, None) {
            assert!(bond_law::dot(f.force_on_i_n, f.force_on_i_n).sqrt() < 1e-12 * kn * l0);
        }
    }

    #[test]
    fn at_small_motion_it_is_the_small_strain_law() {
        let model = Beam::unit("parallel-bond", 6, 2, 3).model();
        let n = model.particles.len();
        let eps = 1e-7;
        // A deterministic, non-rigid field of order eps (displacements in units of the spacing).
        let d = model.bonds[0].rest_length_m;
        let disp: Vec<[f64; 3]> = (0..n)
            .map(|p| [0.3, -0.7, 0.5].map(|c| c * eps * d * ((p * 7 + 3) % 11) as f64))
            .collect();
        let rot: Vec<[f64; 3]> = (0..n)
            .map(|p| [-0.4, 0.6, 0.2].map(|c| c * eps * ((p * 5 + 1) % 13) as f64))
            .collect();
        let total = total_bond_forces(&model, &disp, Some(&rot));
        let small = bond_law::bond_forces(&model, &disp, Some(&rot));
        let kn = model.bonds[0].stiffness.kn_n_per_m;
        for (f, s) in total.iter().zip(&small) {
            for a in 0..3 {
                // Second-order terms: kn d (13 eps)^2 at most.
                assert!((f.force_on_i_n[a] - s.force_on_i_n[a]).abs() < kn * d * 200.0 * eps * eps);
            }
        }
    }
}
