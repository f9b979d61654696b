//! The scene file: what the user describes (beam, packing, material, bond model, load), read from
//! TOML and validated into typed values. Every rejection names the field and the accepted range.
//!
//! ```toml
//! name = "paper"
//! [lattice]               # either counts + spacing ...
//! nx = 204
//! ny = 25
//! nz = 13
//! spacing_m = 0.0005
//! # ... or sizes + ball radius (length_m, width_m, height_m, ball_radius_m)
//! [material]
//! youngs_modulus_pa = 192.8e6
//! density_kg_m3 = 1030.0      # optional; only the explicit solver's time scale depends on it
//! [bond]
//! model = "parallel-bond"     # or "central"
//! alpha = 1.0941
//! [load]
//! total_force_n = 0.98
//! ```
//!
//! A scene that loads the beam to failure adds bond strengths and a loading history (both
//! optional; see `solver::failure` for the physics and `bbr-dem fail` for the run):
//!
//! ```toml
//! [strength]                  # omitted strengths are unbreakable
//! contact_normal_n = 0.26     # contact bond tensile strength, a force (N)
//! contact_shear_n = 0.26      # contact bond shear strength, a force (N)
//! parallel_normal_pa = 0.8e6  # parallel bond: sigma = F_n/A + |M_b| Rbar/I breaks it above this (Pa)
//! parallel_shear_pa = 0.8e6   # parallel bond: tau = |F_s|/A + |M_t| Rbar/J breaks it above this (Pa)
//! friction = 0.5              # Coulomb coefficient mu of unbonded contacts and broken contact bonds
//! [load]
//! control = "displacement"    # the load rows move down at rate_m_per_s ...
//! rate_m_per_s = 0.02
//! final_displacement_m = 4e-4 # ... until they have moved this far (or give steps = N)
//! # control = "force" with rate_n_per_s = R: the load rises at R (N/s) to total_force_n and is
//! # held; it ends at final_displacement_m (load rows), at steps, or once static again.
//! ```
//!
//! The central model takes `contact_normal_n` only (each central spring is a contact bond
//! without shear); `friction` and the parallel-bond strengths apply to the parallel-bond model.

use crate::error::{Error, Result};
use crate::model::spec::*;
use serde::Deserialize;
use std::path::Path;

/// Smallest ball spacing a scene may give (m): a micron, below any grain a DEM beam models, and
/// far enough from underflow that stiffness, loads and displacements keep their digits.
const MIN_SPACING_M: f64 = 1e-6;

