//! Triangle meshes: the grid and disc generators, OBJ loading, and the topology a mass-spring cloth is built from.
//!
//! A mesh is a list of vertices (metres, in the cloth's local frame) and counter-clockwise triangles whose
//! normals `(b - a) x (c - a)` point to the cloth's front side. From it drape derives:
//!
//! ```text
//! edges          every triangle edge once, as (i, j) with i < j, sorted          -> structural springs
//! bending pairs  for every edge shared by exactly two triangles, the two vertices
//!                opposite it (c, d)                                               -> bending springs
//! ```
//!
//! Edges are found by sorting (never by hash-map order), so the result is the same on every run. An edge used
//! by more than two triangles is non-manifold: it still gets one structural spring, but no bending spring,
//! and is reported as a warning.

use glam::DVec3;
use std::path::Path;

/// A triangle mesh in the cloth's local frame.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions, m.
    pub vertices: Vec<DVec3>,
    /// Counter-clockwise triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// For generated grids: nodes per side `(nx + 1, nz + 1)`, so stencil springs can be laid out.
    pub grid: Option<(usize, usize)>,
    /// Problems found while building the mesh (degenerate triangles dropped, and so on).
    pub warnings: Vec<String>,
}

/// The result of an edge analysis: structural edges, bending pairs and non-manifold edges.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Topology {
    /// Unique edges `(i, j)`, `i < j`, sorted.
    pub edges: Vec<(u32, u32)>,
    /// Opposite-vertex pairs across every edge shared by exactly two triangles, in edge order.
    pub bending: Vec<(u32, u32)>,
    /// Edges shared by more than two triangles.
    pub non_manifold: Vec<(u32, u32)>,
}

/// The most nodes a cloth may have: node ids are u32, and so are the per-node spring lists' offsets, which
/// sum two entries per spring (about 12 per node on Provot's stencil).
pub const MAX_NODES: usize = 100_000_000;

/// A node index as the u32 meshes and springs store; [`MAX_NODES`] (checked with the scene) keeps it in range.
pub fn node_id(i: usize) -> u32 {
    u32::try_from(i).unwrap_or_else(|_| panic!("node {i} does not fit a u32 id (at most {MAX_NODES} nodes)"))
}

impl Mesh {
    /// Vertex (i, j) of [`Mesh::grid`]: x = -size_x / 2 + i size_x / nx, y = 0, z = -size_z / 2 + j size_z / nz (m).
    pub fn grid_vertex(size: [f64; 2], cells: [usize; 2], i: usize, j: usize) -> DVec3 {
        let (dx, dz) = (size[0] / cells[0] as f64, size[1] / cells[1] as f64);
        DVec3::new(-0.5 * size[0] + i as f64 * dx, 0.0, -0.5 * size[1] + j as f64 * dz)
    }

