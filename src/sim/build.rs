//! Building a [`Simulation`] from a checked [`Scene`], in order:
//!
//! 1. memory: a grid too large for this machine is refused before anything is allocated ([`check_memory`]);
//! 2. each cloth: its mesh placed in the world, its material's lumped masses, springs and bending
//!    ([`crate::material::build`]); several cloths are joined into one;
//! 3. pinning: each fixer holds the nodes inside its box at t = 0 ([`pin_to_fixers`]);
//! 4. checks that need the built cloth (self-collision's thickness against the shortest rest edge);
//! 5. the sweep (lattice or list), the integrator and its buffers, the thread use;
//! 6. `substeps = "auto"` resolved from the stability estimate ([`crate::stability`]);
//! 7. the scheduled events ([`super::events`]) and the energy ledger's starting total.
//!
//! Warnings found on the way (mesh problems, a thin self-collision thickness) are kept for
//! [`Simulation::warnings`].

use super::events::scheduled;
use super::Simulation;
use crate::cloth::{AirDrag, Cloth, State};
use crate::corrections::fixer::Fixer;
use crate::corrections::self_collision::SelfCollision;
use crate::corrections::stretch_limit::StretchLimit;
use crate::corrections::Journal;
use crate::forces::ForceParams;
use crate::integrator::Integrator;
use crate::ledger::Ledger;
use crate::measure::Energy;
use crate::memory::{available_memory, human_bytes, BYTES_PER_NODE};
use crate::mesh::Mesh;
use crate::parallel::Parallel;
use crate::scene::{MeshSource, Scene, SceneError};
use crate::springs::Sweep;
use crate::stability::Stability;
use glam::DVec3;
use std::sync::Arc;

/// Refuses a grid whose nodes would need more memory than is available (about [`BYTES_PER_NODE`] a node), before
/// anything is built; `drape check` asks too.
pub fn check_memory(scene: &Scene) -> Result<(), SceneError> {
    let fail = |key: &str, message: String| scene.error_at(key, message);
    for spec in &scene.cloths {
        let MeshSource::Grid { cells, .. } = &spec.mesh else { continue };
        let nodes = (cells[0] as u128 + 1) * (cells[1] as u128 + 1);
        let need = nodes * BYTES_PER_NODE as u128;
        let have = available_memory();
        if need > have as u128 {
            return Err(fail(
                &spec.key_of("mesh.grid.cells"),
                format!(
                    "a {} x {} grid has {nodes} nodes and would need about {} of memory (about {BYTES_PER_NODE} \
                     bytes per node), more than the {} available; use fewer cells",
                    cells[0],
                    cells[1],
                    human_bytes(need),
                    human_bytes(have as u128)
                ),
            ));
        }
    }
    Ok(())
}

/// One cloth as built from its table, before any joining.
struct BuiltCloth {
    cloth: Cloth,
    /// Its nodes placed in the world, m.
    positions: Vec<DVec3>,
    /// Spring damping d, N*s/m.
    damping: f64,
    /// E_2D, N/m.
    stretch_modulus: f64,
    /// The mesh's warnings.
    warnings: Vec<String>,
}

