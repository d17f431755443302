//! Recording to Rerun: the only module that speaks Rerun. It reads a [`Simulation`] and logs entities.
//!
//! Timelines: `frame` (sequence) and `sim_time` (seconds); no wall-clock timeline, so the same run gives the
//! same data. The entity layout is part of drape's interface (`<prefix>` is empty for a single run and
//! `<integrator>/` in a comparison):
//!
//! ```text
//! <prefix>world/cloth                       Mesh3D: indices, colour static; positions, normals per frame
//! <prefix>world/cloth/springs/<kind>        LineStrips3D per frame, coloured by strain
//! <prefix>world/cloth/pinned                Points3D per frame
//! <prefix>world/fixers/<i>                  Boxes3D, pose per frame
//! <prefix>world/colliders/<i>               Boxes3D (plane, box) or Ellipsoids3D (sphere)
//! <prefix>world/wind                        Arrows3D per frame, empty while the wind is off
//! <prefix>metrics/energy/{kinetic,gravitational,elastic,total}   Scalars, J
//! <prefix>metrics/strain/max                Scalars
//! <prefix>metrics/solver/iterations         Scalars (implicit, xpbd): mean iterations per step in the frame
//! <prefix>events                            TextLog
//! ```
//!
//! Only topology and styling are logged static; everything that changes is logged on the timelines (static
//! data would shadow it).

pub mod blueprint;
pub mod read;

use crate::cloth::SpringKind;
use crate::collider::Shape;
use crate::mesh::vertex_normals;
use crate::sim::{Event, Level, Simulation};
use anyhow::{Context, Result};
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::path::PathBuf;

/// Application id of every drape recording.
pub const APP_ID: &str = "drape";

/// Where a recording goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Sink {
    /// An `.rrd` file.
    File(PathBuf),
    /// A viewer spawned for the run (needs `rerun` on PATH).
    Spawn,
    /// A running viewer at this gRPC URL (`None`: the default local viewer).
    Connect(Option<String>),
}

/// Which springs are drawn as lines.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpringLines {
    /// Every kind.
    All,
    /// Structural springs only.
    Structural,
    /// None.
    None,
}

impl SpringLines {
    /// Above this many springs, `auto` draws none: lines dominate the recording's cost.
    pub const AUTO_LIMIT: usize = 20_000;

    /// Parses `all`, `structural`, `none`.
    pub fn parse(s: &str) -> Result<SpringLines, String> {
        match s {
            "all" => Ok(SpringLines::All),
            "structural" => Ok(SpringLines::Structural),
            "none" => Ok(SpringLines::None),
            _ => Err(format!("unknown spring drawing \"{s}\": use all, structural or none")),
        }
    }

    fn draws(self, kind: SpringKind) -> bool {
        match self {
            SpringLines::All => true,
            SpringLines::Structural => kind == SpringKind::Structural,
            SpringLines::None => false,
        }
    }
}

/// Opens a recording stream to a sink, with drape's blueprint, the wall-clock timeline off and a recording id
/// derived from `name` (so two runs of the same scene produce the same ids).
pub fn open_stream(sink: &Sink, name: &str, bp: rerun::blueprint::Blueprint) -> Result<RecordingStream> {
    let builder = RecordingStreamBuilder::new(APP_ID)
        .recording_id(format!("drape-{name}"))
        .recording_name(name)
        .with_blueprint(bp);
    let rec = match sink {
        Sink::File(path) => builder.save(path).with_context(|| format!("cannot write {}", path.display()))?,
        Sink::Spawn => builder.spawn().context("cannot spawn the Rerun viewer (is `rerun` on PATH?)")?,
        Sink::Connect(None) => builder.connect_grpc().context("cannot connect to the Rerun viewer")?,
        Sink::Connect(Some(url)) => {
            builder.connect_grpc_opts(url.clone()).with_context(|| format!("cannot connect to {url}"))?
        }
    };
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    Ok(rec)
}

/// Flushes and closes a stream so a file gets its footer.
pub fn close_stream(rec: RecordingStream) -> Result<()> {
    rec.flush_blocking().context("cannot flush the recording")?;
    drop(rec);
    Ok(())
}

/// Logs one simulation's entities under a prefix.
pub struct Recorder {
    rec: RecordingStream,
    prefix: String,
    springs: SpringLines,
    normals: Vec<[f32; 3]>,
    positions: Vec<[f32; 3]>,
    wind_origin: [f32; 3],
}

/// sRGB for a strain: grey at rest, towards red when stretched, towards blue when compressed.
pub fn strain_color(strain: f64) -> [u8; 3] {
    let t = (strain / 0.25).clamp(-1.0, 1.0) as f32;
    let grey = [200.0f32, 200.0, 200.0];
    let target = if t >= 0.0 { [230.0, 40.0, 30.0] } else { [40.0, 90.0, 230.0] };
    let a = t.abs();
    [0, 1, 2].map(|i| (grey[i] + (target[i] - grey[i]) * a) as u8)
}

