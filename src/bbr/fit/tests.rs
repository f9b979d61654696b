use super::*;
use crate::bbr::data::{self, BeamDimensions};
use crate::bbr::synthetic::{self, Noise};
use crate::bbr::viscoelastic::presets;

const MPA: f64 = 1e6;

fn times() -> Vec<f64> {
    (1..=480).map(|k| 0.5 * k as f64).collect()
}

/// Data as an instrument would record it for `material`, read back through the CSV reader's
/// Eq. 14, so the test covers the whole path from deflection to parameters.
fn noisy_stiffness(material: &Viscoelastic, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let dims = BeamDimensions::default();
    let noise = Noise {
        force_sd_n: 1e-3,
        deflection_sd_m: 0.3e-6,
    };
    let rows = synthetic::bbr_rows(material, &times(), dims, 0.98, noise, seed);
    let mut csv = String::from("Time (s),Force (N),Deflection (m)\n");
    for r in rows {
        csv.push_str(&format!("{},{},{}\n", r.time_s, r.force_n, r.deflection_m));
    }
    let d = data::parse(&csv, "synthetic", dims, None).unwrap();
    (d.times_s, d.stiffness_pa)
}

fn check(truth: &Viscoelastic, got: &FitResult, bound: f64) {
    for (a, b) in truth
        .sorted()
        .parameters()
        .iter()
        .zip(got.material.parameters())
    {
        assert_eq!(a.0, b.0);
        let rel = (b.1 / a.1 - 1.0).abs();
        assert!(
            rel < bound,
            "{}: {} = {:.5e}, true {:.5e} ({:.2} % off, bound {:.0} %)",
            got.model,
            a.0,
            b.1,
            a.1,
            100.0 * rel,
            100.0 * bound
        );
    }
}

/// Table 2's Generalized Maxwell set: both arms have times inside the 0.5-240 s window, so
/// every parameter comes back within 2 % under 0.3 um of deflection noise.
#[test]
fn recovers_the_gm5_preset() {
    let truth = presets::by_name("gm5").unwrap().model;
    let (t, s) = noisy_stiffness(&truth, 7);
    let got = fit(
        &t,
        &s,
        FitModel::parse("gm5").unwrap(),
        &FitOptions::default(),
    )
    .unwrap();
    check(&truth, &got, 0.02);
    assert!(got.r_squared > 0.999, "{}", got.r_squared);
    // The noise level sets the RMSE: 0.3 um on ~0.1-0.5 mm is 0.06-0.3 % of S (~0.5-1 MPa).
    assert!(got.rmse_pa < 2.0 * MPA, "{}", got.rmse_pa);
}

/// A Burgers material whose four parameters all show within 0.5-240 s (Table 2's E_2 = 10 GPa
/// is 4 % of the compliance and its retardation time 1.9 s, hence a chosen set): within 1 %.
#[test]
fn recovers_a_burgers_material() {
    let truth = Viscoelastic::GeneralizedKelvin(GeneralizedKelvin {
        instant_modulus_pa: 900.0 * MPA,
        flow_viscosity_pa_s: Some(60_000.0 * MPA),
        elements: vec![KelvinElement {
            modulus_pa: 600.0 * MPA,
            viscosity_pa_s: 6_000.0 * MPA,
        }],
    });
    let (t, s) = noisy_stiffness(&truth, 11);
    let got = fit(
        &t,
        &s,
        FitModel::parse("burgers").unwrap(),
        &FitOptions::default(),
    )
    .unwrap();
    check(&truth, &got, 0.01);
}

/// A six-element Kelvin material with retardation times 3 s and 40 s: within 8 % (two
/// exponentials a decade apart are the hardest to separate).
#[test]
fn recovers_a_kelvin6_material() {
    let truth = Viscoelastic::GeneralizedKelvin(GeneralizedKelvin {
        instant_modulus_pa: 1_000.0 * MPA,
        flow_viscosity_pa_s: Some(50_000.0 * MPA),
        elements: vec![
            KelvinElement {
                modulus_pa: 1_500.0 * MPA,
                viscosity_pa_s: 4_500.0 * MPA,
            },
            KelvinElement {
                modulus_pa: 800.0 * MPA,
                viscosity_pa_s: 32_000.0 * MPA,
            },
        ],
    });
    let (t, s) = noisy_stiffness(&truth, 13);
    let got = fit(
        &t,
        &s,
        FitModel::parse("kelvin6").unwrap(),
        &FitOptions::default(),
    )
    .unwrap();
    check(&truth, &got, 0.08);
}

#[test]
fn analytic_jacobian_matches_finite_differences() {
    let (t, s) = noisy_stiffness(&presets::by_name("gm5").unwrap().model, 3);
    // Every 12th point: the numerical Jacobian evaluates all residuals once per entry.
    let t: Vec<f64> = t.iter().step_by(12).copied().collect();
    let s: Vec<f64> = s.iter().step_by(12).copied().collect();
    for (name, theta) in [
        ("gm5", vec![19.0, 19.5, 3.0, 20.0, 0.7]),
        ("kelvin6", vec![20.0, 23.0, 20.5, 1.0, 20.2, 3.5]),
    ] {
        let model = FitModel::parse(name).unwrap();
        let mut p = Problem {
            model,
            t: &t,
            s: &s,
            w: vec![2e8; t.len()],
            theta: DVector::from_vec(theta),
            bounds: bounds(model, &t, &s),
        };
        let num = levenberg_marquardt::differentiate_numerically(&mut p).unwrap();
        let ana = p.jacobian().unwrap();
        let scale = ana.amax();
        assert!((num - ana).amax() < 1e-6 * scale, "{name}");
    }
}

#[test]
fn model_names_and_refusals() {
    assert_eq!(
        FitModel::parse("gm5").unwrap(),
        FitModel::Maxwell { arms: 2 }
    );
    assert_eq!(
        FitModel::parse("kelvin6").unwrap(),
        FitModel::Kelvin { elements: 2 }
    );
    assert_eq!(FitModel::parse("burgers").unwrap().name(), "burgers");
    for bad in ["gm4", "kelvin5", "maxwell", "gm"] {
        assert_eq!(
            FitModel::parse(bad).unwrap_err().field(),
            Some("model"),
            "{bad}"
        );
    }
    let err = fit(
        &[1.0, 2.0, 3.0],
        &[3e8, 2e8, 1e8],
        FitModel::Maxwell { arms: 2 },
        &FitOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("too few"), "{err}");
}
