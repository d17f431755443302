//! Closest points between the primitives of self-collision: a node against a triangle and an edge against an
//! edge (Ericson 2005, *Real-Time Collision Detection*, sections 5.1.5 and 5.1.9).
//!
//! ```text
//! node p, triangle (a, b, c):  q = u a + v b + w c,  u + v + w = 1,  u, v, w >= 0,  |p - q| minimal
//! edges p1 q1 and p2 q2:       c1 = p1 + s (q1 - p1),  c2 = p2 + t (q2 - p2),  s, t in [0, 1],  |c1 - c2| minimal
//! ```
//!
//! Degenerate cases are handled, not assumed away: a triangle whose area vanishes (three collinear or
//! coincident vertices) is the union of its edges, so its closest point is the nearest of the three edges';
//! a zero-length edge is a point; parallel edges have a whole segment of closest pairs, of which the one with
//! the smallest `s` is returned (so the answer is a function of the inputs, the same bits every time).

use glam::DVec3;

/// The closest point of a triangle to a node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointTriangle {
    /// Barycentric weights of the closest point on `(a, b, c)`; they are >= 0 and sum to 1.
    pub bary: [f64; 3],
    /// The closest point, m.
    pub point: DVec3,
    /// Its distance to the node, m.
    pub distance: f64,
}

/// The closest points of two edges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeEdge {
    /// Parameter of the closest point on the first edge, in [0, 1].
    pub s: f64,
    /// Parameter of the closest point on the second edge, in [0, 1].
    pub t: f64,
    /// The closest point on the first edge, m.
    pub c1: DVec3,
    /// The closest point on the second edge, m.
    pub c2: DVec3,
    /// Their distance, m.
    pub distance: f64,
}

/// The closest point of the segment `a b` to `p`, as the parameter along it.
fn point_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 == 0.0 {
        return 0.0;
    }
    ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
}

