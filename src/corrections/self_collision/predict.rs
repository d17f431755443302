//! The predictions and their bound. At each detection every node is given a predicted velocity u_i (the
//! cloth's typical one, or its own) and the list a horizon K; every step after, each free node is held
//! within H_i = 0.45 (d + s_i) of its predicted place y_i(k) = xa_i + k h u_i, and the step tells whether
//! some node may leave half its skin in the coming one, which ends the list (the module docs of [`super`]
//! derive it and prove it enough):
//!
//! ```text
//! wander   l_i = h |v_i - vf| (u_i = vf), or SKIN_STEPS h |v_i - v_i then| / (2 k) (u_i = v_i), the smaller
//! horizon  K <= SKIN_STEPS, and the 90th percentile of K h |u_a - u_b| over sampled edges under d / 4
//! trigger  |x_i - y_i(k+1)| + 2 h |v_i - u_i| > T_i = min(s_i / 2, 0.4 (d + s_i)): detect anew
//! bound    x_i moved back towards y_i(k+1) until |x_i - y_i(k+1)| <= H_i, then into its listed primitives'
//!          half-spaces (bound.rs); v_i += (x_i - x_i before) / h
//! ```

use super::list::edges_of;
use super::{bound, SelfCollision, SKIN_STEPS};
use crate::cloth::Cloth;
use crate::corrections::Journal;
use glam::DVec3;
use rayon::prelude::*;

/// The percentile of the sampled triangles' closing speeds that sets the horizon.
const QUANTILE_NUM: usize = 90;

/// Lists of predictions are chosen when they last this many times as long as lists in one frame.
const PREFER: f64 = 1.5;

/// Lists between two of the kind not preferred (so that its average life stays current): at first, and at
/// most.
const TRIAL: u32 = 16;
const TRIAL_MOST: u32 = 128;

/// Nodes per block of the per-step bound and trigger.
const NODE_BLOCK: usize = 64;

/// Cloths of this many nodes or more take the per-step quick test on rayon's pool, in tasks of at least
/// `BLOCKS_PER_TASK` blocks.
const PARALLEL_NODES: usize = 8192;
const BLOCKS_PER_TASK: usize = 32;

impl SelfCollision {
    /// Chooses the next list's kind from how long each kind's lists lasted, on average, with the list that
    /// just ended (`k` steps long) counted in. Lists of predictions (every node on with its own velocity, so
    /// sweeps and a horizon) cost more to detect than lists in the typical velocity's frame, so they are
    /// chosen only when they last at least `PREFER` times as long. Now and then a list is of the other kind,
    /// so that its average follows the scene: after `TRIAL` lists, twice as many after each such trial that
    /// did not change the choice, up to `TRIAL_MOST`.
    fn choose(&mut self, k: f64) {
        let m = self.predicting as usize;
        self.lives[m] = if self.lives[m] == 0.0 { k } else { 0.75 * self.lives[m] + 0.25 * k };
        if self.predicting {
            let served = if k >= self.horizon as f64 { self.horizon as f64 } else { k };
            self.horizon_cap = 2.0 * served;
        }
        let [frame, predicted] = self.lives;
        let better = if predicted == 0.0 {
            true
        } else if frame == 0.0 {
            false
        } else {
            predicted >= PREFER * frame
        };
        if self.trying {
            self.trying = false;
            self.every = if better == self.predicting { TRIAL } else { (2 * self.every).min(TRIAL_MOST) };
        }
        self.trial += 1;
        if self.trial >= self.every.max(TRIAL) {
            self.trial = 0;
            self.trying = true;
            self.predicting = !better;
        } else {
            self.predicting = better;
        }
    }

