//! One suite run against every integrator: free fall against each scheme's exact discrete answer, the
//! period of a spring-mass oscillator against the analytic one, undamped energy drift, pinned nodes.

use super::*;
use crate::cloth::{Cloth, SpringKind, State};
use crate::forces::{ForceParams, Precision, WindNow};
use crate::parallel::Parallel;
use crate::springs::Sweep;

const G: f64 = 9.81;

fn params(gravity: f64, damping: f64) -> ForceParams {
    ForceParams {
        gravity: DVec3::new(0.0, -gravity, 0.0),
        damping,
        wind: WindNow::default(),
        precision: Precision::F64,
    }
}

/// One free node (and a pinned one so the cloth has a spring to skip over).
fn free_fall(kind: IntegratorKind, steps: usize, h: f64) -> Vec<f64> {
    let x = vec![DVec3::new(0.0, 10.0, 0.0)];
    let cloth = Cloth::from_parts(vec![2.0], vec![], &x, vec![]);
    let mut state = State { x, v: vec![DVec3::ZERO] };
    let sweep = Sweep::of(&cloth);
    let mut integ = Integrator::new(kind, IntegratorSettings::default(), &cloth, &sweep);
    let sys = System { cloth: &cloth, sweep: &sweep, forces: params(G, 0.0), par: Parallel::No };
    let mut ys = vec![state.x[0].y];
    for _ in 0..steps {
        integ.step(&sys, &mut state, h);
        ys.push(state.x[0].y);
    }
    ys
}

#[test]
fn free_fall_matches_each_schemes_exact_discrete_answer() {
    let h = 0.01;
    for kind in IntegratorKind::ALL {
        let ys = free_fall(kind, 100, h);
        for (n, y) in ys.iter().enumerate() {
            let n = n as f64;
            let expected = match kind {
                IntegratorKind::Explicit => 10.0 - G * h * h * n * (n - 1.0) / 2.0,
                // Backward Euler without springs and XPBD without constraints are symplectic Euler.
                IntegratorKind::Symplectic | IntegratorKind::Implicit | IntegratorKind::Xpbd => {
                    10.0 - G * h * h * n * (n + 1.0) / 2.0
                }
                // Stormer-Verlet with a Taylor start and RK4 are exact for constant acceleration.
                IntegratorKind::Verlet | IntegratorKind::Rk4 => 10.0 - G * (n * h).powi(2) / 2.0,
            };
            assert!((y - expected).abs() < 1e-9, "{kind} step {n}: y = {y}, expected {expected}");
        }
    }
}

/// A node of mass m on a spring of stiffness k to a pinned node, displaced by `amp` along X, no gravity.
fn oscillator(k: f64, m: f64, amp: f64) -> (Cloth, State) {
    let x = vec![DVec3::ZERO, DVec3::new(1.0, 0.0, 0.0)];
    let mut cloth = Cloth::from_parts(vec![1.0, m], vec![(0, 1, SpringKind::Structural, k)], &x, vec![]);
    cloth.pin(0, 0);
    let state = State { x: vec![DVec3::ZERO, DVec3::new(1.0 + amp, 0.0, 0.0)], v: vec![DVec3::ZERO; 2] };
    (cloth, state)
}

fn energy(k: f64, m: f64, s: &State) -> f64 {
    0.5 * m * s.v[1].length_squared() + 0.5 * k * (s.x[1].distance(s.x[0]) - 1.0).powi(2)
}

