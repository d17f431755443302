//! The scene file format (TOML, read with serde) and its checks.
//!
//! A scene file is read into [`SceneFile`] (the shape of the file, every key with its unit and default), then
//! checked once into [`Scene`], whose values are always valid: finite numbers, positive rates and masses,
//! keyframes in time order. Every error names the file, the key path and, where it is known, the line:
//!
//! ```text
//! scenes/flag.toml:12: cloth.stiffness: must be zero or positive, got -3
//! ```
//!
//! [`crate::sim::Simulation::build`] then turns a checked scene into a simulation.

use crate::cloth::Stencil;
use crate::collider::{Collider, Shape};
use crate::forces::Precision;
use crate::forces::WindNow;
use crate::integrator::{ImplicitSettings, IntegratorKind, IntegratorSettings, XpbdSettings};
use crate::track::{rotation_from_degrees, Pose, Track};
use crate::wind::{Wind, WindKey};
use glam::DVec3;
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};

/// The built-in default scene, compiled into the binary.
pub const DEFAULT_SCENE: &str = include_str!("../scenes/hanging.toml");
/// The name the default scene is reported under.
pub const DEFAULT_SCENE_PATH: &str = "<built-in hanging.toml>";

// ---------------------------------------------------------------------------------------------------------
// The file as written.

/// A whole scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Name of the scene; names the output `<name>.rrd`. Default: the file's stem.
    pub name: Option<String>,
    /// Time stepping. Default: all defaults.
    #[serde(default)]
    pub simulation: SimulationSection,
    /// The cloth. Required.
    pub cloth: ClothSection,
    /// Boxes that pin the cloth. Default: none.
    #[serde(default)]
    pub fixers: Vec<FixerSection>,
    /// Wind. Default: none.
    pub wind: Option<WindSection>,
    /// Obstacles. Default: none.
    #[serde(default)]
    pub colliders: Vec<ColliderSection>,
}

/// `[simulation]`: how time advances.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSection {
    /// `explicit`, `symplectic`, `verlet`, `rk4`, `implicit` or `xpbd` (default `"symplectic"`).
    pub integrator: String,
    /// Recorded frames per simulated second, 1/s (default `60`).
    pub frame_rate: f64,
    /// Steps per recorded frame (default `10`); the step is h = 1 / (frame_rate * substeps).
    pub substeps: i64,
    /// Simulated time, s (default `5.0`).
    pub duration: f64,
    /// Gravitational acceleration, m/s^2 (default `[0, -9.81, 0]`).
    #[serde(deserialize_with = "exact::array")]
    pub gravity: [f64; 3],
    /// A spring longer than this many times its rest length means the run diverged (default `10`).
    pub divergence_stretch: f64,
    /// Relative CG residual for `implicit` (default `1e-6`).
    pub cg_tolerance: f64,
    /// CG iteration cap per step for `implicit` (default `200`).
    pub cg_max_iterations: i64,
    /// Gauss-Seidel sweeps per step for `xpbd` (default `10`).
    pub xpbd_iterations: i64,
    /// Float type of the spring forces on grid-numbered cloths: `"f64"` (default) or `"f32"` (twice as
    /// fast, Warp's precision); the state is always f64.
    pub precision: String,
}

impl Default for SimulationSection {
    fn default() -> Self {
        SimulationSection {
            integrator: "symplectic".into(),
            frame_rate: 60.0,
            substeps: 10,
            duration: 5.0,
            gravity: [0.0, -9.81, 0.0],
            divergence_stretch: 10.0,
            cg_tolerance: ImplicitSettings::default().tolerance,
            cg_max_iterations: ImplicitSettings::default().max_iterations as i64,
            xpbd_iterations: XpbdSettings::default().iterations as i64,
            precision: "f64".into(),
        }
    }
}

/// `[cloth]`: the mesh and its material.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothSection {
    /// `{ grid = { size, cells, springs } }` or `{ obj = "path.obj", weld = false }`. Required.
    pub mesh: MeshSection,
    /// Where the mesh's origin is placed, m (default `[0, 0, 0]`).
    #[serde(default, deserialize_with = "exact::array")]
    pub position: [f64; 3],
    /// Mesh orientation, degrees about X, Y, Z applied Z, X, Y like Unity (default `[0, 0, 0]`).
    #[serde(default, deserialize_with = "exact::array")]
    pub rotation: [f64; 3],
    /// Mass of every node, kg (default `1.0`).
    #[serde(default = "one")]
    pub node_mass: f64,
    /// Structural spring stiffness, N/m (default `400`).
    #[serde(default = "default_stiffness")]
    pub stiffness: f64,
    /// Shear spring stiffness for the grid stencil, N/m (default: `stiffness`).
    pub shear_stiffness: Option<f64>,
    /// Bending spring stiffness, N/m (default `40`).
    #[serde(default = "default_bending")]
    pub bending_stiffness: f64,
    /// Damping along each spring, N*s/m (default `0.5`).
    #[serde(default = "default_damping")]
    pub damping: f64,
    /// Air drag per node, N*s/m, relative to the wind when it blows (default `0`).
    #[serde(default)]
    pub air_drag: f64,
    /// Stretch limit (Provot 1995): springs are kept below (1 + max_strain) x rest length (default: off).
    pub max_strain: Option<f64>,
    /// Passes of the stretch limiter per step (default `4`).
    #[serde(default = "default_strain_passes")]
    pub strain_passes: i64,
    /// Display colour, sRGB 0-255 (default `[70, 130, 220]`).
    #[serde(default = "default_color", deserialize_with = "exact::array")]
    pub color: [u8; 3],
}

