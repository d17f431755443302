//! Self-collision: parts of the cloth that are not mesh neighbours are kept `thickness` apart and never pass
//! through each other, whatever the integrator.
//!
//! | quantity            | symbol | unit | where                                                        |
//! |---------------------|--------|------|--------------------------------------------------------------|
//! | thickness           | d      | m    | [`SelfCollision::thickness`]                                 |
//! | friction            | mu     | 1    | [`SelfCollision::friction`]                                  |
//! | skin of node i      | s_i    | m    | [`SelfCollision::skins`], chosen at each detection           |
//! | reach of node i     | R_i    | m    | d + s_i                                                      |
//! | start of the step   | x0_i   | m    | positions before the integrator ran                          |
//! | anchor              | xa_i   | m    | x0 of the step of the last detection                         |
//! | typical velocity    | vf     | m/s  | the nodes' per-axis median velocity at the detection          |
//! | predicted velocity  | u_i    | m/s  | vf, or (lists of predictions) v_i at the detection            |
//! | prediction          | y_i(k) | m    | xa_i + k h u_i: where the list expects node i k steps on     |
//! | horizon             | K      | 1    | the most steps a list of predictions serves (<= SKIN_STEPS)  |
//! | sweep               | w_i    | m    | K h (u_i - vf): the prediction's motion over the horizon,    |
//! |                     |        |      | less the typical one (0 when u_i = vf)                       |
//! | wander              | l_i    | m    | how far node i may stray from its prediction, per step       |
//!
//! A Verlet list with a skin per node (as in molecular dynamics, Verlet 1967), in which every node moves on
//! with a predicted velocity: detection finds every primitive that may come closer than its reach at the
//! predicted places of the horizon; the list then serves every step, with no new detection, while every
//! node stays within `s_i / 2` of its prediction y_i(k). Only the listed primitives are evaluated and
//! responded to. A list is of one of two kinds:
//! - **in one frame**: every node is predicted with vf, so nothing sweeps (w = 0, no horizon). A cloth
//!   falling or carried as a whole keeps its list; its deformation, and its still pins, use up the skins.
//! - **of predictions**: each node takes its own velocity when that foresees less wander (pinned nodes at
//!   once, as their motion is prescribed), so a swinging cloth keeps its list too; only what its velocities
//!   do not foresee (accelerations, jerks) uses up the skins. The sweeps cost detection more (boxes over
//!   two places, wider reaches, patches certified over the horizon), so this kind is chosen only where its
//!   lists last at least 1.5 times as long as the other's (measured: an average of the lists' lives, each
//!   kind tried again now and then; [`SelfCollision::choose`]). A pile that detects every step either way
//!   keeps the cheap kind; a swinging cloth takes predictions.
//!
//! ```text
//! detection (when a node may leave s_i / 2 in the coming step: |x_i - y_i(k+1)| + 2 h |v_i - u_i| > T_i,
//!            or the coming step would end past the horizon K):
//!   wander   l_i = h |v_i - vf| with u_i = vf; with its own velocity, u_i = v_i, the change of that
//!            velocity since the last detection, k steps ago, carried over the coming SKIN_STEPS:
//!            l_i = SKIN_STEPS h |v_i - v_i then| / (2 k). A list of predictions gives each node the smaller.
//!   horizon  K <= SKIN_STEPS, <= twice the last list of predictions' life (its horizon when it lasted all
//!            of it), and such that the 90th percentile of K h |u_a - u_b| over the edges of 256 sampled
//!            triangles stays under d / 4
//!   skin     s_i = max(min(Q l_i, 0.6 e - d), 4 l_i, d / 4)        e: the shortest rest edge
//!            Q = 2 SKIN_STEPS, or 4 when 4 max_j l_j > 0.6 e - d (the most wandering node ends the list anyway)
//!   primitive reach  R = d + (S_1 + S_2) / 2 + W, S the largest skin of each side's nodes, W the largest
//!            |w_a - w_b| of a node a of one side and b of the other (what the prediction lets them close)
//!   patches  grid cloths' patches that provably hold nothing within reach are left out (patches.rs)
//!   pairs    the other triangles sharing no node whose boxes around both the anchor and the horizon
//!            (xa + w), each grown by (d + S_t) / 2, overlap (grid.rs: no O(n^2)) and that no diagonal
//!            (x +- y, x +- z, y +- z) / sqrt(2) separates by d + (S_1 + S_2) / 2 over both, nor the line
//!            through their centroids, nor either one's normal by R at the anchor (`separated`)
//!   list     their 6 node-triangle and 9 edge-edge primitives (primitives.rs) closer than R, sorted, unique
//! every step, on the start-of-step positions x0:
//!   each listed primitive at distance D:  g(x) = n . sum_k w_k x_k
//!            node p against triangle abc:  w = (1, -u, -v, -w)      edge ab against edge cd:  w = (1-s, s, -(1-t), -t)
//!            n = the unit direction of sum_k w_k x0_k (from the second primitive to the first)
//! response, `PASSES` Jacobi passes, each contact's push gathered per node (Bridson et al. 2002):
//!   if g < d:  delta = d - g,  W = sum_k w_k^2 / m_k
//!              dx_k  = (delta / W) (w_k / m_k) n                     the gap opens to d
//!              r_t   = tangential part of sum_k w_k (x_k - x0_k)     the layers' slide in the step
//!              dx_k -= min(1, mu delta / |r_t|) (w_k / m_k) r_t / W   Coulomb: slide cut by at most mu delta
//!   x_i += (sum of its contacts' dx) / (its number of active contacts)
//! motion bound (what makes tunnelling impossible), each free node moved back, in step k (k = 0 right
//! after the detection):
//!   towards y_i(k+1) until |x_i - y_i(k+1)| <= H_i = 0.45 R_i
//!   then, for each listed primitive containing it (bound.rs), its approach along the primitive's axis n
//!            (its closest points' direction at x0) bounded: e n . (x_i - x0_i) >= -beta,
//!            beta = max(0, 0.45 max(0, S - 0.1 d) - P)   S: the separation along n at x0, P: its pinned
//!            nodes' largest approach, e: +1 on the primitive's first side, -1 on its second;
//!            by projection onto each half-space in turn, then scaling towards x0 until all hold; when that
//!            leaves the first ball, back along the node's motion (x0 inside it) or to the point of the
//!            segment from x0 to y_i(k+1) at H_i (when it keeps the half-spaces); when neither, every node is
//!            held within H_i of y_i(k) instead (which holds x0) and scaled towards x0 into its half-spaces,
//!            and the list ends
//!   v_i += (x_i - x_i before self-collision) / h
//! ```
//!
//! Why the bound is enough: two triangles start to cross only where a node meets a triangle or an edge meets
//! an edge, and a point of a primitive is a convex combination of its nodes, so it moves no more than its
//! fastest node. Each step moves a node along a straight line from x0 to x.
//! - A listed primitive S apart along its axis at x0 stays at least min(S, 0.1 d) apart along it, at every
//!   moment of the step (bound.rs: the separation of two convex hulls along a fixed axis is concave in
//!   time), so its gap has a floor and cannot shrink towards zero step after step; opening and sliding
//!   are free.
//! - A primitive not listed was at least R = d + (S_1 + S_2) / 2 + W apart at the anchor, or (the boxes and
//!   diagonals) its predicted places stayed d + (S_1 + S_2) / 2 apart over the whole horizon: a triangle's
//!   predicted corners move on straight lines, so at every point of the horizon it lies in the hull of its
//!   corners at the anchor and at the horizon. Write p - q = (p^ - q^) + (p - p^) - (q - q^), p^ the point's
//!   prediction at time tau <= K: p^ - q^ is at least d + (S_1 + S_2) / 2 long (it closes from the anchor
//!   by at most (tau / K) W, as a point of a primitive moves by a convex combination of its nodes' motions),
//!   and |p - p^| is at most the largest |x_i - y_i(tau)| of its side's nodes. While each is within s_i / 2
//!   the two are at least d apart (no response needed); within H_i = 0.45 R_i, at least 0.1 (d + ...) > 0.
//! - In step k the prediction's time runs from k to k + 1 along with the step, so a node's distance from it
//!   is, at every moment, a convex combination of the two ends' (both motions are straight lines): the
//!   start lies within T_i = min(s_i / 2, 0.4 R_i) < H_i of y_i(k) (the trigger saw to it), and the end
//!   within H_i of y_i(k + 1) (the bound sees to it; the second bound moves towards x0 only as far as both
//!   balls allow). In the rare fallback the prediction's time stays at k for the whole step, whose ball holds
//!   x0, so moving towards x0 keeps a node inside it.
//!
//! So if no triangles cross at the anchor, none cross until the next detection. Detection reruns before a
//! node would pass T_i (from its step, twice over), so the hard bound only bites on a sudden jerk. Pinned
//! nodes cannot be held back, but their fixers' motion in the coming step is known before it: a step in
//! which a pinned node would end farther than H_i from its prediction detects anew, with that motion as
//! the pinned node's velocity (so it ends the step within its wander of its prediction). In a listed
//! primitive their approach is taken from its allowance; a fixer that drives its nodes into the cloth by
//! more than that is not held (nothing can hold it).
//!
//! So no two triangles that share no node ever pass through each other, and every primitive stays at least
//! min(0.1 d, its distance at t = 0) apart, whatever the step, the integrator or the other corrections,
//! except where a fixer itself drives its pinned nodes through the cloth.
//!
//! Everything is a serial loop over sorted lists: contacts are in a total order (kind, then node indices) and
//! every node sums its contacts' pushes in that order, so the result is the same bits on any thread count
//! (the typical velocity is a median, which does not depend on an order either).