// ---- raw, as written in the file -------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    name: Option<String>,
    description: Option<String>,
    lattice: Option<RawLattice>,
    material: Option<RawMaterial>,
    bond: Option<RawBond>,
    load: Option<RawLoad>,
    strength: Option<RawStrength>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLattice {
    packing: Option<String>,
    nx: Option<i64>,
    ny: Option<i64>,
    nz: Option<i64>,
    spacing_m: Option<f64>,
    length_m: Option<f64>,
    width_m: Option<f64>,
    height_m: Option<f64>,
    ball_radius_m: Option<f64>,
    perturbation_m: Option<f64>,
    radius_ratio: Option<f64>,
    seed: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMaterial {
    youngs_modulus_pa: Option<f64>,
    density_kg_m3: Option<f64>,
    layer: Option<Vec<RawLayer>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLayer {
    iz_from: Option<i64>,
    iz_to: Option<i64>,
    modulus_factor: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBond {
    model: Option<String>,
    alpha: Option<f64>,
    parallel_radius: Option<String>,
    parallel_shear_ratio: Option<f64>,
    diagonal_ratio: Option<f64>,
    diagonals: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoad {
    total_force_n: Option<f64>,
    control: Option<String>,
    rate_n_per_s: Option<f64>,
    rate_m_per_s: Option<f64>,
    final_displacement_m: Option<f64>,
    steps: Option<i64>,
    case: Option<String>,
    offset_m: Option<f64>,
    load_spacing_m: Option<f64>,
    torque_nm: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStrength {
    contact_normal_n: Option<f64>,
    contact_shear_n: Option<f64>,
    parallel_normal_pa: Option<f64>,
    parallel_shear_pa: Option<f64>,
    friction: Option<f64>,
}

/// Checks a real number against an interval and names the field when it fails.
pub(crate) struct Check<'a> {
    pub file: &'a str,
}

impl Check<'_> {
    pub fn err(&self, field: &str, message: impl Into<String>) -> Error {
        Error::input(self.file, field, message)
    }

    pub fn required<T>(&self, v: Option<T>, field: &str, accepted: &str) -> Result<T> {
        v.ok_or_else(|| self.err(field, format!("missing (accepted: {accepted})")))
    }

    /// lo < v <= hi (open below), finite.
    pub fn positive(&self, v: f64, field: &str, hi: f64, unit: &str) -> Result<f64> {
        if !v.is_finite() || v <= 0.0 || v > hi {
            return Err(self.err(
                field,
                format!("{v} is out of range (accepted: 0 < {field} <= {hi:e} {unit})"),
            ));
        }
        Ok(v)
    }

    /// lo <= v <= hi, finite.
    pub fn within(&self, v: f64, field: &str, lo: f64, hi: f64) -> Result<f64> {
        if !v.is_finite() || v < lo || v > hi {
            return Err(self.err(
                field,
                format!("{v} is out of range (accepted: {lo} <= {field} <= {hi})"),
            ));
        }
        Ok(v)
    }

    /// lo <= v <= hi, finite, with the unit in the message: the range where the solvers' numbers
    /// stay far from underflow and overflow.
    pub fn within_unit(&self, v: f64, field: &str, lo: f64, hi: f64, unit: &str) -> Result<f64> {
        if !v.is_finite() || v < lo || v > hi {
            return Err(self.err(
                field,
                format!("{v} is out of range (accepted: {lo:e} <= {field} <= {hi:e} {unit})"),
            ));
        }
        Ok(v)
    }

    pub fn count(&self, v: i64, field: &str, lo: i64) -> Result<usize> {
        if v < lo || v > MAX_PARTICLES as i64 {
            return Err(self.err(
                field,
                format!(
                    "{v} is out of range (accepted: integer {lo} <= {field} <= {MAX_PARTICLES})"
                ),
            ));
        }
        Ok(v as usize)
    }
}

/// Reads the TOML file `path` and parses it with `parse(text, file name, folder)`: suites resolve
/// the scene paths they name against the folder they sit in.
pub(crate) fn read_beside<T>(
    path: &Path,
    parse: impl FnOnce(&str, &str, &Path) -> Result<T>,
) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    parse(&text, &path.display().to_string(), dir)
}

/// Turns a toml/serde message into a field-named error. The field is read off the text at the
/// error's position (`table.key`), falling back to the name serde quotes in backticks.
///
/// Text that does not parse as TOML (a CSV, a YAML file, a binary, a typo) is a syntax error:
/// on a `key = value` line it names that key, as a bad value does; anywhere else the message
/// says the file does not read as TOML, and where it stops.
pub(crate) fn toml_error(file: &str, text: &str, e: toml::de::Error) -> Error {
    let msg = e.message().trim().to_string();
    if toml::from_str::<toml::Table>(text).is_err() {
        let pos = e.span().map(|s| s.start.min(text.len()));
        let at = pos
            .map(|pos| {
                let line_start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
                format!(
                    "line {}, column {}",
                    text[..pos].matches('\n').count() + 1,
                    text[line_start..pos].chars().count() + 1
                )
            })
            .unwrap_or_else(|| "an unknown place".into());
        return match pos.and_then(|p| field_at(text, p)) {
            Some(field) => Error::input(file, field, format!("not valid TOML at {at}: {msg}")),
            None => Error::input(
                file,
                "(syntax)",
                format!(
                    "not a TOML file: it stops reading as TOML at {at} ({msg}; accepted: TOML, \
                     `key = value` lines under `[table]` headers)"
                ),
            ),
        };
    }
    let from_span = e.span().and_then(|s| field_at(text, s.start));
    let field = from_span
        .or_else(|| msg.split('`').nth(1).map(str::to_string))
        .unwrap_or_else(|| "(syntax)".to_string());
    let line = e
        .span()
        .map(|s| {
            format!(
                " (line {})",
                text[..s.start.min(text.len())].lines().count().max(1)
            )
        })
        .unwrap_or_default();
    Error::input(file, field, format!("{msg}{line}"))
}

/// `table.key` of the `key = value` line holding byte `pos`, if that line is one.
fn field_at(text: &str, pos: usize) -> Option<String> {
    let pos = pos.min(text.len());
    let line_start = text[..pos].rfind('\n').map(|i| i + 1).unwrap_or(0);
    let line_end = text[pos..]
        .find('\n')
        .map(|i| pos + i)
        .unwrap_or(text.len());
    let line = &text[line_start..line_end];
    let key = line.split('=').next()?.trim();
    if key.is_empty() || key.starts_with('[') || !line.contains('=') {
        return None;
    }
    let table = text[..line_start].lines().rev().find_map(|l| {
        let l = l.trim();
        (l.starts_with('[') && l.ends_with(']'))
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
    });
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key.to_string(),
    })
}

