//! Springs at constant index offsets: the fast path of the force sweep for meshes numbered regularly, like
//! the generated grids.
//!
//! On a grid numbered row by row every spring `(a, b)`, `a < b`, has one of a few offsets `o = b - a` (for
//! Provot's stencil on `nx` columns: 1, 2, nx - 1, nx, nx + 1 and 2 nx). Grouped by offset the springs form
//! *classes*, and in class `c` the spring at slot `i` joins nodes `i` and `i + o_c`. The spring pass then
//! reads positions and velocities at `i` and `i + o_c`: contiguous memory, no index arrays, a loop the
//! compiler turns into SIMD.
//!
//! ```text
//! per class c, every slot i:  F_c[i] = spring_force(x_i, x_(i+o), v_i, v_(i+o), k_c[i], l0_c[i], d)     N
//!                             (zero where class c has no spring at i)
//! per node j:                 f_j = m_j g + sum over c, in offset order, of (F_c[j] - F_c[j - o_c])       N
//! ```
//!
//! `F_c[i]` is the force on the spring's first node (the second gets `-F_c[i]`), computed with the same
//! operations as [`crate::forces::spring_force`], so every spring force has the same bits as on the general
//! path; only the order in which a node adds up its springs differs (class by class rather than by spring
//! index), so totals agree to rounding. Every node sums in one fixed order and every spring force depends
//! only on the state, so the result has the same bits on any number of threads.
//!
//! The nodes are swept in blocks of [`BLOCK`]. For each block the positions and velocities of its nodes and
//! of the `reach` (largest offset) nodes after it are copied into a structure of arrays; each class's
//! spring forces go into a window that also keeps the last `reach` forces of the block before; then the
//! block's nodes gather. A thread's part of the nodes starts `reach` nodes early (its halo), so that it
//! computes the springs arriving in it from the part before.

use crate::cloth::{SpringKind, Springs};
use crate::forces::{split, External, NodeOut, Parallel};
use glam::DVec3;
use std::ops::Range;

/// At most this many offsets make a lattice (a grid stencil has six).
const MAX_CLASSES: usize = 8;

/// Nodes per block of the sweep.
pub const BLOCK: usize = 2048;

/// The springs of a cloth grouped by index offset. Built once, only read afterwards.
#[derive(Clone, Debug, Default)]
pub struct Lattice {
    nodes: usize,
    reach: usize,
    classes: Vec<Class>,
}

