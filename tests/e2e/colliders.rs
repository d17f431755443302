//! Colliders on real scenes: nodes never end a step inside a plane, ball or box, static or moving; friction
//! holds a cloth on a slope exactly when Coulomb's law says it should; the recording shows every collider.

use super::common::*;
use drape::record::read::Recording;
use drape::scene::Scene;
use drape::sim::Simulation;
use glam::DVec3;

/// How far a node may end inside a collider's margin, m: rounding only.
const TOLERANCE: f64 = 1e-9;

/// The ball of the tablecloth scene rises 0.3 m and moves 0.3 m sideways between 1 and 2 s.
const MOVING_BALL: &str = "colliders.1.keyframes=[{ time = 1.0 }, { time = 2.0, center = [0.3, 0.85, 0.0] }]";

fn tablecloth(overrides: &[&str]) -> Simulation {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Simulation::build(Scene::load(&root().join("scenes/tablecloth.toml"), &overrides).unwrap()).unwrap()
}

/// The deepest a node is inside any collider's margin at the current time: `(thickness - distance, collider,
/// node)`; negative when every node is clear of every collider.
fn deepest(sim: &Simulation) -> (f64, usize, usize) {
    let t = sim.time();
    let mut worst = (f64::NEG_INFINITY, 0, 0);
    for (c, col) in sim.scene.colliders.iter().enumerate() {
        let pose = col.track.pose_at(t);
        for (i, &p) in sim.state.x.iter().enumerate() {
            let depth = col.thickness - col.distance(&pose, p).0;
            if depth > worst.0 {
                worst = (depth, c, i);
            }
        }
    }
    worst
}

/// Runs the whole scene, checking after every step that no node is inside a collider's margin.
fn run_checking_every_step(sim: &mut Simulation) {
    while sim.frame < sim.last_frame() {
        for _ in 0..sim.scene.substeps {
            sim.step();
            let (depth, c, i) = deepest(sim);
            assert!(depth <= TOLERANCE, "t = {}: node {i} is {depth} m inside collider {c}'s margin", sim.time());
        }
        sim.frame += 1;
        sim.check().unwrap();
    }
}

/// Nodes within `slack` of collider `c`'s margin.
fn touching(sim: &Simulation, c: usize, slack: f64) -> usize {
    let col = &sim.scene.colliders[c];
    let pose = col.track.pose_at(sim.time());
    sim.state.x.iter().filter(|&&p| col.distance(&pose, p).0 < col.thickness + slack).count()
}

#[test]
fn tablecloth_drapes_over_the_ball_and_no_node_ends_a_step_inside_a_collider() {
    let mut sim = tablecloth(&[]);
    run_checking_every_step(&mut sim);
    // It drapes: resting on the ball, hanging below its equator, its corners on the ground, and settled.
    let ball = sim.scene.colliders[1].track.pose_at(0.0).center;
    let lowest = sim.state.x.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    assert!(touching(&sim, 1, 1e-3) > 200, "{} nodes on the ball", touching(&sim, 1, 1e-3));
    assert!(touching(&sim, 0, 1e-3) > 0, "the cloth reaches the ground");
    assert!(lowest < ball.y - 0.3, "lowest node at {lowest} m");
    assert!(sim.energy().kinetic < 0.01, "settled: {} J", sim.energy().kinetic);
}

#[test]
fn tablecloth_no_node_ends_a_step_inside_a_moving_ball() {
    let mut sim = tablecloth(&[MOVING_BALL]);
    assert!(sim.scene.colliders[1].track.moves());
    run_checking_every_step(&mut sim);
    // The ball lifted the cloth and carried it sideways.
    let n = sim.state.x.len() as f64;
    let centre = sim.state.x.iter().sum::<DVec3>() / n;
    assert!(touching(&sim, 1, 1e-3) > 200, "{} nodes on the ball", touching(&sim, 1, 1e-3));
    assert!(centre.x > 0.15, "the cloth's centre moved only to x = {} m", centre.x);
}

/// The twirl flares the skirt out and lets it fall back onto the hips (a ball) and legs (a box).
#[test]
fn skirt_no_node_ends_a_step_inside_its_hips_or_legs() {
    let mut sim = Simulation::build(Scene::load(&root().join("scenes/skirt.toml"), &[]).unwrap()).unwrap();
    run_checking_every_step(&mut sim);
    assert!(touching(&sim, 0, 1e-3) > 20, "{} nodes on the hips", touching(&sim, 0, 1e-3));
}

/// A 0.4 m square cloth resting on a plane tilted 20 degrees, for 2 s. Returns how far its centre moved.
fn slide_on_a_slope(friction: f64) -> f64 {
    let n = drape::keyframes::track::rotation_from_degrees([0.0, 0.0, 20.0]) * DVec3::Y;
    let thickness = 0.02;
    let text = format!(
        "[simulation]\nduration = 2.0\n\
         [cloth]\nmesh = {{ grid = {{ size = [0.4, 0.4], cells = [4, 4] }} }}\nrotation = [0.0, 0.0, 20.0]\n\
         position = [{}, {}, 0.0]\n\
         [[colliders]]\nshape = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n\
         rotation = [0.0, 0.0, 20.0]\nfriction = {friction:?}\nthickness = {thickness:?}\n",
        n.x * thickness,
        n.y * thickness,
    );
    let scene = Scene::parse(&text, "slope.toml", std::path::Path::new("."), "slope", &[]).unwrap();
    let mut sim = Simulation::build(scene).unwrap();
    let centre = |sim: &Simulation| sim.state.x.iter().sum::<DVec3>() / sim.state.x.len() as f64;
    let start = centre(&sim);
    while sim.frame < sim.last_frame() {
        sim.advance_frame().unwrap();
        assert_eq!(sim.contacts, sim.state.x.len(), "mu = {friction}: every node stays on the plane");
    }
    (centre(&sim) - start).length()
}

