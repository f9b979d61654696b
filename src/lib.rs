#![allow(clippy::needless_range_loop)] // index loops read closer to the formulas they implement
//! bbr-dem: bonded-particle DEM of the Bending Beam Rheometer test (see README.md).
//!
//! Flow: scene (TOML) -> [`model::Model`] -> engine -> [`result::RunResult`] ->
//! [`measure::Measures`] -> report. Units are SI throughout.

pub mod bbr;
pub mod cli;
pub mod crosscheck;
pub mod engine;
pub mod error;
pub mod measure;
pub mod model;
pub mod names;
pub mod report;
pub mod result;
pub mod scene;
pub mod settings;
pub mod solver;
pub mod study;
#[doc(hidden)]
pub mod testkit;
pub mod theory;

pub use error::{Error, Result};