/// The springs of one offset: slot `i` joins nodes `i` and `i + offset`.
#[derive(Clone, Debug, Default)]
pub struct Class {
    offset: usize,
    /// Stiffness per slot, N/m (0 where there is no spring).
    stiffness: Vec<f64>,
    /// Rest length per slot, m; NaN where there is no spring.
    rest: Vec<f64>,
    /// 1 / l0^2 per slot, 1/m^2; 0 where there is no spring or l0 = 0 (the stretch ratio without a division).
    inv_rest2: Vec<f64>,
    /// The kind of every spring of the class, when they all have one.
    kind: Option<SpringKind>,
    /// The same in single precision, for [`Precision::F32`](crate::forces::Precision::F32).
    stiffness32: Vec<f32>,
    rest32: Vec<f32>,
}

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
    /// A class's stiffness and rest lengths in this precision.
    fn arrays(c: &Class) -> (&[Self], &[Self]);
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
    fn arrays(c: &Class) -> (&[f64], &[f64]) {
        (&c.stiffness, &c.rest)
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
    fn arrays(c: &Class) -> (&[f32], &[f32]) {
        (&c.stiffness32, &c.rest32)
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

impl Lattice {
    /// Groups `springs` (on `nodes` nodes, `a < b`) by offset, when that describes them well: at most
    /// `MAX_CLASSES` (8) offsets, at most one spring per slot, and at least half the slots used (so that the
    /// empty slots cost less than the indices they save). `None` otherwise.
    pub fn detect(nodes: usize, springs: &Springs) -> Option<Lattice> {
        let mut offsets: Vec<usize> = Vec::new();
        for (&a, &b) in springs.a.iter().zip(&springs.b) {
            let o = (b as usize).checked_sub(a as usize).filter(|&o| o > 0 && o < nodes)?;
            if !offsets.contains(&o) {
                if offsets.len() == MAX_CLASSES {
                    return None;
                }
                offsets.push(o);
            }
        }
        offsets.sort_unstable();
        let slots: usize = offsets.iter().map(|o| nodes - o).sum();
        if springs.is_empty() || 2 * springs.len() < slots {
            return None;
        }
        let mut classes: Vec<Class> = offsets
            .iter()
            .map(|&o| Class {
                offset: o,
                stiffness: vec![0.0; nodes - o],
                rest: vec![f64::NAN; nodes - o],
                inv_rest2: Vec::new(),
                ..Default::default()
            })
            .collect();
        let mut seen = vec![false; classes.len()];
        for s in 0..springs.len() {
            let (a, o) = (springs.a[s] as usize, (springs.b[s] - springs.a[s]) as usize);
            let c = offsets.binary_search(&o).ok()?;
            let first = !std::mem::replace(&mut seen[c], true);
            let class = &mut classes[c];
            if !class.rest[a].is_nan() || springs.rest[s].is_nan() {
                return None;
            }
            class.rest[a] = springs.rest[s];
            class.stiffness[a] = springs.stiffness[s];
            class.kind = match (first, class.kind) {
                (true, _) => Some(springs.kind[s]),
                (false, Some(k)) if k == springs.kind[s] => Some(k),
                _ => None,
            };
        }
        for c in &mut classes {
            c.stiffness32 = c.stiffness.iter().map(|&k| k as f32).collect();
            c.rest32 = c.rest.iter().map(|&l| l as f32).collect();
            c.inv_rest2 = c.rest.iter().map(|&l| if l > 0.0 { 1.0 / (l * l) } else { 0.0 }).collect();
        }
        Some(Lattice { nodes, reach: offsets.last().copied().unwrap_or(0), classes })
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// The offsets, ascending.
    pub fn offsets(&self) -> Vec<usize> {
        self.classes.iter().map(|c| c.offset).collect()
    }

    /// Number of parts a sweep is cut into: one per thread, each at least eight reaches and two blocks long
    /// (below that the halo and waking a thread cost more than the thread gains).
    fn parts(&self, par: Parallel) -> usize {
        match par {
            Parallel::No => 1,
            Parallel::Yes => {
                let min_part = (8 * self.reach).max(2 * BLOCK);
                rayon::current_num_threads().min(self.nodes / min_part).max(1)
            }
        }
    }

    /// Floats of scratch one part needs.
    fn part_scratch(&self) -> usize {
        6 * (BLOCK + self.reach) + 3 * self.classes.len() * (self.reach + BLOCK) + 3 * BLOCK
    }
}

/// Slots per chunk of the per-frame measures ([`Lattice::elastic_energy`], [`Lattice::max_stretch2`]).
const MEASURE_CHUNK: usize = 1024;

/// Nodes per block of the per-frame measures: a block's positions (and the `reach` after them) fill about
/// 60 KiB of component arrays.
const MEASURE_BLOCK: usize = 2048;

impl Lattice {
    /// Elastic energy of the springs at positions `x`, J: sum of k (l - l0)^2 / 2. Blocks of nodes are rayon
    /// tasks (`Lattice::per_class`); a chunk's terms add up in SIMD lanes of four partial sums, then chunks,
    /// classes and blocks in order: the same bits on any number of threads.
    pub fn elastic_energy(&self, x: &[DVec3]) -> f64 {
        self.per_class(x, |_| true, 0.0, |sum, c, a, b, r| sum + energy_of(a, b, &c.stiffness[r.clone()], &c.rest[r]))
            .into_iter()
            .fold(0.0, |s, e| s + e)
    }

    /// The largest (l / l0)^2 over the springs with l0 > 0 (only the structural ones when asked), NaN if any
    /// is NaN; `None` when `structural_only` is asked and a class mixes kinds.
    pub fn max_stretch2(&self, x: &[DVec3], structural_only: bool) -> Option<f64> {
        if structural_only && !self.kinds_are_pure() {
            return None;
        }
        let wanted = |c: &Class| !structural_only || c.kind == Some(SpringKind::Structural);
        let per_class =
            self.per_class(x, wanted, 0.0, |worst, c, a, b, r| worse(worst, stretch2_of(a, b, &c.inv_rest2[r])));
        Some(per_class.into_iter().fold(0.0, worse))
    }

    /// Whether every class holds springs of one kind (so structural springs can be told apart).
    pub fn kinds_are_pure(&self) -> bool {
        self.classes.iter().all(|c| c.kind.is_some())
    }

    /// [`Lattice::elastic_energy`] and the structural [`Lattice::max_stretch2`] in one pass over the
    /// positions; `None` when a class mixes kinds.
    pub fn elastic_and_stretch2(&self, x: &[DVec3]) -> Option<(f64, f64)> {
        if !self.kinds_are_pure() {
            return None;
        }
        let per_class = self.per_class(
            x,
            |_| true,
            (0.0, 0.0),
            |(sum, worst), c, a, b, r| {
                let worst = if c.kind == Some(SpringKind::Structural) {
                    worse(worst, stretch2_of(a, b, &c.inv_rest2[r.clone()]))
                } else {
                    worst
                };
                (sum + energy_of(a, b, &c.stiffness[r.clone()], &c.rest[r]), worst)
            },
        );
        let energy = per_class.iter().fold(0.0, |s, &(e, _)| s + e);
        Some((energy, per_class.iter().fold(0.0, |w, &(_, r)| worse(w, r))))
    }

    /// `step` folded over the slots of every class `wanted`, a block of [`MEASURE_BLOCK`] nodes at a time
    /// (one rayon task per block), from `init`: one result per block and class, blocks in node order and
    /// classes in offset order within each. A block copies its nodes' positions, and the `reach` after them,
    /// into component arrays that stay in the processor's caches; `step` gets the first and second nodes'
    /// positions of up to [`MEASURE_CHUNK`] slots (windows of those arrays) and the slots' range in the
    /// class. The blocks do not depend on the thread count, so neither do the results.
    fn per_class<R, W, S>(&self, x: &[DVec3], wanted: W, init: R, step: S) -> Vec<R>
    where
        R: Copy + Send + Sync,
        W: Fn(&Class) -> bool + Sync,
        S: Fn(R, &Class, [&[f64]; 3], [&[f64]; 3], Range<usize>) -> R + Sync,
    {
        use rayon::prelude::*;
        assert_eq!(x.len(), self.nodes, "positions of another cloth");
        let classes: Vec<&Class> = self.classes.iter().filter(|c| wanted(c)).collect();
        let block = |soa: &mut [Vec<f64>; 3], b: usize| -> Vec<R> {
            let (i0, i1) = (b * MEASURE_BLOCK, ((b + 1) * MEASURE_BLOCK).min(self.nodes));
            let end = (i1 + self.reach).min(self.nodes);
            for comp in soa.iter_mut() {
                comp.resize(end - i0, 0.0);
            }
            let [sx, sy, sz] = soa;
            for (k, p) in x[i0..end].iter().enumerate() {
                (sx[k], sy[k], sz[k]) = (p.x, p.y, p.z);
            }
            let xs = [&soa[0][..], &soa[1][..], &soa[2][..]];
            classes
                .iter()
                .map(|c| {
                    // Slot j joins nodes j and j + offset: this block's slots are i0..i1, as far as the class has.
                    let (s0, s1) = (i0.min(c.rest.len()), i1.min(c.rest.len()));
                    let mut acc = init;
                    for j0 in (s0..s1).step_by(MEASURE_CHUNK) {
                        let m = MEASURE_CHUNK.min(s1 - j0);
                        let (qa, qb) = (j0 - i0, j0 - i0 + c.offset);
                        let (pa, pb) = (xs.map(|s| &s[qa..qa + m]), xs.map(|s| &s[qb..qb + m]));
                        acc = step(acc, c, pa, pb, j0..j0 + m);
                    }
                    acc
                })
                .collect()
        };
        let per_block: Vec<Vec<R>> = (0..self.nodes.div_ceil(MEASURE_BLOCK))
            .into_par_iter()
            .map_init(|| [Vec::new(), Vec::new(), Vec::new()], block)
            .collect();
        per_block.into_iter().flatten().collect()
    }
}

/// [`class_energy`], with AVX when the processor has it.
#[inline(always)]
fn energy_of(a: [&[f64]; 3], b: [&[f64]; 3], k: &[f64], l0: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the processor has AVX.
        return unsafe { class_energy_avx(a, b, k, l0) };
    }
    class_energy(a, b, k, l0)
}

/// [`class_stretch2`], with AVX when the processor has it.
#[inline(always)]
fn stretch2_of(a: [&[f64]; 3], b: [&[f64]; 3], inv_rest2: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the processor has AVX.
        return unsafe { class_stretch2_avx(a, b, inv_rest2) };
    }
    class_stretch2(a, b, inv_rest2)
}

/// The larger of two stretch ratios, NaN winning.
#[inline(always)]
fn worse(worst: f64, r: f64) -> f64 {
    if r.is_nan() || r > worst {
        r
    } else {
        worst
    }
}

/// [`class_energy`] compiled with AVX (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn class_energy_avx(a: [&[f64]; 3], b: [&[f64]; 3], k: &[f64], l0: &[f64]) -> f64 {
    class_energy(a, b, k, l0)
}

