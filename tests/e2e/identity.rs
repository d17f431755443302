//! Recordings that open side by side and say what they are: ids derived from everything that shaped the
//! run, names, the `scene` and `summary` properties, and one fixed colour per plotted series (per variant
//! in a comparison).

use super::common::*;
use drape::record::read::{Recording, Values};

fn record(dir: &std::path::Path, file: &str, extra: &[&str]) -> Recording {
    let mut args = vec!["run", "--duration", "0.5", "--save", file];
    args.extend_from_slice(extra);
    let o = run_in(dir, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    Recording::read(&dir.join(file)).unwrap()
}

/// A static text component of an entity, by the end of its component name.
fn text(rec: &Recording, entity: &str, component: &str) -> String {
    let e = rec.entity(entity).unwrap();
    let (_, v) = e
        .statics
        .iter()
        .find(|(k, _)| *k == component || k.ends_with(&format!(":{component}")))
        .unwrap_or_else(|| panic!("{entity} has no {component}: {:?}", e.statics.keys().collect::<Vec<_>>()));
    match v {
        Values::Texts(t) => t.join(" "),
        Values::Numbers(n) => format!("{n:?}"),
    }
}

/// The static colour of a plotted series, as its packed RGBA number.
fn colour(rec: &Recording, entity: &str) -> u64 {
    let e = rec.entity(entity).unwrap();
    let v = e.statics.get("SeriesLines:colors").unwrap_or_else(|| panic!("{entity}: no static colour"));
    v.numbers()[0] as u64
}

#[test]
fn different_runs_get_different_ids_and_names_and_the_same_run_the_same() {
    let dir = scratch("identity_runs");
    let soft = record(&dir, "soft.rrd", &[]);
    let again = record(&dir, "again.rrd", &[]);
    let stiff = record(&dir, "stiff.rrd", &["--set", "cloth.stiffness=4000"]);
    let rk4 = record(&dir, "rk4.rrd", &["--integrator", "rk4"]);
    assert_eq!(soft.recording_id, again.recording_id, "the same run, the same id");
    for other in [&stiff, &rk4] {
        assert_ne!(soft.recording_id, other.recording_id, "different runs never merge in the viewer");
    }
    assert!(soft.recording_id.starts_with("drape-hanging-"), "{}", soft.recording_id);
    // Everything that shapes the run is in the name (--duration is an override too).
    assert_eq!(text(&soft, "__properties", "name"), "hanging · symplectic · simulation.duration=0.5");
    assert_eq!(
        text(&stiff, "__properties", "name"),
        "hanging · symplectic · cloth.stiffness=4000 · simulation.duration=0.5"
    );
    assert_eq!(text(&rk4, "__properties", "name"), "hanging · rk4 · simulation.duration=0.5");
    // The resolved scene and the summary are properties.
    assert_eq!(text(&stiff, "__properties/scene", "integrator"), "symplectic");
    assert_eq!(text(&stiff, "__properties/scene", "stiffness"), "4000");
    assert_eq!(text(&stiff, "__properties/scene", "overrides"), "cloth.stiffness=4000 simulation.duration=0.5");
    assert_eq!(text(&stiff, "__properties/summary", "frames"), "30");
    // --name names it by hand.
    let named = record(&dir, "named.rrd", &["--name", "my experiment"]);
    assert_eq!(text(&named, "__properties", "name"), "my experiment");
}

#[test]
fn every_series_has_a_fixed_colour_one_per_quantity_and_one_per_variant() {
    let dir = scratch("identity_colours");
    let single = record(&dir, "single.rrd", &[]);
    let energies =
        ["kinetic", "gravitational", "elastic", "total"].map(|e| colour(&single, &format!("metrics/energy/{e}")));
    let mut distinct = energies.to_vec();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), 4, "each energy its own colour: {energies:?}");
    let o =
        run_in(&dir, &["compare", "--integrators", "symplectic,rk4,implicit", "--duration", "0.3", "--save", "c.rrd"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = Recording::read(&dir.join("c.rrd")).unwrap();
    assert_eq!(text(&rec, "__properties", "name"), "hanging compare · simulation.duration=0.3");
    let mut per_variant = Vec::new();
    for v in ["symplectic", "rk4", "implicit"] {
        let c = colour(&rec, &format!("{v}/metrics/energy/total"));
        for leaf in ["metrics/energy/kinetic", "metrics/strain/max"] {
            assert_eq!(colour(&rec, &format!("{v}/{leaf}")), c, "{v}: one colour on every plot");
        }
        assert_eq!(text(&rec, &format!("{v}/metrics/energy/total"), "SeriesLines:names"), v);
        per_variant.push(c);
    }
    per_variant.sort();
    per_variant.dedup();
    assert_eq!(per_variant.len(), 3, "different variants, different colours");
}