    /// A flat grid in the local XZ plane, centred on the origin, like Unity's `Plane`:
    /// `size = [sx, sz]` metres split into `cells = [nx, nz]` cells, two triangles per cell, normals +Y.
    /// Vertex `(i, j)` (i along X, j along Z) has index `j * (nx + 1) + i`.
    pub fn grid(size: [f64; 2], cells: [usize; 2]) -> Mesh {
        let [nx, nz] = cells;
        let mut vertices = Vec::with_capacity((nx + 1) * (nz + 1));
        for j in 0..=nz {
            for i in 0..=nx {
                vertices.push(Mesh::grid_vertex(size, cells, i, j));
            }
        }
        let id = |i: usize, j: usize| node_id(j * (nx + 1) + i);
        let mut triangles = Vec::with_capacity(2 * nx * nz);
        for j in 0..nz {
            for i in 0..nx {
                // (i, j) -> (i, j+1) -> (i+1, j) has normal +Y; the cell's diagonal runs (i+1, j)-(i, j+1).
                triangles.push([id(i, j), id(i, j + 1), id(i + 1, j)]);
                triangles.push([id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)]);
            }
        }
        Mesh { vertices, triangles, grid: Some((nx + 1, nz + 1)), warnings: Vec::new() }
    }

    /// A flat disc of `radius` m in the local XZ plane, centred on the origin, normals +Y, in `rings` rings:
    /// ring k (k = 0 ..= rings) has 6 k vertices on the circle of radius k radius / rings, vertex m of it at
    /// the angle 2 pi m / (6 k) from +X towards +Z (ring 0 is the centre, index 0; ring k starts at index
    /// 1 + 3 k (k - 1)). Neighbouring rings are zipped by angle, so every triangle has a radial side of
    /// about radius / rings and arcs of pi radius / (3 rings) = 1.05 radius / rings: near-equilateral, as on
    /// a hexagonal lattice. 1 + 3 rings (rings + 1) nodes, 6 rings^2 triangles; the outline is the regular
    /// 6 rings-gon inscribed in the circle, of area (n / 2) radius^2 sin(2 pi / n) with n = 6 rings
    /// (pi radius^2 to 1 % from 5 rings on, 0.07 % at 20).
    pub fn disc(radius: f64, rings: usize) -> Mesh {
        let start = |k: usize| if k == 0 { 0 } else { 1 + 3 * k * (k - 1) };
        let mut vertices = vec![DVec3::ZERO];
        for k in 1..=rings {
            let r = radius * k as f64 / rings as f64;
            for m in 0..6 * k {
                let a = std::f64::consts::TAU * m as f64 / (6 * k) as f64;
                vertices.push(DVec3::new(r * a.cos(), 0.0, r * a.sin()));
            }
        }
        let mut triangles = Vec::with_capacity(6 * rings * rings);
        // Counter-clockwise seen from +Y: the angle runs from +X towards +Z, so (inner, outer next, outer)
        // has its normal up.
        let mut push = |a: usize, b: usize, c: usize| triangles.push([node_id(a), node_id(c), node_id(b)]);
        for k in 1..=rings {
            let (inner, outer) = (start(k - 1), start(k));
            let (ni, no) = (6 * (k - 1), 6 * k);
            if k == 1 {
                for m in 0..6 {
                    push(0, outer + m, outer + (m + 1) % 6);
                }
                continue;
            }
            // Walk both rings by angle, advancing the one whose next vertex comes first (compared exactly, as
            // fractions of a turn: (i + 1) / ni against (o + 1) / no); on a tie the inner ring first, so the two
            // vertices at the same angle are joined radially, as on a hexagonal lattice.
            let (mut i, mut o) = (0, 0);
            while i < ni || o < no {
                if o < no && (i == ni || (o + 1) * ni < (i + 1) * no) {
                    push(inner + i % ni, outer + o, outer + (o + 1) % no);
                    o += 1;
                } else {
                    push(inner + i, outer + o % no, inner + (i + 1) % ni);
                    i += 1;
                }
            }
        }
        Mesh { vertices, triangles, grid: None, warnings: Vec::new() }
    }

    /// Loads a Wavefront OBJ file with `tobj`: polygons are triangulated, normals and texture coordinates
    /// ignored, every object in the file becomes part of one cloth. With `weld`, vertices at the same position
    /// (bit for bit) become one node. Degenerate (zero-area) triangles are dropped with a warning.
    pub fn load_obj(path: &Path, weld: bool) -> Result<Mesh, String> {
        let meta = std::fs::metadata(path).map_err(|e| format!("cannot read OBJ file: {e}"))?;
        if !meta.is_file() {
            return Err("cannot read OBJ file: not a regular file".into());
        }
        if meta.len() > max_obj_bytes() {
            return Err(format!(
                "the OBJ file is {} MiB; drape reads OBJ meshes up to {} MiB (about 10 million vertices)",
                meta.len() >> 20,
                max_obj_bytes() >> 20
            ));
        }
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read OBJ file: {e}"))?;
        Self::parse_obj(&text, weld)
    }

    /// Parses OBJ text; see [`Mesh::load_obj`]. Every error names the line it is on.
    pub fn parse_obj(text: &str, weld: bool) -> Result<Mesh, String> {
        check_obj_lines(text)?;
        let models = load_with_tobj(&without_polylines(text))?;
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for model in &models {
            let base = node_id(vertices.len());
            let m = &model.mesh;
            for p in m.positions.chunks_exact(3) {
                vertices.push(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            }
            for t in m.indices.chunks_exact(3) {
                triangles.push([base + t[0], base + t[1], base + t[2]]);
            }
        }
        if vertices.iter().any(|v| !v.is_finite()) {
            return Err("a vertex position is not a finite number".into());
        }
        let mut mesh = Mesh { vertices, triangles, grid: None, warnings: Vec::new() };
        if weld {
            mesh.weld();
        }
        mesh.drop_degenerate();
        if mesh.triangles.is_empty() {
            return Err("the OBJ file holds no (non-degenerate) triangles: a cloth needs at least one face".into());
        }
        mesh.drop_unused_vertices();
        Ok(mesh)
    }

    /// Merges vertices with bit-identical positions into one, keeping the first index of each.
    pub fn weld(&mut self) {
        let mut order: Vec<u32> = (0..self.vertices.len() as u32).collect();
        let key = |v: DVec3| (v.x.to_bits(), v.y.to_bits(), v.z.to_bits());
        order.sort_by_key(|&i| (key(self.vertices[i as usize]), i));
        let mut remap: Vec<u32> = (0..self.vertices.len() as u32).collect();
        for w in order.windows(2) {
            if key(self.vertices[w[0] as usize]) == key(self.vertices[w[1] as usize]) {
                remap[w[1] as usize] = remap[w[0] as usize];
            }
        }
        for t in &mut self.triangles {
            for i in t.iter_mut() {
                *i = remap[*i as usize];
            }
        }
        self.drop_unused_vertices();
    }

    /// Drops triangles with repeated vertices or zero area, with one warning giving their number.
    pub fn drop_degenerate(&mut self) {
        let before = self.triangles.len();
        let verts = &self.vertices;
        self.triangles.retain(|t| {
            let [a, b, c] = t.map(|i| verts[i as usize]);
            t[0] != t[1] && t[1] != t[2] && t[0] != t[2] && (b - a).cross(c - a).length() > 1e-12
        });
        let dropped = before - self.triangles.len();
        if dropped > 0 {
            self.warnings.push(format!("dropped {dropped} degenerate (zero-area) triangle(s)"));
        }
    }

    /// Removes vertices no triangle uses and renumbers the rest in their original order.
    pub fn drop_unused_vertices(&mut self) {
        let mut used = vec![false; self.vertices.len()];
        for t in &self.triangles {
            for &i in t {
                used[i as usize] = true;
            }
        }
        if used.iter().all(|&u| u) {
            return;
        }
        let mut remap = vec![u32::MAX; self.vertices.len()];
        let mut kept = Vec::new();
        for (i, v) in self.vertices.iter().enumerate() {
            if used[i] {
                remap[i] = kept.len() as u32;
                kept.push(*v);
            }
        }
        self.vertices = kept;
        for t in &mut self.triangles {
            *t = t.map(|i| remap[i as usize]);
        }
        self.grid = None;
    }

    /// Structural edges, bending pairs and non-manifold edges, by sorting all half-edges.
    pub fn topology(&self) -> Topology {
        // (edge, opposite vertex) for the three edges of every triangle.
        let mut half: Vec<((u32, u32), u32)> = Vec::with_capacity(3 * self.triangles.len());
        for &[a, b, c] in &self.triangles {
            for (p, q, o) in [(a, b, c), (b, c, a), (c, a, b)] {
                half.push(((p.min(q), p.max(q)), o));
            }
        }
        half.sort_unstable();
        let mut topo = Topology::default();
        let mut i = 0;
        while i < half.len() {
            let edge = half[i].0;
            let mut j = i;
            while j < half.len() && half[j].0 == edge {
                j += 1;
            }
            topo.edges.push(edge);
            match j - i {
                1 => {}
                2 => {
                    let (c, d) = (half[i].1, half[i + 1].1);
                    if c != d {
                        topo.bending.push((c.min(d), c.max(d)));
                    }
                }
                _ => topo.non_manifold.push(edge),
            }
            i = j;
        }
        topo
    }
}

