//! Several cloths in one scene (`[[cloth]]`): the recording's layout read back (each cloth's mesh, springs
//! and pinned points under `world/cloth/<name>`, in its own colour; one cloth keeps `world/cloth`), energies
//! and strain that are totals over the cloths (against runs of each cloth alone, before they touch), each
//! cloth's own air drag and stretch limit (two cloths that differ move as each alone), and `check`,
//! `compare`, `diff` and `bench` on the napkin scene.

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

/// Two cloths with keys of their own: `a` with strong air drag, a stretch limit of 2 % in 2 passes and the
/// default spring damping (0.5 N*s/m), `b` with no drag, no limit and a fifth of the spring damping; each
/// held along one edge by its own fixer, 3 m apart, in a wind.
const OWN_A: &str = r#"
[[cloth]]
name = "a"
mesh = { grid = { size = [1.0, 1.0], cells = [4, 4] } }
position = [0.0, 1.0, 0.0]
node_mass = 0.05
stiffness = 60.0
air_drag = 0.3
max_strain = 0.02
strain_passes = 2
[[fixers]]
center = [-0.5, 1.0, 0.0]
half_extents = [0.05, 0.05, 0.6]
"#;
const OWN_B: &str = r#"
[[cloth]]
name = "b"
mesh = { grid = { size = [0.6, 0.6], cells = [3, 3] } }
position = [3.0, 1.0, 0.0]
node_mass = 0.05
stiffness = 60.0
damping = 0.1
[[fixers]]
center = [2.7, 1.0, 0.0]
half_extents = [0.05, 0.05, 0.4]
"#;

/// The scene of `cloths` (each with its fixer) under `integrator`; CG solved far below the test's tolerance.
fn own_keys(integrator: &str, cloths: &[&str]) -> String {
    let head = format!(
        "name = \"own\"\n[simulation]\nintegrator = \"{integrator}\"\nduration = 0.5\ncg_tolerance = 1e-12\n\
         cg_max_iterations = 5000\n[wind]\nvelocity = [1.0, 0.0, 2.0]\nfriction = 0.5\n"
    );
    head + &cloths.concat()
}

