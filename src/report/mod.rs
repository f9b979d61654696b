//! What a run leaves on disk: the run files (`output`: result.json, particles.csv, bonds.csv,
//! beam.vtk), the failure run's files (`failure`) and the SVG charts every report draws (`plot`).
//! The cross-check report renders the agreement types and lives with them in `crosscheck`.

pub mod failure;
pub mod out_dir;
pub mod output;
pub mod plot;
