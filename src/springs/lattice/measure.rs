//! The per-frame measures of a lattice: the springs' elastic energy and their largest stretch, a block of
//! nodes at a time in SIMD lanes, summed in a fixed order (the same bits on any number of threads).
//!
//! ```text
//! elastic energy   E = sum over springs of k (l - l0)^2 / 2                J
//! stretch          r^2 = max over springs with l0 > 0 of l^2 (1 / l0^2)    (the strain is r - 1)
//! damping power    P / d = sum over springs of ((v_a - v_b) . d)^2 / l^2    m^2/s^2 (the energy ledger's)
//! ```

use super::{Class, Lattice};
use crate::cloth::SpringKind;
use crate::springs::kernel::Real;
use crate::springs::worse;
use glam::DVec3;
use std::ops::Range;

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
        self.per_class_with(x, None, wanted, init, |acc, c, w, r| step(acc, c, w.a, w.b, r))
    }

    /// [`Lattice::per_class`], with the velocities `v` in the windows too when given.
    fn per_class_with<R, W, S>(&self, x: &[DVec3], v: Option<&[DVec3]>, wanted: W, init: R, step: S) -> Vec<R>
    where
        R: Copy + Send + Sync,
        W: Fn(&Class) -> bool + Sync,
        S: Fn(R, &Class, Windows, Range<usize>) -> R + Sync,
    {
        use rayon::prelude::*;
        assert_eq!(x.len(), self.nodes, "positions of another cloth");
        let classes: Vec<&Class> = self.classes.iter().filter(|c| wanted(c)).collect();
        let block = |soa: &mut [Vec<f64>; 6], b: usize| -> Vec<R> {
            let (i0, i1) = (b * MEASURE_BLOCK, ((b + 1) * MEASURE_BLOCK).min(self.nodes));
            let end = (i1 + self.reach).min(self.nodes);
            // Filled straight from the nodes (no zeroing first).
            let fill = |soa: &mut [Vec<f64>], from: &[DVec3]| {
                for (c, comp) in soa.iter_mut().enumerate() {
                    comp.clear();
                    comp.extend(from.iter().map(|p| p[c]));
                }
            };
            fill(&mut soa[..3], &x[i0..end]);
            match v {
                Some(v) => fill(&mut soa[3..], &v[i0..end]),
                // No velocities asked for: empty arrays (the buffers may be a thread's, kept from a call that had them).
                None => soa[3..].iter_mut().for_each(Vec::clear),
            }
            let xs = [&soa[0][..], &soa[1][..], &soa[2][..]];
            let vs = [&soa[3][..], &soa[4][..], &soa[5][..]];
            classes
                .iter()
                .map(|c| {
                    // Slot j joins nodes j and j + offset: this block's slots are i0..i1, as far as the class has.
                    let (s0, s1) = (i0.min(c.rest.len()), i1.min(c.rest.len()));
                    let mut acc = init;
                    for j0 in (s0..s1).step_by(MEASURE_CHUNK) {
                        let m = MEASURE_CHUNK.min(s1 - j0);
                        let (qa, qb) = (j0 - i0, j0 - i0 + c.offset);
                        let w = Windows {
                            a: window(xs, qa, m),
                            b: window(xs, qb, m),
                            va: window(vs, qa, m),
                            vb: window(vs, qb, m),
                        };
                        acc = step(acc, c, w, j0..j0 + m);
                    }
                    acc
                })
                .collect()
        };
        let blocks = self.nodes.div_ceil(MEASURE_BLOCK);
        if blocks <= 1 {
            // A small cloth (the ledger measures every step): on the calling thread, into buffers it keeps.
            return SMALL_SOA.with_borrow_mut(|soa| if blocks == 1 { block(soa, 0) } else { Vec::new() });
        }
        let per_block: Vec<Vec<R>> =
            (0..blocks).into_par_iter().map_init(|| std::array::from_fn(|_| Vec::new()), block).collect();
        per_block.into_iter().flatten().collect()
    }

    /// Sum over the springs of ((v_a - v_b) . (x_a - x_b))^2 / l^2 (m^2/s^2): the spring damping's
    /// dissipation rate over its coefficient d ([`crate::ledger`]); zero-length springs add nothing. The
    /// same bits on any number of threads.
    pub fn damping_power(&self, x: &[DVec3], v: &[DVec3]) -> f64 {
        self.per_class_with(x, Some(v), |_| true, 0.0, |sum, c, w, r| sum + power_of(w, &c.rest[r]))
            .into_iter()
            .fold(0.0, |s, e| s + e)
    }
}

thread_local! {
    /// The component arrays of a cloth of one block, kept from call to call on each thread.
    static SMALL_SOA: std::cell::RefCell<[Vec<f64>; 6]> = std::cell::RefCell::new(std::array::from_fn(|_| Vec::new()));
}

