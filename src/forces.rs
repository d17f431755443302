//! The force laws, each with its formula, and the energies that go with them.
//!
//! ```text
//! gravity   F_i = m_i g                                                   g in m/s^2
//! spring    F_a = -( k (l - l0) + d ((v_a - v_b) . u) ) u,  F_b = -F_a     u = (x_a - x_b) / l, l = |x_a - x_b|
//!                                                                         k in N/m, d in N*s/m
//! wind      F_t = c_w A ((v_w - v_mean) . n) n, a third to each node      A triangle area (m^2), n unit normal,
//!                                                                         v_mean mean of its nodes' velocities,
//!                                                                         c_w friction (kg/(m^2 s))
//! air drag  F_i = -c_a (v_i - v_w)                                        c_a in N*s/m, v_w = 0 without wind
//! ```
//!
//! A zero-length spring exerts no force (its direction is undefined) and a zero-area triangle catches no
//! wind, so degenerate geometry never produces NaN.
//!
//! On a cloth whose springs form a lattice (every generated grid) the spring pass is
//! [`crate::lattice`]'s instead: the same force law, summed per node class by class. Otherwise:
//!
//! Forces are summed per node in one fixed order, ascending spring index (the order of
//! [`crate::cloth::Adjacency::springs`]), so every bit of the result is the same on one thread or many, and
//! no two threads ever add into the same node. Springs are sorted by their first node `a` (with `a < b`), so
//! one sweep over the nodes, in blocks of [`SWEEP_BLOCK`], does everything ([`sweep`]):
//!
//! ```text
//! pending[j] = m_j g                          for the nodes j ahead of the sweep, within the window
//! for each block of nodes, in order:
//!     for each node i of the block, for each spring s leaving i, ascending:
//!         F_s = force on a_s = i;   f_i = pending[i] + ... + F_s;   pending[b_s] -= F_s
//!     for each node i of the block:  f_i += wind and air drag;  the caller uses f_i (stores it, or
//!                                    integrates node i at once);  then its slot starts a node ahead
//! ```
//!
//! Every spring arriving at `i` comes from a node before it, so `pending[i]` holds `m_i g` minus all of them
//! (ascending) before the leaving ones are added: the seed's order. Each spring force is computed once, and
//! the window ([`crate::cloth::SpringLayout::window`], a bandwidth plus a block of nodes) stays in the
//! first-level cache. The spring pass is the hot loop: on x86-64 it runs two springs of a node at a time in
//! SIMD lanes (AVX encoding when the processor has it, SSE2 otherwise; the same IEEE operations, so the same
//! bits), indexing without bounds checks over the layout checked at build.
//!
//! With [`Parallel::Yes`] the nodes are cut into contiguous parts, one per thread. A part first sweeps the
//! `bandwidth` nodes before it (its *halo*), computing the springs that arrive in it from the part before.
//! Forces depend only on the state passed in, so a halo spring gets the same bits in both parts; the sweep
//! reads one state and writes another (callers that integrate double-buffer it).

use crate::cloth::{Cloth, SpringLayout, State, SWEEP_BLOCK};
use crate::lattice::{ByBlock, Deliver, EachNode};
use glam::DVec3;
use rayon::prelude::*;
use std::ops::Range;

/// Whether passes over nodes and springs run on rayon's thread pool.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parallel {
    /// One thread.
    No,
    /// Rayon's global pool.
    Yes,
}

/// Items per rayon task; small enough to balance, large enough to amortise scheduling.
const CHUNK: usize = 2048;

/// Runs `f(i, &mut out[i])` for every element, in parallel when asked. Each call writes only its own
/// element, so the result does not depend on the thread count.
#[inline]
pub fn map_into<T: Send, F: Fn(usize, &mut T) + Sync + Send>(par: Parallel, out: &mut [T], f: F) {
    match par {
        Parallel::No => out.iter_mut().enumerate().for_each(|(i, o)| f(i, o)),
        Parallel::Yes => out.par_iter_mut().with_min_len(CHUNK).enumerate().for_each(|(i, o)| f(i, o)),
    }
}

/// Wind as it blows at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WindNow {
    /// Air velocity, m/s.
    pub velocity: DVec3,
    /// Friction coefficient c_w, kg/(m^2 s).
    pub friction: f64,
    /// Whether it blows.
    pub enabled: bool,
}

impl WindNow {
    /// The air velocity seen by the cloth: zero when the wind is off.
    pub fn air_velocity(&self) -> DVec3 {
        if self.enabled {
            self.velocity
        } else {
            DVec3::ZERO
        }
    }

    /// True when the wind exerts a force on the cloth.
    pub fn blows(&self) -> bool {
        self.enabled && self.friction != 0.0
    }
}

/// The parameters of the force laws at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceParams {
    /// Gravitational acceleration, m/s^2.
    pub gravity: DVec3,
    /// Spring damping d, N*s/m, along each spring.
    pub damping: f64,
    /// Air drag c_a per node, N*s/m.
    pub air_drag: f64,
    /// The wind.
    pub wind: WindNow,
    /// The precision of the spring pass on a lattice cloth ([`crate::lattice`]).
    pub precision: Precision,
}

/// The float type spring forces are computed in. The state and its integration are always f64.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// Double precision (the default).
    #[default]
    F64,
    /// Single precision, on lattice cloths: positions rounded to f32 before the springs are computed, as
    /// Warp does; about twice as fast. Elsewhere spring forces stay f64.
    F32,
}

/// Scratch space for force evaluations: the pending forces of the sweep (a window per part) and the wind
/// force per triangle. Sized on first use, then reused: no step allocates.
#[derive(Clone, Debug, Default)]
pub struct ForceScratch {
    /// Pending forces of [`sweep`], one window per part.
    pub pending: Vec<DVec3>,
    /// Blocks and force windows of [`crate::lattice::sweep`], in double and in single precision.
    pub lattice: Vec<f64>,
    /// The same for [`Precision::F32`].
    pub lattice32: Vec<f32>,
    /// Wind force per triangle, a third of it (N).
    pub triangle: Vec<DVec3>,
}

