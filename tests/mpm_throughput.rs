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
    let mut sim = mpmice_systems::setup::build(&s, 2).unwrap();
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
    let t0 = Instant::now();
    for _ in 0..steps {
        sim.step().unwrap();
    }
    let wall = t0.elapsed().as_secs_f64();
    let rate = (np * steps) as f64 / wall;
    eprintln!(
        "bench-block n={n} {:?}: {np} particles, {steps} steps, {wall:.3} s, {:.2} M particle-steps/s",
        s.shape_function,
        rate / 1e6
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
