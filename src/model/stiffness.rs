//! The paper's bond stiffness (Eqs. 1-7) and the micro -> macro relations of the two lattices.
//!
//! Per bond, in small strain (docs/ARCHITECTURE.md, "The paper's model in numbers"):
//! KN = kn + kbar_n*A, KS = ks + kbar_s*A, KB = kbar_n*I, KT = kbar_s*J,
//! with kn = ks the contact bond (Eq. 4) and kbar_n, kbar_s the parallel bond per unit area (Eq. 5).

use crate::model::spec::{BondSpec, Material, ParallelRadius};
use serde::Serialize;
use std::f64::consts::PI;

/// Stiffness of one bond. Units: kn, ks in N/m; kb, kt in N*m/rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct BondStiffness {
    /// Normal spring on the relative displacement of the contact point (N/m).
    pub kn_n_per_m: f64,
    /// Shear spring on the relative displacement of the contact point (N/m).
    pub ks_n_per_m: f64,
    /// Bending spring on the relative rotation about axes normal to the bond (N*m/rad).
    pub kb_nm_per_rad: f64,
    /// Twisting spring on the relative rotation about the bond axis (N*m/rad).
    pub kt_nm_per_rad: f64,
}

impl BondStiffness {
    pub fn scaled(self, s: f64) -> Self {
        BondStiffness {
            kn_n_per_m: self.kn_n_per_m * s,
            ks_n_per_m: self.ks_n_per_m * s,
            kb_nm_per_rad: self.kb_nm_per_rad * s,
            kt_nm_per_rad: self.kt_nm_per_rad * s,
        }
    }
}

/// Eq. 3 (from Eqs. 1-2, E = Ec + Ep and Ep = alpha*Ec): returns (Ec, Ep) in Pa.
pub fn split_modulus(e_pa: f64, alpha: f64) -> (f64, f64) {
    (e_pa / (1.0 + alpha), alpha * e_pa / (1.0 + alpha))
}

/// Eq. 4 (PFC3D): contact bond kn = ks = 2*Ec*(2R), written for unequal balls as 2*Ec*(Ra+Rb)
/// (N/m).
pub fn contact_bond_stiffness(ec_pa: f64, ra_m: f64, rb_m: f64) -> f64 {
    2.0 * ec_pa * (ra_m + rb_m)
}

/// Geometry and per-area stiffness of one parallel bond (Eqs. 5-7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParallelBond {
    /// Eq. 6: Rbar = lambda * min(Ra, Rb) (m).
    pub radius_m: f64,
    /// Eq. 7: thickness parameter L = 2R, written Ra + Rb for unequal balls (m).
    pub thickness_m: f64,
    /// Eq. 5: kbar_n = Ep / L (Pa/m).
    pub kbar_n_pa_per_m: f64,
    /// Eq. 5: kbar_s = kbar_n * shear_ratio, 3*phi^2/4 in 3D (Pa/m).
    pub kbar_s_pa_per_m: f64,
    /// pi Rbar^2 (m^2)
    pub area_m2: f64,
    /// pi Rbar^4 / 4 (m^4)
    pub inertia_m4: f64,
    /// pi Rbar^4 / 2 (m^4)
    pub polar_m4: f64,
}

/// Eqs. 5-7: the parallel bond between balls of radii ra, rb carrying modulus ep.
///
/// The paper writes Ec in Eq. 5; the parallel bond carries Ep (Eq. 3), as docs/ARCHITECTURE.md reads it.
pub fn parallel_bond(
    ep_pa: f64,
    ra_m: f64,
    rb_m: f64,
    radius: ParallelRadius,
    shear_ratio: f64,
) -> ParallelBond {
    let radius_m = radius.lambda() * ra_m.min(rb_m);
    let thickness_m = ra_m + rb_m;
    let kbar_n = ep_pa / thickness_m;
    let area = PI * radius_m.powi(2);
    let inertia = PI * radius_m.powi(4) / 4.0;
    ParallelBond {
        radius_m,
        thickness_m,
        kbar_n_pa_per_m: kbar_n,
        kbar_s_pa_per_m: kbar_n * shear_ratio,
        area_m2: area,
        inertia_m4: inertia,
        polar_m4: 2.0 * inertia,
    }
}

