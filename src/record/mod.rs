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
use crate::forces::{map_into, Parallel};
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

/// How a file recording batches its rows into chunks: small chunks, flushed often.
///
/// Rerun keeps every byte in flight between the logging call and the file in memory, and a little metadata
/// per chunk until the footer is written; with its default (2 MiB or 200 ms per flush, up to 100 MiB in
/// flight) the peak memory of a long run kept growing. Flushing every 64 KiB or 50 ms and applying back
/// pressure above 16 MiB keeps it flat (see BENCHMARKS.md). The `RERUN_FLUSH_*` environment variables still
/// override it.
pub fn file_batcher() -> rerun::log::ChunkBatcherConfig {
    let config = rerun::log::ChunkBatcherConfig {
        flush_tick: std::time::Duration::from_millis(50),
        flush_num_bytes: 64 * 1024,
        max_bytes_in_flight: 16 * 1024 * 1024,
        ..rerun::log::ChunkBatcherConfig::DEFAULT
    };
    config.apply_env().unwrap_or(config)
}

/// Opens a recording stream to a sink, with drape's blueprint, the wall-clock timeline off and a recording id
/// derived from `name` (so two runs of the same scene produce the same ids).
pub fn open_stream(sink: &Sink, name: &str, bp: rerun::blueprint::Blueprint) -> Result<RecordingStream> {
    let builder = RecordingStreamBuilder::new(APP_ID)
        .recording_id(format!("drape-{name}"))
        .recording_name(name)
        .with_blueprint(bp);
    let rec = match sink {
        Sink::File(path) => builder
            .batcher_config(file_batcher())
            .save(path)
            .with_context(|| format!("cannot write {}", path.display()))?,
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

/// Logs one simulation's entities under a prefix. Buffers and entity paths are kept from frame to frame.
pub struct Recorder {
    rec: RecordingStream,
    prefix: String,
    springs: SpringLines,
    normals: Vec<[f32; 3]>,
    normal_sums: Vec<glam::DVec3>,
    positions: Vec<[f32; 3]>,
    wind_origin: [f32; 3],
    /// Pinned nodes (fixed after build), found on the first frame.
    pinned: Option<Vec<usize>>,
    /// Springs of each kind, in order (fixed after build), found on the first frame.
    kinds: Option<Vec<(SpringKind, String, Vec<usize>)>>,
    paths: Paths,
}

/// Entity paths logged every frame, built once.
struct Paths {
    cloth: String,
    pinned: String,
    fixers: Vec<String>,
    colliders: Vec<String>,
    wind: String,
    energy: [String; 4],
    strain: String,
    iterations: String,
}

impl Paths {
    fn new(prefix: &str) -> Paths {
        let p = |s: &str| format!("{prefix}{s}");
        Paths {
            cloth: p("world/cloth"),
            pinned: p("world/cloth/pinned"),
            fixers: Vec::new(),
            colliders: Vec::new(),
            wind: p("world/wind"),
            energy: ["kinetic", "gravitational", "elastic", "total"].map(|e| p(&format!("metrics/energy/{e}"))),
            strain: p("metrics/strain/max"),
            iterations: p("metrics/solver/iterations"),
        }
    }
}

/// Area-weighted vertex normals, as [`crate::mesh::vertex_normals`] computes them (the same sums in the same
/// order, so the same bits), into reused buffers: each triangle's normal (times twice its area) once, then
/// each node sums its triangles in ascending order; both passes on rayon's pool for large meshes.
fn normals_into(
    cloth: &crate::cloth::Cloth,
    x: &[glam::DVec3],
    par: Parallel,
    per_triangle: &mut Vec<glam::DVec3>,
    out: &mut Vec<[f32; 3]>,
) {
    let tris = &cloth.triangles;
    per_triangle.resize(tris.len(), glam::DVec3::ZERO);
    map_into(par, per_triangle, |t, n| {
        let [a, b, c] = tris[t].map(|i| x[i as usize]);
        *n = (b - a).cross(c - a);
    });
    let per_triangle = &per_triangle[..];
    out.resize(x.len(), [0.0; 3]);
    map_into(par, out, |i, o| {
        let mut sum = glam::DVec3::ZERO;
        for &t in cloth.adjacency.triangles.of(i) {
            sum += per_triangle[t as usize];
        }
        *o = sum.try_normalize().unwrap_or(glam::DVec3::Y).as_vec3().to_array();
    });
}

/// A batch of 3-vectors as the Arrow array Rerun stores them (a fixed-size list of three f32), built from
/// one flat copy.
fn vec3_batch(v: &[[f32; 3]], descriptor: rerun::ComponentDescriptor) -> rerun::SerializedComponentBatch {
    use rerun::external::arrow::array::{FixedSizeListArray, Float32Array};
    use rerun::external::arrow::datatypes::{DataType, Field};
    use std::sync::Arc;
    let flat: Vec<f32> = v.as_flattened().to_vec();
    let values = Float32Array::new(flat.into(), None);
    let item = Arc::new(Field::new("item", DataType::Float32, false));
    rerun::SerializedComponentBatch::new(Arc::new(FixedSizeListArray::new(item, 3, Arc::new(values), None)), descriptor)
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
            normal_sums: Vec::new(),
            positions: Vec::new(),
            wind_origin: [0.0; 3],
            pinned: None,
            kinds: None,
            paths: Paths::new(prefix),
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
            for m in [
                "energy/kinetic",
                "energy/gravitational",
                "energy/elastic",
                "energy/total",
                "strain/max",
                "solver/iterations",
            ] {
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
        normals_into(&sim.cloth, x, sim.par, &mut self.normal_sums, &mut self.normals);
        let paths = &mut self.paths;
        // Straight into Arrow arrays: Rerun's own serializer goes through an iterator per float.
        rec.log(
            paths.cloth.as_str(),
            &[
                vec3_batch(&self.positions, rerun::Mesh3D::descriptor_vertex_positions()),
                vec3_batch(&self.normals, rerun::Mesh3D::descriptor_vertex_normals()),
            ],
        )?;
        let cloth = &sim.cloth;
        let pinned = self.pinned.get_or_insert_with(|| (0..cloth.nodes()).filter(|&i| cloth.is_pinned(i)).collect());
        let positions = &self.positions;
        rec.log(
            paths.pinned.as_str(),
            &rerun::Points3D::update_fields().with_positions(pinned.iter().map(|&i| positions[i])),
        )?;
        let s = &cloth.springs;
        let prefix = &self.prefix;
        let lines = self.springs;
        let kinds = self.kinds.get_or_insert_with(|| {
            SpringKind::ALL
                .into_iter()
                .filter(|&k| lines.draws(k) && s.count(k) > 0)
                .map(|k| {
                    let path = format!("{prefix}world/cloth/springs/{}", k.name());
                    (k, path, (0..s.len()).filter(|&i| s.kind[i] == k).collect())
                })
                .collect()
        });
        for (_, path, springs) in kinds.iter() {
            let strips = springs.iter().map(|&i| [positions[s.a[i] as usize], positions[s.b[i] as usize]]);
            let colors = springs.iter().map(|&i| {
                let (a, b) = (s.a[i] as usize, s.b[i] as usize);
                let strain = if s.rest[i] > 0.0 { x[a].distance(x[b]) / s.rest[i] - 1.0 } else { 0.0 };
                let [r, g, b] = strain_color(strain);
                rerun::Color::from_rgb(r, g, b)
            });
            rec.log(path.as_str(), &rerun::LineStrips3D::update_fields().with_strips(strips).with_colors(colors))?;
        }
        let t = sim.time();
        for (i, f) in sim.fixers.iter().enumerate() {
            if paths.fixers.len() <= i {
                paths.fixers.push(format!("{prefix}world/fixers/{i}"));
            }
            let pose = f.track.pose_at(t);
            rec.log(
                paths.fixers[i].as_str(),
                &rerun::Boxes3D::update_fields()
                    .with_centers([pose.center.as_vec3().to_array()])
                    .with_quaternions([quat(pose.rotation)]),
            )?;
        }
        for (i, col) in sim.colliders.iter().enumerate() {
            if sim.frame > 0 && !col.track.moves() {
                continue;
            }
            while paths.colliders.len() <= i {
                paths.colliders.push(format!("{prefix}world/colliders/{}", paths.colliders.len()));
            }
            let pose = col.track.pose_at(t);
            let mut rotation = pose.rotation;
            if let Shape::Plane { normal } = col.shape {
                // The thin box is drawn with its local Y along the plane's normal.
                rotation = pose.rotation * glam::DQuat::from_rotation_arc(glam::DVec3::Y, normal);
            }
            let path = paths.colliders[i].as_str();
            let (c, q) = (pose.center.as_vec3().to_array(), quat(rotation));
            match col.shape {
                Shape::Sphere { .. } => {
                    rec.log(path, &rerun::Ellipsoids3D::update_fields().with_centers([c]).with_quaternions([q]))?
                }
                _ => rec.log(path, &rerun::Boxes3D::update_fields().with_centers([c]).with_quaternions([q]))?,
            }
        }
        let wind = sim.wind.at(t);
        let vectors: Vec<[f32; 3]> = if wind.enabled { vec![wind.velocity.as_vec3().to_array()] } else { vec![] };
        let origins: Vec<[f32; 3]> = if wind.enabled { vec![self.wind_origin] } else { vec![] };
        rec.log(
            paths.wind.as_str(),
            &rerun::Arrows3D::from_vectors(vectors).with_origins(origins).with_colors([[120u8, 220, 255]]),
        )?;
        let e = sim.energy();
        for (path, value) in paths.energy.iter().zip([e.kinetic, e.gravitational, e.elastic, e.total()]) {
            rec.log(path.as_str(), &rerun::Scalars::single(value))?;
        }
        rec.log(paths.strain.as_str(), &rerun::Scalars::single(sim.max_strain()))?;
        if !sim.frame_iterations.is_empty() {
            let mean = sim.frame_iterations.iter().map(|&i| i as f64).sum::<f64>() / sim.frame_iterations.len() as f64;
            rec.log(paths.iterations.as_str(), &rerun::Scalars::single(mean))?;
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
