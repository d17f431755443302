//! Several cloths in one scene (`[[cloth]]`): the recording's layout read back (each cloth's mesh, springs
//! and pinned points under `world/cloth/<name>`, in its own colour; one cloth keeps `world/cloth`), energies
//! and strain that are totals over the cloths (against runs of each cloth alone, before they touch), and
//! `check`, `compare`, `diff` and `bench` on the napkin scene.

use super::common::*;
use drape::record::read::Recording;

/// Two small cloths far apart, the first held along one edge by a fixer: 5 x 5 and 3 x 3 nodes.
const TWO: &str = r#"
name = "two"
[simulation]
duration = 0.1
[[cloth]]
name = "big"
mesh = { grid = { size = [1.0, 1.0], cells = [4, 4] } }
position = [0.0, 1.0, 0.0]
color = [10, 20, 30]
[[cloth]]
name = "small-1"
mesh = { grid = { size = [0.5, 0.5], cells = [2, 2], springs = "stencil" } }
position = [3.0, 1.0, 0.0]
color = [200, 100, 50]
[[fixers]]
center = [-0.5, 1.0, 0.0]
half_extents = [0.05, 0.05, 0.6]
"#;

/// The numbers of `component` at frame `f` of `entity`, or the static value.
fn numbers(rec: &Recording, entity: &str, f: i64, component: &str) -> Vec<f64> {
    let e = rec.entity(entity).unwrap_or_else(|_| panic!("no entity {entity}"));
    match e.at(f, component).or_else(|| e.statics.get(component)) {
        Some(v) => v.numbers().to_vec(),
        None => panic!("{entity}: no {component} at frame {f}"),
    }
}

#[test]
fn each_cloth_has_its_own_mesh_springs_and_pins_and_one_cloth_keeps_the_old_paths() {
    let dir = scratch("several_cloths_layout");
    std::fs::write(dir.join("two.toml"), TWO).unwrap();
    let o = run_in(&dir, &["run", "two.toml", "-q", "--summary", "two.json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rec = Recording::read(&dir.join("two.rrd")).unwrap();
    for (name, nodes, triangles, pinned, colour) in
        [("big", 25, 32, 5, [10.0, 20.0, 30.0]), ("small-1", 9, 8, 0, [200.0, 100.0, 50.0])]
    {
        let mesh = format!("world/cloth/{name}");
        for f in [0, 6] {
            assert_eq!(numbers(&rec, &mesh, f, "Mesh3D:vertex_positions").len(), 3 * nodes, "{mesh} at {f}");
            assert_eq!(numbers(&rec, &mesh, f, "Mesh3D:vertex_normals").len(), 3 * nodes, "{mesh} at {f}");
        }
        let indices = numbers(&rec, &mesh, 0, "Mesh3D:triangle_indices");
        assert_eq!(indices.len(), 3 * triangles, "{mesh}: triangles");
        assert!(indices.iter().all(|&i| i < nodes as f64), "{mesh}: triangles index the cloth's own nodes");
        let albedo = numbers(&rec, &mesh, 0, "Mesh3D:albedo_factor");
        // Rgba32 packed as one u32: 0xRRGGBBAA.
        let packed = albedo[0] as u32;
        assert_eq!([packed >> 24, (packed >> 16) & 255, (packed >> 8) & 255].map(f64::from), colour, "{mesh}: colour");
        let pins = numbers(&rec, &format!("{mesh}/pinned"), 3, "Points3D:positions");
        assert_eq!(pins.len(), 3 * pinned, "{mesh}: pinned points");
        let lines = rec.entity(&format!("{mesh}/springs/structural")).unwrap();
        assert!(!lines.frames.is_empty(), "{mesh}: structural spring lines");
    }
    // The first cloth's pins sit on the fixer's plane, x = -0.5.
    let pins = numbers(&rec, "world/cloth/big/pinned", 3, "Points3D:positions");
    assert!(pins.chunks(3).all(|p| (p[0] + 0.5).abs() < 1e-6), "{pins:?}");
    assert!(rec.entity("world/cloth/small-1/springs/shear").is_ok(), "the stencil cloth's shear springs");
    assert!(rec.entity("world/cloth/big/springs/shear").is_err(), "the triangle cloth has no shear springs");
    for gone in ["world/cloth/pinned", "world/cloth/springs/structural"] {
        assert!(rec.entity(gone).is_err(), "{gone}: the single cloth's path is not used with several");
    }
    assert!(rec.entity("world/cloth").map_or(true, |e| e.frames_with("Mesh3D:vertex_positions").is_empty()));
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("two.json")).unwrap()).unwrap();
    let cloths = summary["cloths"].as_array().expect("a per-cloth list");
    assert_eq!(cloths.iter().map(|c| c["name"].as_str().unwrap()).collect::<Vec<_>>(), ["big", "small-1"]);
    assert_eq!(cloths.iter().map(|c| c["nodes"].as_u64().unwrap()).collect::<Vec<_>>(), [25, 9]);

    // One cloth: today's layout, and no per-cloth list.
    let o = run_in(
        &dir,
        &[
            "run",
            root().join("scenes/hanging.toml").to_str().unwrap(),
            "--duration",
            "0.1",
            "-q",
            "--summary",
            "h.json",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rec = Recording::read(&dir.join("hanging.rrd")).unwrap();
    assert_eq!(numbers(&rec, "world/cloth", 2, "Mesh3D:vertex_positions").len(), 3 * 121);
    assert_eq!(numbers(&rec, "world/cloth/pinned", 2, "Points3D:positions").len(), 3 * 11);
    assert!(rec.entity("world/cloth/springs/structural").is_ok());
    let children: Vec<&String> = rec
        .entities
        .keys()
        .filter(|k| {
            k.starts_with("world/cloth/") && !k.starts_with("world/cloth/springs/") && *k != "world/cloth/pinned"
        })
        .collect();
    assert!(children.is_empty(), "one cloth has no named parts: {children:?}");
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("h.json")).unwrap()).unwrap();
    assert!(summary.get("cloths").is_none());
}