    /// Remembers the positions at the start of a step of `h` (s) (call before the integrator), and decides
    /// whether this step detects anew; at a detection, the list's predicted velocities are chosen from `v`
    /// (m/s). `pins` are the pinned nodes with where their fixers place them at the end of the step (m):
    /// their motion cannot be held back, so it is known before the step instead.
    pub fn begin(&mut self, x: &[DVec3], v: &[DVec3], pins: &[(u32, DVec3)], h: f64) {
        // (The end of the previous step's response decided whether a free node may leave its skin in this
        // one.) A pinned node is not held by the bound: when its fixer would take it farther than H_i from
        // its prediction at the end of the coming step, step k = since + 1, the list cannot serve that step,
        // and this step detects anew.
        if self.anchor.len() != x.len() {
            self.stale = true;
        }
        self.h = h;
        if !self.stale {
            let end = (self.since + 2) as f64 * h;
            let d = self.thickness;
            self.stale = pins.iter().any(|&(i, p)| {
                let i = i as usize;
                p.distance_squared(self.anchor[i] + end * self.velocity[i]) > (0.45 * (d + self.skins[i])).powi(2)
            });
        }
        if self.stale {
            // A pinned node's velocity is taken as its coming step's, (x(t + h) - x(t)) / h, which its fixer
            // prescribes: so it ends the step within its wander of its prediction, inside its skin.
            self.ahead.clear();
            self.ahead.extend_from_slice(v);
            for &(i, p) in pins {
                self.ahead[i as usize] = (p - x[i as usize]) / h;
            }
            let ahead = std::mem::take(&mut self.ahead);
            let v = &ahead[..];
            // Each node's prediction is one of two: the cloth's typical velocity vf, or its own velocity now
            // (any is correct; the better one keeps the list longer). With the cloth's, the node strays from
            // it by its step in that frame, l = h |v_i - vf| a step; with its own, by what its velocity will
            // change, taken from what it changed since the last detection k steps ago: over the coming
            // SKIN_STEPS about l = SKIN_STEPS h |v_i - v_i then| / (2 k) a step on average. Each takes the
            // smaller, and that is its wander. Pinned nodes, whose motion is prescribed, take their own at
            // the first detection.
            let vf = typical(v);
            let history = self.seen.len() == x.len() && self.detections > 0;
            let k = (self.since + 1) as f64;
            // Which of the two kinds of list comes next (see [`SelfCollision::choose`]).
            if history {
                self.choose(k);
            }
            let predicting = self.predicting;
            self.wander.clear();
            self.velocity.clear();
            for (i, &vi) in v.iter().enumerate() {
                let bulk = h * (vi - vf).length();
                let own = if !predicting {
                    f64::INFINITY
                } else if history {
                    SKIN_STEPS * h * (vi - self.seen[i]).length() / (2.0 * k)
                } else if self.pinned.get(i).copied().unwrap_or(false) {
                    0.0
                } else {
                    f64::INFINITY
                };
                self.wander.push(own.min(bulk));
                self.velocity.push(if own < bulk { vi } else { vf });
            }
            self.seen.clear();
            self.seen.extend_from_slice(v);
            self.start.clear();
            self.start.extend_from_slice(x);
            self.since = 0;
            self.sweep.clear();
            if !predicting {
                // A list in the frame of the typical velocity: nothing sweeps, so it needs no horizon.
                self.horizon = u64::MAX;
                self.ahead = ahead;
                return;
            }
            // The horizon: as many steps (up to SKIN_STEPS) as keep what the predictions let neighbouring
            // nodes close (sampled over 256 triangles, evenly spaced) under a quarter of the thickness, so
            // that the reaches stay close to the skins'.
            let tris = &self.sample;
            let u = &self.velocity;
            let mut closing: Vec<f64> = tris
                .iter()
                .map(|t| edges_of(*t).iter().map(|&(a, b)| u[a as usize].distance(u[b as usize])).fold(0.0, f64::max))
                .collect();
            let close = if closing.is_empty() {
                0.0
            } else {
                let at = ((closing.len() * QUANTILE_NUM) / 100).min(closing.len() - 1);
                *closing.select_nth_unstable_by(at, f64::total_cmp).1
            };
            let fit = if close * h > 0.0 { (0.25 * self.thickness / (close * h)).floor() } else { SKIN_STEPS };
            // Nor more than twice what the last list of predictions lasted (a longer horizon only widens the
            // sweeps of a list that will end as soon again), or twice its horizon when it lasted all of it.
            let cap = if self.horizon_cap > 0.0 { self.horizon_cap } else { SKIN_STEPS };
            self.horizon = fit.min(cap).clamp(2.0, SKIN_STEPS) as u64;
            let k = self.horizon as f64 * h;
            self.sweep.extend(self.velocity.iter().map(|&u| k * (u - vf)));
            self.ahead = ahead;
        } else {
            self.since += 1;
            // Only the listed primitives' nodes need their start (the rest is bounded from the anchor).
            for &i in &self.touched {
                self.start[i as usize] = x[i as usize];
            }
        }
    }

