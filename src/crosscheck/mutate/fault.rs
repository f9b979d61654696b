//! The faults a mutation run plants: what a user names (`FaultSpec`, sizes possibly in units of
//! the untouched run's thresholds) and what one engine's wrapper plants (`Fault`, every size a
//! relative error).

use crate::measure::power::Term;
use serde::{Deserialize, Serialize};

/// The size of a stiffness or load fault as given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Size {
    /// A relative error: the term x (1 + e).
    Relative(f64),
    /// A multiple of the engine's threshold for the term (`crosscheck::power`), the smallest over
    /// the suite's cases, from the untouched run.
    Thresholds(f64),
}

/// A fault as the user names it (`--faults`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FaultSpec {
    /// The untouched run, through the same wrappers.
    None,
    /// Each listed stiffness family the case's model has, x (1 + size).
    Stiffness { terms: Vec<Term>, size: Size },
    /// The load x (1 + size).
    Load { size: Size },
    /// The most strained bond's stiffness set to zero (`beam::BondTarget::Strained`).
    RemoveBond,
    /// A bond's stiffness halved: the most strained one, or (`across`) one along the width.
    HalveBond { across: bool },
    /// One support ball's vertical fixity dropped.
    FreeSupport,
    /// The returned displacements x (1 + relative).
    Displacements { relative: f64 },
    /// The code's stopping rule loosened until it stops at once, claiming convergence.
    EarlyStop,
    /// One interior ball's initial position moved by 1e-3 of the bond length.
    MoveBall,
}

/// A fault as one engine's wrapper plants it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Fault {
    None,
    /// (term, relative error) per family; the wrapper plants those the model has.
    Stiffness {
        terms: Vec<(Term, f64)>,
    },
    Load {
        relative: f64,
    },
    RemoveBond,
    HalveBond {
        across: bool,
    },
    FreeSupport,
    Displacements {
        relative: f64,
    },
    EarlyStop,
    MoveBall,
}

/// The faults of issue 27, in the order of the table: the untouched run, each fault the suite
/// must catch, the ones that cannot change the answer, and the checks of the stated thresholds.
pub const DEFAULT_FAULTS: &[&str] = &[
    "none",
    "stiffness:normal+axis:1e-4",
    "load:1e-4",
    "remove-bond",
    "halve-bond",
    "stiffness:bending+shear:1e-2",
    "free-support",
    "displacements:1e-5",
    "early-stop",
    "move-ball",
    "halve-bond:across",
    "stiffness:twisting:1",
    "stiffness:normal+axis:2thr",
    "stiffness:normal+axis:0.1thr",
    "load:2thr",
    "load:0.1thr",
];

/// A positive relative size, or a positive multiple of the threshold (`2thr`).
fn parse_size(text: &str, spec: &str) -> Result<Size, String> {
    let bad = || {
        format!(
            "fault \"{spec}\": size \"{text}\" (accepted: a relative error 0 < e <= 10, e.g. \
             1e-4, or a multiple of the threshold 0 < k <= 1e6, e.g. 2thr)"
        )
    };
    let (number, thr) = match text.strip_suffix("thr") {
        Some(n) => (n, true),
        None => (text, false),
    };
    let v: f64 = number.parse().map_err(|_| bad())?;
    let max = if thr { 1e6 } else { 10.0 };
    if !(v.is_finite() && v > 0.0 && v <= max) {
        return Err(bad());
    }
    Ok(if thr {
        Size::Thresholds(v)
    } else {
        Size::Relative(v)
    })
}

