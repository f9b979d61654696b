//! What a run leaves on disk: the run files (`output`: result.json, particles.csv, bonds.csv,
//! beam.vtk), the failure run's files (`failure`), the load-deflection curve of `--load-steps`
//! (`load_curve`) and the SVG charts every report draws (`plot`).
//! The cross-check report renders the agreement types and lives with them in `crosscheck`.

pub mod failure;
pub mod load_curve;
pub mod out_dir;
pub mod output;
pub mod plot;
