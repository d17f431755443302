//! The checks a scene passes on its way from the file ([`super::schema`]) to a [`Scene`]: one function per
//! section of the file, each failing with the file, the key and its line. Values that pass are always valid
//! for the simulation: finite numbers, positive rates and masses, keyframes in time order.

use super::schema::Substeps;
use super::schema::{
    ClothSection, ClothTables, ColliderSection, FixerSection, MeasureSection, PoseKey, SceneFile, SelfCollisionSection,
    SimulationSection, WindSection,
};
use super::schema::{DEFAULT_BENDING, DEFAULT_DAMPING, DEFAULT_NODE_MASS, DEFAULT_STIFFNESS};
use super::{locate::line_of_key, ClothSpec, FixerSpec, MeshSource, Scene, SceneError, SelfCollisionSpec};
use crate::cloth::SpringPattern;
use crate::corrections::collider::{Collider, Shape};
use crate::forces::Precision;
use crate::integrator::{ImplicitSettings, IntegratorKind, IntegratorSettings, Preconditioner, XpbdSettings};
use crate::keyframes::track::{rotation_from_degrees, Pose, Track};
use crate::keyframes::wind::{Wind, WindKey, WindNow};
use crate::material::{presets, ClothMaterial, Given, Quantity};
use crate::stability::AUTO_SUBSTEPS_FLOOR;
use glam::DVec3;
use std::path::Path;

/// Calls `fail(key, text)` for the first float that is NaN or infinite.
pub fn check_finite(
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

/// Checks values against their rules; every failure names the file, the key and its line.
pub struct Checker<'a> {
    /// The scene's text.
    pub source: &'a str,
    /// The file, as given.
    pub file: &'a str,
}

