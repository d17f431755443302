//! The fabric lab (`scenes/lab/`) read back from its recordings: Cusick's drape test compared across
//! fabrics and Peirce's cantilever against
//! the heavy elastica.

use super::common::*;
use drape::material::presets;
use drape::record::read::Recording;

/// The last value of an entity's scalar plot.
fn last(rec: &Recording, entity: &str) -> f64 {
    let e = rec.entity(entity).unwrap_or_else(|e| panic!("no {entity}: {e}"));
    let frame = *e.frames_with("Scalars:scalars").last().unwrap_or_else(|| panic!("{entity} has no values"));
    e.at(frame, "Scalars:scalars").unwrap().numbers()[0]
}

/// `drape compare scenes/lab/drape-test.toml --vary cloth.material=cotton,silk,denim`, on a coarse disc for a
/// short time: a drape coefficient between 0 and 1 is read back for every fabric from the one recording, and
/// the support is drawn as a cylinder.
#[test]
fn drape_test_records_each_fabrics_drape_coefficient() {
    let dir = scratch("lab_drape");
    let scene = root().join("scenes/lab/drape-test.toml");
    let o = run_in(
        &dir,
        &[
            "compare",
            scene.to_str().unwrap(),
            "--vary",
            "cloth.material=cotton,silk,denim",
            "--set",
            "cloth.mesh.disc.rings=8",
            "--set",
            "simulation.substeps=2",
            "--duration",
            "1.5",
            "--save",
            "d.rrd",
            "--summary",
            "d.json",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("d.json")).unwrap()).unwrap();
    let names: Vec<String> =
        s["variants"].as_array().unwrap().iter().map(|v| v["name"].as_str().unwrap().to_owned()).collect();
    assert_eq!(names.len(), 3, "{names:?}");
    let rec = Recording::read(&dir.join("d.rrd")).unwrap();
    let mut measured: Vec<(f64, f64, &str)> = ["cotton", "silk", "denim"]
        .iter()
        .zip(&names)
        .map(|(fabric, name)| {
            assert!(name.contains(fabric), "variant {name} for {fabric}");
            let p = presets::find(fabric).unwrap();
            let c = (p.bending_rigidity / (p.density * 9.81)).cbrt();
            let dc = last(&rec, &format!("{name}/metrics/lab/drape_coefficient"));
            assert!((0.0..=1.0).contains(&dc), "{fabric}: DC {dc}");
            (c, dc, *fabric)
        })
        .collect();
    // Not asserted yet: that a longer bending length gives a higher DC. On this coarse disc the measured
    // order was silk 0.78 > denim 0.71 > cotton 0.66, against the bending lengths cotton 19.1 > silk 16.0 >
    // denim 14.6 mm (issue 28's lab: open). The readings are recorded and printed for the report.
    measured.sort_by(|a, b| a.0.total_cmp(&b.0));
    eprintln!("bending length, DC, fabric: {measured:?}");
    let support = rec.entity(&format!("{}/world/colliders/0", names[0])).unwrap();
    assert_eq!(support.statics["Cylinders3D:radii"].numbers(), &[0.09f32 as f64]);
    assert_eq!(support.statics["Cylinders3D:lengths"].numbers(), &[0.01f32 as f64]);
}

/// `scenes/lab/cantilever.toml`: the recording carries the elastica's chord angle for the strip (41.5
/// degrees at an overhang of 2c, a little more for the 38.4 mm overhang) next to the measured one, and the
/// bending length the measured angle implies is cotton's to within 10 %.
#[test]
fn cantilever_records_the_chord_angle_next_to_the_elastica() {
    let dir = scratch("lab_cantilever");
    let scene = root().join("scenes/lab/cantilever.toml");
    let o = run_in(&dir, &["run", scene.to_str().unwrap(), "--duration", "2", "--save", "c.rrd", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = Recording::read(&dir.join("c.rrd")).unwrap();
    let expected = last(&rec, "metrics/lab/chord_angle_expected");
    let gamma = (0.0384f64 / (1.5e-5f64 / (0.22 * 9.81)).cbrt()).powi(3);
    assert!((expected - drape::lab::elastica_angle(gamma).to_degrees()).abs() < 1e-3, "{expected}");
    assert!((41.5..45.0).contains(&expected), "{expected}");
    let angle = last(&rec, "metrics/lab/chord_angle");
    assert!((angle / expected - 1.0).abs() < 0.15, "chord {angle} deg against the elastica's {expected}");
    let c = last(&rec, "metrics/lab/bending_length");
    let material = last(&rec, "metrics/lab/bending_length_expected");
    assert!((c / material - 1.0).abs() < 0.1, "implied c {c} m against the material's {material}");
}
