//! The load cases' own measures (docs/LOAD_CASES.md), read off any engine's raw answer from the
//! Model's `case_groups`: tip deflection and root sigma11 (cantilever), curvature in the
//! constant-moment span (four-point), elongation, axial and lateral strain (axial pull), twist
//! angle, twist rate and torque (torsion, eccentric). A measure a case does not define is None
//! and absent from result.json, never 0.
//!
//! Section kinematics are least-squares fits over a column's balls, offsets (y', z') from the
//! section's centre by the lattice indices: rotation about x,
//! theta = sum (u_z y' - u_y z') / sum (y'^2 + z'^2), and slope du_x/dz = sum u_x z' / sum z'^2.

use crate::model::law::{self, BondForce};
use crate::model::loadcase::{layer_offset_m, row_offset_m, CaseValues};
use crate::model::Model;
use crate::result::RunResult;

/// One value per case measure (`model::loadcase::CaseValues`): measured here, expected in
/// `theory::loadcase`.
pub type CaseMeasures = CaseValues;

impl CaseValues {
    /// The case measures of one run.
    pub fn of(model: &Model, result: &RunResult) -> CaseMeasures {
        let g = &model.case_groups;
        let u = &result.displacement_m;
        let d = model.lattice.spacing_m;
        let gap = |c: [usize; 2]| (c[1] as f64 - c[0] as f64) * d;
        let root = g.root_plane.map(|c| {
            let layers = super::sigma11_layers_of(
                model,
                &crate::model::plane_bonds(model, &[(c, 1.0)]),
                &result.bond_forces,
            );
            (layers[0], layers[layers.len() - 1])
        });
        let mean_twist = |cols: &[usize]| -> f64 {
            cols.iter()
                .map(|&c| section_rotation_x(model, u, c))
                .sum::<f64>()
                / cols.len() as f64
        };
        CaseValues {
            tip_deflection_m: g.tip_column.map(|c| -column_mean(model, u, c, 2, |_| true)),
            root_sigma11_bottom_pa: root.map(|r| r.0),
            root_sigma11_top_pa: root.map(|r| r.1),
            curvature_per_m: g.curvature_columns.and_then(|c| {
                let s1 = section_slope_y(model, u, c[0])?;
                let s2 = section_slope_y(model, u, c[1])?;
                Some(-(s2 - s1) / gap(c))
            }),
            elongation_m: g.elongation_columns.map(|c| {
                column_mean(model, u, c[1], 0, |_| true) - column_mean(model, u, c[0], 0, |_| true)
            }),
            axial_strain_m_per_m: g.strain_columns.map(|c| {
                (column_mean(model, u, c[1], 0, |_| true)
                    - column_mean(model, u, c[0], 0, |_| true))
                    / gap(c)
            }),
            lateral_strain_m_per_m: g.lateral_column.map(|c| {
                let ny = model.lattice.ny;
                (column_mean(model, u, c, 1, |iy| iy == ny - 1)
                    - column_mean(model, u, c, 1, |iy| iy == 0))
                    / ((ny - 1) as f64 * d)
            }),
            twist_angle_rad: g
                .twist_columns
                .as_ref()
                .map(|t| mean_twist(&t.measured) - mean_twist(&t.reference)),
            twist_rate_rad_per_m: g.twist_rate_columns.map(|c| {
                (section_rotation_x(model, u, c[1]) - section_rotation_x(model, u, c[0])) / gap(c)
            }),
            torque_nm: g
                .torque_plane
                .map(|c| plane_torque_nm(model, &result.bond_forces, c)),
        }
    }
}

/// A load case's own quantity along the span, per column: the section's rotation about x where
/// the case twists the beam (torsion, eccentric), the mean axial displacement where it pulls it;
/// the bending cases have the deflection profile of three-point bending instead.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CaseProfile {
    /// What is plotted, with its unit: "section rotation about x (rad)" or "mean axial
    /// displacement u_x (m)".
    pub quantity: String,
    /// (x of the column's centre in m, the quantity), column 0 first.
    pub points: Vec<(f64, f64)>,
}

