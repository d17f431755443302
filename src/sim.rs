//! The simulation: everything a step needs, with public fields, and the step and frame loops.
//!
//! ```text
//! h       = 1 / (frame_rate * substeps)              s
//! t_n     = n h                                       (computed from n, never accumulated)
//! frame f = the state after f * substeps steps;  frame 0 is the initial state
//! ```
//!
//! One step, from t_n to t_{n+1}:
//! 1. the integrator advances the free nodes under the forces at t_n (wind as it blows at t_n), seen through
//!    the force pipeline ([`crate::forces`]) and the cloth's spring engine ([`crate::springs::Sweep`]);
//! 2. the corrections run in their listed order ([`crate::corrections`]): pinned nodes placed where their
//!    fixer holds them at t_{n+1} (velocity (x(t_{n+1}) - x(t_n)) / h), the stretch limiter (when
//!    `max_strain` is set; Provot 1995), colliders with friction.
//!
//! After every frame the state is checked: a position or velocity that is not finite, or a spring longer
//! than `divergence_stretch` times its rest length, is a [`Divergence`].

use crate::cloth::{AirDrag, Cloth, State};
use crate::corrections::fixer::Fixer;
use crate::corrections::self_collision::SelfCollision;
use crate::corrections::stretch_limit::StretchLimit;
use crate::corrections::{self, Corrections, Journal};
use crate::forces::ForceParams;
use crate::integrator::{Integrator, IntegratorKind, System};
use crate::ledger::Ledger;
use crate::material::RUBBER_STRAIN;
use crate::measure::{max_spring_strain, max_structural_strain, Energy};
use crate::memory::{available_memory, human_bytes, BYTES_PER_NODE};
use crate::mesh::Mesh;
use crate::parallel::Parallel;
use crate::scene::{MeshSource, Scene, SceneError};
use crate::springs::Sweep;
pub use crate::stability::Stability;
use glam::DVec3;
use std::sync::Arc;

/// What a cloth should do hanging at rest ([`Simulation::expected_hang`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hang {
    /// The length that hangs: the farthest any node is from a pinned node, m.
    pub length: f64,
    /// How much a strip that long stretches under its own weight, rho g L^2 / (2 E_2D), m.
    pub sag: f64,
    /// Its strain at the top, rho g L / E_2D.
    pub strain: f64,
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// The first frame whose state is invalid.
    pub frame: u64,
    /// Its time, s.
    pub time: f64,
    /// What went wrong.
    pub reason: String,
}

/// A line for the event log.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// When, s.
    pub time: f64,
    /// What happened.
    pub text: String,
    /// How serious it is.
    pub level: Level,
}

/// Severity of an event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Something happened as scheduled.
    Info,
    /// Something the user should look at.
    Warn,
    /// The run failed.
    Error,
}