/// The sum of `e`, four lanes (entry t into lane t % 4), then `(l0 + l1) + (l2 + l3)`: a fixed order the
/// compiler can keep in one SIMD register.
#[inline(always)]
fn sum4(e: &[f64]) -> f64 {
    let mut l = [0.0f64; 4];
    let whole = e.chunks_exact(4);
    let tail = whole.remainder();
    for c in whole {
        (l[0], l[1], l[2], l[3]) = (l[0] + c[0], l[1] + c[1], l[2] + c[2], l[3] + c[3]);
    }
    for (j, &x) in tail.iter().enumerate() {
        l[j] += x;
    }
    (l[0] + l[1]) + (l[2] + l[3])
}

/// The largest of `r` (0 if empty or all smaller), NaN winning; four lanes as in [`sum4`].
#[inline(always)]
fn max4(r: &[f64]) -> f64 {
    let mut l = [0.0f64; 4];
    let whole = r.chunks_exact(4);
    let tail = whole.remainder();
    for c in whole {
        l = [worse(l[0], c[0]), worse(l[1], c[1]), worse(l[2], c[2]), worse(l[3], c[3])];
    }
    for (j, &x) in tail.iter().enumerate() {
        l[j] = worse(l[j], x);
    }
    worse(worse(l[0], l[1]), worse(l[2], l[3]))
}

/// Energy of a run of at most [`MEASURE_CHUNK`] slots (J): every slot's term first (SIMD), then [`sum4`].
#[inline(always)]
fn class_energy(a: [&[f64]; 3], b: [&[f64]; 3], k: &[f64], l0: &[f64]) -> f64 {
    let len = k.len().min(MEASURE_CHUNK);
    let (k, l0, [a0, a1, a2], [b0, b1, b2]) = (&k[..len], &l0[..len], a.map(|s| &s[..len]), b.map(|s| &s[..len]));
    let mut e = [0.0f64; MEASURE_CHUNK];
    let e = &mut e[..len];
    for t in 0..len {
        let (dx, dy, dz) = (a0[t] - b0[t], a1[t] - b1[t], a2[t] - b2[t]);
        let stretch = (dx * dx + dy * dy + dz * dz).sqrt() - l0[t];
        // Empty slots (l0 NaN) add +0.
        e[t] = (0.5 * k[t] * (stretch * stretch)).keep(!l0[t].is_nan());
    }
    sum4(e)
}

/// [`class_stretch2`] compiled with AVX (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn class_stretch2_avx(a: [&[f64]; 3], b: [&[f64]; 3], inv_rest2: &[f64]) -> f64 {
    class_stretch2(a, b, inv_rest2)
}

/// The largest (l / l0)^2 of a run of at most [`MEASURE_CHUNK`] slots with l0 > 0 (0 if none), NaN winning:
/// every slot's ratio first (SIMD, a product by 1 / l0^2: no division), then [`max4`].
#[inline(always)]
fn class_stretch2(a: [&[f64]; 3], b: [&[f64]; 3], inv_rest2: &[f64]) -> f64 {
    let len = inv_rest2.len().min(MEASURE_CHUNK);
    let (inv, [a0, a1, a2], [b0, b1, b2]) = (&inv_rest2[..len], a.map(|s| &s[..len]), b.map(|s| &s[..len]));
    let mut r = [0.0f64; MEASURE_CHUNK];
    let r = &mut r[..len];
    for t in 0..len {
        let (dx, dy, dz) = (a0[t] - b0[t], a1[t] - b1[t], a2[t] - b2[t]);
        r[t] = ((dx * dx + dy * dy + dz * dz) * inv[t]).keep(inv[t] != 0.0);
    }
    max4(r)
}

