//! The load cases (`[load] case`, docs/LOAD_CASES.md): each one's `[load]` keys read and
//! checked, and its held DOFs, per-ball forces and the groups its measures read. Three-point
//! bending, the default, is built by `Model::from_scene` itself, as before this module existed.
//!
//! Every case loads balls with forces only (a twisting couple is tangential forces on the end
//! section's balls), so every engine that takes per-ball forces and held DOFs runs it, whatever
//! its bond model.

use crate::error::{Error, Result};
use crate::model::lattice::Grid;
use crate::model::spec::{LatticeSpec, LoadCase, Scene};
use serde::{Deserialize, Serialize};

/// Largest |torque| a torsion scene may give (N m), the force limit's counterpart.
pub const MAX_TORQUE_NM: f64 = 1e6;

/// The case's keys of the `[load]` table, as written.
#[derive(Debug, Clone, Default)]
pub struct RawCase {
    pub case: Option<String>,
    pub offset_m: Option<f64>,
    pub load_spacing_m: Option<f64>,
    pub torque_nm: Option<f64>,
    /// Whether `load.total_force_n` was given (torsion refuses it).
    pub total_force_given: bool,
}

/// Reads `[load] case` and its keys against the lattice; `history`: the scene has a loading
/// history (only three-point bending runs one).
pub fn parse(file: &str, raw: RawCase, lattice: &LatticeSpec, history: bool) -> Result<LoadCase> {
    let err = |field: &str, msg: String| Error::input(file, field, msg);
    let name = raw.case.as_deref().unwrap_or(LoadCase::NAMES[0]);
    if !LoadCase::NAMES.contains(&name) {
        return Err(err(
            "load.case",
            format!(
                "unknown case \"{name}\" (accepted: {})",
                LoadCase::NAMES.map(|n| format!("\"{n}\"")).join(", ")
            ),
        ));
    }
    for (field, given, owner) in [
        ("load.offset_m", raw.offset_m.is_some(), "eccentric"),
        (
            "load.load_spacing_m",
            raw.load_spacing_m.is_some(),
            "four-point",
        ),
        ("load.torque_nm", raw.torque_nm.is_some(), "torsion"),
    ] {
        if given && name != owner {
            return Err(err(field, format!("applies only to case = \"{owner}\"")));
        }
    }
    if history && name != LoadCase::NAMES[0] {
        return Err(err(
            "load.case",
            format!("a loading history runs only case = \"three-point\", not \"{name}\""),
        ));
    }
    let (nx, ny, nz, d) = (lattice.nx, lattice.ny, lattice.nz, lattice.spacing_m);
    let need = |ok: bool, field: &str, what: &str| -> Result<()> {
        if ok {
            Ok(())
        } else {
            Err(err(field, format!("case = \"{name}\" needs {what}")))
        }
    };
    Ok(match name {
        "three-point" => LoadCase::ThreePoint,
        "four-point" => {
            let a = match raw.load_spacing_m {
                None => ((nx as f64 - 1.0) / 3.0).round() as usize,
                Some(s) => {
                    let gaps = s / d;
                    let k = gaps.round();
                    let span = (nx as f64 - 1.0) * d;
                    if !(s.is_finite() && s > 0.0 && s < span)
                        || (gaps - k).abs() > 1e-6
                        || (nx as f64 - 1.0 - k) % 2.0 != 0.0
                    {
                        return Err(err(
                            "load.load_spacing_m",
                            format!(
                                "{s} is not a load spacing of this lattice (accepted: k d for a \
                                 whole k with 0 < k < nx - 1 = {} and nx - 1 - k even, d = {d:e} m)",
                                nx - 1
                            ),
                        ));
                    }
                    (nx - 1 - k as usize) / 2
                }
            };
            need(
                a >= 1 && nx >= 2 * a + 4,
                "lattice.nx",
                "a support, a load column and at least 3 column gaps of constant moment between \
                 the loads on each side of midspan (nx >= 2 a / d + 4, a the load's distance from \
                 its support)",
            )?;
            LoadCase::FourPoint { load_column: a }
        }
        "cantilever" => {
            need(nx >= 3, "lattice.nx", "nx >= 3")?;
            LoadCase::Cantilever
        }
        "axial-pull" => {
            need(nx >= 5, "lattice.nx", "nx >= 5 (two interior columns)")?;
            LoadCase::AxialPull
        }
        "torsion" => {
            need(nx >= 5, "lattice.nx", "nx >= 5 (two interior columns)")?;
            need(
                ny >= 2 && nz >= 2,
                "lattice.ny",
                "a section of ny >= 2 by nz >= 2 balls",
            )?;
            if raw.total_force_given {
                return Err(err(
                    "load.total_force_n",
                    "does not apply to case = \"torsion\" (accepted: load.torque_nm = N_M)".into(),
                ));
            }
            let t = raw.torque_nm.ok_or_else(|| {
                err(
                    "load.torque_nm",
                    format!(
                        "case = \"torsion\" needs it (accepted: 0 < |N m| <= {MAX_TORQUE_NM:e})"
                    ),
                )
            })?;
            if !(t.is_finite() && t != 0.0 && t.abs() <= MAX_TORQUE_NM) {
                return Err(err(
                    "load.torque_nm",
                    format!("{t} is out of range (accepted: 0 < |load.torque_nm| <= {MAX_TORQUE_NM:e} N m)"),
                ));
            }
            LoadCase::Torsion { torque_nm: t }
        }
        _ => {
            need(
                ny >= 2,
                "lattice.ny",
                "ny >= 2 (a width to be off the middle of)",
            )?;
            eccentric(file, raw.offset_m, ny, d)?
        }
    })
}

