//! Which exact answer each engine of a case is held to: the native static solve of its own
//! kinematics and, on the parallel bond at full load, of its own law (`ParallelLaw`), chosen from
//! the registry's capabilities. A case runs the references its engines need even where it does
//! not name them.
//!
//! In the linear regime every engine is held to the exact small-strain solve. At full load a
//! geometrically exact engine is held to the native static solve of the same kinematics that runs
//! its parallel-bond law: native-newton for the total law, native-incremental for the incremental
//! law (the quasi-static path). The central lattice is hyperelastic: every code runs the same law
//! there, and native-newton is every engine's reference. An engine whose law has no native
//! solve yet is held to the total law's, and its rows say so. Pairs that are not held (engines of
//! different laws, the references against each other, two engines of the same reference) are
//! shown as information: the law gaps.

use super::case::{Case, Regime};
use crate::engine::{self, Capabilities};
use crate::model::BondModel;
use crate::result::{Kinematics, ParallelLaw};

/// The engine a case holds `engine` to, and whether that reference runs the engine's own law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reference {
    pub engine: &'static str,
    /// False when the engine's law has no native solve and it is held to the total law's.
    pub own_law: bool,
}

/// The law an engine's full-load answer is the static answer of on `bond_model` (None: the
/// central lattice, where every code runs one law, or a small-strain engine).
pub fn law_of(caps: &Capabilities, bond_model: BondModel) -> Option<ParallelLaw> {
    match bond_model {
        BondModel::ParallelBond => caps.parallel_law,
        BondModel::Central => None,
    }
}

/// The native static solve of `kinematics` that runs `law` (any, for None).
fn native_static(
    kinematics: Kinematics,
    law: Option<ParallelLaw>,
) -> Option<&'static Capabilities> {
    engine::ENGINES.iter().copied().find(|c| {
        c.static_solve
            && !c.external
            && c.kinematics == kinematics
            && (law.is_none() || c.parallel_law == law)
    })
}

/// The reference `engine` is held to on `case` (None: it is a reference itself here, or it is a
/// small-strain engine at full load, held to nothing).
pub fn reference_of(case: &Case, bond_model: BondModel, engine: &str) -> Option<Reference> {
    let caps = engine::capabilities(engine)?;
    let reference = match case.regime {
        Regime::Linear => Reference {
            engine: engine::small_strain_reference().name,
            own_law: true,
        },
        Regime::Full => {
            if caps.kinematics != Kinematics::GeometricallyExact {
                return None;
            }
            let law = law_of(caps, bond_model);
            match native_static(Kinematics::GeometricallyExact, law) {
                Some(r) => Reference {
                    engine: r.name,
                    own_law: true,
                },
                None => Reference {
                    engine: native_static(
                        Kinematics::GeometricallyExact,
                        Some(ParallelLaw::Total),
                    )?
                    .name,
                    own_law: false,
                },
            }
        }
    };
    (reference.engine != engine).then_some(reference)
}

/// Whether `engine` steps a path-dependent law on `case` (the incremental parallel bond at full
/// load, by time stepping): its answer is that of its own loading path, which its tolerance's
/// path term covers (`tolerance`).
pub fn steps_a_path(case: &Case, bond_model: BondModel, engine: &str) -> bool {
    case.regime == Regime::Full
        && engine::capabilities(engine).is_some_and(|c| {
            !c.static_solve && law_of(c, bond_model) == Some(ParallelLaw::Incremental)
        })
}

/// The total law's static solve: the path-independent answer the path term is measured from.
pub fn path_free_reference() -> Option<&'static str> {
    native_static(Kinematics::GeometricallyExact, Some(ParallelLaw::Total)).map(|c| c.name)
}

/// Every engine a case runs: its own, then the references they need that it does not name (and
/// does not mark not applicable): each engine's reference, and the total law's solve where an
/// engine steps a path-dependent law.
pub fn engines_to_run(case: &Case, bond_model: BondModel) -> Vec<String> {
    let mut out = case.engines.clone();
    let add = |name: &str, out: &mut Vec<String>| {
        if !out.iter().any(|x| x == name) && !case.not_applicable.contains_key(name) {
            out.push(name.to_string());
        }
    };
    for e in &case.engines {
        if let Some(r) = reference_of(case, bond_model, e) {
            add(r.engine, &mut out);
        }
        if steps_a_path(case, bond_model, e) {
            if let Some(t) = path_free_reference() {
                add(t, &mut out);
            }
        }
    }
    out
}

