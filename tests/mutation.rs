//! The mutation suite on every outside engine installed (`bbr-dem mutate compare/mutations.toml`):
//! the untouched runs pass, each fault of issue 27 fails on every engine whose model has the
//! term, the faults that cannot change the answer pass and are named as such, and the stated
//! thresholds hold (twice the threshold fails, a tenth passes). The expectations are written
//! here by hand from the issue, not read from the command's own classification.
#![cfg(feature = "crosscheck")]

use std::path::Path;

/// What must happen to a fault on (case, engine), by hand.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Want {
    /// FAIL.
    Caught,
    /// PASS.
    Passed,
    /// PASS, and named as a fault that cannot change the answer.
    Invisible,
    /// Not planted: the case's model or the engine's files have no such term or target.
    NotApplicable,
    /// Either verdict, as long as the command counts it right.
    Either,
}

const CENTRAL: &[&str] = &["lammps", "liggghts", "yade", "esys"];
const PARALLEL: &[&str] = &["yade", "esys"];

/// What must happen on an engine, by its name.
type WantOn = fn(&str) -> Want;

/// (fault, on the central case, on the parallel case (the plane problem's row)); the lammps
/// and liggghts columns of the parallel case are not applicable throughout (no rotational bond).
fn expectations() -> Vec<(&'static str, WantOn, WantOn)> {
    use Want::*;
    vec![
        ("none", |_| Passed, |_| Passed),
        ("stiffness:normal+axis:1e-4", |_| Caught, |_| Caught),
        ("load:1e-4", |_| Caught, |_| Caught),
        // One bond in the plane problem's row stands for a row of them: not planted there.
        ("remove-bond", |_| Caught, |_| NotApplicable),
        ("halve-bond", |_| Caught, |_| NotApplicable),
        (
            "stiffness:bending+shear:1e-2",
            |_| NotApplicable,
            |_| Caught,
        ),
        ("free-support", |_| Caught, |_| NotApplicable),
        ("displacements:1e-5", |_| Caught, |_| Caught),
        ("early-stop", |_| Caught, |_| Caught),
        // LAMMPS and LIGGGHTS take rest lengths from bond types; YADE and ESyS from positions.
        (
            "move-ball",
            |e| match e {
                "lammps" | "liggghts" => Invisible,
                _ => NotApplicable,
            },
            |_| NotApplicable,
        ),
        // The central lattice's width bonds carry its Poisson effect; the row has none.
        ("halve-bond:across", |_| Either, |_| NotApplicable),
        // No load of a beam uniform across its width twists a bond.
        ("stiffness:twisting:1", |_| NotApplicable, |_| Invisible),
        ("stiffness:normal+axis:0.1thr", |_| Passed, |_| Passed),
        // ESyS's load wall is checked to 1e-8 of the load (engine::esys::LOAD_TOLERANCE), far
        // tighter than any measure: a tenth of the load threshold (1e-7) is refused there.
        (
            "load:0.1thr",
            |e| if e == "esys" { Caught } else { Passed },
            |e| if e == "esys" { Caught } else { Passed },
        ),
    ]
}

fn installed(engine: &str) -> bool {
    let on_path = |name: &str| {
        std::env::var_os("PATH")
            .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(name).is_file()))
    };
    match engine {
        "lammps" => on_path("lmp"),
        "liggghts" => on_path("liggghts"),
        "yade" => Path::new("/usr/lib/x86_64-linux-gnu/yade-double/py/yade").is_dir(),
        "esys" => on_path("esysparticle") && on_path("mpirun"),
        _ => false,
    }
}

#[test]
fn every_fault_is_caught_where_it_must_be_and_the_untouched_runs_pass() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let engines: Vec<&str> = CENTRAL.iter().copied().filter(|e| installed(e)).collect();
    assert!(!engines.is_empty(), "no outside engine installed");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mutate");
    let mut faults: Vec<&str> = expectations().iter().map(|e| e.0).collect();
    faults.extend(["stiffness:normal+axis:2thr", "load:2thr"]);
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .current_dir(root)
        .args(["mutate", "compare/mutations.toml", "--jobs", "2", "--out"])
        .arg(&out)
        .arg("--faults")
        .arg(faults.join(","))
        .arg("--engines")
        .arg(engines.join(","))
        .status()
        .unwrap();
    let text = std::fs::read_to_string(out.join("mutations.json")).unwrap();
    let rep: serde_json::Value = serde_json::from_str(&text).unwrap();
    let md = std::fs::read_to_string(out.join("mutations.md")).unwrap();
    let cell = |fault: &str, case: &str, engine: &str| -> Option<serde_json::Value> {
        rep["faults"]
            .as_array()?
            .iter()
            .find(|f| f["spec"] == fault)?["cells"]
            .as_array()?
            .iter()
            .find(|c| c["case"] == case && c["engine"] == engine)
            .cloned()
    };
    let mut wrong = Vec::new();
    for (fault, central, parallel) in expectations() {
        for (case, want, on) in [
            ("central", central, CENTRAL),
            ("parallel", parallel, PARALLEL),
        ] {
            for engine in on.iter().filter(|e| engines.contains(e)) {
                let Some(c) = cell(fault, case, engine) else {
                    wrong.push(format!("{fault} / {case} / {engine}: no cell"));
                    continue;
                };
                let outcome = c["outcome"].as_str().unwrap_or("");
                let ok = match want(engine) {
                    Want::Caught => outcome == "caught",
                    Want::Passed => outcome == "passed",
                    Want::Invisible => outcome == "passed" && c["expected"] == "cannot-change",
                    Want::NotApplicable => outcome == "not-applicable",
                    Want::Either => outcome == "caught" || outcome == "passed",
                };
                if !ok {
                    wrong.push(format!(
                        "{fault} / {case} / {engine}: wanted {:?}, got {outcome} ({})",
                        want(engine),
                        c["detail"]
                    ));
                }
            }
        }
    }
    // Twice the threshold: the case whose threshold it is (the smallest) fails, on every engine.
    for fault in ["stiffness:normal+axis:2thr", "load:2thr"] {
        for engine in &engines {
            let caught = ["central", "parallel"]
                .iter()
                .any(|case| cell(fault, case, engine).is_some_and(|c| c["outcome"] == "caught"));
            if !caught {
                wrong.push(format!("{fault} / {engine}: caught in no case"));
            }
        }
    }
    assert!(wrong.is_empty(), "{}\n\n{md}", wrong.join("\n"));
    assert!(status.success(), "mutate exited {status}:\n{md}");
    assert_eq!(rep["passed"], true);
    // The table names what the suite cannot see.
    assert!(md.contains("## What the suite cannot see"), "{md}");
    assert!(md.contains("twisting stiffness KT"), "{md}");
}