/// Each cloth's `air_drag`, `max_strain`, `strain_passes` and spring `damping` act on that cloth alone: two
/// cloths that give different values move, frame by frame, as each does alone (positions within 1e-6 m;
/// energies, the energy ledger's dissipated and injected work, and the largest strain as the sums and the
/// larger of the two alone), with symplectic Euler, with implicit Euler (whose solve has each node's drag
/// on its diagonal and each spring's own damping in its Jacobian) and with xpbd (each constraint its own
/// damping). The values matter: the limited cloth stays near 2 % strain while the other, as soft, passes
/// 5 %; `b` alone with `a`'s damping dissipates otherwise. `check` and the summary give each cloth's own
/// values.
#[test]
fn cloths_with_their_own_drag_and_stretch_limit_move_as_each_alone() {
    let dir = scratch("several_cloths_own_keys");
    let series = |rec: &Recording, f: i64| {
        let value = |e: &str| numbers(rec, e, f, "Scalars:scalars")[0];
        [
            "metrics/energy/kinetic",
            "metrics/energy/gravitational",
            "metrics/energy/elastic",
            "metrics/energy/dissipated",
            "metrics/energy/injected",
        ]
        .map(value)
    };
    for integrator in ["symplectic", "implicit", "xpbd"] {
        let run = |file: &str, text: &str, extra: &[&str]| {
            std::fs::write(dir.join(file), text).unwrap();
            let out = file.replace(".toml", ".rrd");
            let o = run_in(&dir, &[&["run", file, "-q", "--save", &out][..], extra].concat());
            assert_eq!(o.status.code(), Some(0), "{integrator} {file}: {}", stderr(&o));
            Recording::read(&dir.join(out)).unwrap()
        };
        let both = run(
            &format!("both-{integrator}.toml"),
            &own_keys(integrator, &[OWN_A, OWN_B]),
            &["--summary", "both.json"],
        );
        let alone = [
            ("a", run(&format!("a-{integrator}.toml"), &own_keys(integrator, &[OWN_A]), &[])),
            ("b", run(&format!("b-{integrator}.toml"), &own_keys(integrator, &[OWN_B]), &[])),
        ];
        let frames = both.entity("metrics/energy/total").unwrap().frames_with("Scalars:scalars").len() as i64;
        assert_eq!(frames, 31, "{integrator}: frames 0 to 30");
        let mut peak = [0.0f64; 2];
        for f in 0..frames {
            for (name, rec) in &alone {
                let (x, y) = (
                    numbers(&both, &format!("world/cloth/{name}"), f, "Mesh3D:vertex_positions"),
                    numbers(rec, "world/cloth", f, "Mesh3D:vertex_positions"),
                );
                assert_eq!(x.len(), y.len());
                let worst = x.iter().zip(&y).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
                assert!(worst <= 1e-6, "{integrator} frame {f}: cloth {name} is {worst} m from its run alone");
            }
            let (total, a, b) = (series(&both, f), series(&alone[0].1, f), series(&alone[1].1, f));
            for q in 0..5 {
                let sum = a[q] + b[q];
                assert!(
                    (total[q] - sum).abs() <= 1e-9 + 1e-6 * sum.abs(),
                    "{integrator} frame {f}: series {q} is {} for both, {} + {} alone",
                    total[q],
                    a[q],
                    b[q]
                );
            }
            let strain = |rec: &Recording| numbers(rec, "metrics/strain/max", f, "Scalars:scalars")[0];
            let (sa, sb) = (strain(&alone[0].1), strain(&alone[1].1));
            assert!((strain(&both) - sa.max(sb)).abs() <= 1e-9, "{integrator} frame {f}: max strain");
            peak = [peak[0].max(sa), peak[1].max(sb)];
        }
        assert!(peak[0] < 0.03 && peak[1] > 0.05, "{integrator}: the stretch limit holds a alone: {peak:?}");
        let last = series(&alone[0].1, frames - 1)[3];
        assert!(last > 10.0 * series(&alone[1].1, frames - 1)[3], "{integrator}: a's drag dissipates: {last}");
        // b's own damping matters: with a's (the default) it dissipates otherwise.
        let soft = run(
            &format!("b-soft-{integrator}.toml"),
            &own_keys(integrator, &[&OWN_B.replace("damping = 0.1\n", "")]),
            &[],
        );
        let (own, other) = (series(&alone[1].1, frames - 1)[3], series(&soft, frames - 1)[3]);
        assert!((own - other).abs() > 0.1 * own, "{integrator}: b's damping: {own} J, with a's {other} J");
    }
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("both.json")).unwrap()).unwrap();
    let cloths = summary["cloths"].as_array().unwrap();
    let own = |key: &str| cloths.iter().map(|c| c[key].clone()).collect::<Vec<_>>();
    assert_eq!(own("air_drag"), [serde_json::json!(0.3), serde_json::json!(0.0)]);
    assert_eq!(own("max_strain"), [serde_json::json!(0.02), serde_json::Value::Null]);
    assert_eq!(own("strain_passes"), [serde_json::json!(2), serde_json::json!(4)]);
    assert_eq!(own("damping"), [serde_json::json!(0.5), serde_json::json!(0.1)]);
    // The recording's `scene` property names each cloth's value where they differ.
    let rec = Recording::read(&dir.join("both-symplectic.rrd")).unwrap();
    let props = &rec.entity("__properties/scene").unwrap().statics;
    let prop = |key: &str| props.get(key).map(|v| v.texts().join(" "));
    assert_eq!(
        ["a.air_drag", "b.air_drag", "a.max_strain", "a.strain_passes", "b.max_strain", "air_drag"].map(prop),
        [Some("0.3".into()), Some("0".into()), Some("0.02".into()), Some("2".into()), None, None],
        "{:?}",
        props.keys().collect::<Vec<_>>()
    );
    assert_eq!(
        ["a.spring_damping", "b.spring_damping", "spring_damping"].map(prop),
        [Some("0.5".into()), Some("0.1".into()), None]
    );
    let o = run_in(&dir, &["check", "both-symplectic.toml"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("  drag       air_drag 0.3 N*s/m per node, max_strain 0.02 (2 passes a step)"), "{out}");
    assert!(out.contains("  drag       air_drag 0 N*s/m per node, no max_strain"), "{out}");
    assert!(out.contains("  damping    spring damping d = 0.5 N*s/m\n"), "{out}");
    assert!(out.contains("  damping    spring damping d = 0.1 N*s/m\n"), "{out}");
    assert!(out.contains("spring damping each cloth's own (above)"), "{out}");
}