impl Scene {
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Scene::from_toml(&text, &path.display().to_string())
    }

    /// Parses and validates a scene; `file` names it in error messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Scene> {
        let raw: RawScene = toml::from_str(text).map_err(|e| toml_error(file, text, e))?;
        let c = Check { file };
        let _ = raw.description;
        let name = raw.name.unwrap_or_else(|| {
            Path::new(file)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scene".into())
        });
        let lattice =
            validate_lattice(&c, c.required(raw.lattice, "lattice", "a [lattice] table")?)?;
        let mut raw_material = c.required(raw.material, "material", "a [material] table")?;
        let layers = validate_layers(
            &c,
            raw_material.layer.take().unwrap_or_default(),
            lattice.nz,
        )?;
        let material = validate_material(&c, raw_material)?;
        let bond = validate_bond(&c, c.required(raw.bond, "bond", "a [bond] table")?)?;
        let mut raw_load = c.required(raw.load, "load", "a [load] table")?;
        let raw_case = crate::model::loadcase::RawCase {
            case: raw_load.case.take(),
            offset_m: raw_load.offset_m.take(),
            load_spacing_m: raw_load.load_spacing_m.take(),
            torque_nm: raw_load.torque_nm.take(),
            total_force_given: raw_load.total_force_n.is_some(),
        };
        let torsion = raw_case.case.as_deref() == Some("torsion");
        let mut load = validate_load(&c, raw_load, torsion)?;
        load.case =
            crate::model::loadcase::parse(file, raw_case, &lattice, load.history.is_some())?;
        let strength = match raw.strength {
            Some(s) => Some(validate_strength(&c, s, &bond)?),
            None => None,
        };
        Ok(Scene {
            name,
            lattice,
            material,
            layers,
            bond,
            load,
            strength,
        })
    }
}