fn one() -> f64 {
    1.0
}
fn default_stiffness() -> f64 {
    400.0
}
fn default_bending() -> f64 {
    40.0
}
fn default_damping() -> f64 {
    0.5
}
fn default_strain_passes() -> i64 {
    4
}
fn default_color() -> [u8; 3] {
    [70, 130, 220]
}
fn yes() -> bool {
    true
}

/// `cloth.mesh`: exactly one of `grid` and `obj`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSection {
    /// A generated grid.
    pub grid: Option<GridSection>,
    /// An OBJ file, relative to the scene file.
    pub obj: Option<String>,
    /// Merge OBJ vertices with identical positions into one node (default `false`).
    #[serde(default)]
    pub weld: bool,
}

/// `cloth.mesh.grid`: a flat grid in the local XZ plane, centred, like Unity's Plane.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSection {
    /// Size along local X and Z, m. Required.
    #[serde(deserialize_with = "exact::array")]
    pub size: [f64; 2],
    /// Cells along X and Z. Required.
    #[serde(deserialize_with = "exact::array")]
    pub cells: [i64; 2],
    /// `"triangles"` (one spring per triangle edge, the seed's layout) or `"stencil"` (Provot 1995).
    #[serde(default = "default_springs")]
    pub springs: String,
}

fn default_springs() -> String {
    "triangles".into()
}

/// `[[fixers]]`: a box that pins the nodes inside it at t = 0.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixerSection {
    /// Centre at t = 0, m. Required.
    #[serde(deserialize_with = "exact::array")]
    pub center: [f64; 3],
    /// Half size along the box's axes, m. Required.
    #[serde(deserialize_with = "exact::array")]
    pub half_extents: [f64; 3],
    /// Orientation at t = 0, degrees (default `[0, 0, 0]`).
    #[serde(default, deserialize_with = "exact::array")]
    pub rotation: [f64; 3],
    /// Poses over time (default: none, the box stays put).
    #[serde(default)]
    pub keyframes: Vec<PoseKey>,
}

/// A pose keyframe; omitted fields keep the previous key's value.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseKey {
    /// s, after the previous key.
    pub time: f64,
    /// m.
    #[serde(default, deserialize_with = "exact::option")]
    pub center: Option<[f64; 3]>,
    /// degrees.
    #[serde(default, deserialize_with = "exact::option")]
    pub rotation: Option<[f64; 3]>,
}

/// `[wind]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindSection {
    /// Air velocity, m/s. Required.
    #[serde(deserialize_with = "exact::array")]
    pub velocity: [f64; 3],
    /// Friction coefficient, kg/(m^2 s) (default `1.0`).
    #[serde(default = "one")]
    pub friction: f64,
    /// Whether it blows at t = 0 (default `true`).
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Changes over time (default: none).
    #[serde(default)]
    pub keyframes: Vec<WindKeySection>,
}

/// A wind keyframe: from `time` on, the given fields take these values.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindKeySection {
    /// s.
    pub time: f64,
    /// m/s.
    #[serde(default, deserialize_with = "exact::option")]
    pub velocity: Option<[f64; 3]>,
    /// kg/(m^2 s).
    pub friction: Option<f64>,
    /// on or off.
    pub enabled: Option<bool>,
}

/// `[[colliders]]`: an obstacle the cloth cannot enter.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColliderSection {
    /// `"plane"`, `"sphere"` or `"box"`. Required.
    pub shape: String,
    /// Plane: a point on it, m.
    #[serde(default, deserialize_with = "exact::option")]
    pub point: Option<[f64; 3]>,
    /// Plane: its normal (need not be unit).
    #[serde(default, deserialize_with = "exact::option")]
    pub normal: Option<[f64; 3]>,
    /// Sphere or box: centre at t = 0, m.
    #[serde(default, deserialize_with = "exact::option")]
    pub center: Option<[f64; 3]>,
    /// Sphere: radius, m.
    pub radius: Option<f64>,
    /// Box: half size, m.
    #[serde(default, deserialize_with = "exact::option")]
    pub half_extents: Option<[f64; 3]>,
    /// Box (or plane): orientation at t = 0, degrees (default `[0, 0, 0]`).
    #[serde(default, deserialize_with = "exact::array")]
    pub rotation: [f64; 3],
    /// Coulomb friction coefficient (default `0.5`).
    #[serde(default = "half")]
    pub friction: f64,
    /// Collision margin, m: nodes closer than this are pushed out (default `0.02`).
    #[serde(default = "default_thickness")]
    pub thickness: f64,
    /// Poses over time, as for fixers (default: none).
    #[serde(default)]
    pub keyframes: Vec<PoseKey>,
}