/// Times of upward zero crossings of the displacement, linearly interpolated.
fn measured_period(kind: IntegratorKind, k: f64, m: f64, h: f64, periods: f64) -> f64 {
    let (cloth, mut state) = oscillator(k, m, 0.01);
    let sweep = Sweep::of(&cloth);
    let mut integ = Integrator::new(kind, IntegratorSettings::default(), &cloth, &sweep);
    let sys = System { cloth: &cloth, sweep: &sweep, forces: params(0.0, 0.0), par: Parallel::No };
    let t_end = periods * 2.0 * std::f64::consts::PI * (m / k).sqrt();
    let steps = (t_end / h) as usize;
    let mut crossings = Vec::new();
    let mut prev = state.x[1].x - 1.0;
    for n in 0..steps {
        integ.step(&sys, &mut state, h);
        let d = state.x[1].x - 1.0;
        if prev < 0.0 && d >= 0.0 {
            crossings.push(n as f64 * h + h * (-prev) / (d - prev));
        }
        prev = d;
    }
    assert!(crossings.len() >= 3, "{kind}: only {} crossings", crossings.len());
    (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64
}

#[test]
fn oscillator_period_matches_the_analytic_period_for_small_steps() {
    let (k, m) = (100.0f64, 0.5f64);
    let period = 2.0 * std::f64::consts::PI * (m / k).sqrt(); // 0.444 s
    let h = period / 400.0;
    for kind in IntegratorKind::ALL {
        let measured = measured_period(kind, k, m, h, 10.0);
        let rel = (measured - period).abs() / period;
        assert!(rel < 2e-3, "{kind}: period {measured:.6} s vs analytic {period:.6} s ({:.3} %)", rel * 100.0);
    }
}

#[test]
fn undamped_energy_drift_after_many_periods() {
    let (k, m) = (100.0f64, 0.5f64);
    let period = 2.0 * std::f64::consts::PI * (m / k).sqrt();
    let h = period / 40.0;
    let periods = 50.0;
    for kind in IntegratorKind::ALL {
        let (cloth, mut state) = oscillator(k, m, 0.1);
        let e0 = energy(k, m, &state);
        let sweep = Sweep::of(&cloth);
        let mut integ = Integrator::new(kind, IntegratorSettings::default(), &cloth, &sweep);
        let sys = System { cloth: &cloth, sweep: &sweep, forces: params(0.0, 0.0), par: Parallel::No };
        let (mut lo, mut hi) = (1.0f64, 1.0f64);
        for _ in 0..(periods * period / h) as usize {
            integ.step(&sys, &mut state, h);
            let r = energy(k, m, &state) / e0;
            lo = lo.min(r);
            hi = hi.max(r);
        }
        let end = energy(k, m, &state) / e0;
        match kind {
            IntegratorKind::Explicit => assert!(end > 100.0, "explicit must gain energy: {end}"),
            IntegratorKind::Symplectic | IntegratorKind::Verlet => {
                assert!(lo > 0.8 && hi < 1.2, "{kind} bounded: E/E0 in [{lo}, {hi}]");
                assert!((end - 1.0).abs() < 0.2, "{kind}: {end}");
            }
            IntegratorKind::Rk4 => assert!((end - 1.0).abs() < 5e-3, "rk4 nearly exact: {end}"),
            IntegratorKind::Implicit | IntegratorKind::Xpbd => {
                assert!(end < 0.5 && hi <= 1.0 + 1e-9, "{kind} must decay: end {end}, max {hi}")
            }
        }
    }
}

/// A damped spring-mass decays as exp(-gamma t), gamma = d / (2 m): the spring damping acts along the
/// spring with coefficient d (N s/m). At a small step every scheme's decay per period matches the analytic
/// one, exp(-gamma T_d) with T_d = 2 pi / sqrt(k / m - gamma^2), to a few per cent.
#[test]
fn damped_oscillator_decays_at_the_analytic_rate() {
    let (k, m, d) = (100.0f64, 0.5f64, 0.5f64);
    let gamma = d / (2.0 * m);
    let period = 2.0 * std::f64::consts::PI / (k / m - gamma * gamma).sqrt();
    let h = period / 2000.0;
    for kind in IntegratorKind::ALL {
        let (cloth, mut state) = oscillator(k, m, 0.05);
        let sweep = Sweep::of(&cloth);
        let mut integ = Integrator::new(kind, IntegratorSettings::default(), &cloth, &sweep);
        let sys = System { cloth: &cloth, sweep: &sweep, forces: params(0.0, d), par: Parallel::No };
        // Displacement maxima, one per period.
        let mut peaks = Vec::new();
        let (mut prev2, mut prev) = (f64::NAN, state.x[1].x - 1.0);
        for _ in 0..(4.5 * period / h) as usize {
            integ.step(&sys, &mut state, h);
            let x = state.x[1].x - 1.0;
            if prev > prev2 && prev >= x && prev > 0.0 {
                peaks.push(prev);
            }
            (prev2, prev) = (prev, x);
        }
        assert!(peaks.len() >= 4, "{kind}: {} peaks", peaks.len());
        let measured = -(peaks[peaks.len() - 1] / peaks[0]).ln() / (peaks.len() - 1) as f64;
        let expected = gamma * period;
        let rel = (measured - expected).abs() / expected;
        assert!(rel < 0.05, "{kind}: decay per period {measured:.5} vs analytic {expected:.5} ({:.1} %)", rel * 100.0);
    }
}

#[test]
fn pinned_nodes_never_move_under_any_scheme() {
    for kind in IntegratorKind::ALL {
        let (cloth, mut state) = oscillator(500.0, 0.1, 0.3);
        let sweep = Sweep::of(&cloth);
        let mut integ = Integrator::new(kind, IntegratorSettings::default(), &cloth, &sweep);
        let sys = System { cloth: &cloth, sweep: &sweep, forces: params(G, 1.0), par: Parallel::No };
        for _ in 0..500 {
            integ.step(&sys, &mut state, 1e-3);
            assert_eq!(state.x[0], DVec3::ZERO, "{kind}");
            assert_eq!(state.v[0], DVec3::ZERO, "{kind}");
        }
        assert!(state.x[1].is_finite() && state.x[1] != DVec3::new(1.3, 0.0, 0.0), "{kind}: the free node moves");
    }
}

#[test]
fn implicit_reports_cg_iterations_and_converges() {
    let (cloth, mut state) = oscillator(1e5, 0.01, 0.2);
    let sweep = Sweep::of(&cloth);
    let mut integ = Integrator::new(IntegratorKind::Implicit, IntegratorSettings::default(), &cloth, &sweep);
    let sys = System { cloth: &cloth, sweep: &sweep, forces: params(G, 0.0), par: Parallel::No };
    let report = integ.step(&sys, &mut state, 1.0 / 60.0);
    let it = report.iterations.unwrap();
    assert!((1..=10).contains(&it), "one free node: CG converges in a few iterations, took {it}");
    assert!(state.x[1].is_finite());
}

#[test]
fn names_round_trip_and_unknown_names_list_the_valid_ones() {
    for kind in IntegratorKind::ALL {
        assert_eq!(IntegratorKind::parse(kind.name()), Ok(kind));
    }
    let e = IntegratorKind::parse("leapfrog").unwrap_err();
    for kind in IntegratorKind::ALL {
        assert!(e.contains(kind.name()), "{e}");
    }
}

#[test]
fn every_integrator_agrees_on_a_lattice_and_on_the_spring_list() {
    // A grid cloth with a pinned corner, swinging: the lattice path (grouped by offset, SIMD) and the
    // per-node sweep over the spring list differ only in the order each node adds its springs.
    use crate::cloth::{SpringPattern, Stiffness};
    use crate::mesh::Mesh;
    let mesh = Mesh::grid([1.2, 0.8], [12, 8]);
    let k = Stiffness { structural: 800.0, shear: 400.0, bending: 100.0 };
    let mut cloth = Cloth::build(&mesh, &mesh.vertices, 0.05, k, SpringPattern::Stencil);
    cloth.pin(0, 0);
    let (lattice, list) = (Sweep::of(&cloth), Sweep::list(&cloth));
    assert!(lattice.lattice().is_some());
    let x: Vec<DVec3> = mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.002 * (i as f64).sin()).collect();
    for kind in IntegratorKind::ALL {
        let run = |sweep: &Sweep| {
            let mut state = State { x: x.clone(), v: vec![DVec3::ZERO; x.len()] };
            let mut integ = Integrator::new(kind, IntegratorSettings::default(), &cloth, sweep);
            let sys = System { cloth: &cloth, sweep, forces: params(G, 2.0), par: Parallel::No };
            for _ in 0..50 {
                integ.step(&sys, &mut state, 1e-3);
            }
            state
        };
        let (a, b) = (run(&lattice), run(&list));
        let worst = a.x.iter().zip(&b.x).map(|(p, q)| (*p - *q).abs().max_element()).fold(0.0, f64::max);
        assert!(worst < 1e-10, "{kind}: positions differ by {worst:e} m");
        assert!(a.x.iter().all(|p| p.is_finite()));
    }
}

