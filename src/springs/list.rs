//! The general spring sweep, for any mesh: springs in a list sorted by their first node, swept node by node.
//!
//! Forces are summed per node in one fixed order, ascending spring index (the order of
//! [`crate::cloth::Adjacency::springs`]), so every bit of the result is the same on one thread or many, and
//! no two threads ever add into the same node. Springs are sorted by their first node `a` (with `a < b`), so
//! one sweep over the nodes, in blocks of [`SWEEP_BLOCK`], does everything ([`sweep`]):
//!
//! ```text
//! pending[j] = start(j)                       for the nodes j ahead of the sweep, within the window
//!                                             (start: what the force pipeline begins a node with, m_j g)
//! for each block of nodes, in order:
//!     for each node i of the block, for each spring s leaving i, ascending (two at a time):
//!         F_s = the kernel's body;   f_i = pending[i] + ... + F_s;   pending[b_s] -= F_s
//!     the caller finishes f_i (the pipeline adds wind, drag, ...) and uses it; its slot starts a node ahead
//! ```
//!
//! Every spring arriving at `i` comes from a node before it, so `pending[i]` holds its start value minus
//! all of them (ascending) before the leaving ones are added: the seed's order. Each spring force is
//! computed once, by the kernel's body [`super::kernel::spring_lane`] (the same bits as the scalar law),
//! and the window ([`SpringList::window`], a bandwidth plus a block of nodes) stays in the first-level cache.
//!
//! With [`Parallel::Yes`] the nodes are cut into contiguous parts, one per thread. A part first sweeps the
//! `bandwidth` nodes before it (its *halo*), computing the springs that arrive in it from the part before.
//! Forces depend only on the state passed in, so a halo spring gets the same bits in both parts; the sweep
//! reads one state and writes another (callers that integrate double-buffer it).

use super::kernel::spring_lane;
use crate::cloth::Springs;
use crate::parallel::{split, NodeOut, Parallel};
use glam::DVec3;
use std::ops::Range;

/// The springs laid out for the general sweep: built and checked once, then only read.
///
/// Springs are sorted by their first node `a` (with `a <= b`), so the springs *leaving* node `i` are the
/// run `from[i]..from[i + 1]`, and every spring arriving at `i` comes from at most `bandwidth` nodes back.
/// A sweep over the nodes in blocks of [`SWEEP_BLOCK`] keeps the forces pending on the nodes ahead of it in
/// a window of [`SpringList::window`] nodes (slot `node & (window - 1)`).
#[derive(Clone, Debug, Default)]
pub struct SpringList {
    nodes: usize,
    from: Vec<u32>,
    b: Vec<u32>,
    stiffness: Vec<f64>,
    rest: Vec<f64>,
    bandwidth: usize,
}

/// Nodes per block of the general sweep: the springs leaving a block are computed, then the block's nodes
/// are handed on.
pub const SWEEP_BLOCK: usize = 64;

