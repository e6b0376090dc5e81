//! Conservation of the ICE scheme with two materials and both exchanges.
//!
//! What the scheme conserves exactly (to round-off): the mass of every material (flux form,
//! no flux through walls); the total momentum Σ_m M u in a periodic box (the pressure force
//! Σ_m θ_m ∇P_f telescopes because Σθ = 1, exchange is symmetric, advection is flux form);
//! the thermal energy Σ_m M c_v T under heat exchange; and, in a closed box, the total energy
//! Σ_m (M c_v T + ½M|u|²): the energy source is in flux form, advection returns the kinetic
//! energy its remap dissipates as heat, and the momentum exchange returns the kinetic energy
//! its drag dissipates as heat (see the README's departures).

use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{FaceBc, Scene, Shape};
use mpmice_scenarios::invariants::{MaterialTotals, totals};
use mpmice_scenarios::scenes::ice::{
    P_ATM, all_faces, bench_gas, bench_gas_3d, fluid_scene, ideal_gas, region,
};

fn run_steps(scene: &Scene, steps: usize) -> (Vec<MaterialTotals>, Vec<MaterialTotals>) {
    let mut sim = mpmice_systems::setup::build(scene, 2).expect("build");
    let t0 = totals(&mut sim.world);
    for _ in 0..steps {
        sim.step().expect("step");
    }
    let t1 = totals(&mut sim.world);
    (t0, t1)
}

fn closed_box() -> Scene {
    let mut s = bench_gas()
        .with_overrides(&["resolution=16".into(), "end_time=1".into()])
        .unwrap();
    s.domain.boundaries = all_faces(FaceBc::Symmetry);
    for m in &mut s.materials {
        for r in &mut m.regions {
            r.velocity = [0.0; 3];
            if let Shape::Sphere { center, .. } = &mut r.shape {
                *center = [0.5, 0.5, 0.0];
            }
        }
    }
    s
}

fn total_energy(t: &[MaterialTotals]) -> f64 {
    t.iter().map(|m| m.stored + m.kinetic).sum()
}

#[test]
fn closed_box_conserves_every_mass_the_total_momentum_and_the_total_energy() {
    let (t0, t1) = run_steps(&closed_box(), 1000);
    for (a, b) in t0.iter().zip(&t1) {
        let rel = (b.mass - a.mass).abs() / a.mass;
        assert!(rel < 1e-12, "{}: mass changed by {rel:e}", a.name);
    }
    // the flow is real (a centred pulse; the walls' net force vanishes by symmetry)
    let kinetic: f64 = t1.iter().map(|m| m.kinetic).sum();
    let scale: f64 = t1.iter().map(|m| (2.0 * m.mass * m.kinetic).sqrt()).sum();
    assert!(kinetic > 1e-3, "kinetic energy {kinetic}");
    for d in 0..2 {
        let p: f64 = t1.iter().map(|m| m.momentum[d]).sum();
        assert!(
            p.abs() < 1e-12 * scale,
            "total momentum[{d}] = {p:e}, scale {scale:e}"
        );
    }
    let de = (total_energy(&t1) - total_energy(&t0)) / total_energy(&t0);
    let internal_change: f64 = t0.iter().zip(&t1).map(|(a, b)| b.stored - a.stored).sum();
    println!(
        "closed box, 1000 steps: total energy (internal + kinetic) relative change {de:e}, kinetic energy {kinetic:.3e} J, internal energy change {internal_change:.3e} J"
    );
    assert!(de.abs() < 1e-12, "energy drift {de:e}");
}

