//! The BBR test the paper's way: key-time moduli and S(t) by Eq. 14 with the m-value
//! (`keytime`), creep under a constant load (`creep`), viscoelastic models (`viscoelastic`),
//! BBR data files (`data`), fitting models to them (`fit`), synthetic data (`synthetic`) and the
//! calibration of alpha and E against a target (`calibrate`).

pub mod calibrate;
pub mod creep;
pub mod data;
pub mod fit;
pub mod keytime;
pub mod synthetic;
pub mod viscoelastic;
