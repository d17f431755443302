//! The scene file as written: every table and key with its unit and default, read by serde. Nothing here
//! is checked beyond types; [`super::check`] turns it into a [`super::Scene`].

use crate::integrator::{ImplicitSettings, XpbdSettings};
use serde::Deserialize;

/// A whole scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Name of the scene; names the output `<name>.rrd`. Default: the file's stem.
    pub name: Option<String>,
    /// Time stepping. Default: all defaults.
    #[serde(default)]
    pub simulation: SimulationSection,
    /// The cloth: one `[cloth]` table, or several as `[[cloth]]` (each with a `name`). Required.
    pub cloth: ClothTables,
    /// Boxes that pin the cloth. Default: none.
    #[serde(default)]
    pub fixers: Vec<FixerSection>,
    /// Wind. Default: none.
    pub wind: Option<WindSection>,
    /// Obstacles. Default: none.
    #[serde(default)]
    pub colliders: Vec<ColliderSection>,
    /// Contact of the cloth with itself. Default: none (the cloth passes through itself).
    pub self_collision: Option<SelfCollisionSection>,
    /// A fabric-lab measurement recorded every frame. Default: none.
    pub measure: Option<MeasureSection>,
}

/// `[measure]`: a textile laboratory's test, read off the cloth every frame and recorded next to the value
/// the material predicts (`metrics/lab/<quantity>` and `<quantity>_expected`, and a label in the 3D view).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureSection {
    /// `"cantilever"` (Peirce's test: the chord angle, degrees, from the clamp's edge, the pinned nodes, to the
    /// strip's far end, and the bending length c = l f(angle) it implies, m, against (B / (rho g))^(1/3)) or
    /// `"drape"` (Cusick's test: the drape coefficient of the cloth's shadow along the first cylinder
    /// collider's axis, and its number of folds). Required.
    pub kind: String,
}

/// `[simulation]`: how time advances.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSection {
    /// `explicit`, `symplectic`, `verlet`, `rk4`, `implicit` or `xpbd` (default `"symplectic"`).
    pub integrator: String,
    /// Recorded frames per simulated second, 1/s (default `60`).
    pub frame_rate: f64,
    /// Steps per recorded frame, or `"auto"` (the default): the fewest, at least 10, that keep the step under
    /// 0.9 times the integrator's estimated stability limit; the step is h = 1 / (frame_rate * substeps).
    pub substeps: Substeps,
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
    /// CG preconditioner for `implicit`: `"auto"` (the default: a sparse Cholesky factor of the system when
    /// block-Jacobi CG would need many iterations, a stiff fabric at fine cells, and one factorisation costs
    /// at most 1e8 multiply-adds, up to a few thousand nodes; else block Jacobi), `"cholesky"` (the factor
    /// whatever it costs) or `"jacobi"` (block Jacobi).
    pub cg_preconditioner: String,
    /// Gauss-Seidel sweeps per step for `xpbd` (default `10`).
    pub xpbd_iterations: i64,
    /// Float type of the spring forces on grid-numbered cloths: `"f64"` or `"f32"` (about twice as fast,
    /// Warp's precision); positions, velocities and their integration stay f64 either way (default `"f64"`).
    pub precision: String,
}

impl Default for SimulationSection {
    fn default() -> Self {
        SimulationSection {
            integrator: "symplectic".into(),
            frame_rate: 60.0,
            substeps: Substeps::Auto,
            duration: 5.0,
            gravity: [0.0, -9.81, 0.0],
            divergence_stretch: 10.0,
            cg_tolerance: ImplicitSettings::default().tolerance,
            cg_max_iterations: ImplicitSettings::default().max_iterations as i64,
            cg_preconditioner: "auto".into(),
            xpbd_iterations: XpbdSettings::default().iterations as i64,
            precision: "f64".into(),
        }
    }
}

/// `simulation.substeps`: a whole number as written, or the word `"auto"`.
#[derive(Clone, Debug, PartialEq)]
pub enum Substeps {
    /// Chosen from the stability estimate when the simulation is built.
    Auto,
    /// As given (checked to be 1 to 100000 later).
    Given(i64),
    /// A word other than `auto` (refused by the check, which names it).
    Other(String),
}

impl<'de> Deserialize<'de> for Substeps {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Substeps;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an integer or \"auto\"")
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Substeps, E> {
                Ok(Substeps::Given(v))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Substeps, E> {
                Ok(Substeps::Given(i64::try_from(v).unwrap_or(i64::MAX)))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Substeps, E> {
                Ok(if v == "auto" { Substeps::Auto } else { Substeps::Other(v.to_owned()) })
            }
        }
        d.deserialize_any(V)
    }
}

/// `cloth`: one table (`[cloth]`, as ever) or an array of tables (`[[cloth]]`, several cloths).
#[derive(Clone, Debug)]
pub enum ClothTables {
    /// `[cloth]`.
    One(Box<ClothSection>),
    /// `[[cloth]]`, in file order.
    Many(Vec<ClothSection>),
}