/// `torsion`: the case is loaded by `load.torque_nm`, not `total_force_n` (`model::loadcase`).
fn validate_load(c: &Check, l: RawLoad, torsion: bool) -> Result<Load> {
    let control = l.control.as_deref().unwrap_or("force");
    let only = |field: &str, given: bool, which: &str| -> Result<()> {
        if given {
            return Err(c.err(field, format!("applies only to control = \"{which}\"")));
        }
        Ok(())
    };
    let total_force_n = match control {
        "force" if torsion => 0.0, // loaded by torque_nm: model::loadcase checks both
        "force" => {
            only(
                "load.rate_m_per_s",
                l.rate_m_per_s.is_some(),
                "displacement",
            )?;
            let t = c.required(l.total_force_n, "load.total_force_n", "0 < N <= 1e6")?;
            c.positive(t, "load.total_force_n", 1e6, "N")?
        }
        "displacement" => {
            only("load.total_force_n", l.total_force_n.is_some(), "force")?;
            only("load.rate_n_per_s", l.rate_n_per_s.is_some(), "force")?;
            0.0
        }
        other => {
            return Err(c.err(
                "load.control",
                format!("unknown control \"{other}\" (accepted: \"force\", \"displacement\")"),
            ))
        }
    };
    let control = match control {
        "displacement" => {
            let r = c.required(l.rate_m_per_s, "load.rate_m_per_s", "0 < m/s <= 1e3")?;
            Some(LoadControl::Displacement {
                rate_m_per_s: c.positive(r, "load.rate_m_per_s", 1e3, "m/s")?,
            })
        }
        _ => match l.rate_n_per_s {
            Some(r) => Some(LoadControl::Force {
                rate_n_per_s: c.positive(r, "load.rate_n_per_s", 1e12, "N/s")?,
            }),
            None => None,
        },
    };
    let final_displacement_m = match l.final_displacement_m {
        Some(v) => Some(c.positive(v, "load.final_displacement_m", 10.0, "m")?),
        None => None,
    };
    let steps = match l.steps {
        Some(v) if (1..=1_000_000_000_000).contains(&v) => Some(v as u64),
        Some(v) => {
            return Err(c.err(
                "load.steps",
                format!("{v} is out of range (accepted: integer 1 <= load.steps <= 1e12)"),
            ))
        }
        None => None,
    };
    let history = match control {
        None => {
            only(
                "load.final_displacement_m",
                final_displacement_m.is_some(),
                "displacement\" or rate_n_per_s with control = \"force",
            )?;
            only(
                "load.steps",
                steps.is_some(),
                "displacement\" or rate_n_per_s with control = \"force",
            )?;
            None
        }
        Some(control) => {
            if final_displacement_m.is_none() && steps.is_none() {
                return Err(c.err(
                    "load.final_displacement_m",
                    "a loading history needs an end (accepted: final_displacement_m = METRES and/or steps = N)",
                ));
            }
            Some(LoadHistory {
                control,
                final_displacement_m,
                steps,
            })
        }
    };
    Ok(Load {
        total_force_n,
        history,
        case: LoadCase::ThreePoint,
    })
}

fn validate_strength(c: &Check, s: RawStrength, bond: &BondSpec) -> Result<Strength> {
    let central = matches!(bond, BondSpec::Central { .. });
    if central {
        for (field, given) in [
            ("strength.contact_shear_n", s.contact_shear_n.is_some()),
            (
                "strength.parallel_normal_pa",
                s.parallel_normal_pa.is_some(),
            ),
            ("strength.parallel_shear_pa", s.parallel_shear_pa.is_some()),
            ("strength.friction", s.friction.is_some()),
        ] {
            if given {
                return Err(c.err(
                    field,
                    "applies only to model = \"parallel-bond\" (central springs carry no shear; accepted for \"central\": contact_normal_n)",
                ));
            }
        }
    }
    let force = |v: Option<f64>, field: &str| -> Result<Option<f64>> {
        v.map(|v| c.positive(v, field, 1e6, "N")).transpose()
    };
    let stress = |v: Option<f64>, field: &str| -> Result<Option<f64>> {
        v.map(|v| c.positive(v, field, 1e12, "Pa")).transpose()
    };
    let friction = match (s.friction, central) {
        (Some(mu), _) => c.within(mu, "strength.friction", 0.0, 10.0)?,
        (None, true) => 0.0,
        (None, false) => return Err(c.err(
            "strength.friction",
            "missing (accepted: 0 <= friction <= 10, the Coulomb coefficient of unbonded contacts)",
        )),
    };
    Ok(Strength {
        contact_normal_n: force(s.contact_normal_n, "strength.contact_normal_n")?,
        contact_shear_n: force(s.contact_shear_n, "strength.contact_shear_n")?,
        parallel_normal_pa: stress(s.parallel_normal_pa, "strength.parallel_normal_pa")?,
        parallel_shear_pa: stress(s.parallel_shear_pa, "strength.parallel_shear_pa")?,
        friction,
    })
}

