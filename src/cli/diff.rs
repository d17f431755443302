//! `drape diff A.rrd B.rrd`: a regression verdict. Both recordings are read back with Rerun's decoder
//! ([`Recording::read`]); for every cloth (`world/cloth`, or `<variant>/world/cloth` in a comparison) the
//! frames each holds are compared, and at each common frame the distance between corresponding nodes:
//!
//! ```text
//! d(f, e, i) = | x_B(f, e, i) - x_A(f, e, i) |     frame f, cloth entity e, node i, metres (positions as
//!                                                   recorded, f32)
//! same  <=>  both hold the same frames  and  d(f, e, i) <= tolerance for every f, e, i
//! ```
//!
//! Exit 0 when the same (tolerance 0: bit-identical positions), 4 when different, 2 when the files are not
//! drape recordings of one scene (unreadable, other scenes, missing cloths, other node counts).

use super::output::{check_writable, write_json};
use super::{DiffArgs, Failure};
use crate::record::read::Recording;
use serde_json::{json, Value};
use std::collections::BTreeSet;
use std::path::Path;

const POSITIONS: &str = "Mesh3D:vertex_positions";

/// Where the largest (or first) deviation is.
#[derive(Clone, Debug, PartialEq)]
struct At {
    frame: i64,
    entity: String,
    node: usize,
    distance: f64,
}

impl At {
    fn json(&self) -> Value {
        json!({ "frame": self.frame, "entity": self.entity, "node": self.node, "distance": self.distance })
    }
}

/// One cloth entity compared.
struct Compared {
    entity: String,
    nodes: usize,
    common: usize,
    max: Option<At>,
    first: Option<At>,
}

/// A recording by `verify`'s rules: not one (or missing) is bad input, exit 2; a damaged one exit 1.
fn read(path: &Path, which: &str) -> Result<Recording, Failure> {
    super::verify::read(path).map_err(|e| match e {
        Failure::Input(m) => Failure::Input(format!("{which} {m}")),
        other => Failure::Other(anyhow::anyhow!("{which} {}", other.message())),
    })
}

/// Cloth entities with positions over time.
fn cloths(rec: &Recording) -> BTreeSet<String> {
    rec.entities
        .iter()
        .filter(|(k, e)| {
            // `world/cloth`, `<variant>/world/cloth`, and with several cloths `.../world/cloth/<name>`.
            let cloth = k.starts_with("world/cloth") || k.contains("/world/cloth");
            cloth && !e.frames_with(POSITIONS).is_empty()
        })
        .map(|(k, _)| k.clone())
        .collect()
}

/// A distance for people: `0 m`, `2.257e-4 m`.
fn metres(x: f64) -> String {
    if x == 0.0 {
        "0 m".into()
    } else {
        format!("{x:.3e} m")
    }
}

fn span(frames: &[i64]) -> String {
    match (frames.first(), frames.last()) {
        (Some(a), Some(b)) => format!("frames {a}..={b} ({})", frames.len()),
        _ => "no frames".into(),
    }
}

fn span_json(frames: &[i64]) -> Value {
    json!({ "first": frames.first(), "last": frames.last(), "count": frames.len() })
}

/// The scene a recording is of: its `scene` property's `scene` field (`None` for a recording without it).
fn scene_of(rec: &Recording) -> Option<String> {
    let props = rec.entities.get("__properties/scene")?;
    let (_, v) = props.statics.iter().find(|(k, _)| *k == "scene" || k.ends_with(":scene"))?;
    v.texts().first().cloned()
}