/// The sweep of the module docs over state `(x, v)` with spring damping `d` (N s/m): `deliver` receives
/// every node's total force, block by block in node order within each part (outputs counted from the start
/// of the part `out` covers). The total is `((m_i g + springs) + wind) - c_a (v_i - v_air)`, the order of
/// [`crate::forces::forces_with`]'s general path, with wind and drag from `ext`. `scratch` is reused.
#[allow(clippy::too_many_arguments)]
pub fn sweep<T: Real, O, D>(
    lat: &Lattice,
    x: &[DVec3],
    v: &[DVec3],
    d: f64,
    par: Parallel,
    scratch: &mut Vec<T>,
    mass: &[f64],
    g: DVec3,
    ext: &External,
    out: O,
    deliver: D,
) where
    O: NodeOut,
    D: Deliver<O>,
{
    assert_eq!(mass.len(), lat.nodes, "masses of another cloth");
    let n = lat.nodes;
    assert!(x.len() == n && v.len() == n, "state of {} / {} nodes for a lattice of {n}", x.len(), v.len());
    drive(lat, &Forces { x, v, d: T::of(d), mass, g, ext }, par, scratch, out, deliver);
}

/// Where a sweep hands the nodes' totals: node by node ([`EachNode`]) or a block at a time ([`ByBlock`]).
pub trait Deliver<O>: Sync {
    /// The totals `f` (component arrays, one entry per node) of nodes `i0..`, whose outputs start at
    /// `out[k0]`.
    fn deliver(&self, out: &mut O, k0: usize, i0: usize, f: [&[f64]; 3]);
}

/// Node by node: `node(out, k, i, f_i)`.
pub struct EachNode<N>(pub N);

impl<O, N: Fn(&mut O, usize, usize, DVec3) + Sync> Deliver<O> for EachNode<N> {
    #[inline(always)]
    fn deliver(&self, out: &mut O, k0: usize, i0: usize, f: [&[f64]; 3]) {
        let [fx, fy, fz] = f;
        for t in 0..fx.len() {
            (self.0)(out, k0 + t, i0 + t, DVec3::new(fx[t], fy[t], fz[t]));
        }
    }
}

/// A block at a time: `block(out, k0, i0, [f_x, f_y, f_z])`, so the caller's loop over the block can be
/// tight (and vectorised).
pub struct ByBlock<B>(pub B);

impl<O, B: Fn(&mut O, usize, usize, [&[f64]; 3]) + Sync> Deliver<O> for ByBlock<B> {
    #[inline(always)]
    fn deliver(&self, out: &mut O, k0: usize, i0: usize, f: [&[f64]; 3]) {
        (self.0)(out, k0, i0, f)
    }
}

/// The spring pass of a sweep over a lattice: what each node brings (`fill`), what each class's springs
/// give their first node (`class`), and what a node's total is (`finish`).
trait Pass<T: Real>: Sync {
    /// Copies the inputs of nodes `nodes` (positions and velocities, or one vector) into component arrays.
    fn fill(&self, nodes: std::ops::Range<usize>, soa: &mut [&mut [T]]);
    /// The terms of class `c` at slots `slots`, from the first and second nodes' inputs `a` and `b`, into `f`.
    fn class(&self, c: usize, class: &Class, slots: std::ops::Range<usize>, a: &[&[T]], b: &[&[T]], f: [&mut [T]; 3]);
    /// Totals of the block's entries `r` (node `b0 + t` for entry `t`) from the gathered springs `acc`.
    fn finish(&self, b0: usize, r: std::ops::Range<usize>, acc: &[&mut [T]], total: &mut [[f64; BLOCK]; 3]);
}

/// The forces: positions and velocities in, [`class_forces`] per class, then gravity, wind and drag.
struct Forces<'a, T> {
    x: &'a [DVec3],
    v: &'a [DVec3],
    d: T,
    mass: &'a [f64],
    g: DVec3,
    ext: &'a External<'a>,
}

impl<T: Real> Pass<T> for Forces<'_, T> {
    #[inline(always)]
    fn fill(&self, nodes: std::ops::Range<usize>, soa: &mut [&mut [T]]) {
        transpose(&self.x[nodes.clone()], &self.v[nodes], soa);
    }

    #[inline(always)]
    fn class(&self, _: usize, class: &Class, slots: std::ops::Range<usize>, a: &[&[T]], b: &[&[T]], f: [&mut [T]; 3]) {
        let (k, l0) = T::arrays(class);
        let (k, l0) = (&k[slots.clone()], &l0[slots]);
        let (xa, va, xb, vb) = ([a[0], a[1], a[2]], [a[3], a[4], a[5]], [b[0], b[1], b[2]], [b[3], b[4], b[5]]);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the processor has AVX.
            return unsafe { class_forces_avx(xa, va, xb, vb, k, l0, self.d, f) };
        }
        class_forces(xa, va, xb, vb, k, l0, self.d, f)
    }

    #[inline(always)]
    fn finish(&self, b0: usize, r: std::ops::Range<usize>, acc: &[&mut [T]], total: &mut [[f64; BLOCK]; 3]) {
        external(self.mass, self.g, b0 + r.start, acc, total, r.clone());
        if self.ext.blows() {
            for t in r.clone() {
                let f = self.ext.add_wind(b0 + t, DVec3::new(total[0][t], total[1][t], total[2][t]));
                (total[0][t], total[1][t], total[2][t]) = (f.x, f.y, f.z);
            }
        }
        drag(self.ext, total, &self.v[b0..b0 + r.end], r);
    }
}