/// The largest OBJ file drape reads, bytes: about 30 bytes per vertex line, so 10 million vertices, whose
/// cloth needs about 25 GB, the size of the machines it runs on.
pub const fn max_obj_bytes() -> u64 {
    300 << 20
}

/// Area-weighted vertex normals of triangles over positions `x`, as unit f32 vectors into `out` (a vertex
/// no triangle uses, or whose triangles cancel, gets +Y).
pub fn vertex_normals(triangles: &[[u32; 3]], x: &[DVec3], out: &mut Vec<[f32; 3]>) {
    let mut acc = vec![DVec3::ZERO; x.len()];
    for &[a, b, c] in triangles {
        let (pa, pb, pc) = (x[a as usize], x[b as usize], x[c as usize]);
        let n = (pb - pa).cross(pc - pa); // |n| = twice the area: area weighting for free
        acc[a as usize] += n;
        acc[b as usize] += n;
        acc[c as usize] += n;
    }
    out.clear();
    out.extend(acc.iter().map(|n| n.try_normalize().unwrap_or(DVec3::Y).as_vec3().to_array()));
}

/// Runs tobj (polygons triangulated, materials not loaded). tobj's errors say what is wrong but not where;
/// it reads line by line and stops at the first line it refuses, so that line is found by bisection: the
/// shortest prefix of the file that tobj also refuses ends with it.
fn load_with_tobj(text: &str) -> Result<Vec<tobj::Model>, String> {
    let load = |t: &str| {
        let options = tobj::LoadOptions { triangulate: true, single_index: false, ..Default::default() };
        let mut reader = std::io::BufReader::new(t.as_bytes());
        tobj::load_obj_buf(&mut reader, &options, |_| {
            Err(tobj::LoadError::OpenFileFailed) // materials are not used; a missing .mtl is not an error
        })
        .map(|(models, _)| models)
    };
    let error = match load(text) {
        Ok(models) => return Ok(models),
        Err(e) => e,
    };
    // ends[k] is the byte offset just after line k + 1.
    let ends: Vec<usize> = text
        .split_inclusive('\n')
        .scan(0, |end, line| {
            *end += line.len();
            Some(*end)
        })
        .collect();
    // Invariant: the first `good` lines load, the first `bad` lines do not.
    let (mut good, mut bad, mut found) = (0, ends.len(), error);
    while bad - good > 1 {
        let mid = (good + bad) / 2;
        match load(&text[..ends[mid - 1]]) {
            Ok(_) => good = mid,
            Err(e) => (bad, found) = (mid, e),
        }
    }
    Err(format!("not a valid OBJ file: {found} (line {bad})"))
}

