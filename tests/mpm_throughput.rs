//! Quick throughput report of `bench-block` (not a test of speed: it only checks the run
//! stays healthy). Run with
//! `cargo test --release --test mpm_throughput -- --ignored --nocapture`;
//! `MPM_N` (default 1024), `MPM_STEPS` (default 20) and `MPM_SHAPE` (`linear`|`gimp`) select
//! the problem. The criterion bench `benches/mpm.rs` measures the same thing more carefully.

use mpmice_engine::components::Particles;
use mpmice_engine::scene::ShapeFunction;
use mpmice_scenarios::scenes::mpm::bench_block_n;
use std::time::Instant;

#[test]
#[ignore]
fn bench_block_throughput_report() {
    let env = |k: &str, d: usize| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let (n, steps) = (env("MPM_N", 1024), env("MPM_STEPS", 20));
    let mut s = bench_block_n(n);
    if std::env::var("MPM_SHAPE").as_deref() == Ok("gimp") {
        s.shape_function = ShapeFunction::Gimp;
    }
    let threads = env("MPM_THREADS", 2);
    let mut sim = mpmice_systems::setup::build(&s, threads).unwrap();
    let np = sim
        .world
        .query::<&Particles>()
        .iter(&sim.world)
        .map(|p| p.len())
        .sum::<usize>();
    for _ in 0..3 {
        sim.step().unwrap();
    }
    sim.world
        .resource_mut::<mpmice_engine::schedule::StepTimings>()
        .reset();
    let (t0, c0) = (Instant::now(), cpu_seconds());
    for _ in 0..steps {
        sim.step().unwrap();
    }
    let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
    let rate = (np * steps) as f64 / wall;
    eprintln!(
        "bench-block n={n} {:?} {threads} threads: {np} particles, {steps} steps, {wall:.3} s wall, {cpu:.2} s CPU: \
         {:.2} M particle-steps/s (wall), {:.2} M per CPU-second",
        s.shape_function,
        rate / 1e6,
        (np * steps) as f64 / cpu / 1e6
    );
    let t = sim.timings();
    for st in mpmice_engine::schedule::Step::ALL {
        let sec = t.seconds[st.position()];
        if sec > 0.0 {
            eprintln!(
                "  {:<28} {:>8.2} ms/step",
                st.label(),
                1e3 * sec / steps as f64
            );
        }
    }
    assert!(rate > 0.0);
}

/// User + system CPU time of this process (s), from /proc (Linux; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}
