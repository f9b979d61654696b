use super::*;
use approx::assert_relative_eq;

const MPA: f64 = 1e6;

fn all_presets() -> Vec<NamedMaterial> {
    presets::NAMES
        .iter()
        .map(|n| presets::by_name(n).unwrap())
        .collect()
}

#[test]
fn table2_gm5_gives_the_papers_e60() {
    // The paper's scene uses E(60 s) = 192.8 MPa from this set.
    let gm = presets::gm5();
    assert!((gm.relaxation_modulus_pa(60.0) / MPA - 192.8).abs() < 0.05);
    // Eq. 11 by hand: tau_2 = 5166.8/256.8, tau_3 = 1000/505.2 (s).
    assert_relative_eq!(gm.arms[0].relaxation_time_s(), 5166.8 / 256.8);
    assert_relative_eq!(gm.arms[1].relaxation_time_s(), 1000.0 / 505.2);
}

#[test]
fn every_preset_is_below_300_mpa_at_60_s() {
    for p in all_presets() {
        let s60 = p.model.bbr_stiffness_pa(60.0);
        assert!(s60 < 300.0 * MPA && s60 > 10.0 * MPA, "{}: {s60}", p.name);
    }
}

#[test]
fn burgers_uses_the_retardation_time_eta_over_e() {
    // Eq. 12 with exp(-t E_2 / eta_2), by hand at t = 1 s.
    let b = presets::burgers();
    let t = 1.0;
    let by_hand =
        1.0 / 396.9 + t / 2839.1 + (1.0 / 10443.8) * (1.0 - (-t * 10443.8 / 20348.6f64).exp());
    assert_relative_eq!(
        b.creep_compliance_per_pa(t) * MPA,
        by_hand,
        max_relative = 1e-13
    );
    // The module doc's observation: 42 MPa at 60 s as printed.
    assert!((1.0 / b.creep_compliance_per_pa(60.0) / MPA - 42.1).abs() < 0.1);
}

/// s^2 E-bar(s) D-bar(s) = Q(s) C(s) must be 1 at every s > 0 when D is the creep compliance
/// of E: checks each conversion's output against its input in the Laplace domain.
#[test]
fn conversions_satisfy_the_laplace_duality() {
    for p in all_presets() {
        let gm = p.model.relaxation_series();
        let gk = p.model.compliance_series();
        for s in [1e-4, 1e-2, 0.1, 0.5, 1.0, 3.0, 10.0, 100.0, 1e4] {
            let product = gm.operational_modulus_pa(s) * gk.operational_compliance_per_pa(s);
            assert!(
                (product - 1.0).abs() < 1e-9,
                "{} at s={s}: {product}",
                p.name
            );
        }
    }
}

#[test]
fn conversions_round_trip() {
    let gm = presets::gm5();
    let back = convert::kelvin_to_maxwell(&convert::maxwell_to_kelvin(&gm)).sorted();
    let gm = gm.sorted();
    assert_relative_eq!(
        back.equilibrium_modulus_pa,
        gm.equilibrium_modulus_pa,
        max_relative = 1e-9
    );
    for (a, b) in back.arms.iter().zip(&gm.arms) {
        assert_relative_eq!(a.modulus_pa, b.modulus_pa, max_relative = 1e-8);
        assert_relative_eq!(a.viscosity_pa_s, b.viscosity_pa_s, max_relative = 1e-8);
    }
    for gk in [presets::burgers(), presets::kelvin6()] {
        let back = convert::maxwell_to_kelvin(&convert::kelvin_to_maxwell(&gk)).sorted();
        let gk = gk.sorted();
        assert_relative_eq!(
            back.instant_modulus_pa,
            gk.instant_modulus_pa,
            max_relative = 1e-9
        );
        assert_relative_eq!(
            back.flow_viscosity_pa_s.unwrap(),
            gk.flow_viscosity_pa_s.unwrap(),
            max_relative = 1e-8
        );
        for (a, b) in back.elements.iter().zip(&gk.elements) {
            assert_relative_eq!(a.modulus_pa, b.modulus_pa, max_relative = 1e-7);
            assert_relative_eq!(a.viscosity_pa_s, b.viscosity_pa_s, max_relative = 1e-7);
        }
    }
}

#[test]
fn glassy_and_equilibrium_limits() {
    let gm = presets::gm5();
    let gk = convert::maxwell_to_kelvin(&gm);
    assert_relative_eq!(
        gm.relaxation_modulus_pa(0.0) * gk.creep_compliance_per_pa(0.0),
        1.0,
        max_relative = 1e-12
    );
    assert_relative_eq!(
        gm.relaxation_modulus_pa(1e6) * gk.creep_compliance_per_pa(1e6),
        1.0,
        max_relative = 1e-9
    );
    // Burgers relaxes to zero (a fluid) and starts at E_1.
    let e = convert::kelvin_to_maxwell(&presets::burgers());
    assert_eq!(e.equilibrium_modulus_pa, 0.0);
    assert_relative_eq!(
        e.relaxation_modulus_pa(0.0),
        396.9 * MPA,
        max_relative = 1e-9
    );
}

/// Solves int_0^t E(t-s) dD(s) = 1 on a uniform grid by the midpoint product rule (a method that
/// shares nothing with the partial fractions) and compares D(t).
#[test]
fn compliance_matches_a_numerical_volterra_inversion() {
    let gm = presets::gm5();
    let d_exact = convert::maxwell_to_kelvin(&gm);
    let dt = 0.01;
    let n = 3000; // 30 s
    let e: Vec<f64> = (0..=n)
        .map(|k| gm.relaxation_modulus_pa((k as f64 - 0.5).max(0.0) * dt))
        .collect();
    // D_0 = 1/E(0); increments dD_k on (t_{k-1}, t_k], kernel at the midpoint.
    let mut d = vec![1.0 / gm.relaxation_modulus_pa(0.0)];
    let mut inc: Vec<f64> = Vec::with_capacity(n);
    for m in 1..=n {
        let t = m as f64 * dt;
        let mut sigma = gm.relaxation_modulus_pa(t) * d[0];
        for k in 1..m {
            // E(t_m - t_{k-1/2}) = e[m - k + 1] with e[j] = E((j - 1/2) dt).
            sigma += e[m - k + 1] * inc[k - 1];
        }
        let dk = (1.0 - sigma) / e[1];
        inc.push(dk);
        d.push(d[m - 1] + dk);
    }
    for t in [0.5, 2.0, 8.0, 15.0, 30.0] {
        let m = (t / dt).round() as usize;
        let exact = d_exact.creep_compliance_per_pa(t);
        assert!(
            (d[m] / exact - 1.0).abs() < 2e-4,
            "t={t}: {} vs {exact}",
            d[m]
        );
    }
}

#[test]
fn json_round_trip_and_field_named_errors() {
    let p = presets::by_name("kelvin6").unwrap();
    let text = serde_json::to_string(&p).unwrap();
    assert_eq!(NamedMaterial::from_json(&text, "k.json").unwrap(), p);
    let bad = text.replace("700800000.0", "-700800000.0");
    assert_ne!(bad, text);
    let err = NamedMaterial::from_json(&bad, "k.json").unwrap_err();
    assert_eq!(err.field(), Some("model.elements[0].modulus_pa"), "{err}");
    let err = NamedMaterial::from_preset_or_file("no-such-preset").unwrap_err();
    assert!(err.to_string().contains("gm5"), "{err}");
}
