//! The contact list of a failure run and the force law of one contact.
//!
//! Every lattice bond starts as a contact with two parts (the paper's Fig. 2):
//! - the contact part: the contact bond while it holds (normal and shear springs kn = ks, Eq. 4,
//!   carrying tension), then a frictional contact while the balls touch: normal force
//!   kn * overlap in compression only, shear force incremental with ks and capped at mu * F_n
//!   (Coulomb slip); for the central model the contact part is the whole spring (no shear);
//! - the parallel part (parallel-bond model only): the parallel bond (Eqs. 5-7) until it breaks,
//!   then nothing.
//!
//! A pair that the neighbour search finds and that is not a bond is a contact of the frictional
//! kind from the start.
//!
//! Kinematics are those of the explicit solver: each part is evaluated by
//! `explicit::kernel::bonded_slot` (the YADE-like geometrically exact law, incremental shear
//! carried with the contact) with that part's stiffness, so an intact bond gives exactly the
//! force of the fast path, split by part.

use super::super::explicit::kernel::{bonded_slot, BondedConst, BondedIn, BondedOut};
use crate::model::law::{cross, dot, scale, sub};
use crate::model::stiffness::ParallelBond;
use serde::Serialize;

/// Stiffness and geometry of a parallel bond.
#[derive(Debug, Clone, Copy)]
pub struct ParallelPart {
    pub kn_n_per_m: f64,
    pub ks_n_per_m: f64,
    pub kb_nm_per_rad: f64,
    pub kt_nm_per_rad: f64,
    pub geometry: ParallelBond,
}

#[derive(Debug, Clone)]
pub struct Contact {
    pub i: usize,
    pub j: usize,
    /// Index into `Model::bonds`, None for a contact made during the run.
    pub bond: Option<usize>,
    /// Reference vector, rest length and radii (stiffness fields unused).
    geom: BondedConst,
    /// Contact part normal and shear stiffness (N/m).
    pub kn_n_per_m: f64,
    pub ks_n_per_m: f64,
    pub contact_bonded: bool,
    pub parallel: Option<ParallelPart>,
    pub parallel_bonded: bool,
    /// Shear force of each part on i after the last step (N).
    shear_contact: [f64; 3],
    shear_parallel: [f64; 3],
}

/// What one contact gives at one step.
#[derive(Debug, Clone, Copy, Default)]
pub struct Eval {
    /// Force on i (N); on j the opposite.
    pub force_on_i_n: [f64; 3],
    /// Moments on i and j about their centres (N m).
    pub moment_i_nm: [f64; 3],
    pub moment_j_nm: [f64; 3],
    /// Spring moment of the parallel bond on i (N m).
    pub spring_on_i_nm: [f64; 3],
    /// Potential energy stored in the contact (J).
    pub energy_j: f64,
    /// Work dissipated by slip at this step (J).
    pub slip_work_j: f64,
    /// Contact part: normal force (tension positive) and shear force magnitude (N).
    pub contact_normal_n: f64,
    pub contact_shear_n: f64,
    /// Parallel part: normal force (tension positive), shear magnitude (N), bending and
    /// twisting moment magnitudes (N m).
    pub parallel_normal_n: f64,
    pub parallel_shear_n: f64,
    pub parallel_bending_nm: f64,
    pub parallel_twist_nm: f64,
    /// Current unit normal from i to j and the contact point (m, offset from centre i).
    pub normal: [f64; 3],
    pub arm_i_m: f64,
    /// Balls overlap (distance below Ri + Rj).
    pub touching: bool,
    shear_contact: [f64; 3],
    shear_parallel: [f64; 3],
}

/// Per-ball kinematics the law reads.
#[derive(Debug, Clone, Copy)]
pub struct Ends {
    pub du: [f64; 3],
    pub step_i: [f64; 3],
    pub step_j: [f64; 3],
    pub spin_i: [f64; 3],
    pub spin_j: [f64; 3],
    pub qi: [f64; 4],
    pub qj: [f64; 4],
}

