//! Coupled (MPM–ICE) runs that go wrong must not end "ok" (issue #8): the solids' energy
//! budget (`mpm::sanity`) is checked in coupled scenes too, with the fluids' work on the
//! solids measured where the coupling applies it (`coupling::work`).
//!
//! * The cylinder at 24 cells keeps its budget with a wide margin, and the work the gas does
//!   on the steel is what a quasi-static loading stores: the cylinder analysis' own strain
//!   energy (Σ V⁰ ψ from the model's probe) plus a few % the damping removed. With linear
//!   shape functions (stress error 0.86 and "ok" while light nodes got no internal force; it
//!   stopped on this budget once it was checked) it is as accurate as uGIMP.
//! * A fixed step above the stable one (honestly unstable: the same run without the check
//!   inverted a particle at step 11) stops on the energy budget.
//! * The gas dragging a solid to rest does negative work on it, and the budget holds.
//! * A prescribed inflow velocity the solid never reaches leaves the budget checked; once such
//!   a face carries solid mass the budget is dropped, saying why.

use mpmice_engine::scene::{Scene, Shape};
use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{self, RunOptions, Summary};
use mpmice_systems::models::ModelRegistry;
use mpmice_systems::mpm::sanity::ENERGY_TOLERANCE;

fn scene(name: &str) -> Scene {
    (builtin::find(name).expect("registered").make)()
}

fn run(scene: &Scene, overrides: &[&str]) -> Summary {
    let opts = RunOptions {
        threads: 2,
        overrides: overrides.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    runner::run(scene, &opts).expect("runs")
}

/// The summary's energy-budget record (panics if it was not checked).
fn budget(s: &Summary) -> &serde_json::Map<String, serde_json::Value> {
    let b = s.invariants["solid_energy_budget"]
        .as_object()
        .expect("a budget record");
    assert_eq!(b["checked"], serde_json::Value::Bool(true), "{b:?}");
    b
}

fn entry(b: &serde_json::Map<String, serde_json::Value>, name: &str) -> f64 {
    b[name]
        .as_f64()
        .unwrap_or_else(|| panic!("{name} in {b:?}"))
}

#[test]
fn cylinder_keeps_its_energy_budget_and_the_gas_work_is_the_stored_energy() {
    let gimp = run(&scene("cylinder"), &["resolution=24"]);
    assert!(gimp.ok(), "{}", gimp.status);
    let b = budget(&gimp);
    // measured: the energy never exceeded its budget (largest excess −3e-27 of the scale, in
    // the first step from rest; −0.057 from the second on, centre rule)
    let excess = entry(b, "max_excess");
    assert!(excess < 0.2 * ENERGY_TOLERANCE, "{b:?}");
    // the two parts of the fluids' work are reported and add up to it
    let (w, wp, wx) = (
        entry(b, "coupling_work"),
        entry(b, "coupling_pressure_work"),
        entry(b, "coupling_exchange_work"),
    );
    assert_eq!(w, wp + wx, "{b:?}");
    // A quasi-static loading stores the work it receives, less what damping removes of the
    // transient: the analysis' strain energy (measured 1207 J against W = 1280 J; the centre
    // rule's lattice 1235 J against 1312 J).
    let stored = gimp.metric("strain_energy");
    assert!(w > stored && w < 1.1 * stored, "W = {w}, Ψ = {stored}");

    // Linear shapes: E_Σ was 0.86 ("ok") when light nodes got no internal force; with the
    // force on the raised mass it is 0.0447 on the centre rule's lattice (uGIMP 0.0473). On
    // the clipped default it was not quasi-static (E_Σ changed by 1.4 % over the last 0.5 ms)
    // while the light nodes took the whole cell velocity change of step 10; with the same
    // light-node share as the force it is 0.0303 (uGIMP 0.0325), within its budget.
    let linear = run(
        &scene("cylinder"),
        &["resolution=24", "shape_function=linear"],
    );
    assert!(linear.ok(), "{}", linear.status);
    assert!(budget(&linear)["max_excess"].as_f64().unwrap() < 0.2 * ENERGY_TOLERANCE);
    let (e_lin, e_gimp) = (linear.metric("stress_error"), gimp.metric("stress_error"));
    assert!(e_lin < 2.0 * e_gimp, "E_Σ linear {e_lin}, uGIMP {e_gimp}");
    assert_eq!(
        linear.metrics["quasi_static"],
        serde_json::Value::Bool(true),
        "{:?}",
        linear.metrics
    );
}

#[test]
fn fixed_step_above_the_stable_one_is_caught_by_the_energy_budget() {
    let mut sc = scene("cylinder")
        .with_overrides(&["resolution=24".to_string(), "end_time=1e-3".to_string()])
        .expect("valid overrides");
    let (stable, limited_by) =
        mpmice_systems::setup::stable_time_step(&sc, &ModelRegistry::default())
            .expect("a stable step");
    assert!(limited_by.contains("steel"), "{limited_by}");
    // 1.2 × the CFL-1 step: accepted (the refusal is above 2×), and unstable
    sc.fixed_dt = Some(1.2 * stable);
    let s = run(&sc, &[]);
    assert!(s.status.contains("solid energy budget"), "{}", s.status);
}

#[test]
fn gas_drag_does_negative_work_on_the_solid_and_the_budget_holds() {
    let s = run(&scene("solid-gas-drag"), &[]);
    assert!(s.ok(), "{}", s.status);
    let b = budget(&s);
    assert!(entry(b, "coupling_exchange_work") < 0.0, "{b:?}");
    assert!(entry(b, "max_excess") < 0.2 * ENERGY_TOLERANCE, "{b:?}");
}

#[test]
fn an_inflow_the_solid_never_reaches_keeps_the_budget_one_it_touches_drops_it() {
    // the block moves away from the inflow face: the prescribed velocity does no work on it
    let away = run(&scene("solid-translation"), &[]);
    assert!(away.ok(), "{}", away.status);
    assert!(entry(budget(&away), "max_excess") < 0.2 * ENERGY_TOLERANCE);
    // the same block reaching back to the inflow face: its work is not accounted
    let mut touching = scene("solid-translation");
    touching.materials[0].regions[0].shape = Shape::Box {
        lower: [0.0; 3],
        upper: [0.25, 0.0, 0.0],
    };
    let s = run(&touching, &[]);
    let b = &s.invariants["solid_energy_budget"];
    assert_eq!(b["checked"], serde_json::Value::Bool(false), "{b:?}");
    let why = b["why_not"].as_str().unwrap_or_default();
    assert!(why.contains("prescribed non-zero velocity"), "{why}");
}
