//! drape: a command-line mass-spring cloth simulator that records every run to Rerun.
//!
//! The physics (`mesh`, `cloth`, `forces`, `integrator`, `fixer`, `collider`, `wind`, `track`, `sim`) and the
//! geometry a recording needs (`normals`) know nothing of Rerun or the command line; `record` is the only
//! module that speaks Rerun, and `cli` wires a scene to a simulation and a recorder.

#[cfg(feature = "record")]
pub mod cli;
pub mod cloth;
pub mod collider;
pub mod fixer;
pub mod forces;
pub mod integrator;
pub mod lattice;
pub mod mesh;
pub mod normals;
#[cfg(feature = "record")]
pub mod record;
pub mod scene;
pub mod sim;
pub mod track;
pub mod wind;
