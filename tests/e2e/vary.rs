//! `compare --vary` and `--reference`, and the energy ledger, read back from real recordings: the product of
//! two keys, each variant named, placed, coloured and measured against the reference; the error of
//! symplectic Euler first order, rk4's far below; the ledger's books balanced for a damped hanging cloth.

use super::common::*;
use drape::record::read::Recording;

/// The numbers of an entity's scalar plot at every frame it has, in frame order.
fn series(rec: &Recording, entity: &str) -> Vec<f64> {
    let e = rec.entity(entity).unwrap_or_else(|e| panic!("no {entity}: {e}"));
    e.frames_with("Scalars:scalars").iter().map(|&f| e.at(f, "Scalars:scalars").unwrap().numbers()[0]).collect()
}

#[test]
fn two_keys_give_their_product_each_variant_placed_coloured_and_measured_against_the_reference() {
    let dir = scratch("vary_product");
    let o = run_in(
        &dir,
        &[
            "compare",
            "--vary",
            "simulation.substeps=10,40",
            "--integrators",
            "symplectic,rk4",
            "--reference",
            "--duration",
            "1",
            "--save",
            "v.rrd",
            "--summary",
            "v.json",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("v.json")).unwrap()).unwrap();
    let variants = s["variants"].as_array().unwrap();
    let names: Vec<&str> = variants.iter().map(|v| v["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "simulation.substeps-10_symplectic",
            "simulation.substeps-10_rk4",
            "simulation.substeps-40_symplectic",
            "simulation.substeps-40_rk4"
        ]
    );
    assert_eq!(variants[3]["overrides"]["simulation.substeps"], 40);
    assert_eq!(variants[3]["overrides"]["simulation.integrator"], "rk4");
    assert_eq!(s["reference"]["integrator"], "rk4");
    assert_eq!(s["reference"]["substeps"], 80, "8x the scene's 10 substeps, as a number");
    // Each variant's wall time is its own, the reference timed apart (every variant used to show the
    // reference's): rk4 at 80 substeps does 32 times the work of symplectic at 10.
    let wall = |v: &serde_json::Value| v["wall_seconds"].as_f64().unwrap();
    assert!(
        wall(&s["variants"][0]) < wall(&s["reference"]),
        "{} vs the reference's {}",
        s["variants"][0],
        s["reference"]
    );

    let rec = Recording::read(&dir.join("v.rrd")).unwrap();
    let mut colours = Vec::new();
    let mut places = Vec::new();
    for n in &names {
        for leaf in ["metrics/error/max", "metrics/error/rms", "metrics/energy/dissipated", "metrics/energy/drift"] {
            assert_eq!(series(&rec, &format!("{n}/{leaf}")).len(), 61, "{n}/{leaf} on every frame");
        }
        let cloth = rec.entity(&format!("{n}/world/cloth")).unwrap();
        let coloured = cloth.at(60, "Mesh3D:vertex_colors").expect("the cloth coloured by its error");
        assert_eq!(coloured.numbers().len(), 121, "one colour per node");
        let series_colour =
            rec.entity(&format!("{n}/metrics/error/max")).unwrap().statics["SeriesLines:colors"].numbers()[0];
        colours.push(series_colour as u64);
        let t = rec.entity(&format!("{n}/world")).unwrap().statics["Transform3D:translation"].numbers().to_vec();
        places.push((t[0], t[1]));
    }
    colours.sort();
    colours.dedup();
    assert_eq!(colours.len(), 4, "one colour per variant");
    // A grid: the integrators in columns, the substeps in rows.
    assert_eq!(places[0].1, places[1].1);
    assert!(places[2].1 < places[0].1 - 10.0, "the second row below the first: {places:?}");
    assert_eq!(places[0].0, places[2].0);
    assert!(places[1].0 > places[0].0 + 10.0, "columns side by side: {places:?}");
    rec.entity("reference/world/cloth").expect("the reference is recorded");
    let key = rec.entity("legend").unwrap().statics["TextDocument:text"].texts().join(" ");
    assert!(key.contains("distance from the reference") && key.contains("log scale"), "{key}");

    // Honest numerics: symplectic Euler is first order (4x the substeps, about 4x less error); rk4 is far
    // more accurate than both.
    let error = |i: usize| variants[i]["error"].as_f64().unwrap();
    let ratio = error(0) / error(2);
    assert!((2.0..=8.0).contains(&ratio), "symplectic error ratio for 4x substeps: {ratio}");
    assert!(error(1) * 20.0 < error(0), "rk4 {} vs symplectic {}", error(1), error(0));
    assert!(error(3) < error(1), "rk4 converges too");
    // The summary's figure is the largest of the recorded per-frame maxima.
    let recorded = series(&rec, "simulation.substeps-10_symplectic/metrics/error/max").into_iter().fold(0.0, f64::max);
    assert!((recorded - error(0)).abs() <= 1e-6 * error(0), "{recorded} vs {}", error(0));
}