impl Recorder {
    /// A recorder writing to `rec` under `prefix` (empty, or ending in `/`).
    pub fn new(rec: RecordingStream, prefix: &str, springs: SpringLines) -> Recorder {
        Recorder {
            rec,
            prefix: prefix.to_owned(),
            springs,
            normals: Vec::new(),
            positions: Vec::new(),
            wind_origin: [0.0; 3],
        }
    }

    /// The stream (to share it with other recorders in a comparison).
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    fn path(&self, p: &str) -> String {
        format!("{}{p}", self.prefix)
    }

    fn set_time(&self, frame: u64, t: f64) {
        self.rec.set_time_sequence("frame", frame as i64);
        self.rec.set_duration_secs("sim_time", t);
    }

    /// Topology and styling, logged static once.
    pub fn log_static(&mut self, sim: &Simulation) -> Result<()> {
        let rec = &self.rec;
        if self.prefix.is_empty() {
            rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Y_UP())?;
        }
        let c = sim.scene.color;
        rec.log_static(
            self.path("world/cloth"),
            &rerun::Mesh3D::update_fields()
                .with_triangle_indices(sim.cloth.triangles.iter().map(|t| rerun::TriangleIndices::from(*t)))
                .with_albedo_factor(rerun::Rgba32::from_rgb(c[0], c[1], c[2]))
                .with_face_rendering(rerun::components::MeshFaceRendering::DoubleSided),
        )?;
        rec.log_static(
            self.path("world/cloth/pinned"),
            &rerun::Points3D::update_fields().with_radii([0.008 * extent(sim) as f32]).with_colors([[255u8, 200, 40]]),
        )?;
        for kind in SpringKind::ALL {
            if self.springs.draws(kind) && sim.cloth.springs.count(kind) > 0 {
                rec.log_static(
                    self.path(&format!("world/cloth/springs/{}", kind.name())),
                    &rerun::LineStrips3D::update_fields().with_radii([rerun::Radius::new_ui_points(1.0)]),
                )?;
            }
        }
        for (i, f) in sim.fixers.iter().enumerate() {
            rec.log_static(
                self.path(&format!("world/fixers/{i}")),
                &rerun::Boxes3D::update_fields()
                    .with_half_sizes([f.half_extents.as_vec3().to_array()])
                    .with_colors([[240u8, 160, 40]])
                    .with_labels([format!("fixer {i}")]),
            )?;
        }
        let size = extent(sim) as f32;
        for (i, col) in sim.colliders.iter().enumerate() {
            let path = self.path(&format!("world/colliders/{i}"));
            let colour = [[150u8, 150, 150]];
            match col.shape {
                Shape::Plane { .. } => rec.log_static(
                    path.as_str(),
                    &rerun::Boxes3D::update_fields()
                        .with_half_sizes([[2.0 * size, 0.001, 2.0 * size]])
                        .with_colors(colour)
                        .with_fill_mode(rerun::FillMode::Solid),
                )?,
                Shape::Sphere { radius } => rec.log_static(
                    path.as_str(),
                    &rerun::Ellipsoids3D::update_fields()
                        .with_half_sizes([[radius as f32; 3]])
                        .with_colors(colour)
                        .with_fill_mode(rerun::FillMode::Solid),
                )?,
                Shape::Box { half_extents } => rec.log_static(
                    path.as_str(),
                    &rerun::Boxes3D::update_fields()
                        .with_half_sizes([half_extents.as_vec3().to_array()])
                        .with_colors(colour)
                        .with_fill_mode(rerun::FillMode::Solid),
                )?,
            }
        }
        // In a comparison, every metric's series is named by its integrator so overlaid plots tell them apart.
        let run = self.prefix.trim_end_matches('/');
        if !run.is_empty() {
            for m in ["energy/kinetic", "energy/gravitational", "energy/elastic", "energy/total", "strain/max", "solver/iterations"] {
                rec.log_static(self.path(&format!("metrics/{m}")), &rerun::SeriesLines::new().with_names([run]))?;
            }
        }
        // The wind arrow starts above the cloth's centre.
        let (lo, hi) = bounds(sim);
        let centre = (lo + hi) * 0.5;
        self.wind_origin = [centre.x as f32, (hi.y + 0.25 * size as f64) as f32, centre.z as f32];
        Ok(())
    }

    /// Everything that changes, at the simulation's current frame.
    pub fn log_frame(&mut self, sim: &Simulation) -> Result<()> {
        self.set_time(sim.frame, sim.time());
        let rec = &self.rec;
        let x = &sim.state.x;
        self.positions.clear();
        self.positions.extend(x.iter().map(|p| p.as_vec3().to_array()));
        vertex_normals(&sim.cloth.triangles, x, &mut self.normals);
        rec.log(
            self.path("world/cloth"),
            &rerun::Mesh3D::update_fields()
                .with_vertex_positions(self.positions.iter().copied())
                .with_vertex_normals(self.normals.iter().copied()),
        )?;
        let pinned: Vec<[f32; 3]> = (0..sim.cloth.nodes())
            .filter(|&i| sim.cloth.is_pinned(i))
            .map(|i| self.positions[i])
            .collect();
        rec.log(self.path("world/cloth/pinned"), &rerun::Points3D::update_fields().with_positions(pinned))?;
        let s = &sim.cloth.springs;
        for kind in SpringKind::ALL {
            if !self.springs.draws(kind) || s.count(kind) == 0 {
                continue;
            }
            let mut strips = Vec::new();
            let mut colors = Vec::new();
            for i in (0..s.len()).filter(|&i| s.kind[i] == kind) {
                let (a, b) = (s.a[i] as usize, s.b[i] as usize);
                strips.push([self.positions[a], self.positions[b]]);
                let strain = if s.rest[i] > 0.0 { x[a].distance(x[b]) / s.rest[i] - 1.0 } else { 0.0 };
                colors.push(rerun::Color::from_rgb(strain_color(strain)[0], strain_color(strain)[1], strain_color(strain)[2]));
            }
            rec.log(
                self.path(&format!("world/cloth/springs/{}", kind.name())),
                &rerun::LineStrips3D::update_fields().with_strips(strips).with_colors(colors),
            )?;
        }
        let t = sim.time();
        for (i, f) in sim.fixers.iter().enumerate() {
            let pose = f.track.pose_at(t);
            rec.log(
                self.path(&format!("world/fixers/{i}")),
                &rerun::Boxes3D::update_fields()
                    .with_centers([pose.center.as_vec3().to_array()])
                    .with_quaternions([quat(pose.rotation)]),
            )?;
        }
        for (i, col) in sim.colliders.iter().enumerate() {
            if sim.frame > 0 && !col.track.moves() {
                continue;
            }
            let pose = col.track.pose_at(t);
            let mut rotation = pose.rotation;
            if let Shape::Plane { normal } = col.shape {
                // The thin box is drawn with its local Y along the plane's normal.
                rotation = pose.rotation * glam::DQuat::from_rotation_arc(glam::DVec3::Y, normal);
            }
            let path = self.path(&format!("world/colliders/{i}"));
            let (c, q) = (pose.center.as_vec3().to_array(), quat(rotation));
            match col.shape {
                Shape::Sphere { .. } => rec.log(
                    path,
                    &rerun::Ellipsoids3D::update_fields().with_centers([c]).with_quaternions([q]),
                )?,
                _ => rec.log(path, &rerun::Boxes3D::update_fields().with_centers([c]).with_quaternions([q]))?,
            }
        }
        let wind = sim.wind.at(t);
        let vectors: Vec<[f32; 3]> = if wind.enabled { vec![wind.velocity.as_vec3().to_array()] } else { vec![] };
        let origins: Vec<[f32; 3]> = if wind.enabled { vec![self.wind_origin] } else { vec![] };
        rec.log(
            self.path("world/wind"),
            &rerun::Arrows3D::from_vectors(vectors).with_origins(origins).with_colors([[120u8, 220, 255]]),
        )?;
        let e = sim.energy();
        for (name, value) in [
            ("kinetic", e.kinetic),
            ("gravitational", e.gravitational),
            ("elastic", e.elastic),
            ("total", e.total()),
        ] {
            rec.log(self.path(&format!("metrics/energy/{name}")), &rerun::Scalars::single(value))?;
        }
        rec.log(self.path("metrics/strain/max"), &rerun::Scalars::single(sim.max_strain()))?;
        if !sim.frame_iterations.is_empty() {
            let mean = sim.frame_iterations.iter().map(|&i| i as f64).sum::<f64>() / sim.frame_iterations.len() as f64;
            rec.log(self.path("metrics/solver/iterations"), &rerun::Scalars::single(mean))?;
        }
        Ok(())
    }

    /// Event lines at a frame.
    pub fn log_events(&self, frame: u64, t: f64, events: &[Event]) -> Result<()> {
        self.set_time(frame, t);
        for e in events {
            let level = match e.level {
                Level::Info => rerun::TextLogLevel::INFO,
                Level::Warn => rerun::TextLogLevel::WARN,
                Level::Error => rerun::TextLogLevel::ERROR,
            };
            self.rec.log(self.path("events"), &rerun::TextLog::new(e.text.clone()).with_level(level))?;
        }
        Ok(())
    }

    /// Flushes and closes the stream.
    pub fn finish(self) -> Result<()> {
        close_stream(self.rec)
    }
}

fn quat(q: glam::DQuat) -> rerun::Quaternion {
    let q = q.as_quat();
    rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w])
}

/// Axis-aligned bounds of the cloth's current positions, m.
pub fn bounds(sim: &Simulation) -> (glam::DVec3, glam::DVec3) {
    let mut lo = glam::DVec3::splat(f64::INFINITY);
    let mut hi = glam::DVec3::splat(f64::NEG_INFINITY);
    for p in &sim.state.x {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    (lo, hi)
}

/// The cloth's largest extent, m (at least 1 mm).
pub fn extent(sim: &Simulation) -> f64 {
    let (lo, hi) = bounds(sim);
    (hi - lo).max_element().max(1e-3)
}
