//! Fixers: kinematic oriented boxes that pin the cloth nodes inside them and carry them along.
//!
//! A node inside the box at `t = 0` (|local coordinate| <= half extent on every axis, with 1e-9 m of slack) is
//! pinned to it and keeps its position `p_local` in the box's frame:
//!
//! ```text
//! x_i(t) = c(t) + q(t) p_local,i            c, q from the fixer's keyframe track
//! v_i(t + h) = (x_i(t + h) - x_i(t)) / h    the box's motion over the step, seen by damping and wind
//! ```
//!
//! A node inside two fixers belongs to the first.

use crate::keyframes::track::{Pose, Track};
use glam::DVec3;

/// A kinematic box that holds nodes.
#[derive(Clone, Debug)]
pub struct Fixer {
    /// Half the box's size along its local axes, m.
    pub half_extents: DVec3,
    /// Its pose over time.
    pub track: Track,
    /// The nodes it holds.
    pub nodes: Vec<u32>,
    /// Each held node's position in the box's frame, m.
    pub local: Vec<DVec3>,
}

impl Fixer {
    /// Tolerance for "inside", m: nodes exactly on a face count.
    pub const SLACK: f64 = 1e-9;

    /// A fixer holding no nodes yet.
    pub fn new(half_extents: DVec3, track: Track) -> Fixer {
        Fixer { half_extents, track, nodes: Vec::new(), local: Vec::new() }
    }

    /// True when world point `p` is inside the box at pose `pose`.
    pub fn contains(&self, pose: &Pose, p: DVec3) -> bool {
        let l = pose.to_local(p).abs();
        l.cmple(self.half_extents + DVec3::splat(Self::SLACK)).all()
    }

    /// Takes hold of node `i` at world position `p` (at t = 0).
    pub fn hold(&mut self, i: u32, p: DVec3) {
        let pose = self.track.pose_at(0.0);
        self.nodes.push(i);
        self.local.push(pose.to_local(p));
    }

    /// Where the held nodes are at time `t`: calls `f(node, position)` for each.
    pub fn place(&self, t: f64, mut f: impl FnMut(usize, DVec3)) {
        let pose = self.track.pose_at(t);
        for (&i, &l) in self.nodes.iter().zip(&self.local) {
            f(i as usize, pose.to_world(l));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::keyframes::track::rotation_from_degrees;
    use glam::DQuat;

    #[test]
    fn held_nodes_follow_a_moving_rotating_box_exactly() {
        let p0 = Pose { center: DVec3::new(1.0, 2.0, 3.0), rotation: DQuat::IDENTITY };
        let p1 = Pose { center: DVec3::new(4.0, 0.0, -1.0), rotation: rotation_from_degrees([10.0, 30.0, -20.0]) };
        let mut fixer = Fixer::new(DVec3::splat(0.5), Track { keys: vec![(0.0, p0), (2.0, p1)] });
        let pts = [DVec3::new(1.2, 2.3, 3.4), DVec3::new(0.5, 1.5, 2.5)];
        for (i, p) in pts.iter().enumerate() {
            assert!(fixer.contains(&p0, *p));
            fixer.hold(i as u32, *p);
        }
        assert!(!fixer.contains(&p0, DVec3::new(1.6, 2.0, 3.0)));
        for t in [0.0, 0.7, 2.0, 5.0] {
            let pose = fixer.track.pose_at(t);
            fixer.place(t, |i, x| {
                let expected = pose.center + pose.rotation * (pts[i] - p0.center);
                assert!((x - expected).length() < 1e-12, "t = {t}");
                // Distances between held nodes never change: the box is rigid.
            });
        }
        let mut placed = Vec::new();
        fixer.place(1.3, |_, x| placed.push(x));
        assert!((placed[0].distance(placed[1]) - pts[0].distance(pts[1])).abs() < 1e-12);
    }
}
