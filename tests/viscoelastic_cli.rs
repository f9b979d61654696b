//! The viscoelastic commands end to end: the shipped synthetic data, `fit` -> `bbr --model
//! fitted.json`, and `calibrate` on a small beam.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn shipped_synthetic_file_is_what_the_generator_makes() {
    let shipped =
        std::fs::read_to_string(root().join("compare/data/bbr_synthetic_gm5.csv")).unwrap();
    assert_eq!(shipped, bbr_dem::bbr::synthetic::shipped_gm5_csv());
    assert!(shipped.starts_with("# SYNTHETIC DATA"));
}

#[test]
fn fit_then_bbr_with_the_fitted_model() {
    let dir = tempfile::tempdir().unwrap();
    let fit_dir = dir.path().join("fit");
    let out = bin()
        .args(["fit", "compare/data/bbr_synthetic_gm5.csv", "--out"])
        .arg(&fit_dir)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("span 102 mm, width 12.5 mm, height 6.25 mm"),
        "{text}"
    );
    for f in [
        "fit.json",
        "fit.csv",
        "fit.svg",
        "gm5.json",
        "burgers.json",
        "kelvin6.json",
    ] {
        assert!(fit_dir.join(f).exists(), "{f}");
    }
    // The gm5 fit of data made from Table 2's gm5 gives back its E(60 s) = 192.8 MPa.
    let fitted = bbr_dem::bbr::viscoelastic::NamedMaterial::from_preset_or_file(
        fit_dir.join("gm5.json").to_str().unwrap(),
    )
    .unwrap();
    let e60 = fitted.model.relaxation_series().relaxation_modulus_pa(60.0);
    assert!((e60 / 192.8e6 - 1.0).abs() < 0.005, "{e60}");

    let bbr_dir = dir.path().join("bbr");
    let out = bin()
        .args(["bbr", "compare/scenes/small-bbr.toml", "--quiet", "--model"])
        .arg(format!("gm5,{}", fit_dir.join("gm5.json").display()))
        .arg("--out")
        .arg(&bbr_dir)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(bbr_dir.join("bbr.json")).unwrap()).unwrap();
    let s60 = |k: usize| {
        json["materials"][k]["key_time"]["superpave"]["s60_pa"]
            .as_f64()
            .unwrap()
    };
    assert!(
        (s60(1) / s60(0) - 1.0).abs() < 0.005,
        "{} {}",
        s60(0),
        s60(1)
    );
    for f in ["bbr.csv", "bbr.svg", "deflection.svg"] {
        assert!(bbr_dir.join(f).exists(), "{f}");
    }
}

#[test]
fn bad_data_is_refused_with_its_row() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bad.csv");
    std::fs::write(
        &csv,
        "Time (s),Force (mN),Deflection (mm)\n8,980,0.2\n15,980,-0.25\n30,980,0.3\n",
    )
    .unwrap();
    let out = bin()
        .arg("fit")
        .arg(&csv)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("row 2 (line 3)") && err.contains("negative"),
        "{err}"
    );
}

#[test]
fn calibrate_on_a_small_beam_gives_the_closed_form_bulk_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "calibrate",
            "compare/scenes/small-bbr.toml",
            "--quiet",
            "--fine-step",
            "0.5",
            "--out",
        ])
        .arg(dir.path())
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("calibrate.json")).unwrap())
            .unwrap();
    assert_eq!(json["results"].as_array().unwrap().len(), 8);
    assert!(dir.path().join("calibrate.svg").exists());
    // The bulk calibration against its closed form, by hand: with the parallel-bond radius R
    // (reading (i), lambda = 1), E_x / E = (2 + k alpha) / (1 + alpha) with k = pi / 4, so
    // E_x = E at alpha = 1 / (1 - pi / 4) = 4.65979, and at the scene's alpha = 1.0941
    // E_x / E = (2 + 0.859313) / 2.0941 = 1.365410.
    let reading_i = json["homogenised"]
        .as_array()
        .unwrap()
        .iter()
        .find(|h| h["parallel_radius"] == "ball-radius")
        .expect("a bulk calibration of reading (i)");
    let k = std::f64::consts::PI / 4.0;
    let alpha = reading_i["alpha_for_e_x_equal_e"].as_f64().unwrap();
    assert!((alpha - 1.0 / (1.0 - k)).abs() < 1e-9, "{alpha}");
    assert!((alpha - 4.65979).abs() < 1e-5, "{alpha}");
    let ratio = reading_i["e_x_over_e_at_scene_alpha"].as_f64().unwrap();
    assert!((ratio - 1.365410).abs() < 1e-6, "{ratio}");
}
