//! Thread-pool plumbing shared by every pass over nodes: whether a pass runs in parallel, how a sweep's
//! nodes are cut into parts (and its outputs with them), and how a sweep hands each node's total to its
//! caller. Nothing here knows about springs or forces; it sits at the bottom of the crate.
//!
//! Determinism: a part writes only its own nodes, and every node's value is computed in one fixed order,
//! so results have the same bits on any number of threads.

use glam::DVec3;
use rayon::prelude::*;
use std::ops::{Add, Range};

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

/// Runs parts `p` (of `parts` over `n` nodes) on rayon, halving the range, its outputs and its scratch
/// (`per_part` items a part) each time: `body(nodes, out, scratch)` for every part. Used by the general sweep and the lattice.
pub fn split<T: Send, O: NodeOut, B: Fn(Range<usize>, O, &mut [T]) + Sync>(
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

/// Items per chunk of [`chunked`] and [`sum_chunked`].
pub const SUM_CHUNK: usize = 8192;

/// `f` over `0..n` in fixed chunks of [`SUM_CHUNK`], on rayon's pool when there are many: the results in
/// chunk order, so combining them in order gives the same bits on any number of threads. Each call
/// allocates one small vector (a per-frame metric; per-step sums take [`sum_chunked`]).
pub fn chunked<T: Send>(n: usize, f: impl Fn(Range<usize>) -> T + Sync) -> Vec<T> {
    let chunk = |c: usize| f(c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n));
    let count = n.div_ceil(SUM_CHUNK);
    if count > 4 {
        (0..count).into_par_iter().map(chunk).collect()
    } else {
        (0..count).map(chunk).collect()
    }
}

/// The results of [`chunked`] added in chunk order, starting from `zero`: the same bits as folding its
/// vector, with no allocation up to four chunks.
pub fn sum_chunked<T: Send + Copy + Add<Output = T>>(n: usize, zero: T, f: impl Fn(Range<usize>) -> T + Sync) -> T {
    if n.div_ceil(SUM_CHUNK) > 4 {
        return chunked(n, f).into_iter().fold(zero, |a, b| a + b);
    }
    (0..n.div_ceil(SUM_CHUNK)).fold(zero, |a, c| a + f(c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n)))
}

/// [`map_into`] over two outputs of the same length: `f(i, &mut a[i], &mut b[i])`.
#[inline]
pub fn map_into2<A: Send, B: Send, F: Fn(usize, &mut A, &mut B) + Sync + Send>(
    par: Parallel,
    a: &mut [A],
    b: &mut [B],
    f: F,
) {
    assert_eq!(a.len(), b.len(), "two outputs of one length");
    match par {
        Parallel::No => a.iter_mut().zip(b.iter_mut()).enumerate().for_each(|(i, (a, b))| f(i, a, b)),
        Parallel::Yes => {
            a.par_iter_mut().zip(b.par_iter_mut()).with_min_len(CHUNK).enumerate().for_each(|(i, (a, b))| f(i, a, b))
        }
    }
}