/// The napkin scene with only its `index`-th cloth (as a one-entry `[[cloth]]`, which is one cloth).
fn alone(index: usize) -> String {
    let text = std::fs::read_to_string(root().join("scenes/napkin.toml")).unwrap();
    let (head, rest) = text.split_once("[[cloth]]").unwrap();
    let mut tables: Vec<&str> = rest.split("[[cloth]]").collect();
    // The last table runs on into the colliders and [self_collision]: keep those for both.
    let (last, tail) = tables.pop().unwrap().split_once("[[colliders]]").unwrap();
    tables.push(last);
    format!("{head}[[cloth]]{}[[colliders]]{tail}", tables[index])
}

/// Energies and the largest strain at every frame of a recording.
fn plotted(rec: &Recording) -> Vec<[f64; 4]> {
    let last = rec.entity("metrics/energy/total").unwrap().frames_with("Scalars:scalars").len() as i64;
    (0..last)
        .map(|f| {
            let value = |e: &str| numbers(rec, e, f, "Scalars:scalars")[0];
            [
                value("metrics/energy/kinetic"),
                value("metrics/energy/gravitational"),
                value("metrics/energy/elastic"),
                value("metrics/strain/max"),
            ]
        })
        .collect()
}

#[test]
fn energies_and_strain_are_totals_over_the_cloths() {
    let dir = scratch("several_cloths_totals");
    // 0.15 s: the tablecloth lands on the table, the napkin (0.2 m above it) has not reached it yet.
    let both = run_in(&dir, &["run", root().join("scenes/napkin.toml").to_str().unwrap(), "--duration", "0.15", "-q"]);
    assert_eq!(both.status.code(), Some(0), "{}", stderr(&both));
    let both = plotted(&Recording::read(&dir.join("napkin.rrd")).unwrap());
    let mut parts = Vec::new();
    for (i, name) in ["tablecloth", "napkin"].into_iter().enumerate() {
        std::fs::write(dir.join(format!("{name}-alone.toml")), alone(i).replace("name = \"napkin\"\n\n", "")).unwrap();
        let file = format!("{name}-alone.toml");
        let o = run_in(&dir, &["run", &file, "--duration", "0.15", "-q", "--save", &format!("{name}.rrd")]);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
        let rec = Recording::read(&dir.join(format!("{name}.rrd"))).unwrap();
        assert!(rec.entity("world/cloth").is_ok(), "{name} alone is recorded as the one cloth");
        parts.push(plotted(&rec));
    }
    assert_eq!(both.len(), 10);
    for (f, row) in both.iter().enumerate() {
        let (a, b) = (parts[0][f], parts[1][f]);
        for (q, what) in ["kinetic", "gravitational", "elastic"].into_iter().enumerate() {
            let sum = a[q] + b[q];
            assert!(
                (row[q] - sum).abs() <= 1e-9 + 1e-6 * sum.abs(),
                "frame {f}: {what} {} vs {sum} ({} + {})",
                row[q],
                a[q],
                b[q]
            );
        }
        let most = a[3].max(b[3]);
        assert!((row[3] - most).abs() <= 1e-9 + 1e-6 * most, "frame {f}: max strain {} vs {most}", row[3]);
    }
    assert!(both[9][0] > 0.01, "the cloths are falling: kinetic {}", both[9][0]);
}