#[derive(Debug, Clone, Copy, Serialize, Default, PartialEq)]
pub struct Friction {
    /// Coulomb coefficient mu.
    pub mu: f64,
}

impl Contact {
    /// A contact between balls i and j, initially at `d_m` = X_j - X_i apart with radii ri, rj.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        i: usize,
        j: usize,
        bond: Option<usize>,
        d_m: [f64; 3],
        ri_m: f64,
        rj_m: f64,
        kn_n_per_m: f64,
        ks_n_per_m: f64,
        parallel: Option<ParallelPart>,
    ) -> Contact {
        let geom = BondedConst::new(d_m, ri_m, rj_m, 0.0, 0.0, 0.0, 0.0);
        Contact {
            i,
            j,
            bond,
            geom,
            kn_n_per_m,
            ks_n_per_m,
            contact_bonded: bond.is_some(),
            parallel_bonded: bond.is_some() && parallel.is_some(),
            parallel,
            shear_contact: [0.0; 3],
            shear_parallel: [0.0; 3],
        }
    }

    /// Whether any part is still bonded.
    pub fn bonded(&self) -> bool {
        self.contact_bonded || self.parallel_bonded
    }

    fn constants(&self, kn: f64, ks: f64, kb: f64, kt: f64) -> BondedConst {
        BondedConst::new(self.geom.d, self.geom.ri, self.geom.rj, kn, ks, kb, kt)
    }

    fn input(&self, x: &Ends, shear: [f64; 3]) -> BondedIn {
        BondedIn {
            du: x.du,
            step_i: x.step_i,
            step_j: x.step_j,
            spin_i: x.spin_i,
            spin_j: x.spin_j,
            step_scale: 1.0,
            qi: x.qi,
            qj: x.qj,
            shear,
            mask: 1.0,
        }
    }

    /// Forces of this contact at the current kinematics `x`, without changing it.
    pub fn evaluate(&self, x: &Ends, friction: Friction) -> Eval {
        let r = [
            self.geom.d[0] + x.du[0],
            self.geom.d[1] + x.du[1],
            self.geom.d[2] + x.du[2],
        ];
        let rl = dot(r, r).sqrt();
        let e = rl - self.geom.r0;
        let arm_i = self.geom.ri + 0.5 * e;
        let arm_j = self.geom.rj + 0.5 * e;
        let c = self.constants(self.kn_n_per_m, self.ks_n_per_m, 0.0, 0.0);
        let oc: BondedOut = bonded_slot::<true>(&c, &self.input(x, self.shear_contact));
        let n = oc.normal;
        let mut out = Eval {
            normal: n,
            arm_i_m: arm_i,
            ..Default::default()
        };
        let overlap = self.geom.ri + self.geom.rj - rl;
        out.touching = overlap > 0.0;
        let f_contact = if self.contact_bonded {
            out.shear_contact = oc.shear;
            out.energy_j = oc.pe;
            out.contact_normal_n = dot(sub(oc.f, oc.shear), n);
            out.contact_shear_n = dot(oc.shear, oc.shear).sqrt();
            oc.f
        } else if out.touching {
            // Frictional contact: compression only, shear capped at mu F_n (Coulomb).
            let fn_ = self.kn_n_per_m * overlap;
            let mut s = oc.shear;
            let trial = dot(s, s).sqrt();
            let cap = friction.mu * fn_;
            if trial > cap {
                s = if trial > 0.0 {
                    scale(s, cap / trial)
                } else {
                    [0.0; 3]
                };
                if self.ks_n_per_m > 0.0 {
                    out.slip_work_j = cap * (trial - cap) / self.ks_n_per_m;
                }
            }
            out.shear_contact = s;
            let shear_mag = trial.min(cap);
            out.contact_normal_n = -fn_;
            out.contact_shear_n = shear_mag;
            out.energy_j = 0.5 * fn_ * overlap
                + if self.ks_n_per_m > 0.0 {
                    0.5 * shear_mag * shear_mag / self.ks_n_per_m
                } else {
                    0.0
                };
            sub(s, scale(n, fn_))
        } else {
            [0.0; 3]
        };
        let nf = cross(n, f_contact);
        out.force_on_i_n = f_contact;
        out.moment_i_nm = scale(nf, arm_i);
        out.moment_j_nm = scale(nf, arm_j);
        if let (Some(p), true) = (self.parallel, self.parallel_bonded) {
            let c = self.constants(p.kn_n_per_m, p.ks_n_per_m, p.kb_nm_per_rad, p.kt_nm_per_rad);
            let op = bonded_slot::<true>(&c, &self.input(x, self.shear_parallel));
            for a in 0..3 {
                out.force_on_i_n[a] += op.f[a];
                out.moment_i_nm[a] += op.ti[a];
                out.moment_j_nm[a] += op.tj[a];
            }
            out.spring_on_i_nm = op.spring;
            out.shear_parallel = op.shear;
            out.energy_j += op.pe;
            out.parallel_normal_n = dot(sub(op.f, op.shear), n);
            out.parallel_shear_n = dot(op.shear, op.shear).sqrt();
            let twist = dot(op.spring, n);
            out.parallel_twist_nm = twist.abs();
            let bend = sub(op.spring, scale(n, twist));
            out.parallel_bending_nm = dot(bend, bend).sqrt();
        }
        out
    }

    /// Keeps the state of an evaluation (shear forces) for the next step.
    pub fn commit(&mut self, e: &Eval) {
        self.shear_contact = e.shear_contact;
        self.shear_parallel = e.shear_parallel;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ends(du: [f64; 3], spin: [f64; 3]) -> Ends {
        Ends {
            du,
            step_i: [0.0; 3],
            step_j: [0.0; 3],
            spin_i: spin,
            spin_j: spin,
            qi: [1.0, 0.0, 0.0, 0.0],
            qj: [1.0, 0.0, 0.0, 0.0],
        }
    }

    #[test]
    fn friction_caps_the_shear_force_at_mu_times_the_normal_force() {
        // Two touching balls, unbonded, pressed together by 1e-6 m; both spin about z, so the
        // contact surfaces slide by (Ri + Rj) dtheta per step while the centres stay put.
        let (r, kn, ks, mu) = (2.5e-4, 1e5, 8e4, 0.4);
        let mut c = Contact::new(0, 1, None, [2.0 * r, 0.0, 0.0], r, r, kn, ks, None);
        let overlap = 1e-6;
        let fn_ = kn * overlap;
        let dtheta = 1e-4;
        let mut sliding_total = 0.0;
        let mut slipped = false;
        let mut slip_work = 0.0;
        for k in 0..200 {
            sliding_total += 2.0 * r * dtheta;
            let e = c.evaluate(
                &ends([-overlap, 0.0, 0.0], [0.0, 0.0, dtheta]),
                Friction { mu },
            );
            c.commit(&e);
            let fs = e.force_on_i_n[1].abs();
            let elastic = ks * sliding_total;
            // Below the cap the shear is elastic, ks times the tangential displacement; above
            // it, mu F_n exactly.
            let want = elastic.min(mu * fn_);
            assert!((fs - want).abs() <= 1e-9 * want, "step {k}: {fs} vs {want}");
            assert!(
                (e.force_on_i_n[0] + fn_).abs() < 1e-9 * fn_,
                "compression only"
            );
            slipped |= elastic > mu * fn_;
            slip_work += e.slip_work_j;
        }
        assert!(slipped);
        // Slip work = cap * sliding distance (total tangential displacement minus the elastic part).
        let sliding = sliding_total - mu * fn_ / ks;
        assert!((slip_work / (mu * fn_ * sliding) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn an_unbonded_contact_carries_no_tension() {
        let r = 2.5e-4;
        let c = Contact::new(0, 1, None, [2.0 * r, 0.0, 0.0], r, r, 1e5, 1e5, None);
        let e = c.evaluate(&ends([1e-6, 0.0, 0.0], [0.0; 3]), Friction { mu: 0.5 });
        assert_eq!(e.force_on_i_n, [0.0; 3]);
        assert!(!e.touching);
    }
}
