//! Throughput of the per-cell ICE kernels: equilibration pressure (step 2) and the implicit
//! exchange (steps 3 and 10), in cells per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec3;
use mpmice_systems::eos::{FluidEos, MaterialEos, SolidEos, SolidEosKind};
use mpmice_systems::ice::equilibrium::{EquilibriumCell, equilibrate};
use mpmice_systems::ice::exchange::{exchange_scalar, exchange_vec3};
use std::hint::black_box;

const CELLS: usize = 1024;

type Case = (&'static str, Vec<MaterialEos>, Vec<f64>, Vec<f64>, Vec<f64>);
const P_REF: f64 = 101_325.0;

fn cells(eos: &[MaterialEos], p: &[f64], frac: &[f64], temp: &[f64]) -> Vec<(Vec<f64>, Vec<f64>)> {
    (0..CELLS)
        .map(|c| {
            let wiggle = 1.0 + 0.3 * ((c as f64) * 0.37).sin();
            let mut mass = vec![];
            let mut sp_vol = vec![];
            for m in 0..eos.len() {
                let rho = eos[m].density(p[m] * if m == 0 { wiggle } else { 1.0 }, temp[m], P_REF);
                mass.push(rho * frac[m]);
                sp_vol.push(1.0 / rho);
            }
            (mass, sp_vol)
        })
        .collect()
}

fn bench_equilibrate(c: &mut Criterion) {
    let air = MaterialEos::Fluid(FluidEos::IdealGas {
        gamma: 1.4,
        cv: 717.5,
    });
    let helium = MaterialEos::Fluid(FluidEos::IdealGas {
        gamma: 5.0 / 3.0,
        cv: 3115.6,
    });
    let water = MaterialEos::Fluid(FluidEos::StiffenedGas {
        gamma: 4.4,
        p_inf: 6e8,
        cv: 1816.0,
    });
    let steel = MaterialEos::Solid(SolidEos {
        kind: SolidEosKind::NeoHookean,
        bulk_modulus: 1.6e11,
        density0: 7850.0,
        modified: true,
    });
    // (name, EOS, pressures, volume fractions, temperatures)
    let cases: [Case; 3] = [
        (
            "air+helium",
            vec![air.clone(), helium],
            vec![2e5, 5e4],
            vec![0.4, 0.6],
            vec![300.0, 400.0],
        ),
        (
            "air+water",
            vec![air.clone(), water],
            vec![2e5, 1e6],
            vec![0.5, 0.5],
            vec![300.0, 290.0],
        ),
        (
            "air+steel",
            vec![air, steel],
            vec![2e5, 1e7],
            vec![0.3, 0.7],
            vec![300.0, 300.0],
        ),
    ];
    let mut g = c.benchmark_group("equilibrate");
    g.throughput(Throughput::Elements(CELLS as u64));
    for (name, eos, p, frac, temp) in cases {
        let data = cells(&eos, &p, &frac, &temp);
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut iters = 0u32;
                for (mass, sp_vol) in &data {
                    let cell = EquilibriumCell {
                        eos: &eos,
                        mass,
                        sp_vol,
                        temp: &temp,
                        cell_volume: 1.0,
                        p_ref: P_REF,
                    };
                    iters += equilibrate(&cell, P_REF).map(|r| r.iterations).unwrap_or(0);
                }
                black_box(iters)
            })
        });
    }
    g.finish();
}

fn bench_exchange(c: &mut Criterion) {
    let mut g = c.benchmark_group("exchange");
    g.throughput(Throughput::Elements(CELLS as u64));
    for n in [2usize, 3, 8] {
        let mut k = vec![1e15; n * n];
        for r in 0..n {
            k[r * n + r] = 0.0;
        }
        let sp_vol: Vec<f64> = (0..n).map(|m| 1.0 / (1.0 + m as f64)).collect();
        let vol_frac = vec![1.0 / n as f64; n];
        let scale: Vec<f64> = (0..n).map(|m| 1.0 / (700.0 + 100.0 * m as f64)).collect();
        g.bench_function(format!("vec3 n={n}"), |b| {
            let mut u: Vec<DVec3> = (0..n).map(|m| DVec3::splat(m as f64)).collect();
            b.iter(|| {
                for _ in 0..CELLS {
                    exchange_vec3(n, &k, &sp_vol, &vol_frac, 1e-6, &mut u);
                }
                black_box(u[0])
            })
        });
        g.bench_function(format!("scalar n={n}"), |b| {
            let mut t: Vec<f64> = (0..n).map(|m| 300.0 + m as f64).collect();
            b.iter(|| {
                for _ in 0..CELLS {
                    exchange_scalar(n, &k, &sp_vol, &vol_frac, &scale, 1e-6, &mut t);
                }
                black_box(t[0])
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_millis(800)).warm_up_time(std::time::Duration::from_millis(200));
    targets = bench_equilibrate, bench_exchange
}
criterion_main!(benches);
