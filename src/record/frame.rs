//! The per-frame half of the recorder: everything that changes, written from a [`Snapshot`] of the
//! simulation on a thread of its own (see [`super::Recorder`]), so that the simulation steps on while a
//! frame is converted to f32, its normals and energies computed, and its batches handed to Rerun.
//!
//! ```text
//! normals   n_i = normalize( sum over the triangles t of node i of (x_b - x_a) x (x_c - x_a) )   (area-weighted)
//! energy    kinetic sum m v^2 / 2, gravitational sum -m g . x, elastic sum k (l - l0)^2 / 2          J
//! strain    max over structural springs of l / l0 - 1
//! ```

use crate::cloth::{Cloth, SpringKind, State};
use crate::collider::{Collider, Shape};
use crate::fixer::Fixer;
use crate::forces::{energy_and_strain, Parallel};
use crate::wind::Wind;
use anyhow::Result;
use rerun::RecordingStream;
use std::sync::Arc;

use super::{strain_color, SpringLines};

/// What the frames of a run share: the cloth and what moves by keyframes, fixed after build.
pub struct Scenery {
    /// Nodes, springs, triangles.
    pub cloth: Arc<Cloth>,
    /// Fixers (their tracks).
    pub fixers: Vec<Fixer>,
    /// Obstacles (their tracks and shapes).
    pub colliders: Vec<Collider>,
    /// The wind over time.
    pub wind: Wind,
    /// m/s^2, for the gravitational energy.
    pub gravity: glam::DVec3,
}

/// One frame's state, copied out of the simulation.
#[derive(Default)]
pub struct Snapshot {
    /// Frame index.
    pub frame: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Positions and velocities.
    pub state: State,
    /// Solver iterations of each step of the frame (implicit, xpbd).
    pub iterations: Vec<u32>,
}

/// Logs frames under a prefix. Buffers and entity paths are kept from frame to frame.
pub struct FrameWriter {
    rec: RecordingStream,
    prefix: String,
    springs: SpringLines,
    scenery: Scenery,
    normals: Vec<[f32; 3]>,
    normal_sums: Vec<glam::Vec3>,
    positions: Vec<[f32; 3]>,
    wind_origin: [f32; 3],
    /// Pinned nodes (fixed after build), found on the first frame.
    pinned: Option<Vec<usize>>,
    /// Springs of each kind, in order (fixed after build), found on the first frame.
    kinds: Option<Vec<(SpringKind, String, Vec<usize>)>>,
    paths: Paths,
}

impl FrameWriter {
    /// A writer to `rec` under `prefix`, with the wind arrow starting at `wind_origin`.
    pub fn new(
        rec: RecordingStream,
        prefix: &str,
        springs: SpringLines,
        scenery: Scenery,
        wind_origin: [f32; 3],
    ) -> Self {
        FrameWriter {
            rec,
            prefix: prefix.to_owned(),
            springs,
            scenery,
            normals: Vec::new(),
            normal_sums: Vec::new(),
            positions: Vec::new(),
            wind_origin,
            pinned: None,
            kinds: None,
            paths: Paths::new(prefix),
        }
    }

    /// Everything that changes, at the snapshot's frame.
    pub fn log(&mut self, snap: &Snapshot) -> Result<()> {
        self.rec.set_time_sequence("frame", snap.frame as i64);
        self.rec.set_duration_secs("sim_time", snap.time);
        let sc = &self.scenery;
        let rec = &self.rec;
        let x = &snap.state.x;
        self.positions.clear();
        self.positions.extend(x.iter().map(|p| p.as_vec3().to_array()));
        normals_into(&sc.cloth, &self.positions, &mut self.normal_sums, &mut self.normals);
        let paths = &mut self.paths;
        // Straight into Arrow arrays: Rerun's own serializer goes through an iterator per float.
        rec.log(
            paths.cloth.as_str(),
            &[
                vec3_batch(&self.positions, rerun::Mesh3D::descriptor_vertex_positions()),
                vec3_batch(&self.normals, rerun::Mesh3D::descriptor_vertex_normals()),
            ],
        )?;
        let cloth = &sc.cloth;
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
        let t = snap.time;
        for (i, f) in sc.fixers.iter().enumerate() {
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
        for (i, col) in sc.colliders.iter().enumerate() {
            if snap.frame > 0 && !col.track.moves() {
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
        let wind = sc.wind.at(t);
        let vectors: Vec<[f32; 3]> = if wind.enabled { vec![wind.velocity.as_vec3().to_array()] } else { vec![] };
        let origins: Vec<[f32; 3]> = if wind.enabled { vec![self.wind_origin] } else { vec![] };
        rec.log(
            paths.wind.as_str(),
            &rerun::Arrows3D::from_vectors(vectors).with_origins(origins).with_colors([[120u8, 220, 255]]),
        )?;
        let (e, strain) = energy_and_strain(&sc.cloth, &snap.state, sc.gravity, Parallel::Yes);
        for (path, value) in paths.energy.iter().zip([e.kinetic, e.gravitational, e.elastic, e.total()]) {
            rec.log(path.as_str(), &rerun::Scalars::single(value))?;
        }
        rec.log(paths.strain.as_str(), &rerun::Scalars::single(strain))?;
        if !snap.iterations.is_empty() {
            let mean = snap.iterations.iter().map(|&i| i as f64).sum::<f64>() / snap.iterations.len() as f64;
            rec.log(paths.iterations.as_str(), &rerun::Scalars::single(mean))?;
        }
        Ok(())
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

/// Area-weighted vertex normals in f32, from the f32 positions that are recorded: each triangle's normal
/// (times twice its area) once, then each node sums its triangles in ascending order (as
/// [`crate::mesh::vertex_normals`] does in f64). Plain loops: this runs on the recorder's own thread.
fn normals_into(
    cloth: &crate::cloth::Cloth,
    x: &[[f32; 3]],
    per_triangle: &mut Vec<glam::Vec3>,
    out: &mut Vec<[f32; 3]>,
) {
    per_triangle.clear();
    per_triangle.extend(cloth.triangles.iter().map(|tri| {
        let [a, b, c] = tri.map(|i| glam::Vec3::from_array(x[i as usize]));
        (b - a).cross(c - a)
    }));
    let per_triangle = &per_triangle[..];
    out.clear();
    out.extend((0..x.len()).map(|i| {
        let mut sum = glam::Vec3::ZERO;
        for &t in cloth.adjacency.triangles.of(i) {
            sum += per_triangle[t as usize];
        }
        sum.try_normalize().unwrap_or(glam::Vec3::Y).to_array()
    }));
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

fn quat(q: glam::DQuat) -> rerun::Quaternion {
    let q = q.as_quat();
    rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w])
}
