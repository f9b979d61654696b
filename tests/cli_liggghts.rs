//! `bbr-dem run --engine liggghts` without LIGGGHTS: the refusals that need no run.

use std::process::Command;

fn scene(dir: &std::path::Path, bond: &str) -> std::path::PathBuf {
    let path = dir.join("beam.toml");
    std::fs::write(
        &path,
        format!(
            "[lattice]\nnx = 6\nny = 2\nnz = 2\nspacing_m = 0.001\n[material]\nyoungs_modulus_pa = 1e8\n\
             [bond]\n{bond}\n[load]\ntotal_force_n = 1.0\n"
        ),
    )
    .unwrap();
    path
}

fn run(args: &[&str], env: Option<(&str, &str)>) -> (i32, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bbr-dem"));
    cmd.args(args);
    if let Some((k, v)) = env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn liggghts_not_installed_says_how_to_install_it() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(dir.path(), "model = \"central\"");
    let out = dir.path().join("out");
    let (code, err) = run(
        &[
            "run",
            s.to_str().unwrap(),
            "--engine",
            "liggghts",
            "--out",
            out.to_str().unwrap(),
        ],
        Some(("BBR_LIGGGHTS", "/nonexistent/liggghts")),
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("apt-get install liggghts"), "{err}");
    assert!(err.contains("/nonexistent/liggghts"), "{err}");
    // Nothing ran, so there is no run directory to keep.
    assert!(!err.contains("run directory kept"), "{err}");
}

#[test]
fn parallel_bond_scene_is_refused_by_liggghts() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(dir.path(), "model = \"parallel-bond\"\nalpha = 1.0");
    let out = dir.path().join("out");
    let (code, err) = run(
        &[
            "run",
            s.to_str().unwrap(),
            "--engine",
            "liggghts",
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("rotational bonds") && err.contains("LIGGGHTS"),
        "{err}"
    );
    assert!(!out.join("result.json").exists());
}

#[test]
fn unknown_liggghts_setting_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(dir.path(), "model = \"central\"");
    let (code, err) = run(
        &[
            "run",
            s.to_str().unwrap(),
            "--engine",
            "liggghts",
            "--set",
            "damping=0.9",
            "--set",
            "method=minimize",
        ],
        None,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("damping") && err.contains("method=relax"),
        "{err}"
    );
}
