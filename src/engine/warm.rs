//! A run started at a given configuration (a warm start): the displacement, and for the parallel
//! bond the rotation, of every ball, with the name of the engine that produced them.
//!
//! The bonds' rest state stays the undeformed lattice; only the balls start elsewhere. Where the
//! engine's law is total (hyperelastic) the static answer does not depend on where its balls
//! start, as long as the start is inside the basin of the equilibrium (docs/WARM_START.md), so a
//! start at another engine's answer only shortens the run. [`super::run`] refuses a warm start
//! where that does not hold (an incremental parallel-bond law, a failure scene) or where the
//! engine cannot be given one (capability `warm_start`), and checks the start against the model
//! ([`WarmStart::checked_for`]) before any work.

use crate::error::{Error, Result};
use crate::model::{BondModel, Model};
use crate::result::RunResult;

/// The field every refusal of a warm start names.
pub const FIELD: &str = "warm_start";

/// Where the command line sets it.
pub const OPTION: &str = "--warm-from";

/// A held component may carry this much of the start's largest displacement (round-off of the
/// solve that produced it) and is then started at exactly zero; more is refused.
pub const HELD_SLACK: f64 = 1e-9;

/// The configuration a run starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct WarmStart {
    /// Starting displacement per particle (m), in the model's particle order.
    pub displacement_m: Vec<[f64; 3]>,
    /// Starting rotation vector per particle (rad), for models with rotational DOFs.
    pub rotation_rad: Option<Vec<[f64; 3]>>,
    /// The engine whose answer this is.
    pub from_engine: String,
}

impl WarmStart {
    /// The answer of a run, as a start.
    pub fn of(result: &RunResult) -> WarmStart {
        WarmStart {
            displacement_m: result.displacement_m.clone(),
            rotation_rad: result.rotation_rad.clone(),
            from_engine: result.engine.clone(),
        }
    }

    /// Every value times `factor` (a deliberately wrong start, in tests).
    pub fn scaled(&self, factor: f64) -> WarmStart {
        let scale =
            |v: &[[f64; 3]]| -> Vec<[f64; 3]> { v.iter().map(|x| x.map(|c| c * factor)).collect() };
        WarmStart {
            displacement_m: scale(&self.displacement_m),
            rotation_rad: self.rotation_rad.as_deref().map(scale),
            from_engine: self.from_engine.clone(),
        }
    }

    /// The largest displacement of a ball (m).
    pub fn largest_displacement_m(&self) -> f64 {
        largest(&self.displacement_m)
    }

    /// The start's value of the displacement a stop rule watches (`model::loadcase::Watch`):
    /// the midspan deflection (m, downward positive, the mean -u_z of the deflection group) where
    /// the case measures one; 0 without a group.
    pub fn watched_m(&self, model: &Model) -> f64 {
        crate::model::loadcase::Watch::of(model).value_m(&self.displacement_m)
    }

