//! The failure path's contacts: every bond split into its contact and parallel parts (Eqs. 3-7)
//! with the stiffness of each, and the stiffness of contacts made later between unbonded balls.

use super::contact::{Contact, ParallelPart};
use crate::error::{Error, Result};
use crate::model::spec::{BondSpec, ParallelRadius};
use crate::model::stiffness::{self, BondParts, BondStiffness};
use crate::model::{Bond, Model};

/// (kn, ks) of a new contact between balls i and j (N/m).
pub(crate) type NewContact = Box<dyn Fn(&Model, usize, usize) -> (f64, f64) + Sync>;

/// Contact and parallel parts of every bond, with the stiffness of contacts made later.
pub(crate) struct Parts {
    pub contacts: Vec<Contact>,
    /// (kn, ks) of a new contact between balls i and j (N/m).
    pub new_contact: NewContact,
}

/// The modulus of a bond between balls i and j: E times the harmonic mean of their layers'
/// factors (Pa).
pub(crate) fn pair_modulus(m: &Model, i: usize, j: usize) -> f64 {
    let (fa, fb) = (m.modulus_factor[i], m.modulus_factor[j]);
    m.youngs_modulus_pa * 2.0 * fa * fb / (fa + fb)
}

/// The contact and parallel parts of parallel-bond `b` (Eqs. 3-7), with its balls' layer modulus.
pub(crate) fn parallel_parts(
    model: &Model,
    b: &Bond,
    alpha: f64,
    parallel_radius: ParallelRadius,
    shear_ratio: f64,
) -> BondParts {
    let (pi, pj) = (&model.particles[b.i], &model.particles[b.j]);
    stiffness::parallel_bond_model_parts(
        pair_modulus(model, b.i, b.j),
        alpha,
        pi.radius_m,
        pj.radius_m,
        parallel_radius,
        shear_ratio,
    )
}

pub(crate) fn parts_of(model: &Model) -> Result<Parts> {
    if model.modulus_factor.len() != model.particles.len() {
        return Err(Error::Other(format!(
            "the model has {} layer factors for {} particles",
            model.modulus_factor.len(),
            model.particles.len()
        )));
    }
    let mut contacts = Vec::with_capacity(model.bonds.len());
    for (k, b) in model.bonds.iter().enumerate() {
        let (pi, pj) = (&model.particles[b.i], &model.particles[b.j]);
        let d = crate::model::law::sub(pj.position_m, pi.position_m);
        let (kn, ks, parallel) = match model.spec {
            BondSpec::ParallelBond {
                alpha,
                parallel_radius,
                parallel_shear_ratio,
            } => {
                let p = parallel_parts(model, b, alpha, parallel_radius, parallel_shear_ratio);
                check_parts(k, &p.total(), &b.stiffness)?;
                (
                    p.contact.kn_n_per_m,
                    p.contact.ks_n_per_m,
                    Some(ParallelPart {
                        kn_n_per_m: p.parallel.kn_n_per_m,
                        ks_n_per_m: p.parallel.ks_n_per_m,
                        kb_nm_per_rad: p.parallel.kb_nm_per_rad,
                        kt_nm_per_rad: p.parallel.kt_nm_per_rad,
                        geometry: p.geometry,
                    }),
                )
            }
            BondSpec::Central { .. } => (b.stiffness.kn_n_per_m, 0.0, None),
        };
        contacts.push(Contact::new(
            b.i,
            b.j,
            Some(k),
            d,
            pi.radius_m,
            pj.radius_m,
            kn,
            ks,
            parallel,
        ));
    }
    let new_contact: NewContact = match model.spec {
        BondSpec::ParallelBond { alpha, .. } => Box::new(move |m: &Model, i: usize, j: usize| {
            // The contact model of the unbonded balls: Eq. 4's kn = ks with Ec of Eq. 3.
            let (ec, _) = stiffness::split_modulus(pair_modulus(m, i, j), alpha);
            let k = stiffness::contact_bond_stiffness(
                ec,
                m.particles[i].radius_m,
                m.particles[j].radius_m,
            );
            (k, k)
        }),
        BondSpec::Central { diagonal_ratio, .. } => {
            Box::new(move |m: &Model, i: usize, j: usize| {
                let (k_axis, _) = stiffness::central_springs(
                    pair_modulus(m, i, j),
                    m.beam.spacing_m,
                    diagonal_ratio,
                );
                (k_axis, 0.0)
            })
        }
    };
    Ok(Parts {
        contacts,
        new_contact,
    })
}

fn check_parts(k: usize, parts: &BondStiffness, total: &BondStiffness) -> Result<()> {
    let pairs = [
        (parts.kn_n_per_m, total.kn_n_per_m),
        (parts.ks_n_per_m, total.ks_n_per_m),
        (parts.kb_nm_per_rad, total.kb_nm_per_rad),
        (parts.kt_nm_per_rad, total.kt_nm_per_rad),
    ];
    for (a, b) in pairs {
        if (a - b).abs() > 1e-9 * b.abs().max(a.abs()) {
            return Err(Error::Other(format!(
                "bond {k}: its stiffness ({total:?}) is not the sum of its contact and parallel \
                 bond ({parts:?}); the failure solver needs the paper's split (Eqs. 3-7)"
            )));
        }
    }
    Ok(())
}
