//! The lowest vertical bending frequency by inverse iteration with the exact solver's
//! factorization: what damping tuned to the first mode needs, where the two-shape Ritz estimate
//! (`model::modes::first`) is only an upper bound.
//!
//! Measured: on the R = 1 mm paper row (51 x 6 x 3, parallel bond) the Ritz value is 3,634 rad/s,
//! while the decay of ESyS's viscously damped run and beam theory with the balls' masses
//! (pi^2 sqrt(EI / (m l^4)) = 1,137 rad/s) put the first mode near 1,140 rad/s: damping "0.4 of
//! critical" on the Ritz value was about critical on the true mode.

use super::implicit::Factored;
use crate::error::Result;
use crate::model::Model;

/// Largest number of inverse iterations; the symmetric modes' spacing (omega_3 / omega_1 ~ 9 on a
/// slender beam) makes each one gain about two digits in omega^2.
const MAX_ITERATIONS: usize = 60;
/// Stop when omega^2 changes by less than this, relatively.
const TOLERANCE: f64 = 1e-10;

/// What inverse iteration found: omega (rad/s), the iterations it took, and the relative change of
/// omega^2 in the last one (at most [`TOLERANCE`] if it converged).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstMode {
    pub omega_rad_s: f64,
    pub iterations: usize,
    pub last_relative_change: f64,
}

impl FirstMode {
    /// Whether omega^2 settled to [`TOLERANCE`] within [`MAX_ITERATIONS`]; if not, omega is the
    /// last iterate's estimate, not the mode itself.
    pub fn converged(&self) -> bool {
        self.last_relative_change <= TOLERANCE
    }
}

/// The lowest omega (rad/s) of K q = omega^2 M q among the modes with the model's symmetry (those
/// a symmetric load excites: the first vertical bending mode of a supported beam), with masses
/// `mass_kg` on translations and `inertia_kg_m2` on rotations. Inverse iteration q <- K^-1 M q from
/// the static deflection under the model's load, on the symmetry-reduced factorization; omega^2
/// is the quotient q_new.M q / q_new.M q_new, which settles on omega_1^2. It is not an upper bound
/// on the way: the solve restores the pins it drops by a rigid motion, so K^-1 M is not exactly
/// M-symmetric (measured on the R = 1 mm row: the first iterate 1.2e-4 below the converged omega;
/// without the restoring motion 1.2e-6 above it, and the same converged omega to 1e-12). Returns
/// the value, the iterations it took and whether it converged ([`FirstMode`]).
pub fn lowest_symmetric_omega(
    model: &Model,
    mass_kg: &[f64],
    inertia_kg_m2: &[f64],
) -> Result<FirstMode> {
    iterate(model, mass_kg, inertia_kg_m2, MAX_ITERATIONS)
}