    /// The per-step bound, after the push: moves every free node back towards its predicted place and
    /// into its listed primitives' half-spaces, and decides whether the next step detects anew. `noted`:
    /// the journal's entries before the bound (the listed primitives' nodes, noted by the push).
    pub(super) fn hold(
        &mut self,
        cloth: &Cloth,
        x: &mut [DVec3],
        v: &mut [DVec3],
        h: f64,
        journal: &mut Journal,
        noted: usize,
    ) {
        let (x0, anchor) = (&self.start, &self.anchor);
        let im = &cloth.inv_mass;
        // The list's bound, from the prediction: moved back towards the node's predicted place at the end of
        // the step, xa_i + (k + 1) h u_i. Then whether a node may leave its skin in the coming step (its
        // wander plus its step twice over past T_i), which makes the next step detect anew.
        let d = self.thickness;
        let skins = &self.skins;
        let velocity = &self.velocity;
        // The prediction's time at the end of this step, s.
        let next = (self.since + 1) as f64 * h;
        // The list serves steps that end at most `horizon` steps after the detection: the coming one would
        // end past it.
        let mut stale = self.since + 2 > self.horizon;
        // In blocks of nodes: most blocks are told at once by the quick test (`quick`), without a branch per
        // node, to need neither the bound nor a detection; the others take the exact test node by node (the
        // same result either way). A list in one frame reads its one velocity, not a node's own.
        let pass = Pass { anchor, quick: &self.quick, skins, im, d, h, next };
        stale |= if self.predicting {
            pass.run(x, v, journal, |i| velocity[i])
        } else {
            let vf = velocity.first().copied().unwrap_or(DVec3::ZERO);
            pass.run(x, v, journal, |_| vf)
        };
        // The listed primitives' bound, from the start of the step (their pinned motion is known now,
        // bound.rs): each free node's motion projected onto the half-spaces of its listed primitives, then
        // scaled back until it keeps them all. A node may then have left the ball around its predicted
        // place: it goes back along its motion when x0 lies in that ball, else to the point of the segment
        // from x0 to the predicted place at the ball's edge when that keeps the half-spaces; when it does not
        // (a node in contact predicted to move faster than its primitives allow), the step falls back on
        // balls around the predicted places at its start, which hold x0 ([`SelfCollision::hold_at_start`]).
        let sigma = bound::FLOOR * d;
        self.budget.clear();
        self.budget.extend(self.contacts.iter().map(|c| bound::allowance(c, x0, x, im, sigma)));
        let (contacts, budget) = (&self.contacts, &self.budget);
        let mut apart = false;
        for (k, &i) in self.touched.iter().enumerate() {
            let i = i as usize;
            if im[i] != 0.0 {
                let items = &self.node_items[self.node_start[k] as usize..self.node_start[k + 1] as usize];
                let old = x[i];
                let dx = bound::bounded(x[i] - x0[i], items, contacts, budget, d, true);
                x[i] = x0[i] + dx;
                let hard = 0.45 * (d + skins[i]);
                let centre = anchor[i] + next * velocity[i];
                if x[i].distance_squared(centre) > hard * hard {
                    let gap = x0[i].distance(centre);
                    if gap <= hard {
                        x[i] = bound::within(x0[i], dx, centre, hard);
                    } else {
                        let to = (centre - x0[i]) * ((gap - hard) / gap);
                        if bound::keeps(to, items, contacts, budget, d) {
                            x[i] = x0[i] + to;
                        } else {
                            apart = true;
                        }
                    }
                }
                v[i] += (x[i] - old) / h;
            }
            let centre = anchor[i] + next * velocity[i];
            stale = stale || leaves(x[i] - centre, h * (v[i] - velocity[i]), d, skins[i]);
        }
        if apart {
            // (Which ends the list.)
            self.hold_at_start(cloth, x, v, h, journal);
        }
        if journal.entries.len() > noted && noted > 0 {
            // The bound's nodes after the listed ones: ascending again (stable, so a node's first note, its
            // state before self-collision, stays first).
            journal.entries.sort_by_key(|e| e.0);
        }
        self.stale |= stale;
    }

