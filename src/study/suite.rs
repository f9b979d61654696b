//! The speed-against-error suite (TOML): families of one beam at several resolutions, and cases
//! (engine + settings) run on some of those resolutions.
//!
//! ```toml
//! name = "paper"
//! time_limit_s = 300                 # default per case run (s)
//! [[family]]
//! id = "parallel"
//! load_scale = 1.0                   # optional factor on the scenes' load
//! resolutions = [ { radius_mm = 1.0, scene = "../scenes/paper_r1mm.toml" },
//!                 { radius_mm = 0.25, scene = "../scenes/paper.toml" } ]
//! [[case]]
//! family = "parallel"
//! engine = "native-explicit"
//! label = "fire2, tol 1e-6"
//! radii_mm = [1.0]
//! settings = { damping = "fire2", tolerance = "1e-6" }
//! left_out = "R = 0.25 mm: minutes per run on 2 cores"
//! ```
//!
//! The reference of a family is the exact solve (`native-implicit`, default model) at its finest
//! resolution; the suite must hold that case.

use crate::crosscheck::suite::SUITE_ENGINES;
use crate::error::Result;
use crate::scene::{toml_error, Check};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Resolution {
    /// Ball radius R of this resolution (mm).
    pub radius_mm: f64,
    pub scene: PathBuf,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Family {
    pub id: String,
    pub description: String,
    /// Coarsest first.
    pub resolutions: Vec<Resolution>,
    /// Factor on the scenes' load (`--load-scale`): 1 is the scene's load, small values put the
    /// geometrically exact engines in the regime of the small-strain exact solve.
    pub load_scale: f64,
}

impl Family {
    /// The finest resolution, where the reference answer is computed.
    pub fn finest(&self) -> &Resolution {
        self.resolutions
            .iter()
            .min_by(|a, b| a.radius_mm.total_cmp(&b.radius_mm))
            .expect("a family has resolutions")
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct CaseSpec {
    pub family: String,
    pub engine: String,
    pub label: String,
    pub radii_mm: Vec<f64>,
    pub settings: BTreeMap<String, String>,
    pub full_model: bool,
    pub mpi_ranks: usize,
    pub time_limit_s: f64,
    /// Resolutions of the family this case is not run on, and why (shown in the report).
    pub left_out: Option<String>,
}

impl CaseSpec {
    /// The case that gives a family its reference answer.
    pub fn is_reference_solver(&self) -> bool {
        crate::engine::capabilities(&self.engine).is_some_and(|c| c.static_solve && !c.external)
            && !self.full_model
            && self.settings.is_empty()
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Suite {
    pub name: String,
    pub description: String,
    pub families: Vec<Family>,
    pub cases: Vec<CaseSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSuite {
    name: Option<String>,
    description: Option<String>,
    time_limit_s: Option<f64>,
    family: Option<Vec<RawFamily>>,
    case: Option<Vec<RawCase>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFamily {
    id: Option<String>,
    description: Option<String>,
    resolutions: Option<Vec<RawResolution>>,
    load_scale: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawResolution {
    radius_mm: Option<f64>,
    scene: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCase {
    family: Option<String>,
    engine: Option<String>,
    label: Option<String>,
    radii_mm: Option<Vec<f64>>,
    settings: Option<BTreeMap<String, toml::Value>>,
    full_model: Option<bool>,
    mpi: Option<i64>,
    time_limit_s: Option<f64>,
    left_out: Option<String>,
}

impl Suite {
    pub fn load(path: &Path) -> Result<Suite> {
        crate::scene::read_beside(path, Suite::from_toml)
    }

    /// Parses a suite; scene paths are resolved against `dir` and must exist.
    pub fn from_toml(text: &str, file: &str, dir: &Path) -> Result<Suite> {
        let raw: RawSuite = toml::from_str(text).map_err(|e| toml_error(file, text, e))?;
        let c = Check { file };
        let default_limit = match raw.time_limit_s {
            Some(t) => c.positive(t, "time_limit_s", 86400.0, "s")?,
            None => 600.0,
        };
        let raw_families = c.required(raw.family, "family", "one or more [[family]] tables")?;
        let mut families: Vec<Family> = Vec::new();
        for (k, rf) in raw_families.into_iter().enumerate() {
            let f = family(&c, k, rf, &families, dir)?;
            families.push(f);
        }
        let raw_cases = c.required(raw.case, "case", "one or more [[case]] tables")?;
        let cases = raw_cases
            .into_iter()
            .enumerate()
            .map(|(k, rc)| case(&c, k, rc, &families, default_limit))
            .collect::<Result<Vec<_>>>()?;
        check_references(&c, &families, &cases)?;
        let name = raw.name.unwrap_or_else(|| {
            Path::new(file)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "suite".into())
        });
        Ok(Suite {
            name,
            description: raw.description.unwrap_or_default(),
            families,
            cases,
        })
    }
}

/// `[[family]]` number `k`, checked against the families before it (`earlier`).
fn family(c: &Check, k: usize, rf: RawFamily, earlier: &[Family], dir: &Path) -> Result<Family> {
    let at = |f: &str| format!("family[{k}].{f}");
    let id = c.required(rf.id, &at("id"), "a name")?;
    // The id names files (speed_error_<id>.svg, the case directories).
    if crate::names::path_component(&id) != id {
        return Err(c.err(
            &at("id"),
            format!(
                "{id:?} cannot name a file (accepted: ASCII letters, digits, -, _ and ., \
                 not starting with a dot)"
            ),
        ));
    }
    if earlier.iter().any(|f| f.id == id) {
        return Err(c.err(
            &at("id"),
            format!("\"{id}\" is used twice (accepted: unique ids)"),
        ));
    }
    let raw_res = c.required(
        rf.resolutions,
        &at("resolutions"),
        "a list of { radius_mm, scene }",
    )?;
    if raw_res.is_empty() {
        return Err(c.err(&at("resolutions"), "empty (accepted: at least one)"));
    }
    let mut resolutions = Vec::new();
    for (r, rr) in raw_res.into_iter().enumerate() {
        let f = |x: &str| at(&format!("resolutions[{r}].{x}"));
        let radius_mm = c.positive(
            c.required(rr.radius_mm, &f("radius_mm"), "a ball radius in mm")?,
            &f("radius_mm"),
            1e3,
            "mm",
        )?;
        let scene_rel = c.required(rr.scene, &f("scene"), "a scene path relative to the suite")?;
        let scene = dir.join(&scene_rel);
        if !scene.is_file() {
            return Err(c.err(&f("scene"), format!("{} does not exist", scene.display())));
        }
        resolutions.push(Resolution { radius_mm, scene });
    }
    resolutions.sort_by(|a, b| b.radius_mm.total_cmp(&a.radius_mm));
    let load_scale = match rf.load_scale {
        Some(v) => c.positive(v, &at("load_scale"), 1e3, "(factor on the scene's load)")?,
        None => 1.0,
    };
    Ok(Family {
        id,
        description: rf.description.unwrap_or_default(),
        resolutions,
        load_scale,
    })
}

/// `[[case]]` number `k`, whose family must be one of `families`.
fn case(
    c: &Check,
    k: usize,
    rc: RawCase,
    families: &[Family],
    default_limit: f64,
) -> Result<CaseSpec> {
    let at = |f: &str| format!("case[{k}].{f}");
    let family = c.required(rc.family, &at("family"), "the id of a [[family]]")?;
    let fam = families.iter().find(|f| f.id == family).ok_or_else(|| {
        c.err(
            &at("family"),
            format!(
                "unknown family \"{family}\" (accepted: {})",
                families
                    .iter()
                    .map(|f| f.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
    })?;
    let engine = c.required(rc.engine, &at("engine"), &SUITE_ENGINES.join(", "))?;
    if !SUITE_ENGINES.contains(&engine.as_str()) {
        return Err(c.err(
            &at("engine"),
            format!(
                "unknown engine \"{engine}\" (accepted: {})",
                SUITE_ENGINES.join(", ")
            ),
        ));
    }
    let radii_mm = radii(c, &at("radii_mm"), rc.radii_mm, fam)?;
    let settings: BTreeMap<String, String> = rc
        .settings
        .unwrap_or_default()
        .into_iter()
        .map(|(k, v)| {
            let text = match v {
                toml::Value::String(s) => s,
                other => other.to_string(),
            };
            (k, text)
        })
        .collect();
    let mpi_ranks = match rc.mpi {
        None => 1,
        Some(n) if (1..=64).contains(&n) => n as usize,
        Some(n) => {
            return Err(c.err(
                &at("mpi"),
                format!("{n} is out of range (accepted: 1 <= mpi <= 64)"),
            ))
        }
    };
    let time_limit_s = match rc.time_limit_s {
        Some(t) => c.positive(t, &at("time_limit_s"), 86400.0, "s")?,
        None => default_limit,
    };
    let label = rc.label.unwrap_or_else(|| {
        settings
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    });
    Ok(CaseSpec {
        family,
        engine,
        label,
        radii_mm,
        settings,
        full_model: rc.full_model.unwrap_or(false),
        mpi_ranks,
        time_limit_s,
        left_out: rc.left_out,
    })
}

/// A case's `radii_mm` (`field`): each one of `fam`'s resolutions; all of them when not given.
fn radii(c: &Check, field: &str, given: Option<Vec<f64>>, fam: &Family) -> Result<Vec<f64>> {
    let radii_mm = match given {
        Some(r) => r,
        None => fam.resolutions.iter().map(|r| r.radius_mm).collect(),
    };
    for r in &radii_mm {
        if !fam.resolutions.iter().any(|x| x.radius_mm == *r) {
            return Err(c.err(
                field,
                format!(
                    "{r} mm is not a resolution of family \"{}\" (accepted: {})",
                    fam.id,
                    fam.resolutions
                        .iter()
                        .map(|x| x.radius_mm.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
    }
    if radii_mm.is_empty() {
        return Err(c.err(field, "empty (accepted: at least one radius)"));
    }
    Ok(radii_mm)
}

/// Every family needs a case that gives its reference answer at its finest resolution.
fn check_references(c: &Check, families: &[Family], cases: &[CaseSpec]) -> Result<()> {
    for f in families {
        let finest = f.finest().radius_mm;
        if !cases.iter().any(|cs| {
            cs.family == f.id && cs.is_reference_solver() && cs.radii_mm.contains(&finest)
        }) {
            return Err(c.err(
                "case",
                format!(
                    "family \"{}\" has no reference: add a case with engine = \"native-implicit\" (no \
                     settings, full_model = false) that runs radius_mm = {finest}",
                    f.id
                ),
            ));
        }
    }
    Ok(())
}
