//! ICE throughput: the `bench-gas` scene (2D periodic box, two ideal gases, second-order
//! advection, momentum and heat exchange) at n×n cells, and `bench-gas-3d` at n³ cells,
//! 2 threads, reporting cell-steps/s. One iteration is one full timestep.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mpmice_engine::scene::Scene;
use mpmice_scenarios::scenes::ice::{bench_gas, bench_gas_3d};

/// The scene `make` at n cells per axis (D axes), one timestep per iteration on 2 threads
/// after three warm-up steps, per cell.
fn bench_gas_steps(
    c: &mut Criterion,
    group: &str,
    make: fn() -> Scene,
    dims: u32,
    sizes: &[usize],
) {
    let mut group = c.benchmark_group(group);
    group.sample_size(10);
    for &n in sizes {
        let scene = make()
            .with_overrides(&[format!("resolution={n}"), "end_time=1e9".into()])
            .expect("scene");
        let mut sim = mpmice_systems::setup::build(&scene, 2).expect("build");
        for _ in 0..3 {
            sim.step().expect("warm-up step");
        }
        group.throughput(Throughput::Elements(n.pow(dims) as u64));
        let shape = if dims == 3 {
            format!("{n}^3")
        } else {
            format!("{n}x{n}")
        };
        group.bench_function(format!("{shape}, 2 materials, 2 threads"), |b| {
            b.iter(|| sim.step().expect("step"))
        });
    }
    group.finish();
}

fn ice_bench(c: &mut Criterion) {
    bench_gas_steps(c, "ice/bench-gas", bench_gas, 2, &[256, 1024]);
    bench_gas_steps(c, "ice/bench-gas-3d", bench_gas_3d, 3, &[64, 128]);
}

criterion_group!(benches, ice_bench);
criterion_main!(benches);
