//! The energy ledger: where every joule went. Next to the energies of the state (kinetic, gravitational,
//! elastic; [`crate::measure::Energy`]) a run keeps two cumulative sums and one remainder, all in J:
//!
//! ```text
//! dissipated(t) = sum over steps of  h/2 (D(s_n) + D(s_n+1))          work removed by spring damping and
//!                 + sum of the energy the corrections take            air drag, and by the stretch limiter
//!                                                                     and collider contact (never decreases)
//! injected(t)   = sum over steps of  h/2 (I(s_n) + I(s_n+1))          work done on the cloth by the wind,
//!                 + the energy fixers and moving colliders give        by fixers and by moving colliders
//! drift(t)      = total(t) - total(0) + dissipated(t) - injected(t)   what the integrator itself created
//!                                                                     (> 0) or destroyed (< 0)
//! ```
//!
//! The rates at a state are the forces' power there, split into what they remove (D) and what they put in
//! (I), summed over free nodes: each force gives its share beside its law and [`crate::forces::power`]
//! adds them (spring damping, air drag, the wind; gravity, the springs' elasticity and bending are
//! conservative: their work is the change of the total). The ledger itself writes no force's power. The
//! step's work is the trapezoid rule over the states after two successive steps (one evaluation of the
//! rates per step), so it is second-order accurate in `h`, whatever the integrator.
//!
//! Within a frame the wind's share at a step's end comes from the next step's force pass, which computes
//! the same per-triangle terms at that very state (the integrators whose first pass is at the step's
//! start, [`crate::integrator::Integrator::start_pass`]): the step waits for it ([`Ledger::awaits_wind`],
//! [`Ledger::complete`]); after a frame's last step the ledger computes it itself
//! ([`Ledger::finish_wind`]), so the books are whole whenever they are read. Both ways give the same bits.
//!
//! The corrections ([`crate::corrections`]) are measured by the energy they change: before a correction
//! moves a node it notes the node's old position and velocity in a [`Journal`]; afterwards the change of
//! kinetic and gravitational energy of those nodes and of elastic energy of every spring touching them (and
//! of every vertex's bending whose curvature reads them, [`crate::bending`]) is exact (no step-size error):
//!
//! ```text
//! fixers              injected += dE            (the box's work; negative when it takes energy)
//! stretch limiter     dissipated += max(-dE, 0)  (a gain, which Provot's projection can give, stays in drift)
//! colliders           dE < 0: dissipated += -dE (contact and friction);  dE > 0 from a collider that
//!                     moves during the step: injected += dE (its push); dE > 0 from a still one stays in
//!                     drift (it does no work: the gain undoes the step's own error, e.g. symplectic Euler
//!                     losing h^2 g^2 m / 2 per step into a floor a resting cloth lies on)
//! self-collision      dissipated += max(-dE, 0)  (layer contact and friction; a gain stays in drift)
//! ```
//!
//! For a damped hanging cloth stepped with symplectic Euler at a stable step, |drift| stays a small fraction
//! of what was dissipated; explicit Euler's drift grows (it creates energy), implicit Euler's is negative
//! (numerical damping).

use crate::cloth::{Cloth, State};
use crate::corrections::{Correction, Journal};
use crate::forces::power::{node_power, pinned_springs, power, wind_power};
use crate::forces::{ForceParams, Power};
use crate::springs::Sweep;
use glam::DVec3;

/// The dissipation and injection rates at a state, W: the forces' power ([`Power`]).
pub type Rates = Power;