    /// The bound of a step in which a node in contact could not keep both to its listed primitives'
    /// half-spaces (bound.rs) and to the ball around its predicted place at the end of the step: every free
    /// node is held instead within H_i of its predicted place at the start of the step, xa_i + k h u_i,
    /// which holds x0 (the trigger kept it within T_i < H_i), and the listed primitives' nodes scaled back
    /// towards x0 until they keep their half-spaces, which keeps them in that ball too. Rare, and a whole
    /// pass over the nodes; the list ends after it.
    fn hold_at_start(&mut self, cloth: &Cloth, x: &mut [DVec3], v: &mut [DVec3], h: f64, journal: &mut Journal) {
        let (x0, anchor, velocity, im) = (&self.start, &self.anchor, &self.velocity, &cloth.inv_mass);
        let now = self.since as f64 * h;
        let d = self.thickness;
        for i in 0..x.len() {
            if im[i] != 0.0 {
                hold_within(x, v, i, anchor[i] + now * velocity[i], 0.45 * (d + self.skins[i]), h, journal);
            }
        }
        // Scaled back towards x0 only (not projected), so that a node stays in the ball, which holds x0.
        for (k, &i) in self.touched.iter().enumerate() {
            let i = i as usize;
            if im[i] != 0.0 {
                let items = &self.node_items[self.node_start[k] as usize..self.node_start[k + 1] as usize];
                let dx = bound::bounded(x[i] - x0[i], items, &self.contacts, &self.budget, d, false);
                let old = x[i];
                x[i] = x0[i] + dx;
                v[i] += (x[i] - old) / h;
            }
        }
        self.stale = true;
    }
}

/// The per-node pass of [`SelfCollision::respond`] over every node, by blocks.
struct Pass<'a> {
    anchor: &'a [DVec3],
    quick: &'a [[f64; 2]],
    skins: &'a [f64],
    im: &'a [f64],
    /// The thickness (m), the step (s) and the prediction's time at the end of this step (s).
    d: f64,
    h: f64,
    next: f64,
}

impl Pass<'_> {
    /// Holds every free node within H_i of its predicted place at the end of the step (u: its predicted
    /// velocity), and tells whether some node may leave its skin in the coming step.
    #[inline(always)]
    fn run(&self, x: &mut [DVec3], v: &mut [DVec3], journal: &mut Journal, u: impl Fn(usize) -> DVec3 + Sync) -> bool {
        let Pass { anchor, quick, skins, im, d, h, next } = *self;
        // Which blocks the quick test flags (read only, so on rayon's pool for a large cloth: the same
        // blocks, in order, on any thread count).
        let (xs, vs) = (&*x, &*v);
        let flagged = |block: &usize| {
            let nodes = block * NODE_BLOCK..((block + 1) * NODE_BLOCK).min(xs.len());
            let mut flagged = false;
            for i in nodes {
                let [drift, speed] = quick[i];
                let a = xs[i] - anchor[i] - next * u(i);
                flagged |= (a.length_squared() > drift) | ((vs[i] - u(i)).length_squared() > speed);
            }
            flagged
        };
        let blocks = x.len().div_ceil(NODE_BLOCK);
        let flagged: Vec<usize> = if x.len() >= PARALLEL_NODES {
            (0..blocks).into_par_iter().with_min_len(BLOCKS_PER_TASK).filter(flagged).collect()
        } else {
            (0..blocks).filter(flagged).collect()
        };
        let mut stale = false;
        for block in flagged {
            for i in block * NODE_BLOCK..((block + 1) * NODE_BLOCK).min(x.len()) {
                let centre = anchor[i] + next * u(i);
                if im[i] != 0.0 {
                    hold_within(x, v, i, centre, 0.45 * (d + skins[i]), h, journal);
                }
                stale = stale || leaves(x[i] - centre, h * (v[i] - u(i)), d, skins[i]);
            }
        }
        stale
    }
}

