//! The fabric lab: the measurements a textile laboratory takes, taken on the simulated cloth (a scene's
//! `[measure]`). Physics only: it reads a [`Simulation`] and returns numbers; the recorder plots them.
//!
//! **Peirce's cantilever** (Peirce 1930, "The handle of cloth as a measurable quantity", J. Textile Inst. 21,
//! T377; ASTM D1388 option A; the Shirley stiffness tester). A strip clamped level overhangs by l and bends
//! under its own weight; the chord from the clamp's edge to the tip makes the angle theta below the
//! horizontal. Peirce's bending length, its approximation of the heavy elastica, is
//!
//! ```text
//! c = l f(theta),   f(theta) = (cos(theta / 2) / (8 tan theta))^(1/3)       c, l in m
//! c = (B / (rho g))^(1/3)                                                    B in N*m, rho in kg/m^2, g in m/s^2
//! ```
//!
//! so f(41.5 degrees) = 1/2 to 2 % (0.509): a strip of overhang l = 2c hangs at 41.5 degrees (the tester's index
//! line). drape reads both ways off the exact curve instead, the heavy elastica, solved by shooting:
//!
//! ```text
//! theta''(s) = -Gamma (1 - s) cos theta(s),  theta(0) = 0,  theta'(1) = 0,   Gamma = rho g l^3 / B = (l / c)^3
//! chord angle = atan(int sin theta ds / int cos theta ds)                        (s along the strip, 0..1)
//! ```
//!
//! which gives 41.5 degrees at l = 2c (Gamma = 8); the expected angle is the elastica's at the material's c,
//! the implied bending length the c whose elastica hangs at the measured angle. The clamp is the cloth's pinned
//! nodes; the strip runs from them, level, to its far end; root and tip are the mean positions of the
//! pinned nodes at the clamp's edge and of the nodes at the far end.
//!
//! **Cusick's drape test** (Cusick 1968, "The measurement of fabric drape", J. Textile Inst. 59, 253; BS 5058).
//! A disc of fabric (30 cm across) lies centred on a smaller disc support (18 cm) and falls into folds;
//! its shadow, cast along the support's axis, covers the area A_shadow:
//!
//! ```text
//! DC = (A_shadow - A_support) / (A_specimen - A_support)                     1 (flat, stiff) .. 0 (limp)
//! ```
//!
//! A_support = pi r^2 of the scene's first cylinder collider, A_specimen the cloth's rest area, A_shadow the
//! union of the triangles projected onto the plane across the support's axis, counted on a raster of
//! [`RASTER`]^2 pixels over the shadow's extent (pixel centres inside a triangle; the error is about a pixel
//! along the outline, under 1 % here). The folds are the lobes of the outline: the shadow's largest radius
//! in each of 360 directions, smoothed over 9 degrees, counted as rises above its mean by more than 30 %
//! of its half range (and back below the mean by as much before the next one counts). A stiffer fabric, a
//! longer bending length, drapes less: a higher DC and fewer folds.

use crate::corrections::collider::Shape;
use crate::material::Given;
use crate::sim::Simulation;
use glam::{DVec2, DVec3};

/// Which test a scene's `[measure]` names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Measure {
    /// Peirce's cantilever: chord angle and the bending length it implies.
    Cantilever,
    /// Cusick's drape test: drape coefficient and folds.
    Drape,
}

impl Measure {
    /// The name a scene gives (`kind = "drape"`).
    pub fn name(self) -> &'static str {
        match self {
            Measure::Cantilever => "cantilever",
            Measure::Drape => "drape",
        }
    }

    /// The quantities it reads, in the order [`read`] returns them.
    pub fn quantities(self) -> &'static [Quantity] {
        match self {
            Measure::Cantilever => &[Quantity::ChordAngle, Quantity::BendingLength],
            Measure::Drape => &[Quantity::DrapeCoefficient, Quantity::Folds],
        }
    }
}

/// One measured quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// The cantilever's chord below the horizontal, degrees.
    ChordAngle,
    /// Peirce's bending length c, m.
    BendingLength,
    /// Cusick's drape coefficient, 1.
    DrapeCoefficient,
    /// Lobes of the drape's shadow, 1.
    Folds,
}

impl Quantity {
    /// Whether the material predicts it (Peirce's formulas do for the cantilever; the drape coefficient has
    /// no closed form, so the drape test compares fabrics with each other).
    pub fn has_expected(self) -> bool {
        matches!(self, Quantity::ChordAngle | Quantity::BendingLength)
    }

    /// A name for paths and messages (`drape_coefficient`).
    pub fn name(self) -> &'static str {
        match self {
            Quantity::ChordAngle => "chord_angle",
            Quantity::BendingLength => "bending_length",
            Quantity::DrapeCoefficient => "drape_coefficient",
            Quantity::Folds => "folds",
        }
    }
}

