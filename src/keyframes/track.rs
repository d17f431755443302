//! Keyframed rigid poses, shared by fixers and colliders.
//!
//! A track is a list of keys `(t_k, c_k, q_k)`: time (s), centre (m) and orientation (unit quaternion), the
//! first at `t = 0`. Between keys the centre is interpolated linearly and the orientation by slerp; after the
//! last key the pose is held:
//!
//! ```text
//! s = (t - t_k) / (t_{k+1} - t_k)
//! c(t) = c_k + s (c_{k+1} - c_k)
//! q(t) = slerp(q_k, q_{k+1}, s)
//! ```
//!
//! Rotations are given in degrees about X, Y and Z and applied as Unity does: Z first, then X, then Y
//! (`q = q_y q_x q_z`).

use glam::{DQuat, DVec3, EulerRot};

/// A rigid pose: where a box's centre is and how it is turned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Centre, m.
    pub center: DVec3,
    /// Orientation.
    pub rotation: DQuat,
}

impl Pose {
    /// The world position of a point given in the pose's local frame.
    #[inline]
    pub fn to_world(&self, local: DVec3) -> DVec3 {
        self.center + self.rotation * local
    }

    /// The local coordinates of a world point.
    #[inline]
    pub fn to_local(&self, world: DVec3) -> DVec3 {
        self.rotation.inverse() * (world - self.center)
    }
}

/// Unity's Euler convention: degrees about X, Y, Z, applied Z, then X, then Y.
pub fn rotation_from_degrees(deg: [f64; 3]) -> DQuat {
    let [x, y, z] = deg.map(f64::to_radians);
    DQuat::from_euler(EulerRot::YXZ, y, x, z)
}

/// A pose that may move along keyframes.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// `(time, pose)`, times strictly increasing, the first at 0.
    pub keys: Vec<(f64, Pose)>,
}

impl Track {
    /// A pose that never moves.
    pub fn fixed(pose: Pose) -> Track {
        Track { keys: vec![(0.0, pose)] }
    }

    /// The pose at time `t` (s).
    pub fn pose_at(&self, t: f64) -> Pose {
        let keys = &self.keys;
        if t <= keys[0].0 {
            return keys[0].1;
        }
        for w in keys.windows(2) {
            let ((t0, p0), (t1, p1)) = (w[0], w[1]);
            if t < t1 {
                let s = (t - t0) / (t1 - t0);
                return Pose { center: p0.center.lerp(p1.center, s), rotation: p0.rotation.slerp(p1.rotation, s) };
            }
        }
        keys[keys.len() - 1].1
    }

    /// True when the pose changes at some time.
    pub fn moves(&self) -> bool {
        self.keys.windows(2).any(|w| w[0].1 != w[1].1)
    }

    /// The time intervals `[start, end)` during which the pose changes, merged where they touch.
    pub fn moving_intervals(&self) -> Vec<(f64, f64)> {
        let mut out: Vec<(f64, f64)> = Vec::new();
        for w in self.keys.windows(2) {
            if w[0].1 != w[1].1 {
                match out.last_mut() {
                    Some(last) if last.1 == w[0].0 => last.1 = w[1].0,
                    _ => out.push((w[0].0, w[1].0)),
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unity_euler_order_applies_z_then_x_then_y() {
        let q = rotation_from_degrees([90.0, 90.0, 0.0]);
        // X by 90 sends +Z to -Y; then Y by 90 leaves -Y alone.
        assert!((q * DVec3::Z - DVec3::NEG_Y).length() < 1e-12);
        let q = rotation_from_degrees([0.0, 90.0, 90.0]);
        // Z by 90 sends +X to +Y; Y leaves it.
        assert!((q * DVec3::X - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn track_interpolates_and_holds() {
        let a = Pose { center: DVec3::ZERO, rotation: DQuat::IDENTITY };
        let b = Pose { center: DVec3::new(2.0, 0.0, 0.0), rotation: rotation_from_degrees([0.0, 90.0, 0.0]) };
        let track = Track { keys: vec![(0.0, a), (1.0, a), (3.0, b)] };
        assert_eq!(track.pose_at(0.5), a);
        let mid = track.pose_at(2.0);
        assert!((mid.center - DVec3::X).length() < 1e-12);
        assert!((mid.rotation.angle_between(rotation_from_degrees([0.0, 45.0, 0.0]))).abs() < 1e-9);
        assert_eq!(track.pose_at(10.0), b);
        assert_eq!(track.moving_intervals(), vec![(1.0, 3.0)]);
    }
}