/// Moves node `i` back towards `centre` until it is within `radius` (m) of it, noting it in `journal` first
/// when it moves; its velocity follows the move over `h` (s).
#[inline(always)]
fn hold_within(x: &mut [DVec3], v: &mut [DVec3], i: usize, centre: DVec3, radius: f64, h: f64, journal: &mut Journal) {
    let a = x[i] - centre;
    let len2 = a.length_squared();
    if len2 > radius * radius {
        journal.note(i, x[i], v[i]);
        let old = x[i];
        x[i] = centre + a * (radius / len2.sqrt());
        v[i] += (x[i] - old) / h;
    }
}

/// True when a node `drift` (m) from its prediction, stepping `step` (m) more than its prediction does, may
/// leave its skin `s` (m) in the coming step: |drift| + 2 |step| > T = min(s / 2, 0.4 (d + s)) (`d` the
/// thickness, m). Most nodes are told by squares alone ([`surely_stays`]).
#[inline(always)]
fn leaves(drift: DVec3, step: DVec3, d: f64, s: f64) -> bool {
    if surely_stays(drift, step, d, s) {
        return false;
    }
    let t = (0.5 * s).min(0.4 * (d + s));
    drift.length() + 2.0 * step.length() > t
}

/// True when both |drift| and 2 |step| are at most T / 2 (see [`leaves`]), by squares: the node stays.
#[inline(always)]
fn surely_stays(drift: DVec3, step: DVec3, d: f64, s: f64) -> bool {
    let t = (0.5 * s).min(0.4 * (d + s));
    let (q, l2) = (drift.length_squared(), step.length_squared());
    (4.0 * q <= t * t) & (16.0 * l2 <= t * t)
}

/// The nodes' typical velocity, m/s: per axis the median over at most 256 of them, evenly spaced (any vector
/// is correct, see the module docs; this one moves with the bulk of the cloth and ignores a few pins).
fn typical(v: &[DVec3]) -> DVec3 {
    if v.is_empty() {
        return DVec3::ZERO;
    }
    let stride = v.len().div_ceil(256);
    let mut axis: Vec<f64> = Vec::with_capacity(256);
    let mut median = |k: usize| {
        axis.clear();
        axis.extend(v.iter().step_by(stride).map(|v| v[k]));
        let mid = axis.len() / 2;
        *axis.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    let m = DVec3::new(median(0), median(1), median(2));
    if m.is_finite() {
        m
    } else {
        DVec3::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::SpringKind;

    #[test]
    fn the_per_step_pass_of_a_large_cloth_is_the_same_bits_on_one_and_two_threads() {
        // A 101 x 101 grid (over PARALLEL_NODES, so the quick test runs on the pool), falling, each node
        // with a velocity of its own; after the step one node in 37 jerks by more than its bound allows.
        let mesh = crate::mesh::Mesh::grid([1.0, 1.0], [100, 100]);
        let n = mesh.vertices.len();
        assert!(n >= PARALLEL_NODES);
        let springs = vec![(0, 1, SpringKind::Structural, 0.01)];
        let cloth = Cloth::from_parts(vec![1.0; n], springs, &mesh.vertices, mesh.triangles.clone());
        let noise = |i: usize, k: u64| ((i as u64 * 2_654_435_761 + k * 40_503) % 1000) as f64 / 1000.0 - 0.5;
        let v0: Vec<DVec3> = (0..n).map(|i| DVec3::new(0.1 * noise(i, 1), -1.0, 0.1 * noise(i, 2))).collect();
        let h = 1e-3;
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut sc = SelfCollision::new(0.003, 0.3).for_cloth(&cloth);
                let (mut x, mut v) = (mesh.vertices.clone(), v0.clone());
                let mut held = 0;
                for step in 0..3u64 {
                    sc.begin(&x, &v, &[], h);
                    sc.detect(&cloth);
                    for i in 0..n {
                        x[i] += h * v[i];
                        if (i as u64 + step).is_multiple_of(37) {
                            x[i] += DVec3::new(0.0, 0.03 * noise(i, step + 3), 0.0);
                        }
                    }
                    let before = x.clone();
                    sc.respond(&cloth, &mut x, &mut v, h, &mut Journal::default());
                    held += x.iter().zip(&before).filter(|(a, b)| a != b).count();
                }
                (x, v, held, sc.detections)
            })
        };
        let (one, two) = (run(1), run(2));
        assert!(one.2 > 100, "only {} nodes held", one.2);
        assert_eq!(one, two);
    }
}
