//! The per-step invariant watch (validation.md §3.0): a healthy state passes, and each kind
//! of broken state is named with its invariant, its material and its cell or particle.

use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, Particles};
use mpmice_engine::scene::Scene;
use mpmice_engine::sim::Simulation;
use mpmice_scenarios::builtin;
use mpmice_scenarios::watch::InvariantWatch;

fn sim_of(name: &str, sets: &[&str]) -> (Scene, Simulation) {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let scene = (builtin::find(name).unwrap().make)()
        .with_overrides(&sets)
        .unwrap();
    let sim = mpmice_systems::setup::build(&scene, 1).unwrap();
    (scene, sim)
}

/// The entity of the material named `name`.
fn material(world: &mut World, name: &str) -> Entity {
    let mut q = world.query::<(Entity, &Material)>();
    q.iter(world).find(|(_, m)| m.name == name).unwrap().0
}

#[test]
fn a_healthy_coupled_state_passes_for_several_steps() {
    let (scene, mut sim) = sim_of("steel-disk-in-air", &["resolution=16"]);
    let mut watch = InvariantWatch::new(&scene);
    watch.check(&sim.world).unwrap();
    for _ in 0..5 {
        sim.step().unwrap();
        watch.check(&sim.world).unwrap();
    }
    let r = watch.report();
    assert_eq!(r["steps_checked"], 6);
    assert!(r["max_closure_error"].as_f64().unwrap() <= 1e-12);
    assert!(r["press_eq_iterations_median"].as_u64().is_some());
}

#[test]
fn a_broken_closure_is_named_with_its_cell() {
    let (scene, mut sim) = sim_of("steel-disk-in-air", &["resolution=16"]);
    let mut watch = InvariantWatch::new(&scene);
    let air = material(&mut sim.world, "air");
    let c = {
        let grid = &sim.world.resource::<mpmice_engine::resources::GridRes>().0;
        grid.cell_index(3, 4, 0)
    };
    sim.world.get_mut::<CellFields>(air).unwrap().vol_frac[c] -= 1e-9;
    let v = watch.check(&sim.world).unwrap_err();
    assert_eq!(v.invariant, "closure");
    assert!(v.detail.contains("[3, 4, 0]"), "{v}");
}

#[test]
fn a_negative_temperature_and_an_inverted_particle_are_named() {
    let (scene, mut sim) = sim_of("steel-disk-in-air", &["resolution=16"]);
    let mut watch = InvariantWatch::new(&scene);
    let air = material(&mut sim.world, "air");
    sim.world.get_mut::<CellFields>(air).unwrap().temp[20] = -1.0;
    let v = watch.check(&sim.world).unwrap_err();
    assert_eq!(v.invariant, "positivity");
    assert!(
        v.detail.contains("`air`") && v.detail.contains("temperature"),
        "{v}"
    );

    let (scene, mut sim) = sim_of("steel-disk-in-air", &["resolution=16"]);
    let mut watch = InvariantWatch::new(&scene);
    let steel = material(&mut sim.world, "steel");
    {
        let mut p = sim.world.get_mut::<Particles>(steel).unwrap();
        p.def_grad[7].x_axis.x = -0.5;
    }
    let v = watch.check(&sim.world).unwrap_err();
    assert_eq!(v.invariant, "positivity");
    assert!(
        v.detail.contains("particle 7") && v.detail.contains("J"),
        "{v}"
    );
}

#[test]
fn mass_lost_in_a_closed_domain_and_a_collapsing_step_are_caught() {
    let (scene, mut sim) = sim_of("exchange-relaxation", &[]);
    let mut watch = InvariantWatch::new(&scene);
    watch.check(&sim.world).unwrap();
    sim.step().unwrap();
    watch.check(&sim.world).unwrap();
    let first = material(&mut sim.world, scene.materials[0].name.as_str());
    let c = {
        let grid = &sim.world.resource::<mpmice_engine::resources::GridRes>().0;
        grid.interior_cells().next().unwrap()
    };
    let m = sim.world.get::<CellFields>(first).unwrap().mass[c];
    sim.world.get_mut::<CellFields>(first).unwrap().mass[c] = m * (1.0 - 1e-6);
    let v = watch.check(&sim.world).unwrap_err();
    assert_eq!(v.invariant, "mass", "{v}");

    let (scene, mut sim) = sim_of("exchange-relaxation", &[]);
    let mut watch = InvariantWatch::new(&scene);
    sim.step().unwrap();
    watch.check(&sim.world).unwrap();
    sim.step().unwrap();
    sim.world
        .resource_mut::<mpmice_engine::resources::SimClock>()
        .dt *= 1e-4;
    let v = watch.check(&sim.world).unwrap_err();
    assert_eq!(v.invariant, "time step", "{v}");
}
