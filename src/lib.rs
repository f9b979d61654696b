#![allow(clippy::needless_range_loop)] // index loops read closer to the formulas they implement
//! bbr-dem: bonded-particle DEM of the Bending Beam Rheometer test (see README.md).
//!
//! Flow: scene (TOML) -> [`model::Model`] -> engine -> [`result::RunResult`] ->
//! [`measure::Measures`] -> report. Units are SI throughout.

pub mod bbr;
pub mod bbr_data;
pub mod bond;
pub mod bond_law;
pub mod calibrate;
pub mod cli;
pub mod creep;
pub mod crosscheck;
pub mod engine;
pub mod error;
pub mod failure_output;
pub mod fit;
pub mod lattice;
pub mod limits;
pub mod measure;
pub mod model;
pub mod names;
pub mod out_dir;
pub mod output;
pub mod plot;
pub mod result;
pub mod scene;
pub mod solver;
pub mod study;
pub mod synthetic;
pub mod theory;
pub mod viscoelastic;

pub use error::{Error, Result};
