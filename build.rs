//! Generates one test per (case, engine) of compare/quick.toml for
//! `cargo test --features crosscheck` (tests/crosscheck.rs includes the file), so that a failing
//! test's name says which scene and which engine disagrees; its message names the partner.

use std::fmt::Write as _;

/// A Rust identifier from a case or engine name.
fn ident(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// The vector units of the machine that builds (and, for `cargo test`, runs) the tests: the lane
/// tests of units the CPU lacks are ignored with the reason instead of passing without a check.
fn host_vector_units() {
    println!("cargo:rustc-check-cfg=cfg(host_avx512)");
    println!("cargo:rustc-check-cfg=cfg(host_avx2)");
    #[cfg(target_arch = "x86_64")]
    {
        let fma = std::is_x86_feature_detected!("fma");
        if fma && std::is_x86_feature_detected!("avx512f") {
            println!("cargo:rustc-cfg=host_avx512");
        }
        if fma && std::is_x86_feature_detected!("avx2") {
            println!("cargo:rustc-cfg=host_avx2");
        }
    }
}

/// The git commit the crate is built from, for the provenance of a report
/// (`crosscheck::provenance::git_commit`): `BBR_DEM_GIT_COMMIT`, with "-dirty" when the files it
/// compiles differ from that commit; not set outside a git checkout. Re-run when HEAD moves or
/// a compiled file changes (those rebuild the crate anyway).
fn git_commit() {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    // Only this crate's own checkout (not a repository that happens to hold a copy of it).
    let canonical = |p: &str| std::fs::canonicalize(p).ok();
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
    let top = git(&["rev-parse", "--show-toplevel"]);
    if top.is_none() || top.as_deref().and_then(canonical) != canonical(&manifest) {
        return;
    }
    let Some(commit) = git(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty()) else {
        return;
    };
    // What HEAD and its branch resolve through (a worktree has its own HEAD, refs are shared);
    // only files that exist (cargo re-runs a script on every build for a missing one).
    let mut watched = vec!["HEAD".to_string(), "packed-refs".to_string()];
    watched.extend(git(&["symbolic-ref", "-q", "HEAD"]));
    for name in watched {
        if let Some(p) = git(&["rev-parse", "--git-path", &name]) {
            if std::path::Path::new(&p).exists() {
                println!("cargo:rerun-if-changed={p}");
            }
        }
    }
    let compiled = [
        "src",
        "Cargo.toml",
        "Cargo.lock",
        "esys_scripts",
        "yade_scripts",
        "liggghts_inputs",
        "lammps_inputs",
    ];
    for p in compiled {
        println!("cargo:rerun-if-changed={p}");
    }
    let mut args = vec!["status", "--porcelain", "--untracked-files=no", "--"];
    args.extend(compiled);
    let dirty = git(&args).is_some_and(|s| !s.is_empty());
    let short = &commit[..commit.len().min(12)];
    println!(
        "cargo:rustc-env=BBR_DEM_GIT_COMMIT={short}{}",
        if dirty { "-dirty" } else { "" }
    );
}

fn main() {
    host_vector_units();
    git_commit();
    let suite = "compare/quick.toml";
    println!("cargo:rerun-if-changed={suite}");
    println!("cargo:rerun-if-changed=build.rs");
    let text =
        std::fs::read_to_string(suite).expect("compare/quick.toml is part of the repository");
    let value: toml::Table = text.parse().expect("compare/quick.toml is valid TOML");
    let mut out = String::new();
    let cases = value
        .get("case")
        .and_then(|c| c.as_array())
        .cloned()
        .unwrap_or_default();
    for case in cases {
        let id = case.get("id").and_then(|v| v.as_str()).unwrap_or("unnamed");
        let engines: Vec<&str> = case
            .get("engines")
            .and_then(|v| v.as_array())
            .map(|a| a.iter().filter_map(|e| e.as_str()).collect())
            .unwrap_or_default();
        // One test per engine: it checks every pair of crosscheck::compare::pairs the engine is
        // in (which pairs a case compares follows from the engines' capabilities, decided at
        // run time, not here from their names).
        let _ = writeln!(
            out,
            "mod {} {{\n    use super::{{check_engine, check_verdict}};\n    #[test]\n    fn verdict() {{\n        check_verdict(\"{id}\");\n    }}",
            ident(id)
        );
        for e in engines {
            let _ = writeln!(
                out,
                "    #[test]\n    fn {}() {{\n        check_engine(\"{id}\", \"{e}\");\n    }}",
                ident(e)
            );
        }
        let _ = writeln!(out, "}}\n");
    }
    let dest = std::path::Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"))
        .join("quick_pairs.rs");
    std::fs::write(dest, out).expect("OUT_DIR is writable");
}