/// Builds one cloth of the scene: its mesh placed, its material's masses and springs.
fn build_cloth(scene: &Scene, spec: &crate::scene::ClothSpec) -> Result<BuiltCloth, SceneError> {
    let fail = |key: &str, message: String| SceneError {
        file: scene.file.clone(),
        line: crate::scene::line_of_key(&scene.source, key),
        key: crate::scene::dotted_key(key),
        message,
    };
    let (mesh, stencil) = match &spec.mesh {
        MeshSource::Grid { size, cells, stencil } => (Mesh::grid(*size, *cells), *stencil),
        MeshSource::Disc { radius, rings } => (Mesh::disc(*radius, *rings), crate::cloth::SpringPattern::Triangles),
        MeshSource::Obj { path, weld } => {
            let mesh = Mesh::load_obj(path, *weld)
                .map_err(|m| fail(&spec.key_of("mesh.obj"), format!("{}: {m}", path.display())))?;
            (mesh, crate::cloth::SpringPattern::Triangles)
        }
    };
    let positions: Vec<DVec3> = mesh.vertices.iter().map(|v| spec.position + spec.rotation * *v).collect();
    let built = crate::material::build(&mesh, &positions, stencil, &spec.material)
        .map_err(|m| fail(&spec.key_of("stretch_modulus"), m))?;
    let (mut cloth, damping) = (built.cloth, built.damping);
    cloth.air_drag = AirDrag::Uniform(spec.air_drag);
    let stretch_modulus = match spec.material.stretch {
        crate::material::Given::Physical(e) => e,
        crate::material::Given::PerItem(_) => {
            crate::material::effective_stretch_modulus(&cloth, &mesh, &positions, stencil)
        }
    };
    // Every number was finite, but a huge mesh far from the origin can still overflow once placed.
    let finite = positions.iter().all(|p| p.is_finite()) && cloth.springs.rest.iter().all(|l| l.is_finite());
    if !finite {
        return Err(fail(
            &spec.key_of("position"),
            "the placed cloth does not fit in floating point (a coordinate or a spring length beyond 1.8e308 m): \
             make the mesh smaller or move it nearer the origin"
                .into(),
        ));
    }
    Ok(BuiltCloth { cloth, positions, damping, stretch_modulus, warnings: mesh.warnings.clone() })
}

/// Pins to each fixer the nodes inside its box at t = 0 that no earlier fixer holds (a node belongs to the first
/// fixer that contains it). A fixer that holds nothing is a scene error naming `fixers[i]`.
fn pin_to_fixers(scene: &Scene, cloth: &mut Cloth, positions: &[DVec3]) -> Result<Vec<Fixer>, SceneError> {
    let fail = |key: &str, message: String| scene.error_at(key, message);
    let mut fixers = Vec::new();
    for (f, spec) in scene.fixers.iter().enumerate() {
        let mut fixer = Fixer::new(spec.half_extents, spec.track.clone());
        let pose = spec.track.pose_at(0.0);
        for (i, p) in positions.iter().enumerate() {
            if cloth.pinned_by[i].is_none() && fixer.contains(&pose, *p) {
                cloth.pin(i, f as u32);
                fixer.hold(i as u32, *p);
            }
        }
        if fixer.nodes.is_empty() {
            // A node belongs to the first fixer that contains it: say so when that is why this one is empty.
            let taken = positions.iter().filter(|p| fixer.contains(&pose, **p)).count();
            let why = if taken > 0 {
                format!("contains {taken} vertex(es), but each is already held by an earlier fixer")
            } else {
                "must contain at least one vertex".to_owned()
            };
            return Err(fail(
                &format!("fixers[{f}]"),
                format!(
                    "holds no cloth node at t = 0: the box centred at [{}, {}, {}] with half extents [{}, {}, {}] \
                     {why}",
                    pose.center.x,
                    pose.center.y,
                    pose.center.z,
                    spec.half_extents.x,
                    spec.half_extents.y,
                    spec.half_extents.z
                ),
            ));
        }
        fixers.push(fixer);
    }
    Ok(fixers)
}

/// Each cloth's mesh warnings, prefixed with the cloth's name when the scene has several.
fn mesh_warnings(scene: &Scene, built: &[BuiltCloth]) -> Vec<String> {
    let several = built.len() > 1;
    let mut warnings = Vec::new();
    for (spec, b) in scene.cloths.iter().zip(built) {
        let of = match (&spec.name, several) {
            (Some(name), true) => format!("cloth \"{name}\": "),
            _ => String::new(),
        };
        warnings.extend(b.warnings.iter().map(|w| format!("{of}{w}")));
    }
    warnings
}