/// `drape diff`.
pub fn diff(args: DiffArgs) -> Result<(), Failure> {
    let tol = args.tolerance;
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(Failure::Input(format!("--tolerance: must be a distance in metres, 0 or more; got {tol}")));
    }
    if let Some(s) = &args.summary {
        check_writable(s)?;
    }
    let (pa, pb) = (&args.a, &args.b);
    let a = read(pa, "A")?;
    let b = read(pb, "B")?;
    // The recording ids differ whenever anything that shaped the runs did (record/identity.rs); the scene's
    // name, in the `scene` property, says whether they are runs of one scene.
    let (sa, sb) = (scene_of(&a), scene_of(&b));
    if sa != sb {
        return Err(Failure::Input(format!(
            "{} and {} are recordings of different scenes (`{}` and `{}`)",
            pa.display(),
            pb.display(),
            sa.unwrap_or_else(|| a.recording_id.clone()),
            sb.unwrap_or_else(|| b.recording_id.clone())
        )));
    }
    let (ca, cb) = (cloths(&a), cloths(&b));
    let entities: Vec<String> = match &args.entity {
        Some(e) => {
            let e = e.trim_start_matches('/').to_owned();
            for (rec, set, p) in [(&a, &ca, pa), (&b, &cb, pb)] {
                if !set.contains(&e) {
                    let what =
                        if rec.entities.contains_key(&e) { "has no cloth positions at" } else { "has no entity" };
                    return Err(Failure::Input(format!(
                        "--entity: {} {what} `{e}`; its cloths: {}",
                        p.display(),
                        set.iter().cloned().collect::<Vec<_>>().join(", ")
                    )));
                }
            }
            vec![e]
        }
        None => {
            if ca.is_empty() {
                return Err(Failure::Input(format!("A {}: not a drape recording: no `world/cloth`", pa.display())));
            }
            if ca != cb {
                let only = |x: &BTreeSet<String>, y: &BTreeSet<String>| x.difference(y).cloned().collect::<Vec<_>>();
                return Err(Failure::Input(format!(
                    "{} and {} do not hold the same cloths (only in A: [{}]; only in B: [{}])",
                    pa.display(),
                    pb.display(),
                    only(&ca, &cb).join(", "),
                    only(&cb, &ca).join(", ")
                )));
            }
            ca.into_iter().collect()
        }
    };

    let mut compared = Vec::new();
    let (mut frames_a, mut frames_b) = (BTreeSet::new(), BTreeSet::new());
    for name in &entities {
        let (ea, eb) = (&a.entities[name], &b.entities[name]);
        let (fa, fb) = (ea.frames_with(POSITIONS), eb.frames_with(POSITIONS));
        let nodes = |e: &crate::record::read::Entity, f: i64| e.at(f, POSITIONS).map_or(0, |v| v.numbers().len() / 3);
        let (na, nb) = (nodes(ea, fa[0]), nodes(eb, fb[0]));
        if na != nb {
            return Err(Failure::Input(format!(
                "`{name}` has {na} nodes in {} and {nb} in {}: not recordings of one scene",
                pa.display(),
                pb.display()
            )));
        }
        frames_a.extend(fa.iter().copied());
        frames_b.extend(fb.iter().copied());
        let sb: BTreeSet<i64> = fb.iter().copied().collect();
        let mut c = Compared { entity: name.clone(), nodes: na, common: 0, max: None, first: None };
        for &f in fa.iter().filter(|f| sb.contains(f)) {
            let (xa, xb) = (ea.at(f, POSITIONS).unwrap().numbers(), eb.at(f, POSITIONS).unwrap().numbers());
            if xa.len() != xb.len() {
                return Err(Failure::Input(format!(
                    "`{name}` changes its node count at frame {f}: not recordings of one scene"
                )));
            }
            c.common += 1;
            for (i, (p, q)) in xa.chunks_exact(3).zip(xb.chunks_exact(3)).enumerate() {
                let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                // `!(d <= tol)` also catches NaN.
                let d = if d.is_nan() { f64::INFINITY } else { d };
                if c.max.as_ref().is_none_or(|m| d > m.distance) {
                    c.max = Some(At { frame: f, entity: name.clone(), node: i, distance: d });
                }
                if d > tol && c.first.is_none() {
                    c.first = Some(At { frame: f, entity: name.clone(), node: i, distance: d });
                }
            }
        }
        compared.push(c);
    }
    let frames_a: Vec<i64> = frames_a.into_iter().collect();
    let frames_b: Vec<i64> = frames_b.into_iter().collect();
    let only_a: Vec<i64> = frames_a.iter().filter(|f| frames_b.binary_search(f).is_err()).copied().collect();
    let only_b: Vec<i64> = frames_b.iter().filter(|f| frames_a.binary_search(f).is_err()).copied().collect();
    let max = compared.iter().filter_map(|c| c.max.clone()).max_by(|x, y| x.distance.total_cmp(&y.distance));
    let first = compared.iter().filter_map(|c| c.first.clone()).min_by_key(|x| x.frame);
    let first_missing = only_a.first().into_iter().chain(only_b.first()).min().copied();
    let identical = first.is_none() && only_a.is_empty() && only_b.is_empty();

    outln!("A: {}: {}", pa.display(), span(&frames_a));
    outln!("B: {}: {}", pb.display(), span(&frames_b));
    for c in &compared {
        let largest = c.max.as_ref().map_or("-".to_owned(), |m| metres(m.distance));
        outln!("{}: {} nodes, {} common frames, largest deviation {largest}", c.entity, c.nodes, c.common);
    }
    if let Some(f) = &first {
        outln!("first difference: frame {}, {} node {}, {}", f.frame, f.entity, f.node, metres(f.distance));
    }
    if let (Some(m), false) = (&max, identical) {
        outln!("largest deviation: {} at frame {}, {} node {}", metres(m.distance), m.frame, m.entity, m.node);
    }
    if !only_a.is_empty() {
        outln!("only in A: {}", span(&only_a));
    }
    if !only_b.is_empty() {
        outln!("only in B: {}", span(&only_b));
    }

    let common = frames_a.len() - only_a.len();
    let verdict = if identical {
        match (&max, tol == 0.0) {
            (_, true) => format!("same: bit-identical cloth positions at all {common} frames"),
            (Some(m), false) => {
                format!("same within {}: largest deviation {} over {common} frames", metres(tol), metres(m.distance))
            }
            (None, false) => format!("same within {} over {common} frames", metres(tol)),
        }
    } else {
        let from = first.as_ref().map(|f| f.frame).into_iter().chain(first_missing).min().unwrap_or(0);
        let mut why = Vec::new();
        if let Some(m) = &max {
            if first.is_some() {
                why.push(format!(
                    "largest deviation {} at frame {}, {} node {} (tolerance {})",
                    metres(m.distance),
                    m.frame,
                    m.entity,
                    m.node,
                    metres(tol)
                ));
            }
        }
        if !only_a.is_empty() || !only_b.is_empty() {
            why.push(format!("A has {}, B has {}", span(&frames_a), span(&frames_b)));
        }
        format!("DIFFERENT: cloth motion changed from frame {from} on: {}", why.join("; "))
    };
    if let Some(s) = &args.summary {
        let value = json!({
            "a": pa.display().to_string(),
            "b": pb.display().to_string(),
            "tolerance": tol,
            "identical": identical,
            "verdict": verdict,
            "frames": { "a": span_json(&frames_a), "b": span_json(&frames_b), "common": common,
                        "only_a": span_json(&only_a), "only_b": span_json(&only_b) },
            "first_difference": first.as_ref().map(At::json),
            "max_deviation": max.as_ref().map(At::json),
            "entities": compared.iter().map(|c| json!({
                "entity": c.entity, "nodes": c.nodes, "common_frames": c.common,
                "max_deviation": c.max.as_ref().map(At::json),
                "first_difference": c.first.as_ref().map(At::json),
            })).collect::<Vec<_>>(),
        });
        write_json(s, &value)?;
    }
    if identical {
        outln!("{verdict}");
        Ok(())
    } else {
        Err(Failure::Differ(verdict))
    }
}
