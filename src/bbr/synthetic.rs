//! Synthetic BBR data: what an instrument would record on a beam of a given material, with
//! seeded Gaussian noise on force and deflection. Used by the tests of `fit` and to make the
//! shipped example file (compare/data/bbr_synthetic_gm5.csv), which is labelled synthetic.

use crate::bbr::data::BeamDimensions;
use crate::bbr::viscoelastic::{presets, Viscoelastic};
use crate::theory;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::fmt::Write;

/// One recorded row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub time_s: f64,
    pub force_n: f64,
    pub deflection_m: f64,
}

/// Standard deviations of the instrument noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    pub force_sd_n: f64,
    pub deflection_sd_m: f64,
}

/// The rows a BBR would record: deflection by Eq. 14 from the material's stiffness curve
/// (`Viscoelastic::bbr_stiffness_pa`) under `force_n`, then noise on both readings.
pub fn bbr_rows(
    material: &Viscoelastic,
    times_s: &[f64],
    dims: BeamDimensions,
    force_n: f64,
    noise: Noise,
    seed: u64,
) -> Vec<Row> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let nf = Normal::new(0.0, noise.force_sd_n).expect("finite standard deviation");
    let nd = Normal::new(0.0, noise.deflection_sd_m).expect("finite standard deviation");
    times_s
        .iter()
        .map(|&t| {
            let s = material.bbr_stiffness_pa(t);
            let d = theory::deflection_eq14_m(force_n, dims.span_m, dims.width_m, dims.height_m, s);
            Row {
                time_s: t,
                force_n: force_n + nf.sample(&mut rng),
                deflection_m: d + nd.sample(&mut rng),
            }
        })
        .collect()
}

/// Seed, noise and times of the shipped example file.
pub const SHIPPED_SEED: u64 = 20_240_607;
pub const SHIPPED_NOISE: Noise = Noise {
    force_sd_n: 2e-3,
    deflection_sd_m: 1e-6,
};

/// The content of compare/data/bbr_synthetic_gm5.csv: Table 2's Generalized Maxwell set as a BBR
/// would record it, every 0.5 s from 0.5 to 240 s under 980 mN on the standard beam.
pub fn shipped_gm5_csv() -> String {
    let times: Vec<f64> = (1..=480).map(|k| 0.5 * k as f64).collect();
    let dims = BeamDimensions::default();
    let material = presets::by_name("gm5").expect("preset").model;
    let rows = bbr_rows(&material, &times, dims, 0.98, SHIPPED_NOISE, SHIPPED_SEED);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# SYNTHETIC DATA, not a measurement. Made by `cargo run --example synthetic_bbr_data`."
    );
    let _ = writeln!(
        out,
        "# Material: the paper's Table 2 Generalized Maxwell set (gm5, MPa): E_e = 179.8, E_2 = 256.8, \
         E_3 = 505.2, eta_2 = 5166.8, eta_3 = 1000.0 MPa s; deflection = Eq. 14 with S(t) = E(t)."
    );
    let _ = writeln!(
        out,
        "# Beam: BBR standard, span 102 mm, width 12.5 mm, height 6.25 mm; load 980 mN."
    );
    let _ = writeln!(
        out,
        "# Noise: Gaussian, SD {} mN on force and {} um on deflection, ChaCha8 seed {SHIPPED_SEED}.",
        SHIPPED_NOISE.force_sd_n * 1e3,
        SHIPPED_NOISE.deflection_sd_m * 1e6
    );
    let _ = writeln!(out, "Time (s),Force (mN),Deflection (mm)");
    for r in rows {
        let _ = writeln!(
            out,
            "{:.1},{:.2},{:.6}",
            r.time_s,
            r.force_n * 1e3,
            r.deflection_m * 1e3
        );
    }
    out
}