impl FaultSpec {
    /// Parses `none`, `stiffness:TERM[+TERM..]:SIZE`, `load:SIZE`, `remove-bond`,
    /// `halve-bond[:across]`, `free-support`, `displacements:E`, `early-stop`, `move-ball`.
    pub fn parse(spec: &str) -> Result<FaultSpec, String> {
        let parts: Vec<&str> = spec.trim().split(':').collect();
        let families = Term::ALL
            .iter()
            .filter(|t| **t != Term::Load)
            .map(|t| t.key())
            .collect::<Vec<_>>()
            .join(", ");
        let f = match parts.as_slice() {
            ["none"] => FaultSpec::None,
            ["stiffness", terms, size] => {
                let terms = terms
                    .split('+')
                    .map(|t| match Term::parse(t) {
                        Some(Term::Load) | None => Err(format!(
                            "fault \"{spec}\": \"{t}\" is not a stiffness family (accepted: \
                             {families}, joined by +)"
                        )),
                        Some(term) => Ok(term),
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                FaultSpec::Stiffness {
                    terms,
                    size: parse_size(size, spec)?,
                }
            }
            ["load", size] => FaultSpec::Load {
                size: parse_size(size, spec)?,
            },
            ["remove-bond"] => FaultSpec::RemoveBond,
            ["halve-bond"] => FaultSpec::HalveBond { across: false },
            ["halve-bond", "across"] => FaultSpec::HalveBond { across: true },
            ["free-support"] => FaultSpec::FreeSupport,
            ["displacements", e] => match parse_size(e, spec)? {
                Size::Relative(relative) => FaultSpec::Displacements { relative },
                Size::Thresholds(_) => {
                    return Err(format!(
                        "fault \"{spec}\": displacements take a relative size (e.g. 1e-5)"
                    ))
                }
            },
            ["early-stop"] => FaultSpec::EarlyStop,
            ["move-ball"] => FaultSpec::MoveBall,
            _ => {
                return Err(format!(
                    "unknown fault \"{spec}\" (accepted: none, stiffness:FAMILY[+FAMILY]:SIZE \
                     with FAMILY one of {families}, load:SIZE, remove-bond, halve-bond, \
                     halve-bond:across, free-support, displacements:E, early-stop, move-ball; \
                     SIZE a relative error such as 1e-4 or a multiple of the threshold such as \
                     2thr)"
                ))
            }
        };
        Ok(f)
    }

    /// The fault with its sizes made relative; `threshold(term)` is the engine's threshold
    /// (None: the suite cannot see the term on that engine, and it is left out). None when
    /// nothing is left to plant.
    pub fn resolve(&self, threshold: impl Fn(Term) -> Option<f64>) -> Option<Fault> {
        let size = |s: Size, t: Term| match s {
            Size::Relative(e) => Some(e),
            Size::Thresholds(k) => threshold(t).map(|x| k * x),
        };
        Some(match self {
            FaultSpec::None => Fault::None,
            FaultSpec::Stiffness { terms, size: s } => {
                let terms: Vec<(Term, f64)> = terms
                    .iter()
                    .filter_map(|&t| size(*s, t).map(|e| (t, e)))
                    .collect();
                if terms.is_empty() {
                    return None;
                }
                Fault::Stiffness { terms }
            }
            FaultSpec::Load { size: s } => Fault::Load {
                relative: size(*s, Term::Load)?,
            },
            FaultSpec::RemoveBond => Fault::RemoveBond,
            FaultSpec::HalveBond { across } => Fault::HalveBond { across: *across },
            FaultSpec::FreeSupport => Fault::FreeSupport,
            FaultSpec::Displacements { relative } => Fault::Displacements {
                relative: *relative,
            },
            FaultSpec::EarlyStop => Fault::EarlyStop,
            FaultSpec::MoveBall => Fault::MoveBall,
        })
    }

    /// Whether a size is given in thresholds (the untouched run must come first).
    pub fn needs_thresholds(&self) -> bool {
        matches!(
            self,
            FaultSpec::Stiffness {
                size: Size::Thresholds(_),
                ..
            } | FaultSpec::Load {
                size: Size::Thresholds(_)
            }
        )
    }
}

impl Fault {
    /// What the wrapper does, in words.
    pub fn describe(&self) -> String {
        match self {
            Fault::None => "untouched (the wrapper runs the code as it is)".into(),
            Fault::Stiffness { terms } => terms
                .iter()
                .map(|(t, e)| format!("{} x (1 + {e:.2e})", t.describe()))
                .collect::<Vec<_>>()
                .join(", "),
            Fault::Load { relative } => format!("load x (1 + {relative:.2e})"),
            Fault::RemoveBond => "the most strained bond removed (stiffness 0)".into(),
            Fault::HalveBond { across: false } => {
                "the most strained bond's stiffness halved".into()
            }
            Fault::HalveBond { across: true } => {
                "a bottom bond along the width at midspan: stiffness halved".into()
            }
            Fault::FreeSupport => "one support ball's vertical fixity dropped".into(),
            Fault::Displacements { relative } => {
                format!("returned displacements x (1 + {relative:.2e})")
            }
            Fault::EarlyStop => {
                "stopping rule loosened: stops at its first checks, claims convergence".into()
            }
            Fault::MoveBall => "one interior ball's initial position moved by 1e-3 d".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_default_fault_parses_and_bad_ones_name_what_is_accepted() {
        for f in DEFAULT_FAULTS {
            FaultSpec::parse(f).unwrap_or_else(|e| panic!("{f}: {e}"));
        }
        assert_eq!(
            FaultSpec::parse("stiffness:bending+shear:1e-2").unwrap(),
            FaultSpec::Stiffness {
                terms: vec![Term::Bending, Term::Shear],
                size: Size::Relative(1e-2)
            }
        );
        for (bad, says) in [
            ("stiffness:load:1e-4", "not a stiffness family"),
            ("load:-1", "accepted: a relative error"),
            ("load:0", "accepted: a relative error"),
            ("load:2xthr", "accepted: a relative error"),
            ("displacements:2thr", "relative size"),
            ("explode", "unknown fault"),
        ] {
            let e = FaultSpec::parse(bad).unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn threshold_sizes_resolve_per_term_and_unseen_terms_are_left_out() {
        let f = FaultSpec::parse("stiffness:normal+axis:2thr").unwrap();
        let r = f.resolve(|t| (t == Term::Axis).then_some(3e-7));
        assert_eq!(
            r,
            Some(Fault::Stiffness {
                terms: vec![(Term::Axis, 6e-7)]
            })
        );
        assert_eq!(f.resolve(|_| None), None);
    }
}