/// A quantity's value now and, where the material gives one, the value expected of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    /// What was measured.
    pub quantity: Quantity,
    /// Its value (degrees, m or 1).
    pub value: f64,
    /// What the material's B and rho predict (Peirce's formulas), when they do.
    pub expected: Option<f64>,
}

/// The raster's pixels per side for the drape's shadow.
pub const RASTER: usize = 400;

/// Peirce's f(theta) = (cos(theta / 2) / (8 tan theta))^(1/3), theta in radians (0 < theta < pi / 2).
pub fn peirce_f(theta: f64) -> f64 {
    ((theta / 2.0).cos() / (8.0 * theta.tan())).cbrt()
}

/// The chord angle (radians) at which a strip of overhang `l` and bending length `c` hangs by Peirce's
/// formula: the root of f(theta) = c / l (f falls from infinity to 0 over 0 < theta < pi / 2).
pub fn peirce_angle(c: f64, l: f64) -> f64 {
    let (mut lo, mut hi) = (1e-9, std::f64::consts::FRAC_PI_2 - 1e-9);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if peirce_f(mid) > c / l {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The heavy elastica's chord angle (radians) at Gamma = rho g l^3 / B (module docs), by shooting on
/// theta'(0) with RK4 over 400 steps.
pub fn elastica_angle(gamma: f64) -> f64 {
    const STEPS: usize = 400;
    let h = 1.0 / STEPS as f64;
    let rhs = |s: f64, th: f64, w: f64| (w, -gamma * (1.0 - s) * th.cos());
    // theta'(1) for a start slope k, and the chord's two integrals (trapezoidal).
    let shoot = |k: f64| {
        let (mut th, mut w, mut sx, mut sy) = (0.0f64, k, 0.0, 0.0);
        for i in 0..STEPS {
            let s = i as f64 * h;
            let (a1, b1) = rhs(s, th, w);
            let (a2, b2) = rhs(s + h / 2.0, th + h / 2.0 * a1, w + h / 2.0 * b1);
            let (a3, b3) = rhs(s + h / 2.0, th + h / 2.0 * a2, w + h / 2.0 * b2);
            let (a4, b4) = rhs(s + h, th + h * a3, w + h * b3);
            let next = th + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            sx += h / 2.0 * (th.cos() + next.cos());
            sy += h / 2.0 * (th.sin() + next.sin());
            w += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
            th = next;
        }
        (w, sy.atan2(sx))
    };
    // theta'(1) grows with k; the root lies in [0, Gamma / 2] (the slope of a weightless end load's bound).
    let (mut lo, mut hi) = (0.0, gamma / 2.0 + 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if shoot(mid).0 < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    shoot(0.5 * (lo + hi)).1
}

/// The bending length (m) whose heavy elastica of overhang `l` hangs at `theta` (radians): Gamma found by
/// bisection on log Gamma (the chord angle grows with Gamma).
pub fn elastica_bending_length(theta: f64, l: f64) -> f64 {
    let (mut lo, mut hi) = (-12.0f64, 12.0f64);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if elastica_angle(mid.exp()) < theta {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    l / (0.5 * (lo + hi)).exp().cbrt()
}

/// The bending length c = (B / (rho g))^(1/3) of the first cloth, m, when its material gives B and rho.
pub fn material_bending_length(sim: &Simulation) -> Option<f64> {
    let m = &sim.scene.cloths.first()?.material;
    match (m.bending, m.mass) {
        (Given::Physical(b), Given::Physical(rho)) if b > 0.0 && rho > 0.0 => {
            Some((b / (rho * sim.scene.gravity.length())).cbrt())
        }
        _ => None,
    }
}

/// The readings of `measure` on the simulation's current state (empty when the scene has nothing to
/// measure: no pinned or no free nodes for the cantilever, no cylinder for the drape test).
pub fn read(measure: Measure, sim: &Simulation) -> Vec<Reading> {
    match measure {
        Measure::Cantilever => cantilever(sim),
        Measure::Drape => drape(sim),
    }
}

fn cantilever(sim: &Simulation) -> Vec<Reading> {
    let (x, rest, inv_mass) = (&sim.state.x, &sim.rest, &sim.cloth.inv_mass);
    let down = sim.scene.gravity.normalize_or(DVec3::NEG_Y);
    let level = |v: DVec3| v - v.dot(down) * down;
    let mean = |nodes: &mut dyn Iterator<Item = usize>, of: &[DVec3]| {
        let (sum, n) = nodes.fold((DVec3::ZERO, 0usize), |(s, n), i| (s + of[i], n + 1));
        (n > 0).then(|| sum / n as f64)
    };
    let pinned = |i: &usize| inv_mass[*i] == 0.0;
    let all = 0..x.len();
    let (Some(clamp), Some(free)) =
        (mean(&mut all.clone().filter(pinned), rest), mean(&mut all.clone().filter(|i| !pinned(i)), rest))
    else {
        return Vec::new();
    };
    let u = level(free - clamp).normalize_or_zero();
    if u == DVec3::ZERO {
        return Vec::new();
    }
    let s = |i: usize| rest[i].dot(u);
    let root_s = all.clone().filter(pinned).map(s).fold(f64::NEG_INFINITY, f64::max);
    let tip_s = all.clone().map(s).fold(f64::NEG_INFINITY, f64::max);
    let l = tip_s - root_s;
    let tol = 1e-6 * l.max(1e-9);
    let (Some(root), Some(tip)) = (
        mean(&mut all.clone().filter(|i| pinned(i) && s(*i) >= root_s - tol), x),
        mean(&mut all.clone().filter(|&i| s(i) >= tip_s - tol), x),
    ) else {
        return Vec::new();
    };
    let d = tip - root;
    let theta = d.dot(down).atan2(level(d).length());
    let c = material_bending_length(sim);
    vec![
        Reading {
            quantity: Quantity::ChordAngle,
            value: theta.to_degrees(),
            expected: c.map(|c| elastica_angle((l / c).powi(3)).to_degrees()),
        },
        Reading { quantity: Quantity::BendingLength, value: elastica_bending_length(theta, l), expected: c },
    ]
}

fn drape(sim: &Simulation) -> Vec<Reading> {
    let t = sim.time();
    let Some((axis, radius, centre)) = sim.scene.colliders.iter().find_map(|c| match c.shape {
        Shape::Cylinder { axis, radius, .. } => {
            let pose = c.track.pose_at(t);
            Some((pose.rotation * axis, radius, pose.center))
        }
        _ => None,
    }) else {
        return Vec::new();
    };
    let e1 = axis.any_orthonormal_vector();
    let e2 = axis.cross(e1);
    let flat: Vec<DVec2> =
        sim.state.x.iter().map(|&p| DVec2::new((p - centre).dot(e1), (p - centre).dot(e2))).collect();
    let area = |a: DVec3, b: DVec3, c: DVec3| 0.5 * (b - a).cross(c - a).length();
    let specimen: f64 = sim
        .cloth
        .triangles
        .iter()
        .map(|t| area(sim.rest[t[0] as usize], sim.rest[t[1] as usize], sim.rest[t[2] as usize]))
        .sum();
    let shadow = Shadow::cast(&flat, &sim.cloth.triangles);
    let support = std::f64::consts::PI * radius * radius;
    vec![
        Reading {
            quantity: Quantity::DrapeCoefficient,
            value: (shadow.area - support) / (specimen - support),
            expected: None,
        },
        Reading { quantity: Quantity::Folds, value: shadow.folds() as f64, expected: None },
    ]
}

/// The shadow of a triangle mesh projected to 2D, on a square raster centred on the origin.
struct Shadow {
    /// Covered pixels, row by row.
    covered: Vec<bool>,
    /// Half the raster's side, m.
    half: f64,
    /// Covered area, m^2.
    area: f64,
}

impl Shadow {
    fn cast(p: &[DVec2], triangles: &[[u32; 3]]) -> Shadow {
        let half = 1.001 * p.iter().map(|q| q.x.abs().max(q.y.abs())).fold(1e-9, f64::max);
        let n = RASTER;
        let px = 2.0 * half / n as f64;
        let mut covered = vec![false; n * n];
        let cell = |v: f64| (((v + half) / px).floor().max(0.0) as usize).min(n - 1);
        for t in triangles {
            let [a, b, c] = t.map(|i| p[i as usize]);
            let twice = (b - a).perp_dot(c - a);
            if twice == 0.0 {
                continue;
            }
            let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
            for j in cell(lo.y)..=cell(hi.y) {
                for i in cell(lo.x)..=cell(hi.x) {
                    let q = DVec2::new(-half + (i as f64 + 0.5) * px, -half + (j as f64 + 0.5) * px);
                    // Barycentric signs, for either orientation.
                    let (w0, w1, w2) = ((b - q).perp_dot(c - q), (c - q).perp_dot(a - q), (a - q).perp_dot(b - q));
                    let inside = if twice > 0.0 {
                        w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0
                    } else {
                        w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0
                    };
                    covered[j * n + i] |= inside;
                }
            }
        }
        let area = covered.iter().filter(|&&c| c).count() as f64 * px * px;
        Shadow { covered, half, area }
    }

    /// The outline's lobes (see the module docs).
    fn folds(&self) -> usize {
        const BINS: usize = 360;
        let n = RASTER;
        let px = 2.0 * self.half / n as f64;
        let mut r = [0.0f64; BINS];
        for j in 0..n {
            for i in 0..n {
                if self.covered[j * n + i] {
                    let q = DVec2::new(-self.half + (i as f64 + 0.5) * px, -self.half + (j as f64 + 0.5) * px);
                    let bin = ((q.y.atan2(q.x) / std::f64::consts::TAU + 1.0) * BINS as f64) as usize % BINS;
                    r[bin] = r[bin].max(q.length());
                }
            }
        }
        let smooth: Vec<f64> =
            (0..BINS).map(|k| (0..9).map(|d| r[(k + BINS + d - 4) % BINS]).sum::<f64>() / 9.0).collect();
        let (lo, hi) = smooth.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
        let mean = smooth.iter().sum::<f64>() / BINS as f64;
        let amplitude = 0.5 * (hi - lo);
        if amplitude < 2.0 * px {
            return 0;
        }
        let (up, down) = (mean + 0.3 * amplitude, mean - 0.3 * amplitude);
        let start = (0..BINS).min_by(|&a, &b| smooth[a].total_cmp(&smooth[b])).unwrap_or(0);
        let (mut above, mut count) = (false, 0);
        for k in 0..BINS {
            let v = smooth[(start + k) % BINS];
            if !above && v > up {
                above = true;
                count += 1;
            } else if above && v < down {
                above = false;
            }
        }
        count
    }
}

/// One line for the 3D view: each reading, with the expected value beside it where there is one.
pub fn label(measure: Measure, readings: &[Reading]) -> String {
    if readings.is_empty() {
        return format!("{}: nothing to measure", measure.name());
    }
    let parts: Vec<String> = readings
        .iter()
        .map(|r| match r.quantity {
            Quantity::ChordAngle => format!(
                "chord {:.1} deg{}",
                r.value,
                r.expected.map_or(String::new(), |e| format!(" (elastica: {e:.1})"))
            ),
            Quantity::BendingLength => format!(
                "bending length {:.1} mm{}",
                1e3 * r.value,
                r.expected.map_or(String::new(), |e| format!(" (material: {:.1})", 1e3 * e))
            ),
            Quantity::DrapeCoefficient => format!("DC {:.2}", r.value),
            Quantity::Folds => format!("{} folds", r.value),
        })
        .collect();
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f(41.5 degrees) = 1/2 to 2 %, the Shirley tester's index line; the elastica gives 41.5 degrees at
    /// l = 2c (Gamma = 8, the issue's 0.641 L tip drop), small deflections rho g l^4 / (8 B), and inverts.
    #[test]
    fn peirce_and_the_heavy_elastica_agree_at_41_5_degrees() {
        assert!((peirce_f(41.5f64.to_radians()) / 0.5 - 1.0).abs() < 0.02, "{}", peirce_f(41.5f64.to_radians()));
        assert!((elastica_angle(8.0).to_degrees() - 41.5).abs() < 0.1, "{}", elastica_angle(8.0).to_degrees());
        // Small deflection: tip drop rho g l^4 / (8 B) = Gamma l / 8; the chord's angle about that over l.
        let small = elastica_angle(0.08);
        assert!((small / 0.01 - 1.0).abs() < 0.01, "{small}");
        assert!((elastica_bending_length(41.5f64.to_radians(), 0.04) / 0.02 - 1.0).abs() < 0.01);
        for deg in [5.0f64, 20.0, 60.0, 80.0] {
            let th = deg.to_radians();
            assert!((peirce_angle(peirce_f(th), 1.0) - th).abs() < 1e-9, "{deg}");
        }
    }

    /// A flat disc's shadow is its own area (to the raster's pixel), and a star of k lobes has k folds.
    #[test]
    fn shadow_area_and_folds_of_known_outlines() {
        let mesh = crate::mesh::Mesh::disc(0.15, 20);
        let flat: Vec<DVec2> = mesh.vertices.iter().map(|v| DVec2::new(v.x, v.z)).collect();
        let shadow = Shadow::cast(&flat, &mesh.triangles);
        let polygon = 0.5 * 120.0 * 0.15f64.powi(2) * (std::f64::consts::TAU / 120.0).sin();
        assert!((shadow.area / polygon - 1.0).abs() < 0.01, "{} against {polygon}", shadow.area);
        assert_eq!(shadow.folds(), 0, "a circle has no lobes");
        for k in [4usize, 6, 9] {
            // The disc's rim pushed out and in k times around: r = r0 (1 + 0.2 cos(k phi)).
            let star: Vec<DVec2> = flat
                .iter()
                .map(|q| {
                    let phi = q.y.atan2(q.x);
                    *q * (1.0 + 0.2 * (k as f64 * phi).cos() * (q.length() / 0.15))
                })
                .collect();
            assert_eq!(Shadow::cast(&star, &mesh.triangles).folds(), k, "{k} lobes");
        }
    }
}
