//! The spring kernel: the force law of [`crate::forces::spring`] over runs of springs held as component
//! arrays, the one SIMD body that every spring sweep (the lattice's and the general one) runs.
//!
//! ```text
//! per lane t:  d = x_a - x_b,  w = v_a - v_b,  l^2 = d . d,  l = sqrt(l^2),  inv = l (1 / l^2)    (1/m)
//!              c = -( k (l - l0) + d_s ((w . d) inv) ) inv                                      (N/m)
//!              F_a = c d   (N; F_b = -F_a),   zero where l^2 <= MIN_POSITIVE or l0 is NaN (no spring)
//! ```
//!
//! The same IEEE operations in the same order as [`crate::forces::spring::spring_force`], so every lane has
//! that function's bits. The body is written once ([`spring_lane`]), generic over the float type ([`Real`]:
//! f64, or f32 for `precision = "f32"`) and branch-free. The lattice runs it over runs of slots
//! ([`spring_lanes`]: plain loops the compiler vectorises, compiled for AVX when the processor has it and for
//! the x86-64 baseline or any other CPU otherwise); the general sweep runs it on two springs of a node at
//! a time, which the compiler packs into SSE2 lanes. The tests run every form on every machine and compare
//! them with the scalar law bit for bit.

/// The float type the spring pass computes in: `f64`, or `f32` (twice the SIMD lanes).
pub trait Real:
    Copy
    + Send
    + Sync
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// The smallest positive normal number.
    const MIN_POSITIVE: Self;
    /// Square root (IEEE, correctly rounded).
    fn sqrt(self) -> Self;
    /// Nearest value of `x`.
    fn of(x: f64) -> Self;
    /// As f64 (exact).
    fn wide(self) -> f64;
    /// `self` when `keep`, else +0 (a bit mask: no branch).
    fn keep(self, keep: bool) -> Self;
    /// True for NaN.
    fn is_nan(self) -> bool;
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    const MIN_POSITIVE: f64 = f64::MIN_POSITIVE;
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn of(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        self
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn keep(self, keep: bool) -> f64 {
        f64::from_bits(self.to_bits() & (keep as u64).wrapping_neg())
    }
}

impl Real for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    const MIN_POSITIVE: f32 = f32::MIN_POSITIVE;
    #[inline(always)]
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn of(x: f64) -> f32 {
        x as f32
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    #[inline(always)]
    fn keep(self, keep: bool) -> f32 {
        f32::from_bits(self.to_bits() & (keep as u32).wrapping_neg())
    }
}

/// The force on the first node of each spring of a run (N): `xa`, `va` and `xb`, `vb` the positions (m) and
/// velocities (m/s) of the first and second nodes, component by component; `k` (N/m) and `l0` (m, NaN for
/// no spring) per lane, `d` the damping (N s/m); the forces into `f`. Compiled for AVX when the processor
/// has it (four f64 or eight f32 lanes), for the baseline otherwise: the same bits either way.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn spring_lanes<T: Real>(
    xa: [&[T]; 3],
    va: [&[T]; 3],
    xb: [&[T]; 3],
    vb: [&[T]; 3],
    k: &[T],
    l0: &[T],
    d: T,
    f: [&mut [T]; 3],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the processor has AVX.
        return unsafe { spring_lanes_avx(xa, va, xb, vb, k, l0, d, f) };
    }
    spring_lanes_plain(xa, va, xb, vb, k, l0, d, f)
}

/// [`spring_lanes_plain`] compiled with AVX: the same IEEE operations four lanes at a time, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn spring_lanes_avx<T: Real>(
    xa: [&[T]; 3],
    va: [&[T]; 3],
    xb: [&[T]; 3],
    vb: [&[T]; 3],
    k: &[T],
    l0: &[T],
    d: T,
    f: [&mut [T]; 3],
) {
    spring_lanes_plain(xa, va, xb, vb, k, l0, d, f)
}

/// The kernel's one body, for the baseline of the target (what every CPU runs when it has no AVX).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn spring_lanes_plain<T: Real>(
    xa: [&[T]; 3],
    va: [&[T]; 3],
    xb: [&[T]; 3],
    vb: [&[T]; 3],
    k: &[T],
    l0: &[T],
    d: T,
    f: [&mut [T]; 3],
) {
    let len = k.len();
    let [fx, fy, fz] = f;
    let (fx, fy, fz) = (&mut fx[..len], &mut fy[..len], &mut fz[..len]);
    let (l0, [xa0, xa1, xa2], [va0, va1, va2]) = (&l0[..len], xa.map(|s| &s[..len]), va.map(|s| &s[..len]));
    let ([xb0, xb1, xb2], [vb0, vb1, vb2]) = (xb.map(|s| &s[..len]), vb.map(|s| &s[..len]));
    for t in 0..len {
        let delta = [xa0[t] - xb0[t], xa1[t] - xb1[t], xa2[t] - xb2[t]];
        let w = [va0[t] - vb0[t], va1[t] - vb1[t], va2[t] - vb2[t]];
        [fx[t], fy[t], fz[t]] = spring_lane(delta, w, k[t], l0[t], d);
    }
}