fn half() -> f64 {
    0.5
}
fn default_thickness() -> f64 {
    0.02
}

/// Fixed-length lists (`[x, y, z]`). The toml deserializer hands serde's `[T; N]` a sequence and never checks
/// that it ended, so `position = [1, 2, 3, 4]` would silently lose its last number; read a list, then check
/// its length.
mod exact {
    use serde::de::{Deserialize, Deserializer, Error};

    pub fn array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(d: D) -> Result<[T; N], D::Error> {
        let list = Vec::<T>::deserialize(d)?;
        let len = list.len();
        list.try_into().map_err(|_| D::Error::invalid_length(len, &format!("an array of length {N}").as_str()))
    }

    pub fn option<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
        d: D,
    ) -> Result<Option<[T; N]>, D::Error> {
        array(d).map(Some)
    }
}

// ---------------------------------------------------------------------------------------------------------
// Errors.

/// A problem with a scene: where it is and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    /// The file, as given.
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// Dotted key path, e.g. `cloth.mesh.grid.cells`; empty for the whole file.
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if !self.key.is_empty() {
            write!(f, ": {}", self.key)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for SceneError {}

// ---------------------------------------------------------------------------------------------------------
// The checked scene.

/// How the cloth's mesh is made.
#[derive(Clone, Debug, PartialEq)]
pub enum MeshSource {
    /// A generated grid: size (m), cells, spring layout.
    Grid { size: [f64; 2], cells: [usize; 2], stencil: Stencil },
    /// An OBJ file (resolved path).
    Obj { path: PathBuf, weld: bool },
}

/// A checked fixer.
#[derive(Clone, Debug, PartialEq)]
pub struct FixerSpec {
    /// Half size, m.
    pub half_extents: DVec3,
    /// Pose over time.
    pub track: Track,
}

/// A checked scene: every value valid.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Where it was read from.
    pub file: String,
    /// The source text (for line lookups in later errors).
    pub source: String,
    /// Name of the scene.
    pub name: String,
    /// Integration scheme.
    pub integrator: IntegratorKind,
    /// Solver settings.
    pub settings: IntegratorSettings,
    /// Recorded frames per second.
    pub frame_rate: f64,
    /// Steps per frame.
    pub substeps: u32,
    /// Simulated time, s.
    pub duration: f64,
    /// m/s^2.
    pub gravity: DVec3,
    /// Divergence threshold on l / l0.
    pub divergence_stretch: f64,
    /// Float type of the spring pass.
    pub precision: Precision,
    /// The mesh.
    pub mesh: MeshSource,
    /// Cloth placement.
    pub position: DVec3,
    /// Cloth orientation.
    pub rotation: glam::DQuat,
    /// kg.
    pub node_mass: f64,
    /// N/m.
    pub stiffness: f64,
    /// N/m.
    pub shear_stiffness: f64,
    /// N/m.
    pub bending_stiffness: f64,
    /// N*s/m.
    pub damping: f64,
    /// N*s/m.
    pub air_drag: f64,
    /// Stretch limit, if any.
    pub max_strain: Option<f64>,
    /// Limiter passes.
    pub strain_passes: u32,
    /// sRGB.
    pub color: [u8; 3],
    /// Fixers.
    pub fixers: Vec<FixerSpec>,
    /// Wind over time (off when the scene has none).
    pub wind: Wind,
    /// True when the scene has a `[wind]` table.
    pub has_wind: bool,
    /// Obstacles.
    pub colliders: Vec<Collider>,
}

impl Scene {
    /// The step, s: 1 / (frame_rate * substeps).
    pub fn step(&self) -> f64 {
        1.0 / (self.frame_rate * self.substeps as f64)
    }

    /// The last frame index: floor(duration * frame_rate).
    pub fn last_frame(&self) -> u64 {
        (self.duration * self.frame_rate + 1e-9).floor() as u64
    }