/// The point of triangle `(a, b, c)` closest to `p` (Ericson 5.1.5, by Voronoi regions).
pub fn point_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> PointTriangle {
    let done = |bary: [f64; 3]| {
        let point = a * bary[0] + b * bary[1] + c * bary[2];
        PointTriangle { bary, point, distance: (p - point).length() }
    };
    let ab = b - a;
    let ac = c - a;
    let n = ab.cross(ac);
    // Degenerate: the triangle is its edges (a relative area test, so the scale does not matter).
    let scale = ab.length_squared().max(ac.length_squared()).max((c - b).length_squared());
    if n.length_squared() <= 1e-24 * scale * scale {
        let on = |u: f64, i: usize, j: usize| {
            let mut bary = [0.0; 3];
            bary[i] = 1.0 - u;
            bary[j] = u;
            done(bary)
        };
        let e0 = on(point_segment(p, a, b), 0, 1);
        let e1 = on(point_segment(p, b, c), 1, 2);
        let e2 = on(point_segment(p, c, a), 2, 0);
        let mut best = e0;
        for e in [e1, e2] {
            if e.distance < best.distance {
                best = e;
            }
        }
        return best;
    }
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return done([1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return done([0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return done([1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return done([0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return done([1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return done([0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    done([1.0 - v - w, v, w])
}

/// The closest points of segments `p1 q1` and `p2 q2` (Ericson 5.1.9).
pub fn edge_edge(p1: DVec3, q1: DVec3, p2: DVec3, q2: DVec3) -> EdgeEdge {
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.length_squared();
    let e = d2.length_squared();
    let f = d2.dot(r);
    let (s, t) = if a == 0.0 && e == 0.0 {
        (0.0, 0.0)
    } else if a == 0.0 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e == 0.0 {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            // Parallel (denom is zero up to rounding, relative to a e): take s = 0 and the nearest t.
            let mut s = if denom > 1e-14 * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    let c1 = p1 + d1 * s;
    let c2 = p2 + d2 * t;
    EdgeEdge { s, t, c1, c2, distance: (c1 - c2).length() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn node_above_the_face_projects_into_it() {
        // Triangle in the plane z = 0; the node 0.3 above (0.25, 0.25): closest point is its foot.
        let r = point_triangle(v(0.25, 0.25, 0.3), v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0));
        assert!(close(r.distance, 0.3), "{r:?}");
        assert!(r.point.distance(v(0.25, 0.25, 0.0)) < 1e-12);
        assert!(close(r.bary[0], 0.5) && close(r.bary[1], 0.25) && close(r.bary[2], 0.25), "{r:?}");
    }

    #[test]
    fn node_beyond_a_vertex_and_an_edge() {
        let (a, b, c) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0));
        // Beyond vertex b: distance to b.
        let r = point_triangle(v(2.0, -1.0, 0.0), a, b, c);
        assert_eq!(r.bary, [0.0, 1.0, 0.0]);
        assert!(close(r.distance, 2f64.sqrt()));
        // Outside the hypotenuse b c, 1 above it in z and sqrt(2)/2 out in the plane: foot (0.5, 0.5, 0).
        let r = point_triangle(v(1.0, 1.0, 1.0), a, b, c);
        assert!(close(r.bary[1], 0.5) && close(r.bary[2], 0.5), "{r:?}");
        assert!(close(r.distance, (1.0f64 + 0.5).sqrt()), "{r:?}");
        // Below edge a b.
        let r = point_triangle(v(0.3, -0.4, 0.0), a, b, c);
        assert!(close(r.bary[0], 0.7) && close(r.bary[1], 0.3) && close(r.distance, 0.4), "{r:?}");
    }

    #[test]
    fn degenerate_triangles_are_their_edges() {
        // Collinear vertices along x from 0 to 2: the node at (1, 1, 0) is 1 from the segment.
        let r = point_triangle(v(1.0, 1.0, 0.0), v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(0.5, 0.0, 0.0));
        assert!(close(r.distance, 1.0), "{r:?}");
        assert!(r.point.distance(v(1.0, 0.0, 0.0)) < 1e-12);
        assert!(close(r.bary.iter().sum::<f64>(), 1.0));
        // All three vertices at one point.
        let q = v(1.0, 2.0, 3.0);
        let r = point_triangle(v(1.0, 2.0, 5.0), q, q, q);
        assert!(close(r.distance, 2.0) && r.point == q, "{r:?}");
    }

    #[test]
    fn crossing_edges_meet_at_their_closest_points() {
        // x axis from -1 to 1 at z = 0, y axis from -1 to 1 at z = 0.5: closest at the origins, 0.5 apart.
        let r = edge_edge(v(-1.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, -1.0, 0.5), v(0.0, 1.0, 0.5));
        assert!(close(r.s, 0.5) && close(r.t, 0.5) && close(r.distance, 0.5), "{r:?}");
        // Skew edges whose closest points are at ends: (0,0,0)-(1,0,0) and (2,1,0)-(2,2,1): closest (1,0,0)
        // to (2,1,0), distance sqrt(2).
        let r = edge_edge(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(2.0, 1.0, 0.0), v(2.0, 2.0, 1.0));
        assert!(close(r.s, 1.0) && close(r.t, 0.0) && close(r.distance, 2f64.sqrt()), "{r:?}");
    }

    #[test]
    fn parallel_edges_give_the_overlap_start_and_their_separation() {
        // Two parallel edges 0.2 apart, overlapping over x in [0.5, 1]: s = 0 is outside the overlap, so the
        // answer is s = 0.5 (the first point of the overlap on edge 1) against t = 0.
        let r = edge_edge(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.5, 0.2, 0.0), v(1.5, 0.2, 0.0));
        assert!(close(r.distance, 0.2), "{r:?}");
        assert!(close(r.s, 0.5) && close(r.t, 0.0), "{r:?}");
        // Antiparallel, fully overlapping: s = 0 against t = 1.
        let r = edge_edge(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 0.0, 0.3), v(0.0, 0.0, 0.3));
        assert!(close(r.distance, 0.3) && close(r.s, 0.0) && close(r.t, 1.0), "{r:?}");
        // Parallel and disjoint along their line: end to end.
        let r = edge_edge(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(3.0, 0.0, 0.0), v(4.0, 0.0, 0.0));
        assert!(close(r.distance, 2.0) && close(r.s, 1.0) && close(r.t, 0.0), "{r:?}");
    }

    #[test]
    fn zero_length_edges_are_points() {
        let p = v(0.5, 1.0, 0.0);
        let r = edge_edge(p, p, v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0));
        assert!(close(r.distance, 1.0) && close(r.t, 0.5), "{r:?}");
        let r = edge_edge(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), p, p);
        assert!(close(r.distance, 1.0) && close(r.s, 0.5), "{r:?}");
        let r = edge_edge(p, p, DVec3::ZERO, DVec3::ZERO);
        assert!(close(r.distance, p.length()));
    }

    #[test]
    fn random_pairs_are_never_beaten_by_sampling() {
        // The closest points are a minimum: no sampled pair of points on the primitives is closer.
        let mut uniform = crate::testing::uniform(0x9e37_79b9_7f4a_7c15);
        let mut rnd = move || uniform() * 2.0 - 1.0;
        for _ in 0..200 {
            let mut p = || v(rnd(), rnd(), rnd());
            let (a, b, c, d, q) = (p(), p(), p(), p(), p());
            let ee = edge_edge(a, b, c, d);
            let pt = point_triangle(q, a, b, c);
            for i in 0..=20 {
                for j in 0..=20 {
                    let (s, t) = (i as f64 / 20.0, j as f64 / 20.0);
                    assert!(ee.distance <= (a + (b - a) * s).distance(c + (d - c) * t) + 1e-12);
                    if s + t <= 1.0 {
                        assert!(pt.distance <= q.distance(a + (b - a) * s + (c - a) * t) + 1e-12);
                    }
                }
            }
        }
    }
}
