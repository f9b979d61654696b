//! A cross-check suite (TOML): scenes x engines x measures x tolerances, with the load regime of
//! each comparison.
//!
//! ```toml
//! name = "quick"
//! [[case]]
//! id = "small_parallel_linear"
//! scene = "scenes/small_parallel.toml"      # relative to the suite file
//! engines = ["native-implicit", "native-explicit", "yade"]
//! regime = "linear"                         # every engine against the exact solve
//! load_scale = 1e-3                         # linear regime only
//! tolerance = { deflection = 1e-5, sigma11_bottom = 1e-5 }
//! theory = { eq8_discrete = 0.05, timoshenko_discrete = 0.05 }   # optional PASS/FAIL on theory
//! not_applicable = { liggghts = "LIGGGHTS 3.8.0 has no rotational bond" }
//! full_model = true                        # no plane-problem row for the explicit engines
//! warm_from = "native-newton"               # total laws start at its answer (crosscheck::warm)
//! [case.settings.native-explicit]
//! tolerance = "1e-10"
//! ```

pub use super::case::{Case, Regime, TheoryCheck};
use crate::error::{Error, Result};
use crate::measure::Measure;
use crate::scene::{toml_error, Check};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Engines a suite may name: the engine registry's.
pub const SUITE_ENGINES: &[&str] = &crate::engine::ENGINE_NAMES;

/// Measures a tolerance may name.
pub const MEASURES: [Measure; 4] = Measure::ALL;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Suite {
    pub name: String,
    pub description: String,
    pub cases: Vec<Case>,
    /// FNV-1a hash of the suite file's text: shard reports of one suite carry the same one.
    #[serde(default)]
    pub hash: String,
}

