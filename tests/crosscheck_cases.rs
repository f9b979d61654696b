//! `bbr-dem crosscheck SUITE --case ID`: only the named cases run, the report says so, and an id
//! the suite does not have is refused (exit 2) with the ones it has, before any work.

use std::process::Command;

fn bbr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn only_the_named_case_runs_and_an_unknown_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let out_s = out.to_str().unwrap();
    let o = bbr(&[
        "crosscheck",
        "compare/quick.toml",
        "--case",
        "nope",
        "--out",
        out_s,
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("\"nope\" is not a case") && err.contains("central_theory"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written for a refused case");

    let o = bbr(&[
        "crosscheck",
        "compare/quick.toml",
        "--case",
        "central_theory",
        "--out",
        out_s,
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains("1 cases"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let ids: Vec<&str> = report["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["case"]["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["central_theory"]);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Only the cases central_theory"), "{md}");
}