/// Runs `pass` over the lattice's nodes in parts (one per thread) and blocks, handing every node's total to
/// `deliver`.
fn drive<T: Real, P: Pass<T>, O, D>(lat: &Lattice, pass: &P, par: Parallel, scratch: &mut Vec<T>, out: O, deliver: D)
where
    O: NodeOut,
    D: Deliver<O>,
{
    let n = lat.nodes;
    let parts = lat.parts(par);
    let per_part = lat.part_scratch();
    scratch.resize(parts * per_part, T::ZERO);
    let body = |nodes: std::ops::Range<usize>, mut out: O, buf: &mut [T]| {
        drive_part(lat, pass, nodes, &mut out, buf, &deliver)
    };
    split(0..parts, n, parts, out, &mut scratch[..], per_part, &body);
}

/// One part of a sweep: its halo, then its nodes, a block at a time.
#[inline(always)]
fn drive_part<T: Real, P: Pass<T>, O, D: Deliver<O>>(
    lat: &Lattice,
    pass: &P,
    nodes: std::ops::Range<usize>,
    out: &mut O,
    buf: &mut [T],
    deliver: &D,
) {
    let (n, reach) = (lat.nodes, lat.reach);
    let (span, window) = (BLOCK + reach, reach + BLOCK);
    // Node b0 + s of the block's structure of arrays is entry s; the windows hold slots b0 - reach ..
    // b0 + BLOCK, slot b0 - reach + w at entry w.
    let (soa, rest) = buf.split_at_mut(6 * span);
    let (windows, acc) = rest.split_at_mut(3 * lat.classes.len() * window);
    let mut soa: Vec<&mut [T]> = soa.chunks_exact_mut(span).collect();
    let mut windows: Vec<&mut [T]> = windows.chunks_exact_mut(window).collect();
    let mut acc: Vec<&mut [T]> = acc.chunks_exact_mut(BLOCK).collect();
    let mut total = [[0.0f64; BLOCK]; 3];
    // Slots before the first block are springs of the part before (or of no node): never gathered by an
    // output node except as the zero of "no spring".
    for w in windows.iter_mut() {
        w[..reach].fill(T::ZERO);
    }
    #[cfg(target_arch = "x86_64")]
    let avx = std::arch::is_x86_feature_detected!("avx");
    let mut b0 = nodes.start.saturating_sub(reach);
    while b0 < nodes.end {
        let b1 = (b0 + BLOCK).min(nodes.end);
        let m = b1 - b0;
        pass.fill(b0..(b1 + reach).min(n), &mut soa);
        for (c, class) in lat.classes.iter().enumerate() {
            let o = class.offset;
            let count = (b1.min(n - o)).saturating_sub(b0);
            let [fx, fy, fz] = &mut windows[3 * c..3 * c + 3] else { unreachable!() };
            let (fx, fy, fz) = (&mut fx[reach..reach + m], &mut fy[reach..reach + m], &mut fz[reach..reach + m]);
            if count > 0 {
                let mut a: [&[T]; 6] = [&[]; 6];
                let mut b: [&[T]; 6] = [&[]; 6];
                for (r, s) in soa.iter().enumerate() {
                    (a[r], b[r]) = (&s[..count], &s[o..o + count]);
                }
                pass.class(c, class, b0..b0 + count, &a, &b, [&mut fx[..count], &mut fy[..count], &mut fz[..count]]);
            }
            fx[count..].fill(T::ZERO);
            fy[count..].fill(T::ZERO);
            fz[count..].fill(T::ZERO);
        }
        let g0 = (nodes.start.max(b0) - b0).min(m);
        for (r, a) in acc.iter_mut().enumerate() {
            let a = &mut a[g0..m];
            let mut terms: [(&[T], &[T]); MAX_CLASSES] = [(&[], &[]); MAX_CLASSES];
            for (c, class) in lat.classes.iter().enumerate() {
                let f = &windows[3 * c + r];
                terms[c] = (&f[reach + g0..reach + m], &f[reach + g0 - class.offset..reach + m - class.offset]);
            }
            let terms = &terms[..lat.classes.len()];
            #[cfg(target_arch = "x86_64")]
            if avx {
                // SAFETY: the processor has AVX.
                unsafe { gather_avx(a, terms) }
            } else {
                gather(a, terms)
            }
            #[cfg(not(target_arch = "x86_64"))]
            gather(a, terms);
        }
        pass.finish(b0, g0..m, &acc, &mut total);
        if g0 < m {
            let [tx, ty, tz] = &total;
            deliver.deliver(out, b0 + g0 - nodes.start, b0 + g0, [&tx[g0..m], &ty[g0..m], &tz[g0..m]]);
        }
        if b1 < nodes.end {
            for w in windows.iter_mut() {
                w.copy_within(m..m + reach, 0);
            }
        }
        b0 = b1;
    }
}

/// The springs of a lattice linearised for an implicit step (the implicit integrator, `src/integrator/implicit.rs`), per class and
/// slot: the unit vector `u = (x_a - x_b) / l`, the system-matrix block `C = alpha I + beta u u^T` and the
/// stiffness block `K_aa = -(ka I + kb u u^T)`. Empty slots and zero-length springs are all zero.
#[derive(Clone, Debug, Default)]
pub struct Jacobian {
    /// Per class: u_x, u_y, u_z, alpha, beta, ka, kb.
    classes: Vec<[Vec<f64>; 7]>,
}