impl SpringList {
    /// Builds the layout of `springs` (sorted by `a`, `a <= b < nodes`).
    pub fn new(nodes: usize, springs: &Springs) -> SpringList {
        let (a, b) = (&springs.a, &springs.b);
        assert!(a.windows(2).all(|w| w[0] <= w[1]), "springs must be sorted by their first node");
        assert!(a.iter().zip(b).all(|(&a, &b)| a <= b && (b as usize) < nodes), "spring nodes out of range");
        assert!(springs.len() < u32::MAX as usize, "too many springs");
        let mut from = vec![0u32; nodes + 1];
        for &a in a {
            from[a as usize + 1] += 1;
        }
        for i in 0..nodes {
            from[i + 1] += from[i];
        }
        SpringList {
            nodes,
            from,
            b: b.clone(),
            stiffness: springs.stiffness.clone(),
            rest: springs.rest.clone(),
            bandwidth: a.iter().zip(b).map(|(&a, &b)| (b - a) as usize).max().unwrap_or(0),
        }
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Largest `b - a`: how far back a part of a parallel sweep must start to see every spring arriving in it.
    pub fn bandwidth(&self) -> usize {
        self.bandwidth
    }

    /// Nodes a sweep keeps pending forces for: a power of two above the bandwidth plus a block, so that the
    /// nodes a block's springs reach never share a slot with the block's own nodes.
    pub fn window(&self) -> usize {
        (self.bandwidth + SWEEP_BLOCK + 1).next_power_of_two()
    }

    /// The springs leaving node `i`.
    #[inline]
    pub fn leaving(&self, i: usize) -> std::ops::Range<usize> {
        self.from[i] as usize..self.from[i + 1] as usize
    }

    /// Second node, stiffness (N/m) and rest length (m) of every spring.
    #[inline]
    pub fn springs(&self) -> (&[u32], &[f64], &[f64]) {
        (&self.b, &self.stiffness, &self.rest)
    }
}

/// The smallest part worth a thread, in bandwidths: below it the halo costs more than the thread gains.
const MIN_PART_BANDWIDTHS: usize = 8;

/// Number of parts a sweep over `list` is cut into.
pub(crate) fn parts(list: &SpringList, par: Parallel) -> usize {
    match par {
        Parallel::No => 1,
        Parallel::Yes => {
            let min_part = (MIN_PART_BANDWIDTHS * list.bandwidth()).max(256);
            rayon::current_num_threads().min(list.nodes / min_part).max(1)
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
        // SAFETY: the window has mask + 1 entries (made so in `sweep`, the only place a Pending is built).
        unsafe { *self.acc.get_unchecked(i & self.mask) }
    }

    /// Subtracts a spring's force on its first node from its second node `b`.
    #[inline(always)]
    pub fn sub(&mut self, b: usize, f: DVec3) {
        // SAFETY: as in `get`.
        unsafe { *self.acc.get_unchecked_mut(b & self.mask) -= f }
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
pub fn sweep<O, S, I, N>(
    list: &SpringList,
    par: Parallel,
    pending: &mut Vec<DVec3>,
    out: O,
    springs: S,
    init: I,
    node: N,
) where
    O: NodeOut,
    S: Fn(Range<usize>, &mut Pending, &mut [DVec3]) + Sync,
    I: Fn(usize) -> DVec3 + Sync,
    N: Fn(&mut O, usize, usize, DVec3) + Sync,
{
    let n = list.nodes;
    let parts = parts(list, par);
    let window = list.window();
    pending.resize(parts * window, DVec3::ZERO);
    let body = |nodes: Range<usize>, mut out: O, acc: &mut [DVec3]| {
        assert_eq!(acc.len(), window, "a window per part");
        sweep_part(list, Pending { acc, mask: window - 1 }, nodes, &mut out, &springs, &init, &node)
    };
    split(0..parts, n, parts, out, &mut pending[..parts * window], window, &body);
}

/// One part of [`sweep`]: its halo, then its nodes, in blocks of [`SWEEP_BLOCK`] nodes.
#[inline(always)]
fn sweep_part<O, S, I, N>(
    list: &SpringList,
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
    let start = nodes.start.saturating_sub(list.bandwidth());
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
/// [`sweep`]'s `springs` (the implicit integrator's products use it).
#[inline(always)]
pub fn each_spring(
    list: &SpringList,
    nodes: Range<usize>,
    pending: &mut Pending,
    f: &mut [DVec3],
    force: impl Fn(usize, usize, usize) -> DVec3,
) {
    let b = &list.b;
    for (k, i) in nodes.enumerate() {
        let mut acc = pending.get(i);
        for s in list.leaving(i) {
            let b = b[s] as usize;
            let fs = force(s, i, b);
            acc += fs;
            pending.sub(b, fs);
        }
        f[k] = acc;
    }
}

/// [`sweep`]'s `springs` for the spring force: [`each_spring`] with the kernel's body
/// ([`spring_lane`], the bits of [`crate::forces::spring::spring_force`]), two springs of a node at a time
/// so that their square roots and divisions overlap (packed into SIMD lanes where the compiler can).
/// `d(s)` is spring s's damping, N s/m (`|_| d` for one value: inlined, the same code as a constant).
#[inline(always)]
pub fn spring_forces(
    list: &SpringList,
    x: &[DVec3],
    v: &[DVec3],
    d: impl Fn(usize) -> f64,
    nodes: Range<usize>,
    pending: &mut Pending,
    f: &mut [DVec3],
) {
    let n = list.nodes;
    assert!(x.len() == n && v.len() == n && nodes.end <= n && f.len() >= nodes.len());
    let (from, b, k, rest) = (&list.from, &list.b, &list.stiffness, &list.rest);
    let force = |xa: DVec3, va: DVec3, s: usize, bs: usize| {
        // SAFETY: every spring's nodes are below `nodes` (checked when the list was built), x and v have
        // `nodes` entries (checked above), and s is a spring of the list.
        let (xb, vb, k, l0) =
            unsafe { (*x.get_unchecked(bs), *v.get_unchecked(bs), *k.get_unchecked(s), *rest.get_unchecked(s)) };
        DVec3::from_array(spring_lane((xa - xb).to_array(), (va - vb).to_array(), k, l0, d(s)))
    };
    for (j, i) in nodes.enumerate() {
        let (xa, va) = (x[i], v[i]);
        let mut acc = pending.get(i);
        let (mut s, end) = (from[i] as usize, from[i + 1] as usize);
        while s + 1 < end {
            let (b0, b1) = (b[s] as usize, b[s + 1] as usize);
            let (f0, f1) = (force(xa, va, s, b0), force(xa, va, s + 1, b1));
            acc += f0;
            pending.sub(b0, f0);
            acc += f1;
            pending.sub(b1, f1);
            s += 2;
        }
        if s < end {
            let b0 = b[s] as usize;
            let f0 = force(xa, va, s, b0);
            acc += f0;
            pending.sub(b0, f0);
        }
        f[j] = acc;
    }
}