/// `m` entries from `q` of each component array (none of an empty one: velocities not asked for).
#[inline(always)]
fn window(s: [&[f64]; 3], q: usize, m: usize) -> [&[f64]; 3] {
    s.map(|c| if c.is_empty() { c } else { &c[q..q + m] })
}

/// The first and second nodes' positions (and velocities, when asked) of a run of slots.
#[derive(Clone, Copy)]
struct Windows<'a> {
    a: [&'a [f64]; 3],
    b: [&'a [f64]; 3],
    va: [&'a [f64]; 3],
    vb: [&'a [f64]; 3],
}

/// [`class_power`], with AVX when the processor has it.
#[inline(always)]
fn power_of(w: Windows, l0: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the processor has AVX.
        return unsafe { class_power_avx(w, l0) };
    }
    class_power(w, l0)
}

/// [`class_power`] compiled with AVX (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn class_power_avx(w: Windows, l0: &[f64]) -> f64 {
    class_power(w, l0)
}

/// ((v_a - v_b) . d)^2 / |d|^2 over a run of at most [`MEASURE_CHUNK`] slots (empty slots and zero-length
/// springs add +0), added as [`sum4`] would.
#[inline(always)]
fn class_power(w: Windows, l0: &[f64]) -> f64 {
    let len = l0.len().min(MEASURE_CHUNK);
    sum4_in_runs(len, |r, e| {
        let l0 = &l0[r.clone()];
        let ([a0, a1, a2], [b0, b1, b2]) = (w.a.map(|s| &s[r.clone()]), w.b.map(|s| &s[r.clone()]));
        let ([u0, u1, u2], [w0, w1, w2]) = (w.va.map(|s| &s[r.clone()]), w.vb.map(|s| &s[r.clone()]));
        for t in 0..e.len() {
            let (dx, dy, dz) = (a0[t] - b0[t], a1[t] - b1[t], a2[t] - b2[t]);
            let dv = (u0[t] - w0[t]) * dx + (u1[t] - w1[t]) * dy + (u2[t] - w2[t]) * dz;
            let l2 = dx * dx + dy * dy + dz * dz;
            e[t] = (dv * dv / l2).keep(!l0[t].is_nan() && l2 > f64::MIN_POSITIVE);
        }
    })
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

/// [`class_energy`] compiled with AVX (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn class_energy_avx(a: [&[f64]; 3], b: [&[f64]; 3], k: &[f64], l0: &[f64]) -> f64 {
    class_energy(a, b, k, l0)
}

/// Slots whose terms are computed (SIMD) before they are added: a multiple of 4, so the lanes run on from
/// one run to the next exactly as in one [`sum4`] over all the terms. Small, so that a small cloth does not
/// clear a whole chunk's buffer (8 KiB) for a few slots.
const RUN: usize = 128;

/// The sum of `e`, four lanes (entry t into lane t % 4), then `(l0 + l1) + (l2 + l3)`: a fixed order the
/// compiler can keep in one SIMD register. The order every sum here follows ([`sum4_in_runs`]); kept as the
/// tests' reference.
#[cfg(test)]
fn sum4(e: &[f64]) -> f64 {
    let mut l = [0.0f64; 4];
    add4(&mut l, e);
    (l[0] + l[1]) + (l[2] + l[3])
}

/// `e` added into the four lanes `l`, entry t into lane t % 4.
#[inline(always)]
fn add4(l: &mut [f64; 4], e: &[f64]) {
    let whole = e.chunks_exact(4);
    let tail = whole.remainder();
    for c in whole {
        (l[0], l[1], l[2], l[3]) = (l[0] + c[0], l[1] + c[1], l[2] + c[2], l[3] + c[3]);
    }
    for (j, &x) in tail.iter().enumerate() {
        l[j] += x;
    }
}

/// [`sum4`] of `len` terms that `terms(r, e)` writes into `e` for the slots `r`, [`RUN`] slots at a time:
/// the same additions in the same order, so the same bits.
#[inline(always)]
fn sum4_in_runs(len: usize, mut terms: impl FnMut(Range<usize>, &mut [f64])) -> f64 {
    let (mut l, mut e) = ([0.0f64; 4], [0.0f64; RUN]);
    for s in (0..len).step_by(RUN) {
        let e = &mut e[..RUN.min(len - s)];
        terms(s..s + e.len(), e);
        add4(&mut l, e);
    }
    (l[0] + l[1]) + (l[2] + l[3])
}

/// The largest of `r` (0 if empty or all smaller), NaN winning; four lanes as in [`sum4`].
#[cfg(test)]
fn max4(r: &[f64]) -> f64 {
    let mut l = [0.0f64; 4];
    worse4(&mut l, r);
    worse(worse(l[0], l[1]), worse(l[2], l[3]))
}

/// `r` folded into the four lanes `l` by [`worse`], entry t into lane t % 4.
#[inline(always)]
fn worse4(l: &mut [f64; 4], r: &[f64]) {
    let whole = r.chunks_exact(4);
    let tail = whole.remainder();
    for c in whole {
        *l = [worse(l[0], c[0]), worse(l[1], c[1]), worse(l[2], c[2]), worse(l[3], c[3])];
    }
    for (j, &x) in tail.iter().enumerate() {
        l[j] = worse(l[j], x);
    }
}

/// Energy of a run of at most [`MEASURE_CHUNK`] slots (J): the slots' terms (SIMD), added as [`sum4`] would.
#[inline(always)]
fn class_energy(a: [&[f64]; 3], b: [&[f64]; 3], k: &[f64], l0: &[f64]) -> f64 {
    let len = k.len().min(MEASURE_CHUNK);
    sum4_in_runs(len, |r, e| {
        let (k, l0) = (&k[r.clone()], &l0[r.clone()]);
        let ([a0, a1, a2], [b0, b1, b2]) = (a.map(|s| &s[r.clone()]), b.map(|s| &s[r.clone()]));
        for t in 0..e.len() {
            let (dx, dy, dz) = (a0[t] - b0[t], a1[t] - b1[t], a2[t] - b2[t]);
            let stretch = (dx * dx + dy * dy + dz * dz).sqrt() - l0[t];
            // Empty slots (l0 NaN) add +0.
            e[t] = (0.5 * k[t] * (stretch * stretch)).keep(!l0[t].is_nan());
        }
    })
}

/// [`class_stretch2`] compiled with AVX (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn class_stretch2_avx(a: [&[f64]; 3], b: [&[f64]; 3], inv_rest2: &[f64]) -> f64 {
    class_stretch2(a, b, inv_rest2)
}