impl Simulation {
    /// Builds the cloth, pins nodes to fixers and prepares the integrator.
    pub fn build(scene: Scene) -> Result<Simulation, SceneError> {
        check_memory(&scene)?;
        let mut built = Vec::with_capacity(scene.cloths.len());
        for spec in &scene.cloths {
            built.push(build_cloth(&scene, spec)?);
        }
        let several = built.len() > 1;
        let mut warnings = mesh_warnings(&scene, &built);
        // Spring damping is each cloth's own: one d for the force parameters while every cloth agrees (the
        // one-value fast path), one per spring when they differ (Cloth::set_part_damping, after the join).
        let cloth_damping: Vec<f64> = built.iter().map(|b| b.damping).collect();
        let damping = cloth_damping[0];
        let stretch_modulus = built.iter().map(|b| b.stretch_modulus).fold(f64::INFINITY, f64::min);
        let (mut cloth, positions) = if several {
            let parts: Vec<(String, Cloth, &[DVec3])> = scene
                .cloths
                .iter()
                .zip(&built)
                .map(|(spec, b)| (spec.name.clone().unwrap_or_default(), b.cloth.clone(), &b.positions[..]))
                .collect();
            let joined = Cloth::join(&parts);
            let positions: Vec<DVec3> = built.iter().flat_map(|b| b.positions.iter().copied()).collect();
            (joined, positions)
        } else {
            let b = built.pop().expect("one cloth");
            (b.cloth, b.positions)
        };
        if cloth.non_manifold_edges > 0 {
            warnings.push(format!(
                "{} edge(s) are shared by more than two triangles (non-manifold): each has one structural spring \
                 and no bending spring",
                cloth.non_manifold_edges
            ));
        }
        let fixers = pin_to_fixers(&scene, &mut cloth, &positions)?;
        // The clamp holds tangents too: bending's fits stop at the held nodes (Bending::hold).
        let held: Vec<bool> = cloth.pinned_by.iter().map(Option::is_some).collect();
        cloth.bending.hold(&cloth.triangles, &positions, &held);
        if let Some(shortest) = cloth
            .springs
            .rest
            .iter()
            .zip(&cloth.springs.kind)
            .filter(|(_, k)| **k == crate::cloth::SpringKind::Structural)
            .map(|(l, _)| *l)
            .reduce(f64::min)
        {
            warnings.extend(crate::scene::self_collision_thickness(&scene, shortest)?);
        }
        let self_collision = scene
            .self_collision
            .filter(|sc| sc.enabled)
            .map(|sc| SelfCollision::new(sc.thickness, sc.friction).for_cloth(&cloth));
        let n = positions.len();
        let rest = positions.clone();
        let state = State { x: positions, v: vec![DVec3::ZERO; n] };
        // A joined cloth takes the lattice when its springs still form one (Lattice::detect: every slot has
        // its own stiffness and rest length, so cloths of the same width do) and its cloths share one spring
        // damping, the list otherwise.
        cloth.set_part_damping(&cloth_damping);
        let sweep = Sweep::of(&cloth);
        let integrator = Integrator::new(scene.integrator, scene.settings, &cloth, &sweep);
        let schedule = scheduled(&scene, &fixers);
        // Two threads pay from about 10,000 springs (1.2-1.45x on the 64 x 64 Warp grid); results are the same bits.
        let par = if cloth.springs.len() >= 10_000 && rayon::current_num_threads() > 1 {
            Parallel::Yes
        } else {
            Parallel::No
        };
        let mut scene = scene;
        if scene.substeps_auto {
            scene.substeps = Stability::estimate(&cloth, damping).auto_substeps(scene.integrator, scene.frame_rate);
        }
        let h = scene.step();
        let params =
            ForceParams { gravity: scene.gravity, damping, wind: scene.wind.at(0.0), precision: scene.precision };
        let stretch_limits = scene
            .cloths
            .iter()
            .map(|c| c.strain_limit.map(|max_strain| StretchLimit { max_strain, passes: c.strain_passes }))
            .collect();
        let total = Energy::of(&cloth, &sweep, &state, scene.gravity).total();
        let ledger = Some(Ledger::new(&cloth, &sweep, &state, &params, total));
        Ok(Simulation {
            scene,
            cloth: Arc::new(cloth),
            sweep,
            state,
            fixers,
            integrator,
            h,
            steps: 0,
            frame: 0,
            par,
            frame_iterations: Vec::new(),
            schedule,
            build_warnings: warnings,
            contacts: 0,
            ledger,
            journal: Journal::on(),
            rest,
            damping,
            cloth_damping,
            stretch_modulus,
            stretch_limits,
            self_collision,
            self_contacts: 0,
            self_crossings: None,
            crossings: crate::measure::crossing::Counter::default(),
            pin_ends: Vec::new(),
        })
    }
}
