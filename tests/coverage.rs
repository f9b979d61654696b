//! Every term of the bond laws is seen by a shipped quick case on every outside code that is
//! given it: each term alone, x (1 + 1e-3) in what the code reads (`bbr-dem mutate
//! compare/quick.toml --case ... --faults stiffness:TERM:1e-3`), makes at least one of the
//! named quick cases FAIL on that code, and the untouched runs pass. The terms: the central
//! lattice's axis and diagonal springs; the parallel bond's normal (KN = kn + kbar_n A), shear
//! (KS = ks + kbar_s A), bending (KB) and twisting (KT) springs (Eq. 7; the contact bond's kn
//! and ks are given to every code inside KN and KS). The table of which case sees which term
//! by how much: docs/LOAD_CASES.md, "Which case sees which term".
#![cfg(feature = "crosscheck")]

use std::path::Path;

/// One `mutate` run: the quick cases, the outside codes and the terms planted in them.
struct Group {
    cases: &'static [&'static str],
    engines: &'static [&'static str],
    terms: &'static [&'static str],
}

const GROUPS: &[Group] = &[
    Group {
        cases: &["central_full", "central_full_esys"],
        engines: &["lammps", "liggghts", "yade", "esys"],
        terms: &["axis", "diagonal"],
    },
    Group {
        cases: &["parallel_full"],
        engines: &["yade", "esys"],
        terms: &["normal", "shear", "bending"],
    },
    // Three-point bending twists no bond: the eccentric and torsion beams load KT. ESyS holds no
    // rotation (no torsion beam), and its stop bounds the twist of the 21-ball eccentric beam
    // only to 6e-4: the short eccentric beam is where it sees KT (compare/quick.toml).
    Group {
        cases: &[
            "eccentric_parallel_full",
            "eccentric_short_parallel_full",
            "torsion_parallel_full",
        ],
        engines: &["yade", "esys"],
        terms: &["twisting"],
    },
];

/// The relative size of each planted change.
const SIZE: &str = "1e-3";

#[test]
fn each_term_changed_by_1e_3_fails_a_quick_case_on_every_code_given_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    let mut wrong = Vec::new();
    for (k, g) in GROUPS.iter().enumerate() {
        let out = tmp.path().join(format!("group{k}"));
        let faults: Vec<String> = g
            .terms
            .iter()
            .map(|t| format!("stiffness:{t}:{SIZE}"))
            .collect();
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_bbr-dem"));
        cmd.current_dir(root)
            .args(["mutate", "compare/quick.toml", "--jobs", "2", "--out"])
            .arg(&out)
            .arg("--faults")
            .arg(faults.join(","))
            .arg("--engines")
            .arg(g.engines.join(","));
        for c in g.cases {
            cmd.arg("--case").arg(c);
        }
        let status = cmd.status().unwrap();
        let text = std::fs::read_to_string(out.join("mutations.json")).unwrap();
        let rep: serde_json::Value = serde_json::from_str(&text).unwrap();
        let md = std::fs::read_to_string(out.join("mutations.md")).unwrap();
        let cells = |fault: &str| -> Vec<serde_json::Value> {
            rep["faults"]
                .as_array()
                .and_then(|f| f.iter().find(|f| f["spec"] == fault))
                .and_then(|f| f["cells"].as_array().cloned())
                .unwrap_or_default()
        };
        // The untouched runs pass wherever they ran.
        for c in cells("none") {
            if c["outcome"] != "passed" && c["outcome"] != "not-applicable" {
                wrong.push(format!(
                    "none / {} / {}: {}",
                    c["case"], c["engine"], c["detail"]
                ));
            }
        }
        for (term, fault) in g.terms.iter().zip(&faults) {
            let cells = cells(fault);
            for engine in g.engines {
                let on: Vec<&serde_json::Value> =
                    cells.iter().filter(|c| c["engine"] == *engine).collect();
                if on.iter().any(|c| c["outcome"] == "caught") {
                    continue;
                }
                let seen: Vec<String> = on
                    .iter()
                    .map(|c| format!("{}: {} ({})", c["case"], c["outcome"], c["detail"]))
                    .collect();
                wrong.push(format!(
                    "{term} x (1 + {SIZE}) on {engine}: caught by no case [{}]",
                    seen.join("; ")
                ));
            }
        }
        if !wrong.is_empty() {
            panic!("{}\n\n{md}", wrong.join("\n"));
        }
        assert!(status.success(), "mutate exited {status}:\n{md}");
    }
}