    /// Reads and checks a scene file, applying `--set` overrides (`key.path=value`) first.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
        let file = path.display().to_string();
        let source = std::fs::read_to_string(path).map_err(|e| SceneError {
            file: file.clone(),
            line: None,
            key: String::new(),
            message: format!("cannot read the scene file: {e}"),
        })?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scene".into());
        Scene::parse(&source, &file, &base, &stem, overrides)
    }

    /// The built-in default scene.
    pub fn default_scene(overrides: &[String]) -> Result<Scene, SceneError> {
        Scene::parse(DEFAULT_SCENE, DEFAULT_SCENE_PATH, Path::new("scenes"), "hanging", overrides)
    }

    /// Parses and checks scene text. `file` names it in errors, `base` resolves OBJ paths, `stem` is the
    /// default name.
    pub fn parse(source: &str, file: &str, base: &Path, stem: &str, overrides: &[String]) -> Result<Scene, SceneError> {
        let err = |line: Option<usize>, key: &str, message: String| SceneError {
            file: file.to_owned(),
            line,
            key: key.to_owned(),
            message,
        };
        let mut value: toml::Table = toml::from_str(source).map_err(|e: toml::de::Error| {
            let line = e.span().map(|s| line_of_offset(source, s.start));
            let message: Vec<&str> = e.message().lines().map(str::trim).filter(|l| !l.is_empty()).collect();
            err(line, "", format!("not valid TOML: {}", message.join("; ")))
        })?;
        let mut set_keys = Vec::new();
        for o in overrides {
            let key = apply_override(&mut value, o).map_err(|m| err(None, "", m))?;
            set_keys.push(key);
        }
        check_finite(&toml::Value::Table(value.clone()), "", &mut |key, what| {
            Err(err(line_of_key(source, key), key, format!("must be a finite number, got {what}")))
        })?;
        // A key set by `--set` names `--set` as its source, not a line of the file (`fixers.0.center` is
        // `fixers[0].center` in the checks' keys).
        let from_set = |key: &str| {
            set_keys.iter().rev().find_map(|s: &String| {
                let k =
                    s.split('.').map(|p| if p.parse::<usize>().is_ok() { format!("[{p}]") } else { format!(".{p}") });
                let k = k.collect::<String>().trim_start_matches('.').to_owned();
                let hit = k == key || key.starts_with(&format!("{k}.")) || k.starts_with(&format!("{key}."));
                let hit = hit || key.starts_with(&format!("{k}[")) || k.starts_with(&format!("{key}["));
                hit.then(|| s.clone())
            })
        };
        let text = toml::to_string(&value).unwrap_or_default();
        let de = toml::Deserializer::new(&text);
        let raw: SceneFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let message =
                inner.message().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; ");
            let (key, message) = explain_serde(&path, &message);
            if let Some(set) = from_set(&key) {
                if message.starts_with("unknown key") {
                    return err(None, &set, format!("--set names a key that does not exist: {message}"));
                }
                return err(None, &key, format!("(from --set {set}) {message}"));
            }
            // A missing key has no line of its own; the table that lacks it has.
            let parent = key.rsplit_once('.').map(|(p, _)| p);
            let line = line_of_key(source, &key).or_else(|| parent.and_then(|p| line_of_key(source, p)));
            err(line, &key, message)
        })?;
        check(raw, source, file, base, stem).map_err(|mut e| {
            if let Some(set) = from_set(&e.key).filter(|_| !e.message.starts_with("(from --set")) {
                e.line = None;
                e.message = format!("(from --set {set}) {}", e.message);
            }
            e
        })
    }
}

/// serde_path_to_error reports the path of the table that holds an unknown field; name the field itself and
/// add a suggestion when one is close.
fn explain_serde(path: &str, message: &str) -> (String, String) {
    let path = if path == "." { String::new() } else { path.to_owned() };
    if let Some(rest) = message.strip_prefix("unknown field `") {
        let field = rest.split('`').next().unwrap_or("");
        let expected: Vec<&str> = rest.split('`').skip(2).step_by(2).filter(|s| !s.is_empty()).collect();
        let key = if path.is_empty() || path == field || path.ends_with(&format!(".{field}")) {
            if path.is_empty() {
                field.to_owned()
            } else {
                path.clone()
            }
        } else {
            format!("{path}.{field}")
        };
        let best = expected.iter().map(|c| (edit_distance(field, c), *c)).min();
        let mut msg = format!("unknown key `{field}`");
        if let Some((d, c)) = best {
            if d <= 2 || d * 3 <= field.len() {
                msg.push_str(&format!(" (did you mean `{c}`?)"));
            }
        }
        if !expected.is_empty() {
            msg.push_str(&format!("; allowed here: {}", expected.join(", ")));
        }
        return (key, msg);
    }
    if let Some(rest) = message.strip_prefix("missing field `") {
        let field = rest.split('`').next().unwrap_or("");
        let key = if path.is_empty() { field.to_owned() } else { format!("{path}.{field}") };
        return (key, "required key is missing".to_owned());
    }
    (path, message.to_owned())
}

/// Levenshtein distance, for "did you mean".
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Applies `key.path=value` to the table; the value is TOML (`800`, `[1, 2, 3]`, `"rk4"`), or a bare string.
/// A numeric part indexes a list (`fixers.0.center`). Returns the key path.
fn apply_override(root: &mut toml::Table, text: &str) -> Result<String, String> {
    let (key, raw) = text
        .split_once('=')
        .ok_or_else(|| format!("--set {text}: expected key.path=value, e.g. --set cloth.stiffness=800"))?;
    let key = key.trim();
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {}", raw.trim())) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.trim().into())),
        Err(_) => toml::Value::String(raw.trim().to_owned()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("--set {text}: the key path `{key}` has an empty part"));
    }
    let mut node = root;
    let mut i = 0;
    loop {
        let part = parts[i];
        if i + 1 == parts.len() {
            node.insert(part.to_owned(), value);
            return Ok(key.to_owned());
        }
        if !node.contains_key(part) && parts[i + 1].parse::<usize>().is_ok() {
            return Err(format!(
                "--set {text}: the scene has no `{}` list to index; add the entry to the file first",
                parts[..=i].join(".")
            ));
        }
        let entry = node.entry(part.to_owned()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let entry = match entry {
            toml::Value::Array(arr) => {
                let idx: usize = parts[i + 1]
                    .parse()
                    .map_err(|_| format!("--set {text}: `{part}` is a list; give an index, e.g. {part}.0"))?;
                let len = arr.len();
                i += 1;
                let item = arr.get_mut(idx).ok_or_else(|| {
                    let entries = if len == 1 { "entry" } else { "entries" };
                    format!("--set {text}: `{part}` has {len} {entries}, index {idx} is out of range")
                })?;
                if i + 1 == parts.len() {
                    *item = value;
                    return Ok(key.to_owned());
                }
                item
            }
            other => other,
        };
        match entry {
            toml::Value::Table(t) => node = t,
            _ => return Err(format!("--set {text}: `{}` is a value, not a table", parts[..=i].join("."))),
        }
        i += 1;
    }
}