#[test]
fn check_compare_diff_and_bench_handle_the_napkin_scene() {
    let dir = scratch("several_cloths_commands");
    let scene = root().join("scenes/napkin.toml");
    let scene = scene.to_str().unwrap();
    let o = run_in(&dir, &["check", scene]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("nodes        706 (0 pinned"), "{out}");
    assert!(out.contains("cloths       2"), "{out}");
    assert!(out.contains("cloth        tablecloth: 625 nodes (0 pinned)"), "{out}");
    assert!(out.contains("cloth        napkin: 81 nodes (0 pinned)"), "{out}");
    assert_eq!(out.matches("  material   partly physical").count(), 2, "{out}");

    let o = run_in(
        &dir,
        &[
            "compare",
            scene,
            "--integrators",
            "symplectic,implicit",
            "--duration",
            "0.1",
            "--reference",
            "simulation.substeps=20",
            "--summary",
            "cmp.json",
            "-q",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rec = Recording::read(&dir.join("napkin-compare.rrd")).unwrap();
    for run in ["symplectic", "implicit", "reference"] {
        for (name, nodes) in [("tablecloth", 625), ("napkin", 81)] {
            let mesh = format!("{run}/world/cloth/{name}");
            assert_eq!(numbers(&rec, &mesh, 6, "Mesh3D:vertex_positions").len(), 3 * nodes, "{mesh}");
            if run != "reference" {
                // Each cloth coloured by its own nodes' distances from the reference.
                assert_eq!(numbers(&rec, &mesh, 6, "Mesh3D:vertex_colors").len(), nodes, "{mesh}: colours");
            }
        }
    }
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("cmp.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"].as_array().unwrap().len(), 2);
    assert_eq!(summary["runs"][0]["cloths"].as_array().unwrap().len(), 2);

    // Two runs of the same scene are the same motion, cloth by cloth.
    for out in ["a.rrd", "b.rrd"] {
        let o = run_in(&dir, &["run", scene, "--duration", "0.05", "-q", "--save", out]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    let o = run_in(&dir, &["diff", "a.rrd", "b.rrd"]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    let said = stdout(&o);
    assert!(said.contains("world/cloth/napkin") && said.contains("world/cloth/tablecloth"), "{said}");

    let o = run_in(&dir, &["bench", scene, "--frames", "2", "--warmup", "0"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("706 nodes"), "{}", stdout(&o));
}