/// Which block of a [`Jacobian`] a product uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Block {
    /// `y_a = C (p_a - p_b)`.
    System,
    /// `y_a = K_aa (p_a - p_b)`.
    Stiffness,
}

impl Lattice {
    /// The blocks of every spring at positions `x` for step `h` (s) and damping `d` (N s/m), with the
    /// formulas of the implicit integrator: `c = max(0, 1 - l0 / l)`, `ka = k c`, `kb = k (1 - c)`,
    /// `alpha = h^2 ka`, `beta = h d + h^2 kb`. One rayon task per class.
    pub fn jacobian(&self, x: &[DVec3], h: f64, d: f64, jac: &mut Jacobian) {
        use rayon::prelude::*;
        assert_eq!(x.len(), self.nodes, "positions of another cloth");
        jac.classes.resize_with(self.classes.len(), Default::default);
        self.classes.par_iter().zip(jac.classes.par_iter_mut()).for_each(|(c, out)| {
            let len = c.rest.len();
            for v in out.iter_mut() {
                v.resize(len, 0.0);
            }
            let [ux, uy, uz, alpha, beta, ka, kb] = out;
            for i in 0..len {
                let delta = x[i] - x[i + c.offset];
                let l = delta.length();
                let (k, l0) = (c.stiffness[i], c.rest[i]);
                if l <= f64::MIN_POSITIVE || l0.is_nan() {
                    (ux[i], uy[i], uz[i], alpha[i], beta[i], ka[i], kb[i]) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
                    continue;
                }
                let u = delta / l;
                let stretch = (1.0 - l0 / l).max(0.0);
                let (a, b) = (k * stretch, k * (1.0 - stretch));
                (ux[i], uy[i], uz[i]) = (u.x, u.y, u.z);
                (alpha[i], beta[i], ka[i], kb[i]) = (h * h * a, h * d + h * h * b, a, b);
            }
        });
    }

    /// Node `i`'s diagonal block of the spring part of the system matrix: the sum of `alpha I + beta u u^T`
    /// over its springs, class by class (the slot leaving it, then the one arriving).
    pub fn diagonal_block(&self, jac: &Jacobian, i: usize) -> glam::DMat3 {
        let mut m = glam::DMat3::ZERO;
        for (c, [ux, uy, uz, alpha, beta, ..]) in self.classes.iter().zip(&jac.classes) {
            let mut add = |s: usize| {
                let u = DVec3::new(ux[s], uy[s], uz[s]);
                let uu = glam::DMat3::from_cols(u * u.x, u * u.y, u * u.z);
                m += glam::DMat3::from_diagonal(DVec3::splat(alpha[s])) + uu * beta[s];
            };
            if i < c.rest.len() {
                add(i);
            }
            if i >= c.offset {
                add(i - c.offset);
            }
        }
        m
    }

    /// The product of one block of `jac` with `p`: `node(out, k, i, init(i) + sum of y_s)` for every node,
    /// with `y_s = B (p_a - p_b)` on a spring's first node and `-y_s` on its second (see [`sweep`] for the
    /// order and the parts).
    #[allow(clippy::too_many_arguments)]
    pub fn product<O, I, N>(
        &self,
        jac: &Jacobian,
        block: Block,
        p: &[DVec3],
        init: I,
        par: Parallel,
        scratch: &mut Vec<f64>,
        out: O,
        node: N,
    ) where
        O: NodeOut,
        I: Fn(usize) -> DVec3 + Sync,
        N: Fn(&mut O, usize, usize, DVec3) + Sync,
    {
        assert_eq!(p.len(), self.nodes, "a vector of another cloth");
        assert_eq!(jac.classes.len(), self.classes.len(), "a Jacobian of another cloth");
        drive(self, &Product { jac, block, p, init }, par, scratch, out, EachNode(node));
    }
}

/// [`Lattice::product`] as a pass.
struct Product<'a, I> {
    jac: &'a Jacobian,
    block: Block,
    p: &'a [DVec3],
    init: I,
}

impl<I: Fn(usize) -> DVec3 + Sync> Pass<f64> for Product<'_, I> {
    #[inline(always)]
    fn fill(&self, nodes: std::ops::Range<usize>, soa: &mut [&mut [f64]]) {
        let p = &self.p[nodes];
        let [px, py, pz, ..] = soa else { unreachable!("six components") };
        let (px, py, pz) = (&mut px[..p.len()], &mut py[..p.len()], &mut pz[..p.len()]);
        for s in 0..p.len() {
            (px[s], py[s], pz[s]) = (p[s].x, p[s].y, p[s].z);
        }
    }

    #[inline(always)]
    fn class(
        &self,
        c: usize,
        _: &Class,
        slots: std::ops::Range<usize>,
        a: &[&[f64]],
        b: &[&[f64]],
        f: [&mut [f64]; 3],
    ) {
        let [ux, uy, uz, alpha, beta, ka, kb] = &self.jac.classes[c];
        let u = [&ux[slots.clone()], &uy[slots.clone()], &uz[slots.clone()]];
        let (s1, s2, negate) = match self.block {
            Block::System => (&alpha[slots.clone()], &beta[slots], false),
            Block::Stiffness => (&ka[slots.clone()], &kb[slots], true),
        };
        let (pa, pb) = ([a[0], a[1], a[2]], [b[0], b[1], b[2]]);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the processor has AVX.
            return unsafe { class_product_avx(pa, pb, u, s1, s2, negate, f) };
        }
        class_product(pa, pb, u, s1, s2, negate, f)
    }

    #[inline(always)]
    fn finish(&self, b0: usize, r: std::ops::Range<usize>, acc: &[&mut [f64]], total: &mut [[f64; BLOCK]; 3]) {
        for t in r {
            let y = (self.init)(b0 + t) + DVec3::new(acc[0][t], acc[1][t], acc[2][t]);
            (total[0][t], total[1][t], total[2][t]) = (y.x, y.y, y.z);
        }
    }
}