#[test]
fn the_ledger_balances_a_damped_hanging_cloth_and_shows_numerical_damping() {
    let dir = scratch("ledger");
    let mut drift = Vec::new();
    let mut growth = 0.0;
    for integrator in ["symplectic", "implicit", "explicit"] {
        let file = format!("{integrator}.rrd");
        // The default cotton sheet, its fixer held still: damping and the wind's resistance dissipate.
        // Explicit Euler at a stable step: `drape check` asks for 134 substeps or more.
        let substeps = if integrator == "explicit" { "simulation.substeps=150" } else { "simulation.substeps=10" };
        let o = run_in(
            &dir,
            &[
                "run",
                "--integrator",
                integrator,
                "--set",
                "fixers.0.keyframes=[]",
                "--set",
                substeps,
                "--duration",
                "4",
                "--save",
                &file,
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let rec = Recording::read(&dir.join(&file)).unwrap();
        let dissipated = series(&rec, "metrics/energy/dissipated");
        assert!(dissipated.windows(2).all(|w| w[1] >= w[0]), "dissipated never decreases");
        let total = series(&rec, "metrics/energy/total");
        let injected = series(&rec, "metrics/energy/injected");
        let d = series(&rec, "metrics/energy/drift");
        let last = d.len() - 1;
        // drift = total(t) - total(0) + dissipated(t) - injected(t), as documented.
        let by_hand = total[last] - total[0] + dissipated[last] - injected[last];
        assert!((d[last] - by_hand).abs() <= 1e-9 * dissipated[last], "{} vs {by_hand}", d[last]);
        assert!(dissipated[last] > 100.0, "the cloth swung and settled: {} J dissipated", dissipated[last]);
        drift.push(d[last] / dissipated[last]);
        growth = d[last] - d[last / 2];
    }
    assert!(drift[0].abs() < 0.03, "symplectic: drift {:.4} of the dissipated energy", drift[0]);
    assert!(drift[1] < -0.005, "implicit Euler damps numerically: drift {:.4} of the dissipated", drift[1]);
    assert!(
        drift[2] > 0.0 && growth > 0.0,
        "explicit Euler creates energy: drift {:.2e}, {growth:.2e} J in the last 2 s",
        drift[2]
    );
}

#[test]
fn a_still_collider_does_no_work_a_napkin_dropped_on_a_table_injects_nothing() {
    // No wind, no fixers, a table and a floor that stay put: every push out of them is the step's own
    // error or a contact's loss, never work done on the cloth.
    let dir = scratch("ledger_still");
    let napkin = root().join("scenes/napkin.toml");
    let o = run_in(&dir, &["run", napkin.to_str().unwrap(), "--duration", "1", "--save", "n.rrd"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = Recording::read(&dir.join("n.rrd")).unwrap();
    let injected = series(&rec, "metrics/energy/injected");
    assert!(injected.iter().all(|&j| j == 0.0), "injected: {:?}", injected.iter().fold(0.0, |a: f64, b| a.max(*b)));
    let dissipated = series(&rec, "metrics/energy/dissipated");
    assert!(*dissipated.last().unwrap() > 0.1, "contact and friction took energy: {dissipated:?}");
}