pub mod bound;
pub mod grid;
pub mod neighbours;
pub mod patches;
pub mod primitives;

use crate::cloth::{Cloth, SpringKind};
use crate::corrections::Journal;
use glam::DVec3;
use grid::{Aabb, Grid};
use patches::Patches;
use primitives::{edge_edge, point_triangle};
use rayon::prelude::*;

/// The percentile of the sampled triangles' closing speeds that sets the horizon.
const QUANTILE_NUM: usize = 90;

/// Lists of predictions are chosen when they last this many times as long as lists in one frame.
const PREFER: f64 = 1.5;

/// Lists between two of the kind not preferred (so that its average life stays current): at first, and at
/// most.
const TRIAL: u32 = 16;
const TRIAL_MOST: u32 = 128;

/// Lists longer than this are sorted on rayon's pool.
const PARALLEL_SORT: usize = 16_384;

/// Triangle pairs per rayon task of the narrow phase.
const NARROW_CHUNK: usize = 256;

/// Nodes per block of the per-step bound and trigger.
const NODE_BLOCK: usize = 64;

/// Cloths of this many nodes or more take the per-step quick test on rayon's pool, in tasks of at least
/// `BLOCKS_PER_TASK` blocks.
const PARALLEL_NODES: usize = 8192;
const BLOCKS_PER_TASK: usize = 32;

/// Jacobi passes of the contact push per step.
pub const PASSES: u32 = 4;

/// The skin covers this many of the fastest node's steps (each side of a pair moving towards the other).
pub const SKIN_STEPS: f64 = 16.0;

/// One contact: a node against a triangle (`nodes = [p, a, b, c]`) or an edge against an edge
/// (`nodes = [a, b, c, d]`), with the weights of its gap `g = n . sum_k w_k x_k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// 0: node against triangle, 1: edge against edge (the first part of the total order).
    pub kind: u8,
    /// Its four nodes.
    pub nodes: [u32; 4],
    /// The weights of the gap.
    pub w: [f64; 4],
    /// Unit normal from the second primitive to the first, at the start of the step (zero: no direction,
    /// the contact pushes nothing).
    pub n: DVec3,
    /// Its distance at the start of the step, m.
    pub distance: f64,
}

/// What self-collision found in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SelfReport {
    /// Pairs of non-neighbour triangles within reach of each other at the last detection (the broad
    /// phase's output).
    pub pairs: usize,
    /// Contacts closer than the thickness after the integrator's step (before the push).
    pub contacts: usize,
}