#[test]
fn periodic_box_conserves_total_momentum_with_exchange() {
    let s = bench_gas()
        .with_overrides(&["resolution=16".into(), "end_time=1".into()])
        .unwrap();
    let (t0, t1) = run_steps(&s, 1000);
    for (a, b) in t0.iter().zip(&t1) {
        let rel = (b.mass - a.mass).abs() / a.mass;
        assert!(rel < 1e-12, "{}: mass changed by {rel:e}", a.name);
    }
    for d in 0..2 {
        let (p0, p1): (f64, f64) = (
            t0.iter().map(|m| m.momentum[d]).sum(),
            t1.iter().map(|m| m.momentum[d]).sum(),
        );
        // each material's momentum changes (pressure, exchange), their sum must not
        let moved = (t1[0].momentum[d] - t0[0].momentum[d]).abs();
        assert!(
            moved > 1e-4 * p0.abs(),
            "no momentum transfer between materials"
        );
        assert!(
            (p1 - p0).abs() < 1e-12 * p0.abs(),
            "total momentum[{d}] {p0} → {p1}"
        );
    }
    let de = (total_energy(&t1) - total_energy(&t0)) / total_energy(&t0);
    println!("periodic box, 1000 steps: total energy relative change {de:e}");
}

#[test]
fn heat_exchange_conserves_thermal_energy() {
    // two gases at the same pressure and different temperatures, at rest in a closed box:
    // only heat exchange acts (no pressure gradient ever forms), Σ M c_v T is conserved.
    let mut air = region(Shape::Everywhere);
    air.pressure = Some(P_ATM);
    air.volume_fraction = 0.5;
    let mut he = air.clone();
    he.temperature = 600.0;
    let mut s = fluid_scene(
        "relax",
        "",
        1,
        4,
        [1.0, 0.0, 0.0],
        1.0,
        vec![Effect::FluidFlow, Effect::HeatExchange],
        all_faces(FaceBc::Symmetry),
        vec![
            ideal_gas("air", 1.4, 716.0, vec![air]),
            ideal_gas("helium", 5.0 / 3.0, 3116.0, vec![he]),
        ],
    );
    s.exchange.heat = vec![1e6];
    let mut sim = mpmice_systems::setup::build(&s, 1).unwrap();
    let thermal = |w: &mut bevy_ecs::world::World| totals(w).iter().map(|m| m.stored).sum::<f64>();
    let temps = |w: &mut bevy_ecs::world::World| {
        let mut q = w.query::<(
            &mpmice_engine::components::Material,
            &mpmice_engine::components::CellFields,
        )>();
        let mut t: Vec<(usize, f64)> = q.iter(w).map(|(m, c)| (m.index, c.temp[1])).collect();
        t.sort_by_key(|x| x.0);
        t[1].1 - t[0].1
    };
    let (e0, dt0) = (thermal(&mut sim.world), temps(&mut sim.world));
    for _ in 0..200 {
        sim.step().unwrap();
    }
    let (e1, dt1) = (thermal(&mut sim.world), temps(&mut sim.world));
    println!(
        "heat exchange: ΔT {dt0} → {dt1} K, thermal energy rel. change {:e}",
        (e1 - e0) / e0
    );
    assert!(
        dt1.abs() < 0.5 * dt0.abs(),
        "temperatures did not relax: {dt0} → {dt1}"
    );
    assert!(((e1 - e0) / e0).abs() < 1e-12);
}

#[test]
fn periodic_3d_box_conserves_mass_and_total_momentum() {
    let s = bench_gas_3d()
        .with_overrides(&["resolution=10".into(), "end_time=1".into()])
        .unwrap();
    let (t0, t1) = run_steps(&s, 100);
    for (a, b) in t0.iter().zip(&t1) {
        assert!((b.mass - a.mass).abs() < 1e-12 * a.mass, "{}", a.name);
    }
    let scale: f64 = t0.iter().map(|m| (2.0 * m.mass * m.kinetic).sqrt()).sum();
    for d in 0..3 {
        let (p0, p1): (f64, f64) = (
            t0.iter().map(|m| m.momentum[d]).sum(),
            t1.iter().map(|m| m.momentum[d]).sum(),
        );
        assert!((p1 - p0).abs() < 1e-12 * scale, "momentum[{d}] {p0} → {p1}");
    }
}
