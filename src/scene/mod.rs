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
//!
//! | file           | what it holds                                                              |
//! |----------------|----------------------------------------------------------------------------|
//! | `schema.rs`    | the file as written: tables and keys with units and defaults (serde)       |
//! | `overrides.rs` | `--set key.path=value`, applied to the TOML before it is checked            |
//! | `locate.rs`    | lines of keys and offsets; readable serde messages                          |
//! | `check.rs`     | one check function per section, into the checked [`Scene`]                  |
//!
//! **Adding a key:** its field in `schema.rs` (its doc comment gives meaning, unit and default), its check in
//! the section's function in `check.rs`, its field in [`Scene`]; then regenerate the scene reference in
//! docs/scenes.md (`DRAPE_UPDATE_DOCS=1 cargo test --release --lib scene::reference`, see `reference.rs`).

mod check;
mod keys;
mod locate;
mod overrides;
#[cfg(test)]
mod reference;
pub mod schema;
pub mod vary;

pub use check::self_collision_thickness;
pub use locate::{edit_distance, line_of_key, line_of_offset};
pub use schema::ClothTables;

use crate::cloth::SpringPattern;
use crate::corrections::collider::Collider;
use crate::forces::Precision;
use crate::integrator::{IntegratorKind, IntegratorSettings};
use crate::keyframes::track::Track;
use crate::keyframes::wind::Wind;
use glam::DVec3;
use locate::explain_serde;
use overrides::apply_override;
use schema::SceneFile;
use std::fmt;
use std::path::{Path, PathBuf};

/// A key as `--set` names it: `cloth[1].stiffness` (how the checks find its line) is `cloth.1.stiffness`.
pub fn dotted_key(key: &str) -> String {
    match key.strip_prefix("cloth[").and_then(|rest| rest.split_once(']')) {
        Some((i, tail)) => format!("cloth.{i}{tail}"),
        None => key.to_owned(),
    }
}

/// The built-in default scene, compiled into the binary.
pub const DEFAULT_SCENE: &str = include_str!("../../scenes/hanging.toml");
/// The name the default scene is reported under.
pub const DEFAULT_SCENE_PATH: &str = "<built-in hanging.toml>";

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

/// How the cloth's mesh is made.
#[derive(Clone, Debug, PartialEq)]
pub enum MeshSource {
    /// A generated grid: size (m), cells, spring layout.
    Grid { size: [f64; 2], cells: [usize; 2], stencil: SpringPattern },
    /// A generated disc: radius (m), rings ([`crate::mesh::Mesh::disc`]).
    Disc { radius: f64, rings: usize },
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
    /// The scene as run: the file's TOML with every `--set` applied, written out again (what a recording
    /// id is derived from).
    pub resolved: String,
    /// The `--set` overrides, as given (`key=value`), in order.
    pub overrides: Vec<String>,
    /// Name of the scene.
    pub name: String,
    /// Integration scheme.
    pub integrator: IntegratorKind,
    /// Solver settings.
    pub settings: IntegratorSettings,
    /// Recorded frames per second.
    pub frame_rate: f64,
    /// Steps per frame: as given, or with `substeps = "auto"` (the default) [`crate::stability::AUTO_SUBSTEPS_FLOOR`] until
    /// [`crate::sim::Simulation::build`] chooses them from the stability estimate.
    pub substeps: u32,
    /// `substeps = "auto"`: chosen when the simulation is built.
    pub substeps_auto: bool,
    /// Simulated time, s.
    pub duration: f64,
    /// m/s^2.
    pub gravity: DVec3,
    /// Divergence threshold on l / l0.
    pub divergence_stretch: f64,
    /// Float type of the spring pass.
    pub precision: Precision,
    /// The cloths, in file order: one for `[cloth]`, one per `[[cloth]]` entry.
    pub cloths: Vec<ClothSpec>,
    /// Fixers.
    pub fixers: Vec<FixerSpec>,
    /// Wind over time (off when the scene has none).
    pub wind: Wind,
    /// True when the scene has a `[wind]` table.
    pub has_wind: bool,
    /// Obstacles.
    pub colliders: Vec<Collider>,
    /// Self-collision, when the scene has `[self_collision]`.
    pub self_collision: Option<SelfCollisionSpec>,
    /// The fabric-lab measurement, when the scene has `[measure]`.
    pub measure: Option<crate::lab::Measure>,
}