/// Self-collision's parameters and the buffers it keeps between steps.
#[derive(Clone, Debug, Default)]
pub struct SelfCollision {
    /// The distance kept between parts of the cloth that are not neighbours, m.
    pub thickness: f64,
    /// Coulomb friction coefficient between layers.
    pub friction: f64,
    /// Per node, its skin in the current list, m (see the module docs).
    pub skins: Vec<f64>,
    /// Detections run so far.
    pub detections: u64,
    /// True when the next [`SelfCollision::detect`] must rebuild the list.
    stale: bool,
    /// The shortest rest edge, m (0 until the first detection).
    shortest: f64,
    /// Per node, how far it wandered from its prediction per step in the last list, scaled to the coming
    /// one (m; see the module docs), from which its skin is chosen.
    wander: Vec<f64>,
    /// Per node, its predicted velocity u_i, m/s (its own at the detection, or the cloth's typical one): the
    /// list predicts it at xa_i + k h u_i, k steps on.
    velocity: Vec<DVec3>,
    /// Per node, its velocity at the detection, m/s (from which the next detection tells how it changed);
    /// a pinned node's is that of its coming step.
    seen: Vec<DVec3>,
    /// Scratch: the velocities a detection predicts from (the state's, pinned nodes' their coming step's).
    ahead: Vec<DVec3>,
    /// Per node, whether it is pinned (inverse mass 0).
    pinned: Vec<bool>,
    /// Per node, its predicted motion over the list's horizon less the cloth's typical motion, m:
    /// K h (u_i - vf). The boxes of detection cover it; the difference of two nodes' is what the list's
    /// prediction lets them close in.
    sweep: Vec<DVec3>,
    /// Up to 256 of the cloth's triangles, evenly spaced (from which the horizon is chosen).
    sample: Vec<[u32; 3]>,
    /// Whether the current list predicts nodes by their own velocities (else all by the typical one).
    predicting: bool,
    /// How many steps lists lasted, on average (the typical velocity's, the predictions'; 0: none yet), and
    /// the lists since the last one of the kind not preferred.
    lives: [f64; 2],
    trial: u32,
    /// The longest horizon the next list of predictions may have, steps: twice what the last one lasted,
    /// or twice its horizon when it lasted all of it (0: no list of predictions yet, no limit).
    horizon_cap: f64,
    /// Lists between two trials of the kind not preferred, and whether the current list is one.
    every: u32,
    trying: bool,
    /// Steps the list may serve at most (K; unlimited without predictions), and steps passed since the
    /// detection.
    horizon: u64,
    since: u64,
    /// The step, s (from [`SelfCollision::begin`]).
    h: f64,
    /// Per node, the squared bounds of its quick per-step test (see [`SelfCollision::respond`]), a little
    /// short: |x - y(k+1)| and |v - u|.
    quick: Vec<[f64; 2]>,
    /// Per hot triangle of the last detection, the largest skin of its nodes, m (others: stale).
    tri_skin: Vec<f64>,
    /// Positions at the start of the step, m, at the listed primitives' nodes (at a detection every node's,
    /// until the detection makes them the anchor).
    start: Vec<DVec3>,
    /// Positions at the last detection, m.
    anchor: Vec<DVec3>,
    grid: Grid,
    /// The cloth's grid patches, which leave provably contact-free triangles out of detection.
    patches: Patches,
    boxes: Vec<Aabb>,
    /// The hot triangles' nodes, in the order of `boxes`.
    hot_nodes: Vec<[u32; 3]>,
    diagonals: Vec<Diagonals>,
    /// Candidate triangle pairs of the last detection.
    pairs: Vec<(u32, u32)>,
    /// The listed primitives: (kind, nodes), sorted and unique.
    list: Vec<(u8, [u32; 4])>,
    /// Scratch: the listed primitives as keys ([`listed`]) while detection sorts them.
    keys: Vec<u128>,
    /// The listed primitives evaluated at the start of the step, in the list's order.
    contacts: Vec<Contact>,
    /// The nodes of the listed primitives, ascending, and per such node `node_start[k]..node_start[k + 1]`
    /// of `node_items`: (contact * 4 + slot), ascending.
    touched: Vec<u32>,
    node_start: Vec<u32>,
    node_items: Vec<u32>,
    /// Per node of the cloth, its place in `touched` (u32::MAX: none).
    rank: Vec<u32>,
    /// Scratch: per contact slot, its push; per contact its allowance (bound.rs); per touched node its position
    /// before the response.
    push: Vec<DVec3>,
    /// Per contact, whether it pushed in the current pass (its slots of `push` hold this pass's pushes).
    live: Vec<bool>,
    budget: Vec<f64>,
    before: Vec<DVec3>,
}

fn edges_of(t: [u32; 3]) -> [(u32, u32); 3] {
    let e = |a: u32, b: u32| if a < b { (a, b) } else { (b, a) };
    [e(t[0], t[1]), e(t[1], t[2]), e(t[2], t[0])]
}

impl SelfCollision {
    /// Self-collision with this thickness (m) and friction coefficient.
    pub fn new(thickness: f64, friction: f64) -> SelfCollision {
        SelfCollision { thickness, friction, stale: true, predicting: true, ..SelfCollision::default() }
    }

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

    /// The same for `cloth`: choosing its lists' horizon from up to 256 of its triangles, evenly spaced, and
    /// knowing its pinned nodes.
    pub fn for_cloth(mut self, cloth: &Cloth) -> SelfCollision {
        let triangles = &cloth.triangles;
        self.sample = triangles.iter().step_by(triangles.len().div_ceil(256).max(1)).copied().collect();
        self.pinned = cloth.inv_mass.iter().map(|&m| m == 0.0).collect();
        self
    }

