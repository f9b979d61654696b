//! `bbr-dem run --load-steps N`: the load-deflection curve, checked against what is known of it
//! without the code: the central lattice is hyperelastic, so the explicit engine's static answer
//! at each load is the Newton one; the small-strain line is linear in the load; the geometric
//! effect is, at leading order, proportional to the load; bad input and unconverged points are
//! refused or marked.

use std::path::Path;
use std::process::{Command, Output};

/// A central-force beam of 21 x 2 x 3 balls of 1 mm, 0.05 N.
const SCENE: &str = "name = \"beam\"\n[lattice]\nnx = 21\nny = 2\nnz = 3\nspacing_m = 0.001\n\
    [material]\nyoungs_modulus_pa = 192.8e6\n[bond]\nmodel = \"central\"\n\
    [load]\ntotal_force_n = 0.05\n";

fn run(dir: &Path, out: &str, args: &[&str]) -> Output {
    let scene = dir.join("beam.toml");
    std::fs::write(&scene, SCENE).unwrap();
    Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(dir.join(out))
        .args(args)
        .output()
        .unwrap()
}

/// (load_n, deflection_m, small_strain_deflection_m, geometric_effect, converged) per row.
fn curve(path: &Path) -> Vec<(f64, f64, f64, f64, bool)> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let col = |name: &str| h.iter().position(|x| x == name).unwrap();
    let (l, d, s, g, c) = (
        col("load_n"),
        col("deflection_m"),
        col("small_strain_deflection_m"),
        col("geometric_effect"),
        col("converged"),
    );
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            let f = |k: usize| rec[k].parse::<f64>().unwrap();
            (f(l), f(d), f(s), f(g), &rec[c] == "true")
        })
        .collect()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn newton_curve_is_the_explicit_engines_equilibrium_at_every_load() {
    let dir = tempfile::tempdir().unwrap();
    let n = run(
        dir.path(),
        "newton",
        &[
            "--engine",
            "native-newton",
            "--load-scale",
            "20",
            "--load-steps",
            "3",
        ],
    );
    assert!(n.status.success(), "{}", stderr(&n));
    let e = run(
        dir.path(),
        "explicit",
        &[
            "--engine",
            "native-explicit",
            "--load-scale",
            "20",
            "--load-steps",
            "3",
            "--set",
            "tolerance=1e-11",
            "--no-fields",
        ],
    );
    assert!(e.status.success(), "{}", stderr(&e));
    let (cn, ce) = (
        curve(&dir.path().join("newton/load_deflection.csv")),
        curve(&dir.path().join("explicit/load_deflection.csv")),
    );
    assert_eq!(cn.len(), 3);
    assert_eq!(ce.len(), 3);
    for (k, (pn, pe)) in cn.iter().zip(&ce).enumerate() {
        // The load levels: k/3 of 20 x 0.05 N.
        let load = (k + 1) as f64 / 3.0 * 1.0;
        assert!((pn.0 - load).abs() < 1e-12 && (pe.0 - load).abs() < 1e-12);
        assert!(pn.4 && pe.4);
        let rel = (pe.1 - pn.1) / pn.1;
        assert!(rel.abs() < 1e-8, "point {k}: explicit vs newton {rel:e}");
        // The small-strain line through the origin: proportional to the load.
        let slope = cn[2].2 / cn[2].0;
        assert!((pn.2 / pn.0 / slope - 1.0).abs() < 1e-13);
        // The geometric effect column is the two deflections' ratio.
        assert!((pn.3 - (pn.1 / pn.2 - 1.0)).abs() < 1e-15);
        // At 20x the load the effect is a few percent, not rounding.
        assert!(pn.3.abs() > 1e-3, "point {k}: effect {}", pn.3);
    }
    assert!(dir.path().join("newton/load_deflection.svg").is_file());
}

#[test]
fn geometric_effect_is_proportional_to_the_load_at_small_load() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        "small",
        &[
            "--engine",
            "native-newton",
            "--load-scale",
            "0.02",
            "--load-steps",
            "2",
            "--no-fields",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let c = curve(&dir.path().join("small/load_deflection.csv"));
    // effect(P) = a P + O(P^2): doubling the load doubles it to the order of the load itself.
    let ratio = c[1].3 / c[0].3;
    assert!((ratio - 2.0).abs() < 0.02, "effect ratio {ratio}: {c:?}");
    assert!(c[0].3.abs() > 1e-7, "{c:?}");
}

#[test]
fn bad_load_steps_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    for bad in ["0", "1001", "-3"] {
        let o = run(
            dir.path(),
            "bad",
            &["--engine", "native-newton", "--load-steps", bad],
        );
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("--load-steps") && stderr(&o).contains("1 to 1000"),
            "{bad}: {}",
            stderr(&o)
        );
        assert!(!dir.path().join("bad").exists());
    }
}

#[test]
fn an_unconverged_point_is_marked_and_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        "short",
        &[
            "--engine",
            "native-explicit",
            "--load-steps",
            "2",
            "--set",
            "max_steps=20",
            "--no-fields",
        ],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let c = curve(&dir.path().join("short/load_deflection.csv"));
    assert_eq!(c.len(), 2);
    assert!(c.iter().all(|p| !p.4), "{c:?}");
}
