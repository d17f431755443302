//! Colliders: planes, spheres, boxes and capped cylinders the cloth cannot enter, optionally moving along keyframes.
//!
//! After each step every free node is tested against every collider at the new time. With phi the signed
//! distance to the surface (m), n the outward normal and `thickness` the collision margin:
//!
//! ```text
//! if phi < thickness:
//!     x   <- x + (thickness - phi) n                    projected to the surface
//!     v_c  = velocity of the collider's surface at x    (finite difference of its pose over the step)
//!     v_r  = v - v_c,  v_n = v_r . n,  v_t = v_r - v_n n
//!     if v_n < 0:  v_n <- 0                              no approach through the surface
//!                  v_t' = v_t max(0, 1 - mu |v_n| / |v_t|)   Coulomb friction, mu = `friction`
//!                  x   <- x + h (v_t' - v_t)              the step's slide follows the corrected velocity
//!                  v_t <- v_t'
//!     v   <- v_c + v_n n + v_t
//! ```
//!
//! The friction reduction uses the removed normal speed, so a node resting on a surface under gravity feels a
//! tangential impulse of at most mu m g h per step: Coulomb friction mu m g, and a cloth on a slope of angle
//! theta sticks exactly when mu >= tan theta. The position is corrected with the velocity (the step moved the
//! node by h v, so h dv undoes the part friction takes away); without it a sticking node would still creep
//! by g sin(theta) h^2 every step. The correction lies in the tangent plane, so on a convex collider it never
//! moves a node back inside.
//!
//! A capped cylinder of radius r and half height h_c along the unit axis a (through the pose's centre c) has,
//! with y = (p - c).a the height along the axis, rho the distance from it and u the radial unit vector,
//!
//! ```text
//! d_r = rho - r,  d_y = |y| - h_c
//! outside (d_r > 0 or d_y > 0):  phi = |(max(d_r, 0), max(d_y, 0))|,  n = (max(d_r, 0) u + max(d_y, 0) sign(y) a) / phi
//! inside:                        phi = max(d_r, d_y), n = u (side nearer) or sign(y) a (cap nearer)
//! ```
//!
//! the exact Euclidean distance outside (to the side, a cap or the rim) and to the nearest face inside. A
//! flat disc support (Cusick's drape tester, BS 5058) is a short cylinder.

use super::Journal;
use crate::keyframes::track::{Pose, Track};
use glam::DVec3;

/// The geometry of a collider in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// The half-space below a plane through the pose's centre with this unit normal (rotated by the pose).
    Plane { normal: DVec3 },
    /// A ball of this radius, m, around the pose's centre.
    Sphere { radius: f64 },
    /// An oriented box with these half extents, m.
    Box { half_extents: DVec3 },
    /// A capped cylinder about the unit `axis` (rotated by the pose) through the pose's centre: `radius` and
    /// `half_height` (along the axis from the centre to each cap), m.
    Cylinder { axis: DVec3, radius: f64, half_height: f64 },
}

impl Shape {
    /// Lower-case name.
    pub fn name(&self) -> &'static str {
        match self {
            Shape::Plane { .. } => "plane",
            Shape::Sphere { .. } => "sphere",
            Shape::Box { .. } => "box",
            Shape::Cylinder { .. } => "cylinder",
        }
    }
}

/// An obstacle.
#[derive(Clone, Debug, PartialEq)]
pub struct Collider {
    /// Its geometry.
    pub shape: Shape,
    /// Its pose over time.
    pub track: Track,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Collision margin, m.
    pub thickness: f64,
}