    /// The largest reach d + s_i over the nodes of the current list, m.
    pub fn reach(&self) -> f64 {
        self.thickness + self.skins.iter().copied().fold(0.0, f64::max)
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

    /// Triangles that entered the last detection's broad phase (the rest were certified: patches.rs).
    pub fn hot_triangles(&self) -> usize {
        self.patches.hot.len()
    }

    /// Makes the next step rebuild the list (benchmarks; a changed cloth): call before [`SelfCollision::begin`].
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    /// The listed primitives evaluated at the start of the last step, in their total order.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// The broad and narrow phase on the start-of-step positions when the list is stale, then the listed
    /// primitives evaluated at the start of the step.
    pub fn detect(&mut self, cloth: &Cloth) {
        if self.stale {
            self.rebuild(cloth);
        }
        let x0 = &self.start;
        self.contacts.clear();
        self.contacts.extend(self.list.iter().map(|&(kind, nodes)| evaluate(kind, nodes, x0)));
    }

    /// Detection: the list of primitives within reach at the anchor (the start of this step).
    fn rebuild(&mut self, cloth: &Cloth) {
        self.stale = false;
        self.detections += 1;
        // The start of this step becomes the anchor (swapped, not copied: `start` is read only at the listed
        // primitives' nodes, refilled below).
        std::mem::swap(&mut self.anchor, &mut self.start);
        let tris = &cloth.triangles;
        if self.shortest == 0.0 {
            let structural = cloth.springs.kind.iter().zip(&cloth.springs.rest);
            let rest = structural.filter(|(k, _)| **k == SpringKind::Structural).map(|(_, &r)| r);
            self.shortest = rest.fold(f64::INFINITY, f64::min);
            if !self.shortest.is_finite() {
                let x = &self.anchor;
                let edges = tris.iter().flat_map(|t| edges_of(*t));
                self.shortest = edges.map(|(a, b)| x[a as usize].distance(x[b as usize])).fold(f64::INFINITY, f64::min);
            }
        }
        let d = self.thickness;
        let floor = 0.25 * d;
        let cap = (0.6 * self.shortest - d).max(floor);
        // Each node's skin covers at least its coming step twice over (so the list serves it), however fast:
        // the cap only keeps a resting cloth's own neighbourhood (non-neighbour triangles about 0.7 e apart)
        // out of the list.
        // When the fastest node's own two steps already pass the cap, the list cannot outlive the coming step
        // (that node alone ends it), and larger skins elsewhere would only lengthen it: then every node takes
        // just its own coming step twice over.
        let fastest = self.wander.iter().copied().fold(0.0, f64::max);
        let steps = if 4.0 * fastest > cap { 4.0 } else { 2.0 * SKIN_STEPS };
        self.skins.clear();
        self.skins.extend(self.wander.iter().map(|&l| (steps * l).min(cap).max(4.0 * l).max(floor)));
        // The quick test's bounds, squared: a node with |x - y(k+1)| <= T / 2 and |v - u| <= T / (4 h) ends
        // no list ([`surely_stays`]) and, as T < H, needs no bound. Each is shrunk by 1e-9 against rounding:
        // a node the exact test would act on is always flagged.
        let h = self.h;
        let down = |b: f64| b * b * (1.0 - 1e-9);
        self.quick.clear();
        self.quick.extend(self.skins.iter().map(|&s| {
            let t = (0.5 * s).min(0.4 * (d + s));
            let speed = if h > 0.0 { down(t / (4.0 * h)) } else { 0.0 };
            [down(0.5 * t), speed]
        }));
        let skins = &self.skins;
        let top = |nodes: &[u32]| nodes.iter().map(|&i| skins[i as usize]).fold(0.0, f64::max);
        let (x0, sweep) = (&self.anchor, &self.sweep);
        let p = |i: u32| x0[i as usize];
        // Where the prediction takes a node at the list's horizon, less the cloth's typical motion.
        let q = |i: u32| x0[i as usize] + sweep[i as usize];
        // (Without predictions nothing sweeps: `sweep` is empty, and the boxes, diagonals and reaches are
        // the anchor's alone.)
        let moving = !sweep.is_empty();
        // Only the hot triangles (patches.rs: the rest provably holds no primitive within reach) enter the
        // broad phase, and a pair of them inside one certified rectangle of patches is dropped.
        self.patches.classify(cloth, x0, sweep, d, skins);
        // Per hot triangle, the largest skin of its nodes (only hot triangles are read below).
        self.tri_skin.resize(tris.len(), 0.0);
        for &t in &self.patches.hot {
            self.tri_skin[t as usize] = top(&tris[t as usize]);
        }
        let (hot, patches, tri_skin) = (&self.patches.hot, &self.patches, &self.tri_skin);
        self.boxes.clear();
        self.boxes.extend(hot.iter().map(|&t| {
            let margin = 0.5 * (d + tri_skin[t as usize]);
            let t = tris[t as usize];
            let now = Aabb::of_triangle(p(t[0]), p(t[1]), p(t[2]), margin);
            if moving {
                now.join(&Aabb::of_triangle(q(t[0]), q(t[1]), q(t[2]), margin))
            } else {
                now
            }
        }));
        self.diagonals.clear();
        self.diagonals.extend(hot.iter().map(|&t| {
            let t = tris[t as usize];
            if moving {
                Diagonals::of([p(t[0]), p(t[1]), p(t[2]), q(t[0]), q(t[1]), q(t[2])])
            } else {
                Diagonals::of([p(t[0]), p(t[1]), p(t[2])])
            }
        }));
        // A pair of boxes that overlap may still lie R apart along a diagonal (on a grid, triangles of
        // touching cells that share no node are 0.7 cells apart): a separating diagonal drops the pair.
        let diagonals = &self.diagonals;
        let keep = |i: u32, j: u32| {
            let (ti, tj) = (hot[i as usize], hot[j as usize]);
            let reach = d + 0.5 * (tri_skin[ti as usize] + tri_skin[tj as usize]);
            !diagonals[i as usize].apart(&diagonals[j as usize], DIAGONAL_SEPARATION * reach)
                && !patches.certified(ti, tj)
        };
        self.hot_nodes.clear();
        self.hot_nodes.extend(hot.iter().map(|&t| tris[t as usize]));
        self.grid.pairs(&self.boxes, &self.hot_nodes, keep, &mut self.pairs);
        // Back to triangle ids.
        for pair in &mut self.pairs {
            *pair = (hot[pair.0 as usize], hot[pair.1 as usize]);
        }
        // Every primitive of every pair closer than its reach d + (s_1 + s_2) / 2 (s: the largest skin of each
        // side's nodes); one primitive is reached from several pairs (a node from each triangle around it),
        // so the list is sorted and made unique after.
        // A pair's six nodes are read once (its first triangle's at slots 0..3, the second's at 3..6): their
        // places, skins and sweeps.
        let narrow = |pairs: &[(u32, u32)], list: &mut Vec<u128>| {
            for &(i, j) in pairs {
                let (ti, tj) = (tris[i as usize], tris[j as usize]);
                let id = [ti[0], ti[1], ti[2], tj[0], tj[1], tj[2]];
                let at = id.map(p);
                let skin = id.map(|k| skins[k as usize]);
                let sw = if moving { id.map(|k| sweep[k as usize]) } else { [DVec3::ZERO; 6] };
                let top = |slots: &[usize]| slots.iter().map(|&s| skin[s]).fold(0.0, f64::max);
                // The most the prediction lets a primitive of the nodes at slots `a` and one of those at `b`
                // close in over the horizon.
                let spread = |a: &[usize], b: &[usize]| {
                    if !moving {
                        return 0.0;
                    }
                    let mut most = 0.0f64;
                    for &s in a {
                        for &t in b {
                            most = most.max(sw[s].distance_squared(sw[t]));
                        }
                    }
                    most.sqrt()
                };
                const FIRST: [usize; 3] = [0, 1, 2];
                const SECOND: [usize; 3] = [3, 4, 5];
                let reach = d + 0.5 * (tri_skin[i as usize] + tri_skin[j as usize]) + spread(&FIRST, &SECOND);
                if separated([at[0], at[1], at[2]], [at[3], at[4], at[5]], reach) {
                    continue;
                }
                let boxes = [FIRST, SECOND].map(|t| {
                    let (a, b, c) = (at[t[0]], at[t[1]], at[t[2]]);
                    (a.min(b).min(c), a.max(b).max(c))
                });
                for (node_tri, tri, (lo, hi)) in [(FIRST, SECOND, boxes[1]), (SECOND, FIRST, boxes[0])] {
                    let side = top(&tri);
                    for q in node_tri {
                        let reach = d + 0.5 * (skin[q] + side) + spread(&[q], &tri);
                        // Farther than the reach from the triangle's box: farther from the triangle.
                        if box_gap(at[q], at[q], lo, hi) >= reach {
                            continue;
                        }
                        if point_triangle(at[q], at[tri[0]], at[tri[1]], at[tri[2]]).distance < reach {
                            list.push(listed(0, [id[q], id[tri[0]], id[tri[1]], id[tri[2]]]));
                        }
                    }
                }
                // Each triangle's edges (ends in ascending node order), and whether the edge's box comes within
                // the pair's reach of the other triangle's box: the pair's reach is at least every edge
                // pair's (its skins and sweeps are maxima over more nodes), and the other triangle's box holds
                // each of its edges' boxes, so an edge farther than that lists nothing.
                let edge = |s: usize, t: usize| if id[s] < id[t] { [s, t] } else { [t, s] };
                let edges = [[edge(0, 1), edge(1, 2), edge(2, 0)], [edge(3, 4), edge(4, 5), edge(5, 3)]];
                let near = |e: [usize; 2], (lo, hi): (DVec3, DVec3)| {
                    box_gap(at[e[0]].min(at[e[1]]), at[e[0]].max(at[e[1]]), lo, hi) < reach
                };
                let near_first = edges[0].map(|e| near(e, boxes[1]));
                let near_second = edges[1].map(|e| near(e, boxes[0]));
                for (k1, e1) in edges[0].into_iter().enumerate() {
                    if !near_first[k1] {
                        continue;
                    }
                    for (k2, e2) in edges[1].into_iter().enumerate() {
                        if !near_second[k2] {
                            continue;
                        }
                        let (e1, e2) =
                            if (id[e1[0]], id[e1[1]]) < (id[e2[0]], id[e2[1]]) { (e1, e2) } else { (e2, e1) };
                        let reach = d + 0.5 * (top(&e1) + top(&e2)) + spread(&e1, &e2);
                        let (a, b, c, e) = (at[e1[0]], at[e1[1]], at[e2[0]], at[e2[1]]);
                        if box_gap(a.min(b), a.max(b), c.min(e), c.max(e)) >= reach {
                            continue;
                        }
                        if edge_edge(a, b, c, e).distance < reach {
                            list.push(listed(1, [id[e1[0]], id[e1[1]], id[e2[0]], id[e2[1]]]));
                        }
                    }
                }
            }
        };
        // In chunks on rayon's pool (a pair is heavy enough that a few hundred pay for waking it),
        // concatenated in chunk order and sorted: the same list on any thread count.
        // Each primitive as one 128-bit key (see [`listed`]), sorted as numbers: the list's total order.
        assert!(self.anchor.len() <= 1 << 31, "self-collision keys hold node indices below 2^31");
        let mut keys = std::mem::take(&mut self.keys);
        keys.clear();
        if self.pairs.len() <= NARROW_CHUNK {
            narrow(&self.pairs, &mut keys);
        } else {
            let parts: Vec<Vec<u128>> = self
                .pairs
                .par_chunks(NARROW_CHUNK)
                .map(|chunk| {
                    let mut part = Vec::new();
                    narrow(chunk, &mut part);
                    part
                })
                .collect();
            for part in parts {
                keys.extend_from_slice(&part);
            }
        }
        // (A long list on rayon's pool: a total order has one sorted arrangement, whatever the threads.)
        if keys.len() > PARALLEL_SORT {
            keys.par_sort_unstable();
        } else {
            keys.sort_unstable();
        }
        keys.dedup();
        self.list.clear();
        self.list.extend(keys.iter().map(|&k| unlisted(k)));
        self.keys = keys;
        // Per touched node, its primitives' slots by counting sort, ascending: the nodes are marked, then
        // ranked in ascending order (`rank`, per node of the cloth; u32::MAX: not listed).
        let nodes = self.anchor.len();
        self.rank.clear();
        self.rank.resize(nodes, u32::MAX);
        for (_, list_nodes) in &self.list {
            for &i in list_nodes {
                self.rank[i as usize] = 0;
            }
        }
        self.touched.clear();
        self.touched.extend((0..nodes as u32).filter(|&i| self.rank[i as usize] == 0));
        for (k, &i) in self.touched.iter().enumerate() {
            self.rank[i as usize] = k as u32;
        }
        let n = self.touched.len();
        let rank = &self.rank;
        self.node_start.clear();
        self.node_start.resize(n + 1, 0);
        for (_, list_nodes) in &self.list {
            for &i in list_nodes {
                self.node_start[rank[i as usize] as usize + 1] += 1;
            }
        }
        for k in 0..n {
            self.node_start[k + 1] += self.node_start[k];
        }
        self.node_items.clear();
        self.node_items.resize(self.node_start[n] as usize, 0);
        let mut fill = self.node_start[..n].to_vec();
        for (c, (_, list_nodes)) in self.list.iter().enumerate() {
            for (k, &i) in list_nodes.iter().enumerate() {
                let r = rank[i as usize] as usize;
                self.node_items[fill[r] as usize] = (c * 4 + k) as u32;
                fill[r] += 1;
            }
        }
        self.start.resize(self.anchor.len(), DVec3::ZERO);
        for &i in &self.touched {
            self.start[i as usize] = self.anchor[i as usize];
        }
    }

    /// The response: pushes contacts to `thickness` with friction, then bounds every free node's motion so
    /// nothing tunnels; velocities follow the position changes over `h` (s). Every node it may move is
    /// noted in `journal` first, in ascending order.
    pub fn respond(
        &mut self,
        cloth: &Cloth,
        x: &mut [DVec3],
        v: &mut [DVec3],
        h: f64,
        journal: &mut Journal,
    ) -> SelfReport {
        let (x0, anchor) = (&self.start, &self.anchor);
        let im = &cloth.inv_mass;
        let mut report = SelfReport { pairs: self.pairs.len(), contacts: 0 };
        self.before.clear();
        self.before.extend(self.touched.iter().map(|&i| x[i as usize]));
        for &i in &self.touched {
            journal.note(i as usize, x[i as usize], v[i as usize]);
        }
        let noted = journal.entries.len();
        // A contact's four pushes are written only when it is active in the pass (`live`), so nothing else of
        // `push` is cleared or read.
        if self.push.len() < self.contacts.len() * 4 {
            self.push.resize(self.contacts.len() * 4, DVec3::ZERO);
        }
        self.live.clear();
        self.live.resize(self.contacts.len(), false);
        for pass in 0..PASSES {
            let mut active = 0;
            for (c, contact) in self.contacts.iter().enumerate() {
                self.live[c] = false;
                if contact.n == DVec3::ZERO {
                    continue;
                }
                let mut u = DVec3::ZERO;
                let mut r = DVec3::ZERO;
                let mut weight = 0.0;
                for k in 0..4 {
                    let i = contact.nodes[k] as usize;
                    u += contact.w[k] * x[i];
                    r += contact.w[k] * (x[i] - x0[i]);
                    weight += contact.w[k] * contact.w[k] * im[i];
                }
                let g = u.dot(contact.n);
                if g >= self.thickness || weight == 0.0 {
                    continue;
                }
                active += 1;
                let delta = self.thickness - g;
                let rt = r - r.dot(contact.n) * contact.n;
                let slide = rt.length();
                let cut = if slide > 0.0 { (self.friction * delta / slide).min(1.0) } else { 0.0 };
                let step = (delta * contact.n - cut * rt) / weight;
                for k in 0..4 {
                    self.push[c * 4 + k] = step * (contact.w[k] * im[contact.nodes[k] as usize]);
                }
                self.live[c] = true;
            }
            if pass == 0 {
                report.contacts = active;
            }
            if active == 0 {
                break;
            }
            for (k, &i) in self.touched.iter().enumerate() {
                let items = &self.node_items[self.node_start[k] as usize..self.node_start[k + 1] as usize];
                let mut sum = DVec3::ZERO;
                let mut count = 0u32;
                for &item in items {
                    let d = self.push[item as usize];
                    if self.live[item as usize / 4] && d != DVec3::ZERO {
                        sum += d;
                        count += 1;
                    }
                }
                if count > 0 {
                    x[i as usize] += sum / count as f64;
                }
            }
        }
        for (k, &i) in self.touched.iter().enumerate() {
            v[i as usize] += (x[i as usize] - self.before[k]) / h;
        }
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
        report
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

/// Slightly more than sqrt(2): the diagonals below are not unit vectors, so a gap of sqrt(2) R along one
/// is a gap of R along the unit direction (and the surplus keeps rounding on the safe side).
const DIAGONAL_SEPARATION: f64 = 1.414_22;

/// A triangle's extent along the six diagonals x + y, x - y, x + z, x - z, y + z, y - z (with the box, an
/// 18-sided bounding polytope: Klosowski et al. 1998): `lo[k]..hi[k]`, m.
#[derive(Clone, Copy, Debug, Default)]
struct Diagonals {
    lo: [f64; 6],
    hi: [f64; 6],
}

impl Diagonals {
    #[inline(always)]
    fn of<const N: usize>(p: [DVec3; N]) -> Diagonals {
        let mut d = Diagonals { lo: [f64::INFINITY; 6], hi: [f64::NEG_INFINITY; 6] };
        for q in p {
            let a = [q.x + q.y, q.x - q.y, q.x + q.z, q.x - q.z, q.y + q.z, q.y - q.z];
            for (k, a) in a.into_iter().enumerate() {
                d.lo[k] = d.lo[k].min(a);
                d.hi[k] = d.hi[k].max(a);
            }
        }
        d
    }

    /// True when some diagonal separates the two by at least `gap` (in its own, unnormalised, units).
    #[inline(always)]
    fn apart(&self, o: &Diagonals, gap: f64) -> bool {
        (0..6).any(|k| o.lo[k] - self.hi[k] >= gap || self.lo[k] - o.hi[k] >= gap)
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

/// True when the triangles `a` and `b` lie at least `reach` (m) apart along the line through their centroids
/// or along either one's normal, so that none of their primitives is closer than `reach`: every point of a
/// primitive is a convex combination of its triangle's corners, so its projection on a unit axis lies within
/// the corners' projections, and the distance of two points is at least the distance of their projections.
/// (A surplus of 1e-9 of the figures involved keeps rounding on the safe side.)
fn separated(a: [DVec3; 3], b: [DVec3; 3], reach: f64) -> bool {
    let (ca, cb) = ((a[0] + a[1] + a[2]) / 3.0, (b[0] + b[1] + b[2]) / 3.0);
    let slack = 1e-9 * (reach + ca.abs().max_element() + cb.abs().max_element() + (ca - cb).length());
    let gap = |axis: DVec3| {
        let l = axis.length();
        if l == 0.0 || !l.is_finite() {
            return 0.0;
        }
        let u = axis / l;
        let (pa, pb) = (a.map(|q| u.dot(q)), b.map(|q| u.dot(q)));
        let (lo_a, hi_a) = (pa[0].min(pa[1]).min(pa[2]), pa[0].max(pa[1]).max(pa[2]));
        let (lo_b, hi_b) = (pb[0].min(pb[1]).min(pb[2]), pb[0].max(pb[1]).max(pb[2]));
        (lo_b - hi_a).max(lo_a - hi_b)
    };
    let need = reach + slack;
    gap(cb - ca) >= need
        || gap((a[1] - a[0]).cross(a[2] - a[0])) >= need
        || gap((b[1] - b[0]).cross(b[2] - b[0])) >= need
}

/// A listed primitive (`kind`, `nodes`) as one number whose order is the list's total order (kind, then
/// the nodes in turn): the kind in the top bit, then each node in 32 bits, the first in bits 96-126 (node
/// indices are below 2^31: a cloth of 2^31 nodes would need 48 GB for its positions alone).
#[inline(always)]
fn listed(kind: u8, nodes: [u32; 4]) -> u128 {
    debug_assert!(kind < 2 && nodes[0] < 1 << 31);
    (kind as u128) << 127
        | (nodes[0] as u128) << 96
        | (nodes[1] as u128) << 64
        | (nodes[2] as u128) << 32
        | nodes[3] as u128
}

/// The primitive of a key of [`listed`].
#[inline(always)]
fn unlisted(key: u128) -> (u8, [u32; 4]) {
    let kind = (key >> 127) as u8;
    let node = |shift: u32| ((key >> shift) as u32) & if shift == 96 { 0x7fff_ffff } else { u32::MAX };
    (kind, [node(96), node(64), node(32), node(0)])
}

/// A listed primitive evaluated at `x`: its weights, normal and distance.
fn evaluate(kind: u8, nodes: [u32; 4], x: &[DVec3]) -> Contact {
    let p = |i: u32| x[i as usize];
    let (w, n, distance) = if kind == 0 {
        let [q, a, b, c] = nodes;
        let r = point_triangle(p(q), p(a), p(b), p(c));
        let face = (p(b) - p(a)).cross(p(c) - p(a));
        ([1.0, -r.bary[0], -r.bary[1], -r.bary[2]], normal(p(q) - r.point, face), r.distance)
    } else {
        let [a, b, c, d] = nodes.map(p);
        let r = edge_edge(a, b, c, d);
        ([1.0 - r.s, r.s, -(1.0 - r.t), -r.t], normal(r.c1 - r.c2, (b - a).cross(d - c)), r.distance)
    };
    Contact { kind, nodes, w, n: n.unwrap_or(DVec3::ZERO), distance }
}

/// The distance between the boxes `[lo1, hi1]` and `[lo2, hi2]` (0 when they overlap), m: a lower bound on
/// the distance of anything inside them.
fn box_gap(lo1: DVec3, hi1: DVec3, lo2: DVec3, hi2: DVec3) -> f64 {
    (lo2 - hi1).max(lo1 - hi2).max(DVec3::ZERO).length()
}

/// The unit direction of `d`, or of `fallback` (a face normal or an edge cross product, which fixes the
/// line but not the side) when `d` is too short to have one; `None` when neither has a direction.
fn normal(d: DVec3, fallback: DVec3) -> Option<DVec3> {
    let l = d.length();
    if l > 1e-12 {
        return Some(d / l);
    }
    let f = fallback.length();
    (f > 0.0).then(|| fallback / f)
}

#[cfg(test)]
mod tests {
    use super::neighbours::share_vertex;
    use super::*;
    use crate::cloth::SpringKind;

    /// Keys of listed primitives come back as they went in, and sort as the primitives do (kind, then the
    /// nodes in turn), including at the largest node index.
    #[test]
    fn listed_keys_keep_the_primitives_and_their_order() {
        let top = (1u32 << 31) - 1;
        let mut prims = vec![
            (1u8, [0u32, 0, 0, 0]),
            (0, [top, top, u32::MAX, u32::MAX]),
            (0, [3, 9, 1, 2]),
            (0, [3, 9, 1, 1]),
            (1, [3, 0, u32::MAX, 7]),
            (0, [0, u32::MAX, 0, 0]),
            (1, [top, 0, 0, 0]),
            (0, [4, 0, 0, 0]),
        ];
        let mut uniform = crate::testing::uniform(17);
        for _ in 0..200 {
            let mut n = || (uniform() * 40.0) as u32;
            prims.push(((n() % 2) as u8, [n(), n(), n(), n()]));
        }
        let mut keys: Vec<u128> = prims.iter().map(|&(k, n)| listed(k, n)).collect();
        for (key, prim) in keys.iter().zip(&prims) {
            assert_eq!(unlisted(*key), *prim);
        }
        keys.sort_unstable();
        prims.sort_unstable();
        assert_eq!(keys.iter().map(|&k| unlisted(k)).collect::<Vec<_>>(), prims);
    }

    /// Two separate triangles, one above the other: a cloth of two layers.
    fn layers(gap: f64) -> (Cloth, Vec<DVec3>) {
        let x = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(0.1, gap, 0.1),
            DVec3::new(1.1, gap, 0.1),
            DVec3::new(0.1, gap, 1.1),
        ];
        let springs = vec![(0, 1, SpringKind::Structural, 1.0)];
        (Cloth::from_parts(vec![1.0; 6], springs, &x, vec![[0, 1, 2], [3, 4, 5]]), x)
    }

    /// By brute force over all pairs of triangles sharing no node, two lists of primitives: those closer
    /// than their reach at some point of the horizon (sampled: the nodes moved on by 0, 1/16, ..., 16/16
    /// of their sweeps), which detection must list; and those closer than their reach plus what the sweeps
    /// let them close at the anchor, outside which detection lists nothing.
    fn brute_force_lists(
        cloth: &Cloth,
        x: &[DVec3],
        d: f64,
        skins: &[f64],
        sweep: &[DVec3],
    ) -> [Vec<(u8, [u32; 4])>; 2] {
        let tris = &cloth.triangles;
        let top = |nodes: &[u32]| nodes.iter().map(|&i| skins[i as usize]).fold(0.0, f64::max);
        let spread = |a: &[u32], b: &[u32]| {
            let pairs = a.iter().flat_map(|&i| b.iter().map(move |&j| (i, j)));
            pairs.map(|(i, j)| sweep[i as usize].distance(sweep[j as usize])).fold(0.0, f64::max)
        };
        let at = |i: u32, f: f64| x[i as usize] + f * sweep[i as usize];
        let node_triangle =
            |q: u32, t: [u32; 3], f: f64| point_triangle(at(q, f), at(t[0], f), at(t[1], f), at(t[2], f));
        let edges = |a: [u32; 2], b: [u32; 2], f: f64| edge_edge(at(a[0], f), at(a[1], f), at(b[0], f), at(b[1], f));
        let fractions: Vec<f64> = (0..=16).map(|k| k as f64 / 16.0).collect();
        let (mut needed, mut bound) = (Vec::new(), Vec::new());
        for (a, ta) in tris.iter().enumerate() {
            for tb in &tris[a + 1..] {
                if share_vertex(*ta, *tb) {
                    continue;
                }
                for (nodes, tri) in [(ta, tb), (tb, ta)] {
                    for &q in nodes {
                        let reach = d + 0.5 * (skins[q as usize] + top(tri));
                        let primitive = (0, [q, tri[0], tri[1], tri[2]]);
                        // (Outside the bound nothing comes within reach: the sampling is skipped there.)
                        if node_triangle(q, *tri, 0.0).distance < reach + spread(&[q], tri) {
                            bound.push(primitive);
                            if fractions.iter().any(|&f| node_triangle(q, *tri, f).distance < reach) {
                                needed.push(primitive);
                            }
                        }
                    }
                }
                for e1 in edges_of(*ta) {
                    for e2 in edges_of(*tb) {
                        let (e1, e2) = if e1 < e2 { (e1, e2) } else { (e2, e1) };
                        let (n1, n2) = ([e1.0, e1.1], [e2.0, e2.1]);
                        let reach = d + 0.5 * (top(&n1) + top(&n2));
                        let primitive = (1, [e1.0, e1.1, e2.0, e2.1]);
                        if edges(n1, n2, 0.0).distance < reach + spread(&n1, &n2) {
                            bound.push(primitive);
                            if fractions.iter().any(|&f| edges(n1, n2, f).distance < reach) {
                                needed.push(primitive);
                            }
                        }
                    }
                }
            }
        }
        for list in [&mut needed, &mut bound] {
            list.sort_unstable();
            list.dedup();
        }
        [needed, bound]
    }

    /// Detection (patches, grid, diagonals, narrow phase) lists every primitive that comes within reach over
    /// the list's horizon, and none beyond what the sweeps let close (both by brute force), on a flat, a wavy
    /// and a folded grid cloth with skins and sweeps that differ from node to node, and a second cloth
    /// beside it.
    #[test]
    fn detection_lists_what_brute_force_lists() {
        use crate::mesh::Mesh;
        let mesh = Mesh::grid([1.2, 0.8], [24, 16]);
        let shapes: [fn(DVec3) -> DVec3; 3] = [
            |p| p,
            |p| DVec3::new(p.x, 0.08 * (9.0 * p.x).sin() * (7.0 * p.z).cos(), p.z),
            |p| if p.x < 0.1 { p } else { DVec3::new(0.2 - p.x, -0.012, p.z + 0.3 * p.x * p.x) },
        ];
        for (k, shape) in shapes.iter().enumerate() {
            let a: Vec<DVec3> = mesh.vertices.iter().map(|&p| shape(p)).collect();
            let b: Vec<DVec3> = mesh.vertices.iter().map(|&p| shape(p) + DVec3::new(0.3, 0.015, 0.1)).collect();
            let part = |x: &[DVec3]| {
                Cloth::from_parts(
                    vec![1.0; x.len()],
                    vec![(0, 1, SpringKind::Structural, 1.0)],
                    x,
                    mesh.triangles.clone(),
                )
            };
            let cloth = Cloth::join(&[("a".into(), part(&a), &a), ("b".into(), part(&b), &b)]);
            let x: Vec<DVec3> = a.iter().chain(&b).copied().collect();
            // Velocities that differ from node to node (so do their sweeps); a first detection, then a
            // second a step on, where every node has wandered from its prediction by its own amount, which
            // gives it its own skin (some at the floor, some at the cap).
            let h = 0.01;
            let down = |i: usize| if i < a.len() { 1.0 } else { -1.0 };
            let v: Vec<DVec3> =
                (0..x.len()).map(|i| DVec3::new(0.0, down(i) * ((i * 7919) % 13) as f64 * 0.02, 0.0)).collect();
            let x1: Vec<DVec3> = (0..x.len())
                .map(|i| x[i] + h * v[i] + DVec3::new(0.0, ((i * 104_729) % 7) as f64 * 2e-6, 0.0))
                .collect();
            // The second cloth comes down onto the first, its nodes' velocities changed little (so they take
            // their own); the first one's changed, so they take the cloth's.
            let v1: Vec<DVec3> = (0..x.len())
                .map(|i| {
                    if i < a.len() {
                        DVec3::new(((i * 31) % 5) as f64 * 0.008, 0.0, 0.02)
                    } else {
                        v[i] + DVec3::new(((i * 31) % 5) as f64 * 1e-4, 0.0, 0.0)
                    }
                })
                .collect();
            // The second list of each kind: with predictions (their lists lasted long so far) and in one
            // frame (they did not).
            for predicting in [true, false] {
                let mut sc = SelfCollision::new(0.01, 0.3);
                sc.begin(&x, &v, &[], h);
                sc.detect(&cloth);
                sc.lives = if predicting { [1.0, 100.0] } else { [100.0, 1.0] };
                sc.invalidate();
                sc.begin(&x1, &v1, &[], h);
                sc.detect(&cloth);
                assert_eq!(sc.predicting, predicting);
                let still = vec![DVec3::ZERO; x1.len()];
                let sweep = if predicting { &sc.sweep } else { &still };
                let [needed, bound] = brute_force_lists(&cloth, &x1, 0.01, &sc.skins, sweep);
                let case = format!("shape {k}, predicting {predicting}");
                assert!(!needed.is_empty() || k == 0, "{case}: nothing within reach");
                let missing: Vec<_> = needed.iter().filter(|p| sc.list.binary_search(p).is_err()).take(5).collect();
                assert!(
                    missing.is_empty(),
                    "{case}: {} needed, {} listed; missing {missing:?}",
                    needed.len(),
                    sc.list.len()
                );
                let extra: Vec<_> = sc.list.iter().filter(|p| bound.binary_search(p).is_err()).take(5).collect();
                assert!(extra.is_empty(), "{case}: listed beyond the bound: {extra:?}");
                let spread =
                    sc.skins.iter().copied().fold(0.0, f64::max) - sc.skins.iter().copied().fold(1.0, f64::min);
                assert!(spread > 0.0, "{case}: the skins are all one");
                let spread = sweep.iter().map(|w| w.length()).fold(0.0, f64::max);
                assert_eq!(spread > 0.0, predicting, "{case}: sweeps {spread}");
            }
        }
    }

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

    #[test]
    fn a_fast_layer_does_not_tunnel_through_a_still_one() {
        // The upper triangle moves 1 m down in one step (far more than the thickness): it must stop above.
        let (cloth, x0) = layers(0.05);
        let mut sc = SelfCollision::new(0.01, 0.0);
        sc.begin(&x0, &[DVec3::ZERO; 6], &[], 0.01);
        let mut x = x0.clone();
        let mut v = vec![DVec3::ZERO; 6];
        for p in &mut x[3..6] {
            p.y -= 1.0;
        }
        sc.detect(&cloth);
        sc.respond(&cloth, &mut x, &mut v, 0.01, &mut Journal::default());
        for (i, p) in x.iter().enumerate().skip(3) {
            assert!(p.y > 0.0, "node {i} went through: {p}");
        }
    }

    #[test]
    fn close_layers_are_pushed_to_the_thickness_equally() {
        let (cloth, x0) = layers(0.004);
        let mut sc = SelfCollision::new(0.01, 0.0);
        sc.begin(&x0, &[DVec3::ZERO; 6], &[], 0.01);
        let mut x = x0.clone();
        let mut v = vec![DVec3::ZERO; 6];
        sc.detect(&cloth);
        let report = sc.respond(&cloth, &mut x, &mut v, 0.01, &mut Journal::default());
        assert!(report.contacts > 0 && report.pairs == 1, "{report:?}");
        // Opened to the thickness: the motion bound no longer cuts the push apart (it bounds only the
        // approach), and the Jacobi passes' averages of the contacts' pushes overshoot it by a few per cent.
        let gap = x[3].y - x[0].y;
        assert!(gap > 0.0099 && gap <= 0.0105, "gap {gap}");
        // Both layers give way: the lower one down, the upper one up, and the velocities say so.
        assert!(x[0].y < 0.0 && x[3].y > 0.004 && v[0].y < 0.0 && v[3].y > 0.0, "{x:?}");
    }

    #[test]
    fn friction_slows_a_slide_between_layers() {
        let slide = |mu: f64| {
            let (cloth, x0) = layers(0.008);
            let mut sc = SelfCollision::new(0.01, mu);
            sc.begin(&x0, &[DVec3::ZERO; 6], &[], 0.01);
            let mut x = x0.clone();
            let mut v = vec![DVec3::ZERO; 6];
            for p in &mut x[3..6] {
                p.x += 0.002;
            }
            sc.detect(&cloth);
            sc.respond(&cloth, &mut x, &mut v, 0.01, &mut Journal::default());
            (x[3].x - x[0].x) - 0.1
        };
        let (free, held) = (slide(0.0), slide(1.0));
        assert!((free - 0.002).abs() < 1e-9, "{free}");
        assert!(held < 0.5 * free, "friction {held} vs none {free}");
    }
}