fn validate_lattice(c: &Check, l: RawLattice) -> Result<LatticeSpec> {
    if let Some(p) = &l.packing {
        if p != "simple-cubic" {
            return Err(c.err(
                "lattice.packing",
                format!("unknown packing \"{p}\" (accepted: \"simple-cubic\")"),
            ));
        }
    }
    let by_count = l.nx.is_some() || l.ny.is_some() || l.nz.is_some() || l.spacing_m.is_some();
    let by_size = l.length_m.is_some()
        || l.width_m.is_some()
        || l.height_m.is_some()
        || l.ball_radius_m.is_some();
    let spec = match (by_count, by_size) {
        (true, true) => {
            return Err(c.err(
                "lattice",
                "give either nx, ny, nz, spacing_m or length_m, width_m, height_m, ball_radius_m, not both",
            ))
        }
        (false, false) => {
            return Err(c.err(
                "lattice",
                "missing size (accepted: nx, ny, nz, spacing_m or length_m, width_m, height_m, ball_radius_m)",
            ))
        }
        (true, false) => {
            let nx = c.count(c.required(l.nx, "lattice.nx", "integer >= 3")?, "lattice.nx", 3)?;
            let ny = c.count(c.required(l.ny, "lattice.ny", "integer >= 1")?, "lattice.ny", 1)?;
            let nz = c.count(c.required(l.nz, "lattice.nz", "integer >= 1")?, "lattice.nz", 1)?;
            let d = c.required(l.spacing_m, "lattice.spacing_m", "1e-6 <= m <= 1")?;
            let spacing_m = c.within_unit(d, "lattice.spacing_m", MIN_SPACING_M, 1.0, "m")?;
            LatticeSpec::regular(nx, ny, nz, spacing_m)
        }
        (false, true) => {
            let r = c.required(l.ball_radius_m, "lattice.ball_radius_m", "5e-7 <= m <= 0.5")?;
            let r = c.within_unit(r, "lattice.ball_radius_m", 0.5 * MIN_SPACING_M, 0.5, "m")?;
            let d = 2.0 * r;
            let mut counts = [0usize; 3];
            for (k, (field, v, lo)) in [
                ("lattice.length_m", l.length_m, 3),
                ("lattice.width_m", l.width_m, 1),
                ("lattice.height_m", l.height_m, 1),
            ]
            .into_iter()
            .enumerate()
            {
                let v = c.positive(c.required(v, field, "0 < m <= 100")?, field, 100.0, "m")?;
                let n = v / d;
                let rounded = n.round();
                if (n - rounded).abs() > 1e-6 * n.max(1.0) {
                    return Err(c.err(
                        field,
                        format!(
                            "{v} m is not a whole number of ball diameters (2*ball_radius_m = {d} m): {n:.6} balls; \
                             sizes must divide evenly"
                        ),
                    ));
                }
                if rounded < lo as f64 || rounded > MAX_PARTICLES as f64 {
                    return Err(c.err(
                        field,
                        format!(
                            "{v} m is {rounded} ball diameters of {d} m (accepted: {lo} to \
                             {MAX_PARTICLES} balls, {} m <= {field} <= {} m at this ball radius)",
                            lo as f64 * d,
                            MAX_PARTICLES as f64 * d
                        ),
                    ));
                }
                counts[k] = rounded as usize;
            }
            LatticeSpec::regular(counts[0], counts[1], counts[2], d)
        }
    };
    let mut spec = spec;
    let d = spec.spacing_m;
    if let Some(p) = l.perturbation_m {
        spec.perturbation_m = c.within(p, "lattice.perturbation_m", 0.0, 0.25 * d)?;
    }
    if let Some(r) = l.radius_ratio {
        spec.radius_ratio = c.within(r, "lattice.radius_ratio", 1.0, 10.0)?;
    }
    if let Some(seed) = l.seed {
        if seed < 0 {
            return Err(c.err(
                "lattice.seed",
                format!("{seed} is out of range (accepted: integer >= 0)"),
            ));
        }
        spec.seed = seed as u64;
    }
    let n = spec.nx as u128 * spec.ny as u128 * spec.nz as u128;
    if n > MAX_PARTICLES as u128 {
        return Err(c.err(
            "lattice",
            format!("{n} particles is too many (accepted: nx*ny*nz <= {MAX_PARTICLES})"),
        ));
    }
    Ok(spec)
}