/// [`class_product`] compiled with AVX (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn class_product_avx(
    pa: [&[f64]; 3],
    pb: [&[f64]; 3],
    u: [&[f64]; 3],
    s1: &[f64],
    s2: &[f64],
    negate: bool,
    f: [&mut [f64]; 3],
) {
    class_product(pa, pb, u, s1, s2, negate, f)
}

/// `y = s1 d + (s2 (u . d)) u` per slot, d = p_a - p_b (negated when asked: `-(s1 d + (s2 (u . d)) u)`, the
/// stiffness block), as the implicit integrator writes it for one spring.
#[inline(always)]
fn class_product(
    pa: [&[f64]; 3],
    pb: [&[f64]; 3],
    u: [&[f64]; 3],
    s1: &[f64],
    s2: &[f64],
    negate: bool,
    f: [&mut [f64]; 3],
) {
    let len = s1.len();
    let [fx, fy, fz] = f;
    let (fx, fy, fz) = (&mut fx[..len], &mut fy[..len], &mut fz[..len]);
    let (s2, [a0, a1, a2], [b0, b1, b2], [u0, u1, u2]) =
        (&s2[..len], pa.map(|s| &s[..len]), pb.map(|s| &s[..len]), u.map(|s| &s[..len]));
    let sign = if negate { -1.0 } else { 1.0 };
    for t in 0..len {
        let (dx, dy, dz) = (a0[t] - b0[t], a1[t] - b1[t], a2[t] - b2[t]);
        let along = s2[t] * (u0[t] * dx + u1[t] * dy + u2[t] * dz);
        // Multiplying by -1 is exact, so the negated sum has the bits of -(...).
        fx[t] = sign * (s1[t] * dx + along * u0[t]);
        fy[t] = sign * (s1[t] * dy + along * u1[t]);
        fz[t] = sign * (s1[t] * dz + along * u2[t]);
    }
}

/// Gravity first: `total = m g + springs` (f64) for block entries `r` (node `i0` is entry `r.start`).
#[inline(always)]
fn external<T: Real>(
    mass: &[f64],
    g: DVec3,
    i0: usize,
    acc: &[&mut [T]],
    total: &mut [[f64; BLOCK]; 3],
    r: std::ops::Range<usize>,
) {
    let m = &mass[i0..i0 + r.len()];
    for ((a, out), g) in acc.iter().zip(total.iter_mut()).zip([g.x, g.y, g.z]) {
        let (a, out) = (&a[r.clone()], &mut out[r.clone()]);
        for t in 0..a.len() {
            out[t] = m[t] * g + a[t].wide();
        }
    }
}

/// Air drag last: `total - c_a (v - v_air)` for block entries `r`; `v` the velocities of the block's nodes.
#[inline(always)]
fn drag(ext: &External, total: &mut [[f64; BLOCK]; 3], v: &[DVec3], r: std::ops::Range<usize>) {
    let (c, air) = ext.drag();
    if c == 0.0 {
        return;
    }
    for t in r {
        let f = DVec3::new(total[0][t], total[1][t], total[2][t]) - c * (v[t] - air);
        (total[0][t], total[1][t], total[2][t]) = (f.x, f.y, f.z);
    }
}

/// Positions and velocities, node by node, into six component arrays (x, y, z, v_x, v_y, v_z).
#[inline(always)]
fn transpose<T: Real>(x: &[DVec3], v: &[DVec3], soa: &mut [&mut [T]]) {
    let [px, py, pz, qx, qy, qz] = soa else { unreachable!("six components") };
    let n = x.len();
    let (px, py, pz, qx, qy, qz) = (&mut px[..n], &mut py[..n], &mut pz[..n], &mut qx[..n], &mut qy[..n], &mut qz[..n]);
    let v = &v[..n];
    for s in 0..n {
        (px[s], py[s], pz[s]) = (T::of(x[s].x), T::of(x[s].y), T::of(x[s].z));
        (qx[s], qy[s], qz[s]) = (T::of(v[s].x), T::of(v[s].y), T::of(v[s].z));
    }
}

/// `a[t] = sum over the terms, in order, of (own[t] - arriving[t])`: one component of the springs' forces on
/// a block's nodes. Three terms per pass over `a`.
#[inline(always)]
fn gather<T: Real>(a: &mut [T], terms: &[(&[T], &[T])]) {
    let n = a.len();
    a.fill(T::ZERO);
    for chunk in terms.chunks(3) {
        match *chunk {
            [(o1, r1)] => {
                let (o1, r1) = (&o1[..n], &r1[..n]);
                for t in 0..n {
                    a[t] = a[t] + o1[t] - r1[t];
                }
            }
            [(o1, r1), (o2, r2)] => {
                let (o1, r1, o2, r2) = (&o1[..n], &r1[..n], &o2[..n], &r2[..n]);
                for t in 0..n {
                    a[t] = a[t] + o1[t] - r1[t] + o2[t] - r2[t];
                }
            }
            [(o1, r1), (o2, r2), (o3, r3)] => {
                let (o1, r1, o2, r2, o3, r3) = (&o1[..n], &r1[..n], &o2[..n], &r2[..n], &o3[..n], &r3[..n]);
                for t in 0..n {
                    a[t] = a[t] + o1[t] - r1[t] + o2[t] - r2[t] + o3[t] - r3[t];
                }
            }
            _ => unreachable!("chunks of one to three"),
        }
    }
}