impl ClothTables {
    /// The tables, in file order.
    pub fn tables(&self) -> Vec<&ClothSection> {
        match self {
            ClothTables::One(c) => vec![c],
            ClothTables::Many(list) => list.iter().collect(),
        }
    }
}

/// A table reads as [`ClothTables::One`], an array as [`ClothTables::Many`]; either way serde sees the table
/// (or each entry) itself, so an error inside one still has its full path (`cloth[1].stiffness`).
impl<'de> Deserialize<'de> for ClothTables {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Tables;
        impl<'de> serde::de::Visitor<'de> for Tables {
            type Value = ClothTables;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a table `[cloth]` or an array of tables `[[cloth]]`")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<ClothTables, A::Error> {
                let one = ClothSection::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(ClothTables::One(Box::new(one)))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<ClothTables, A::Error> {
                Vec::<ClothSection>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq))
                    .map(ClothTables::Many)
            }
        }
        d.deserialize_any(Tables)
    }
}

/// `[cloth]` (or one `[[cloth]]`): the mesh and its material.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothSection {
    /// Names the cloth in the recording (`world/cloth/<name>`) and in messages: letters, digits, `-` and `_`.
    /// Required with several cloths (`[[cloth]]`), unique; optional with one, whose recording layout stays
    /// `world/cloth` (default: none).
    pub name: Option<String>,
    /// `{ grid = { size, cells, springs } }` (a flat grid in the local XZ plane, centred on `position` and
    /// turned about its centre by `rotation`: with none, a horizontal sheet at the height of `position`),
    /// `{ disc = { radius, rings } }` (a flat disc in the same plane, centred the same way) or
    /// `{ obj = "path.obj", weld = false }` (the file's coordinates, turned about their origin by `rotation`,
    /// then moved by `position`). Required.
    pub mesh: MeshSection,
    /// Where the mesh's origin is placed, m: a grid's centre, an OBJ's origin (default `[0, 0, 0]`).
    #[serde(default, deserialize_with = "exact::array")]
    pub position: [f64; 3],
    /// Mesh orientation, degrees about X, Y, Z applied Z, X, Y like Unity (default `[0, 0, 0]`).
    #[serde(default, deserialize_with = "exact::array")]
    pub rotation: [f64; 3],
    /// A fabric preset (`"cotton"`, `"silk"`, `"denim"` (a stretch denim), `"leather"`, `"wool"`, `"polyester"`,
    /// `"rubber"`; docs/physics.md lists their sources and bending lengths)
    /// filling the five material keys below; any of them given beside it overrides it (default: none).
    pub material: Option<String>,
    /// Areal density, kg/m^2: lumped masses, a third of each triangle's area to each of its nodes
    /// (instead of `node_mass`).
    pub density: Option<f64>,
    /// Stretch modulus E_2D (Young's modulus times thickness), N/m: every structural spring's k derived from
    /// it and the mesh (instead of `stiffness`).
    pub stretch_modulus: Option<f64>,
    /// Shear modulus G_2D, N/m: the stencil's shear springs (instead of `shear_stiffness`; default with a
    /// `stretch_modulus`: 3/8 of it, an isotropic sheet with Poisson's ratio 1/3).
    pub shear_modulus: Option<f64>,
    /// Bending rigidity B, N*m (instead of `bending_stiffness`).
    pub bending_rigidity: Option<f64>,
    /// Fraction of critical damping of a 1 m stretch wave (instead of `damping`).
    pub damping_ratio: Option<f64>,
    /// Mass of every node, kg (default `1.0`).
    pub node_mass: Option<f64>,
    /// Structural spring stiffness, N/m (default `400`).
    pub stiffness: Option<f64>,
    /// Shear spring stiffness for the grid stencil, N/m (default: `stiffness`).
    pub shear_stiffness: Option<f64>,
    /// Bending spring stiffness, N/m (default `40`).
    pub bending_stiffness: Option<f64>,
    /// Damping along each spring, N*s/m (default `0.5`).
    pub damping: Option<f64>,
    /// Air drag per node, N*s/m, relative to the wind when it blows (default `0`).
    #[serde(default)]
    pub air_drag: f64,
    /// Stretch limit (Provot 1995): after each step, springs are kept below (1 + max_strain) x rest length
    /// (default: off).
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
/// `node_mass` when neither it nor `density` is given, kg.
pub const DEFAULT_NODE_MASS: f64 = 1.0;
/// `stiffness` when neither it nor `stretch_modulus` is given, N/m.
pub const DEFAULT_STIFFNESS: f64 = 400.0;
/// `bending_stiffness` when neither it nor `bending_rigidity` is given, N/m.
pub const DEFAULT_BENDING: f64 = 40.0;
/// `damping` when neither it nor `damping_ratio` is given, N*s/m.
pub const DEFAULT_DAMPING: f64 = 0.5;
fn default_strain_passes() -> i64 {
    4
}
fn default_color() -> [u8; 3] {
    [70, 130, 220]
}
fn yes() -> bool {
    true
}

