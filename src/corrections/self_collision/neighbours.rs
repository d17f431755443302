//! Which triangles are neighbours in the mesh and so never contacts.
//!
//! Two triangles that share a vertex (the triangles of one node's ring: adjacent across an edge or touching
//! at a corner) always touch, so their distance says nothing about the cloth passing through itself; they
//! are left out of contacts, of the motion bound and of the crossing count. Every other pair of triangles is
//! a possible contact. On a grid of spacing s the closest such pair is s / sqrt(2) apart at rest, which is
//! why a thickness above half the shortest rest edge draws a warning: the rest shape itself would be in
//! contact.

/// True when triangles `a` and `b` have a node in common.
#[inline(always)]
pub fn share_vertex(a: [u32; 3], b: [u32; 3]) -> bool {
    // Nine comparisons without a branch (this runs for every pair of overlapping boxes).
    let hit = |i: u32| (i == b[0]) | (i == b[1]) | (i == b[2]);
    hit(a[0]) | hit(a[1]) | hit(a[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_and_edges_are_shared_disjoint_triangles_are_not() {
        assert!(share_vertex([0, 1, 2], [2, 3, 4]));
        assert!(share_vertex([0, 1, 2], [1, 2, 3]));
        assert!(!share_vertex([0, 1, 2], [3, 4, 5]));
    }
}
