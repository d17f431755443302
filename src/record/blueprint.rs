//! The Rerun blueprints sent with every recording: how the viewer lays out a run or a comparison.
//!
//! A single run: the 3D world on the left; energy, strain (and solver iterations) plots and the event log on
//! the right. A comparison: one 3D view holding every run, and plots that overlay each metric across the
//! integrators (one series per integrator, named by it). The time panel starts on the `frame` timeline.

use super::layout::{EnergyTerm, Entity, Group};
use rerun::blueprint::{Blueprint, Horizontal, Spatial3DView, TextLogView, TimePanel, TimeSeriesView, Vertical};

/// How the time cursor starts: playing from frame 0 (recordings), or at the last frame (thumbnails).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// Play from the first frame.
    Playing,
    /// Follow the latest data: the viewer shows the last frame.
    AtEnd,
}

fn time_panel(start: Start) -> TimePanel {
    let panel = TimePanel::new().with_timeline("frame");
    match start {
        Start::Playing => panel,
        Start::AtEnd => panel.with_play_state(rerun::blueprint::components::PlayState::Following),
    }
}

/// Layout for one run; `solver` adds a plot of solver iterations (implicit, xpbd).
pub fn single(solver: bool) -> Blueprint {
    single_from(solver, Start::Playing)
}

/// Layout for one run, with the time cursor starting as asked.
pub fn single_from(solver: bool, start: Start) -> Blueprint {
    let mut right: Vec<rerun::blueprint::ContainerLike> = vec![
        TimeSeriesView::new("energy (J)").with_origin(format!("/{}", Group::Energy.path())).into(),
        TimeSeriesView::new("max strain").with_origin(format!("/{}", Group::Strain.path())).into(),
    ];
    if solver {
        right.push(
            TimeSeriesView::new("solver iterations per step").with_origin(format!("/{}", Group::Solver.path())).into(),
        );
    }
    right.push(TextLogView::new("events").with_origin(format!("/{}", Entity::Events.path())).into());
    Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("cloth").with_origin(format!("/{}", Entity::World.path())).into(),
            Vertical::new(right).into(),
        ])
        .with_column_shares([0.62, 0.38]),
    )
    .with_time_panel(time_panel(start))
}

/// Layout for a comparison of `runs` (integrator names, which are the entity prefixes).
pub fn compare(runs: &[String]) -> Blueprint {
    compare_from(runs, Start::Playing)
}

/// Layout for a comparison, with the time cursor starting as asked.
pub fn compare_from(runs: &[String], start: Start) -> Blueprint {
    let metric = |title: &str, e: Entity| -> rerun::blueprint::ContainerLike {
        TimeSeriesView::new(title)
            .with_origin("/")
            .with_contents(runs.iter().map(|r| format!("/{}", e.under(&format!("{r}/")))))
            .into()
    };
    let logs = TextLogView::new("events")
        .with_origin("/")
        .with_contents(runs.iter().map(|r| format!("/{}", Entity::Events.under(&format!("{r}/")))));
    Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("integrators side by side")
                .with_origin("/")
                .with_contents(runs.iter().map(|r| format!("/{}/**", Entity::World.under(&format!("{r}/")))))
                .into(),
            Vertical::new([
                metric("total energy (J)", Entity::Energy(EnergyTerm::Total)),
                metric("kinetic energy (J)", Entity::Energy(EnergyTerm::Kinetic)),
                metric("max strain", Entity::Strain),
                logs.into(),
            ])
            .into(),
        ])
        .with_column_shares([0.6, 0.4]),
    )
    .with_time_panel(time_panel(start))
}
