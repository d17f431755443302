//! drape: a command-line mass-spring cloth simulator that records every run to Rerun.
//!
//! The physics knows nothing of Rerun or the command line; `record` is the only module that speaks Rerun,
//! and `cli` wires a scene to a simulation and a recorder. Imports run one way, from the top of this list
//! down (each module uses only modules below it):
//!
//! ```text
//! cli          the command line: arguments, subcommands, exit codes          (feature "record")
//! record       the only code that speaks Rerun: reads a Simulation           (feature "record")
//! sim          Simulation: everything a step needs; step() and frame()
//! scene        the file format, locating errors, --set overrides, checks
//! stability    the step-limit estimate (Gershgorin)
//! integrator   one file per scheme; they see forces through one function
//! ledger       where the energy went: dissipated, injected, the integrator's drift
//! crossing     the exact count of triangles passing through each other (tests, the first-crossing warning)
//! corrections  what runs after a step, in one listed order (fixers, stretch limiter, colliders, self-collision)
//! measure      energies and strains of a state
//! forces       the force pipeline: one law per file and the one place a node's force is finished
//! springs      how springs are swept: the kernel, the lattice fast path, the general list
//! material     cloth as a material: lumped masses, spring k from moduli, damping, fabric presets
//! cloth        data only: nodes and springs built from a mesh, and the state
//! bending      physical bending: the curvature energy B kappa^2 / 2 per area, its force and Hessian
//! mesh         triangle meshes: grids, OBJ files, edges and bending pairs
//! normals      area-weighted vertex normals (for drawing)
//! wind, track  the wind and keyframed poses over time
//! memory       memory estimates and this process's usage
//! parallel     thread-pool plumbing shared by every pass
//! testing      what the unit tests share (built for tests only)
//! ```

pub mod bending;
#[cfg(feature = "record")]
pub mod cli;
pub mod cloth;
pub mod corrections;
pub mod crossing;
pub mod forces;
pub mod integrator;
pub mod ledger;
pub mod material;
pub mod measure;
pub mod memory;
pub mod mesh;
pub mod normals;
pub mod parallel;
#[cfg(feature = "record")]
pub mod record;
pub mod scene;
pub mod sim;
pub mod springs;
pub mod stability;
#[cfg(test)]
pub(crate) mod testing;
pub mod track;
pub mod wind;
