//! Native solvers: the exact small-strain static solve (implicit) and the explicit DEM time
//! stepping (explicit).

pub mod assembly;
pub mod constraints;
pub mod explicit;
pub mod failure;
pub mod implicit;
pub mod newton;
pub mod ordering;
pub mod symmetry;