/// Peirce's ribbon (0.105 m x 2 cm at 2.5 mm cells, 0.2 kg/m^2, springs of 4000 N/m, B at Gamma =
/// rho g L^3 / B = 0.5), its first 5 mm pinned: stiff enough that block-Jacobi CG needs thousands of
/// iterations a step.
fn stiff_ribbon(cells: [usize; 2]) -> (Cloth, State) {
    use crate::bending::Bending;
    use crate::cloth::{SpringPattern, Stiffness};
    use crate::mesh::Mesh;
    let (size, cell) = ([0.105, 0.02], 0.105 / cells[0] as f64);
    let mesh = Mesh::grid(size, cells);
    let k = Stiffness { structural: 4000.0, shear: 1500.0, bending: 0.0 };
    let mut cloth = Cloth::build(&mesh, &mesh.vertices, 0.2 * cell * cell, k, SpringPattern::Triangles);
    cloth.bending = Bending::new(&mesh.triangles, &mesh.vertices, 0.2 * G * 1e-3 / 0.5);
    for i in 0..mesh.vertices.len() {
        if mesh.vertices[i].x < -size[0] / 2.0 + 0.005 + 1e-9 {
            cloth.pin(i, 0);
        }
    }
    let state = State { x: mesh.vertices.clone(), v: vec![DVec3::ZERO; mesh.vertices.len()] };
    (cloth, state)
}