impl CaseProfile {
    /// The profile of one run (None for the bending cases).
    pub fn of(model: &Model, u: &[[f64; 3]]) -> Option<CaseProfile> {
        let g = &model.case_groups;
        let d = model.lattice.spacing_m;
        let x = |ix: usize| (ix as f64 + 0.5) * d;
        let columns = 0..model.lattice.nx;
        if g.twist_columns.is_some() || g.twist_rate_columns.is_some() {
            Some(CaseProfile {
                quantity: "section rotation about x (rad)".into(),
                points: columns
                    .map(|c| (x(c), section_rotation_x(model, u, c)))
                    .collect(),
            })
        } else if g.elongation_columns.is_some() {
            Some(CaseProfile {
                quantity: "mean axial displacement u_x (m)".into(),
                points: columns
                    .map(|c| (x(c), column_mean(model, u, c, 0, |_| true)))
                    .collect(),
            })
        } else {
            None
        }
    }
}

/// Mean of displacement component `a` over the balls of column `ix` whose row passes `rows`.
fn column_mean(
    model: &Model,
    u: &[[f64; 3]],
    ix: usize,
    a: usize,
    rows: impl Fn(usize) -> bool,
) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for (p, q) in model.particles.iter().enumerate() {
        if q.grid[0] == ix && rows(q.grid[1]) {
            s += u[p][a];
            n += 1;
        }
    }
    s / n.max(1) as f64
}

/// The section's offsets (y', z') of a ball from the centre of its column (m).
fn offsets(model: &Model, p: usize) -> (f64, f64) {
    let l = &model.lattice;
    let [_, iy, iz] = model.particles[p].grid;
    (
        row_offset_m(iy, l.ny, l.spacing_m),
        layer_offset_m(iz, l.nz, l.spacing_m),
    )
}

/// Least-squares rotation about +x of column `ix`: sum (u_z y' - u_y z') / sum (y'^2 + z'^2).
pub fn section_rotation_x(model: &Model, u: &[[f64; 3]], ix: usize) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (p, q) in model.particles.iter().enumerate() {
        if q.grid[0] == ix {
            let (y, z) = offsets(model, p);
            num += u[p][2] * y - u[p][1] * z;
            den += y * y + z * z;
        }
    }
    num / den
}

/// Least-squares slope du_x/dz of column `ix` (None for one layer).
pub fn section_slope_y(model: &Model, u: &[[f64; 3]], ix: usize) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for (p, q) in model.particles.iter().enumerate() {
        if q.grid[0] == ix {
            let (_, z) = offsets(model, p);
            num += u[p][0] * z;
            den += z * z;
        }
    }
    (den > 0.0).then(|| num / den)
}

/// Moment about the beam's axis (x through the section's centre) that the bonds crossing the
/// plane between columns `ix` and `ix + 1` exert on the balls of column `ix`: per bond,
/// ((r + a) x F + M)_x with r the ball's offset, a its contact arm, F and M the bond's force and
/// spring moment on it (`law::particle_loads`' split). Equilibrium of the part beyond the plane
/// makes it the applied torque.
pub fn plane_torque_nm(model: &Model, forces: &[BondForce], ix: usize) -> f64 {
    let mut t = 0.0;
    for (b, f) in model.bonds.iter().zip(forces) {
        let (ci, cj) = (model.particles[b.i].grid[0], model.particles[b.j].grid[0]);
        let n = model.bond_normal(b);
        let (ri, rj) = law::contact_arms(model, b);
        let (p, force, moment, arm) = if ci == ix && cj == ix + 1 {
            (b.i, f.force_on_i_n, f.moment_on_i_nm, law::scale(n, ri))
        } else if cj == ix && ci == ix + 1 {
            (
                b.j,
                law::scale(f.force_on_i_n, -1.0),
                law::scale(f.moment_on_i_nm, -1.0),
                law::scale(n, -rj),
            )
        } else {
            continue;
        };
        let (y, z) = offsets(model, p);
        let r = [0.0, y + arm[1], z + arm[2]];
        t += law::cross(r, force)[0] + moment[0];
    }
    t
}