/// [`gather`] compiled with AVX (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn gather_avx<T: Real>(a: &mut [T], terms: &[(&[T], &[T])]) {
    gather(a, terms)
}

/// [`class_forces`] compiled with AVX: the same IEEE operations four lanes at a time, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[allow(clippy::too_many_arguments)]
unsafe fn class_forces_avx<T: Real>(
    xa: [&[T]; 3],
    va: [&[T]; 3],
    xb: [&[T]; 3],
    vb: [&[T]; 3],
    k: &[T],
    l0: &[T],
    d: T,
    f: [&mut [T]; 3],
) {
    class_forces(xa, va, xb, vb, k, l0, d, f)
}

/// The force on the first node of each spring of a run of slots: `a` and `b` the positions (m) and
/// velocities (m/s) of the first and second nodes, component by component; `k` (N/m), `l0` (m, NaN for no
/// spring) per slot, `d` the damping (N s/m). Exactly [`crate::forces::spring_force`], lane by lane:
/// zero for no spring or a zero-length spring, NaN in, NaN out.
#[inline(always)]
#[allow(clippy::too_many_arguments, clippy::neg_cmp_op_on_partial_ord)]
fn class_forces<T: Real>(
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
        let (dx, dy, dz) = (xa0[t] - xb0[t], xa1[t] - xb1[t], xa2[t] - xb2[t]);
        let (wx, wy, wz) = (va0[t] - vb0[t], va1[t] - vb1[t], va2[t] - vb2[t]);
        let l2 = dx * dx + dy * dy + dz * dz;
        let l = l2.sqrt();
        let inv = l * (T::ONE / l2);
        let c = -(k[t] * (l - l0[t]) + d * ((wx * dx + wy * dy + wz * dz) * inv)) * inv;
        // As spring_force: zero when l^2 <= MIN_POSITIVE (not when it is NaN); zero for an empty slot.
        // A bit mask rather than a branch, so that the compiler keeps every load unconditional.
        let keep = !(l2 <= T::MIN_POSITIVE) & !l0[t].is_nan();
        fx[t] = (c * dx).keep(keep);
        fy[t] = (c * dy).keep(keep);
        fz[t] = (c * dz).keep(keep);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::{Cloth, SpringKind, Stencil, Stiffness};
    use crate::mesh::Mesh;

    const K: Stiffness = Stiffness { structural: 100.0, shear: 50.0, bending: 10.0 };

    #[test]
    fn a_stencil_grid_is_six_classes_with_every_spring_in_its_slot() {
        let mesh = Mesh::grid([1.0, 1.0], [9, 6]);
        let cloth = Cloth::build(&mesh, &mesh.vertices, 1.0, K, Stencil::Grid);
        let lat = cloth.lattice.as_ref().expect("a lattice");
        assert_eq!(lat.offsets(), vec![1, 2, 9, 10, 11, 20]);
        let s = &cloth.springs;
        let mut filled = 0;
        for class in &lat.classes {
            for i in 0..class.rest.len() {
                if class.rest[i].is_nan() {
                    continue;
                }
                filled += 1;
                let j = (0..s.len()).find(|&j| s.a[j] as usize == i && s.b[j] as usize == i + class.offset).unwrap();
                assert_eq!((class.rest[i], class.stiffness[i]), (s.rest[j], s.stiffness[j]));
                assert_eq!((class.rest32[i], class.stiffness32[i]), (s.rest[j] as f32, s.stiffness[j] as f32));
            }
        }
        assert_eq!(filled, s.len());
    }

    #[test]
    fn a_triangle_grid_is_a_lattice_and_a_shuffled_mesh_is_not() {
        let mesh = Mesh::grid([1.0, 1.0], [8, 8]);
        assert!(Cloth::build(&mesh, &mesh.vertices, 1.0, K, Stencil::Triangles).lattice.is_some());
        // The same grid with its nodes numbered out of order: offsets everywhere.
        let n = mesh.vertices.len();
        let new = |i: u32| ((i as usize * 37) % n) as u32;
        let mut shuffled = mesh.clone();
        shuffled.grid = None;
        shuffled.triangles = mesh.triangles.iter().map(|t| t.map(new)).collect();
        for (i, p) in mesh.vertices.iter().enumerate() {
            shuffled.vertices[new(i as u32) as usize] = *p;
        }
        assert!(Cloth::build(&shuffled, &shuffled.vertices, 1.0, K, Stencil::Triangles).lattice.is_none());
    }

    #[test]
    fn two_springs_in_one_slot_are_no_lattice() {
        let p = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        let springs = vec![
            (0, 1, SpringKind::Structural, 1.0),
            (0, 1, SpringKind::Bending, 1.0),
            (1, 2, SpringKind::Structural, 1.0),
        ];
        assert!(Cloth::from_parts(vec![1.0; 3], springs, &p, vec![]).lattice.is_none());
        let single = vec![(0, 1, SpringKind::Structural, 1.0), (1, 2, SpringKind::Structural, 1.0)];
        assert_eq!(Cloth::from_parts(vec![1.0; 3], single, &p, vec![]).lattice.unwrap().offsets(), vec![1]);
    }
}