/// The two parts of one bond of the paper's model (Eqs. 3-7), kept apart where they break
/// apart: the contact bond (kn = ks, Eq. 4) and the parallel bond with its geometry (Eqs. 5-7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BondParts {
    /// Contact bond: kn, ks on the contact point; no bending or twisting spring.
    pub contact: BondStiffness,
    /// Parallel bond: kbar_n A, kbar_s A, kbar_n I, kbar_s J.
    pub parallel: BondStiffness,
    pub geometry: ParallelBond,
}

impl BondParts {
    /// Their sum, the bond's small-strain stiffness.
    pub fn total(&self) -> BondStiffness {
        let (c, p) = (self.contact, self.parallel);
        BondStiffness {
            kn_n_per_m: c.kn_n_per_m + p.kn_n_per_m,
            ks_n_per_m: c.ks_n_per_m + p.ks_n_per_m,
            kb_nm_per_rad: c.kb_nm_per_rad + p.kb_nm_per_rad,
            kt_nm_per_rad: c.kt_nm_per_rad + p.kt_nm_per_rad,
        }
    }
}

/// The contact bond and parallel bond of one bond (Eqs. 3-7).
pub fn parallel_bond_model_parts(
    e_pa: f64,
    alpha: f64,
    ra_m: f64,
    rb_m: f64,
    radius: ParallelRadius,
    shear_ratio: f64,
) -> BondParts {
    let (ec, ep) = split_modulus(e_pa, alpha);
    let k_contact = contact_bond_stiffness(ec, ra_m, rb_m);
    let pb = parallel_bond(ep, ra_m, rb_m, radius, shear_ratio);
    BondParts {
        contact: BondStiffness {
            kn_n_per_m: k_contact,
            ks_n_per_m: k_contact,
            ..Default::default()
        },
        parallel: BondStiffness {
            kn_n_per_m: pb.kbar_n_pa_per_m * pb.area_m2,
            ks_n_per_m: pb.kbar_s_pa_per_m * pb.area_m2,
            kb_nm_per_rad: pb.kbar_n_pa_per_m * pb.inertia_m4,
            kt_nm_per_rad: pb.kbar_s_pa_per_m * pb.polar_m4,
        },
        geometry: pb,
    }
}

/// The total stiffness of a contact bond + parallel bond pair (docs/ARCHITECTURE.md, Eqs. 3-7).
pub fn parallel_bond_model_stiffness(
    e_pa: f64,
    alpha: f64,
    ra_m: f64,
    rb_m: f64,
    radius: ParallelRadius,
    shear_ratio: f64,
) -> BondStiffness {
    parallel_bond_model_parts(e_pa, alpha, ra_m, rb_m, radius, shear_ratio).total()
}

/// Axis and face-diagonal spring constants (N/m) of the central lattice whose homogenised modulus
/// along a lattice axis equals `e_pa`. For a simple cubic lattice with axis springs k1 and face
/// diagonals k2 = r*k1: C11 = (k1 + 2 k2)/d, C12 = C44 = k2/d, and
/// E_axis = (C11 - C12)(C11 + 2 C12)/(C11 + C12) = (k1 + k2)(k1 + 4 k2) / ((k1 + 3 k2) d).
pub fn central_springs(e_pa: f64, spacing_m: f64, diagonal_ratio: f64) -> (f64, f64) {
    let r = diagonal_ratio;
    let k1 = e_pa * spacing_m * (1.0 + 3.0 * r) / ((1.0 + r) * (1.0 + 4.0 * r));
    (k1, r * k1)
}

/// Homogenised small-strain moduli of a lattice (bulk, no surface effects).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Homogenised {
    /// Young's modulus along the beam axis under uniaxial stress (Pa).
    pub e_x_pa: f64,
    /// Shear modulus G_xz (Pa).
    pub g_pa: f64,
    /// Poisson ratio nu_xy under uniaxial stress along x.
    pub poisson: f64,
}

