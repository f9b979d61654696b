//! Particle state as structure of arrays: one Vec per component, so that the force and update
//! loops run over contiguous memory.

use crate::model::Model;

/// Degrees of freedom and motion of every particle. Rotation arrays are empty for the central
/// model (3 DOF per ball).
#[derive(Debug, Clone)]
pub struct State {
    pub n: usize,
    pub rotations: bool,
    /// Displacement from the initial position (m).
    pub u: [Vec<f64>; 3],
    /// Velocity (m/s), at the half step before the current positions.
    pub v: [Vec<f64>; 3],
    /// Displacement over the last step (m); the bonded law's shear increment. Kept only
    /// when `step_scale` is None (see there).
    pub step: [Vec<f64>; 3],
    /// None: `step` and `spin` hold the last step's displacements and rotations. Some(h): the
    /// update did not store them, as they are h v and h w (plain leapfrog step of h s): not
    /// writing two arrays per step is a tenth of a bonded pass's memory traffic.
    pub step_scale: Option<f64>,
    /// Orientation (w, x, y, z), unit quaternion, identity at rest.
    pub q: [Vec<f64>; 4],
    /// Angular velocity (rad/s) and rotation over the last step (rad; kept as `step`).
    pub w: [Vec<f64>; 3],
    pub spin: [Vec<f64>; 3],
    /// Net force (N) and moment (N m) on each particle, zero on fixed DOFs.
    pub f: [Vec<f64>; 3],
    pub t: [Vec<f64>; 3],
}

impl State {
    pub fn at_rest(n: usize, rotations: bool) -> State {
        let z = || vec![0.0; n];
        let zr = || if rotations { vec![0.0; n] } else { Vec::new() };
        State {
            n,
            rotations,
            u: [z(), z(), z()],
            v: [z(), z(), z()],
            step: [z(), z(), z()],
            step_scale: None,
            q: [
                if rotations { vec![1.0; n] } else { Vec::new() },
                zr(),
                zr(),
                zr(),
            ],
            w: [zr(), zr(), zr()],
            spin: [zr(), zr(), zr()],
            f: [z(), z(), z()],
            t: [zr(), zr(), zr()],
        }
    }

    /// At rest at the displacements `u` (m) and, with rotations, the orientations of the
    /// rotation vectors `rotation` (rad) per particle: a warm start. The last step's
    /// displacement and rotation are zero, as at rest.
    pub fn at(u: &[[f64; 3]], rotation: Option<&[[f64; 3]]>, rotations: bool) -> State {
        let n = u.len();
        let mut st = State::at_rest(n, rotations);
        for (p, x) in u.iter().enumerate() {
            for a in 0..3 {
                st.u[a][p] = x[a];
            }
        }
        if let (true, Some(r)) = (rotations, rotation) {
            for (p, theta) in r.iter().enumerate() {
                let t = (theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2]).sqrt();
                // exp of the rotation vector: (cos t/2, sin(t/2) theta / t).
                let (w, s) = if t == 0.0 {
                    (1.0, 0.5)
                } else {
                    ((0.5 * t).cos(), (0.5 * t).sin() / t)
                };
                st.q[0][p] = w;
                for a in 0..3 {
                    st.q[a + 1][p] = s * theta[a];
                }
            }
        }
        st
    }

    /// Rotation vector (axis times angle, rad) of particle p's orientation.
    pub fn rotation_vector(&self, p: usize) -> [f64; 3] {
        let (mut w, mut v) = (self.q[0][p], [self.q[1][p], self.q[2][p], self.q[3][p]]);
        if w < 0.0 {
            w = -w;
            v = [-v[0], -v[1], -v[2]];
        }
        let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let factor = if s > 0.0 { 2.0 * s.atan2(w) / s } else { 2.0 };
        [factor * v[0], factor * v[1], factor * v[2]]
    }
}

/// What does not change during a run: masses (possibly scaled), masks of the free DOFs, loads.
#[derive(Debug, Clone)]
pub struct Statics {
    /// Translational mass and moment of inertia per particle (kg, kg m^2).
    pub mass: Vec<f64>,
    pub inertia: Vec<f64>,
    /// 1 / mass (1/kg) and 1 / moment of inertia (1/(kg m^2)) per particle. One number for
    /// all three DOFs: the force on a fixed DOF is zeroed before the update reads it.
    pub inv_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
    /// 1 on free DOFs, 0 on fixed ones.
    pub free_t: [Vec<f64>; 3],
    pub free_r: [Vec<f64>; 3],
    /// External force per particle (N).
    pub load: [Vec<f64>; 3],
    /// Ids of the particles with a fixed DOF or a load, ascending: the force pass applies
    /// `free_t`, `free_r` and `load` to these only, so that it does not read nine arrays of
    /// ones and zeros for every ball. `find_special` again after changing those arrays.
    pub special: Vec<usize>,
    /// 1 / radius^2 (1/m^2): moments enter the residual as forces M / R.
    pub inv_radius2: Vec<f64>,
    /// |load|^2 (N^2), the residual's denominator.
    pub load_norm2: f64,
    /// The fraction of `load` applied now (1 unless the load is ramped).
    pub load_factor: f64,
}

impl Statics {
    pub fn of(model: &Model, mass: Vec<f64>, inertia: Vec<f64>) -> Statics {
        let n = model.particles.len();
        let rot = model.dofs_per_particle() == 6;
        let per = |pick: &dyn Fn(usize) -> f64| -> Vec<f64> { (0..n).map(pick).collect() };
        let free = |a: usize| per(&|p| if model.fixed[p][a] { 0.0 } else { 1.0 });
        let free_t = [free(0), free(1), free(2)];
        let free_r = if rot {
            [free(3), free(4), free(5)]
        } else {
            [Vec::new(), Vec::new(), Vec::new()]
        };
        let inv_mass = per(&|p| 1.0 / mass[p]);
        let inv_inertia = if rot {
            per(&|p| 1.0 / inertia[p])
        } else {
            Vec::new()
        };
        let mut load = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let mut load_norm2 = 0.0;
        for &(p, f) in &model.loads {
            for a in 0..3 {
                load[a][p] += f[a];
            }
        }
        for &(_, f) in &model.loads {
            load_norm2 += f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
        }
        let mut s = Statics {
            inv_radius2: per(&|p| model.particles[p].radius_m.powi(-2)),
            mass,
            inertia,
            inv_mass,
            inv_inertia,
            free_t,
            free_r,
            load,
            special: Vec::new(),
            load_norm2,
            load_factor: 1.0,
        };
        s.find_special();
        s
    }

    /// Collects `special` from `free_t`, `free_r` and `load`.
    pub fn find_special(&mut self) {
        let n = self.mass.len();
        let rot = !self.free_r[0].is_empty();
        self.special = (0..n)
            .filter(|&p| {
                (0..3).any(|a| {
                    self.free_t[a][p] != 1.0
                        || self.load[a][p] != 0.0
                        || (rot && self.free_r[a][p] != 1.0)
                })
            })
            .collect();
    }
}