/// The gradient du of a load case's measure that is linear in the displacements alone, as a
/// force per ball (m = sum g . u); None for three-point bending's measures, for root sigma11 and
/// the torque (linear in the bond forces: a suite types their tolerance) and where the case does
/// not define the measure. Each is the derivative of the formula `CaseValues::of` evaluates.
pub fn displacement_gradient(model: &Model, m: super::Measure) -> Option<Vec<[f64; 3]>> {
    use super::Measure::*;
    let g = &model.case_groups;
    let d = model.lattice.spacing_m;
    let n = model.particles.len();
    let mut out = vec![[0.0; 3]; n];
    let balls = |ix: usize| -> Vec<usize> {
        (0..n)
            .filter(|&p| model.particles[p].grid[0] == ix)
            .collect()
    };
    // w * (mean of component a over column ix's balls passing `rows`).
    let mean =
        |out: &mut Vec<[f64; 3]>, ix: usize, a: usize, w: f64, rows: &dyn Fn(usize) -> bool| {
            let b: Vec<usize> = balls(ix)
                .into_iter()
                .filter(|&p| rows(model.particles[p].grid[1]))
                .collect();
            for &p in &b {
                out[p][a] += w / b.len() as f64;
            }
        };
    // w * (section rotation about x of column ix).
    let rotation = |out: &mut Vec<[f64; 3]>, ix: usize, w: f64| {
        let b = balls(ix);
        let s: f64 = b
            .iter()
            .map(|&p| {
                let (y, z) = offsets(model, p);
                y * y + z * z
            })
            .sum();
        for &p in &b {
            let (y, z) = offsets(model, p);
            out[p][2] += w * y / s;
            out[p][1] -= w * z / s;
        }
    };
    // w * (slope du_x/dz of column ix).
    let slope = |out: &mut Vec<[f64; 3]>, ix: usize, w: f64| {
        let b = balls(ix);
        let s: f64 = b.iter().map(|&p| offsets(model, p).1.powi(2)).sum();
        for &p in &b {
            out[p][0] += w * offsets(model, p).1 / s;
        }
    };
    let gap = |c: [usize; 2]| (c[1] as f64 - c[0] as f64) * d;
    let all = |_: usize| true;
    match m {
        TipDeflection => mean(&mut out, g.tip_column?, 2, -1.0, &all),
        Curvature => {
            let c = g.curvature_columns?;
            slope(&mut out, c[1], -1.0 / gap(c));
            slope(&mut out, c[0], 1.0 / gap(c));
        }
        Elongation => {
            let c = g.elongation_columns?;
            mean(&mut out, c[1], 0, 1.0, &all);
            mean(&mut out, c[0], 0, -1.0, &all);
        }
        AxialStrain => {
            let c = g.strain_columns?;
            mean(&mut out, c[1], 0, 1.0 / gap(c), &all);
            mean(&mut out, c[0], 0, -1.0 / gap(c), &all);
        }
        LateralStrain => {
            let c = g.lateral_column?;
            let ny = model.lattice.ny;
            let w = 1.0 / ((ny - 1) as f64 * d);
            mean(&mut out, c, 1, w, &|iy| iy == ny - 1);
            mean(&mut out, c, 1, -w, &|iy| iy == 0);
        }
        TwistAngle => {
            let t = g.twist_columns.as_ref()?;
            for &c in &t.measured {
                rotation(&mut out, c, 1.0 / t.measured.len() as f64);
            }
            for &c in &t.reference {
                rotation(&mut out, c, -1.0 / t.reference.len() as f64);
            }
        }
        TwistRate => {
            let c = g.twist_rate_columns?;
            rotation(&mut out, c[1], 1.0 / gap(c));
            rotation(&mut out, c[0], -1.0 / gap(c));
        }
        _ => return None,
    }
    Some(out)
}
