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

fn main() {
    host_vector_units();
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
        let _ = writeln!(out, "mod {} {{\n    use super::check_engine;", ident(id));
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