/// On a slope of angle theta a resting cloth slides with a = g (sin theta - mu cos theta) when mu < tan theta
/// and sticks otherwise (tan 20 degrees = 0.364). With symplectic Euler the slide after N steps is exactly
/// a h^2 N (N + 1) / 2, the discrete sum of h v_k with v_k = k a h.
#[test]
fn cloth_on_a_20_degree_slope_slides_without_friction_and_sticks_with_friction_1() {
    let theta = 20f64.to_radians();
    let (g, h, steps) = (9.81, 1.0 / 600.0, 1200.0);
    // Without friction 6.72 m, with mu = 0.3 1.18 m; with mu = 0.4 or 1 not at all.
    for mu in [0.0, 0.3, 0.4, 1.0] {
        let slid = slide_on_a_slope(mu);
        if mu < theta.tan() {
            let exact = g * (theta.sin() - mu * theta.cos()) * h * h * steps * (steps + 1.0) / 2.0;
            assert!((slid - exact).abs() < 1e-6 * exact, "mu = {mu}: slid {slid} m, Coulomb says {exact} m");
        } else {
            assert!(slid < 1e-9, "mu = {mu} > tan 20: it must stick, but slid {slid} m");
        }
    }
}

/// The recording shows the ground as a thin box and the ball as an ellipsoid, posed once when they stay put
/// and on every frame when they move; and the cloth it records is outside the ball it records.
#[test]
fn tablecloth_recording_shows_both_colliders_static_and_moving() {
    let dir = scratch("tablecloth_colliders");
    let scene = root().join("scenes/tablecloth.toml");
    let scene = scene.to_str().unwrap();
    for moving in [false, true] {
        let mut args = vec!["run", scene, "--springs", "none", "--save", "tc.rrd"];
        if moving {
            args.extend(["--set", MOVING_BALL]);
        }
        let o = run_in(&dir, &args);
        assert!(o.status.success(), "{}", stderr(&o));
        let rec = Recording::read(&dir.join("tc.rrd")).unwrap();
        let last = rec.last_frame().unwrap();
        assert_eq!(last, 180);

        let ground = rec.entity("world/colliders/0").unwrap();
        let half = ground.statics["Boxes3D:half_sizes"].numbers();
        // A thin patch of the plane around the 2 m cloth (0.75 of its extent each way), under its centre.
        assert!((half[0] - 1.5).abs() < 1e-6 && half[1] < 0.01 && (half[2] - 1.5).abs() < 1e-6, "{half:?}");
        assert!(ground.statics.contains_key("Boxes3D:fill_mode"));
        assert_eq!(ground.at(0, "Boxes3D:centers").unwrap().numbers(), &[0.0, 0.0, 0.0]);
        assert_eq!(ground.at(0, "Boxes3D:quaternions").unwrap().numbers(), &[0.0, 0.0, 0.0, 1.0]);
        assert_eq!(ground.frames_with("Boxes3D:centers"), vec![0], "the ground is posed once");

        let ball = rec.entity("world/colliders/1").unwrap();
        assert_eq!(ball.statics["Ellipsoids3D:half_sizes"].numbers(), &[0.5, 0.5, 0.5]);
        assert_eq!(ball.at(0, "Ellipsoids3D:centers").unwrap().numbers(), &[0.0, 0.550000011920929, 0.0]);
        let posed = ball.frames_with("Ellipsoids3D:centers");
        let centre_at = |f: i64| -> DVec3 {
            let c = ball.frames.range(..=f).rev().find_map(|(_, c)| c.get("Ellipsoids3D:centers")).unwrap().numbers();
            DVec3::new(c[0], c[1], c[2])
        };
        if moving {
            assert_eq!(posed, (0..=last).collect::<Vec<_>>(), "a moving ball is posed every frame");
            assert!((centre_at(last) - DVec3::new(0.3, 0.85, 0.0)).length() < 1e-6, "{}", centre_at(last));
            assert!((centre_at(90) - DVec3::new(0.15, 0.7, 0.0)).length() < 1e-6, "{}", centre_at(90));
        } else {
            assert_eq!(posed, vec![0], "a ball that stays put is posed once");
        }
        // Every recorded node is outside the recorded ball, by its margin (less f32 rounding).
        let cloth = rec.entity("world/cloth").unwrap();
        for f in [60, 120, last] {
            let x = cloth.at(f, "Mesh3D:vertex_positions").unwrap().numbers();
            let c = centre_at(f);
            let closest =
                x.chunks(3).map(|p| (DVec3::new(p[0], p[1], p[2]) - c).length()).fold(f64::INFINITY, f64::min);
            assert!(closest > 0.5 + 0.02 - 1e-5, "frame {f}: a node {closest} m from the ball's centre");
            assert!(closest < 0.5 + 0.02 + 1e-3, "frame {f}: the cloth rests on the ball");
        }
    }
}