/// The kernel's body for one lane: the force on the first node (N) from `delta = x_a - x_b` (m),
/// `w = v_a - v_b` (m/s), stiffness `k` (N/m), rest length `l0` (m; NaN for no spring) and damping `d`
/// (N s/m). Branch-free, so that a loop over lanes vectorises and independent lanes overlap.
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn spring_lane<T: Real>(delta: [T; 3], w: [T; 3], k: T, l0: T, d: T) -> [T; 3] {
    let [dx, dy, dz] = delta;
    let [wx, wy, wz] = w;
    let l2 = dx * dx + dy * dy + dz * dz;
    let l = l2.sqrt();
    let inv = l * (T::ONE / l2);
    let c = -(k * (l - l0) + d * ((wx * dx + wy * dy + wz * dz) * inv)) * inv;
    // As spring_force: zero when l^2 <= MIN_POSITIVE (not when it is NaN); zero for an empty slot.
    // A bit mask rather than a branch, so that the compiler keeps every load unconditional.
    let keep = !(l2 <= T::MIN_POSITIVE) & !l0.is_nan();
    [(c * dx).keep(keep), (c * dy).keep(keep), (c * dz).keep(keep)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forces::spring::spring_force;
    use glam::DVec3;

    /// One spring: both ends' positions and velocities, stiffness and rest length.
    type Lane = (DVec3, DVec3, DVec3, DVec3, f64, f64);

    /// Springs of every sort: stretched, compressed, damped, zero-length, tiny, huge, NaN, and empty lanes.
    fn lanes() -> Vec<Lane> {
        let mut out = Vec::new();
        for i in 0..67 {
            let t = i as f64;
            let xa = DVec3::new((t * 0.37).sin(), (t * 1.3).cos(), 0.2 * t);
            let xb = xa + DVec3::new(0.1 * (t * 0.7).cos(), -0.3, 0.05 * t.sin()) * (1.0 + t);
            let (va, vb) = (DVec3::new(t.cos(), 0.5, -t.sin()), DVec3::new(0.1, -t.sin(), 0.3));
            out.push((xa, xb, va, vb, 100.0 + 10.0 * t, 0.2 + 0.01 * t));
        }
        out.push((DVec3::ONE, DVec3::ONE, DVec3::X, DVec3::ZERO, 10.0, 1.0)); // zero length
        out.push((DVec3::ZERO, DVec3::splat(1e-160), DVec3::X, DVec3::ZERO, 10.0, 1.0)); // l^2 subnormal
        out.push((DVec3::ZERO, DVec3::splat(1e150), DVec3::ZERO, DVec3::ONE, 10.0, 1.0)); // huge
        out.push((DVec3::new(f64::NAN, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO, DVec3::ZERO, 10.0, 1.0)); // NaN
        out
    }

    /// Runs a kernel body on the lanes; returns the forces.
    fn run(
        body: impl Fn([&[f64]; 3], [&[f64]; 3], [&[f64]; 3], [&[f64]; 3], &[f64], &[f64], [&mut [f64]; 3]),
    ) -> Vec<DVec3> {
        let l = lanes();
        let comp = |f: &dyn Fn(&Lane) -> DVec3| -> [Vec<f64>; 3] {
            [l.iter().map(|s| f(s).x).collect(), l.iter().map(|s| f(s).y).collect(), l.iter().map(|s| f(s).z).collect()]
        };
        let (xa, xb, va, vb) = (comp(&|s| s.0), comp(&|s| s.1), comp(&|s| s.2), comp(&|s| s.3));
        let k: Vec<f64> = l.iter().map(|s| s.4).collect();
        let l0: Vec<f64> = l.iter().map(|s| s.5).collect();
        let mut f = [vec![0.0; l.len()], vec![0.0; l.len()], vec![0.0; l.len()]];
        let [fx, fy, fz] = &mut f;
        fn s(c: &[Vec<f64>; 3]) -> [&[f64]; 3] {
            [&c[0][..], &c[1][..], &c[2][..]]
        }
        body(s(&xa), s(&va), s(&xb), s(&vb), &k, &l0, [fx, fy, fz]);
        (0..l.len()).map(|t| DVec3::new(f[0][t], f[1][t], f[2][t])).collect()
    }

    fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
        v.iter().map(|p| p.to_array().map(|c| if c.is_nan() { f64::NAN.to_bits() } else { c.to_bits() })).collect()
    }

    #[test]
    fn every_body_of_the_kernel_has_the_bits_of_the_scalar_law() {
        let d = 0.7;
        let scalar: Vec<DVec3> = lanes().iter().map(|s| spring_force(s.0, s.1, s.2, s.3, s.4, s.5, d)).collect();
        // The baseline body: what a CPU without AVX runs (and what every non-x86 CPU runs).
        let plain = run(|xa, va, xb, vb, k, l0, f| spring_lanes_plain(xa, va, xb, vb, k, l0, d, f));
        assert_eq!(bits(&plain), bits(&scalar), "baseline body vs spring_force");
        // The dispatcher, which takes AVX where the processor has it.
        let best = run(|xa, va, xb, vb, k, l0, f| spring_lanes(xa, va, xb, vb, k, l0, d, f));
        assert_eq!(bits(&best), bits(&scalar), "dispatched body vs spring_force");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the processor has AVX.
            let avx = run(|xa, va, xb, vb, k, l0, f| unsafe { spring_lanes_avx(xa, va, xb, vb, k, l0, d, f) });
            assert_eq!(bits(&avx), bits(&scalar), "AVX body vs spring_force");
        }
        assert!(scalar.iter().any(|f| f.is_nan()) && scalar.contains(&DVec3::ZERO));
    }

    #[test]
    fn an_empty_lane_gives_no_force() {
        let one = [&[1.0][..], &[0.0][..], &[0.0][..]];
        let zero = [&[0.0][..], &[0.0][..], &[0.0][..]];
        let mut f = [vec![9.0], vec![9.0], vec![9.0]];
        let [fx, fy, fz] = &mut f;
        spring_lanes_plain(one, zero, zero, zero, &[100.0], &[f64::NAN], 1.0, [fx, fy, fz]);
        assert_eq!(f, [vec![0.0], vec![0.0], vec![0.0]]);
    }
}
