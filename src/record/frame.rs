//! The per-frame half of the recorder: everything that changes, read from the simulation's state between
//! two frames: positions in f32 and their normals ([`crate::normals`]), pinned nodes, poses, the wind, the
//! energies and the largest strain, handed to Rerun as batches.
//!
//! ```text
//! normals   n_i = normalize( sum over the triangles t of node i of (x_b - x_a) x (x_c - x_a) )   (area-weighted)
//! energy    kinetic sum m v^2 / 2, gravitational sum -m g . x, elastic sum k (l - l0)^2 / 2          J
//! strain    max over structural springs of l / l0 - 1
//! ```
//!
//! It runs on the simulation's thread while the simulation waits, with three tasks side by side on the
//! simulation's rayon pool: the normals, the energies and strain, and writing the previous frame's messages
//! to the file ([`super::sink::Pump`]). The mesh goes to Rerun as a chunk of its own
//! (`RecordingStream::send_columns`), whose Arrow arrays are the buffers the normals pass filled.
//!
//! Why not a thread of its own, overlapping the next steps: that works where a core is spare, but on a
//! machine whose cores all simulate, such a thread (Rerun's file writer too) preempts a simulation thread
//! in the middle of a step, every other thread then waits for it at the step's join, and a frame cost about
//! twice its own CPU time. At 128^2 nodes on 2 cores that design added 48 % to a frame, this one about
//! 17 % (BENCHMARKS.md).

use super::sink::Pump;
use crate::cloth::SpringKind;
use crate::collider::Shape;
use crate::forces::{energy_and_strain, Parallel};
use crate::normals::Normals;
use crate::sim::Simulation;
use anyhow::Result;
use rerun::external::arrow::buffer::ScalarBuffer;
use rerun::RecordingStream;

use super::{strain_color, SpringLines};

/// Logs frames under a prefix. Buffers and entity paths are kept from frame to frame.
pub struct FrameWriter {
    rec: RecordingStream,
    /// Writes the file's pending messages (the previous frame's), beside this frame's passes.
    pump: Option<Pump>,
    prefix: String,
    springs: SpringLines,
    shading: Normals,
    wind_origin: [f32; 3],
    /// Pinned nodes (fixed after build), found on the first frame.
    pinned: Option<Vec<usize>>,
    /// Springs of each kind, in order (fixed after build), found on the first frame.
    kinds: Option<Vec<(SpringKind, String, Vec<usize>)>>,
    paths: Paths,
}

impl FrameWriter {
    /// A writer to `rec` under `prefix` for the frames of `sim`, with the wind arrow starting at `wind_origin`.
    pub fn new(
        rec: RecordingStream,
        pump: Option<Pump>,
        prefix: &str,
        springs: SpringLines,
        sim: &Simulation,
        wind_origin: [f32; 3],
    ) -> Self {
        FrameWriter {
            rec,
            pump,
            prefix: prefix.to_owned(),
            springs,
            shading: Normals::new(sim.cloth.nodes(), &sim.cloth.triangles),
            wind_origin,
            pinned: None,
            kinds: None,
            paths: Paths::new(prefix),
        }
    }

    /// Everything that changes, at the simulation's current frame. Returns the largest structural strain
    /// logged (so a run's summary need not measure it again).
    pub fn log(&mut self, sim: &Simulation) -> Result<f64> {
        let (frame, time) = (sim.frame, sim.time());
        self.rec.set_time_sequence("frame", frame as i64);
        self.rec.set_duration_secs("sim_time", time);
        let rec = &self.rec;
        let x = &sim.state.x;
        // The normals and the energies are independent passes: on a parallel simulation, side by side.
        let (mut positions, mut normals) = (Vec::with_capacity(3 * x.len()), Vec::with_capacity(3 * x.len()));
        let shading = &mut self.shading;
        let mut mesh = || shading.compute(x, &mut positions, &mut normals, sim.par);
        let metrics = || energy_and_strain(&sim.cloth, &sim.state, sim.scene.gravity, sim.par);
        let pump = self.pump.as_ref();
        let write = || pump.map_or(Ok(()), |p| p.write_pending());
        let (written, ((), (e, strain))) = match sim.par {
            Parallel::Yes => rayon::join(write, || rayon::join(mesh, metrics)),
            Parallel::No => (write(), (mesh(), metrics())),
        };
        written?;
        // The buffers become Rerun's Arrow arrays as they are (no copy); the positions are read back from
        // them below.
        let (positions, normals) = (ScalarBuffer::from(positions), ScalarBuffer::from(normals));
        let paths = &mut self.paths;
        // One row, sent as a chunk of its own: the batcher passes it on as it is, where it would copy a
        // logged row's arrays into a chunk of its own.
        let n = x.len();
        rec.send_columns(
            paths.cloth.as_str(),
            [
                rerun::TimeColumn::new_sequence("frame", [frame as i64]),
                rerun::TimeColumn::new_duration_secs("sim_time", [time]),
            ],
            [
                vec3_batch(positions.clone(), rerun::Mesh3D::descriptor_vertex_positions()).partitioned([n])?,
                vec3_batch(normals, rerun::Mesh3D::descriptor_vertex_normals()).partitioned([n])?,
            ],
        )?;
        let positions = positions.as_chunks::<3>().0;
        let cloth = &sim.cloth;
        let pinned = self.pinned.get_or_insert_with(|| (0..cloth.nodes()).filter(|&i| cloth.is_pinned(i)).collect());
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
        let t = time;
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
            if frame > 0 && !col.track.moves() {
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
        for (path, value) in paths.energy.iter().zip([e.kinetic, e.gravitational, e.elastic, e.total()]) {
            rec.log(path.as_str(), &rerun::Scalars::single(value))?;
        }
        rec.log(paths.strain.as_str(), &rerun::Scalars::single(strain))?;
        let iterations = &sim.frame_iterations;
        if !iterations.is_empty() {
            let mean = iterations.iter().map(|&i| i as f64).sum::<f64>() / iterations.len() as f64;
            rec.log(paths.iterations.as_str(), &rerun::Scalars::single(mean))?;
        }
        Ok(strain)
    }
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

/// A batch of 3-vectors as the Arrow array Rerun stores them: a fixed-size list of three f32 over `flat`.
fn vec3_batch(flat: ScalarBuffer<f32>, descriptor: rerun::ComponentDescriptor) -> rerun::SerializedComponentBatch {
    use rerun::external::arrow::array::{FixedSizeListArray, Float32Array};
    use rerun::external::arrow::datatypes::{DataType, Field};
    use std::sync::Arc;
    let values = Float32Array::new(flat, None);
    let item = Arc::new(Field::new("item", DataType::Float32, false));
    rerun::SerializedComponentBatch::new(Arc::new(FixedSizeListArray::new(item, 3, Arc::new(values), None)), descriptor)
}

fn quat(q: glam::DQuat) -> rerun::Quaternion {
    let q = q.as_quat();
    rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w])
}
