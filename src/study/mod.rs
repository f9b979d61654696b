//! Studies across engines and settings: speed against error (`speed_error`, with its suite
//! file `suite`) and numerical stability on hard cases (`stability`).

mod child;
pub mod speed_error;
pub mod stability;
pub mod suite;
