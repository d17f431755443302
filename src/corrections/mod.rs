//! What runs after every step, whatever the integrator: the corrections, in one listed order.
//!
//! | order | correction        | file                 | what it does                                              |
//! |-------|-------------------|----------------------|-----------------------------------------------------------|
//! | 1     | fixers            | [`fixer`]            | pinned nodes placed where their box holds them at t + h   |
//! | 2     | stretch limiter   | [`stretch_limit`]    | springs over `max_strain` shortened (Provot 1995)         |
//! | 3     | colliders         | [`collider`]         | nodes pushed out of planes, spheres, boxes; friction      |
//! | 4     | self-collision    | [`self_collision`]   | cloth kept `thickness` from itself, friction, no tunnels  |
//!
//! Every integrator's step is followed by [`apply`], which runs [`Correction::ORDER`]. Each correction
//! moves positions and sets velocities so the step's motion stays consistent (`v` follows `dx / h`), and
//! notes each node's old state in a [`Journal`] before it moves it (the energy ledger measures what each
//! correction changed from it, [`crate::ledger`]).
//!
//! **Adding a correction:** a file in this folder (its formula, units and source), a variant of
//! [`Correction`] placed in [`Correction::ORDER`], its arm in [`apply_noted`] (the `match` asks for it)
//! noting every node before it moves it, and its line in [`crate::ledger::Ledger::settle`] (dissipated or
//! injected).

pub mod collider;
pub mod fixer;
pub mod self_collision;
pub mod stretch_limit;

use crate::cloth::{Cloth, State};
use collider::Collider;
use fixer::Fixer;
use glam::DVec3;
use self_collision::{SelfCollision, SelfReport};

/// One correction applied after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Correction {
    /// Pinned nodes follow their fixer ([`fixer`]).
    Fixers,
    /// Over-stretched springs are shortened ([`stretch_limit`]), when the scene sets `max_strain`.
    StretchLimit,
    /// Nodes are pushed out of colliders, with friction ([`collider`]).
    Colliders,
    /// The cloth is kept from itself ([`self_collision`]), when the scene has `[self_collision]`. Last, so
    /// its motion bound holds for the step's final positions.
    SelfCollision,
}

impl Correction {
    /// The order corrections run in after every step.
    pub const ORDER: [Correction; 4] =
        [Correction::Fixers, Correction::StretchLimit, Correction::Colliders, Correction::SelfCollision];
}

/// Everything the corrections need besides the state: the step's times and the scene's objects.
pub struct Corrections<'a> {
    /// The cloth (inverse masses; springs for the limiter).
    pub cloth: &'a Cloth,
    /// The fixers with the nodes they hold.
    pub fixers: &'a [Fixer],
    /// Each part's stretch limit and passes per step (`stretch_limit[p]` for part `p` of the cloth); empty
    /// or `None`: no limiter on that part.
    pub stretch_limit: &'a [Option<stretch_limit::StretchLimit>],
    /// The obstacles.
    pub colliders: &'a [Collider],
    /// Self-collision with its buffers (it remembered the step's start); `None`: off.
    pub self_collision: Option<&'a mut SelfCollision>,
}

/// What the corrections found in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CorrectionReport {
    /// Nodes in contact with a collider after the step.
    pub contacts: usize,
    /// What self-collision found, when it is on.
    pub self_contacts: SelfReport,
}

/// The old states of the nodes a correction moves, noted before it moves them (when on), so that the
/// energy it changes can be measured exactly ([`crate::ledger`]). Off, noting costs one branch.
#[derive(Clone, Debug, Default)]
pub struct Journal {
    on: bool,
    /// `(node, position, velocity)` before the change, in the order noted (a node may appear twice: its
    /// first entry holds its state before the correction).
    pub entries: Vec<(u32, DVec3, DVec3)>,
    /// Whether what moved the noted nodes moved itself during the step (a collider on its keyframes), so
    /// that an energy it gives is its work; a still collider's gain is the step's own error, left in the drift.
    pub driven: bool,
}

impl Journal {
    /// A journal that notes.
    pub fn on() -> Journal {
        Journal { on: true, entries: Vec::new(), driven: false }
    }

    /// Notes node `i`'s state before it changes.
    #[inline(always)]
    pub fn note(&mut self, i: usize, x: DVec3, v: DVec3) {
        if self.on {
            self.entries.push((i as u32, x, v));
        }
    }
}

/// Runs every correction, in [`Correction::ORDER`], on the state after the step of `h` (s) from `t0` to
/// `t1` (both computed from the step count by the caller, never accumulated).
pub fn apply(c: &mut Corrections, t0: f64, t1: f64, h: f64, state: &mut State) -> CorrectionReport {
    apply_noted(c, t0, t1, h, state, &mut Journal::default(), |_, _, _| {})
}

/// [`apply`], noting in `journal` what each correction moves and calling `settle(correction, journal,
/// state)` after each one that ran.
pub fn apply_noted(
    c: &mut Corrections,
    t0: f64,
    t1: f64,
    h: f64,
    state: &mut State,
    journal: &mut Journal,
    mut settle: impl FnMut(Correction, &mut Journal, &State),
) -> CorrectionReport {
    let mut report = CorrectionReport::default();
    for correction in Correction::ORDER {
        let (x, v) = (&mut state.x, &mut state.v);
        match correction {
            Correction::Fixers => {
                for fixer in c.fixers {
                    fixer.place(t1, |i, p| {
                        journal.note(i, x[i], v[i]);
                        v[i] = (p - x[i]) / h;
                        x[i] = p;
                    });
                }
            }
            Correction::StretchLimit => {
                stretch_limit::limit_strain(c.cloth, c.stretch_limit, h, x, v, journal);
            }
            Correction::Colliders => {
                // Each collider is settled on its own: a moving one does work, a still one does none.
                for collider in c.colliders {
                    report.contacts += collider.resolve(t0, h, &mut state.x, &mut state.v, &c.cloth.inv_mass, journal);
                    journal.driven = collider.moves(t0, h);
                    settle(correction, journal, state);
                }
                continue;
            }
            Correction::SelfCollision => {
                if let Some(sc) = c.self_collision.as_deref_mut() {
                    sc.detect(c.cloth);
                    report.self_contacts = sc.respond(c.cloth, x, v, h, journal);
                }
            }
        }
        settle(correction, journal, state);
    }
    report
}