/// Force on node a of spring s (node b gets the opposite); zero for a zero-length spring.
///
/// Computed as `F_a = c (x_a - x_b)` with `c = -(k (l - l0) + d (v_a - v_b) . (x_a - x_b) / l) / l`, where
/// `1 / l = l / l^2` so that the square root and the division do not wait for each other.
#[inline(always)]
pub fn spring_force(xa: DVec3, xb: DVec3, va: DVec3, vb: DVec3, k: f64, l0: f64, d: f64) -> DVec3 {
    let delta = xa - xb;
    let l2 = delta.dot(delta);
    // Zero when l^2 is below the smallest normal f64 (l < 1.5e-154 m): 1 / l^2 would be infinite there.
    if l2 <= f64::MIN_POSITIVE {
        return DVec3::ZERO;
    }
    let l = l2.sqrt();
    let inv = l * (1.0 / l2);
    let c = -(k * (l - l0) + d * ((va - vb).dot(delta) * inv)) * inv;
    c * delta
}

/// Wind force on one triangle (each node gets a third); zero for a zero-area triangle.
#[inline(always)]
pub fn wind_force(p: [DVec3; 3], v: [DVec3; 3], wind: &WindNow) -> DVec3 {
    if !wind.blows() {
        return DVec3::ZERO;
    }
    let cross = (p[1] - p[0]).cross(p[2] - p[0]);
    let twice_area = cross.length();
    if twice_area <= f64::MIN_POSITIVE {
        return DVec3::ZERO;
    }
    let n = cross / twice_area;
    let v_mean = (v[0] + v[1] + v[2]) / 3.0;
    wind.friction * (0.5 * twice_area) * (wind.velocity - v_mean).dot(n) * n
}

/// Per-node outputs of a sweep, split at node boundaries so that every part writes only its own nodes.
pub trait NodeOut: Send + Sized {
    /// The outputs of nodes `..mid` and `mid..`.
    fn split_at(self, mid: usize) -> (Self, Self);
}

impl<T: Send> NodeOut for &mut [T] {
    fn split_at(self, mid: usize) -> (Self, Self) {
        self.split_at_mut(mid)
    }
}

impl<A: NodeOut, B: NodeOut> NodeOut for (A, B) {
    fn split_at(self, mid: usize) -> (Self, Self) {
        let (a0, a1) = self.0.split_at(mid);
        let (b0, b1) = self.1.split_at(mid);
        ((a0, b0), (a1, b1))
    }
}

/// The smallest part worth a thread, in bandwidths: below it the halo costs more than the thread gains.
const MIN_PART_BANDWIDTHS: usize = 8;

/// Number of parts a sweep over `cloth` is cut into.
fn parts(cloth: &Cloth, par: Parallel) -> usize {
    let n = cloth.nodes();
    match par {
        Parallel::No => 1,
        Parallel::Yes => {
            let min_part = (MIN_PART_BANDWIDTHS * cloth.layout.bandwidth()).max(256);
            rayon::current_num_threads().min(n / min_part).max(1)
        }
    }
}

/// Forces pending on the nodes ahead of a sweep: a window of nodes, slot `node & mask`.
pub struct Pending<'a> {
    acc: &'a mut [DVec3],
    mask: usize,
}

impl Pending<'_> {
    /// What node `i` has gathered so far (its start value minus the springs arriving at it).
    #[inline(always)]
    pub fn get(&self, i: usize) -> DVec3 {
        self.acc[i & self.mask]
    }

    /// Subtracts a spring's force on its first node from its second node `b`.
    #[inline(always)]
    pub fn sub(&mut self, b: usize, f: DVec3) {
        self.acc[b & self.mask] -= f;
    }
}

/// The spring sweep of the module docs. For every block of nodes, `springs(block, pending, f)` must, for
/// every node `i` of the block in order, set `f[i - block.start]` to `pending.get(i)` plus the force on `i`
/// of each spring leaving `i` (ascending), and `pending.sub(b_s, ..)` each of them ([`each_spring`] does it
/// with a function of one spring). Then `node(out, k, i, f_i)` receives every node's total (`init(i)` plus
/// its springs), with `out[k]` its output (`k` counts from the start of the part `out` covers).
///
/// `springs` must depend only on the springs' data and on data the sweep does not write, so that a spring
/// computed in two parts' sweeps gets the same bits.
pub fn sweep<O, S, I, N>(cloth: &Cloth, par: Parallel, pending: &mut Vec<DVec3>, out: O, springs: S, init: I, node: N)
where
    O: NodeOut,
    S: Fn(Range<usize>, &mut Pending, &mut [DVec3]) + Sync,
    I: Fn(usize) -> DVec3 + Sync,
    N: Fn(&mut O, usize, usize, DVec3) + Sync,
{
    let n = cloth.nodes();
    assert_eq!(cloth.layout.nodes(), n, "the spring layout belongs to another cloth");
    let parts = parts(cloth, par);
    let window = cloth.layout.window();
    pending.resize(parts * window, DVec3::ZERO);
    let body = |nodes: Range<usize>, mut out: O, acc: &mut [DVec3]| {
        sweep_part(cloth, Pending { acc, mask: window - 1 }, nodes, &mut out, &springs, &init, &node)
    };
    split(0..parts, n, parts, out, &mut pending[..parts * window], window, &body);
}

/// Runs parts `p` (of `parts` over `n` nodes) on rayon, halving the range, its outputs and its scratch
/// (`per_part` items a part) each time: `body(nodes, out, scratch)` for every part. Also the lattice's.
pub(crate) fn split<T: Send, O: NodeOut, B: Fn(Range<usize>, O, &mut [T]) + Sync>(
    p: Range<usize>,
    n: usize,
    parts: usize,
    out: O,
    scratch: &mut [T],
    per_part: usize,
    body: &B,
) {
    let first = |q: usize| q * n / parts;
    if p.len() == 1 {
        return body(first(p.start)..first(p.end), out, &mut scratch[..per_part]);
    }
    let mid = p.start + p.len() / 2;
    let (o0, o1) = out.split_at(first(mid) - first(p.start));
    let (s0, s1) = scratch.split_at_mut((mid - p.start) * per_part);
    rayon::join(
        || split(p.start..mid, n, parts, o0, s0, per_part, body),
        || split(mid..p.end, n, parts, o1, s1, per_part, body),
    );
}