/// The engines `engines_to_run` adds to the case's own.
pub fn added_references(case: &Case, bond_model: BondModel) -> Vec<String> {
    engines_to_run(case, bond_model)
        .into_iter()
        .filter(|e| !case.engines.contains(e))
        .collect()
}

/// The pairs held to a tolerance, (engine, its reference), and the pairs only shown.
pub type Pairs = (Vec<(String, Reference)>, Vec<(String, String)>);

/// The pairs of `case` (`Pairs`).
pub fn pairs(case: &Case, bond_model: BondModel) -> Pairs {
    let engines = engines_to_run(case, bond_model);
    let held: Vec<(String, Reference)> = engines
        .iter()
        .filter_map(|e| reference_of(case, bond_model, e).map(|r| (e.clone(), r)))
        .collect();
    let mut shown = Vec::new();
    if case.regime == Regime::Full {
        let exact: Vec<&String> = engines
            .iter()
            .filter(|e| {
                engine::capabilities(e).map(|c| c.kinematics)
                    == Some(Kinematics::GeometricallyExact)
            })
            .collect();
        for (k, a) in exact.iter().enumerate() {
            for b in &exact[k + 1..] {
                let is_held = held.iter().any(|(e, r)| {
                    (e == *a && r.engine == b.as_str()) || (e == *b && r.engine == a.as_str())
                });
                if !is_held {
                    shown.push(((*a).clone(), (*b).clone()));
                }
            }
        }
    }
    (held, shown)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn case(regime: Regime, engines: &[&str]) -> Case {
        Case {
            id: "t".into(),
            scene: "x.toml".into(),
            engines: engines.iter().map(|e| e.to_string()).collect(),
            regime,
            load_scale: 1.0,
            tolerance: BTreeMap::new(),
            theory: BTreeMap::new(),
            not_applicable: BTreeMap::new(),
            settings: BTreeMap::new(),
            time_limit_s: 10.0,
            full_model: false,
            warm_from: None,
        }
    }

    #[test]
    fn each_engine_is_held_to_the_reference_of_its_own_law() {
        let c = case(
            Regime::Full,
            &["native-explicit", "yade", "esys", "native-newton"],
        );
        let pb = BondModel::ParallelBond;
        let of = |e: &str| reference_of(&c, pb, e);
        // The incremental law's engines to its quasi-static path.
        assert_eq!(of("native-explicit").unwrap().engine, "native-incremental");
        assert_eq!(of("yade").unwrap().engine, "native-incremental");
        // ESyS to the static answer of its rotational bond.
        assert_eq!(of("esys").unwrap().engine, "native-esys-law");
        // A reference is held to nothing.
        assert_eq!(of("native-newton"), None);
        // The run adds the references the case did not name.
        assert_eq!(
            added_references(&c, pb),
            vec![
                "native-incremental".to_string(),
                "native-esys-law".to_string()
            ]
        );
        let without_newton = case(Regime::Full, &["yade"]);
        // ... and the total law's solve, whose gap to the quasi-static path sizes the path term.
        assert_eq!(
            added_references(&without_newton, pb),
            vec![
                "native-incremental".to_string(),
                "native-newton".to_string()
            ]
        );
        // On the central lattice every engine is held to native-newton, nothing is added.
        let cb = BondModel::Central;
        assert_eq!(
            reference_of(&c, cb, "yade").unwrap().engine,
            "native-newton"
        );
        assert!(added_references(&c, cb).is_empty());
        // The linear regime holds every engine to the exact small-strain solve.
        let l = case(Regime::Linear, &["native-implicit", "yade"]);
        assert_eq!(
            reference_of(&l, pb, "yade").unwrap().engine,
            "native-implicit"
        );
        assert_eq!(reference_of(&l, pb, "native-implicit"), None);
    }

    #[test]
    fn pairs_of_different_laws_are_shown_not_held() {
        let c = case(Regime::Full, &["native-newton", "native-explicit", "yade"]);
        let (held, shown) = pairs(&c, BondModel::ParallelBond);
        let held: Vec<(&str, &str)> = held.iter().map(|(e, r)| (e.as_str(), r.engine)).collect();
        assert_eq!(
            held,
            vec![
                ("native-explicit", "native-incremental"),
                ("yade", "native-incremental")
            ]
        );
        // newton-explicit, newton-yade, newton-incremental (the law gap), explicit-yade.
        assert_eq!(shown.len(), 4, "{shown:?}");
    }
}