/// A checked `[cloth]` table (or one entry of `[[cloth]]`).
#[derive(Clone, Debug)]
pub struct ClothSpec {
    /// The cloth's name (`name`), if given; required with several cloths.
    pub name: Option<String>,
    /// Where its keys are in the file: `cloth` for `[cloth]`, `cloth[i]` for the i-th `[[cloth]]` entry.
    pub key: String,
    /// The mesh.
    pub mesh: MeshSource,
    /// Placement, m.
    pub position: DVec3,
    /// Orientation.
    pub rotation: glam::DQuat,
    /// The material, quantity by quantity: per node and per spring, or physical ([`crate::material`]).
    pub material: crate::material::ClothMaterial,
    /// Air drag c_a, N*s/m per node of this cloth (`air_drag`, default 0).
    pub air_drag: f64,
    /// Stretch limit of this cloth's springs (`max_strain`, a strain), if any.
    pub strain_limit: Option<f64>,
    /// Passes of the stretch limiter over this cloth's springs per step (`strain_passes`, default 4).
    pub strain_passes: u32,
    /// sRGB.
    pub color: [u8; 3],
}

impl ClothSpec {
    /// The full key of one of its keys: `cloth.stiffness`, `cloth[1].stiffness`.
    pub fn key_of(&self, key: &str) -> String {
        format!("{}.{key}", self.key)
    }
}

/// A checked `[self_collision]` section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelfCollisionSpec {
    /// m, > 0.
    pub thickness: f64,
    /// Coulomb coefficient, >= 0.
    pub friction: f64,
    /// Whether it acts.
    pub enabled: bool,
}

impl Scene {
    /// The step, s: 1 / (frame_rate * substeps).
    pub fn step(&self) -> f64 {
        1.0 / (self.frame_rate * self.substeps as f64)
    }