/// One part of [`sweep`]: its halo, then its nodes, in blocks of [`SWEEP_BLOCK`] nodes.
#[inline(always)]
fn sweep_part<O, S, I, N>(
    cloth: &Cloth,
    mut pending: Pending,
    nodes: Range<usize>,
    out: &mut O,
    springs: &S,
    init: &I,
    node: &N,
) where
    S: Fn(Range<usize>, &mut Pending, &mut [DVec3]),
    I: Fn(usize) -> DVec3,
    N: Fn(&mut O, usize, usize, DVec3),
{
    let window = pending.mask + 1;
    let mut f = [DVec3::ZERO; SWEEP_BLOCK];
    let start = nodes.start.saturating_sub(cloth.layout.bandwidth());
    // While the sweep is at a block starting at i0, the window holds nodes i0..i0 + window: a block's springs
    // reach at most bandwidth + SWEEP_BLOCK - 1 nodes past i0. Only the part's own nodes need a start value
    // (the halo's own sums are thrown away).
    for j in nodes.start..(start + window).min(nodes.end) {
        pending.acc[j & pending.mask] = init(j);
    }
    let mut i0 = start;
    while i0 < nodes.end {
        let i1 = (i0 + SWEEP_BLOCK).min(nodes.end);
        springs(i0..i1, &mut pending, &mut f[..i1 - i0]);
        for i in i0..i1 {
            if i >= nodes.start {
                node(out, i - nodes.start, i, f[i - i0]);
            }
            let next = i + window;
            if next >= nodes.start && next < nodes.end {
                pending.acc[next & pending.mask] = init(next);
            }
        }
        i0 = i1;
    }
}

/// For every node `i` of `nodes`: `f[i - nodes.start] = pending.get(i) + sum of force(s, i, b)` over the
/// springs `s = (i, b)` leaving it, each also subtracted from `b`: the one-spring-at-a-time form of
/// [`sweep`]'s `springs`.
#[inline(always)]
pub fn each_spring(
    cloth: &Cloth,
    nodes: Range<usize>,
    pending: &mut Pending,
    f: &mut [DVec3],
    force: impl Fn(usize, usize, usize) -> DVec3,
) {
    let layout = &cloth.layout;
    let (b, ..) = layout.springs();
    for (k, i) in nodes.enumerate() {
        let mut acc = pending.get(i);
        for s in layout.leaving(i) {
            let b = b[s] as usize;
            let fs = force(s, i, b);
            acc += fs;
            pending.sub(b, fs);
        }
        f[k] = acc;
    }
}

/// [`each_spring`] with the spring force ([`spring_force`], bit for bit). On x86-64 two springs of a node go
/// through SIMD lanes together (the node's own position and velocity are loaded once): the square root and
/// the division, the costly part, run packed.
#[inline(always)]
fn spring_forces(
    cloth: &Cloth,
    x: &[DVec3],
    v: &[DVec3],
    d: f64,
    nodes: Range<usize>,
    pending: &mut Pending,
    f: &mut [DVec3],
) {
    let layout = &cloth.layout;
    let n = layout.nodes();
    assert!(x.len() == n && v.len() == n && nodes.end <= n && f.len() >= nodes.len());
    assert!(pending.acc.len() == pending.mask + 1 && pending.acc.len().is_power_of_two());
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the lengths were checked above; AVX is used only when the processor has it, and SSE2 is part
    // of the x86-64 baseline.
    unsafe {
        if std::arch::is_x86_feature_detected!("avx") {
            spring_pairs_avx(layout, x, v, d, nodes, pending, f)
        } else {
            spring_pairs(layout, x, v, d, nodes, pending, f)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let (_, k, rest) = layout.springs();
        each_spring(cloth, nodes, pending, f, |s, a, b| spring_force(x[a], x[b], v[a], v[b], k[s], rest[s], d));
    }
}

/// [`spring_pairs`] compiled with AVX (three-operand encoding of the same operations).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn spring_pairs_avx(
    layout: &SpringLayout,
    x: &[DVec3],
    v: &[DVec3],
    d: f64,
    nodes: Range<usize>,
    pending: &mut Pending,
    f: &mut [DVec3],
) {
    spring_pairs(layout, x, v, d, nodes, pending, f)
}

