//! drape: a command-line mass-spring cloth simulator that records every run to Rerun.
//!
//! The physics knows nothing of Rerun or the command line; `record` is the only module that speaks Rerun,
//! and `cli` wires a scene to a simulation and a recorder. Imports run one way, from the top of this list
//! down (each module uses only modules below it):
//!
//! ```text
//! cli          the command line (feature "record"): clap definitions and the subcommands (run, check,
//!              compare, bench, verify, thumbnail, report, serve, diff), --shard, reference.rs (compare
//!              --reference: the reference's frames handed to the variants, their distance), the web viewer
//!              copied from `rerun`, exit codes
//! record       the only code that speaks Rerun (feature "record"): reads a Simulation; layout.rs (the
//!              entity table), identity.rs (ids, names, properties), streams and sinks, frames, blueprints,
//!              reading back, bounds.rs (lengths checked before Rerun's decoder allocates), normals.rs
//!              (area-weighted vertex normals, only for drawing)
//! sim          Simulation: everything a step needs (public fields); build, step(), frame(), divergence
//! scene        the file format: schema.rs (serde, keys with units and defaults), overrides.rs (--set),
//!              vary.rs (compare --vary), locate.rs (lines of keys, readable messages), check.rs (one check
//!              per section -> Scene)
//! lab          the fabric lab's measurements of a state: Peirce's cantilever, Cusick's drape test
//! stability    the step-limit estimate (Gershgorin bounds), per integrator
//! integrator   one file per scheme; each sees forces through one function and owns its buffers
//! ledger       where the energy went: dissipated, injected (the forces' power, forces/power.rs), the
//!              integrator's drift
//! corrections  what runs after a step, in one listed order: fixer.rs, stretch_limit.rs, collider.rs,
//!              self_collision/ (mod.rs: the method and why it cannot tunnel; list.rs: the list and its
//!              detection; response.rs: the push and friction; predict.rs: the predictions, the trigger and
//!              their bound; bound.rs: the listed primitives' motion bound; patches.rs: contact-free
//!              patches; grid.rs: broad phase; primitives.rs: closest points; neighbours.rs)
//! measure      what a state measures (plots, summaries, the divergence check): energies and strains;
//!              crossing.rs, the exact count of triangles passing through each other (independent of the
//!              self-collision code: tests, the summary's self_crossings, the first-crossing warning)
//! forces       the force pipeline (mod.rs: the one place a node's force is finished) and one law per file
//! springs      how springs are swept: kernel.rs (the one SIMD spring kernel), lattice/ (the fast path for
//!              regularly numbered meshes), list.rs (the general per-node sweep)
//! material     cloth as a material: lumped masses, spring k from moduli, damping; presets.rs the fabrics
//! cloth        data only: nodes and springs (structure of arrays), adjacency, several cloths joined
//! bending      physical bending: the curvature energy B kappa^2 / 2 per area, its force and Hessian
//! mesh         triangle meshes: grids, OBJ files, edges and bending pairs by sorting
//! keyframes    what the scene's clock drives: track.rs (keyframed poses), wind.rs (the wind's keys)
//! memory       memory estimates, this process's peak memory and CPU time (getrusage)
//! parallel     thread-pool plumbing: parts, split outputs, how sweeps deliver per-node totals
//! testing      what the unit tests share (built for tests only)
//! ```
//!
//! The rest of the repository (scenes, tests, benches, fuzz targets, CI) is mapped in the README. Where new
//! things go:
//!
//! - **a force**: its law in a file of `src/forces/`, a field in `ForceParams`, one line in
//!   `NodeForces::finish` (the one place a node's force is finished; both spring engines call it), and its
//!   power beside its law, added in `forces::power::node_power` (the ledger books it from there; a test
//!   fails until it is);
//! - **a correction** (run after every step, whatever the integrator): a file in `src/corrections/`, a
//!   variant of `Correction` in `Correction::ORDER`, its arm in `corrections::apply_noted` (noting each node
//!   in the `Journal` before it moves it), and its line in `Ledger::settle` (dissipated or injected);
//! - **an integrator**: a file in `src/integrator/` and a variant of `IntegratorKind` (every `match` asks for
//!   it);
//! - **a scene key**: its field in `src/scene/schema.rs` with a doc comment (meaning, unit, default), its
//!   section's check in `src/scene/check.rs`, a field of `Scene`; then regenerate docs/scenes.md's reference
//!   (`DRAPE_UPDATE_DOCS=1 cargo test --release --lib scene::reference`), which a test keeps in step;
//!   a material quantity's two keys (per item, physical) are one row of `ClothMaterial::QUANTITIES`, which
//!   the check, the recording's properties and the fuzz harness read;
//! - **a collider shape**: a variant of `Shape` (`src/corrections/collider.rs`); every `match` over shapes,
//!   the recorder's included, then asks for it.

pub mod bending;
#[cfg(feature = "record")]
pub mod cli;
pub mod cloth;
pub mod corrections;
pub mod forces;
pub mod integrator;
pub mod keyframes;
pub mod lab;
pub mod ledger;
pub mod material;
pub mod measure;
pub mod memory;
pub mod mesh;
pub mod parallel;
#[cfg(feature = "record")]
pub mod record;
pub mod scene;
pub mod sim;
pub mod springs;
pub mod stability;
#[cfg(test)]
pub(crate) mod testing;
