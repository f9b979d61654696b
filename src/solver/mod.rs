//! Native solvers: the exact small-strain static solve (implicit) and the explicit DEM time
//! stepping (explicit).

pub mod constraints;
pub mod explicit;
pub mod failure;
pub mod implicit;
pub mod ordering;