    /// The first (with one `[cloth]`, the only) cloth.
    pub fn cloth(&self) -> &ClothSpec {
        &self.cloths[0]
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
    /// default name. A key inside the i-th `[[cloth]]` is named as `--set` names it, `cloth.i.stiffness`.
    pub fn parse(source: &str, file: &str, base: &Path, stem: &str, overrides: &[String]) -> Result<Scene, SceneError> {
        Scene::parse_checked(source, file, base, stem, overrides).map_err(|mut e| {
            e.key = dotted_key(&e.key);
            e
        })
    }

    fn parse_checked(
        source: &str,
        file: &str,
        base: &Path,
        stem: &str,
        overrides: &[String],
    ) -> Result<Scene, SceneError> {
        let err = |line: Option<usize>, key: &str, message: String| SceneError {
            file: file.to_owned(),
            line,
            key: key.to_owned(),
            message,
        };
        let mut value: toml::Table = toml::from_str(source).map_err(|e: toml::de::Error| {
            let line = e.span().map(|s| line_of_offset(source, s.start));
            let message: Vec<&str> = e.message().lines().map(str::trim).filter(|l| !l.is_empty()).collect();
            let header = |h: &str| source.lines().position(|l| l.trim_start().starts_with(h)).map(|n| n + 1);
            if let (Some(_), Some(many)) = (header("[cloth]"), header("[[cloth]]")) {
                return err(
                    Some(many),
                    "cloth",
                    "both `[cloth]` and `[[cloth]]`: give one cloth as `[cloth]`, or every cloth as `[[cloth]]` \
                     (each with a `name`)"
                        .into(),
                );
            }
            err(line, "", format!("not valid TOML: {}", message.join("; ")))
        })?;
        let mut set_keys = Vec::new();
        for o in overrides {
            let key = apply_override(&mut value, o).map_err(|m| err(None, "", m))?;
            set_keys.push(key);
        }
        // A key set by `--set` names `--set` as its source, not a line of the file (`fixers.0.center` is
        // `fixers[0].center` in the checks' keys).
        let from_set = |key: &str| set_key_for(&set_keys, key);
        check::check_finite(&toml::Value::Table(value.clone()), "", &mut |key, what| match from_set(key) {
            Some(set) => Err(err(None, key, format!("(from --set {set}) must be a finite number, got {what}"))),
            None => Err(err(line_of_key(source, key), key, format!("must be a finite number, got {what}"))),
        })?;
        let text = toml::to_string(&value).unwrap_or_default();
        let de = toml::Deserializer::new(&text);
        let raw: SceneFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let message =
                inner.message().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; ");
            let (key, mut message) = explain_serde(&path, &message);
            if message.starts_with("unknown key") {
                if let Some(hint) = keys::missing_header(&key) {
                    message = format!("{message}; {hint}");
                }
            }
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
        let mut scene = check::check(raw, source, file, base, stem).map_err(|mut e| {
            if let Some(set) = from_set(&e.key).filter(|_| !e.message.starts_with("(from --set")) {
                e.line = None;
                e.message = format!("(from --set {set}) {}", e.message);
            }
            e
        })?;
        scene.overrides = overrides.to_vec();
        scene.resolved = text;
        Ok(scene)
    }

    /// An error about `key` found after parsing (building the cloth, the memory check): at its line of the
    /// file, or, when a `--set` value wrote it, naming that value as its source instead.
    pub fn error_at(&self, key: &str, message: String) -> SceneError {
        let keys: Vec<String> =
            self.overrides.iter().map(|o| o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim().to_owned()).collect();
        let (line, message) = match set_key_for(&keys, key) {
            Some(set) => (None, format!("(from --set {set}) {message}")),
            None => (line_of_key(&self.source, key), message),
        };
        SceneError { file: self.file.clone(), line, key: dotted_key(key), message }
    }
}

/// The last of `set_keys` (key paths as `--set` takes them, `fixers.0.center`) that wrote `key` (as the checks
/// name keys, `fixers[0].center`), a table holding it or a value inside it.
fn set_key_for(set_keys: &[String], key: &str) -> Option<String> {
    set_keys.iter().rev().find_map(|s| {
        let k = s.split('.').map(|p| if p.parse::<usize>().is_ok() { format!("[{p}]") } else { format!(".{p}") });
        let k = k.collect::<String>().trim_start_matches('.').to_owned();
        let hit = k == key || key.starts_with(&format!("{k}.")) || k.starts_with(&format!("{key}."));
        let hit = hit || key.starts_with(&format!("{k}[")) || k.starts_with(&format!("{key}["));
        hit.then(|| s.clone())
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
        let c = s.cloth();
        let m = &c.material;
        assert_eq!(
            [m.mass, m.stretch, m.bending, m.damping],
            [1.0, 400.0, 40.0, 0.5].map(crate::material::Given::PerItem)
        );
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
        assert_eq!(s.cloth().material.stretch, crate::material::Given::PerItem(800.0));
        let s = Scene::parse(MINIMAL, "t.toml", Path::new("."), "t", &["simulation.integrator=rk4".into()]).unwrap();
        assert_eq!(s.integrator, IntegratorKind::Rk4);
        let e = Scene::parse(MINIMAL, "t.toml", Path::new("."), "t", &["cloth.stifness=800".into()]).unwrap_err();
        assert!(e.message.contains("does not exist") || e.message.contains("--set"), "{e}");
        assert!(e.message.contains("did you mean `stiffness`"), "{e}");
    }

    /// `[[cloth]]`: each table checked into its own spec, in order, with its name and key; `--set` reaches a
    /// cloth of the array by its index, and errors inside one name it as `--set` would (`cloth.1.stiffness`).
    #[test]
    fn several_cloths_are_checked_one_by_one_and_set_by_index() {
        let two = "[[cloth]]\nname = \"a\"\nmesh = { grid = { size = [1.0, 1.0], cells = [2, 2] } }\n\
                   [[cloth]]\nname = \"b-2\"\nmesh = { grid = { size = [1.0, 1.0], cells = [3, 3] } }\nstiffness = 9.0\n";
        let s = Scene::parse(two, "t.toml", Path::new("."), "t", &["cloth.1.position=[0,1,0]".into()]).unwrap();
        assert_eq!(s.cloths.len(), 2);
        assert_eq!((s.cloths[0].name.as_deref(), s.cloths[1].name.as_deref()), (Some("a"), Some("b-2")));
        assert_eq!((s.cloths[0].key.as_str(), s.cloths[1].key.as_str()), ("cloth[0]", "cloth[1]"));
        assert_eq!(
            (s.cloths[0].material.stretch, s.cloths[1].material.stretch),
            (crate::material::Given::PerItem(400.0), crate::material::Given::PerItem(9.0))
        );
        assert_eq!((s.cloths[0].position, s.cloths[1].position), (DVec3::ZERO, DVec3::Y));
        let e = parse(&two.replace("stiffness = 9.0", "stiffness = -9.0")).unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("cloth.1.stiffness", Some(7)), "{e}");
        // One `[cloth]` is one unnamed cloth, as ever.
        let one = parse(MINIMAL).unwrap();
        assert_eq!((one.cloths.len(), one.cloth().name.as_deref(), one.cloth().key.as_str()), (1, None, "cloth"));
    }

    #[test]
    fn integrator_name_lists_valid_ones() {
        let e = parse(&format!("[simulation]\nintegrator = \"rk5\"\n{MINIMAL}")).unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("simulation.integrator", Some(2)));
        assert!(e.message.contains("\"rk4\"") && e.message.contains("\"implicit\""), "{e}");
    }
}