/// [`lowest_symmetric_omega`] with at most `max_iterations` iterations.
fn iterate(
    model: &Model,
    mass_kg: &[f64],
    inertia_kg_m2: &[f64],
    max_iterations: usize,
) -> Result<FirstMode> {
    let k = Factored::new(model)?;
    let (mut u, mut th) = k.solve(model, 1.0, 1.0);
    let rot = model.dofs_per_particle() == 6;
    let mut lambda = f64::INFINITY;
    let mut it = 0;
    loop {
        it += 1;
        let mu: Vec<[f64; 3]> = u
            .iter()
            .zip(mass_kg)
            .map(|(v, &m)| v.map(|c| c * m))
            .collect();
        let mth: Option<Vec<[f64; 3]>> = th.as_ref().filter(|_| rot).map(|t| {
            t.iter()
                .zip(inertia_kg_m2)
                .map(|(v, &i)| v.map(|c| c * i))
                .collect()
        });
        let (v, vth) = k.solve_forces(model, &mu, mth.as_deref(), 1.0);
        // q_new = K^-1 M q: lambda = q_new.M q / q_new.M q_new.
        let dot = |a: &[[f64; 3]], b: &[[f64; 3]]| -> f64 {
            a.iter()
                .zip(b)
                .map(|(p, q)| p[0] * q[0] + p[1] * q[1] + p[2] * q[2])
                .sum()
        };
        let weighted = |a: &[[f64; 3]], w: &[f64]| -> f64 {
            a.iter()
                .zip(w)
                .map(|(p, &m)| m * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]))
                .sum()
        };
        let mut num = dot(&v, &mu);
        let mut den = weighted(&v, mass_kg);
        if let (Some(vth), Some(mth)) = (vth.as_ref(), mth.as_ref()) {
            num += dot(vth, mth);
            den += weighted(vth, inertia_kg_m2);
        }
        let next = num / den;
        if !(next.is_finite() && next > 0.0) {
            return Err(crate::error::Error::Numerical(format!(
                "inverse iteration for the first bending mode gave omega^2 = {next:e}: the model \
                 has no symmetric mode with stiffness (no supports, or a mechanism)"
            )));
        }
        let norm = den.sqrt();
        u = v.iter().map(|p| p.map(|c| c / norm)).collect();
        th = vth.map(|t| t.iter().map(|p| p.map(|c| c / norm)).collect());
        let change = (lambda - next).abs() / next;
        lambda = next;
        if change <= TOLERANCE || it >= max_iterations {
            return Ok(FirstMode {
                omega_rad_s: lambda.sqrt(),
                iterations: it,
                last_relative_change: change,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::modes::first::lowest_bending_omega;
    use crate::testkit::Beam;

    fn masses(m: &Model) -> (Vec<f64>, Vec<f64>) {
        (
            m.particles.iter().map(|p| p.mass_kg).collect(),
            m.particles.iter().map(|p| p.inertia_kg_m2).collect(),
        )
    }

    /// Timoshenko's first mode of a simply supported beam (rotary inertia left out), with the
    /// model's discrete EI_d and GA_d (`theory::discrete`) and its mass per length.
    fn timoshenko_omega(m: &Model) -> f64 {
        let beam = crate::theory::discrete::DiscreteBeam::of(m);
        let (nx, d) = (m.lattice.nx as f64, m.lattice.spacing_m);
        let span = (nx - 1.0) * d;
        let per_length = m.particles.iter().map(|p| p.mass_kg).sum::<f64>() / (nx * d);
        let k2 = (std::f64::consts::PI / span).powi(2);
        let ei = beam.bending_stiffness_nm2;
        (k2 * k2 * ei / per_length / (1.0 + k2 * ei / beam.shear_stiffness_n)).sqrt()
    }

    #[test]
    fn the_first_mode_meets_beam_theory_and_lies_below_the_ritz_bound() {
        // Measured: 4.1e-4, 1.7e-3 and 2.8e-4 below Timoshenko (span/depth 33, 17, 33), and the
        // Ritz values 3.9, 1.8 and 2.8 times these (module doc of `model::modes::first`).
        for (model, nx, ny, nz) in [
            ("parallel-bond", 101, 2, 3),
            ("parallel-bond", 51, 6, 3),
            ("central", 101, 2, 3),
        ] {
            let m = Beam::paper(model, nx, ny, nz).spacing_m(0.002).model();
            let (ms, is) = masses(&m);
            let ritz = lowest_bending_omega(&m, &ms, &is).unwrap();
            let mode = lowest_symmetric_omega(&m, &ms, &is).unwrap();
            let (inv, it) = (mode.omega_rad_s, mode.iterations);
            assert!(mode.converged(), "{mode:?}");
            let theory = timoshenko_omega(&m);
            eprintln!(
                "{model} {nx}x{ny}x{nz}: inverse {inv} rad/s ({it} iterations), Timoshenko {theory}, \
                 Ritz {ritz}"
            );
            assert!((inv / theory - 1.0).abs() <= 3e-3, "{inv} vs {theory}");
            assert!(inv <= ritz * (1.0 + 1e-9), "{inv} > Ritz {ritz}");
            assert!(it < MAX_ITERATIONS, "{it}");
        }
    }

    #[test]
    fn cut_short_it_says_so() {
        // One iteration from the static deflection: flagged as not converged, and near the mode
        // (the static deflection is close to its shape): measured 1.2e-4 below it.
        let m = Beam::paper("parallel-bond", 51, 6, 3)
            .spacing_m(0.002)
            .model();
        let (ms, is) = masses(&m);
        let full = lowest_symmetric_omega(&m, &ms, &is).unwrap();
        let short = iterate(&m, &ms, &is, 1).unwrap();
        assert_eq!(short.iterations, 1);
        assert!(!short.converged(), "{short:?}");
        assert!(full.converged(), "{full:?}");
        assert!(
            (short.omega_rad_s / full.omega_rad_s - 1.0).abs() <= 1e-3,
            "{short:?} vs {full:?}"
        );
        let theory = timoshenko_omega(&m);
        assert!((full.omega_rad_s / theory - 1.0).abs() <= 3e-3);
    }
}