fn implicit_with(preconditioner: Preconditioner, tolerance: f64, max_iterations: u32) -> IntegratorSettings {
    let implicit = ImplicitSettings { tolerance, max_iterations, preconditioner };
    IntegratorSettings { implicit, ..Default::default() }
}

/// The Cholesky-preconditioned solve reaches the same state as block-Jacobi CG run to convergence (the
/// reference: its fixed point is the exact solve), on a small bending ribbon over 20 steps of 10 ms.
#[test]
fn the_cholesky_preconditioned_step_matches_a_converged_reference() {
    let (cloth, start) = stiff_ribbon([12, 3]);
    let sweep = Sweep::of(&cloth);
    let sys = System { cloth: &cloth, sweep: &sweep, forces: params(G, 0.01), par: Parallel::No };
    let run = |settings: IntegratorSettings| {
        let mut integ = Integrator::new(IntegratorKind::Implicit, settings, &cloth, &sweep);
        let Integrator::Implicit(imp) = &integ else { unreachable!() };
        let factored = imp.factored();
        let mut state = start.clone();
        let mut most = 0;
        for _ in 0..20 {
            most = most.max(integ.step(&sys, &mut state, 0.01).iterations.unwrap());
        }
        (state, factored, most)
    };
    let (reference, f0, it0) = run(implicit_with(Preconditioner::Jacobi, 1e-13, 1_000_000));
    let (direct, f1, it1) = run(implicit_with(Preconditioner::Auto, 1e-13, 1_000_000));
    assert!(!f0 && f1, "auto factors a small cloth, jacobi does not");
    let scale = reference.x.iter().zip(&start.x).map(|(p, q)| (*p - *q).length()).fold(0.0, f64::max);
    let worst = reference.x.iter().zip(&direct.x).map(|(p, q)| (*p - *q).length()).fold(0.0, f64::max);
    assert!(scale > 1e-3, "the ribbon sags: {scale} m");
    assert!(worst < 1e-9 * scale, "positions differ by {worst:e} m of {scale:e} m moved");
    assert!(it1 * 10 < it0, "the factor needs far fewer iterations: {it1} against {it0}");
}

/// Regression: on Peirce's ribbon at 2.5 mm cells block-Jacobi CG stopped at its cap (200) and the inexact
/// solves acted as damping; with the Cholesky factor no step of the first 0.5 s comes near the cap.
#[test]
fn a_stiff_ribbon_at_2_5_mm_never_reaches_the_cg_cap() {
    let (cloth, start) = stiff_ribbon([42, 8]);
    let sweep = Sweep::of(&cloth);
    let sys = System { cloth: &cloth, sweep: &sweep, forces: params(G, 0.01), par: Parallel::No };
    let steps = |settings: IntegratorSettings, n: usize| {
        let mut integ = Integrator::new(IntegratorKind::Implicit, settings, &cloth, &sweep);
        let mut state = start.clone();
        (0..n).map(|_| integ.step(&sys, &mut state, 0.01).iterations.unwrap()).collect::<Vec<u32>>()
    };
    let jacobi = steps(implicit_with(Preconditioner::Jacobi, 1e-6, 200), 3);
    assert!(jacobi.contains(&200), "block Jacobi reaches the cap here: {jacobi:?}");
    let auto = steps(implicit_with(Preconditioner::Auto, 1e-6, 200), 50);
    let most = *auto.iter().max().unwrap();
    assert!(most <= 40, "a step took {most} iterations: {auto:?}");
}
