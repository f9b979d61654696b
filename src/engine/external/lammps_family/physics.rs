//! Physics estimates behind the plan: the residual floor of absolute coordinates, the first bending
//! mode, the stability of velocity Verlet with viscous drag, the highest lattice mode.

use super::*;

pub use super::super::floor::residual_floor_estimate;

/// Mass the viscous gamma is given for; other atom types get `scale` = their mass over it.
pub fn reference_mass_kg(model: &Model) -> f64 {
    model.particles.first().map(|p| p.mass_kg).unwrap_or(1.0)
}

/// First bending mode of the beam as a simply supported Timoshenko beam (no rotary inertia):
/// omega^2 = (pi/l)^4 E I / mu / (1 + (pi/l)^2 E I / (kappa G A)), with the lattice's
/// homogenised E_x and G, I of the discrete layers (docs/ARCHITECTURE.md) and mu the mass per length.
/// An estimate: short lattice beams are softer (support and load indentation), so their true
/// first mode is lower. (The explicit solver's `model::modes::first` is another method, a Ritz
/// upper bound on the model's own stiffness; LIGGGHTS's damping has been tuned to this one.)
pub fn first_bending_mode_rad_s(model: &Model) -> f64 {
    let b = model.beam;
    let h = model.homogenised;
    let l = b.span_m;
    let ei = h.e_x_pa * b.width_m * b.height_m.powi(3) / 12.0
        * theory::discrete_inertia_factor(b.layers);
    let mass: f64 = model.particles.iter().map(|p| p.mass_kg).sum();
    let mu = mass / b.length_m;
    let q = (std::f64::consts::PI / l).powi(2);
    let shear = if h.g_pa > 0.0 {
        q * ei / (theory::TIMOSHENKO_KAPPA * h.g_pa * b.width_m * b.height_m)
    } else {
        0.0
    };
    (q * q * ei / mu / (1.0 + shear)).sqrt()
}

/// Spectral radius of one LIGGGHTS velocity-Verlet step for the mode x'' = -omega^2 x - c x',
/// in the step's units (w = omega dt, g = c dt). `fix viscous` applies its drag -c v after the
/// force computation, with the half-step velocity: v_h = v + a/2, x' = x + v_h,
/// a' = -w^2 x' - g v_h, v' = v_h + a'/2 (v and a scaled by dt and dt^2).
pub fn verlet_amplification(w: f64, g: f64) -> f64 {
    let step = |x: f64, v: f64, a: f64| {
        let vh = v + 0.5 * a;
        let x1 = x + vh;
        let a1 = -w * w * x1 - g * vh;
        [x1, vh + 0.5 * a1, a1]
    };
    let cols = [
        step(1.0, 0.0, 0.0),
        step(0.0, 1.0, 0.0),
        step(0.0, 0.0, 1.0),
    ];
    let m = nalgebra::Matrix3::from_fn(|r, c| cols[c][r]);
    m.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// Largest stable time step (s) of velocity Verlet with viscous drag rate `drag_rate` (c =
/// gamma/m, 1/s) for the highest mode `omega_max` (rad/s): 2/omega_max without drag, less with
/// it (it matters on tiny beams, whose first mode is not far below their highest).
pub fn critical_time_step_s(omega_max: f64, drag_rate: f64) -> f64 {
    let stable = |dt: f64| verlet_amplification(omega_max * dt, drag_rate * dt) <= 1.0 + 1e-12;
    let (mut lo, mut hi) = (0.0, 2.0 / omega_max);
    if stable(hi) {
        return hi;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Highest natural frequency of the central-force lattice (rad/s): power iteration on
/// M^-1/2 K M^-1/2 over the free DOFs, K = sum over bonds of kn n n^T (initial geometry).
pub fn highest_mode_rad_s(model: &Model) -> f64 {
    let n = model.particles.len();
    let inv_sqrt_m: Vec<f64> = model
        .particles
        .iter()
        .map(|p| 1.0 / p.mass_kg.sqrt())
        .collect();
    let free = |p: usize, a: usize| !model.fixed[p][a];
    // Deterministic pseudo-random start (xorshift64), so that runs are reproducible.
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut v: Vec<[f64; 3]> = (0..n)
        .map(|p| {
            let mut x = [0.0; 3];
            for a in 0..3 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let r = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                x[a] = if free(p, a) { r } else { 0.0 };
            }
            x
        })
        .collect();
    let mut lambda = 0.0;
    for _ in 0..150 {
        let mut w = vec![[0.0; 3]; n];
        for b in &model.bonds {
            let nv = model.bond_normal(b);
            let (si, sj) = (inv_sqrt_m[b.i], inv_sqrt_m[b.j]);
            let stretch = law::dot(nv, law::sub(law::scale(v[b.j], sj), law::scale(v[b.i], si)));
            let f = law::scale(nv, b.stiffness.kn_n_per_m * stretch);
            // Gradient of kn s^2 / 2 with respect to the scaled coordinates of i and j.
            w[b.i] = law::sub(w[b.i], law::scale(f, si));
            w[b.j] = law::add(w[b.j], law::scale(f, sj));
        }
        let (mut vw, mut vv, mut ww) = (0.0, 0.0, 0.0);
        for p in 0..n {
            for a in 0..3 {
                if !free(p, a) {
                    w[p][a] = 0.0;
                }
                vw += v[p][a] * w[p][a];
                vv += v[p][a] * v[p][a];
                ww += w[p][a] * w[p][a];
            }
        }
        if vv == 0.0 || ww == 0.0 {
            break;
        }
        lambda = vw / vv;
        let s = 1.0 / ww.sqrt();
        for p in 0..n {
            for a in 0..3 {
                v[p][a] = w[p][a] * s;
            }
        }
    }
    lambda.max(0.0).sqrt()
}