impl Collider {
    /// Signed distance (m) and outward unit normal of world point `p` for the collider at `pose`.
    pub fn distance(&self, pose: &Pose, p: DVec3) -> (f64, DVec3) {
        match self.shape {
            Shape::Plane { normal } => {
                let n = pose.rotation * normal;
                ((p - pose.center).dot(n), n)
            }
            Shape::Sphere { radius } => {
                let d = p - pose.center;
                let l = d.length();
                let n = if l > 0.0 { d / l } else { DVec3::Y };
                (l - radius, n)
            }
            Shape::Box { half_extents } => {
                let local = pose.to_local(p);
                let q = local.abs() - half_extents;
                let (phi, n_local) = if q.max_element() > 0.0 {
                    let outside = q.max(DVec3::ZERO);
                    let n = outside * local.signum();
                    (outside.length(), n.normalize_or(DVec3::Y))
                } else {
                    // Inside: leave through the nearest face.
                    let axis = if q.x >= q.y && q.x >= q.z {
                        0
                    } else if q.y >= q.z {
                        1
                    } else {
                        2
                    };
                    let mut n = DVec3::ZERO;
                    n[axis] = if local[axis] >= 0.0 { 1.0 } else { -1.0 };
                    (q[axis], n)
                };
                (phi, pose.rotation * n_local)
            }
            Shape::Cylinder { axis, radius, half_height } => {
                let local = pose.to_local(p);
                let y = local.dot(axis);
                let radial = local - y * axis;
                let rho = radial.length();
                let u = if rho > 0.0 { radial / rho } else { axis.any_orthonormal_vector() };
                let up = if y >= 0.0 { axis } else { -axis };
                let (dr, dy) = (rho - radius, y.abs() - half_height);
                let (phi, n_local) = if dr > 0.0 || dy > 0.0 {
                    let (a, b) = (dr.max(0.0), dy.max(0.0));
                    let phi = a.hypot(b);
                    (phi, (a * u + b * up) / phi)
                } else if dr >= dy {
                    (dr, u)
                } else {
                    (dy, up)
                };
                (phi, pose.rotation * n_local)
            }
        }
    }

    /// Whether the collider moves between `t0` and `t0 + h`.
    pub fn moves(&self, t0: f64, h: f64) -> bool {
        self.track.pose_at(t0) != self.track.pose_at(t0 + h)
    }