/// Calls `fail(key, text)` for the first float that is NaN or infinite.
fn check_finite(
    v: &toml::Value,
    path: &str,
    fail: &mut dyn FnMut(&str, &str) -> Result<(), SceneError>,
) -> Result<(), SceneError> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => fail(path, &f.to_string()),
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                check_finite(v, &p, fail)?;
            }
            Ok(())
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                let p = if matches!(v, toml::Value::Table(_)) { format!("{path}[{i}]") } else { path.to_owned() };
                check_finite(v, &p, fail)?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// A number as a person writes it: `1e300` rather than its 301 digits.
struct Shown(f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.abs() >= 1e16 || (self.0 != 0.0 && self.0.abs() < 1e-6) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// 1-based line of a byte offset.
pub fn line_of_offset(source: &str, offset: usize) -> usize {
    source[..offset.min(source.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// The line where a dotted key path (`fixers[1].keyframes[0].time`, `cloth.mesh.grid.cells`) is written, if
/// it is in the file at all (keys set by default or by `--set` are not).
pub fn line_of_key(source: &str, key: &str) -> Option<usize> {
    use toml_edit::{ImDocument, Item, Table, Value};
    let doc = ImDocument::parse(source).ok()?;
    let mut segs: Vec<(String, Option<usize>)> = Vec::new();
    for part in key.split('.') {
        if part.is_empty() {
            continue;
        }
        match part.split_once('[') {
            Some((name, idx)) => segs.push((name.to_owned(), idx.trim_end_matches(']').parse().ok())),
            None => segs.push((part.to_owned(), None)),
        }
    }
    enum Node<'a> {
        Item(&'a Item),
        Value(&'a Value),
        /// An entry of an array of tables (`[[fixers]]`).
        Table(&'a Table),
    }
    let mut node = Node::Item(doc.as_item());
    let mut span = None;
    for (name, idx) in &segs {
        let next = match node {
            Node::Item(Item::Table(t)) | Node::Table(t) => {
                t.get_key_value(name).map(|(k, v)| (k.span(), Node::Item(v)))
            }
            Node::Item(Item::Value(Value::InlineTable(t))) | Node::Value(Value::InlineTable(t)) => {
                t.get_key_value(name).map(|(k, v)| (k.span(), Node::Item(v)))
            }
            _ => None,
        };
        let (key_span, child) = next?;
        span = key_span.or(span);
        node = child;
        if let Some(i) = idx {
            node = match node {
                Node::Item(Item::ArrayOfTables(a)) => {
                    let t = a.get(*i)?;
                    span = t.span().or(span);
                    Node::Table(t)
                }
                Node::Item(Item::Value(Value::Array(a))) | Node::Value(Value::Array(a)) => {
                    let v = a.get(*i)?;
                    span = v.span().or(span);
                    Node::Value(v)
                }
                _ => return span.map(|s| line_of_offset(source, s.start)),
            };
        }
    }
    span.map(|s| line_of_offset(source, s.start))
}

// ---------------------------------------------------------------------------------------------------------
// Checks.

struct Checker<'a> {
    source: &'a str,
    file: &'a str,
}

impl Checker<'_> {
    fn fail<T>(&self, key: &str, message: impl Into<String>) -> Result<T, SceneError> {
        Err(SceneError {
            file: self.file.to_owned(),
            line: line_of_key(self.source, key),
            key: key.to_owned(),
            message: message.into(),
        })
    }
    fn positive(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v > 0.0 {
            Ok(v)
        } else {
            self.fail(key, format!("must be greater than zero, got {v}"))
        }
    }
    fn non_negative(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v >= 0.0 {
            Ok(v)
        } else {
            self.fail(key, format!("must be zero or positive, got {v}"))
        }
    }
    fn count(&self, key: &str, v: i64, max: i64) -> Result<u32, SceneError> {
        if v < 1 {
            self.fail(key, format!("must be a whole number of at least 1, got {v}"))
        } else if v > max {
            self.fail(key, format!("must be at most {max}, got {v}"))
        } else {
            Ok(v as u32)
        }
    }
    fn track(&self, key: &str, center: [f64; 3], rotation: [f64; 3], keys: &[PoseKey]) -> Result<Track, SceneError> {
        let mut pose = Pose { center: DVec3::from(center), rotation: rotation_from_degrees(rotation) };
        let mut out = vec![(0.0, pose)];
        let mut last = 0.0;
        for (i, k) in keys.iter().enumerate() {
            let kk = format!("{key}.keyframes[{i}].time");
            if k.time < 0.0 {
                return self.fail(&kk, format!("keyframe times start at 0 s, got {}", k.time));
            }
            if k.time <= last && !(i == 0 && k.time == 0.0) {
                return self.fail(
                    &kk,
                    format!("keyframes must be in increasing time order: {} s does not come after {} s", k.time, last),
                );
            }
            if let Some(c) = k.center {
                pose.center = DVec3::from(c);
            }
            if let Some(r) = k.rotation {
                pose.rotation = rotation_from_degrees(r);
            }
            if k.time == 0.0 {
                out[0].1 = pose;
            } else {
                out.push((k.time, pose));
            }
            last = k.time;
        }
        Ok(Track { keys: out })
    }
}

fn check(raw: SceneFile, source: &str, file: &str, base: &Path, stem: &str) -> Result<Scene, SceneError> {
    let c = Checker { source, file };
    let s = &raw.simulation;
    let integrator = match IntegratorKind::parse(&s.integrator) {
        Ok(k) => k,
        Err(m) => return c.fail("simulation.integrator", m),
    };
    let precision = match s.precision.as_str() {
        "f64" => Precision::F64,
        "f32" => Precision::F32,
        other => {
            return c.fail("simulation.precision", format!("unknown precision \"{other}\": use \"f64\" or \"f32\""))
        }
    };
    let frame_rate = c.positive("simulation.frame_rate", s.frame_rate)?;
    if frame_rate > 100_000.0 {
        return c.fail("simulation.frame_rate", format!("must be at most 100000 frames per second, got {frame_rate}"));
    }
    let substeps = c.count("simulation.substeps", s.substeps, 100_000)?;
    let duration = c.positive("simulation.duration", s.duration)?;
    if duration * frame_rate > 10_000_000.0 {
        return c.fail(
            "simulation.duration",
            format!("{} s at {frame_rate} frames/s is more than 10 million frames", Shown(duration)),
        );
    }
    let divergence_stretch = c.positive("simulation.divergence_stretch", s.divergence_stretch)?;
    if divergence_stretch <= 1.0 {
        return c.fail("simulation.divergence_stretch", format!("must be greater than 1, got {divergence_stretch}"));
    }
    let tolerance = c.positive("simulation.cg_tolerance", s.cg_tolerance)?;
    let max_iterations = c.count("simulation.cg_max_iterations", s.cg_max_iterations, 1_000_000)?;
    let xpbd_iterations = c.count("simulation.xpbd_iterations", s.xpbd_iterations, 10_000)?;

    let cl = &raw.cloth;
    let mesh = match (&cl.mesh.grid, &cl.mesh.obj) {
        (Some(g), None) => {
            let size = [c.positive("cloth.mesh.grid.size", g.size[0])?, c.positive("cloth.mesh.grid.size", g.size[1])?];
            let max_cells = 1 << 20;
            let cells = [
                c.count("cloth.mesh.grid.cells", g.cells[0], max_cells)? as usize,
                c.count("cloth.mesh.grid.cells", g.cells[1], max_cells)? as usize,
            ];
            let nodes = (cells[0] + 1) * (cells[1] + 1);
            if nodes > crate::mesh::MAX_NODES {
                let most = crate::mesh::MAX_NODES;
                return c.fail(
                    "cloth.mesh.grid.cells",
                    format!("{nodes} nodes is more than drape handles ({most}: node and spring ids are 32-bit)"),
                );
            }
            let stencil = match g.springs.as_str() {
                "triangles" => Stencil::Triangles,
                "stencil" => Stencil::Grid,
                other => {
                    return c.fail(
                        "cloth.mesh.grid.springs",
                        format!("unknown spring layout \"{other}\": use \"triangles\" or \"stencil\""),
                    )
                }
            };
            if cl.mesh.weld {
                return c.fail("cloth.mesh.weld", "only applies to OBJ meshes; a grid has no duplicate vertices");
            }
            MeshSource::Grid { size, cells, stencil }
        }
        (None, Some(obj)) => MeshSource::Obj { path: base.join(obj), weld: cl.mesh.weld },
        (Some(_), Some(_)) => return c.fail("cloth.mesh", "give either `grid` or `obj`, not both"),
        (None, None) => {
            return c.fail("cloth.mesh", "needs `grid = { size = [x, z], cells = [nx, nz] }` or `obj = \"file.obj\"`")
        }
    };
    let node_mass = c.positive("cloth.node_mass", cl.node_mass)?;
    if (1.0 / node_mass).is_infinite() {
        let m = Shown(node_mass);
        return c.fail("cloth.node_mass", format!("{m} kg is too small: its inverse overflows (use at least 1e-300)"));
    }
    let stiffness = c.non_negative("cloth.stiffness", cl.stiffness)?;
    let shear_stiffness = match cl.shear_stiffness {
        Some(k) => c.non_negative("cloth.shear_stiffness", k)?,
        None => stiffness,
    };
    let bending_stiffness = c.non_negative("cloth.bending_stiffness", cl.bending_stiffness)?;
    let damping = c.non_negative("cloth.damping", cl.damping)?;
    let air_drag = c.non_negative("cloth.air_drag", cl.air_drag)?;
    let max_strain = match cl.max_strain {
        Some(m) => Some(c.non_negative("cloth.max_strain", m)?),
        None => None,
    };
    let strain_passes = c.count("cloth.strain_passes", cl.strain_passes, 1000)?;

    let mut fixers = Vec::new();
    for (i, f) in raw.fixers.iter().enumerate() {
        let key = format!("fixers[{i}]");
        for (axis, h) in f.half_extents.iter().enumerate() {
            if *h < 0.0 {
                return c
                    .fail(&format!("{key}.half_extents"), format!("must be zero or positive, got {h} on axis {axis}"));
            }
        }
        fixers.push(FixerSpec {
            half_extents: DVec3::from(f.half_extents),
            track: c.track(&key, f.center, f.rotation, &f.keyframes)?,
        });
    }

    let (wind, has_wind) = match &raw.wind {
        None => (Wind::default(), false),
        Some(w) => {
            let friction = c.non_negative("wind.friction", w.friction)?;
            let mut keys = Vec::new();
            let mut last = 0.0;
            for (i, k) in w.keyframes.iter().enumerate() {
                let kk = format!("wind.keyframes[{i}].time");
                if k.time < 0.0 {
                    return c.fail(&kk, format!("keyframe times start at 0 s, got {}", k.time));
                }
                if i > 0 && k.time <= last {
                    return c.fail(
                        &kk,
                        format!(
                            "keyframes must be in increasing time order: {} s does not come after {} s",
                            k.time, last
                        ),
                    );
                }
                if let Some(f) = k.friction {
                    c.non_negative(&format!("wind.keyframes[{i}].friction"), f)?;
                }
                last = k.time;
                keys.push(WindKey {
                    time: k.time,
                    velocity: k.velocity.map(DVec3::from),
                    friction: k.friction,
                    enabled: k.enabled,
                });
            }
            let initial = WindNow { velocity: DVec3::from(w.velocity), friction, enabled: w.enabled };
            (Wind { initial, keys }, true)
        }
    };

    let mut colliders = Vec::new();
    for (i, col) in raw.colliders.iter().enumerate() {
        let key = format!("colliders[{i}]");
        let need3 = |name: &str, v: Option<[f64; 3]>| -> Result<[f64; 3], SceneError> {
            v.map_or_else(|| c.fail(&key, format!("a {} collider needs `{name}`", col.shape)), Ok)
        };
        let given = [
            ("point", col.point.is_some()),
            ("normal", col.normal.is_some()),
            ("center", col.center.is_some()),
            ("radius", col.radius.is_some()),
            ("half_extents", col.half_extents.is_some()),
        ];
        let allowed: &[&str] = match col.shape.as_str() {
            "plane" => &["point", "normal"],
            "sphere" => &["center", "radius"],
            "box" => &["center", "half_extents"],
            _ => &["point", "normal", "center", "radius", "half_extents"],
        };
        if let Some((name, _)) = given.iter().find(|(name, set)| *set && !allowed.contains(name)) {
            return c.fail(
                &format!("{key}.{name}"),
                format!("does not apply to a {} collider, which takes {}", col.shape, allowed.join(" and ")),
            );
        }
        let friction = c.non_negative(&format!("{key}.friction"), col.friction)?;
        let thickness = c.non_negative(&format!("{key}.thickness"), col.thickness)?;
        let (shape, center) = match col.shape.as_str() {
            "plane" => {
                let n = DVec3::from(need3("normal", col.normal)?);
                if n == DVec3::ZERO {
                    return c.fail(&format!("{key}.normal"), "must not be the zero vector");
                }
                // Scaled by its largest component first, so [1e200, 1e200, 0] does not overflow its length
                // and [1e-320, 0, 0] does not underflow it.
                (Shape::Plane { normal: (n / n.abs().max_element()).normalize() }, need3("point", col.point)?)
            }
            "sphere" => {
                let r = col.radius.map_or_else(|| c.fail(&key, "a sphere collider needs `radius`"), Ok)?;
                (Shape::Sphere { radius: c.positive(&format!("{key}.radius"), r)? }, need3("center", col.center)?)
            }
            "box" => {
                let h = DVec3::from(need3("half_extents", col.half_extents)?);
                if h.min_element() <= 0.0 {
                    return c.fail(&format!("{key}.half_extents"), "must be greater than zero on every axis");
                }
                (Shape::Box { half_extents: h }, need3("center", col.center)?)
            }
            other => {
                return c.fail(
                    &format!("{key}.shape"),
                    format!("unknown collider shape \"{other}\": use \"plane\", \"sphere\" or \"box\""),
                )
            }
        };
        let track = c.track(&key, center, col.rotation, &col.keyframes)?;
        colliders.push(Collider { shape, track, friction, thickness });
    }

    let name = raw.name.clone().unwrap_or_else(|| stem.to_owned());
    if name.is_empty() || name.contains(['/', '\\']) {
        return c.fail("name", format!("must be a non-empty name without slashes, got \"{name}\""));
    }
    Ok(Scene {
        file: file.to_owned(),
        source: source.to_owned(),
        name,
        integrator,
        settings: IntegratorSettings {
            implicit: ImplicitSettings { tolerance, max_iterations },
            xpbd: XpbdSettings { iterations: xpbd_iterations },
        },
        frame_rate,
        substeps,
        duration,
        gravity: DVec3::from(s.gravity),
        divergence_stretch,
        precision,
        mesh,
        position: DVec3::from(cl.position),
        rotation: rotation_from_degrees(cl.rotation),
        node_mass,
        stiffness,
        shear_stiffness,
        bending_stiffness,
        damping,
        air_drag,
        max_strain,
        strain_passes,
        color: cl.color,
        fixers,
        wind,
        has_wind,
        colliders,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scene, SceneError> {
        Scene::parse(text, "test.toml", Path::new("."), "test", &[])
    }

    const MINIMAL: &str = "[cloth]\nmesh = { grid = { size = [1.0, 1.0], cells = [2, 2] } }\n";

    #[test]
    fn default_scene_loads() {
        let scene = Scene::default_scene(&[]).unwrap();
        assert_eq!(scene.name, "hanging");
        assert_eq!(scene.last_frame(), (scene.duration * scene.frame_rate) as u64);
    }

    #[test]
    fn defaults_fill_missing_keys() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!((s.frame_rate, s.substeps, s.integrator), (60.0, 10, IntegratorKind::Symplectic));
        assert_eq!((s.node_mass, s.stiffness, s.bending_stiffness, s.damping), (1.0, 400.0, 40.0, 0.5));
        assert_eq!(s.name, "test");
        assert!((s.step() - 1.0 / 600.0).abs() < 1e-15);
    }

    #[test]
    fn unknown_key_names_line_and_suggests() {
        let e = parse(&format!("{MINIMAL}stifness = 3.0\n")).unwrap_err();
        assert_eq!(e.key, "cloth.stifness");
        assert!(e.message.contains("did you mean `stiffness`"), "{e}");
        assert_eq!(e.line, Some(3), "{e}");
    }

    #[test]
    fn negative_value_names_key_and_line() {
        let e = parse(&format!("{MINIMAL}damping = -1.0\n")).unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("cloth.damping", Some(3)));
        assert!(e.to_string().starts_with("test.toml:3: cloth.damping: must be zero or positive"), "{e}");
    }

    #[test]
    fn nan_is_refused() {
        let e = parse(&format!("{MINIMAL}stiffness = nan\n")).unwrap_err();
        assert_eq!(e.key, "cloth.stiffness");
        assert!(e.message.contains("finite"), "{e}");
    }

    #[test]
    fn keyframes_out_of_order_are_refused() {
        let text = format!(
            "{MINIMAL}[[fixers]]\ncenter = [0.0, 0.0, 0.0]\nhalf_extents = [1.0, 1.0, 1.0]\n\
             keyframes = [{{ time = 2.0 }}, {{ time = 1.0 }}]\n"
        );
        let e = parse(&text).unwrap_err();
        assert_eq!(e.key, "fixers[0].keyframes[1].time");
        assert_eq!(e.line, Some(6), "{e}");
    }

    /// Found by fuzzing (LeakSanitizer): each lookup through an array of tables leaked a copy of the table.
    #[test]
    fn line_of_key_finds_keys_inside_arrays_of_tables() {
        let text = format!(
            "{MINIMAL}[[fixers]]\ncenter = [0.0, 0.0, 0.0]\n[[fixers]]\ncenter = [1.0, 0.0, 0.0]\n\
             keyframes = [{{ time = 1.0 }},\n  {{ time = 2.0 }}]\n"
        );
        assert_eq!(line_of_key(&text, "fixers[1]"), Some(5));
        assert_eq!(line_of_key(&text, "fixers[1].center"), Some(6));
        assert_eq!(line_of_key(&text, "fixers[1].keyframes[1].time"), Some(8));
        assert_eq!(line_of_key(&text, "fixers[2].center"), None);
    }

    #[test]
    fn set_overrides_and_rejects_unknown_keys() {
        let s = Scene::parse(MINIMAL, "t.toml", Path::new("."), "t", &["cloth.stiffness=800".into()]).unwrap();
        assert_eq!(s.stiffness, 800.0);
        let s = Scene::parse(MINIMAL, "t.toml", Path::new("."), "t", &["simulation.integrator=rk4".into()]).unwrap();
        assert_eq!(s.integrator, IntegratorKind::Rk4);
        let e = Scene::parse(MINIMAL, "t.toml", Path::new("."), "t", &["cloth.stifness=800".into()]).unwrap_err();
        assert!(e.message.contains("does not exist") || e.message.contains("--set"), "{e}");
        assert!(e.message.contains("did you mean `stiffness`"), "{e}");
    }

    #[test]
    fn integrator_name_lists_valid_ones() {
        let e = parse(&format!("[simulation]\nintegrator = \"rk5\"\n{MINIMAL}")).unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("simulation.integrator", Some(2)));
        assert!(e.message.contains("\"rk4\"") && e.message.contains("\"implicit\""), "{e}");
    }
}