/// The eccentric case's row: `offset_m` must be a row's offset from mid-width.
fn eccentric(file: &str, offset_m: Option<f64>, ny: usize, d: f64) -> Result<LoadCase> {
    let err = |field: &str, msg: String| Error::input(file, field, msg);
    let offsets: Vec<f64> = (0..ny).map(|iy| row_offset_m(iy, ny, d)).collect();
    let e = offset_m.ok_or_else(|| {
        err(
            "load.offset_m",
            "case = \"eccentric\" needs it (accepted: a row's offset from mid-width, \
             (iy - (ny - 1)/2) d)"
                .into(),
        )
    })?;
    let row = offsets
        .iter()
        .position(|o| e.is_finite() && (o - e).abs() <= 1e-6 * d)
        .ok_or_else(|| {
            err(
                "load.offset_m",
                format!(
                    "{e} is not a row's offset from mid-width (accepted: (iy - (ny - 1)/2) d = {} m)",
                    offsets
                        .iter()
                        .map(|o| format!("{o:e}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })?;
    Ok(LoadCase::Eccentric {
        offset_m: offsets[row],
        row,
    })
}

/// Offset of row iy from mid-width, (iy - (ny - 1)/2) d (m).
pub fn row_offset_m(iy: usize, ny: usize, d: f64) -> f64 {
    (iy as f64 - (ny as f64 - 1.0) / 2.0) * d
}

/// Offset of layer iz from mid-height, (iz - (nz - 1)/2) d (m).
pub fn layer_offset_m(iz: usize, nz: usize, d: f64) -> f64 {
    (iz as f64 - (nz as f64 - 1.0) / 2.0) * d
}

/// The groups the load cases' measures read, by lattice column (ix); None where the case has no
/// such measure.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CaseGroups {
    /// Column whose balls' mean downward displacement is the tip deflection.
    pub tip_column: Option<usize>,
    /// Left column of the plane whose crossing bonds give the root sigma11 per layer.
    pub root_plane: Option<usize>,
    /// Two columns inside the constant-moment span: curvature = change of the section's slope.
    pub curvature_columns: Option<[usize; 2]>,
    /// The held and the loaded end columns: elongation = mean u_x(loaded) - mean u_x(held).
    pub elongation_columns: Option<[usize; 2]>,
    /// Two interior columns: axial strain = change of mean u_x over their distance.
    pub strain_columns: Option<[usize; 2]>,
    /// The column whose width change over its width is the lateral strain.
    pub lateral_column: Option<usize>,
    /// Twist angle = mean section rotation about x of `measured` minus that of `reference`.
    pub twist_columns: Option<TwistColumns>,
    /// Two interior columns: twist rate = change of section rotation over their distance.
    pub twist_rate_columns: Option<[usize; 2]>,
    /// Left column of the plane whose crossing bonds' moment about the beam's axis is the torque.
    pub torque_plane: Option<usize>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TwistColumns {
    pub measured: Vec<usize>,
    pub reference: Vec<usize>,
}

/// What a case holds and loads, and the groups its measures read.
pub struct Setup {
    pub fixed: Vec<[bool; 6]>,
    pub supports: Vec<usize>,
    pub pins: Vec<(usize, usize)>,
    pub load: Vec<usize>,
    pub loads: Vec<(usize, [f64; 3])>,
    pub total_load_n: f64,
    pub groups: CaseGroups,
}

/// Three-point bending's supports (fixed, supports, pins), which four-point and eccentric
/// bending keep.
pub type SimpleSupports = (Vec<[bool; 6]>, Vec<usize>, Vec<(usize, usize)>);

/// The middle column(s): one for odd nx, two for even.
pub fn middle_columns(nx: usize) -> Vec<usize> {
    if nx.is_multiple_of(2) {
        vec![nx / 2 - 1, nx / 2]
    } else {
        vec![nx / 2]
    }
}

/// Two interior columns a quarter of the beam in from each end.
fn quarter_columns(nx: usize) -> [usize; 2] {
    let c1 = (nx - 1) / 4;
    [c1.max(1), (nx - 1 - c1).min(nx - 2)]
}

/// The held DOFs, per-ball forces and measured groups of every case but three-point bending
/// (None for it); `simple` builds three-point bending's supports.
pub fn setup(scene: &Scene, simple: impl FnOnce() -> SimpleSupports) -> Option<Setup> {
    let spec = &scene.lattice;
    let g = Grid::of(spec);
    let (nx, ny, nz) = (spec.nx, spec.ny, spec.nz);
    let p = scene.load.total_force_n;
    let column = |ix: usize| -> Vec<usize> {
        (0..ny)
            .flat_map(|iy| (0..nz).map(move |iz| (iy, iz)))
            .map(|(iy, iz)| g.id(ix, iy, iz))
            .collect()
    };
    let spread = |balls: &[usize], f: [f64; 3]| -> Vec<(usize, [f64; 3])> {
        let n = balls.len() as f64;
        balls.iter().map(|&b| (b, f.map(|c| c / n))).collect()
    };
    let clamp = |ix: usize| -> (Vec<[bool; 6]>, Vec<usize>) {
        let mut fixed = vec![[false; 6]; g.len()];
        let held = column(ix);
        for &b in &held {
            fixed[b] = [true; 6];
        }
        (fixed, held)
    };
    let mut groups = CaseGroups::default();
    let setup = match scene.load.case {
        LoadCase::ThreePoint => return None,
        LoadCase::FourPoint { load_column: a } => {
            let (fixed, supports, pins) = simple();
            let load: Vec<usize> = [a, nx - 1 - a]
                .iter()
                .flat_map(|&ix| (0..ny).map(move |iy| g.id(ix, iy, nz - 1)))
                .collect();
            let gaps = nx - 1 - 2 * a;
            let c1 = a + gaps.div_ceil(4);
            groups.curvature_columns = Some([c1, nx - 1 - c1]);
            Setup {
                fixed,
                supports,
                pins,
                loads: spread(&load, [0.0, 0.0, -p]),
                load,
                total_load_n: p,
                groups,
            }
        }
        LoadCase::Eccentric { row, .. } => {
            let (fixed, supports, pins) = simple();
            let mid = middle_columns(nx);
            let load: Vec<usize> = mid.iter().map(|&ix| g.id(ix, row, nz - 1)).collect();
            groups.twist_columns = Some(TwistColumns {
                measured: mid,
                reference: vec![0, nx - 1],
            });
            Setup {
                fixed,
                supports,
                pins,
                loads: spread(&load, [0.0, 0.0, -p]),
                load,
                total_load_n: p,
                groups,
            }
        }
        LoadCase::Cantilever => {
            let (fixed, supports) = clamp(0);
            let load = column(nx - 1);
            groups.tip_column = Some(nx - 1);
            groups.root_plane = Some(0);
            Setup {
                fixed,
                supports,
                pins: Vec::new(),
                loads: spread(&load, [0.0, 0.0, -p]),
                load,
                total_load_n: p,
                groups,
            }
        }
        LoadCase::AxialPull => {
            let mut fixed = vec![[false; 6]; g.len()];
            let supports = column(0);
            for &b in &supports {
                fixed[b][0] = true;
            }
            let pins = pull_pins(&g, nx, ny, nz);
            for &(b, a) in &pins {
                fixed[b][a] = true;
            }
            let load = column(nx - 1);
            groups.elongation_columns = Some([0, nx - 1]);
            groups.strain_columns = Some(quarter_columns(nx));
            groups.lateral_column = (ny >= 2).then_some(nx / 2);
            Setup {
                fixed,
                supports,
                pins,
                loads: spread(&load, [p, 0.0, 0.0]),
                load,
                total_load_n: p,
                groups,
            }
        }
        LoadCase::Torsion { torque_nm } => {
            let (fixed, supports) = clamp(0);
            let loads = couple(&g, &column(nx - 1), torque_nm, spec);
            let total_load_n = loads
                .iter()
                .map(|(_, f)| (f[1] * f[1] + f[2] * f[2]).sqrt())
                .sum();
            groups.twist_columns = Some(TwistColumns {
                measured: vec![nx - 1],
                reference: vec![0],
            });
            groups.twist_rate_columns = Some(quarter_columns(nx));
            groups.torque_plane = Some(nx / 2 - 1);
            Setup {
                fixed,
                supports,
                pins: Vec::new(),
                load: loads.iter().map(|(b, _)| *b).collect(),
                loads,
                total_load_n,
                groups,
            }
        }
    };
    Some(setup)
}

/// A couple `torque_nm` about +x on the balls `tip` of one column: per ball
/// f = T (0, -z', y') / S with S = sum(y'^2 + z'^2) over them, (y', z') the offsets from the
/// section's centre (no net force, moment exactly T); balls at the centre carry nothing and are
/// left out.
fn couple(g: &Grid, tip: &[usize], torque_nm: f64, spec: &LatticeSpec) -> Vec<(usize, [f64; 3])> {
    let arm = |b: usize| {
        let [_, iy, iz] = g.index(b);
        (
            row_offset_m(iy, spec.ny, spec.spacing_m),
            layer_offset_m(iz, spec.nz, spec.spacing_m),
        )
    };
    let s: f64 = tip
        .iter()
        .map(|&b| {
            let (y, z) = arm(b);
            y * y + z * z
        })
        .sum();
    tip.iter()
        .filter_map(|&b| {
            let (y, z) = arm(b);
            let f = [0.0, -torque_nm * z / s, torque_nm * y / s];
            (f != [0.0; 3]).then_some((b, f))
        })
        .collect()
}

/// The pins of the axial pull (the held column takes u_x): u_y and u_z at ball (0,0,0), and
/// one more for the rotation about x; the rotations about y and z are held by the column when
/// it is more than one layer deep and one row wide, else by a pin at the far end. Each is
/// reaction free: the mirror symmetries across the width and the height leave the pinned
/// components equal to those of ball (0,0,0).
fn pull_pins(g: &Grid, nx: usize, ny: usize, nz: usize) -> Vec<(usize, usize)> {
    let o = g.id(0, 0, 0);
    let mut pins = vec![(o, 1), (o, 2)];
    if ny > 1 {
        pins.push((g.id(0, ny - 1, 0), 2));
    } else if nz > 1 {
        pins.push((g.id(0, 0, nz - 1), 1));
    } else {
        pins.push((o, 3));
    }
    if nz == 1 {
        pins.push((g.id(nx - 1, 0, 0), 2));
    }
    if ny == 1 {
        pins.push((g.id(nx - 1, 0, 0), 1));
    }
    pins
}

/// One value per measure of the load cases (measured: `measure::loadcase`; expected:
/// `theory::loadcase`); None where the case does not define it, and then absent from
/// result.json.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CaseValues {
    /// Mean downward displacement of the tip column's balls (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip_deflection_m: Option<f64>,
    /// sigma11 of the bottom and top layers across the root plane (Pa, tension positive).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub root_sigma11_bottom_pa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub root_sigma11_top_pa: Option<f64>,
    /// Curvature of the constant-moment span, sagging positive (1/m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curvature_per_m: Option<f64>,
    /// Mean u_x of the loaded end column minus that of the held one (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elongation_m: Option<f64>,
    /// Change of mean u_x between two interior columns over their distance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axial_strain_m_per_m: Option<f64>,
    /// Change of the middle column's width over its width (mean u_y of the last row minus the
    /// first, over (ny - 1) d).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lateral_strain_m_per_m: Option<f64>,
    /// Section rotation about +x of the measured column(s) minus the reference ones (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub twist_angle_rad: Option<f64>,
    /// Change of section rotation about x between two interior columns over their distance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub twist_rate_rad_per_m: Option<f64>,
    /// Moment about the beam's axis that the bonds crossing the torque plane carry (N m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_nm: Option<f64>,
}

impl CaseValues {
    /// No measure has a value.
    pub fn is_empty(&self) -> bool {
        self.named().iter().all(|(_, v)| v.is_none())
    }

    /// Sets every measure from values in [`CaseValues::named`]'s order.
    pub fn set_named(&mut self, v: &[Option<f64>]) {
        let f = |k: usize| v.get(k).copied().flatten();
        *self = CaseValues {
            tip_deflection_m: f(0),
            root_sigma11_bottom_pa: f(1),
            root_sigma11_top_pa: f(2),
            curvature_per_m: f(3),
            elongation_m: f(4),
            axial_strain_m_per_m: f(5),
            lateral_strain_m_per_m: f(6),
            twist_angle_rad: f(7),
            twist_rate_rad_per_m: f(8),
            torque_nm: f(9),
        };
    }

    /// (name in result.json, value) of every measure, in the struct's order.
    pub fn named(&self) -> [(&'static str, Option<f64>); 10] {
        [
            ("tip_deflection_m", self.tip_deflection_m),
            ("root_sigma11_bottom_pa", self.root_sigma11_bottom_pa),
            ("root_sigma11_top_pa", self.root_sigma11_top_pa),
            ("curvature_per_m", self.curvature_per_m),
            ("elongation_m", self.elongation_m),
            ("axial_strain_m_per_m", self.axial_strain_m_per_m),
            ("lateral_strain_m_per_m", self.lateral_strain_m_per_m),
            ("twist_angle_rad", self.twist_angle_rad),
            ("twist_rate_rad_per_m", self.twist_rate_rad_per_m),
            ("torque_nm", self.torque_nm),
        ]
    }
}

/// The one displacement a stepping engine's own stop rule watches (the LAMMPS family's decks):
/// `sign` x the mean of component `axis` over `balls`. It is the midspan deflection (the
/// deflection group, -u_z) where the case measures one; in a case that does not (the axial pull,
/// torsion) that deflection is round-off, whose relative change never settles, so where every
/// load points along one axis it is the loaded balls' mean displacement along the load instead.
#[derive(Debug, Clone, PartialEq)]
pub struct Watch {
    pub balls: Vec<usize>,
    /// 0, 1, 2 for x, y, z.
    pub axis: usize,
    /// +1 or -1.
    pub sign: f64,
}

impl Watch {
    /// The watched displacement of `model` (see [`Watch`]).
    pub fn of(model: &super::Model) -> Watch {
        let midspan = Watch {
            balls: model.groups.deflection.clone(),
            axis: 2,
            sign: -1.0,
        };
        if model.load_case.has_midspan_measures() || model.loads.is_empty() {
            return midspan;
        }
        let f = model.loads[0].1;
        let Some(axis) = (0..3).find(|&a| f[a] != 0.0) else {
            return midspan;
        };
        let sign = f[axis].signum();
        let along = model.loads.iter().all(|(_, g)| {
            (0..3).all(|a| {
                if a == axis {
                    g[a] * sign > 0.0
                } else {
                    g[a] == 0.0
                }
            })
        });
        if !along {
            return midspan;
        }
        Watch {
            balls: model.loads.iter().map(|(p, _)| *p).collect(),
            axis,
            sign,
        }
    }

    /// Its value for the displacements `u` (m); 0 without balls.
    pub fn value_m(&self, u: &[[f64; 3]]) -> f64 {
        if self.balls.is_empty() {
            return 0.0;
        }
        self.sign * self.balls.iter().map(|&p| u[p][self.axis]).sum::<f64>()
            / self.balls.len() as f64
    }
}
