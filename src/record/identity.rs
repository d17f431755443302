//! Who a recording is: its id, its name and its properties, all derived from what shaped the run.
//!
//! ```text
//! id   = "drape-<scene>-<h>",  h = FNV-1a 64 of (resolved scene TOML, integrator, drape's version), hex
//! name = "<scene> · <integrator> · <key=value of each --set>"       (a comparison: "<scene> compare")
//! ```
//!
//! The same run gives the same id (and so the same file); runs that differ in anything (a `--set`, the
//! integrator, drape's version) get different ids, so recordings opened together never merge in the viewer.
//! Setting a recording id turns Rerun's automatic properties off, so the name and the properties are sent
//! explicitly: the resolved scene (`scene` property) when the stream opens, the run's summary (`summary`)
//! when it ends. The viewer's selection panel shows them.

use crate::material::Given;
use crate::scene::ClothSpec;
use crate::sim::Simulation;

/// The identity of one recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Identity {
    /// The recording id.
    pub id: String,
    /// The name shown in the viewer's recording list.
    pub name: String,
    /// The `scene` property: (key, value) pairs, values as text.
    pub scene: Vec<(String, String)>,
}

/// FNV-1a, 64 bits: a hash whose value is fixed by its definition (std's hasher may change between Rust
/// versions, and the id must not).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The overrides worth naming: every `--set` but the integrator's (named anyway).
fn named_overrides(sim: &Simulation) -> Vec<String> {
    sim.scene.overrides.iter().filter(|o| !o.trim_start().starts_with("simulation.integrator")).cloned().collect()
}

impl Identity {
    /// The identity of a single run of `sim`; `name` replaces the derived name when given.
    pub fn of_run(sim: &Simulation, name: Option<&str>) -> Identity {
        let integrator = sim.integrator.kind();
        let source = format!("{}\n{integrator}\n{}", sim.scene.resolved, env!("CARGO_PKG_VERSION"));
        let derived = std::iter::once(sim.scene.name.clone())
            .chain([integrator.name().to_owned()])
            .chain(named_overrides(sim))
            .collect::<Vec<_>>()
            .join(" · ");
        Identity {
            id: format!("drape-{}-{:016x}", sim.scene.name, fnv1a(source.as_bytes())),
            name: name.map_or(derived, str::to_owned),
            scene: scene_properties(sim),
        }
    }

    /// The identity of a comparison of `sims` (their variants' names, in order), all made with the `--set`
    /// list `shared`; `name` replaces the derived name when given.
    pub fn of_comparison(sims: &[&Simulation], variants: &[String], shared: &[String], name: Option<&str>) -> Identity {
        let first = sims.first().expect("a comparison has runs");
        let mut source = format!("{}\n", env!("CARGO_PKG_VERSION"));
        for (sim, v) in sims.iter().zip(variants) {
            source += &format!("{v}={}\n{}\n", sim.integrator.kind(), sim.scene.resolved);
        }
        let named = shared.iter().filter(|o| !o.trim_start().starts_with("simulation.integrator")).cloned();
        let derived = std::iter::once(format!("{} compare", first.scene.name)).chain(named);
        let mut scene = scene_properties(first);
        scene.retain(|(k, _)| k != "integrator");
        for (k, v) in &mut scene {
            if k == "overrides" {
                *v = shared.join(" ");
            }
        }
        scene.push(("variants".into(), variants.join(", ")));
        Identity {
            id: format!("drape-{}-compare-{:016x}", first.scene.name, fnv1a(source.as_bytes())),
            name: name.map_or_else(|| derived.collect::<Vec<_>>().join(" · "), str::to_owned),
            scene,
        }
    }
}

/// A key every cloth has: one `key` when all cloths give the same value (shown only if `when_same`), else
/// one `<name>.key` per cloth that has a value. `None`: the cloth has no such value (no `max_strain`).
fn per_cloth(
    cloths: &[ClothSpec],
    key: &str,
    when_same: bool,
    value: impl Fn(&ClothSpec) -> Option<String>,
) -> Vec<(String, String)> {
    let values: Vec<Option<String>> = cloths.iter().map(value).collect();
    if values.iter().all(|v| *v == values[0]) {
        return values[0].clone().filter(|_| when_same).map(|v| (key.to_owned(), v)).into_iter().collect();
    }
    let named = cloths.iter().enumerate().zip(values);
    named
        .filter_map(|((i, c), v)| v.map(|v| (format!("{}.{key}", c.name.clone().unwrap_or(i.to_string())), v)))
        .collect()
}

/// The resolved scene's main values, as text.
fn scene_properties(sim: &Simulation) -> Vec<(String, String)> {
    let s = &sim.scene;
    let mut out = vec![
        ("scene".to_owned(), s.name.clone()),
        ("file".to_owned(), s.file.clone()),
        ("integrator".to_owned(), sim.integrator.kind().name().to_owned()),
        ("frame_rate".to_owned(), format!("{}", s.frame_rate)),
        ("substeps".to_owned(), format!("{}", s.substeps)),
        ("step_seconds".to_owned(), format!("{:e}", sim.h)),
        ("duration".to_owned(), format!("{}", s.duration)),
        ("nodes".to_owned(), format!("{}", sim.cloth.nodes())),
        ("springs".to_owned(), format!("{}", sim.cloth.springs.len())),
    ];
    // Each quantity as the scene gave it: per node or spring, or as a material property.
    let several = s.cloths.len() > 1;
    for spec in &s.cloths {
        let m = &spec.material;
        let of = match (&spec.name, several) {
            (Some(name), true) => format!("{name}."),
            _ => String::new(),
        };
        for (q, given) in m.keyed() {
            out.push(match given {
                Given::PerItem(v) => (format!("{of}{}", q.per_item), format!("{v}")),
                Given::Physical(v) => (format!("{of}{}", q.physical), format!("{v}")),
            });
        }
    }
    // Spring damping d: one value when every cloth's is the same, else `<name>.spring_damping` per cloth.
    if sim.cloth_damping.iter().all(|d| d.to_bits() == sim.damping.to_bits()) {
        out.push(("spring_damping".to_owned(), format!("{}", sim.damping)));
    } else {
        for (i, (c, d)) in s.cloths.iter().zip(&sim.cloth_damping).enumerate() {
            out.push((format!("{}.spring_damping", c.name.clone().unwrap_or(i.to_string())), format!("{d}")));
        }
    }
    out.extend(per_cloth(&s.cloths, "air_drag", true, |c| Some(format!("{}", c.air_drag))));
    out.extend([
        ("overrides".to_owned(), s.overrides.join(" ")),
        ("drape_version".to_owned(), env!("CARGO_PKG_VERSION").to_owned()),
    ]);
    out.extend(per_cloth(&s.cloths, "max_strain", true, |c| c.strain_limit.map(|l| format!("{l}"))));
    out.extend(per_cloth(&s.cloths, "strain_passes", false, |c| c.strain_limit.map(|_| c.strain_passes.to_string())));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_has_its_published_values() {
        // The FNV-1a 64-bit test vectors (Fowler, Noll, Vo): "" and "a".
        assert_eq!(fnv1a(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x85944171f73967e8);
    }
}
