//! Throughput of the MPM solid update on `bench-block` (an elastic block under gravity,
//! n² particles on n×n cells), in particle-steps per second: n = 128 and 1024, linear and
//! uGIMP shape functions, 2 threads, f64; and on `bench-block-3d` (n³ particles on n³
//! cells) at n = 64 and 128, linear. The warm-up steps are excluded; every iteration is one
//! full timestep (P2G, stress, internal force and grid update, G2P).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use mpmice_engine::scene::Scene;
use mpmice_engine::scene::ShapeFunction;
use mpmice_scenarios::scenes::mpm::{bench_block_3d, bench_block_n};
use std::time::Duration;

/// One timestep of `scene` on 2 threads, after three warm-up steps, per particle.
fn bench_steps(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: BenchmarkId,
    scene: &Scene,
) {
    let mut scene = scene.clone();
    scene.end_time = 1e9; // never finishes inside the benchmark
    let mut sim = mpmice_systems::setup::build(&scene, 2).expect("bench scene builds");
    let particles = sim.particle_count();
    for _ in 0..3 {
        sim.step().expect("warm-up step");
    }
    group.throughput(Throughput::Elements(particles as u64));
    group.bench_function(id, |b| b.iter(|| sim.step().expect("step")));
}

fn bench_block(c: &mut Criterion) {
    let mut group = c.benchmark_group("mpm/bench-block");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for n in [128usize, 1024] {
        for shape in [ShapeFunction::Linear, ShapeFunction::Gimp] {
            let mut scene = bench_block_n(n);
            scene.shape_function = shape;
            let id = BenchmarkId::new(format!("{shape:?}").to_lowercase(), n);
            bench_steps(&mut group, id, &scene);
        }
    }
    group.finish();
    let mut group = c.benchmark_group("mpm/bench-block-3d");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6));
    for n in [64usize, 128] {
        let scene = bench_block_3d()
            .with_overrides(&[format!("resolution={n}")])
            .expect("bench-block-3d takes a resolution");
        bench_steps(&mut group, BenchmarkId::new("linear", n), &scene);
    }
    group.finish();
}

criterion_group!(benches, bench_block);
criterion_main!(benches);
