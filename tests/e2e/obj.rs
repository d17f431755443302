//! Cloth meshes through scene files: OBJ files (triangulated, welded on request, bad faces reported with
//! their file and line) and the grid's spring layouts.

use super::common::*;
use drape::cloth::SpringKind;
use drape::scene::Scene;
use drape::sim::Simulation;
use std::path::Path;

fn build(dir: &Path, scene: &str, overrides: &[&str]) -> Simulation {
    let path = dir.join("scene.toml");
    std::fs::write(&path, scene).unwrap();
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Simulation::build(Scene::load(&path, &overrides).unwrap()).unwrap()
}

/// Edges used by exactly one triangle: the cloth's free borders.
fn border_edges(triangles: &[[u32; 3]]) -> usize {
    let mut edges: Vec<(u32, u32)> =
        triangles.iter().flat_map(|&[a, b, c]| [(a, b), (b, c), (c, a)]).map(|(p, q)| (p.min(q), p.max(q))).collect();
    edges.sort_unstable();
    let mut count = 0;
    for (i, e) in edges.iter().enumerate() {
        let before = i > 0 && edges[i - 1] == *e;
        let after = i + 1 < edges.len() && edges[i + 1] == *e;
        count += usize::from(!before && !after);
    }
    count
}

/// A quad (two triangles), two triangles more on one of its edges (three triangles on that edge), and a
/// zero-area sliver, loaded from a file named relative to the scene.
#[test]
fn obj_with_a_quad_a_non_manifold_edge_and_a_degenerate_triangle() {
    let dir = scratch("obj_quad_non_manifold_degenerate");
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(
        dir.join("meshes/odd.obj"),
        "# a quad, a fin on its edge 2-3 and a sliver\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 0 1\nv 1 1 -1\nv 2 0 0\n\
         vn 0 0 1\nvt 0 0\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf 2 3 5\nf 3 2 6\nf 1 2 7\n",
    )
    .unwrap();
    let mut sim = build(&dir, "[cloth]\nmesh = { obj = \"meshes/odd.obj\" }\n", &[]);
    assert_eq!(sim.cloth.triangles.len(), 4, "quad split in two, fin of two, sliver dropped");
    assert_eq!(sim.cloth.nodes(), 6, "the sliver's own vertex is gone");
    let s = &sim.cloth.springs;
    // Edges 12 23 13 34 14 (quad), 25 35 26 36 (fin): 9 structural; only diagonal 1-3 joins two triangles.
    assert_eq!((s.count(SpringKind::Structural), s.count(SpringKind::Bending)), (9, 1));
    assert_eq!(sim.cloth.non_manifold_edges, 1);
    let w = &sim.warnings();
    assert_eq!(w.iter().filter(|w| w.contains("degenerate")).count(), 1, "{w:?}");
    assert_eq!(w.iter().filter(|w| w.contains("non-manifold")).count(), 1, "{w:?}");
    assert!(w.iter().any(|w| w.contains("dropped 1 degenerate")), "{w:?}");
    for _ in 0..30 {
        sim.advance_frame().unwrap();
    }
}

/// The skirt's seam is written twice in the file; `weld = true` closes it into a band with only its waist
/// and hem free, and the waistband fixer holds the whole waist ring.
#[test]
fn skirt_obj_is_welded_into_a_closed_band_held_at_its_waist() {
    let path = root().join("scenes/skirt.toml");
    let (around, rings) = (48, 15);
    let welded = Simulation::build(Scene::load(&path, &[]).unwrap()).unwrap();
    assert_eq!(welded.cloth.nodes(), around * rings);
    assert_eq!(welded.cloth.triangles.len(), 2 * around * (rings - 1));
    assert_eq!(border_edges(&welded.cloth.triangles), 2 * around, "waist and hem only");
    assert_eq!(welded.cloth.non_manifold_edges, 0);
    assert!(welded.warnings().is_empty(), "{:?}", welded.warnings());
    assert_eq!(welded.fixers[0].nodes.len(), around, "the waist ring");
    let split = Simulation::build(Scene::load(&path, &["cloth.mesh.weld=false".into()]).unwrap()).unwrap();
    assert_eq!(split.cloth.nodes(), (around + 1) * rings);
    assert_eq!(border_edges(&split.cloth.triangles), 2 * around + 2 * (rings - 1), "open along the seam");
}