/// The SIMD lanes of [`spring_forces`]. A node with an odd number of springs computes its last one in both
/// lanes and uses one.
///
/// # Safety
/// `x` and `v` have `layout.nodes()` entries, `nodes.end <= layout.nodes()`, `f` has `nodes.len()` entries
/// and the window of `pending` has `mask + 1` (a power of two) entries; the layout's own invariants
/// ([`SpringLayout::raw`]) do the rest.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn spring_pairs(
    layout: &SpringLayout,
    x: &[DVec3],
    v: &[DVec3],
    d: f64,
    nodes: Range<usize>,
    pending: &mut Pending,
    f: &mut [DVec3],
) {
    use std::arch::x86_64::*;
    type V3 = (__m128d, __m128d, __m128d);
    let (from, b, k, rest) = layout.raw();
    let (from, b, k, rest) = (from.as_ptr(), b.as_ptr(), k.as_ptr(), rest.as_ptr());
    let (x, v, acc) = (x.as_ptr(), v.as_ptr(), pending.acc.as_mut_ptr());
    let mask = pending.mask;
    let (one, min_l, d2, sign) = (_mm_set1_pd(1.0), _mm_set1_pd(f64::MIN_POSITIVE), _mm_set1_pd(d), _mm_set1_pd(-0.0));
    let splat = |q: DVec3| (_mm_set1_pd(q.x), _mm_set1_pd(q.y), _mm_set1_pd(q.z));
    // Lanes (p0, p1) of each component.
    let lanes = |p0: &DVec3, p1: &DVec3| {
        let (xy0, xy1) = (_mm_set_pd(p0.y, p0.x), _mm_set_pd(p1.y, p1.x));
        (_mm_unpacklo_pd(xy0, xy1), _mm_unpackhi_pd(xy0, xy1), _mm_set_pd(p1.z, p0.z))
    };
    let sub = |p: V3, q: V3| (_mm_sub_pd(p.0, q.0), _mm_sub_pd(p.1, q.1), _mm_sub_pd(p.2, q.2));
    let dot = |p: V3, q: V3| _mm_add_pd(_mm_add_pd(_mm_mul_pd(p.0, q.0), _mm_mul_pd(p.1, q.1)), _mm_mul_pd(p.2, q.2));
    let hi = |m: __m128d| _mm_cvtsd_f64(_mm_unpackhi_pd(m, m));
    for (j, i) in nodes.enumerate() {
        let mut fi = *acc.add(i & mask);
        let (xa, va) = (splat(*x.add(i)), splat(*v.add(i)));
        let (mut s, end) = (*from.add(i) as usize, *from.add(i + 1) as usize);
        while s < end {
            let t = if s + 1 < end { s + 1 } else { s };
            let (b0, b1) = (*b.add(s) as usize, *b.add(t) as usize);
            let delta = sub(xa, lanes(&*x.add(b0), &*x.add(b1)));
            let w = sub(va, lanes(&*v.add(b0), &*v.add(b1)));
            let l2 = dot(delta, delta);
            let l = _mm_sqrt_pd(l2);
            let inv = _mm_mul_pd(l, _mm_div_pd(one, l2));
            let stretch = _mm_sub_pd(l, _mm_set_pd(*rest.add(t), *rest.add(s)));
            let along = _mm_mul_pd(d2, _mm_mul_pd(dot(w, delta), inv));
            let scale = _mm_add_pd(_mm_mul_pd(_mm_set_pd(*k.add(t), *k.add(s)), stretch), along);
            let c = _mm_mul_pd(_mm_xor_pd(scale, sign), inv);
            // Zero where l^2 <= MIN_POSITIVE (not where it is NaN), as in spring_force.
            let keep = _mm_cmpnle_pd(l2, min_l);
            let fl = |q: __m128d| _mm_and_pd(_mm_mul_pd(c, q), keep);
            let (fx, fy, fz) = (fl(delta.0), fl(delta.1), fl(delta.2));
            let (xy0, xy1) = (_mm_unpacklo_pd(fx, fy), _mm_unpackhi_pd(fx, fy));
            let f0 = DVec3::new(_mm_cvtsd_f64(xy0), hi(xy0), _mm_cvtsd_f64(fz));
            fi += f0;
            *acc.add(b0 & mask) -= f0;
            if t != s {
                let f1 = DVec3::new(_mm_cvtsd_f64(xy1), hi(xy1), hi(fz));
                fi += f1;
                *acc.add(b1 & mask) -= f1;
            }
            s += 2;
        }
        *f.get_unchecked_mut(j) = fi;
    }
}

/// Wind (per triangle) and air drag, added to the spring and gravity forces of each node.
pub struct External<'a> {
    cloth: &'a Cloth,
    v: &'a [DVec3],
    triangle: Option<&'a [DVec3]>,
    air: DVec3,
    drag: f64,
}

impl<'a> External<'a> {
    /// Computes the wind force of every triangle (a third of it per node) when the wind blows.
    pub fn new(
        cloth: &'a Cloth,
        p: &ForceParams,
        x: &[DVec3],
        v: &'a [DVec3],
        triangle: &'a mut Vec<DVec3>,
        par: Parallel,
    ) -> Self {
        let wind_on = p.wind.blows();
        if wind_on {
            triangle.resize(cloth.triangles.len(), DVec3::ZERO);
            map_into(par, triangle, |t, f| {
                let tri = cloth.triangles[t];
                let pos = tri.map(|i| x[i as usize]);
                let vel = tri.map(|i| v[i as usize]);
                *f = wind_force(pos, vel, &p.wind) / 3.0;
            });
        }
        External { cloth, v, triangle: wind_on.then_some(&triangle[..]), air: p.wind.air_velocity(), drag: p.air_drag }
    }

    /// `f` plus the wind on node `i`'s triangles and its air drag.
    #[inline(always)]
    pub fn add(&self, i: usize, f: DVec3) -> DVec3 {
        let f = self.add_wind(i, f);
        if self.drag != 0.0 {
            f - self.drag * (self.v[i] - self.air)
        } else {
            f
        }
    }

    /// True when the wind blows on the triangles.
    #[inline(always)]
    pub fn blows(&self) -> bool {
        self.triangle.is_some()
    }

    /// `f` plus the wind on node `i`'s triangles, in their order.
    #[inline(always)]
    pub fn add_wind(&self, i: usize, mut f: DVec3) -> DVec3 {
        if let Some(tri_f) = self.triangle {
            for &t in self.cloth.adjacency.triangles.of(i) {
                f += tri_f[t as usize];
            }
        }
        f
    }

    /// The air drag coefficient c_a (N s/m) and the air velocity (m/s): node i gets `-c_a (v_i - air)`.
    #[inline(always)]
    pub fn drag(&self) -> (f64, DVec3) {
        (self.drag, self.air)
    }
}

/// Runs the force sweep on `(x, v)` and calls `node(out, k, i, f_i)` with the total force on every node (N),
/// in node order within each part. Pinned nodes get their force too; integrators ignore it.
#[allow(clippy::too_many_arguments)]
pub fn forces_with<O, N>(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    par: Parallel,
    out: O,
    node: N,
) where
    O: NodeOut,
    N: Fn(&mut O, usize, usize, DVec3) + Sync,
{
    forces_delivered(cloth, p, x, v, scratch, par, out, EachNode(node))
}

/// [`forces_with`] a block of nodes at a time: `block(out, k0, i0, [f_x, f_y, f_z])` gets the totals of
/// nodes `i0..` (outputs from `out[k0]`), so that an integrator's update is one tight loop. The blocks are
/// consecutive runs of nodes (a single node on cloths without a lattice); the bits are those of
/// [`forces_with`].
#[allow(clippy::too_many_arguments)]
pub fn forces_by_block<O, B>(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    par: Parallel,
    out: O,
    block: B,
) where
    O: NodeOut,
    B: Fn(&mut O, usize, usize, [&[f64]; 3]) + Sync,
{
    forces_delivered(cloth, p, x, v, scratch, par, out, ByBlock(block))
}