    /// Pushes the free nodes out of the collider at time `t1` = `t0 + h` and corrects their velocities.
    /// Returns how many nodes were in contact.
    pub fn resolve(
        &self,
        t0: f64,
        h: f64,
        x: &mut [DVec3],
        v: &mut [DVec3],
        inv_mass: &[f64],
        journal: &mut Journal,
    ) -> usize {
        let p1 = self.track.pose_at(t0 + h);
        let p0 = self.track.pose_at(t0);
        let moving = p0 != p1;
        let mut contacts = 0;
        for i in 0..x.len() {
            if inv_mass[i] == 0.0 {
                continue;
            }
            let (phi, n) = self.distance(&p1, x[i]);
            if phi >= self.thickness {
                continue;
            }
            contacts += 1;
            journal.note(i, x[i], v[i]);
            x[i] += (self.thickness - phi) * n;
            let vc = if moving { (x[i] - p0.to_world(p1.to_local(x[i]))) / h } else { DVec3::ZERO };
            let vr = v[i] - vc;
            let vn = vr.dot(n);
            let mut vt = vr - vn * n;
            let mut vn_out = vn;
            if vn < 0.0 {
                vn_out = 0.0;
                let speed = vt.length();
                let cut = self.friction * -vn;
                let slowed = if speed <= cut { DVec3::ZERO } else { vt * (1.0 - cut / speed) };
                x[i] += h * (slowed - vt);
                vt = slowed;
            }
            v[i] = vc + vn_out * n + vt;
        }
        contacts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn fixed(shape: Shape, center: DVec3) -> Collider {
        Collider {
            shape,
            track: Track::fixed(Pose { center, rotation: DQuat::IDENTITY }),
            friction: 0.0,
            thickness: 0.0,
        }
    }

    #[test]
    fn distances_to_each_shape() {
        let pose = Pose { center: DVec3::ZERO, rotation: DQuat::IDENTITY };
        let plane = fixed(Shape::Plane { normal: DVec3::Y }, DVec3::ZERO);
        assert_eq!(plane.distance(&pose, DVec3::new(3.0, -0.5, 1.0)), (-0.5, DVec3::Y));
        let sphere = fixed(Shape::Sphere { radius: 2.0 }, DVec3::ZERO);
        assert_eq!(sphere.distance(&pose, DVec3::new(0.0, 0.0, 3.0)), (1.0, DVec3::Z));
        let bx = fixed(Shape::Box { half_extents: DVec3::ONE }, DVec3::ZERO);
        assert_eq!(bx.distance(&pose, DVec3::new(0.2, 0.9, 0.0)), (-0.09999999999999998, DVec3::Y));
        let (d, n) = bx.distance(&pose, DVec3::new(2.0, 2.0, 0.0));
        assert!((d - 2f64.sqrt()).abs() < 1e-12 && (n - DVec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-12);
    }

    fn disc(radius: f64, half_height: f64) -> Collider {
        fixed(Shape::Cylinder { axis: DVec3::Y, radius, half_height }, DVec3::ZERO)
    }

    #[test]
    fn cylinder_distances_to_side_cap_and_rim() {
        let pose = Pose { center: DVec3::ZERO, rotation: DQuat::IDENTITY };
        let c = disc(1.0, 0.5);
        let close = |(d, n): (f64, DVec3), (d0, n0): (f64, DVec3)| (d - d0).abs() < 1e-12 && (n - n0).length() < 1e-12;
        // Outside: the side, the top cap, the bottom cap, the rim (a 3-4-5 triangle).
        assert!(close(c.distance(&pose, DVec3::new(0.0, 0.2, 3.0)), (2.0, DVec3::Z)));
        assert!(close(c.distance(&pose, DVec3::new(0.3, 1.5, 0.0)), (1.0, DVec3::Y)));
        assert!(close(c.distance(&pose, DVec3::new(0.3, -0.7, 0.0)), (0.2, -DVec3::Y)));
        assert!(close(c.distance(&pose, DVec3::new(1.3, 0.9, 0.0)), (0.5, DVec3::new(0.6, 0.8, 0.0))));
        // Inside: the nearer of side and cap.
        assert!(close(c.distance(&pose, DVec3::new(0.0, 0.0, 0.9)), (-0.1, DVec3::Z)));
        assert!(close(c.distance(&pose, DVec3::new(0.1, 0.45, 0.0)), (-0.05, DVec3::Y)));
        // On the axis the radial direction is any perpendicular; the cap is nearer here anyway.
        assert!(close(c.distance(&pose, DVec3::new(0.0, 0.3, 0.0)), (-0.2, DVec3::Y)));
        // A tilted axis: a cylinder along X.
        let along_x = fixed(Shape::Cylinder { axis: DVec3::X, radius: 1.0, half_height: 0.5 }, DVec3::ZERO);
        assert!(close(along_x.distance(&pose, DVec3::new(2.5, 0.0, 0.0)), (2.0, DVec3::X)));
        assert!(close(along_x.distance(&pose, DVec3::new(0.0, 4.0, 0.0)), (3.0, DVec3::Y)));
    }

    /// A node inside the disc support is pushed to the nearest surface plus the margin; on the cap it takes the
    /// same Coulomb friction as a plane: it sticks when mu |v_n| covers |v_t|, slides with less speed otherwise.
    #[test]
    fn cylinder_pushes_nodes_to_its_surface_with_friction() {
        let mut c = disc(0.09, 0.01);
        c.thickness = 0.002;
        let h = 0.01;
        // Just under the top cap: out through the top, approach removed.
        let (mut x, mut v) = (vec![DVec3::new(0.02, 0.008, -0.03)], vec![DVec3::new(0.5, -2.0, 0.0)]);
        assert_eq!(c.resolve(0.0, h, &mut x, &mut v, &[1.0], &mut Journal::default()), 1);
        assert!((x[0].y - 0.012).abs() < 1e-15 && x[0].x == 0.02, "{}", x[0]);
        assert_eq!(v[0], DVec3::new(0.5, 0.0, 0.0), "frictionless: tangential speed kept");
        // Near the side: out through the side, radially.
        let (mut x, mut v) = (vec![DVec3::new(0.0, 0.0, 0.088)], vec![DVec3::new(0.0, 0.0, -1.0)]);
        c.resolve(0.0, h, &mut x, &mut v, &[1.0], &mut Journal::default());
        assert!((x[0] - DVec3::new(0.0, 0.0, 0.092)).length() < 1e-15, "{}", x[0]);
        assert_eq!(v[0], DVec3::ZERO);
        // Friction on the cap, as on the other shapes.
        c.friction = 1.0;
        let (mut x, mut v) = (vec![DVec3::new(0.0, 0.005, 0.0)], vec![DVec3::new(1.0, -3.0, 0.0)]);
        c.resolve(0.0, h, &mut x, &mut v, &[1.0], &mut Journal::default());
        assert_eq!(v[0], DVec3::ZERO, "mu |v_n| = 3 > |v_t| = 1: sticks");
        assert!((x[0] - DVec3::new(-0.01, 0.012, 0.0)).length() < 1e-15, "the slide taken back: {}", x[0]);
        c.friction = 0.25;
        let (mut x, mut v) = (vec![DVec3::new(0.0, 0.005, 0.0)], vec![DVec3::new(1.0, -2.0, 0.0)]);
        c.resolve(0.0, h, &mut x, &mut v, &[1.0], &mut Journal::default());
        assert!((v[0] - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-15, "slides at 1 - 0.25 * 2 = 0.5 m/s: {}", v[0]);
        // Outside the margin nothing happens; pinned nodes are left alone.
        let (mut x, mut v) = (vec![DVec3::new(0.0, 0.02, 0.0), DVec3::ZERO], vec![DVec3::NEG_Y; 2]);
        assert_eq!(c.resolve(0.0, h, &mut x, &mut v, &[1.0, 0.0], &mut Journal::default()), 0);
        assert_eq!((x[1], v[0]), (DVec3::ZERO, DVec3::NEG_Y));
    }

    #[test]
    fn resolve_projects_and_removes_approach() {
        let mut c = fixed(Shape::Plane { normal: DVec3::Y }, DVec3::ZERO);
        c.thickness = 0.01;
        let mut x = vec![DVec3::new(0.0, -0.2, 0.0)];
        let mut v = vec![DVec3::new(1.0, -3.0, 0.0)];
        c.resolve(0.0, 0.01, &mut x, &mut v, &[1.0], &mut Journal::default());
        assert!((x[0].y - 0.01).abs() < 1e-15);
        assert_eq!(v[0], DVec3::new(1.0, 0.0, 0.0), "frictionless: tangential speed kept");
        c.friction = 1.0;
        let mut x = vec![DVec3::new(0.0, -0.2, 0.0)];
        let mut v = vec![DVec3::new(1.0, -3.0, 0.0)];
        c.resolve(0.0, 0.01, &mut x, &mut v, &[1.0], &mut Journal::default());
        assert_eq!(v[0], DVec3::ZERO, "mu |v_n| = 3 > |v_t| = 1: sticks");
        assert_eq!(x[0].x, -0.01, "and the step's slide h v_t is taken back");
    }

    /// Static friction used to let a resting node creep downhill by g sin(theta) h^2 per step.
    #[test]
    fn friction_above_tan_theta_holds_a_node_on_a_slope_without_creep() {
        let slope = crate::keyframes::track::rotation_from_degrees([0.0, 0.0, 20.0]);
        let (g, h) = (DVec3::new(0.0, -9.81, 0.0), 1e-3);
        for (mu, sticks) in [(0.36, false), (0.37, true)] {
            // tan 20 degrees = 0.364
            let mut c = fixed(Shape::Plane { normal: DVec3::Y }, DVec3::ZERO);
            c.track = Track::fixed(Pose { center: DVec3::ZERO, rotation: slope });
            (c.friction, c.thickness) = (mu, 0.01);
            let start = slope * DVec3::new(0.0, 0.01, 0.0);
            let (mut x, mut v) = (vec![start], vec![DVec3::ZERO]);
            for n in 0..1000 {
                v[0] += h * g;
                x[0] += h * v[0];
                c.resolve(n as f64 * h, h, &mut x, &mut v, &[1.0], &mut Journal::default());
            }
            let moved = (x[0] - start).length();
            if sticks {
                assert!(moved < 1e-12 && v[0].length() < 1e-12, "mu = {mu}: moved {moved} m");
            } else {
                assert!(moved > 1e-3, "mu = {mu}: moved only {moved} m");
            }
        }
    }

    #[test]
    fn a_moving_collider_pushes_with_its_own_velocity() {
        // A ball rising at 2 m/s: a node on its top is carried up, not left behind.
        let mut c = fixed(Shape::Sphere { radius: 1.0 }, DVec3::ZERO);
        let end = Pose { center: DVec3::new(0.0, 2.0, 0.0), rotation: DQuat::IDENTITY };
        c.track.keys.push((1.0, end));
        let h = 0.01;
        // At t = 0.5 s the top of the ball is at y = 2; a step later at 2.02.
        let mut x = vec![DVec3::new(0.0, 2.0, 0.0)];
        let mut v = vec![DVec3::ZERO];
        c.resolve(0.5, h, &mut x, &mut v, &[1.0], &mut Journal::default());
        let top = DVec3::new(0.0, 1.02, 0.0);
        assert!(((x[0] - top).length() - 1.0).abs() < 1e-12, "on the surface: {}", x[0]);
        assert!((v[0] - DVec3::new(0.0, 2.0, 0.0)).length() < 1e-9, "frictionless, no approach: {}", v[0]);
        // Pinned nodes are left alone.
        let mut x = vec![DVec3::new(0.0, 2.0, 0.0)];
        c.resolve(0.5, h, &mut x, &mut v, &[0.0], &mut Journal::default());
        assert_eq!(x[0], DVec3::new(0.0, 2.0, 0.0));
    }
}