/// A cloth simulation built from a scene.
pub struct Simulation {
    /// The checked scene (parameters, colliders and wind included; never changed by stepping).
    pub scene: Scene,
    /// Nodes and springs (fixed after build).
    pub cloth: Arc<Cloth>,
    /// How the cloth's springs are swept: the lattice or the list (fixed after build).
    pub sweep: Sweep,
    /// Positions and velocities (changes every step).
    pub state: State,
    /// Fixers with the nodes they hold.
    pub fixers: Vec<Fixer>,
    /// The scheme and its buffers.
    pub integrator: Integrator,
    /// Step length, s.
    pub h: f64,
    /// Steps taken.
    pub steps: u64,
    /// Frames completed (the current state is frame `frame`).
    pub frame: u64,
    /// Thread use.
    pub par: Parallel,
    /// Solver iterations of each step of the last frame (implicit, xpbd).
    pub frame_iterations: Vec<u32>,
    /// Events scheduled by the scene, sorted by time, not yet emitted.
    pub schedule: Vec<Event>,
    /// Warnings found while building (mesh problems); see [`Simulation::warnings`] for all of them.
    pub build_warnings: Vec<String>,
    /// Nodes in contact with a collider after the last step.
    pub contacts: usize,
    /// Where the energy went ([`crate::ledger`]); `None` turns the bookkeeping off (`drape bench` does, to
    /// time the physics alone).
    pub ledger: Option<Ledger>,
    /// The corrections' notes for the ledger (reused every step).
    journal: Journal,
    /// Node positions at t = 0, m (rest lengths come from them).
    pub rest: Vec<DVec3>,
    /// Spring damping d, N*s/m: the scene's `damping`, or derived from its `damping_ratio`; with several
    /// cloths, cloth 0's (every spring's while they agree; else each spring has its own,
    /// [`Cloth::spring_damping`], and [`Simulation::cloth_damping`] says each cloth's).
    pub damping: f64,
    /// Each cloth's spring damping d, N*s/m, one per part of [`Simulation::cloth`] in order.
    pub cloth_damping: Vec<f64>,
    /// The cloth's stretch modulus E_2D, N/m: the scene's `stretch_modulus`, or what its springs amount to
    /// ([`crate::material::effective_stretch_modulus`]).
    pub stretch_modulus: f64,
    /// Each cloth's stretch limit (`max_strain`, `strain_passes`), one per part of [`Simulation::cloth`] in
    /// order; `None` for a cloth without `max_strain`.
    pub stretch_limits: Vec<Option<StretchLimit>>,
    /// Self-collision and its buffers, when the scene has `[self_collision]` with `enabled = true`.
    pub self_collision: Option<SelfCollision>,
    /// Self-contacts (node-triangle and edge-edge pairs closer than the thickness) found in the last step.
    pub self_contacts: usize,
    /// True once a frame has been found with triangles crossing (warned about once, see
    /// [`Simulation::advance_frame`]).
    pub crossing_seen: bool,
    /// The crossing count's buffers, kept from frame to frame.
    crossings: crate::crossing::Counter,
    /// The pinned nodes and where their fixers place them at the end of the coming step (reused every step).
    pin_ends: Vec<(u32, DVec3)>,
}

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