/// The cumulative ledger of one run (see the module docs).
#[derive(Clone, Debug)]
pub struct Ledger {
    /// Work removed so far, J (never decreases).
    pub dissipated: f64,
    /// Work put in so far, J.
    pub injected: f64,
    /// The total energy of the initial state, J.
    pub initial_total: f64,
    gravity: DVec3,
    /// The rates after the last step (the trapezoid's left end).
    last: Rates,
    /// The last step, booked but for the wind's share at its end: its h (s) and every other force's
    /// power there.
    waiting: Option<(f64, Power)>,
    /// Springs at each node: `springs[offsets[i]..offsets[i + 1]]`.
    offsets: Vec<u32>,
    springs: Vec<u32>,
    /// Per node and per spring: the stamp of the correction that last saw it (dedupes a journal).
    node_stamp: Vec<u32>,
    spring_stamp: Vec<u32>,
    stamp: u32,
    /// The old position of each node noted in the current correction.
    old_x: Vec<DVec3>,
    touched: Vec<u32>,
    /// The springs with a pinned end.
    pinned_springs: Vec<u32>,
    /// Physical bending: the positions before a correction, and the vertices seen.
    bend_x: Vec<DVec3>,
    bend_seen: Vec<bool>,
}

impl Ledger {
    /// An empty ledger for `cloth` starting at `state` (whose total energy is `initial_total`), with the
    /// forces `params` at t = 0.
    pub fn new(cloth: &Cloth, sweep: &Sweep, state: &State, params: &ForceParams, initial_total: f64) -> Ledger {
        let n = cloth.nodes();
        let s = &cloth.springs;
        let mut count = vec![0u32; n + 1];
        for i in 0..s.len() {
            count[s.a[i] as usize + 1] += 1;
            count[s.b[i] as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let offsets = count.clone();
        let mut fill = count;
        let mut springs = vec![0u32; 2 * s.len()];
        for i in 0..s.len() {
            for end in [s.a[i], s.b[i]] {
                springs[fill[end as usize] as usize] = i as u32;
                fill[end as usize] += 1;
            }
        }
        let pinned_springs = pinned_springs(cloth);
        Ledger {
            dissipated: 0.0,
            injected: 0.0,
            initial_total,
            gravity: params.gravity,
            last: power(cloth, sweep, params, &state.x, &state.v, &pinned_springs),
            waiting: None,
            pinned_springs,
            offsets,
            springs,
            node_stamp: vec![0; n],
            spring_stamp: vec![0; s.len()],
            stamp: 0,
            old_x: vec![DVec3::ZERO; n],
            touched: Vec::new(),
            bend_x: Vec::new(),
            bend_seen: Vec::new(),
        }
    }

    /// The dissipation and injection rates of the forces `params` at `state` (see the module docs), W.
    pub fn rates(&self, cloth: &Cloth, sweep: &Sweep, state: &State, params: &ForceParams) -> Rates {
        power(cloth, sweep, params, &state.x, &state.v, &self.pinned_springs)
    }

    /// What the integrator created or destroyed, J, given the total energy now.
    pub fn drift(&self, total: f64) -> f64 {
        total - self.initial_total + self.dissipated - self.injected
    }

    /// After a step of `h` (s), the corrections done: the forces' work over the step by the trapezoid rule,
    /// with the rates at the new state under `params` (the forces at the step's end).
    pub fn step(&mut self, cloth: &Cloth, sweep: &Sweep, state: &State, params: &ForceParams, h: f64) {
        let now = self.rates(cloth, sweep, state, params);
        self.book(h, now);
    }

    /// [`Ledger::step`], but when the wind blows its share at the new state is left to the next step's force
    /// pass, which computes it anyway: the step then waits ([`Ledger::awaits_wind`]) until
    /// [`Ledger::complete`] or [`Ledger::finish_wind`] gives it.
    pub fn step_awaiting_wind(&mut self, cloth: &Cloth, sweep: &Sweep, state: &State, params: &ForceParams, h: f64) {
        assert!(self.waiting.is_none(), "a step still waits for its wind");
        let nodes = node_power(cloth, sweep, params, &state.x, &state.v, &self.pinned_springs);
        if params.wind.blows() {
            self.waiting = Some((h, nodes));
        } else {
            self.book(h, nodes);
        }
    }

    /// True when the last step waits for the wind's power at its end.
    pub fn awaits_wind(&self) -> bool {
        self.waiting.is_some()
    }

    /// Books the waiting step with `wind`, the wind's power at its end (the state after it, under the
    /// forces at its end), W.
    pub fn complete(&mut self, wind: Power) {
        let (h, nodes) = self.waiting.take().expect("no step waits for its wind");
        self.book(h, nodes + wind);
    }

    /// Books the waiting step, if any, computing the wind's power at `state` under `params` (the state after
    /// it and the forces at its end) here.
    pub fn finish_wind(&mut self, cloth: &Cloth, state: &State, params: &ForceParams) {
        if self.waiting.is_some() {
            self.complete(wind_power(cloth, params, &state.x, &state.v));
        }
    }

    /// The trapezoid of a step of `h` ending at the rates `now`.
    fn book(&mut self, h: f64, now: Rates) {
        self.dissipated += 0.5 * h * (self.last.dissipated + now.dissipated);
        self.injected += 0.5 * h * (self.last.injected + now.injected);
        self.last = now;
    }

    /// Books what `correction` changed: the nodes in `journal` (their old states, noted before it moved
    /// them) against `state` (after it). Empties the journal.
    pub fn settle(&mut self, correction: Correction, cloth: &Cloth, journal: &mut Journal, state: &State) {
        let driven = std::mem::take(&mut journal.driven);
        if journal.entries.is_empty() {
            return;
        }
        let de = self.change(cloth, journal, state);
        journal.entries.clear();
        match correction {
            Correction::Fixers => self.injected += de,
            Correction::StretchLimit => self.dissipated += (-de).max(0.0),
            Correction::Colliders => {
                if de < 0.0 {
                    self.dissipated -= de;
                } else if driven {
                    self.injected += de;
                }
            }
            // Layers pushed apart with friction take energy; a gain (a push out of a contact) stays in
            // the drift.
            Correction::SelfCollision => self.dissipated += (-de).max(0.0),
        }
    }

    /// The energy change, J, of the nodes in `journal` and the springs touching them.
    fn change(&mut self, cloth: &Cloth, journal: &Journal, state: &State) -> f64 {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.node_stamp.iter_mut().for_each(|s| *s = u32::MAX);
            self.spring_stamp.iter_mut().for_each(|s| *s = u32::MAX);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        let (m, g) = (&cloth.mass, self.gravity);
        let mut de = 0.0;
        self.touched.clear();
        // The first note of a node holds its state before the correction.
        for &(i, x0, v0) in &journal.entries {
            let i = i as usize;
            if self.node_stamp[i] == stamp {
                continue;
            }
            self.node_stamp[i] = stamp;
            self.old_x[i] = x0;
            let (x1, v1) = (state.x[i], state.v[i]);
            if x1 == x0 && v1 == v0 {
                // Noted but not moved (a correction notes the nodes it may move).
                continue;
            }
            self.touched.push(i as u32);
            de += 0.5 * m[i] * (v1.length_squared() - v0.length_squared()) - m[i] * g.dot(x1 - x0);
        }
        let s = &cloth.springs;
        let old = |j: usize, node_stamp: &[u32], old_x: &[DVec3]| {
            if node_stamp[j] == stamp {
                old_x[j]
            } else {
                state.x[j]
            }
        };
        for &i in &self.touched {
            let (lo, hi) = (self.offsets[i as usize] as usize, self.offsets[i as usize + 1] as usize);
            for &k in &self.springs[lo..hi] {
                let k = k as usize;
                if self.spring_stamp[k] == stamp {
                    continue;
                }
                self.spring_stamp[k] = stamp;
                let (a, b) = (s.a[k] as usize, s.b[k] as usize);
                let l1 = state.x[a].distance(state.x[b]);
                let l0 = old(a, &self.node_stamp, &self.old_x).distance(old(b, &self.node_stamp, &self.old_x));
                let r = s.rest[k];
                de += 0.5 * s.stiffness[k] * ((l1 - r) * (l1 - r) - (l0 - r) * (l0 - r));
            }
        }
        if !cloth.bending.is_empty() && !self.touched.is_empty() {
            // The vertices whose curvature reads a moved node, before and after.
            let after = cloth.bending.energy_near(&self.touched, &state.x, &mut self.bend_seen);
            self.bend_x.clear();
            self.bend_x.extend_from_slice(&state.x);
            for &i in &self.touched {
                self.bend_x[i as usize] = self.old_x[i as usize];
            }
            let before = cloth.bending.energy_near(&self.touched, &self.bend_x, &mut self.bend_seen);
            de += after - before;
        }
        de
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::{AirDrag, SpringPattern, Stiffness};
    use crate::forces::Precision;
    use crate::keyframes::wind::WindNow;
    use crate::measure::Energy;
    use crate::mesh::Mesh;

    /// The rates as the ledger takes them.
    fn rates(cloth: &Cloth, sweep: &Sweep, state: &State, p: &ForceParams) -> Rates {
        power(cloth, sweep, p, &state.x, &state.v, &pinned_springs(cloth))
    }

    /// A 4 x 3 cell grid, node 0 pinned, slightly displaced and moving; forces without wind.
    fn fixture() -> (Cloth, State, ForceParams) {
        let mesh = Mesh::grid([0.4, 0.3], [4, 3]);
        let k = Stiffness { structural: 1000.0, shear: 800.0, bending: 300.0 };
        let mut cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, SpringPattern::Stencil);
        cloth.inv_mass[0] = 0.0;
        let x = mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.01 * DVec3::splat((i as f64).sin())).collect();
        let v = (0..mesh.vertices.len()).map(|i| DVec3::new((i as f64 * 0.1).cos(), 0.3, -(i as f64).sin())).collect();
        let p = ForceParams {
            gravity: DVec3::new(0.0, -9.81, 0.0),
            damping: 2.0,
            wind: WindNow::default(),
            precision: Precision::F64,
        };
        (cloth, State { x, v }, p)
    }

    #[test]
    fn spring_damping_dissipates_d_times_the_relative_speed_squared_and_a_pinned_end_injects() {
        let (cloth, state, p) = fixture();
        let s = &cloth.springs;
        let (mut diss, mut inj) = (0.0, 0.0);
        let mut power = 0.0; // F . v over the free nodes, straight from the spring law
        for k in 0..s.len() {
            let (a, b) = (s.a[k] as usize, s.b[k] as usize);
            let u = (state.x[a] - state.x[b]).normalize();
            let rel = (state.v[a] - state.v[b]).dot(u);
            diss += 2.0 * rel * rel;
            let fa = -2.0 * rel * u;
            for (node, f) in [(a, fa), (b, -fa)] {
                if cloth.inv_mass[node] != 0.0 {
                    power += f.dot(state.v[node]);
                } else {
                    inj += -f.dot(state.v[node]);
                }
            }
        }
        let r = rates(&cloth, &Sweep::list(&cloth), &state, &p);
        assert!((r.dissipated - diss).abs() <= 1e-12 * diss, "{} vs {diss}", r.dissipated);
        assert!((r.injected - inj).abs() <= 1e-12 * diss, "{} vs {inj}", r.injected);
        // What the springs' damping does to the free nodes is exactly the injected minus the dissipated.
        assert!((power - (r.injected - r.dissipated)).abs() <= 1e-12 * diss);
    }

    /// Each spring its own d (several cloths that differ): each term weighs with its spring's d, and the
    /// books still balance against the spring law's power with that d.
    #[test]
    fn springs_with_their_own_damping_dissipate_each_with_its_own_d() {
        let (mut cloth, state, p) = fixture();
        let per: Vec<f64> = (0..cloth.springs.len()).map(|k| 0.5 + 0.25 * (k % 7) as f64).collect();
        cloth.spring_damping = Some(per.clone());
        let s = &cloth.springs;
        let (mut diss, mut inj, mut power) = (0.0, 0.0, 0.0);
        #[allow(clippy::needless_range_loop)] // several arrays indexed alike
        for k in 0..s.len() {
            let (a, b) = (s.a[k] as usize, s.b[k] as usize);
            let u = (state.x[a] - state.x[b]).normalize();
            let rel = (state.v[a] - state.v[b]).dot(u);
            diss += per[k] * rel * rel;
            let fa = crate::forces::spring_force(state.x[a], state.x[b], state.v[a], state.v[b], 0.0, 1.0, per[k]);
            for (node, f) in [(a, fa), (b, -fa)] {
                if cloth.inv_mass[node] != 0.0 {
                    power += f.dot(state.v[node]);
                } else {
                    inj += -f.dot(state.v[node]);
                }
            }
        }
        let r = rates(&cloth, &Sweep::of(&cloth), &state, &p);
        assert!((r.dissipated - diss).abs() <= 1e-12 * diss, "{} vs {diss}", r.dissipated);
        assert!((r.injected - inj).abs() <= 1e-12 * diss, "{} vs {inj}", r.injected);
        assert!((power - (r.injected - r.dissipated)).abs() <= 1e-12 * diss);
        // Not the scene's one d (2 N s/m) on every spring.
        cloth.spring_damping = None;
        let uniform = rates(&cloth, &Sweep::of(&cloth), &state, &p);
        assert!((uniform.dissipated - r.dissipated).abs() > 1e-3 * diss);
    }

    #[test]
    fn the_lattice_and_the_list_agree_on_the_damping_power() {
        let (cloth, state, p) = fixture();
        let lattice = Sweep::of(&cloth);
        assert!(lattice.lattice().is_some(), "a grid's springs form a lattice");
        let (a, b) = (rates(&cloth, &lattice, &state, &p), rates(&cloth, &Sweep::list(&cloth), &state, &p));
        assert!((a.dissipated - b.dissipated).abs() <= 1e-12 * a.dissipated, "{a:?} vs {b:?}");
        assert_eq!(a.injected, b.injected);
    }

    #[test]
    fn drag_in_still_air_only_dissipates_and_moving_air_on_a_still_cloth_only_injects() {
        let (mut cloth, mut state, mut p) = fixture();
        p.damping = 0.0;
        cloth.air_drag = AirDrag::Uniform(0.5);
        let r = rates(&cloth, &Sweep::list(&cloth), &state, &p);
        let free: f64 = (1..cloth.nodes()).map(|i| state.v[i].length_squared()).sum();
        assert!((r.dissipated - 0.5 * free).abs() <= 1e-12 * free);
        assert_eq!(r.injected, 0.0);
        // Each node its own coefficient: c_a,i |v_i|^2 summed over the free nodes.
        let c = |i: usize| [0.0, 0.5, 2.0][i % 3];
        cloth.air_drag = AirDrag::PerNode((0..cloth.nodes()).map(c).collect());
        let r = rates(&cloth, &Sweep::list(&cloth), &state, &p);
        let free: f64 = (1..cloth.nodes()).map(|i| c(i) * state.v[i].length_squared()).sum();
        assert!(free > 0.0 && (r.dissipated - free).abs() <= 1e-12 * free, "{} vs {free}", r.dissipated);
        assert_eq!(r.injected, 0.0);
        state.v.iter_mut().for_each(|v| *v = DVec3::ZERO);
        p.wind = WindNow { velocity: DVec3::new(0.0, 0.0, 3.0), friction: 1.0, enabled: true };
        let r = rates(&cloth, &Sweep::list(&cloth), &state, &p);
        assert_eq!(r.dissipated, 0.0);
        assert_eq!(r.injected, 0.0, "a still cloth takes no work, whatever pushes it");
    }

    #[test]
    fn the_wind_split_adds_up_to_the_wind_forces_power_on_the_free_nodes() {
        let (cloth, state, mut p) = fixture();
        p.damping = 0.0;
        p.wind = WindNow { velocity: DVec3::new(1.0, -0.5, 3.0), friction: 0.8, enabled: true };
        let mut power = 0.0;
        for t in &cloth.triangles {
            let [a, b, c] = t.map(|i| i as usize);
            let f = crate::forces::wind::wind_force(
                [state.x[a], state.x[b], state.x[c]],
                [state.v[a], state.v[b], state.v[c]],
                &p.wind,
            );
            for i in [a, b, c] {
                if cloth.inv_mass[i] != 0.0 {
                    power += f.dot(state.v[i]) / 3.0;
                }
            }
        }
        let r = rates(&cloth, &Sweep::list(&cloth), &state, &p);
        assert!(r.dissipated > 0.0 && r.injected != 0.0);
        assert!((r.injected - r.dissipated - power).abs() <= 1e-12 * r.dissipated, "{r:?} vs {power}");
    }

    #[test]
    fn a_correction_is_booked_by_the_exact_energy_it_changes() {
        let (cloth, mut state, p) = fixture();
        let total = |s: &State| Energy::of(&cloth, &Sweep::list(&cloth), s, p.gravity).total();
        let e0 = total(&state);
        let mut ledger = Ledger::new(&cloth, &Sweep::list(&cloth), &state, &p, e0);
        let mut journal = Journal::on();
        // A "collider" that slows two nodes, then moves one of them: the energy it takes is what the state
        // lost, and the second note of node 3 does not hide its first.
        for i in [3usize, 7] {
            journal.note(i, state.x[i], state.v[i]);
            state.v[i] *= 0.5;
        }
        journal.note(3, state.x[3], state.v[3]);
        state.x[3] += DVec3::new(0.0, 0.01, 0.0);
        ledger.settle(Correction::Colliders, &cloth, &mut journal, &state);
        let e1 = total(&state);
        assert!(e1 < e0);
        assert!((ledger.dissipated - (e0 - e1)).abs() <= 1e-12 * e0.abs(), "{} vs {}", ledger.dissipated, e0 - e1);
        assert!(journal.entries.is_empty());
        assert!(ledger.drift(e1).abs() <= 1e-12 * e0.abs());
        // A fixer that lifts the pinned node gives energy: booked as injected.
        journal.note(0, state.x[0], state.v[0]);
        state.x[0].y += 0.02;
        ledger.settle(Correction::Fixers, &cloth, &mut journal, &state);
        let e2 = total(&state);
        assert!((ledger.injected - (e2 - e1)).abs() <= 1e-12 * e0.abs());
        assert!(ledger.drift(e2).abs() <= 1e-12 * e0.abs());
        // A still collider that lifts a node does no work: the gain stays in the drift. A moving one that
        // does the same gives it: booked as injected.
        let injected = ledger.injected;
        journal.note(5, state.x[5], state.v[5]);
        state.x[5].y += 0.01;
        ledger.settle(Correction::Colliders, &cloth, &mut journal, &state);
        let e3 = total(&state);
        assert!(e3 > e2);
        assert_eq!(ledger.injected, injected, "a still collider injects nothing");
        assert!((ledger.drift(e3) - (e3 - e2)).abs() <= 1e-12 * e0.abs());
        journal.note(5, state.x[5], state.v[5]);
        journal.driven = true;
        state.x[5].y += 0.01;
        ledger.settle(Correction::Colliders, &cloth, &mut journal, &state);
        let e4 = total(&state);
        assert!((ledger.injected - injected - (e4 - e3)).abs() <= 1e-12 * e0.abs());
        assert!(!journal.driven, "settling clears the flag");
    }
}