impl Checker<'_> {
    pub fn fail<T>(&self, key: &str, message: impl Into<String>) -> Result<T, SceneError> {
        Err(SceneError {
            file: self.file.to_owned(),
            line: line_of_key(self.source, key),
            key: key.to_owned(),
            message: message.into(),
        })
    }
    pub fn positive(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v > 0.0 {
            Ok(v)
        } else {
            self.fail(key, format!("must be greater than zero, got {v}"))
        }
    }
    pub fn non_negative(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v >= 0.0 {
            Ok(v)
        } else {
            self.fail(key, format!("must be zero or positive, got {v}"))
        }
    }
    pub fn count(&self, key: &str, v: i64, max: i64) -> Result<u32, SceneError> {
        if v < 1 {
            self.fail(key, format!("must be a whole number of at least 1, got {v}"))
        } else if v > max {
            self.fail(key, format!("must be at most {max}, got {v}"))
        } else {
            Ok(v as u32)
        }
    }
    pub fn track(
        &self,
        key: &str,
        center: [f64; 3],
        rotation: [f64; 3],
        keys: &[PoseKey],
    ) -> Result<Track, SceneError> {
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

/// The `[simulation]` table, checked.
struct SimulationPart {
    integrator: IntegratorKind,
    settings: IntegratorSettings,
    frame_rate: f64,
    substeps: Option<u32>,
    duration: f64,
    gravity: DVec3,
    divergence_stretch: f64,
    precision: Precision,
}

/// Checks a whole scene file into a [`Scene`], section by section.
pub fn check(raw: SceneFile, source: &str, file: &str, base: &Path, stem: &str) -> Result<Scene, SceneError> {
    let c = Checker { source, file };
    let s = check_simulation(&c, &raw.simulation)?;
    let cloths = check_cloths(&c, &raw.cloth, base)?;
    let fixers = check_fixers(&c, &raw.fixers)?;
    let (wind, has_wind) = check_wind(&c, raw.wind.as_ref())?;
    let colliders = check_colliders(&c, &raw.colliders)?;
    let self_collision = raw.self_collision.as_ref().map(|sc| check_self_collision(&c, sc)).transpose()?;
    let name = check_name(&c, raw.name.as_deref(), stem)?;
    let measure = raw.measure.as_ref().map(|m| check_measure(&c, m, &fixers, &colliders)).transpose()?;
    Ok(Scene {
        file: file.to_owned(),
        source: source.to_owned(),
        resolved: String::new(),
        overrides: Vec::new(),
        name,
        integrator: s.integrator,
        settings: s.settings,
        frame_rate: s.frame_rate,
        substeps: s.substeps.unwrap_or(AUTO_SUBSTEPS_FLOOR),
        substeps_auto: s.substeps.is_none(),
        duration: s.duration,
        gravity: s.gravity,
        divergence_stretch: s.divergence_stretch,
        precision: s.precision,
        cloths,
        fixers,
        wind,
        has_wind,
        colliders,
        self_collision,
        measure,
    })
}

/// `[measure]`: a known test, with what it needs: a fixer to clamp the cantilever, a cylinder to support the
/// drape test.
fn check_measure(
    c: &Checker,
    m: &MeasureSection,
    fixers: &[FixerSpec],
    colliders: &[Collider],
) -> Result<crate::lab::Measure, SceneError> {
    use crate::lab::Measure;
    let measure = match m.kind.as_str() {
        "cantilever" => Measure::Cantilever,
        "drape" => Measure::Drape,
        other => {
            return c.fail("measure.kind", format!("unknown measurement \"{other}\": use \"cantilever\" or \"drape\""))
        }
    };
    match measure {
        Measure::Cantilever if fixers.is_empty() => {
            c.fail("measure.kind", "the cantilever test needs a `[[fixers]]` box to clamp the strip")
        }
        Measure::Drape if !colliders.iter().any(|col| matches!(col.shape, Shape::Cylinder { .. })) => c.fail(
            "measure.kind",
            "the drape test needs a cylinder collider (`shape = \"cylinder\"`) to support the cloth",
        ),
        _ => Ok(measure),
    }
}

/// `[simulation]`: the scheme, its settings, the clock and the divergence threshold.
fn check_simulation(c: &Checker, s: &SimulationSection) -> Result<SimulationPart, SceneError> {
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
    let substeps = match &s.substeps {
        Substeps::Auto => None,
        Substeps::Given(v) => Some(c.count("simulation.substeps", *v, 100_000)?),
        Substeps::Other(w) => {
            return c
                .fail("simulation.substeps", format!("must be a whole number of at least 1 or \"auto\", got \"{w}\""))
        }
    };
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
    let preconditioner = match Preconditioner::parse(&s.cg_preconditioner) {
        Ok(p) => p,
        Err(m) => return c.fail("simulation.cg_preconditioner", m),
    };
    let xpbd_iterations = c.count("simulation.xpbd_iterations", s.xpbd_iterations, 10_000)?;

    Ok(SimulationPart {
        integrator,
        settings: IntegratorSettings {
            implicit: ImplicitSettings { tolerance, max_iterations, preconditioner },
            xpbd: XpbdSettings { iterations: xpbd_iterations },
        },
        frame_rate,
        substeps,
        duration,
        gravity: DVec3::from(s.gravity),
        divergence_stretch,
        precision,
    })
}

/// `[cloth]`, or every entry of `[[cloth]]`: names (required with several: letters, digits, `-` and `_`,
/// unique, not `springs` or `pinned`, which name entities under `world/cloth`); each table's keys are its
/// own (`air_drag`, `max_strain` and `strain_passes` act on that cloth alone).
fn check_cloths(c: &Checker, raw: &ClothTables, base: &Path) -> Result<Vec<ClothSpec>, SceneError> {
    let tables = raw.tables();
    let several = tables.len() > 1;
    if tables.is_empty() {
        return c.fail("cloth", "`[[cloth]]` holds no cloth: give at least one `[[cloth]]` table");
    }
    let mut parts: Vec<ClothSpec> = Vec::with_capacity(tables.len());
    for (i, cl) in tables.iter().enumerate() {
        let key = match raw {
            ClothTables::One(_) => "cloth".to_owned(),
            ClothTables::Many(_) => format!("cloth[{i}]"),
        };
        let name_key = format!("{key}.name");
        match cl.name.as_deref() {
            None if several => {
                return c.fail(
                    &key,
                    format!(
                        "`name` is required when the scene has several cloths (this is cloth {i} of {}): e.g.                          name = \"napkin\"",
                        tables.len()
                    ),
                )
            }
            None => {}
            Some(name) => {
                let allowed = |ch: char| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_';
                if name.is_empty() || !name.chars().all(allowed) {
                    return c.fail(
                        &name_key,
                        format!("\"{name}\" is not a cloth name: use letters, digits, `-` and `_` (at least one)"),
                    );
                }
                if name == "springs" || name == "pinned" {
                    return c.fail(
                        &name_key,
                        format!("\"{name}\" is taken: `world/cloth/{name}` is a cloth's own entity; choose another name"),
                    );
                }
                if let Some(j) = parts.iter().position(|p| p.name.as_deref() == Some(name)) {
                    return c.fail(&name_key, format!("\"{name}\" is already the name of cloth {j}: names must be unique"));
                }
            }
        }
        let part = check_cloth(c, cl, base, &key)?;
        parts.push(part);
    }
    Ok(parts)
}

/// One cloth table (`key` is `cloth` or `cloth[i]`): the mesh and the material (per node and per spring).
fn check_cloth(c: &Checker, cl: &ClothSection, base: &Path, key: &str) -> Result<ClothSpec, SceneError> {
    let k = |name: &str| format!("{key}.{name}");
    let given = [cl.mesh.grid.is_some(), cl.mesh.disc.is_some(), cl.mesh.obj.is_some()];
    if given.iter().filter(|&&g| g).count() > 1 {
        return c.fail(&k("mesh"), "give one of `grid`, `disc` and `obj`, not several");
    }
    if let Some(d) = &cl.mesh.disc {
        if cl.mesh.weld {
            return c.fail(&k("mesh.weld"), "only applies to OBJ meshes; a disc has no duplicate vertices");
        }
        let radius = c.positive(&k("mesh.disc.radius"), d.radius)?;
        if !radius.is_finite() {
            return c.fail(&k("mesh.disc.radius"), "must be a finite number of metres");
        }
        let rings = c.count(&k("mesh.disc.rings"), d.rings, 2000)? as usize;
        let mesh = MeshSource::Disc { radius, rings };
        return check_cloth_material(c, cl, key, mesh);
    }
    let mesh = match (&cl.mesh.grid, &cl.mesh.obj) {
        (Some(g), None) => {
            let size = [c.positive(&k("mesh.grid.size"), g.size[0])?, c.positive(&k("mesh.grid.size"), g.size[1])?];
            let max_cells = 1 << 20;
            let cells = [
                c.count(&k("mesh.grid.cells"), g.cells[0], max_cells)? as usize,
                c.count(&k("mesh.grid.cells"), g.cells[1], max_cells)? as usize,
            ];
            let nodes = (cells[0] + 1) * (cells[1] + 1);
            if nodes > crate::mesh::MAX_NODES {
                let most = crate::mesh::MAX_NODES;
                return c.fail(
                    &k("mesh.grid.cells"),
                    format!("{nodes} nodes is more than drape handles ({most}: node and spring ids are 32-bit)"),
                );
            }
            let stencil = match g.springs.as_str() {
                "triangles" => SpringPattern::Triangles,
                "stencil" => SpringPattern::Stencil,
                other => {
                    return c.fail(
                        &k("mesh.grid.springs"),
                        format!("unknown spring layout \"{other}\": use \"triangles\" or \"stencil\""),
                    )
                }
            };
            if cl.mesh.weld {
                return c.fail(&k("mesh.weld"), "only applies to OBJ meshes; a grid has no duplicate vertices");
            }
            MeshSource::Grid { size, cells, stencil }
        }
        (None, Some(obj)) => MeshSource::Obj { path: base.join(obj), weld: cl.mesh.weld },
        (Some(_), Some(_)) => unreachable!("refused above"),
        (None, None) => {
            return c.fail(
                &k("mesh"),
                "needs `grid = { size = [x, z], cells = [nx, nz] }`, `disc = { radius = r, rings = n }` or `obj = \"file.obj\"`",
            )
        }
    };
    check_cloth_material(c, cl, key, mesh)
}

/// The rest of a cloth table once its mesh is known.
fn check_cloth_material(c: &Checker, cl: &ClothSection, key: &str, mesh: MeshSource) -> Result<ClothSpec, SceneError> {
    let k = |name: &str| format!("{key}.{name}");
    let material = check_material(c, cl, key)?;
    let air_drag = c.non_negative(&k("air_drag"), cl.air_drag)?;
    let strain_limit = match cl.max_strain {
        Some(m) => Some(c.non_negative(&k("max_strain"), m)?),
        None => None,
    };
    let strain_passes = c.count(&k("strain_passes"), cl.strain_passes, 1000)?;

    Ok(ClothSpec {
        name: cl.name.clone(),
        key: key.to_owned(),
        mesh,
        position: DVec3::from(cl.position),
        rotation: rotation_from_degrees(cl.rotation),
        material,
        air_drag,
        strain_limit,
        strain_passes,
        color: cl.color,
    })
}

/// The material keys of `[cloth]`: for each quantity the per-node or per-spring key, or the material
/// property (given, or from the `material` preset), never both given; defaults per node and per spring.
fn check_material(c: &Checker, cl: &ClothSection, key: &str) -> Result<ClothMaterial, SceneError> {
    let k = |name: &str| format!("{key}.{name}");
    let preset = match cl.material.as_deref() {
        None => None,
        Some(name) => match presets::find(name) {
            Some(p) => Some(p),
            None => {
                return c.fail(
                    &k("material"),
                    format!("unknown material \"{name}\": use {} (or give the material keys)", presets::names()),
                )
            }
        },
    };
    // A quantity given as the material's property, per node or spring, or by the preset (never two of them).
    let pick = |q: Quantity, given: Option<f64>, from_preset: Option<f64>, item_given: Option<f64>| {
        let (phys, item) = (q.physical, q.per_item);
        let key = k(phys);
        let check = |key: &str, v: f64| if q.positive { c.positive(key, v) } else { c.non_negative(key, v) };
        match (given, item_given) {
            (Some(_), Some(_)) => c.fail(
                &key,
                format!(
                    "`{phys}` and `{item}` both give the cloth's {}: use one (`{phys}` is the material's, \
                     `{item}` is per node or per spring)",
                    q.what
                ),
            ),
            (Some(v), None) => Ok(Some(Given::Physical(check(&key, v)?))),
            (None, Some(v)) => Ok(Some(Given::PerItem(check(&k(item), v)?))),
            (None, None) => Ok(from_preset.map(Given::Physical)),
        }
    };
    let [q_mass, q_stretch, q_shear, q_bending, q_damping] = ClothMaterial::QUANTITIES;
    let mass =
        pick(q_mass, cl.density, preset.map(|p| p.density), cl.node_mass)?.unwrap_or(Given::PerItem(DEFAULT_NODE_MASS));
    if let Given::PerItem(m) = mass {
        if (1.0 / m).is_infinite() {
            let m = Shown(m);
            return c.fail(
                &k(q_mass.per_item),
                format!("{m} kg is too small: its inverse overflows (use at least 1e-300)"),
            );
        }
    }
    let stretch = pick(q_stretch, cl.stretch_modulus, preset.map(|p| p.stretch_modulus), cl.stiffness)?
        .unwrap_or(Given::PerItem(DEFAULT_STIFFNESS));
    let shear = pick(q_shear, cl.shear_modulus, preset.map(|p| p.shear_modulus), cl.shear_stiffness)?.unwrap_or(
        match stretch {
            Given::PerItem(k) => Given::PerItem(k),
            Given::Physical(e) => Given::Physical(0.375 * e),
        },
    );
    let bending = pick(q_bending, cl.bending_rigidity, preset.map(|p| p.bending_rigidity), cl.bending_stiffness)?
        .unwrap_or(Given::PerItem(DEFAULT_BENDING));
    let damping = pick(q_damping, cl.damping_ratio, preset.map(|p| p.damping_ratio), cl.damping)?
        .unwrap_or(Given::PerItem(DEFAULT_DAMPING));
    Ok(ClothMaterial { mass, stretch, shear, bending, damping })
}

/// `[[fixers]]`: boxes with their keyframed poses.
fn check_fixers(c: &Checker, raw: &[FixerSection]) -> Result<Vec<FixerSpec>, SceneError> {
    let mut fixers = Vec::new();
    for (i, f) in raw.iter().enumerate() {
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

    Ok(fixers)
}

/// `[wind]`: the air's velocity and friction, with keyframes; off when the table is absent.
fn check_wind(c: &Checker, raw: Option<&WindSection>) -> Result<(Wind, bool), SceneError> {
    Ok(match raw {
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
    })
}

/// `[[colliders]]`: planes, spheres and boxes, each with the keys its shape takes.
fn check_colliders(c: &Checker, raw: &[ColliderSection]) -> Result<Vec<Collider>, SceneError> {
    let mut colliders = Vec::new();
    for (i, col) in raw.iter().enumerate() {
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
            ("height", col.height.is_some()),
            ("axis", col.axis.is_some()),
        ];
        let allowed: &[&str] = match col.shape.as_str() {
            "plane" => &["point", "normal"],
            "sphere" => &["center", "radius"],
            "box" => &["center", "half_extents"],
            "cylinder" => &["center", "radius", "height", "axis"],
            _ => &["point", "normal", "center", "radius", "half_extents", "height", "axis"],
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
                // A length that overflows ([1e200, 1e200, 0]) or underflows ([1e-320, 0, 0]) is normalised
                // after scaling by the largest component (exact: a division by it gives 1 there).
                let n = if n.length().is_finite() && n.length() >= f64::MIN_POSITIVE {
                    n
                } else {
                    n / n.abs().max_element()
                };
                if n.length().is_nan() || n.length() == 0.0 {
                    return c.fail(&format!("{key}.normal"), "must not be the zero vector");
                }
                (Shape::Plane { normal: n.normalize() }, need3("point", col.point)?)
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
            "cylinder" => {
                let r = col.radius.map_or_else(|| c.fail(&key, "a cylinder collider needs `radius`"), Ok)?;
                let height = col.height.map_or_else(|| c.fail(&key, "a cylinder collider needs `height`"), Ok)?;
                let axis = DVec3::from(col.axis.unwrap_or([0.0, 1.0, 0.0]));
                let axis = axis / axis.abs().max_element();
                if !axis.is_finite() || axis.length() == 0.0 {
                    return c.fail(&format!("{key}.axis"), "must be a finite vector other than zero");
                }
                let shape = Shape::Cylinder {
                    axis: axis.normalize(),
                    radius: c.positive(&format!("{key}.radius"), r)?,
                    half_height: c.positive(&format!("{key}.height"), height)? / 2.0,
                };
                (shape, need3("center", col.center)?)
            }
            other => {
                return c.fail(
                    &format!("{key}.shape"),
                    format!("unknown collider shape \"{other}\": use \"plane\", \"sphere\", \"box\" or \"cylinder\""),
                )
            }
        };
        let track = c.track(&key, center, col.rotation, &col.keyframes)?;
        colliders.push(Collider { shape, track, friction, thickness });
    }

    Ok(colliders)
}

/// `[self_collision]`: a positive thickness, a friction coefficient of zero or more.
fn check_self_collision(c: &Checker, sc: &SelfCollisionSection) -> Result<SelfCollisionSpec, SceneError> {
    Ok(SelfCollisionSpec {
        thickness: c.positive("self_collision.thickness", sc.thickness)?,
        friction: c.non_negative("self_collision.friction", sc.friction)?,
        enabled: sc.enabled,
    })
}

/// The largest thickness allowed, in shortest rest edges: beyond it the rest shape itself is in contact and
/// the push fights the springs.
pub const MAX_THICKNESS_PER_EDGE: f64 = 1.0;

/// `self_collision.thickness` against the built cloth's shortest rest edge `shortest` (m): an error above
/// [`MAX_THICKNESS_PER_EDGE`] edges, a warning (returned) above half an edge.
pub fn self_collision_thickness(scene: &Scene, shortest: f64) -> Result<Option<String>, SceneError> {
    let Some(sc) = scene.self_collision else { return Ok(None) };
    let c = Checker { source: &scene.source, file: &scene.file };
    let d = sc.thickness;
    if d > MAX_THICKNESS_PER_EDGE * shortest {
        return c.fail(
            "self_collision.thickness",
            format!(
                "is {d} m, more than the cloth's shortest rest edge ({shortest:.4} m): neighbouring parts of the \
                 cloth would be in contact at rest; use at most {shortest:.4} m, best under half of it"
            ),
        );
    }
    Ok((d > 0.5 * shortest).then(|| {
        format!(
            "self_collision.thickness = {d} m is more than half the shortest rest edge ({shortest:.4} m): parts of the \
             cloth two triangles apart may start within the thickness of each other: the cloth is pushed out of its \
             rest shape, looks stiffer than it is and folds no tighter than twice the thickness"
        )
    }))
}

/// `name`: the scene's name (default: the file's), which names its outputs.
fn check_name(c: &Checker, name: Option<&str>, stem: &str) -> Result<String, SceneError> {
    let name = name.map_or_else(|| stem.to_owned(), str::to_owned);
    if name.is_empty() || name.contains(['/', '\\']) {
        return c.fail("name", format!("must be a non-empty name without slashes, got \"{name}\""));
    }
    Ok(name)
}
