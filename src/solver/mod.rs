//! Native solvers: the exact small-strain static solve (implicit).

pub mod constraints;
pub mod implicit;
pub mod ordering;
pub mod symmetry;
