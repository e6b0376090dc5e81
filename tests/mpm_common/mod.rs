//! Shared driver of the MPM tests: build a scene, run it to its end time with its analysis.
#![allow(dead_code)]

use mpmice_engine::scene::Scene;
use mpmice_engine::sim::Simulation;
use mpmice_systems::models::ModelRegistry;
use serde_json::{Map, Value};

/// Run `scene` to its end time on `threads` threads; returns the simulation and the metrics of
/// its analysis (empty if it has none). Panics on a run failure (the test fails with it).
pub fn run(scene: &Scene, threads: usize) -> (Simulation, Map<String, Value>) {
    run_with(scene, &ModelRegistry::default(), threads)
}

/// As [`run`] with a given model registry.
pub fn run_with(
    scene: &Scene,
    models: &ModelRegistry,
    threads: usize,
) -> (Simulation, Map<String, Value>) {
    let mut sim = mpmice_systems::setup::build_with(scene, models, threads).expect("scene builds");
    let mut analysis = mpmice_scenarios::analysis::make(scene).expect("analysis");
    if let Some(a) = analysis.as_mut() {
        a.observe(&sim.world);
    }
    let res = sim.run_while(
        |w| {
            let c = w.resource::<mpmice_engine::resources::SimClock>();
            c.time < c.end_time * (1.0 - 1e-12)
        },
        |w| {
            if let Some(a) = analysis.as_mut() {
                a.observe(w);
            }
        },
    );
    if let Err(f) = res {
        panic!("run of `{}` failed: {f}", scene.name);
    }
    let metrics = analysis
        .as_mut()
        .map(|a| a.finish(&sim.world))
        .unwrap_or_default();
    (sim, metrics)
}

/// A metric as f64.
pub fn num(m: &Map<String, Value>, key: &str) -> f64 {
    m.get(key)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("metric `{key}` missing in {m:?}"))
}