/// tobj reads `l` polylines as faces: three points become a triangle of cloth, and their texture and normal
/// indices are never checked. A cloth is made of faces only, so polylines are blanked (line numbers kept).
fn without_polylines(text: &str) -> std::borrow::Cow<'_, str> {
    let is_polyline = |line: &str| line.split_whitespace().next() == Some("l");
    if !text.lines().any(is_polyline) {
        return text.into();
    }
    let blank = |line| if is_polyline(line) { &line[line.trim_end().len()..] } else { line };
    text.split_inclusive('\n').map(blank).collect::<String>().into()
}

/// Checks what tobj would misread or report without a line: vertex positions that are not finite (tobj reads
/// `nan`, and `1e39` overflows its f32 to infinity) and face indices out of range (tobj panics or silently
/// misreads some of those: it multiplies a texture or normal index by 2 or 3 unchecked). OBJ indices are
/// 1-based; negative ones count back from the last vertex (or texture coordinate, or normal).
fn check_obj_lines(text: &str) -> Result<(), String> {
    let mut vertices: i64 = 0;
    let (mut texcoords, mut normals): (i64, i64) = (0, 0);
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("vt") => texcoords += 1,
            Some("vn") => normals += 1,
            Some("v") => {
                vertices += 1;
                // Malformed numbers are tobj's to report; here only numbers that parse but are not finite.
                if words.take(3).any(|w| w.parse::<f32>().is_ok_and(|c| !c.is_finite())) {
                    return Err(format!(
                        "a vertex position is not a finite number (line {}: `{}`)",
                        n + 1,
                        line.trim()
                    ));
                }
            }
            Some("f") => {
                let mut count = 0;
                for w in words {
                    count += 1;
                    let first = w.split('/').next().unwrap_or("");
                    let idx: i64 =
                        first.parse().map_err(|_| format!("line {}: face index `{w}` is not a number", n + 1))?;
                    let resolved = if idx < 0 { vertices + idx + 1 } else { idx };
                    if idx == 0 || resolved < 1 || resolved > vertices {
                        return Err(format!(
                            "line {}: face index {idx} is out of range (the file has {vertices} vertices so far; \
                             OBJ indices start at 1)",
                            n + 1
                        ));
                    }
                    // `v/vt/vn`, `v//vn`, `v/vt`: malformed numbers are tobj's to report, ranges are checked here.
                    let others = [("texture coordinate", texcoords), ("normal", normals)];
                    for (part, (what, have)) in w.split('/').skip(1).zip(others) {
                        let Ok(idx) = part.parse::<i64>() else { continue };
                        let resolved = if idx < 0 { have + idx + 1 } else { idx };
                        if idx == 0 || resolved < 1 || resolved > have {
                            return Err(format!(
                                "line {}: {what} index {idx} in `{w}` is out of range (the file has {have} so far; \
                                 OBJ indices start at 1)",
                                n + 1
                            ));
                        }
                    }
                }
                if count < 3 {
                    return Err(format!("line {}: a face needs at least 3 vertices, found {count}", n + 1));
                }
            }
            _ => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unity_plane_has_320_structural_and_280_bending_springs() {
        let mesh = Mesh::grid([10.0, 10.0], [10, 10]);
        assert_eq!(mesh.vertices.len(), 121);
        assert_eq!(mesh.triangles.len(), 200);
        let topo = mesh.topology();
        assert_eq!(topo.edges.len(), 320);
        assert_eq!(topo.bending.len(), 280);
        assert!(topo.non_manifold.is_empty());
    }

    #[test]
    fn grid_normals_point_up_and_span_the_size() {
        let mesh = Mesh::grid([4.0, 2.0], [4, 2]);
        for &[a, b, c] in &mesh.triangles {
            let [a, b, c] = [a, b, c].map(|i| mesh.vertices[i as usize]);
            let n = (b - a).cross(c - a);
            assert!(n.y > 0.0 && n.x == 0.0 && n.z == 0.0, "{n}");
        }
        assert_eq!(mesh.vertices[0], DVec3::new(-2.0, 0.0, -1.0));
        assert_eq!(*mesh.vertices.last().unwrap(), DVec3::new(2.0, 0.0, 1.0));
    }

    /// Two triangles sharing one edge: a square split along its diagonal.
    /// The disc generator's mesh: its area against pi r^2, closed topology (every interior edge in two
    /// triangles, the outline's 6 rings edges in one), normals up, no triangle far from equilateral.
    #[test]
    fn disc_is_a_closed_near_equilateral_circle() {
        for (rings, radius) in [(5, 0.15), (12, 0.15), (20, 1.0)] {
            let mesh = Mesh::disc(radius, rings);
            assert_eq!(mesh.vertices.len(), 1 + 3 * rings * (rings + 1));
            assert_eq!(mesh.triangles.len(), 6 * rings * rings);
            let mut area = 0.0;
            let mut worst = f64::INFINITY;
            for t in &mesh.triangles {
                let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
                let normal = (b - a).cross(c - a);
                assert!(normal.y > 0.0 && normal.x == 0.0 && normal.z == 0.0, "{rings} rings: {t:?} faces down");
                area += normal.y / 2.0;
                // Quality: 4 sqrt(3) A / (sum of squared sides), 1 for an equilateral triangle, 0 degenerate.
                let sides = (b - a).length_squared() + (c - b).length_squared() + (a - c).length_squared();
                worst = worst.min(2.0 * 3f64.sqrt() * normal.y / sides);
            }
            let exact = std::f64::consts::PI * radius * radius;
            assert!((area / exact - 1.0).abs() < 0.01, "{rings} rings: area {area}, pi r^2 = {exact}");
            assert!(worst > 0.75, "{rings} rings: the worst triangle's quality is {worst}");
            let mut uses = std::collections::BTreeMap::new();
            for t in &mesh.triangles {
                for e in 0..3 {
                    let (i, j) = (t[e], t[(e + 1) % 3]);
                    *uses.entry((i.min(j), i.max(j))).or_insert(0) += 1;
                }
            }
            let boundary: Vec<_> = uses.iter().filter(|(_, &n)| n == 1).map(|(e, _)| *e).collect();
            assert!(uses.values().all(|&n| n <= 2), "{rings} rings: an edge in three triangles");
            assert_eq!(boundary.len(), 6 * rings, "{rings} rings: only the outline has edges in one triangle");
            let first_outer = 1 + 3 * rings * (rings - 1);
            assert!(boundary.iter().all(|&(i, j)| i as usize >= first_outer && j as usize >= first_outer));
            let topo = mesh.topology();
            assert!(topo.non_manifold.is_empty());
            assert_eq!(topo.bending.len(), topo.edges.len() - 6 * rings);
        }
    }

    #[test]
    fn hand_made_quad_has_five_edges_and_one_bending_pair() {
        let mesh = Mesh {
            vertices: vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 0.0, 1.0), DVec3::Z],
            triangles: vec![[0, 3, 1], [1, 3, 2]],
            ..Default::default()
        };
        let topo = mesh.topology();
        assert_eq!(topo.edges, vec![(0, 1), (0, 3), (1, 2), (1, 3), (2, 3)]);
        assert_eq!(topo.bending, vec![(0, 2)]);
    }

    #[test]
    fn obj_quad_is_triangulated_and_non_manifold_edge_is_reported() {
        // A quad (two triangles) plus two more triangles hanging off edge 1-2: that edge has four triangles.
        let obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 0 1\nv 1 1 -1\nf 1 2 3 4\nf 2 3 5\nf 3 2 6\n";
        let mesh = Mesh::parse_obj(obj, false).unwrap();
        assert_eq!(mesh.triangles.len(), 4);
        let topo = mesh.topology();
        assert_eq!(topo.non_manifold.len(), 1);
        let (a, b) = topo.non_manifold[0];
        assert_eq!((mesh.vertices[a as usize], mesh.vertices[b as usize]), (DVec3::X, DVec3::new(1.0, 1.0, 0.0)));
    }

    #[test]
    fn obj_degenerate_triangle_is_dropped_with_a_warning() {
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n";
        let mesh = Mesh::parse_obj(obj, false).unwrap();
        assert_eq!(mesh.triangles.len(), 1);
        assert_eq!(mesh.vertices.len(), 3, "the vertex only the sliver used is gone");
        assert!(mesh.warnings[0].contains("degenerate"), "{:?}", mesh.warnings);
    }

    #[test]
    fn obj_errors_name_the_line() {
        let err = Mesh::parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", false).unwrap_err();
        assert!(err.contains("line 4") && err.contains("out of range"), "{err}");
        let err = Mesh::parse_obj("v 0 0 0\nv 1 0 0\n", false).unwrap_err();
        assert!(err.contains("no (non-degenerate) triangles"), "{err}");
        let err = Mesh::parse_obj("v 0 0 0\nv 1 0 0\nv 0 1e39 0\nf 1 2 3\n", false).unwrap_err();
        assert_eq!(err, "a vertex position is not a finite number (line 3: `v 0 1e39 0`)");
    }

    /// tobj's own errors carry no line; the bisection over prefixes finds it.
    #[test]
    fn obj_errors_tobj_reports_are_given_their_line() {
        let head = "# a triangle\nv 0 0 0\nv 1 0 0\nv 0 1 0\n";
        let err = Mesh::parse_obj(&format!("{head}vt 0.5 half\nf 1 2 3\n"), false).unwrap_err();
        assert_eq!(err, "not a valid OBJ file: texcoord parse error (line 5)");
        let err = Mesh::parse_obj(&format!("{head}f 1 2 3\nvn 0 1\nf 3 2 1\n"), false).unwrap_err();
        assert_eq!(err, "not a valid OBJ file: normal parse error (line 6)");
        let err = Mesh::parse_obj("v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", false).unwrap_err();
        assert_eq!(err, "not a valid OBJ file: position parse error (line 2)");
        let err = Mesh::parse_obj(&format!("{head}vt 0 0\nf 1/5 2/1 3/1\n"), false).unwrap_err();
        // (Index ranges are checked before tobj sees them: it overflows on some.)
        assert!(err.starts_with("line 6: texture coordinate index 5 in `1/5` is out of range"), "{err}");
    }

    /// Found by fuzzing: tobj multiplied an out-of-range normal index (`-03` with one normal) by 3 unchecked,
    /// which panicked with overflow checks on and could misread in release. Refused first, with the line.
    #[test]
    fn obj_out_of_range_normal_and_texture_indices_are_refused_with_their_line() {
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//-03 3//1\n";
        let err = Mesh::parse_obj(obj, false).unwrap_err();
        assert!(err.contains("line 5: normal index -3 in `2//-03` is out of range"), "{err}");
        let err = Mesh::parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n", false).unwrap_err();
        assert!(err.contains("line 5: texture coordinate index 2"), "{err}");
        assert_eq!(
            Mesh::parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/-1/1 3//-1\n", false)
                .unwrap()
                .triangles
                .len(),
            1
        );
    }

    /// Found by fuzzing: tobj reads `l` polylines as faces, so three points made a triangle of cloth.
    #[test]
    fn obj_polylines_are_not_faces() {
        let mesh = Mesh::parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nl 2 3 4\nl 1 9\nf 1 2 3\n", false).unwrap();
        assert_eq!((mesh.triangles.len(), mesh.vertices.len()), (1, 3));
        let err = Mesh::parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n", false).unwrap_err();
        assert!(err.contains("no (non-degenerate) triangles"), "{err}");
    }

    #[test]
    fn weld_merges_coincident_vertices_only_when_asked() {
        // Two triangles that share an edge geometrically but not by index.
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 4 6 5\n";
        let split = Mesh::parse_obj(obj, false).unwrap();
        assert_eq!(split.vertices.len(), 6);
        assert!(split.topology().bending.is_empty());
        let welded = Mesh::parse_obj(obj, true).unwrap();
        assert_eq!(welded.vertices.len(), 4);
        assert_eq!(welded.topology().bending.len(), 1);
    }
}