fn validate_layers(c: &Check, raw: Vec<RawLayer>, nz: usize) -> Result<Vec<Layer>> {
    let mut out = Vec::with_capacity(raw.len());
    for (k, l) in raw.into_iter().enumerate() {
        let f = |name: &str| format!("material.layer[{k}].{name}");
        let top = nz as i64 - 1;
        let from = c.required(l.iz_from, &f("iz_from"), &format!("0 <= iz_from <= {top}"))?;
        let to = c.required(l.iz_to, &f("iz_to"), &format!("iz_from <= iz_to <= {top}"))?;
        if from < 0 || from > top {
            return Err(c.err(
                &f("iz_from"),
                format!("{from} is out of range (accepted: 0 <= iz_from <= {top})"),
            ));
        }
        if to < from || to > top {
            return Err(c.err(
                &f("iz_to"),
                format!("{to} is out of range (accepted: {from} <= iz_to <= {top})"),
            ));
        }
        let factor = c.required(
            l.modulus_factor,
            &f("modulus_factor"),
            "1e-9 <= factor <= 1e9",
        )?;
        out.push(Layer {
            iz_from: from as usize,
            iz_to: to as usize,
            modulus_factor: c.within_unit(
                factor,
                &f("modulus_factor"),
                1e-9,
                1e9,
                "(factor on E)",
            )?,
        });
    }
    Ok(out)
}

fn validate_material(c: &Check, m: RawMaterial) -> Result<Material> {
    let e = c.required(
        m.youngs_modulus_pa,
        "material.youngs_modulus_pa",
        "1 <= Pa <= 1e13",
    )?;
    let youngs_modulus_pa = c.within_unit(e, "material.youngs_modulus_pa", 1.0, 1e13, "Pa")?;
    let density_kg_m3 = match m.density_kg_m3 {
        Some(rho) => c.within_unit(rho, "material.density_kg_m3", 1.0, 1e5, "kg/m^3")?,
        None => DEFAULT_DENSITY_KG_M3,
    };
    Ok(Material {
        youngs_modulus_pa,
        density_kg_m3,
    })
}