/// The force sweep, handing its totals to `deliver`.
#[allow(clippy::too_many_arguments)]
fn forces_delivered<O: NodeOut, D: Deliver<O>>(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    par: Parallel,
    out: O,
    deliver: D,
) {
    let n = cloth.nodes();
    assert!(x.len() == n && v.len() == n, "state of {} / {} nodes for a cloth of {n}", x.len(), v.len());
    let ForceScratch { pending, lattice, lattice32, triangle } = scratch;
    let ext = External::new(cloth, p, x, v, triangle, par);
    let (d, g, mass) = (p.damping, p.gravity, &cloth.mass[..]);
    if let Some(lat) = &cloth.lattice {
        return match p.precision {
            Precision::F64 => crate::lattice::sweep(lat, x, v, d, par, lattice, mass, g, &ext, out, deliver),
            Precision::F32 => crate::lattice::sweep(lat, x, v, d, par, lattice32, mass, g, &ext, out, deliver),
        };
    }
    sweep(
        cloth,
        par,
        pending,
        out,
        |nodes, pending, f| spring_forces(cloth, x, v, d, nodes, pending, f),
        |i| mass[i] * g,
        |out, k, i, f| {
            let f = ext.add(i, f);
            deliver.deliver(out, k, i, [&[f.x], &[f.y], &[f.z]])
        },
    );
}

/// Total force on every node into `out` (N). Pinned nodes get their force too; integrators ignore it.
pub fn total_forces(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    out: &mut [DVec3],
    par: Parallel,
) {
    forces_with(cloth, p, x, v, scratch, par, out, |out, k, _, f| out[k] = f);
}

/// Gravity, wind and air drag only, without springs (for schemes that treat springs as constraints), N.
pub fn external_forces(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    out: &mut [DVec3],
    par: Parallel,
) {
    let ext = External::new(cloth, p, x, v, &mut scratch.triangle, par);
    map_into(par, out, |i, f| *f = ext.add(i, cloth.mass[i] * p.gravity));
}

/// The energies of a state, J. Gravitational energy is measured from height 0 along -g.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// Sum of m v^2 / 2 over all nodes.
    pub kinetic: f64,
    /// Sum of -m g . x over all nodes.
    pub gravitational: f64,
    /// Sum of k (l - l0)^2 / 2 over all springs.
    pub elastic: f64,
}

impl Energy {
    /// Kinetic + gravitational + elastic.
    pub fn total(&self) -> f64 {
        self.kinetic + self.gravitational + self.elastic
    }

    /// Kinetic and gravitational energy, J, summed in fixed chunks (the same bits on any number of threads).
    fn of_nodes(cloth: &Cloth, state: &State, g: DVec3) -> (f64, f64) {
        let (x, v, m) = (&state.x, &state.v, &cloth.mass);
        let nodes = chunked(cloth.nodes(), |r| {
            r.fold((0.0, 0.0), |(k, p), i| (k + 0.5 * m[i] * v[i].length_squared(), p - m[i] * g.dot(x[i])))
        });
        nodes.into_iter().fold((0.0, 0.0), |(k, p), (dk, dp)| (k + dk, p + dp))
    }

    /// Energies of `state` under gravity `g`, summed in fixed chunks (the same bits on any number of threads).
    pub fn of(cloth: &Cloth, state: &State, g: DVec3) -> Energy {
        let x = &state.x;
        let (kinetic, gravitational) = Energy::of_nodes(cloth, state, g);
        if let Some(lat) = &cloth.lattice {
            return Energy { kinetic, gravitational, elastic: lat.elastic_energy(x) };
        }
        let s = &cloth.springs;
        let elastic = chunked(s.len(), |r| {
            r.fold(0.0, |e, i| {
                let l = x[s.a[i] as usize].distance(x[s.b[i] as usize]);
                e + 0.5 * s.stiffness[i] * (l - s.rest[i]).powi(2)
            })
        });
        Energy { kinetic, gravitational, elastic: elastic.into_iter().fold(0.0, |e, d| e + d) }
    }
}

/// Items per chunk of [`chunked`].
const SUM_CHUNK: usize = 8192;

/// `f` over `0..n` in fixed chunks of [`SUM_CHUNK`], on rayon's pool when there are many: the results in
/// chunk order, so combining them in order gives the same bits on any number of threads. Each call
/// allocates one small vector (a per-frame metric, not a per-step pass).
fn chunked<T: Send>(n: usize, f: impl Fn(Range<usize>) -> T + Sync) -> Vec<T> {
    let chunk = |c: usize| f(c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n));
    let count = n.div_ceil(SUM_CHUNK);
    if count > 4 {
        (0..count).into_par_iter().map(chunk).collect()
    } else {
        (0..count).map(chunk).collect()
    }
}

/// Largest strain (l - l0) / l0 over all springs with a non-zero rest length, and the largest stretch ratio
/// l / l0 (used for divergence checks).
pub fn max_strain(cloth: &Cloth, x: &[DVec3]) -> f64 {
    if let Some(r2) = cloth.lattice.as_ref().and_then(|l| l.max_stretch2(x, false)) {
        return if r2.is_nan() { f64::NAN } else { (r2.sqrt() - 1.0).max(0.0) };
    }
    let s = &cloth.springs;
    // NaN must win, so a diverged state is never reported as unstrained.
    let worse = |worst: f64, strain: f64| if strain.is_nan() || strain > worst { strain } else { worst };
    // The largest (l / l0)^2 first (no square root per spring), then strain = sqrt of it - 1.
    let parts = chunked(s.len(), |r| {
        r.fold(0.0f64, |worst, i| {
            let l0 = s.rest[i];
            if l0 > 0.0 && !worst.is_nan() {
                worse(worst, x[s.a[i] as usize].distance_squared(x[s.b[i] as usize]) / (l0 * l0))
            } else {
                worst
            }
        })
    });
    let ratio2 = parts.into_iter().fold(0.0, worse);
    if ratio2.is_nan() {
        f64::NAN
    } else {
        (ratio2.sqrt() - 1.0).max(0.0)
    }
}