    /// How far a run moved from this start: max over balls of |u_final - u_start| over the
    /// largest |u_final|; None when the final state has no displacement to compare with.
    pub fn moved_from_start(&self, final_m: &[[f64; 3]]) -> Option<f64> {
        if final_m.len() != self.displacement_m.len() {
            return None;
        }
        let size = largest(final_m);
        let moved = final_m
            .iter()
            .zip(&self.displacement_m)
            .map(|(a, b)| norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]]))
            .fold(0.0, f64::max);
        (size > 0.0).then(|| moved / size)
    }

    /// This start checked against `model` for `engine`: one value per ball, every one finite,
    /// rotations exactly where the model has rotational DOFs, nothing on a held component beyond
    /// [`HELD_SLACK`] of the largest displacement (those within it are started at zero). Each
    /// refusal names [`FIELD`].
    pub fn checked_for(&self, model: &Model, engine: &str) -> Result<WarmStart> {
        let refuse = |why: String| {
            Error::input(
                OPTION,
                FIELD,
                format!(
                    "{engine} cannot start from {}'s answer: {why}",
                    self.from_engine
                ),
            )
        };
        let n = model.particles.len();
        if self.displacement_m.len() != n {
            return Err(refuse(format!(
                "it has {} displacements, the model {n} balls (accepted: one per ball)",
                self.displacement_m.len()
            )));
        }
        let rotations = model.bond_model == BondModel::ParallelBond;
        match (&self.rotation_rad, rotations) {
            (Some(r), true) if r.len() != n => {
                return Err(refuse(format!(
                    "it has {} rotations, the model {n} balls (accepted: one per ball)",
                    r.len()
                )))
            }
            (None, true) => {
                return Err(refuse(
                    "it has no rotations, and the parallel-bond model has rotational DOFs \
                     (accepted: a rotation vector per ball)"
                        .into(),
                ))
            }
            (Some(_), false) => {
                return Err(refuse(
                    "it has rotations, and the central lattice has no rotational DOFs \
                     (accepted: displacements only)"
                        .into(),
                ))
            }
            _ => {}
        }
        let rows = self
            .displacement_m
            .iter()
            .map(|u| (u, 0))
            .chain(self.rotation_rad.iter().flatten().map(|r| (r, 3)));
        for (k, (v, first)) in rows.enumerate() {
            if v.iter().any(|c| !c.is_finite()) {
                return Err(refuse(format!(
                    "the {} of {} is not finite ({v:?}; accepted: finite values)",
                    if first == 0 {
                        "displacement"
                    } else {
                        "rotation"
                    },
                    model.describe_particle(k % n)
                )));
            }
        }
        let mut out = self.clone();
        let slack = HELD_SLACK * self.largest_displacement_m();
        let rot_slack = HELD_SLACK * self.rotation_rad.as_deref().map(largest).unwrap_or(0.0);
        for (p, held) in model.fixed.iter().enumerate() {
            for a in 0..6 {
                if !held[a] {
                    continue;
                }
                let (slot, limit) = if a < 3 {
                    (&mut out.displacement_m[p][a], slack)
                } else {
                    match out.rotation_rad.as_mut() {
                        Some(r) => (&mut r[p][a - 3], rot_slack),
                        None => continue,
                    }
                };
                if slot.abs() > limit {
                    return Err(refuse(format!(
                        "it moves the held {} of {} by {:e} (accepted: |value| <= {HELD_SLACK:e} \
                         of its largest, {limit:e}; the model holds it at zero)",
                        ["u_x", "u_y", "u_z", "r_x", "r_y", "r_z"][a],
                        model.describe_particle(p),
                        *slot
                    )));
                }
                *slot = 0.0;
            }
        }
        Ok(out)
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn largest(v: &[[f64; 3]]) -> f64 {
    v.iter().map(|&x| norm(x)).fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::spec::Scene;

    fn beam(bond: &str) -> Model {
        let s = Scene::from_toml(
            &format!(
                "[lattice]\nnx = 6\nny = 2\nnz = 2\nspacing_m = 0.001\n[material]\n\
                 youngs_modulus_pa = 1e8\n[bond]\n{bond}\n[load]\ntotal_force_n = 1.0\n"
            ),
            "test",
        )
        .unwrap();
        Model::from_scene(&s).unwrap()
    }

    fn start(n: usize, rot: bool) -> WarmStart {
        let u: Vec<[f64; 3]> = (0..n).map(|p| [0.0, 0.0, -1e-6 * p as f64]).collect();
        WarmStart {
            rotation_rad: rot.then(|| u.clone()),
            displacement_m: u,
            from_engine: "native-newton".into(),
        }
    }

    #[test]
    fn moved_from_start_is_the_largest_change_over_the_largest_displacement() {
        let w = WarmStart {
            displacement_m: vec![[0.0, 0.0, -1.0], [0.0, 0.0, -2.0]],
            rotation_rad: None,
            from_engine: "x".into(),
        };
        // Ball 1 moved (0, 3, 4) x 1e-2 (length 5e-2); the final state's largest |u| is 2.
        let moved = w
            .moved_from_start(&[[0.0, 0.0, -1.0], [0.0, 0.03, -1.96]])
            .unwrap();
        assert!(
            (moved - 0.05 / 1.96f64.hypot(0.03)).abs() < 1e-15,
            "{moved}"
        );
        assert_eq!(w.moved_from_start(&[[0.0; 3], [0.0; 3]]), None);
        assert_eq!(w.scaled(2.0).displacement_m[1], [0.0, 0.0, -4.0]);
    }

    #[test]
    fn a_start_that_does_not_fit_the_model_is_refused_naming_warm_start() {
        let central = beam("model = \"central\"");
        let n = central.particles.len();
        let parallel = beam("model = \"parallel-bond\"\nalpha = 1.0");
        let cases = [
            (&central, start(n - 1, false), "displacements"),
            (&central, start(n, true), "no rotational DOFs"),
            (&parallel, start(n, false), "has no rotations"),
        ];
        for (model, w, says) in cases {
            let e = w.checked_for(model, "liggghts").unwrap_err();
            assert_eq!(e.field(), Some(FIELD), "{e}");
            assert!(e.to_string().contains(says), "{e}");
        }
        let mut nan = start(n, false);
        nan.displacement_m[3][1] = f64::NAN;
        let e = nan.checked_for(&central, "lammps").unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
    }

    #[test]
    fn held_components_start_at_zero_within_round_off_and_are_refused_beyond() {
        let m = beam("model = \"central\"");
        let n = m.particles.len();
        let (p, a) = m
            .fixed
            .iter()
            .enumerate()
            .find_map(|(p, f)| (0..3).find(|&a| f[a]).map(|a| (p, a)))
            .expect("a held DOF");
        let mut w = start(n, false);
        for (q, f) in m.fixed.iter().enumerate() {
            for c in 0..3 {
                if f[c] {
                    w.displacement_m[q][c] = 0.0;
                }
            }
        }
        assert!(w.checked_for(&m, "native-explicit").is_ok());
        let big = w.largest_displacement_m();
        w.displacement_m[p][a] = 0.5 * HELD_SLACK * big;
        let ok = w.checked_for(&m, "native-explicit").unwrap();
        assert_eq!(ok.displacement_m[p][a], 0.0);
        w.displacement_m[p][a] = 1e3 * HELD_SLACK * big;
        let e = w.checked_for(&m, "native-explicit").unwrap_err();
        assert!(e.to_string().contains("held"), "{e}");
    }
}