/// `cloth.mesh`: exactly one of `grid`, `disc` and `obj`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSection {
    /// A generated grid.
    pub grid: Option<GridSection>,
    /// A generated disc.
    pub disc: Option<DiscSection>,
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
    /// `"triangles"` (one structural spring per triangle edge, and a bending spring across each edge two
    /// triangles share: the seed's layout) or `"stencil"` (Provot 1995: axis neighbours, both diagonals as
    /// shear springs, axis neighbours two apart as bending springs) (default `"triangles"`).
    #[serde(default = "default_springs")]
    pub springs: String,
}

/// `cloth.mesh.disc`: a flat disc in the local XZ plane, centred on `position`, in concentric rings of
/// near-equilateral triangles (ring k has 6 k nodes; 1 + 3 rings (rings + 1) nodes in all). Its springs are
/// the triangles' edges, as on an OBJ mesh.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscSection {
    /// Radius, m. Required.
    pub radius: f64,
    /// Rings of triangles from the centre to the rim, 1 to 2000; triangles' sides are about radius / rings
    /// (at least 5 keep the outline's area within 1 % of pi radius^2). Required.
    pub rings: i64,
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
    /// Poses over time: the centre interpolated linearly and the rotation by slerp from the pose at t = 0,
    /// the last pose held after the last key (default: none, the box stays put).
    #[serde(default)]
    pub keyframes: Vec<PoseKey>,
}

/// A pose keyframe (`{ time = 2.0, center = [..], rotation = [..] }`); omitted fields keep the previous
/// key's value.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseKey {
    /// Time, s, after the previous key's (keys in increasing time order). Required.
    pub time: f64,
    /// Centre, m.
    #[serde(default, deserialize_with = "exact::option")]
    pub center: Option<[f64; 3]>,
    /// Orientation, degrees about X, Y, Z.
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

/// A wind keyframe (`{ time = 3.0, enabled = false }`): from `time` on, the given fields take these values
/// (a step, not a ramp); omitted fields keep theirs.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindKeySection {
    /// Time, s, after the previous key's (keys in increasing time order). Required.
    pub time: f64,
    /// Air velocity, m/s.
    #[serde(default, deserialize_with = "exact::option")]
    pub velocity: Option<[f64; 3]>,
    /// Friction coefficient, kg/(m^2 s).
    pub friction: Option<f64>,
    /// Whether it blows.
    pub enabled: Option<bool>,
}

/// `[[colliders]]`: an obstacle the cloth cannot enter.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColliderSection {
    /// `"plane"` (with `point` and `normal`), `"sphere"` (`center`, `radius`), `"box"` (`center`,
    /// `half_extents`) or `"cylinder"` (`center`, `radius`, `height`, optional `axis`: a capped cylinder, or
    /// a flat disc support when short). Required.
    pub shape: String,
    /// Plane: a point on it, m.
    #[serde(default, deserialize_with = "exact::option")]
    pub point: Option<[f64; 3]>,
    /// Plane: its normal (need not be unit).
    #[serde(default, deserialize_with = "exact::option")]
    pub normal: Option<[f64; 3]>,
    /// Sphere, box or cylinder: centre at t = 0, m.
    #[serde(default, deserialize_with = "exact::option")]
    pub center: Option<[f64; 3]>,
    /// Sphere or cylinder: radius, m.
    pub radius: Option<f64>,
    /// Cylinder: length along its axis, cap to cap, m.
    pub height: Option<f64>,
    /// Cylinder: its axis (need not be unit; rotated by `rotation`); upright, `[0, 1, 0]`, when not given.
    #[serde(default, deserialize_with = "exact::option")]
    pub axis: Option<[f64; 3]>,
    /// Box: half size, m.
    #[serde(default, deserialize_with = "exact::option")]
    pub half_extents: Option<[f64; 3]>,
    /// Box, cylinder (or plane): orientation at t = 0, degrees (default `[0, 0, 0]`).
    #[serde(default, deserialize_with = "exact::array")]
    pub rotation: [f64; 3],
    /// Coulomb friction coefficient (default `0.5`).
    #[serde(default = "half")]
    pub friction: f64,
    /// Collision margin, m: nodes closer than this are pushed out (default `0.02`).
    #[serde(default = "default_thickness")]
    pub thickness: f64,
    /// Poses over time, as for fixers (default: none, it stays put).
    #[serde(default)]
    pub keyframes: Vec<PoseKey>,
}

fn half() -> f64 {
    0.5
}
fn default_thickness() -> f64 {
    0.02
}

/// `[self_collision]`: parts of the cloth that are not mesh neighbours keep apart and never cross.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelfCollisionSection {
    /// The distance kept between parts of the cloth that are not neighbours, m: > 0 and at most the shortest
    /// rest edge; above half the shortest rest edge it is a warning (the rest shape itself starts in
    /// contact). Required.
    pub thickness: f64,
    /// Coulomb friction coefficient between layers (default `0.3`).
    #[serde(default = "default_layer_friction")]
    pub friction: f64,
    /// Whether it acts (default `true`); `false` keeps the section (and the crossing warning) but lets the
    /// cloth pass through itself.
    #[serde(default = "yes")]
    pub enabled: bool,
}

fn default_layer_friction() -> f64 {
    0.3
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