/// A bad line in an OBJ file stops the run with the file and the line in the one message, whether drape
/// finds it (face indices, infinite positions) or tobj does (malformed numbers).
#[test]
fn obj_errors_name_the_file_and_the_line() {
    let dir = scratch("obj_errors");
    let good = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    for (name, obj, expect) in [
        ("index.obj", format!("{good}f 1 2 4\n"), "index.obj: line 4: face index 4 is out of range"),
        (
            "inf.obj",
            format!("{good}v 1e39 0 0\nf 1 2 3\n"),
            "inf.obj: a vertex position is not a finite number (line 4",
        ),
        (
            "normal.obj",
            format!("{good}vn 0 one 0\nf 1 2 3\n"),
            "normal.obj: not a valid OBJ file: normal parse error (line 4)",
        ),
        (
            "vertex.obj",
            format!("v 0 0\n{good}f 1 2 3\n"),
            "vertex.obj: not a valid OBJ file: position parse error (line 1)",
        ),
    ] {
        std::fs::write(dir.join(name), obj).unwrap();
        std::fs::write(dir.join("bad.toml"), format!("[cloth]\n# the mesh\nmesh = {{ obj = \"{name}\" }}\n")).unwrap();
        let o = run_in(&dir, &["run", "bad.toml", "--save", "out.rrd"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains("bad.toml:3: cloth.mesh.obj: "), "{name}: the scene's line: {err}");
        assert!(err.contains(expect), "{name}: expected `{expect}` in {err}");
        assert!(!dir.join("out.rrd").exists());
    }
}

/// Provot's stencil through a scene file: an n x n node grid has 2n(n-1) structural, 2(n-1)^2 shear and
/// 2n(n-2) bending springs, each kind with its own stiffness (`shear_stiffness` defaults to `stiffness`).
#[test]
fn grid_stencil_through_a_scene_has_provot_counts_and_stiffnesses() {
    let dir = scratch("stencil_counts");
    for n in [3usize, 5, 12] {
        for shear in [Some(100.0), None] {
            let shear_line = shear.map_or(String::new(), |k| format!("shear_stiffness = {k:?}\n"));
            let sim = build(
                &dir,
                &format!(
                    "[cloth]\nmesh = {{ grid = {{ size = [1.0, 1.0], cells = [{c}, {c}], springs = \"stencil\" }} }}\n\
                     stiffness = 300.0\n{shear_line}bending_stiffness = 0.5\n",
                    c = n - 1
                ),
                &[],
            );
            let s = &sim.cloth.springs;
            let counts = [SpringKind::Structural, SpringKind::Shear, SpringKind::Bending].map(|k| s.count(k));
            assert_eq!(counts, [2 * n * (n - 1), 2 * (n - 1) * (n - 1), 2 * n * (n - 2)], "n = {n}");
            for i in 0..s.len() {
                let k = match s.kind[i] {
                    SpringKind::Structural => 300.0,
                    SpringKind::Shear => shear.unwrap_or(300.0),
                    SpringKind::Bending => 0.5,
                };
                assert_eq!(s.stiffness[i], k, "n = {n}, spring {i} ({:?})", s.kind[i]);
            }
        }
    }
    // The shipped tablecloth: 41 x 41 nodes.
    let sim = Simulation::build(Scene::load(&root().join("scenes/tablecloth.toml"), &[]).unwrap()).unwrap();
    let s = &sim.cloth.springs;
    assert_eq!(
        [s.count(SpringKind::Structural), s.count(SpringKind::Shear), s.count(SpringKind::Bending)],
        [3280, 3200, 3198]
    );
}
