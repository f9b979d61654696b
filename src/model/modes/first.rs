//! Estimate of the lowest bending frequency, for viscous damping tuned to it.
//!
//! Rayleigh-Ritz on two trial shapes of a simply supported beam between the support columns,
//! w(x) = sin(pi (x - x0) / L): the deflection u_z = w alone, and the plane-section rotation that
//! goes with it, u_x = -(z - z_c) w', theta_y = -w'. Their best combination lets the section shear
//! (Timoshenko), and the lowest Ritz value bounds omega_1^2 from above with the model's own small
//! strain stiffness (`law`) and the masses in use, scaled or not.
//!
//! A loose bound on these lattices: measured 1.8 to 3.9 times the first mode found by inverse
//! iteration (`solver::modes`, which meets Timoshenko's closed form to 2e-3). The cause, found
//! and not yet changed: the x-pin's ball has its u_x of shape b zeroed, a kink whose local strain
//! carries ~20 times the bending energy; translating shape b rigidly to meet the pin instead
//! brought the Ritz value to within 1e-3 of inverse iteration on parallel-bond beams (9 % on a
//! central one). Its users are calibrated to it as it is: the explicit viscous scheme retunes
//! from the Rayleigh quotient of its motion, YADE's work estimate has steps per radian measured
//! with it; ESyS's damping uses inverse iteration.

use crate::model::law::{bond_forces, particle_loads};
use crate::model::Model;
use std::f64::consts::PI;

/// omega_1 (rad/s) estimate of `model` with the given masses; None when the shapes carry no
/// stiffness (no supports group, or a degenerate beam).
pub fn lowest_bending_omega(model: &Model, mass: &[f64], inertia: &[f64]) -> Option<f64> {
    let sup = &model.groups.supports;
    if sup.is_empty() {
        return None;
    }
    let xs: Vec<f64> = sup
        .iter()
        .map(|&p| model.particles[p].position_m[0])
        .collect();
    let x0 = xs.iter().cloned().fold(f64::INFINITY, f64::min);
    let x1 = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let span = x1 - x0;
    if span <= 0.0 {
        return None;
    }
    let n = model.particles.len();
    let zc = model.particles.iter().map(|p| p.position_m[2]).sum::<f64>() / n as f64;
    let rot = model.dofs_per_particle() == 6;
    let k = PI / span;
    // Shape a: deflection only; shape b: section rotation only.
    let mut shapes = Vec::new();
    for which in 0..2 {
        let mut u = vec![[0.0; 3]; n];
        let mut th = vec![[0.0; 3]; n];
        for (p, part) in model.particles.iter().enumerate() {
            let [x, _, z] = part.position_m;
            let xi = k * (x - x0);
            if which == 0 {
                u[p][2] = xi.sin();
            } else {
                let slope = k * xi.cos();
                u[p][0] = -(z - zc) * slope;
                th[p][1] = -slope;
            }
            for a in 0..3 {
                if model.fixed[p][a] {
                    u[p][a] = 0.0;
                }
                if model.fixed[p][3 + a] || !rot {
                    th[p][a] = 0.0;
                }
            }
        }
        shapes.push((u, th));
    }
    // K applied to each shape: the generalised bond forces are -K q.
    type Loads = (Vec<[f64; 3]>, Vec<[f64; 3]>);
    let kq: Vec<Loads> = shapes
        .iter()
        .map(|(u, th)| {
            let forces = bond_forces(model, u, rot.then_some(th.as_slice()));
            particle_loads(model, &forces)
        })
        .collect();
    let mut kk = [[0.0; 2]; 2];
    let mut mm = [[0.0; 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            let (ua, ta) = &shapes[a];
            let (fb, tb) = &kq[b];
            let (ub, thb) = &shapes[b];
            for p in 0..n {
                for c in 0..3 {
                    if !model.fixed[p][c] {
                        kk[a][b] -= ua[p][c] * fb[p][c];
                        mm[a][b] += mass[p] * ua[p][c] * ub[p][c];
                    }
                    if rot && !model.fixed[p][3 + c] {
                        kk[a][b] -= ta[p][c] * tb[p][c];
                        mm[a][b] += inertia[p] * ta[p][c] * thb[p][c];
                    }
                }
            }
        }
    }
    // Smallest root of det(K - l M) = 0 for the 2x2 pencil.
    let (a, b, c) = (
        mm[0][0] * mm[1][1] - mm[0][1] * mm[1][0],
        -(kk[0][0] * mm[1][1] + kk[1][1] * mm[0][0] - kk[0][1] * mm[1][0] - kk[1][0] * mm[0][1]),
        kk[0][0] * kk[1][1] - kk[0][1] * kk[1][0],
    );
    let lambda = if a.abs() > 1e-300 && b * b - 4.0 * a * c >= 0.0 {
        let disc = (b * b - 4.0 * a * c).sqrt();
        // Numerically stable smaller root.
        let q = -0.5 * (b + b.signum() * disc);
        let (r1, r2) = (q / a, c / q);
        r1.min(r2)
    } else if mm[0][0] > 0.0 {
        kk[0][0] / mm[0][0]
    } else {
        return None;
    };
    (lambda > 0.0 && lambda.is_finite()).then(|| lambda.sqrt())
}