fn validate_bond(c: &Check, b: RawBond) -> Result<BondSpec> {
    let model = c.required(b.model, "bond.model", "\"parallel-bond\" or \"central\"")?;
    match model.as_str() {
        "parallel-bond" => {
            for (field, given) in [
                ("bond.diagonal_ratio", b.diagonal_ratio.is_some()),
                ("bond.diagonals", b.diagonals.is_some()),
            ] {
                if given {
                    return Err(c.err(field, "applies only to model = \"central\""));
                }
            }
            let alpha = c.required(b.alpha, "bond.alpha", "0 <= alpha <= 100")?;
            let alpha = c.within(alpha, "bond.alpha", 0.0, 100.0)?;
            let parallel_radius = match b.parallel_radius.as_deref() {
                None | Some("ball-radius") => ParallelRadius::BallRadius,
                Some("literal-eq6") => ParallelRadius::LiteralEq6,
                Some(other) => {
                    return Err(c.err(
                        "bond.parallel_radius",
                        format!(
                        "unknown reading \"{other}\" (accepted: \"ball-radius\", \"literal-eq6\")"
                    ),
                    ))
                }
            };
            let parallel_shear_ratio = match b.parallel_shear_ratio {
                Some(r) => c.within(r, "bond.parallel_shear_ratio", 0.0, 10.0)?,
                None => 0.75,
            };
            Ok(BondSpec::ParallelBond {
                alpha,
                parallel_radius,
                parallel_shear_ratio,
            })
        }
        "central" => {
            for (field, given) in [
                ("bond.alpha", b.alpha.is_some()),
                ("bond.parallel_radius", b.parallel_radius.is_some()),
                (
                    "bond.parallel_shear_ratio",
                    b.parallel_shear_ratio.is_some(),
                ),
            ] {
                if given {
                    return Err(c.err(field, "applies only to model = \"parallel-bond\""));
                }
            }
            let diagonal_ratio = match b.diagonal_ratio {
                Some(r) => c.positive(r, "bond.diagonal_ratio", 1e6, "(dimensionless)")?,
                None => 1.0,
            };
            Ok(BondSpec::Central {
                diagonal_ratio,
                diagonals: b.diagonals.unwrap_or(true),
            })
        }
        other => Err(c.err(
            "bond.model",
            format!("unknown model \"{other}\" (accepted: \"parallel-bond\", \"central\")"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
        [lattice]
        nx = 10
        ny = 3
        nz = 3
        spacing_m = 0.001
        [material]
        youngs_modulus_pa = 1e8
        [bond]
        model = "central"
        [load]
        total_force_n = 1.0
    "#;

    fn field_of(text: &str) -> String {
        Scene::from_toml(text, "t.toml")
            .expect_err("scene should be rejected")
            .field()
            .expect("an input error names a field")
            .to_string()
    }

    #[test]
    fn disorder_and_layers_parse_and_are_checked() {
        let text = GOOD.replace("spacing_m = 0.001", "spacing_m = 0.001\nperturbation_m = 1e-4\nradius_ratio = 3.0\nseed = 7")
            .replace("youngs_modulus_pa = 1e8", "youngs_modulus_pa = 1e8\n[[material.layer]]\niz_from = 0\niz_to = 0\nmodulus_factor = 1e-3");
        let s = Scene::from_toml(&text, "t.toml").unwrap();
        assert_eq!(
            (s.lattice.radius_ratio, s.lattice.seed, s.layers.len()),
            (3.0, 7, 1)
        );
        assert_eq!(
            field_of(&text.replace("perturbation_m = 1e-4", "perturbation_m = 1e-3")),
            "lattice.perturbation_m"
        );
        assert_eq!(
            field_of(&text.replace("radius_ratio = 3.0", "radius_ratio = 0.5")),
            "lattice.radius_ratio"
        );
        assert_eq!(
            field_of(&text.replace("iz_to = 0", "iz_to = 7")),
            "material.layer[0].iz_to"
        );
        assert_eq!(
            field_of(&text.replace("modulus_factor = 1e-3", "modulus_factor = 0.0")),
            "material.layer[0].modulus_factor"
        );
    }

    #[test]
    fn good_scene_parses() {
        let s = Scene::from_toml(GOOD, "t.toml").unwrap();
        assert_eq!(s.lattice.particle_count(), 90);
        assert_eq!(s.material.density_kg_m3, DEFAULT_DENSITY_KG_M3);
    }

    #[test]
    fn sizes_give_the_paper_counts() {
        let text = GOOD.replace(
            "nx = 10\n        ny = 3\n        nz = 3\n        spacing_m = 0.001",
            "length_m = 0.102\n width_m = 0.0125\n height_m = 0.0065\n ball_radius_m = 0.00025",
        );
        let s = Scene::from_toml(&text, "t.toml").unwrap();
        assert_eq!((s.lattice.nx, s.lattice.ny, s.lattice.nz), (204, 25, 13));
        assert_eq!(s.lattice.particle_count(), 66_300);
    }

    #[test]
    fn each_bad_value_names_its_field() {
        let cases = [
            (
                GOOD.replace("spacing_m = 0.001", "spacing_m = 0.0"),
                "lattice.spacing_m",
            ),
            (
                GOOD.replace("spacing_m = 0.001", "spacing_m = -1.0"),
                "lattice.spacing_m",
            ),
            (
                GOOD.replace("spacing_m = 0.001", "spacing_m = nan"),
                "lattice.spacing_m",
            ),
            (GOOD.replace("nx = 10", "nx = 0"), "lattice.nx"),
            (GOOD.replace("nx = 10", "nx = -4"), "lattice.nx"),
            (GOOD.replace("nx = 10\n", ""), "lattice.nx"),
            (
                GOOD.replace("youngs_modulus_pa = 1e8", "youngs_modulus_pa = -1e8"),
                "material.youngs_modulus_pa",
            ),
            (
                GOOD.replace("youngs_modulus_pa = 1e8", "youngs_modulus_pa = inf"),
                "material.youngs_modulus_pa",
            ),
            (
                GOOD.replace("youngs_modulus_pa = 1e8", ""),
                "material.youngs_modulus_pa",
            ),
            (
                GOOD.replace("total_force_n = 1.0", "total_force_n = 0.0"),
                "load.total_force_n",
            ),
            (
                GOOD.replace("model = \"central\"", "model = \"bogus\""),
                "bond.model",
            ),
            (
                GOOD.replace("model = \"central\"", "model = \"parallel-bond\""),
                "bond.alpha",
            ),
            (
                GOOD.replace("model = \"central\"", "model = \"central\"\nalpha = 1.0"),
                "bond.alpha",
            ),
            (
                GOOD.replace("[load]", "[load]\nmagnitude = 3"),
                "load.magnitude",
            ),
            (GOOD.replace("nx = 10", "nx = 10\nnq = 3"), "lattice.nq"),
            (
                GOOD.replace("spacing_m = 0.001", "spacing_m = \"big\""),
                "lattice.spacing_m",
            ),
            // Not TOML on a key's line (a typo): the key, as for a bad value.
            (
                GOOD.replace("spacing_m = 0.001", "spacing_m = 0.00.1"),
                "lattice.spacing_m",
            ),
        ];
        for (text, field) in cases {
            let got = Scene::from_toml(&text, "t.toml").expect_err(field);
            let msg = got.to_string();
            assert_eq!(got.field(), Some(field), "{msg}");
            assert!(msg.contains("t.toml"), "{msg}");
        }
        let without_load = GOOD.split("[load]").next().unwrap_or_default();
        assert_eq!(field_of(without_load), "load");
    }

    #[test]
    fn a_file_that_is_not_toml_is_called_so_with_where_it_stops() {
        // A CSV given as a scene: the first line is no `key = value` line.
        let e = Scene::from_toml("Time (s),Stiffness (MPa)\n8,300\n", "d.csv").unwrap_err();
        let msg = e.to_string();
        assert_eq!(e.field(), Some("(syntax)"), "{msg}");
        assert!(
            msg.contains("not a TOML file") && msg.contains("line 1, column 6"),
            "{msg}"
        );
        // YAML: the error is on line 2.
        let e = Scene::from_toml("[lattice]\nnx: 10\n", "s.yaml").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
    }

    #[test]
    fn sizes_that_do_not_divide_are_rejected() {
        let text = GOOD.replace(
            "nx = 10\n        ny = 3\n        nz = 3\n        spacing_m = 0.001",
            "length_m = 0.1021\n width_m = 0.0125\n height_m = 0.0065\n ball_radius_m = 0.00025",
        );
        let err = Scene::from_toml(&text, "t.toml").unwrap_err();
        assert_eq!(err.field(), Some("lattice.length_m"));
        assert!(err.to_string().contains("whole number"));
    }

    #[test]
    fn mixing_counts_and_sizes_is_rejected() {
        let text = GOOD.replace("nx = 10", "nx = 10\nlength_m = 0.01");
        assert_eq!(field_of(&text), "lattice");
    }
}
