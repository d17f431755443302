//! The lattice's force sweep: per block of nodes, the positions and velocities into component arrays, each
//! class's springs through the kernel ([`crate::springs::kernel::spring_lanes`]) into a window, then every
//! node gathers its classes in offset order and the force pipeline finishes it ([`NodeEnds`]).

use super::{Class, ClassArrays, Lattice, BLOCK, MAX_CLASSES};
use crate::parallel::{split, Deliver, NodeOut, Parallel};
use crate::springs::kernel::{spring_lanes, Real};
use crate::springs::NodeEnds;
use glam::DVec3;

/// The sweep of the module docs over state `(x, v)` with spring damping `d` (N s/m): `deliver` receives
/// every node's total force, block by block in node order within each part (outputs counted from the start
/// of the part `out` covers). Each node's total is `ends.finish(i, ends.start(i) + springs)`: the force
/// pipeline's start value (gravity) and finish (wind, drag, ...), the same as on the general path.
/// `scratch` is reused.
#[allow(clippy::too_many_arguments)]
pub fn sweep<T: ClassArrays, E: NodeEnds, O, D>(
    lat: &Lattice,
    x: &[DVec3],
    v: &[DVec3],
    d: f64,
    par: Parallel,
    scratch: &mut Vec<T>,
    ends: &E,
    out: O,
    deliver: D,
) where
    O: NodeOut,
    D: Deliver<O>,
{
    let n = lat.nodes;
    assert!(x.len() == n && v.len() == n, "state of {} / {} nodes for a lattice of {n}", x.len(), v.len());
    drive(lat, &Forces { x, v, d: T::of(d), ends }, par, scratch, out, deliver);
}

/// The spring pass of a sweep over a lattice: what each node brings (`fill`), what each class's springs
/// give their first node (`class`), and what a node's total is (`finish`).
pub(super) trait Pass<T: Real>: Sync {
    /// Copies the inputs of nodes `nodes` (positions and velocities, or one vector) into component arrays.
    fn fill(&self, nodes: std::ops::Range<usize>, soa: &mut [&mut [T]]);
    /// The terms of class `c` at slots `slots`, from the first and second nodes' inputs `a` and `b`, into `f`.
    fn class(&self, c: usize, class: &Class, slots: std::ops::Range<usize>, a: &[&[T]], b: &[&[T]], f: [&mut [T]; 3]);
    /// Totals of the block's entries `r` (node `b0 + t` for entry `t`) from the gathered springs `acc`.
    fn finish(&self, b0: usize, r: std::ops::Range<usize>, acc: &[&mut [T]], total: &mut [[f64; BLOCK]; 3]);
}

/// The forces: positions and velocities in, the spring kernel per class, then the force pipeline's ends.
struct Forces<'a, T, E> {
    x: &'a [DVec3],
    v: &'a [DVec3],
    d: T,
    ends: &'a E,
}

impl<T: ClassArrays, E: NodeEnds> Pass<T> for Forces<'_, T, E> {
    #[inline(always)]
    fn fill(&self, nodes: std::ops::Range<usize>, soa: &mut [&mut [T]]) {
        transpose(&self.x[nodes.clone()], &self.v[nodes], soa);
    }

    #[inline(always)]
    fn class(&self, _: usize, class: &Class, slots: std::ops::Range<usize>, a: &[&[T]], b: &[&[T]], f: [&mut [T]; 3]) {
        let (k, l0) = T::arrays(class);
        let (k, l0) = (&k[slots.clone()], &l0[slots]);
        let (xa, va, xb, vb) = ([a[0], a[1], a[2]], [a[3], a[4], a[5]], [b[0], b[1], b[2]], [b[3], b[4], b[5]]);
        spring_lanes(xa, va, xb, vb, k, l0, self.d, f)
    }

    #[inline(always)]
    fn finish(&self, b0: usize, r: std::ops::Range<usize>, acc: &[&mut [T]], total: &mut [[f64; BLOCK]; 3]) {
        self.ends.start_block(b0, [&acc[0][..], &acc[1][..], &acc[2][..]], total, r.clone());
        if self.ends.finishes() {
            for t in r {
                let f = self.ends.finish(b0 + t, DVec3::new(total[0][t], total[1][t], total[2][t]));
                (total[0][t], total[1][t], total[2][t]) = (f.x, f.y, f.z);
            }
        }
    }
}

/// Runs `pass` over the lattice's nodes in parts (one per thread) and blocks, handing every node's total to
/// `deliver`.
pub(super) fn drive<T: Real, P: Pass<T>, O, D>(
    lat: &Lattice,
    pass: &P,
    par: Parallel,
    scratch: &mut Vec<T>,
    out: O,
    deliver: D,
) where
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
    // Every entry handed on was written by `pass.finish` first, so the buffer is reused as it is.
    let mut total = TOTALS.take().unwrap_or_else(|| Box::new([[0.0f64; BLOCK]; 3]));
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
            let [tx, ty, tz] = &*total;
            deliver.deliver(out, b0 + g0 - nodes.start, b0 + g0, [&tx[g0..m], &ty[g0..m], &tz[g0..m]]);
        }
        if b1 < nodes.end {
            for w in windows.iter_mut() {
                w.copy_within(m..m + reach, 0);
            }
        }
        b0 = b1;
    }
    TOTALS.set(Some(total));
}

thread_local! {
    /// A block's finished totals, one buffer per thread, kept from sweep to sweep. Clearing a fresh one
    /// (48 KiB) every part and step was 20 % of a 121-node cloth's instructions.
    static TOTALS: std::cell::Cell<Option<Box<[[f64; BLOCK]; 3]>>> = const { std::cell::Cell::new(None) };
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
