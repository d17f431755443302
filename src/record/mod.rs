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
//! data would shadow it). [`Recorder`] logs the static part and the events itself, and each frame through
//! [`frame::FrameWriter`], between two frames of the simulation. A file is written by [`sink::RrdFile`].

pub mod blueprint;
pub mod frame;
pub mod read;
pub mod sink;

use crate::cloth::SpringKind;
use crate::collider::Shape;
use crate::sim::{Event, Level, Simulation};
use anyhow::{Context, Result};
use frame::FrameWriter;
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

/// An open recording: Rerun's stream and, for a file, the [`sink::Pump`] that writes it.
#[derive(Clone)]
pub struct Stream {
    /// Where everything is logged.
    pub rec: RecordingStream,
    /// Writes the file's pending messages (see [`sink`]); `None` for a viewer.
    pub pump: Option<sink::Pump>,
}

/// Opens a recording stream to a sink, with drape's blueprint, the wall-clock timeline off and a recording id
/// derived from `name` (so two runs of the same scene produce the same ids). A file is LZ4-compressed when
/// `compress` says so (see [`sink`] for why it is not by default).
pub fn open_stream(sink: &Sink, name: &str, bp: rerun::blueprint::Blueprint, compress: bool) -> Result<Stream> {
    let builder = RecordingStreamBuilder::new(APP_ID)
        .recording_id(format!("drape-{name}"))
        .recording_name(name)
        .with_blueprint(bp);
    let mut pump = None;
    let rec = match sink {
        Sink::File(path) => {
            let (file, writer) = sink::RrdFile::create(path, compress)?;
            let rec = builder.batcher_config(file_batcher()).buffered()?;
            rec.set_sink(Box::new(file));
            pump = Some(writer);
            rec
        }
        Sink::Spawn => builder.spawn().context("cannot spawn the Rerun viewer (is `rerun` on PATH?)")?,
        Sink::Connect(None) => builder.connect_grpc().context("cannot connect to the Rerun viewer")?,
        Sink::Connect(Some(url)) => {
            builder.connect_grpc_opts(url.clone()).with_context(|| format!("cannot connect to {url}"))?
        }
    };
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    Ok(Stream { rec, pump })
}

/// Flushes and closes a stream so a file gets its footer.
pub fn close_stream(stream: Stream) -> Result<()> {
    let Stream { rec, pump } = stream;
    rec.flush_blocking().context("cannot flush the recording")?;
    drop(rec);
    // The file is finished when the last handle on its sink goes; a failure on the way shows here.
    match pump {
        Some(p) => p.write_pending(),
        None => Ok(()),
    }
}

/// sRGB for a strain: grey at rest, towards red when stretched, towards blue when compressed.
pub fn strain_color(strain: f64) -> [u8; 3] {
    let t = (strain / 0.25).clamp(-1.0, 1.0) as f32;
    let grey = [200.0f32, 200.0, 200.0];
    let target = if t >= 0.0 { [230.0, 40.0, 30.0] } else { [40.0, 90.0, 230.0] };
    let a = t.abs();
    [0, 1, 2].map(|i| (grey[i] + (target[i] - grey[i]) * a) as u8)
}

/// Logs one simulation under a prefix: the static topology and styling, then frames and events, all from
/// the caller's thread (frames through a [`FrameWriter`]).
pub struct Recorder {
    rec: RecordingStream,
    pump: Option<sink::Pump>,
    prefix: String,
    springs: SpringLines,
    frames: Option<FrameWriter>,
}

impl Recorder {
    /// A recorder writing to `stream` under `prefix` (empty, or ending in `/`).
    pub fn new(stream: Stream, prefix: &str, springs: SpringLines) -> Recorder {
        Recorder { rec: stream.rec, pump: stream.pump, prefix: prefix.to_owned(), springs, frames: None }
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
        self.frames = Some(self.frame_writer(sim));
        // Frames reach the sink as chunks of their own, around the batcher: the static part (the triangles
        // above all) goes first, or a viewer reading the file meets positions before their triangles.
        rec.flush_blocking().context("cannot flush the recording")?;
        Ok(())
    }

    fn frame_writer(&self, sim: &Simulation) -> FrameWriter {
        // The wind arrow starts above the cloth's centre.
        let (lo, hi) = bounds(sim);
        let centre = (lo + hi) * 0.5;
        let wind_origin = [centre.x as f32, (hi.y + 0.25 * extent(sim)) as f32, centre.z as f32];
        FrameWriter::new(self.rec.clone(), self.pump.clone(), &self.prefix, self.springs, sim, wind_origin)
    }

    /// Everything that changes, at the simulation's current frame. Returns the largest structural strain
    /// (l - l0) / l0 it logged.
    pub fn log_frame(&mut self, sim: &Simulation) -> Result<f64> {
        if self.frames.is_none() {
            self.frames = Some(self.frame_writer(sim));
        }
        self.frames.as_mut().expect("just made").log(sim)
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

    /// Sends the rows gathered (see [`frame::ROWS_PER_SEND`]), then flushes and closes the stream.
    pub fn finish(mut self) -> Result<()> {
        let rows = self.send_rows();
        // The frame writer's handle on the stream goes first, so closing it finishes the file.
        drop(self.frames.take());
        let Recorder { rec, pump, .. } = self;
        match (rows, close_stream(Stream { rec, pump })) {
            (Err(sent), Err(closed)) => Err(anyhow::anyhow!("{sent:#}; closing the recording failed too: {closed:#}")),
            (rows, closed) => rows.and(closed),
        }
    }

    /// Sends the rows of small entities gathered so far (their frames are gathered and sent as columns,
    /// [`frame::ROWS_PER_SEND`] at a time). [`Recorder::finish`] does; a recorder that shares its stream
    /// (a comparison's) must before it goes.
    pub fn send_rows(&mut self) -> Result<()> {
        self.frames.as_mut().map_or(Ok(()), |f| f.send_rows())
    }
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
