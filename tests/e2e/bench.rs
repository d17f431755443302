//! The benchmark scenes (`scenes/bench/`, NVIDIA Warp's cloth benchmark) and `drape bench`: the scenes build
//! exactly Warp's grid, run, and give the same bits on any number of threads; `drape bench --json` reports
//! what BENCHMARKS.md quotes. No timing is asserted.

use super::common::*;
use drape::parallel::Parallel;
use drape::scene::Scene;
use drape::sim::Simulation;

/// `(nodes a side, springs in Warp's benchmark output)`.
const WARP: [(usize, usize); 3] = [(64, 23_938), (128, 97_026), (256, 390_658)];

fn bench_scene(dim: usize) -> std::path::PathBuf {
    root().join(format!("scenes/bench/warp-cloth-{dim}.toml"))
}

fn build(dim: usize) -> Simulation {
    Simulation::build(Scene::load(&bench_scene(dim), &["simulation.duration=0.05".into()]).unwrap()).unwrap()
}

#[test]
fn bench_scenes_build_warps_grid_springs_and_two_pinned_corners() {
    for (dim, springs) in WARP {
        let sim = build(dim);
        assert_eq!(sim.cloth.nodes(), dim * dim, "{dim}");
        assert_eq!(sim.cloth.springs.len(), springs, "{dim}: Warp's spring count");
        let pinned: Vec<usize> = (0..sim.cloth.nodes()).filter(|&i| sim.cloth.is_pinned(i)).collect();
        assert_eq!(pinned, vec![0, dim - 1], "{dim}: the corners (0, 0) and (dim - 1, 0) only");
        // Warp's layout: node (x, y) at 0.1 (x, 0, y), springs of 1000 N/m, 0.1 kg per node, h = 1/960 s.
        let corner = sim.state.x[dim * dim - 1];
        let far = 0.1 * (dim - 1) as f64;
        assert!((corner - glam::DVec3::new(far, 0.0, far)).length() < 1e-9, "{dim}: {corner}");
        assert!(sim.cloth.springs.stiffness.iter().all(|&k| k == 1000.0));
        assert!(sim.cloth.mass.iter().all(|&m| m == 0.1));
        assert_eq!(
            (sim.scene.cloth().material.damping, sim.scene.substeps),
            (drape::material::Given::PerItem(10.0), 16)
        );
        assert!((sim.h - 1.0 / 960.0).abs() < 1e-15);
    }
}

#[test]
fn the_64_bench_scene_steps_bit_identically_on_one_thread_and_on_many() {
    let raw = |sim: &Simulation| -> Vec<u64> {
        sim.state.x.iter().chain(&sim.state.v).flat_map(|p| p.to_array().map(f64::to_bits)).collect()
    };
    let mut one = build(64);
    one.par = Parallel::No;
    for _ in 0..3 {
        one.advance_frame().unwrap();
    }
    for threads in [2, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut many = build(64);
        many.par = Parallel::Yes;
        pool.install(|| {
            for _ in 0..3 {
                many.advance_frame().unwrap();
            }
        });
        assert!(raw(&one) == raw(&many), "{threads} threads must give one thread's bits after 3 frames");
    }
    assert!(one.state.x[64 * 64 - 1].y < 0.0, "the cloth falls");
}

#[test]
fn drape_bench_json_reports_times_springs_memory_and_threads() {
    let dir = scratch("bench_json");
    let scene = bench_scene(64);
    for (threads, record) in [("1", false), ("2", true)] {
        let mut args = vec!["bench", scene.to_str().unwrap(), "--frames", "3", "--warmup", "1", "--json"];
        args.extend(["--threads", threads]);
        if record {
            args.push("--record");
        }
        let o = run_in(&dir, &args);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).expect("one JSON object");
        assert_eq!(v["springs"], 23_938);
        assert_eq!(v["substeps"], 16);
        assert_eq!(v["threads"].as_u64(), Some(threads.parse().unwrap()));
        let ms = &v["ms_per_frame"];
        let (min, median, max) =
            (ms["min"].as_f64().unwrap(), ms["median"].as_f64().unwrap(), ms["max"].as_f64().unwrap());
        assert!(0.0 < min && min <= median && median <= max, "{ms}");
        assert!(v["ns_per_spring_update"].as_f64().unwrap() > 0.0);
        assert!(v["peak_rss_bytes"].as_u64().unwrap() > 1 << 20);
        assert_eq!(v["record"], record);
        assert_eq!(v["recording_bytes"].as_u64().unwrap() > 0, record, "a recording only with --record");
    }
}

#[test]
fn bench_scenes_run_and_record_a_few_frames() {
    let dir = scratch("bench_scenes_run");
    for (dim, _) in &WARP[..2] {
        let out = dir.join(format!("warp-{dim}.rrd"));
        let scene = bench_scene(*dim);
        let o = run_in(
            &dir,
            &["run", scene.to_str().unwrap(), "--duration", "0.05", "--save", out.to_str().unwrap(), "-q"],
        );
        assert!(o.status.success(), "{dim}: {}", stderr(&o));
        let rec = drape::record::read::Recording::read(&out).unwrap();
        let cloth = rec.entity("world/cloth").unwrap();
        assert_eq!(cloth.frames_with("Mesh3D:vertex_positions"), (0..=3).collect::<Vec<_>>(), "{dim}");
        assert!(rec.entity("world/cloth/springs/structural").is_err(), "{dim}: no spring lines above 20,000 springs");
    }
}