/// Closed forms: parallel-bond SC lattice E_x = KN/d, G = KS/(2d), nu = 0; central lattice from
/// the cubic constants of [`central_springs`] (k1 = k2 gives E = 2.5 k/d, G = k/d, nu = 1/4).
pub fn homogenised(spec: &BondSpec, material: &Material, spacing_m: f64) -> Homogenised {
    let d = spacing_m;
    match *spec {
        BondSpec::ParallelBond {
            alpha,
            parallel_radius,
            parallel_shear_ratio,
        } => {
            let k = parallel_bond_model_stiffness(
                material.youngs_modulus_pa,
                alpha,
                0.5 * d,
                0.5 * d,
                parallel_radius,
                parallel_shear_ratio,
            );
            Homogenised {
                e_x_pa: k.kn_n_per_m / d,
                g_pa: k.ks_n_per_m / (2.0 * d),
                poisson: 0.0,
            }
        }
        BondSpec::Central {
            diagonal_ratio,
            diagonals,
        } => {
            if !diagonals {
                // Without diagonals there is no shear stiffness: a mechanism.
                let k1 = material.youngs_modulus_pa * d;
                return Homogenised {
                    e_x_pa: k1 / d,
                    g_pa: 0.0,
                    poisson: 0.0,
                };
            }
            let (k1, k2) = central_springs(material.youngs_modulus_pa, d, diagonal_ratio);
            let c11 = (k1 + 2.0 * k2) / d;
            let c12 = k2 / d;
            Homogenised {
                e_x_pa: (c11 - c12) * (c11 + 2.0 * c12) / (c11 + c12),
                g_pa: k2 / d,
                poisson: c12 / (c11 + c12),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn split_sums_to_e_and_keeps_ratio() {
        let (ec, ep) = split_modulus(3.0e8, 1.0941);
        assert_relative_eq!(ec + ep, 3.0e8, max_relative = 1e-15);
        assert_relative_eq!(ep / ec, 1.0941, max_relative = 1e-14);
    }

    #[test]
    fn paper_bond_by_hand() {
        // R = 0.25 mm, E = 192.8 MPa, alpha = 1: Ec = Ep = 96.4 MPa.
        let r = 2.5e-4;
        let k = parallel_bond_model_stiffness(192.8e6, 1.0, r, r, ParallelRadius::BallRadius, 0.75);
        let kc = 4.0 * r * 96.4e6;
        let kbar = 96.4e6 / (2.0 * r);
        assert_relative_eq!(k.kn_n_per_m, kc + kbar * PI * r * r, max_relative = 1e-14);
        assert_relative_eq!(
            k.ks_n_per_m,
            kc + 0.75 * kbar * PI * r * r,
            max_relative = 1e-14
        );
        assert_relative_eq!(
            k.kb_nm_per_rad,
            kbar * PI * r.powi(4) / 4.0,
            max_relative = 1e-14
        );
        assert_relative_eq!(
            k.kt_nm_per_rad,
            0.75 * kbar * PI * r.powi(4) / 2.0,
            max_relative = 1e-14
        );
        // Reading (ii) leaves only the contact bond, to 1e-14 in KN.
        let lit =
            parallel_bond_model_stiffness(192.8e6, 1.0, r, r, ParallelRadius::LiteralEq6, 0.75);
        assert_relative_eq!(lit.kn_n_per_m, kc, max_relative = 1e-6);
    }

    #[test]
    fn isotropic_central_lattice() {
        let d = 1e-3;
        let (k1, k2) = central_springs(2.5e8, d, 1.0);
        assert_relative_eq!(k1, k2);
        assert_relative_eq!(k1, 2.5e8 * d / 2.5, max_relative = 1e-14);
        let h = homogenised(
            &BondSpec::Central {
                diagonal_ratio: 1.0,
                diagonals: true,
            },
            &Material {
                youngs_modulus_pa: 2.5e8,
                density_kg_m3: 1000.0,
            },
            d,
        );
        assert_relative_eq!(h.e_x_pa, 2.5e8, max_relative = 1e-14);
        assert_relative_eq!(h.poisson, 0.25, max_relative = 1e-14);
        assert_relative_eq!(h.g_pa, 1e8, max_relative = 1e-14);
    }
}