/// The largest (l / l0)^2 of a run of at most [`MEASURE_CHUNK`] slots with l0 > 0 (0 if none), NaN winning:
/// the slots' ratios (SIMD, a product by 1 / l0^2: no division), [`RUN`] at a time, folded into four lanes as
/// one [`max4`] over the run would.
#[inline(always)]
fn class_stretch2(a: [&[f64]; 3], b: [&[f64]; 3], inv_rest2: &[f64]) -> f64 {
    let len = inv_rest2.len().min(MEASURE_CHUNK);
    let (mut l, mut r) = ([0.0f64; 4], [0.0f64; RUN]);
    for s in (0..len).step_by(RUN) {
        let r = &mut r[..RUN.min(len - s)];
        let q = s..s + r.len();
        let (inv, [a0, a1, a2], [b0, b1, b2]) =
            (&inv_rest2[q.clone()], a.map(|x| &x[q.clone()]), b.map(|x| &x[q.clone()]));
        for t in 0..r.len() {
            let (dx, dy, dz) = (a0[t] - b0[t], a1[t] - b1[t], a2[t] - b2[t]);
            r[t] = ((dx * dx + dy * dy + dz * dz) * inv[t]).keep(inv[t] != 0.0);
        }
        worse4(&mut l, r);
    }
    worse(worse(l[0], l[1]), worse(l[2], l[3]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The runs of [`RUN`] slots add and compare in the order of one [`sum4`] / [`max4`] over the whole chunk:
    /// the same bits at every length, through each run boundary and tail.
    #[test]
    fn terms_in_runs_give_the_bits_of_one_pass_over_the_chunk() {
        let mut u = crate::testing::uniform(0x2545_f491_4f6c_dd1d);
        // Magnitudes over 12 decades, so that the order of the additions shows in the last bits.
        let terms: Vec<f64> = (0..MEASURE_CHUNK).map(|_| (u() - 0.3) * 10f64.powf(12.0 * u() - 6.0)).collect();
        for len in (0..=MEASURE_CHUNK).filter(|&n| n < 2 * RUN + 9 || n % 61 == 0 || n == MEASURE_CHUNK) {
            let e = &terms[..len];
            let runs = sum4_in_runs(len, |r, out| out.copy_from_slice(&e[r]));
            assert_eq!(runs.to_bits(), sum4(e).to_bits(), "sum of {len}");
            let whole: f64 = e.iter().sum();
            assert!((runs - whole).abs() <= 1e-9 * e.iter().map(|x| x.abs()).sum::<f64>(), "{runs} against {whole}");
        }
        // The largest squared stretch: unit rest lengths, a along x, b at the origin, so each ratio is a0^2.
        let zeros = vec![0.0; MEASURE_CHUNK];
        let ones = vec![1.0; MEASURE_CHUNK];
        for len in [0, 3, RUN - 1, RUN, RUN + 5, 3 * RUN + 2, MEASURE_CHUNK] {
            let a0: Vec<f64> = terms[..len].to_vec();
            let ratios: Vec<f64> = a0.iter().map(|x| x * x).collect();
            let got = class_stretch2([&a0, &zeros[..len], &zeros[..len]], [&zeros[..len]; 3], &ones[..len]);
            assert_eq!(got.to_bits(), max4(&ratios).to_bits(), "largest of {len}");
        }
    }
}