impl Simulation {
    /// Builds the cloth, pins nodes to fixers and prepares the integrator.
    pub fn build(scene: Scene) -> Result<Simulation, SceneError> {
        let fail = |key: &str, message: String| scene.error_at(key, message);
        check_memory(&scene)?;
        let mut built = Vec::with_capacity(scene.cloths.len());
        for spec in &scene.cloths {
            built.push(build_cloth(&scene, spec)?);
        }
        let several = built.len() > 1;
        let mut warnings = Vec::new();
        for (spec, b) in scene.cloths.iter().zip(&built) {
            let of = match (&spec.name, several) {
                (Some(name), true) => format!("cloth \"{name}\": "),
                _ => String::new(),
            };
            warnings.extend(b.warnings.iter().map(|w| format!("{of}{w}")));
        }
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
        let mut schedule: Vec<Event> = Vec::new();
        for (time, text) in scene.wind.describe() {
            schedule.push(Event { time, text, level: Level::Info });
        }
        for (f, fixer) in fixers.iter().enumerate() {
            for (start, end) in fixer.track.moving_intervals() {
                schedule.push(Event { time: start, text: format!("fixer {f} starts moving"), level: Level::Info });
                schedule.push(Event { time: end, text: format!("fixer {f} stops moving"), level: Level::Info });
            }
        }
        for (c, col) in scene.colliders.iter().enumerate() {
            for (start, end) in col.track.moving_intervals() {
                schedule.push(Event { time: start, text: format!("collider {c} starts moving"), level: Level::Info });
                schedule.push(Event { time: end, text: format!("collider {c} stops moving"), level: Level::Info });
            }
        }
        schedule.sort_by(|a, b| a.time.total_cmp(&b.time));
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
            crossing_seen: false,
            crossings: crate::crossing::Counter::default(),
            pin_ends: Vec::new(),
        })
    }

    /// Every warning about this run: the build's (mesh problems), then the stability estimate's for the
    /// integrator in use.
    pub fn warnings(&self) -> Vec<String> {
        self.build_warnings.iter().cloned().chain(self.stability_warning()).collect()
    }

    /// Simulated time of the current state, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.h
    }

    /// The last frame the scene asks for.
    pub fn last_frame(&self) -> u64 {
        self.scene.last_frame()
    }

    /// The force parameters at time `t`.
    pub fn force_params(&self, t: f64) -> ForceParams {
        ForceParams {
            gravity: self.scene.gravity,
            damping: self.damping,
            wind: self.scene.wind.at(t),
            precision: self.scene.precision,
        }
    }

    /// Switches the integrator (keeping the state), e.g. for `--integrator`.
    pub fn set_integrator(&mut self, kind: IntegratorKind) {
        self.scene.integrator = kind;
        self.integrator = Integrator::new(kind, self.scene.settings, &self.cloth, &self.sweep);
    }

    /// One step of length h.
    pub fn step(&mut self) {
        let t0 = self.time();
        let t1 = (self.steps + 1) as f64 * self.h;
        let h = self.h;
        if let Some(sc) = &mut self.self_collision {
            // Where the fixers place their nodes at t_{n+1}: self-collision cannot hold them back, so it
            // plans for them.
            let pins = &mut self.pin_ends;
            pins.clear();
            for fixer in &self.fixers {
                fixer.place(t1, |i, p| pins.push((i as u32, p)));
            }
            sc.begin(&self.state.x, &self.state.v, pins, h);
        }
        let sys = System { cloth: &self.cloth, sweep: &self.sweep, forces: self.force_params(t0), par: self.par };
        let report = self.integrator.step(&sys, &mut self.state, h);
        if let Some(it) = report.iterations {
            self.frame_iterations.push(it);
        }
        let mut corrections = Corrections {
            cloth: &self.cloth,
            fixers: &self.fixers,
            stretch_limit: &self.stretch_limits,
            colliders: &self.scene.colliders,
            self_collision: self.self_collision.as_mut(),
        };
        let report = match &mut self.ledger {
            Some(ledger) => {
                let cloth = &self.cloth;
                let report = corrections::apply_noted(
                    &mut corrections,
                    t0,
                    t1,
                    h,
                    &mut self.state,
                    &mut self.journal,
                    |c, journal, state| ledger.settle(c, cloth, journal, state),
                );
                let params = ForceParams { wind: self.scene.wind.at(t1), ..sys.forces };
                ledger.step(cloth, &self.sweep, &self.state, &params, h);
                report
            }
            None => corrections::apply(&mut corrections, t0, t1, h, &mut self.state),
        };
        self.contacts = report.contacts;
        self.self_contacts = report.self_contacts.contacts;
        self.steps += 1;
    }

    /// `substeps` steps: the next frame. Returns the divergence if the new state is invalid.
    pub fn advance_frame(&mut self) -> Result<(), Divergence> {
        self.frame_iterations.clear();
        for _ in 0..self.scene.substeps {
            self.step();
        }
        self.frame += 1;
        self.check_crossings();
        self.check()
    }

    /// With `[self_collision]` in the scene, counts crossing triangles ([`crate::crossing`], independent of
    /// the collision code) and schedules one warning, now, the first time there are any.
    fn check_crossings(&mut self) {
        if self.scene.self_collision.is_none() || self.crossing_seen {
            return;
        }
        let found = self.crossings.count_cloth(&self.state.x, &self.cloth);
        let Some((a, b)) = found.first else { return };
        self.crossing_seen = true;
        let (ta, tb) = (self.cloth.triangles[a as usize], self.cloth.triangles[b as usize]);
        let at = (self.state.x[ta[0] as usize] + self.state.x[tb[0] as usize]) * 0.5;
        let what = if self.self_collision.is_some() {
            "self-collision failed to keep them apart"
        } else {
            "self_collision.enabled = false"
        };
        let text = format!(
            "{} pair(s) of triangles cross at t = {:.3} s (first: triangles {a} and {b}, near [{:.3}, {:.3}, {:.3}] m; {what})",
            found.pairs,
            self.time(),
            at.x,
            at.y,
            at.z
        );
        let t = self.time();
        let at_index = self.schedule.iter().take_while(|e| e.time <= t).count();
        self.schedule.insert(at_index, Event { time: t, text, level: Level::Warn });
    }

    /// Checks the current state for divergence.
    pub fn check(&self) -> Result<(), Divergence> {
        let bad = |reason: String| Divergence { frame: self.frame, time: self.time(), reason };
        if let Some(i) = self.state.x.iter().position(|p| !p.is_finite()) {
            return Err(bad(format!("the position of node {i} is not finite")));
        }
        if let Some(i) = self.state.v.iter().position(|p| !p.is_finite()) {
            return Err(bad(format!("the velocity of node {i} is not finite")));
        }
        let strain = max_spring_strain(&self.cloth, &self.sweep, &self.state.x);
        let limit = self.scene.divergence_stretch;
        // NaN counts as over the limit.
        if (strain + 1.0).is_nan() || strain + 1.0 > limit {
            // 54.1 times, or 2.896e137 times: a blown-up run's ratio is not printed as 138 digits.
            let ratio = strain + 1.0;
            let ratio = if ratio < 1e6 { format!("{ratio:.1}") } else { format!("{ratio:.3e}") };
            return Err(bad(format!(
                "a spring is stretched to {ratio} times its rest length (limit {limit}, simulation.divergence_stretch){}",
                self.step_advice().map_or(String::new(), |a| format!("; {a}"))
            )));
        }
        Ok(())
    }

    /// Scheduled events up to and including time `t`, removed from the schedule.
    pub fn take_events(&mut self, t: f64) -> Vec<Event> {
        let n = self.schedule.iter().take_while(|e| e.time <= t + 1e-12).count();
        self.schedule.drain(..n).collect()
    }

    /// Energies of the current state, J.
    pub fn energy(&self) -> Energy {
        Energy::of(&self.cloth, &self.sweep, &self.state, self.scene.gravity)
    }

    /// Largest strain (l - l0) / l0 of the structural springs in the current state: how far the cloth itself
    /// is stretched (bending springs span two cells and stretch when the cloth folds, so they are left out).
    pub fn structural_strain(&self) -> f64 {
        max_structural_strain(&self.cloth, &self.sweep, &self.state.x, self.par)
    }

    /// Gershgorin bounds on the stiffest free node's frequency and damping rate.
    pub fn stability(&self) -> Stability {
        Stability::estimate(&self.cloth, self.damping)
    }

    /// The substeps that would bring the step under the stability limit of `kind`, if the current step is
    /// above it.
    pub fn suggested_substeps(&self, kind: IntegratorKind) -> Option<u64> {
        let st = self.stability();
        let limit = st.limit(kind)?;
        if limit <= 0.0 || self.h <= limit {
            return None;
        }
        st.substeps_for(kind, self.scene.frame_rate)
    }

    /// When the step is above the estimated stability limit of the scene's integrator: that, and the
    /// substeps that would bring it under (the likely cause of a blow-up, not the material).
    pub fn step_advice(&self) -> Option<String> {
        let kind = self.scene.integrator;
        let limit = self.stability().limit(kind)?;
        let substeps = self.suggested_substeps(kind)?;
        Some(format!(
            "the step h = {:.3e} s is above the estimated stability limit of {kind} ({limit:.3e} s): use substeps = \
             {substeps} or more (now {}), or substeps = \"auto\"",
            self.h, self.scene.substeps
        ))
    }

    /// The warning to give once the largest structural strain passes [`RUBBER_STRAIN`], with the likely
    /// cause; `None` below it.
    pub fn rubber_warning(&self, strain: f64) -> Option<String> {
        if strain.is_nan() || strain <= RUBBER_STRAIN {
            return None;
        }
        let hang = self.expected_hang();
        let expected = match hang {
            Some(h) => format!(" (hanging at rest it would stretch about {:.1} %)", 100.0 * h.strain),
            None => String::new(),
        };
        Some(format!(
            "the cloth stretched by {:.0} % at frame {} (t = {:.3} s), more than {:.0} %: it behaves like rubber{expected}. \
             {}",
            100.0 * strain,
            self.frame,
            self.time(),
            100.0 * RUBBER_STRAIN,
            match self.step_advice() {
                // Raising the stiffness would make an unstable step worse.
                Some(a) => format!("It is more likely unstable than soft: {a}"),
                None => "It is too soft for its weight: raise the stiffness (stretch_modulus, or stiffness per \
                         spring), lower the density (or node_mass), or set max_strain"
                    .to_owned(),
            }
        ))
    }

    /// What the cloth should do hanging at rest from its fixers: a strip of length L (the farthest any node
    /// is from a pinned one) stretches by rho g L^2 / (2 E_2D), most at the top, rho g L / E_2D; `None`
    /// when nothing holds it.
    pub fn expected_hang(&self) -> Option<Hang> {
        let c = &self.cloth;
        let pinned: Vec<DVec3> = (0..c.nodes()).filter(|&i| c.is_pinned(i)).map(|i| self.rest_position(i)).collect();
        if pinned.is_empty() || self.stretch_modulus <= 0.0 {
            return None;
        }
        let length = (0..c.nodes())
            .map(|i| {
                let p = self.rest_position(i);
                pinned.iter().map(|q| q.distance(p)).fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        let area = crate::material::total_area(&c.triangles, &self.rest);
        let rho = c.mass.iter().sum::<f64>() / area;
        let g = self.scene.gravity.length();
        Some(Hang {
            length,
            sag: rho * g * length * length / (2.0 * self.stretch_modulus),
            strain: rho * g * length / self.stretch_modulus,
        })
    }

    /// Node `i`'s position at t = 0, m.
    fn rest_position(&self, i: usize) -> DVec3 {
        self.rest[i]
    }

    /// The warning to give when the step is above the estimated limit for the scene's integrator.
    pub fn stability_warning(&self) -> Option<String> {
        let kind = self.scene.integrator;
        let st = self.stability();
        if kind == IntegratorKind::Explicit && st.damping_rate == 0.0 && st.omega_max > 0.0 {
            return Some(
                "explicit Euler gains energy at any step when there is no damping: expect the cloth to blow up; \
                 use symplectic, verlet or implicit, or add damping"
                    .into(),
            );
        }
        let limit = st.limit(kind)?;
        let substeps = self.suggested_substeps(kind)?;
        Some(format!(
            "the step h = {:.3e} s is above the estimated stability limit of {kind} ({:.3e} s, from the stiffest \
             node: w_max = {:.1} rad/s); use substeps = {substeps} or more (now {})",
            self.h, limit, st.omega_max, self.scene.substeps
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::SpringKind;

    fn sim(text: &str) -> Simulation {
        Simulation::build(Scene::parse(text, "t.toml", std::path::Path::new("."), "t", &[]).unwrap()).unwrap()
    }

    /// A blown-up run's stretch used to be printed with all its digits (a 138-digit number); large ratios are
    /// in scientific notation, ordinary ones keep one decimal.
    #[test]
    fn a_huge_stretch_is_said_in_scientific_notation() {
        let mut s = Simulation::build(Scene::default_scene(&[]).unwrap()).unwrap();
        let sp = &s.cloth.springs;
        let i = (0..sp.len()).find(|&i| sp.kind[i] == SpringKind::Structural).unwrap();
        let (a, b, rest) = (sp.a[i] as usize, sp.b[i] as usize, sp.rest[i]);
        for (stretch, scientific) in [(54.0, false), (2.5e137, true)] {
            s.state.x[b] = s.state.x[a] + glam::DVec3::X * rest * stretch;
            let reason = s.check().unwrap_err().reason;
            let said = reason.split("stretched to ").nth(1).and_then(|r| r.split(' ').next()).unwrap();
            let one_decimal = said.split_once('.').is_some_and(|(_, d)| d.len() == 1);
            assert_eq!(said.contains("e137"), scientific, "{reason}");
            assert!(scientific || one_decimal, "{reason}");
            assert!(said.len() < 12, "{reason}");
        }
    }

    #[test]
    fn hanging_scene_pins_one_edge_and_counts_springs() {
        let s = Simulation::build(Scene::default_scene(&[]).unwrap()).unwrap();
        assert_eq!(s.cloth.nodes(), 121);
        assert_eq!(s.cloth.pinned_count(), 11);
        // Cotton bends through the curvature energy (three rows a vertex), not springs.
        assert_eq!(s.cloth.springs.len(), 320);
        assert_eq!(s.cloth.bending.rows(), 3 * 121);
    }

    #[test]
    fn pinned_nodes_follow_their_fixer_and_carry_its_velocity() {
        let mut s =
            sim("[simulation]\nsubsteps = 4\n[cloth]\nmesh = { grid = { size = [2.0, 2.0], cells = [4, 4] } }\n\
             [[fixers]]\ncenter = [-1.0, 0.0, 0.0]\nhalf_extents = [0.1, 0.1, 1.1]\n\
             keyframes = [{ time = 1.0, center = [1.0, 2.0, 0.0], rotation = [0.0, 90.0, 0.0] }]\n");
        let held = s.fixers[0].nodes.clone();
        assert_eq!(held.len(), 5);
        for _ in 0..30 {
            s.advance_frame().unwrap();
            let t = s.time();
            let pose = s.fixers[0].track.pose_at(t);
            for (k, &i) in held.iter().enumerate() {
                let expected = pose.to_world(s.fixers[0].local[k]);
                assert!((s.state.x[i as usize] - expected).length() < 1e-12, "t = {t}");
            }
        }
        // Mid-motion the velocity is the box's: the centre moves at (2, 2, 0) m/s plus the rotation.
        let mid = held[2] as usize; // the middle node sits on the box's centre line (local z = 0)
        assert!((s.state.v[mid] - DVec3::new(2.0, 2.0, 0.0)).length() < 1e-6, "{}", s.state.v[mid]);
    }

    #[test]
    fn fixer_holding_nothing_is_a_scene_error() {
        let scene = Scene::parse(
            "[cloth]\nmesh = { grid = { size = [2.0, 2.0], cells = [2, 2] } }\n[[fixers]]\ncenter = [5.0, 5.0, 5.0]\n\
             half_extents = [0.1, 0.1, 0.1]\n",
            "t.toml",
            std::path::Path::new("."),
            "t",
            &[],
        )
        .unwrap();
        let e = Simulation::build(scene).err().unwrap();
        assert_eq!((e.key.as_str(), e.line), ("fixers[0]", Some(3)));
        assert!(e.message.contains("holds no cloth node"), "{e}");
    }

    #[test]
    fn self_collision_thickness_is_checked_against_the_shortest_rest_edge() {
        // Cells of 0.5 m: 0.2 m is allowed silently, 0.3 m warns (over half an edge), 0.6 m is an error.
        let text = |d: f64| {
            format!(
                "[cloth]\nmesh = {{ grid = {{ size = [2.0, 2.0], cells = [4, 4] }} }}\n[self_collision]\nthickness = {d}\n"
            )
        };
        let build =
            |d: f64| Simulation::build(Scene::parse(&text(d), "t.toml", std::path::Path::new("."), "t", &[]).unwrap());
        assert!(build(0.2).unwrap().warnings().iter().all(|w| !w.contains("self_collision")));
        let s = build(0.3).unwrap();
        assert!(s.warnings().iter().any(|w| w.contains("self_collision.thickness = 0.3")), "{:?}", s.warnings());
        assert!(s.self_collision.is_some());
        let e = build(0.6).err().unwrap();
        assert_eq!((e.key.as_str(), e.line), ("self_collision.thickness", Some(4)), "{e}");
        let e = Scene::parse(&format!("{}friction = -1.0\n", text(0.1)), "t.toml", std::path::Path::new("."), "t", &[])
            .err()
            .unwrap();
        assert_eq!((e.key.as_str(), e.line), ("self_collision.friction", Some(5)), "{e}");
    }

    #[test]
    fn stretch_limit_holds_every_spring_at_the_end_of_every_step() {
        // The seed's soft material (the default scene is cotton now, which never comes near the limit).
        let soft = ["cloth.max_strain=0.1", "cloth.node_mass=1.0", "cloth.stiffness=400.0", "cloth.damping=0.5"];
        let mut s = Simulation::build(Scene::default_scene(&soft.map(String::from)).unwrap()).unwrap();
        let mut limited = false;
        for _ in 0..120 {
            for _ in 0..s.scene.substeps {
                s.step();
                let strain = s.structural_strain();
                assert!(strain <= 0.1 + 1e-3, "strain {strain} at t = {}", s.time());
                limited |= strain > 0.09;
            }
        }
        assert!(limited, "the limit must actually be reached on this scene");
    }

    #[test]
    fn stability_estimate_is_the_gershgorin_bound_of_each_free_node() {
        // A chain 0 - 1 - 2 with node 0 pinned: node 1 has two springs (k1 + k2), node 2 one (k2), so the
        // bound is max(2 (k1 + k2) / m1, 2 k2 / m2) and the damping rate max((2 n d + c_a) / m).
        let x = [DVec3::ZERO, DVec3::X, 2.0 * DVec3::X];
        let (k1, k2, m1, m2) = (100.0, 300.0, 0.5, 0.25);
        let springs = vec![(0, 1, SpringKind::Structural, k1), (1, 2, SpringKind::Structural, k2)];
        let mut cloth = Cloth::from_parts(vec![1.0, m1, m2], springs, &x, vec![]);
        cloth.pin(0, 0);
        let (d, c_a) = (0.2, 0.05);
        cloth.air_drag = crate::cloth::AirDrag::Uniform(c_a);
        let st = Stability::estimate(&cloth, d);
        let omega2: f64 = (2.0 * (k1 + k2) / m1).max(2.0 * k2 / m2);
        assert_eq!(st.omega_max, omega2.sqrt());
        assert_eq!(st.damping_rate, ((2.0 * 2.0 * d + c_a) / m1).max((2.0 * d + c_a) / m2));
        // Symplectic Euler's limit is 2 / w_max (the damping limit 2 / rate is far above it here).
        assert_eq!(st.limit(IntegratorKind::Symplectic), Some(2.0 / omega2.sqrt()));
        assert_eq!(st.limit(IntegratorKind::Implicit), None);
        // Each node's own drag (several cloths): node 2's c_a is its own.
        cloth.air_drag = crate::cloth::AirDrag::PerNode(vec![0.0, c_a, 40.0]);
        let rate = Stability::estimate(&cloth, d).damping_rate;
        assert_eq!(rate, ((2.0 * 2.0 * d + c_a) / m1).max((2.0 * d + 40.0) / m2));
        assert!(rate > st.damping_rate);
        // Each spring's own damping (several cloths that differ): node 1 sums both of its springs' d.
        cloth.spring_damping = Some(vec![0.2, 3.0]);
        let rate = Stability::estimate(&cloth, d).damping_rate;
        assert_eq!(rate, ((2.0 * (0.2 + 3.0) + c_a) / m1).max((2.0 * 3.0 + 40.0) / m2));
        cloth.spring_damping = None;
        // Without damping, explicit Euler is never stable.
        cloth.air_drag = crate::cloth::AirDrag::Uniform(0.0);
        assert_eq!(Stability::estimate(&cloth, 0.0).limit(IntegratorKind::Explicit), Some(0.0));
    }
}
