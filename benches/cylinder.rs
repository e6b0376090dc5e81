//! MPM–ICE throughput: one timestep of the paper's pressurized cylinder (`cylinder`: three
//! materials on the common grid, 2×2 GIMP particles of steel per cell) at Δx = 0.025 m (48
//! cells across) and 0.0125 m (96), 2 threads, reporting cell-steps/s. The heating is
//! switched on, so the warm-up steps already run the coupled state the study measures.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mpmice_scenarios::scenes::coupled::cylinder;

fn cylinder_bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("mpmice/cylinder");
    group.sample_size(10);
    for n in [48usize, 96] {
        let scene = cylinder()
            .with_overrides(&[format!("resolution={n}"), "end_time=1e9".into()])
            .expect("scene");
        let mut sim = mpmice_systems::setup::build(&scene, 2).expect("build");
        for _ in 0..20 {
            sim.step().expect("warm-up step");
        }
        group.throughput(Throughput::Elements((n * n) as u64));
        group.bench_function(format!("{n}x{n} cells, 3 materials, 2 threads"), |b| {
            b.iter(|| sim.step().expect("step"))
        });
    }
    group.finish();
}

criterion_group!(benches, cylinder_bench);
criterion_main!(benches);