/// FNV-1a (64 bit) of `text`, as 16 hex digits: a fingerprint that shard reports compare.
pub fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Why `case` would compare nothing (None: it compares something). The pairs are those of
/// `reference::pairs` on the scene's bond model: each engine against the exact answer of its own
/// law and kinematics (references the case does not name are run too), so a case compares
/// something when one of its engines is not itself a reference, or when it holds theory rows.
fn compares_nothing(case: &Case, bond_model: crate::model::BondModel) -> Option<(String, String)> {
    let (held, _) = super::reference::pairs(case, bond_model);
    let typed = !case.tolerance.is_empty();
    let theory = !case.theory.is_empty();
    match (held.is_empty(), typed, theory) {
        (true, true, _) => Some((
            "tolerance".into(),
            match case.regime {
                Regime::Linear => "a tolerance holds an engine to the exact small-strain solve, and this case has no engine but native-implicit (accepted: at least one other engine)".into(),
                Regime::Full => "a tolerance holds an engine to the exact answer of its law, and every engine of this case is such an answer itself (accepted: at least one engine that steps the beam: native-explicit, yade, liggghts, lammps, esys)".into(),
            },
        )),
        (true, false, false) => Some((
            "engines".into(),
            "the case holds nothing to a tolerance, so it could never fail (accepted: an engine \
             other than the exact solves, or a `theory` tolerance)"
                .into(),
        )),
        _ => None,
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSuite {
    name: Option<String>,
    description: Option<String>,
    case: Option<Vec<RawCase>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCase {
    id: Option<String>,
    scene: Option<String>,
    engines: Option<Vec<String>>,
    regime: Option<String>,
    load_scale: Option<f64>,
    tolerance: Option<BTreeMap<String, f64>>,
    theory: Option<BTreeMap<String, f64>>,
    not_applicable: Option<BTreeMap<String, String>>,
    settings: Option<BTreeMap<String, BTreeMap<String, toml::Value>>>,
    time_limit_s: Option<f64>,
    full_model: Option<bool>,
    warm_from: Option<String>,
}

impl Suite {
    pub fn load(path: &Path) -> Result<Suite> {
        crate::scene::read_beside(path, Suite::from_toml)
    }

    /// The suite with only the cases named (all of them when none is: `--case`), in the
    /// suite's order, its description saying so; an id the suite does not have is refused
    /// with the ones it has.
    pub fn only(mut self, ids: &[String]) -> Result<Suite> {
        if ids.is_empty() {
            return Ok(self);
        }
        let known: Vec<&str> = self.cases.iter().map(|c| c.id.as_str()).collect();
        if let Some(bad) = ids.iter().find(|id| !known.contains(&id.as_str())) {
            return Err(Error::input(
                "--case",
                "case",
                format!(
                    "\"{bad}\" is not a case of suite {} (accepted: {})",
                    self.name,
                    known.join(", ")
                ),
            ));
        }
        self.cases.retain(|c| ids.contains(&c.id));
        self.description = format!(
            "Only the cases {} of the suite. {}",
            ids.join(", "),
            self.description
        );
        Ok(self)
    }

    /// Parses a suite; scene paths are resolved against `dir` and must exist.
    pub fn from_toml(text: &str, file: &str, dir: &Path) -> Result<Suite> {
        let raw: RawSuite = toml::from_str(text).map_err(|e| toml_error(file, text, e))?;
        let c = Check { file };
        let name = raw.name.unwrap_or_else(|| {
            Path::new(file)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "suite".into())
        });
        let raw_cases = c.required(raw.case, "case", "one or more [[case]] tables")?;
        if raw_cases.is_empty() {
            return Err(c.err("case", "the suite has no [[case]] (accepted: at least one)"));
        }
        let mut cases = Vec::with_capacity(raw_cases.len());
        let mut ids = std::collections::BTreeSet::new();
        for (k, rc) in raw_cases.into_iter().enumerate() {
            cases.push(parse_case(&c, k, rc, dir, &mut ids)?);
        }
        Ok(Suite {
            name,
            description: raw.description.unwrap_or_default(),
            cases,
            hash: fingerprint(text),
        })
    }
}

/// Case `k` of a suite, checked field by field; `ids` holds the ids of the cases before it.
fn parse_case(
    c: &Check,
    k: usize,
    rc: RawCase,
    dir: &Path,
    ids: &mut std::collections::BTreeSet<String>,
) -> Result<Case> {
    let at = |f: &str| format!("case[{k}].{f}");
    let id = c.required(
        rc.id,
        &at("id"),
        "a name of ASCII letters, digits, -, _ and .",
    )?;
    // The id names the case's files: it must be a path component as it stands.
    if crate::names::path_component(&id) != id {
        return Err(c.err(
            &at("id"),
            format!(
                "\"{id}\" cannot name a file (accepted: ASCII letters, digits, -, _ and ., \
                 not starting with a dot)"
            ),
        ));
    }
    if !ids.insert(id.clone()) {
        return Err(c.err(
            &at("id"),
            format!("\"{id}\" is used twice (accepted: unique ids)"),
        ));
    }
    let scene_rel = c.required(
        rc.scene,
        &at("scene"),
        "a scene file path relative to the suite",
    )?;
    let scene = dir.join(&scene_rel);
    if !scene.is_file() {
        return Err(c.err(&at("scene"), format!("{} does not exist", scene.display())));
    }
    let engines = c.required(rc.engines, &at("engines"), "a list of engine names")?;
    if engines.is_empty() {
        return Err(c.err(
            &at("engines"),
            format!("empty (accepted: {})", SUITE_ENGINES.join(", ")),
        ));
    }
    let mut seen = std::collections::BTreeSet::new();
    if let Some(dup) = engines.iter().find(|e| !seen.insert(e.as_str())) {
        return Err(c.err(
            &at("engines"),
            format!("\"{dup}\" is named twice: an engine compared with itself checks nothing (accepted: each engine once)"),
        ));
    }
    let not_applicable = rc.not_applicable.unwrap_or_default();
    if let Some(both) = engines.iter().find(|e| not_applicable.contains_key(*e)) {
        return Err(c.err(
            &at("not_applicable"),
            format!("\"{both}\" is also in engines (accepted: an engine either runs or is not applicable)"),
        ));
    }
    let listed = engines.iter().map(|e| ("engines", e));
    for (list, e) in listed.chain(not_applicable.keys().map(|e| ("not_applicable", e))) {
        if !SUITE_ENGINES.contains(&e.as_str()) {
            return Err(c.err(
                &at(list),
                format!(
                    "unknown engine \"{e}\" (accepted: {})",
                    SUITE_ENGINES.join(", ")
                ),
            ));
        }
    }
    let regime = match c
        .required(rc.regime, &at("regime"), "\"linear\" or \"full\"")?
        .as_str()
    {
        "linear" => Regime::Linear,
        "full" => Regime::Full,
        other => {
            return Err(c.err(
                &at("regime"),
                format!("\"{other}\" (accepted: \"linear\", \"full\")"),
            ));
        }
    };
    let load_scale = match (regime, rc.load_scale) {
        (Regime::Linear, Some(s)) => {
            c.positive(s, &at("load_scale"), 1.0, "(factor on the scene's load)")?
        }
        (Regime::Linear, None) => {
            return Err(c.err(
                &at("load_scale"),
                "missing for regime = \"linear\" (accepted: 0 < factor <= 1)",
            ))
        }
        (Regime::Full, Some(_)) => {
            return Err(c.err(&at("load_scale"), "applies only to regime = \"linear\""));
        }
        (Regime::Full, None) => 1.0,
    };
    let (tolerance, theory) = tolerances(c, &at, rc.tolerance, rc.theory)?;
    let settings = engine_settings(c, &at, rc.settings)?;
    let time_limit_s = match rc.time_limit_s {
        Some(t) => c.positive(t, &at("time_limit_s"), 86400.0, "s")?,
        None => 1800.0,
    };
    let case = Case {
        id,
        scene,
        engines,
        regime,
        load_scale,
        tolerance,
        theory,
        not_applicable,
        settings,
        time_limit_s,
        full_model: rc.full_model.unwrap_or(false),
        warm_from: rc.warm_from,
    };
    let scene = crate::model::spec::Scene::load(&case.scene)
        .map_err(|e| c.err(&at("scene"), e.to_string()))?;
    let bond_model = match scene.bond {
        crate::model::spec::BondSpec::ParallelBond { .. } => crate::model::BondModel::ParallelBond,
        crate::model::spec::BondSpec::Central { .. } => crate::model::BondModel::Central,
    };
    if let Some((field, why)) = compares_nothing(&case, bond_model) {
        return Err(c.err(&at(&field), why));
    }
    if let Some(why) = super::warm::unusable_source(&case, bond_model) {
        return Err(c.err(&at("warm_from"), why));
    }
    Ok(case)
}

/// A case's typed tolerances per measure and per theory comparison, each in its range.
fn tolerances(
    c: &Check,
    at: &dyn Fn(&str) -> String,
    tolerance_raw: Option<BTreeMap<String, f64>>,
    theory_raw: Option<BTreeMap<String, f64>>,
) -> Result<(BTreeMap<Measure, f64>, BTreeMap<TheoryCheck, f64>)> {
    let mut tolerance = BTreeMap::new();
    for (m, t) in tolerance_raw.unwrap_or_default() {
        let field = at(&format!("tolerance.{m}"));
        let measure = Measure::parse(&m).ok_or_else(|| {
            c.err(
                &field,
                format!("unknown measure (accepted: {})", Measure::names()),
            )
        })?;
        tolerance.insert(measure, c.positive(t, &field, 1.0, "(relative)")?);
    }
    let mut theory = BTreeMap::new();
    for (m, t) in theory_raw.unwrap_or_default() {
        let field = at(&format!("theory.{m}"));
        let check = TheoryCheck::parse(&m).ok_or_else(|| {
            c.err(
                &field,
                format!(
                    "unknown comparison (accepted: {})",
                    TheoryCheck::ALL.map(TheoryCheck::name).join(", ")
                ),
            )
        })?;
        theory.insert(check, c.positive(t, &field, 10.0, "(relative)")?);
    }
    Ok((tolerance, theory))
}

/// A case's `--set` settings per engine, as text.
fn engine_settings(
    c: &Check,
    at: &dyn Fn(&str) -> String,
    raw: Option<BTreeMap<String, BTreeMap<String, toml::Value>>>,
) -> Result<BTreeMap<String, BTreeMap<String, String>>> {
    let mut settings = BTreeMap::new();
    for (engine, table) in raw.unwrap_or_default() {
        if !SUITE_ENGINES.contains(&engine.as_str()) {
            return Err(c.err(
                &at(&format!("settings.{engine}")),
                format!("unknown engine (accepted: {})", SUITE_ENGINES.join(", ")),
            ));
        }
        let values = table
            .into_iter()
            .map(|(k, v)| {
                let text = match v {
                    toml::Value::String(s) => s,
                    other => other.to_string(),
                };
                (k, text)
            })
            .collect();
        settings.insert(engine, values);
    }
    Ok(settings)
}

/// `I/N` of `--shard`: 1 <= I <= N.
pub fn parse_shard(text: &str) -> Result<(usize, usize)> {
    let bad = || {
        Error::input(
            "--shard",
            "shard",
            format!("\"{text}\" (accepted: I/N with 1 <= I <= N)"),
        )
    };
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("compare")
    }

    const GOOD: &str = r#"
        name = "t"
        [[case]]
        id = "a"
        scene = "scenes/small_central.toml"
        engines = ["native-implicit", "native-explicit"]
        regime = "linear"
        load_scale = 1e-3
        tolerance = { deflection = 1e-5 }
    "#;

    #[test]
    fn every_shipped_suite_loads() {
        // The nightly suite's case ids hold dots (r0.5mm_parallel): ids are checked by the one
        // path-component rule, which keeps them.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("compare");
        for name in ["quick.toml", "paper.toml", "nightly.toml"] {
            let s = Suite::load(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(!s.cases.is_empty(), "{name}");
        }
    }

    #[test]
    fn a_good_suite_parses() {
        let s = Suite::from_toml(GOOD, "t.toml", &dir()).unwrap();
        assert_eq!(s.cases[0].load_scale, 1e-3);
        assert_eq!(s.cases[0].regime, Regime::Linear);
    }

    #[test]
    fn bad_suites_name_the_field() {
        let cases = [
            (GOOD.replace("load_scale = 1e-3", ""), "case[0].load_scale"),
            (GOOD.replace("\"linear\"", "\"sideways\""), "case[0].regime"),
            (GOOD.replace("native-implicit", "abaqus"), "case[0].engines"),
            (
                GOOD.replace("deflection = 1e-5", "deflexion = 1e-5"),
                "case[0].tolerance.deflexion",
            ),
            (
                GOOD.replace("deflection = 1e-5", "deflection = -1.0"),
                "case[0].tolerance.deflection",
            ),
            (GOOD.replace("small_central", "missing"), "case[0].scene"),
        ];
        for (text, field) in cases {
            let err = Suite::from_toml(&text, "t.toml", &dir()).unwrap_err();
            assert_eq!(err.field(), Some(field), "{err}");
        }
    }

    #[test]
    fn shards() {
        assert_eq!(parse_shard("2/3").unwrap(), (2, 3));
        for bad in ["0/3", "4/3", "x", "1/0"] {
            assert!(parse_shard(bad).is_err());
        }
    }
}