/// The energies and the largest structural strain of a state together (one pass over the springs on a
/// lattice): `(Energy::of(..), max_structural_strain(..))`, to rounding.
pub fn energy_and_strain(cloth: &Cloth, state: &State, g: DVec3, par: Parallel) -> (Energy, f64) {
    if let Some(lat) = cloth.lattice.as_ref().filter(|l| l.kinds_are_pure()) {
        // The springs' pass and the nodes' sums are independent: side by side on rayon when parallel.
        let springs = || lat.elastic_and_stretch2(&state.x).expect("pure kinds");
        let nodes = || Energy::of_nodes(cloth, state, g);
        let ((elastic, r2), (kinetic, gravitational)) = match par {
            Parallel::Yes => rayon::join(springs, nodes),
            Parallel::No => (springs(), nodes()),
        };
        let strain = if r2.is_nan() { f64::NAN } else { (r2.sqrt() - 1.0).max(0.0) };
        return (Energy { kinetic, gravitational, elastic }, strain);
    }
    (Energy::of(cloth, state, g), max_structural_strain(cloth, &state.x, par))
}

/// Largest strain (l - l0) / l0 of the structural springs at positions `x`: how far the cloth itself is
/// stretched (bending springs span two cells and stretch when the cloth folds, so they are left out).
pub fn max_structural_strain(cloth: &Cloth, x: &[DVec3], par: Parallel) -> f64 {
    use rayon::prelude::*;
    let s = &cloth.springs;
    if let Some(r2) = cloth.lattice.as_ref().and_then(|l| l.max_stretch2(x, true)) {
        return if r2.is_nan() { f64::NAN } else { (r2.sqrt() - 1.0).max(0.0) };
    }
    // The largest (l / l0)^2, then one square root: strain = l / l0 - 1. NaN wins. The maximum of
    // chunks is the same whatever the thread count.
    let worse = |w: f64, r: f64| if r.is_nan() || r > w { r } else { w };
    let chunk = |c: usize| {
        (c * 16384..((c + 1) * 16384).min(s.len())).fold(0.0f64, |worst, i| {
            let l0 = s.rest[i];
            if s.kind[i] == crate::cloth::SpringKind::Structural && l0 > 0.0 {
                worse(worst, x[s.a[i] as usize].distance_squared(x[s.b[i] as usize]) / (l0 * l0))
            } else {
                worst
            }
        })
    };
    let chunks = s.len().div_ceil(16384);
    let worst = match par {
        Parallel::Yes => (0..chunks).into_par_iter().map(chunk).reduce(|| 0.0, worse),
        Parallel::No => (0..chunks).map(chunk).fold(0.0, worse),
    };
    if worst.is_nan() {
        f64::NAN
    } else {
        (worst.sqrt() - 1.0).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::{Stencil, Stiffness};
    use crate::mesh::Mesh;

    fn spring_energy(xa: DVec3, xb: DVec3, k: f64, l0: f64) -> f64 {
        0.5 * k * (xa.distance(xb) - l0).powi(2)
    }

    #[test]
    fn spring_force_is_minus_the_gradient_of_its_energy() {
        let (xa, xb) = (DVec3::new(0.3, 1.2, -0.4), DVec3::new(-0.5, 0.1, 0.6));
        let (k, l0) = (250.0, 0.9);
        let f = spring_force(xa, xb, DVec3::ZERO, DVec3::ZERO, k, l0, 0.0);
        let h = 1e-6;
        for axis in 0..3 {
            let mut e = DVec3::ZERO;
            e[axis] = h;
            let grad = (spring_energy(xa + e, xb, k, l0) - spring_energy(xa - e, xb, k, l0)) / (2.0 * h);
            assert!((f[axis] + grad).abs() < 1e-6, "axis {axis}: force {} vs -dE/dx {}", f[axis], -grad);
        }
    }

    #[test]
    fn damping_acts_along_the_spring_only() {
        let f = spring_force(DVec3::X, DVec3::ZERO, DVec3::new(2.0, 5.0, 0.0), DVec3::ZERO, 0.0, 1.0, 3.0);
        assert_eq!(f, DVec3::new(-6.0, 0.0, 0.0));
    }

    #[test]
    fn zero_length_spring_gives_no_force() {
        let f = spring_force(DVec3::ONE, DVec3::ONE, DVec3::X, DVec3::ZERO, 10.0, 1.0, 1.0);
        assert_eq!(f, DVec3::ZERO);
    }

    #[test]
    fn internal_forces_conserve_momentum() {
        let mesh = Mesh::grid([1.0, 1.0], [4, 4]);
        let k = Stiffness { structural: 300.0, shear: 0.0, bending: 30.0 };
        let cloth = Cloth::build(&mesh, &mesh.vertices, 0.2, k, Stencil::Triangles);
        // Deform and give random-ish velocities.
        let x: Vec<DVec3> = mesh
            .vertices
            .iter()
            .enumerate()
            .map(|(i, p)| *p + 0.05 * DVec3::new((i as f64).sin(), (i as f64 * 1.7).cos(), (i as f64 * 0.3).sin()))
            .collect();
        let v: Vec<DVec3> = (0..x.len()).map(|i| DVec3::new((i as f64).cos(), 0.5, -(i as f64).sin())).collect();
        let params = ForceParams {
            gravity: DVec3::ZERO,
            damping: 2.0,
            air_drag: 0.0,
            wind: WindNow { velocity: DVec3::new(0.0, 3.0, 1.0), friction: 0.7, enabled: false },
            precision: Precision::F64,
        };
        let mut out = vec![DVec3::ZERO; x.len()];
        total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
        let sum: DVec3 = out.iter().sum();
        let scale: f64 = out.iter().map(|f| f.length()).sum();
        assert!(scale > 1.0, "the cloth must actually be loaded");
        assert!(sum.length() < 1e-9 * scale, "net internal force {sum}");
    }

    #[test]
    fn wind_is_zero_when_air_moves_with_the_cloth_or_along_it() {
        let p = [DVec3::ZERO, DVec3::Z, DVec3::X]; // normal +Y... (Z x X = +Y)
        let wind = WindNow { velocity: DVec3::new(1.0, 2.0, 3.0), friction: 1.0, enabled: true };
        assert_eq!(wind_force(p, [wind.velocity; 3], &wind), DVec3::ZERO);
        let along = WindNow { velocity: DVec3::new(4.0, 0.0, -2.0), ..wind };
        assert_eq!(wind_force(p, [DVec3::ZERO; 3], &along), DVec3::ZERO);
        // Head-on: F = c A (v . n) n with A = 1/2.
        let head_on = WindNow { velocity: DVec3::new(0.0, 2.0, 0.0), ..wind };
        assert_eq!(wind_force(p, [DVec3::ZERO; 3], &head_on), DVec3::new(0.0, 1.0, 0.0));
        // Off, or on a zero-area triangle: nothing.
        assert_eq!(wind_force(p, [DVec3::ZERO; 3], &WindNow { enabled: false, ..head_on }), DVec3::ZERO);
        assert_eq!(wind_force([DVec3::ZERO, DVec3::X, DVec3::X * 2.0], [DVec3::ZERO; 3], &head_on), DVec3::ZERO);
    }

    /// The forces as the seed computed them: every spring with [`spring_force`], then a gather per node over
    /// [`crate::cloth::Adjacency::springs`] in ascending order, with a branch on the spring's direction.
    fn reference_forces(cloth: &Cloth, p: &ForceParams, x: &[DVec3], v: &[DVec3]) -> Vec<DVec3> {
        let s = &cloth.springs;
        let f: Vec<DVec3> = (0..s.len())
            .map(|i| {
                let (a, b) = (s.a[i] as usize, s.b[i] as usize);
                spring_force(x[a], x[b], v[a], v[b], s.stiffness[i], s.rest[i], p.damping)
            })
            .collect();
        let mut tri = Vec::new();
        let ext = External::new(cloth, p, x, v, &mut tri, Parallel::No);
        (0..cloth.nodes())
            .map(|i| {
                let mut acc = cloth.mass[i] * p.gravity;
                for &sp in cloth.adjacency.springs.of(i) {
                    let sp = sp as usize;
                    if s.a[sp] as usize == i {
                        acc += f[sp]
                    } else {
                        acc -= f[sp]
                    }
                }
                ext.add(i, acc)
            })
            .collect()
    }

    /// Raw bits, every NaN made one (the sign of a NaN means nothing).
    fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
        v.iter().map(|p| p.to_array().map(|c| if c.is_nan() { f64::NAN.to_bits() } else { c.to_bits() })).collect()
    }

    /// The first node whose force differs, if any.
    fn first_difference(a: &[DVec3], b: &[DVec3]) -> Option<(usize, DVec3, DVec3)> {
        let (ba, bb) = (bits(a), bits(b));
        (0..a.len()).find(|&i| ba[i] != bb[i]).map(|i| (i, a[i], b[i]))
    }

    fn loaded_grid(cells: [usize; 2]) -> (Cloth, Vec<DVec3>, Vec<DVec3>, ForceParams) {
        let mesh = Mesh::grid([cells[0] as f64 * 0.1, cells[1] as f64 * 0.1], cells);
        let k = Stiffness { structural: 1000.0, shear: 800.0, bending: 300.0 };
        let cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, Stencil::Grid);
        let mut x: Vec<DVec3> = mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.01 * (i as f64).sin()).collect();
        let v: Vec<DVec3> = (0..x.len()).map(|i| DVec3::new((i as f64 * 0.1).cos(), 0.3, -(i as f64).sin())).collect();
        // A zero-length spring (both ends at one point) and a non-finite position.
        x[1] = x[0];
        let last = x.len() - 1;
        x[last].y = f64::NAN;
        let params = ForceParams {
            gravity: DVec3::new(0.0, -9.81, 0.0),
            damping: 10.0,
            air_drag: 0.1,
            wind: WindNow { velocity: DVec3::new(1.0, 0.5, 2.0), friction: 0.5, enabled: true },
            precision: Precision::F64,
        };
        (cloth, x, v, params)
    }

    #[test]
    fn sweep_matches_the_seed_gather_bit_for_bit() {
        // SIMD lanes, odd spring counts, a zero-length spring and NaN against scalar spring_force summed in
        // the seed's order.
        let (mut cloth, x, v, params) = loaded_grid([13, 9]);
        cloth.lattice = None;
        let mut out = vec![DVec3::ZERO; x.len()];
        total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
        assert_eq!(first_difference(&out, &reference_forces(&cloth, &params, &x, &v)), None);
        assert!(out[0].is_finite() && out[1].is_finite(), "a zero-length spring gives no NaN");
    }

    #[test]
    fn any_number_of_parts_gives_the_same_bits() {
        // A long thin grid has a small bandwidth, so it is cut into as many parts as there are threads.
        let (mut cloth, x, v, params) = loaded_grid([10, 400]);
        cloth.lattice = None;
        let mut seq = vec![DVec3::ZERO; x.len()];
        total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut seq, Parallel::No);
        for threads in [2, 3, 7] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            assert_eq!(pool.install(|| parts(&cloth, Parallel::Yes)), threads);
            let mut par = vec![DVec3::ZERO; x.len()];
            pool.install(|| {
                total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut par, Parallel::Yes)
            });
            let raw = |v: &[DVec3]| v.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
            assert!(raw(&seq) == raw(&par), "{threads} threads: {:?}", first_difference(&seq, &par));
        }
    }

    #[test]
    fn parallel_gather_is_bit_identical_to_sequential() {
        let mesh = Mesh::grid([3.0, 3.0], [60, 60]);
        let k = Stiffness { structural: 1000.0, shear: 1000.0, bending: 1000.0 };
        let cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, Stencil::Grid);
        let x: Vec<DVec3> = mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.01 * (i as f64).sin()).collect();
        let v: Vec<DVec3> = (0..x.len()).map(|i| DVec3::splat((i as f64 * 0.1).cos())).collect();
        let params = ForceParams {
            gravity: DVec3::new(0.0, -9.81, 0.0),
            damping: 10.0,
            air_drag: 0.1,
            wind: WindNow { velocity: DVec3::new(1.0, 0.5, 2.0), friction: 0.5, enabled: true },
            precision: Precision::F64,
        };
        let mut seq = vec![DVec3::ZERO; x.len()];
        let mut par = vec![DVec3::ZERO; x.len()];
        total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut seq, Parallel::No);
        total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut par, Parallel::Yes);
        assert!(seq.iter().zip(&par).all(|(a, b)| a.to_array().map(f64::to_bits) == b.to_array().map(f64::to_bits)));
    }

    #[test]
    fn lattice_path_agrees_with_the_seed_gather_to_rounding() {
        // The same springs summed class by class: equal to a few ulps of the largest spring force (f64), or
        // to f32 rounding; the zero-length spring gives no NaN and the NaN position NaN at the same nodes.
        for cells in [[13, 9], [1, 1], [2, 7], [30, 3]] {
            let (cloth, x, v, params) = loaded_grid(cells);
            assert!(cloth.lattice.is_some(), "a generated grid is a lattice");
            let expected = reference_forces(&cloth, &params, &x, &v);
            let scale = expected.iter().filter(|f| f.is_finite()).map(|f| f.abs().max_element()).fold(1.0, f64::max);
            for (precision, tolerance) in [(Precision::F64, 1e-13), (Precision::F32, 1e-5)] {
                let p = ForceParams { precision, ..params };
                let mut out = vec![DVec3::ZERO; x.len()];
                total_forces(&cloth, &p, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
                for (i, (a, b)) in out.iter().zip(&expected).enumerate() {
                    assert_eq!(a.is_nan(), b.is_nan(), "{cells:?} {precision:?} node {i}: {a} vs {b}");
                    if !b.is_nan() {
                        let err = (*a - *b).abs().max_element() / scale;
                        assert!(err < tolerance, "{cells:?} {precision:?} node {i}: {a} vs {b} ({err:e})");
                    }
                }
            }
        }
    }

    #[test]
    fn lattice_path_gives_the_same_bits_on_any_number_of_parts() {
        let (cloth, x, v, mut params) = loaded_grid([10, 2000]);
        for precision in [Precision::F64, Precision::F32] {
            params.precision = precision;
            let mut seq = vec![DVec3::ZERO; x.len()];
            total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut seq, Parallel::No);
            for threads in [2, 3, 7] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut par = vec![DVec3::ZERO; x.len()];
                let mut scratch = ForceScratch::default();
                pool.install(|| total_forces(&cloth, &params, &x, &v, &mut scratch, &mut par, Parallel::Yes));
                assert!(scratch.lattice.len() + scratch.lattice32.len() > 0);
                assert_eq!(first_difference(&seq, &par), None, "{precision:?}, {threads} threads");
            }
        }
    }

    #[test]
    fn lattice_elastic_energy_agrees_with_the_spring_list() {
        for cells in [[13, 9], [1, 1], [40, 3]] {
            let (mut cloth, mut x, v, params) = loaded_grid(cells);
            let last = x.len() - 1;
            x[last].y = 0.3; // finite, so the energies are numbers
            let state = State { x, v };
            let lattice = Energy::of(&cloth, &state, params.gravity);
            cloth.lattice = None;
            let list = Energy::of(&cloth, &state, params.gravity);
            assert!(list.elastic > 0.0);
            assert!((lattice.elastic - list.elastic).abs() <= 1e-12 * list.elastic, "{lattice:?} vs {list:?}");
            assert_eq!((lattice.kinetic, lattice.gravitational), (list.kinetic, list.gravitational));
        }
    }

    #[test]
    fn lattice_strains_agree_with_the_spring_list() {
        let (mut cloth, mut x, _, _) = loaded_grid([13, 9]);
        let last = x.len() - 1;
        x[last].y = 0.3;
        let s = cloth.springs.clone();
        let strain = |keep: &dyn Fn(usize) -> bool| {
            (0..s.len())
                .filter(|&i| keep(i))
                .map(|i| x[s.a[i] as usize].distance(x[s.b[i] as usize]) / s.rest[i] - 1.0)
                .fold(0.0, f64::max)
        };
        let lat = cloth.lattice.clone().unwrap();
        let structural = lat.max_stretch2(&x, true).unwrap().sqrt() - 1.0;
        let expected = strain(&|i| s.kind[i] == crate::cloth::SpringKind::Structural);
        assert!((structural - expected).abs() < 1e-12, "{structural} vs {expected}");
        let all = max_strain(&cloth, &x);
        cloth.lattice = None;
        assert!((all - max_strain(&cloth, &x)).abs() < 1e-12 && (all - strain(&|_| true)).abs() < 1e-12);
        x[5].x = f64::NAN;
        assert!(lat.max_stretch2(&x, false).unwrap().is_nan() && lat.max_stretch2(&x, true).unwrap().is_nan());
    }

    #[test]
    fn energy_and_strain_in_one_pass_agree_with_each_alone() {
        for stencil in [Stencil::Grid, Stencil::Triangles] {
            let mesh = Mesh::grid([1.3, 0.9], [13, 9]);
            let k = Stiffness { structural: 1000.0, shear: 800.0, bending: 300.0 };
            let cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, stencil);
            let x: Vec<DVec3> =
                mesh.vertices.iter().enumerate().map(|(i, p)| *p * (1.0 + 0.01 * (i as f64).sin())).collect();
            let v = vec![DVec3::new(0.1, -0.2, 0.3); x.len()];
            let state = State { x, v };
            let g = DVec3::new(0.0, -9.81, 0.0);
            let (e, strain) = energy_and_strain(&cloth, &state, g, Parallel::No);
            let (e1, strain1) = (Energy::of(&cloth, &state, g), max_structural_strain(&cloth, &state.x, Parallel::No));
            assert!((e.elastic - e1.elastic).abs() <= 1e-12 * e1.elastic, "{stencil:?}: {e:?} vs {e1:?}");
            assert_eq!((e.kinetic, e.gravitational), (e1.kinetic, e1.gravitational));
            assert!(strain > 0.0 && (strain - strain1).abs() < 1e-12, "{stencil:?}: {strain} vs {strain1}");
        }
    }
}
