//! Table 2's three parameter sets. The table prints "Pa" and "Pa s"; the values are MPa and
//! MPa s (the Generalized Maxwell set gives E(60 s) = 192.8 MPa, and the paper's conclusion that
//! S(60) < 300 MPa holds only in MPa), so they are stored here times 1e6.
//!
//! Two more misprints of the table are read as follows: the Generalized Kelvin E_2 = 700.8 is a
//! modulus (printed "Pa s"); its E_1 = 250,000 MPa and eta_2 = eta_3 = 25,000 MPa s look like
//! the bounds of the authors' fit, and are kept as printed.
//!
//! Observation, not a correction: with Burgers' values as printed, 1/D(60 s) = 42 MPa, far from
//! the other two models (about 193 MPa); swapping eta_1 and eta_2 would give 180 MPa. The preset
//! keeps the printed values.

use super::{
    GeneralizedKelvin, GeneralizedMaxwell, KelvinElement, MaxwellArm, NamedMaterial, Viscoelastic,
};

const MPA: f64 = 1e6;

/// Names accepted by `--model`.
pub const NAMES: [&str; 3] = ["gm5", "burgers", "kelvin6"];

/// Table 2, Generalized Maxwell (five elements): E_1 = 179.8 (the free spring E_e of Eq. 10),
/// E_2 = 256.8, E_3 = 505.2 MPa, eta_2 = 5,166.8, eta_3 = 1,000.0 MPa s.
pub fn gm5() -> GeneralizedMaxwell {
    GeneralizedMaxwell {
        equilibrium_modulus_pa: 179.8 * MPA,
        arms: vec![
            MaxwellArm {
                modulus_pa: 256.8 * MPA,
                viscosity_pa_s: 5_166.8 * MPA,
            },
            MaxwellArm {
                modulus_pa: 505.2 * MPA,
                viscosity_pa_s: 1_000.0 * MPA,
            },
        ],
    }
}

/// Table 2, Burgers (four elements, Eq. 12): E_1 = 396.9, E_2 = 10,443.8 MPa,
/// eta_1 = 2,839.1, eta_2 = 20,348.6 MPa s.
pub fn burgers() -> GeneralizedKelvin {
    GeneralizedKelvin {
        instant_modulus_pa: 396.9 * MPA,
        flow_viscosity_pa_s: Some(2_839.1 * MPA),
        elements: vec![KelvinElement {
            modulus_pa: 10_443.8 * MPA,
            viscosity_pa_s: 20_348.6 * MPA,
        }],
    }
}

/// Table 2, Generalized Kelvin (n = 3, six elements, Eq. 13): E_1 = 250,000, E_2 = 700.8,
/// E_3 = 844.0 MPa, eta_1 = 20,353.5, eta_2 = eta_3 = 25,000 MPa s.
pub fn kelvin6() -> GeneralizedKelvin {
    GeneralizedKelvin {
        instant_modulus_pa: 250_000.0 * MPA,
        flow_viscosity_pa_s: Some(20_353.5 * MPA),
        elements: vec![
            KelvinElement {
                modulus_pa: 700.8 * MPA,
                viscosity_pa_s: 25_000.0 * MPA,
            },
            KelvinElement {
                modulus_pa: 844.0 * MPA,
                viscosity_pa_s: 25_000.0 * MPA,
            },
        ],
    }
}

/// A preset by its `--model` name.
pub fn by_name(name: &str) -> Option<NamedMaterial> {
    let model = match name {
        "gm5" => Viscoelastic::GeneralizedMaxwell(gm5()),
        "burgers" => Viscoelastic::GeneralizedKelvin(burgers()),
        "kelvin6" => Viscoelastic::GeneralizedKelvin(kelvin6()),
        _ => return None,
    };
    Some(NamedMaterial {
        name: name.to_string(),
        source: Some("Table 2 of the paper (values read as MPa and MPa s)".into()),
        model,
    })
}
