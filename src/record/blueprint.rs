//! The Rerun blueprints sent with every recording: how the viewer lays out a run or a comparison.
//!
//! A single run: the 3D world on the left; energy, strain (and solver iterations) plots and the event log on
//! the right. A comparison: one 3D view holding every run, and plots that overlay each metric across the
//! integrators (one series per integrator, named by it). The time panel starts on the `frame` timeline.

use rerun::blueprint::{Blueprint, Horizontal, Spatial3DView, TextLogView, TimePanel, TimeSeriesView, Vertical};

/// Layout for one run; `solver` adds a plot of solver iterations (implicit, xpbd).
pub fn single(solver: bool) -> Blueprint {
    let mut right: Vec<rerun::blueprint::ContainerLike> = vec![
        TimeSeriesView::new("energy (J)").with_origin("/metrics/energy").into(),
        TimeSeriesView::new("max strain").with_origin("/metrics/strain").into(),
    ];
    if solver {
        right.push(TimeSeriesView::new("solver iterations per step").with_origin("/metrics/solver").into());
    }
    right.push(TextLogView::new("events").with_origin("/events").into());
    Blueprint::new(Horizontal::new([
        Spatial3DView::new("cloth").with_origin("/world").into(),
        Vertical::new(right).into(),
    ])
    .with_column_shares([0.62, 0.38]))
    .with_time_panel(TimePanel::new().with_timeline("frame"))
}

/// Layout for a comparison of `runs` (integrator names, which are the entity prefixes).
pub fn compare(runs: &[String]) -> Blueprint {
    let metric = |title: &str, leaf: &str| -> rerun::blueprint::ContainerLike {
        TimeSeriesView::new(title)
            .with_origin("/")
            .with_contents(runs.iter().map(|r| format!("/{r}/metrics/{leaf}")))
            .into()
    };
    let logs = TextLogView::new("events").with_origin("/").with_contents(runs.iter().map(|r| format!("/{r}/events")));
    Blueprint::new(Horizontal::new([
        Spatial3DView::new("integrators side by side")
            .with_origin("/")
            .with_contents(runs.iter().map(|r| format!("/{r}/world/**")))
            .into(),
        Vertical::new([
            metric("total energy (J)", "energy/total"),
            metric("kinetic energy (J)", "energy/kinetic"),
            metric("max strain", "strain/max"),
            logs.into(),
        ])
        .into(),
    ])
    .with_column_shares([0.6, 0.4]))
    .with_time_panel(TimePanel::new().with_timeline("frame"))
}
