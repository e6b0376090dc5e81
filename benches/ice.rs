//! ICE throughput: the `bench-gas` scene (2D periodic box, two ideal gases, second-order
//! advection, momentum and heat exchange) at n×n cells, and `bench-gas-3d` at n³ cells,
//! 2 threads, reporting cell-steps/s. One iteration is one full timestep.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mpmice_scenarios::scenes::ice::{bench_gas, bench_gas_3d};

fn ice_bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("ice/bench-gas");
    group.sample_size(10);
    for n in [256usize, 1024] {
        let scene = bench_gas()
            .with_overrides(&[format!("resolution={n}"), "end_time=1e9".into()])
            .expect("scene");
        let mut sim = mpmice_systems::setup::build(&scene, 2).expect("build");
        for _ in 0..3 {
            sim.step().expect("warm-up step");
        }
        group.throughput(Throughput::Elements((n * n) as u64));
        group.bench_function(format!("{n}x{n}, 2 materials, 2 threads"), |b| {
            b.iter(|| sim.step().expect("step"))
        });
    }
    group.finish();
    let mut group = c.benchmark_group("ice/bench-gas-3d");
    group.sample_size(10);
    for n in [64usize, 128] {
        let scene = bench_gas_3d()
            .with_overrides(&[format!("resolution={n}"), "end_time=1e9".into()])
            .expect("scene");
        let mut sim = mpmice_systems::setup::build(&scene, 2).expect("build");
        for _ in 0..3 {
            sim.step().expect("warm-up step");
        }
        group.throughput(Throughput::Elements((n * n * n) as u64));
        group.bench_function(format!("{n}^3, 2 materials, 2 threads"), |b| {
            b.iter(|| sim.step().expect("step"))
        });
    }
    group.finish();
}

criterion_group!(benches, ice_bench);
criterion_main!(benches);
