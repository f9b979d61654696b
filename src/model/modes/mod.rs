//! The beam's dynamics as the time-stepping engines need it, one copy each: a safe bound on the
//! highest frequency, with mass scaling (`bound`), and the estimate of the lowest bending mode
//! (`first`) that viscous damping is tuned to.

pub mod bound;
pub mod first;
