//! The MPM–ICE coupling: the paper's pressurized cylinder against Lamé and against its MPM
//! twin at the coarse grid, a steel disk at rest in air (density ratio ~7500) that must stay
//! at rest with Σθ = 1, and the coupled schedule (solid, coupling and fluid parts of each
//! step, nothing of the coupling in single-physics scenes).

use mpmice_engine::schedule::{Part, Step};
use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{self, RunOptions};

fn run(name: &str, overrides: &[&str]) -> runner::Summary {
    let opts = RunOptions {
        threads: 2,
        overrides: overrides.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    let scene = (builtin::find(name).expect("registered").make)();
    let s = runner::run(&scene, &opts).expect("runs");
    assert!(s.ok(), "{name} {overrides:?}: {}", s.status);
    s
}

#[test]
fn cylinder_matches_lame_at_24_cells_and_stays_within_2x_of_its_mpm_twin() {
    let coupled = run("cylinder", &["resolution=24"]);
    let twin = run("cylinder-mpm", &["resolution=24"]);
    // The bore pressure the heated inner gas reaches: 19.4 MPa gauge to 0.5 % (the energy
    // put in is the constant-volume value; the cavity grows by 6e-4 of its volume).
    let p = coupled.metric("inner_pressure");
    assert!((p / 19.4e6 - 1.0).abs() < 5e-3, "P = {p}");
    assert_eq!(
        coupled.metrics["quasi_static"],
        serde_json::Value::Bool(true),
        "{:?}",
        coupled.metrics
    );
    // The reference implementation's E_Σ at dx = 0.05 m is 0.0476 (measured 0.0325).
    let (e, e_twin) = (coupled.metric("stress_error"), twin.metric("stress_error"));
    assert!(e < 0.0476, "E_Σ = {e}");
    assert!(e < 2.0 * e_twin, "E_Σ = {e}, twin {e_twin}");
    // Bore and outer displacements within 2 % of Lamé at the measured pressure.
    assert!(
        coupled.metric("u_inner_error").abs() < 0.02,
        "{:?}",
        coupled.metrics
    );
    assert!(
        coupled.metric("u_outer_error").abs() < 0.03,
        "{:?}",
        coupled.metrics
    );
    // Every material keeps its mass: the solid exactly, the gases to 1e-6 (outflow at the
    // far-field faces is allowed, so this bounds what crosses them).
    let m = coupled.invariants["mass_relative_change"].as_f64().unwrap();
    assert!(m.abs() < 1e-5, "mass change {m}");
}

/// Issue #8: E_Σ below the reference implementation's at 24 and 48 cells (0.0476, 0.0240).
/// The scene's default, the clipped bore and outer surface (`fill = "clipped"`), does it
/// (measured 0.0325 and 0.0162); validation.md §1.4's centre rule (the reference's,
/// `materials.0.fill=centre`) gives 0.0482 at 24 cells, at the reference's value.
#[test]
fn the_cylinder_is_below_the_reference_stress_error_at_24_and_48_cells() {
    for (n, reference) in [(24, 0.0476), (48, 0.0240)] {
        let res = format!("resolution={n}");
        let clipped = run("cylinder", &[&res]);
        assert_eq!(
            clipped.metrics["quasi_static"],
            serde_json::Value::Bool(true)
        );
        let e = clipped.metric("stress_error");
        assert!(e < reference, "E_Σ({n}) = {e}, reference {reference}");
        if n == 24 {
            let centre = run("cylinder", &[&res, "materials.0.fill=centre"]);
            let e0 = centre.metric("stress_error");
            assert!(e < 0.8 * e0, "clipped {e} against the centre rule's {e0}");
            // the centre rule (the reference's layout) stays at the reference's value and
            // near Lamé at the coarse grid: measured 0.04816, +1.2 % (0.04727 before step 5
            // took the volume root where the linear increment fails)
            assert!(e0 < 1.03 * reference, "centre rule E_Σ(24) = {e0}");
            assert_eq!(
                centre.metrics["quasi_static"],
                serde_json::Value::Bool(true)
            );
            assert!(
                centre.metric("u_inner_error").abs() < 0.02,
                "{:?}",
                centre.metrics
            );
        }
    }
}

#[test]
fn steel_disk_at_rest_in_air_stays_at_rest() {
    // the 2D disk, and a steel sphere in a 3D box (12³ cells)
    let flat = run("steel-disk-in-air", &["end_time=5e-4"]);
    let sphere = run(
        "steel-disk-in-air",
        &[
            "dimension=3",
            "resolution=12",
            "domain.upper=[1.0, 1.0, 1.0]",
            "end_time=2e-4",
        ],
    );
    for s in [&flat, &sphere] {
        // Nothing drives a motion: round-off only (measured 2.8e-12 m/s in 2D, 4e-14 in 3D)
        // although the solid is 7500 times denser than the gas and every cell holds every
        // material.
        assert!(s.metric("max_particle_speed") < 1e-9, "{:?}", s.metrics);
        assert!(s.metric("max_cell_speed") < 1e-9, "{:?}", s.metrics);
        assert!(s.metric("max_vol_frac_error") < 1e-12, "{:?}", s.metrics);
        for dm in s.metrics["mass_change"].as_array().unwrap() {
            assert!(dm.as_f64().unwrap().abs() < 1e-12, "{:?}", s.metrics);
        }
    }
}

/// The same disk at rest in water (stiffened gas, γ = 4.4, p∞ = 6e8 Pa, at 101325 Pa:
/// T = (p + p∞)/((γ − 1) ρ c_v) = 97.1918445517 K as a user writes it, to 12 digits, so
/// the water's pressure is p_ref to ~1e-5 Pa and the disk moves at round-off speeds): still
/// at rest, and the solid energy budget must not take round-off for energy growth. Its strain energy was evaluated in F itself, whose
/// tr b̄ − 3 left ~1e-16 μ per unit volume at J − 1 = 8e-16: 1.9e-8 J of "strain" against
/// an energy scale of 7.5e-9 J, and the run stopped at step 560 on the budget.
#[test]
fn steel_disk_at_rest_in_water_stays_at_rest_and_passes_its_energy_budget() {
    let mut scene = (builtin::find("steel-disk-in-air").unwrap().make)();
    let (gamma, p_inf, rho, c_v) = (4.4, 6e8, 1000.0, 1816.0);
    let water = &mut scene.materials[1];
    water.name = "water".into();
    water.density = rho;
    water.specific_heat = c_v;
    let eos = water.eos.as_mut().unwrap();
    eos.law = "stiffened_gas".into();
    eos.params.insert("gamma".into(), gamma.into());
    eos.params.insert("p_inf".into(), p_inf.into());
    for r in &mut water.regions {
        r.temperature = 97.1918445517;
        let p = (gamma - 1.0) * rho * c_v * r.temperature - p_inf;
        assert!((p / scene.reference_pressure - 1.0).abs() < 1e-9, "p = {p}");
    }
    let s = runner::run(
        &scene,
        &RunOptions {
            threads: 2,
            overrides: vec!["end_time=1.5e-3".into(), "output.frames=0".into()],
            ..Default::default()
        },
    )
    .unwrap();
    assert!(s.ok(), "{}", s.status);
    assert!(s.metric("max_particle_speed") < 1e-9, "{:?}", s.metrics);
    assert!(s.metric("max_cell_speed") < 1e-9, "{:?}", s.metrics);
    let budget = &s.invariants["solid_energy_budget"];
    assert_eq!(budget["checked"], serde_json::Value::Bool(true), "{budget}");
    let excess = budget["max_excess"].as_f64().unwrap();
    assert!(
        excess < 1e-6,
        "largest budget excess {excess} of the energy scale"
    );
}

#[test]
fn coupled_schedule_orders_solid_coupling_fluid_within_each_step() {
    let scene = (builtin::find("cylinder").unwrap().make)();
    let b = mpmice_systems::setup::build_builder(&scene, &Default::default()).unwrap();
    let listing = b.listing();
    let names_in = |step: Step| -> Vec<(Part, String)> {
        listing
            .iter()
            .filter(|i| i.step == step)
            .map(|i| (i.part, i.name.clone()))
            .collect()
    };
    let step8 = names_in(Step::AccumulateSources);
    let parts: Vec<Part> = step8.iter().map(|(p, _)| *p).collect();
    assert_eq!(
        parts,
        vec![Part::Solid, Part::Coupling, Part::Fluid],
        "{step8:?}"
    );
    assert!(step8[1].1.starts_with("solid_lagrangian_momentum"));
    let step1 = names_in(Step::ParticlesToGrid);
    assert_eq!(step1.len(), 2, "{step1:?}");
    assert!(step1[1].1.starts_with("nodes_to_cells"));
    assert!(
        names_in(Step::MaterialStresses)
            .iter()
            .any(|(p, n)| *p == Part::Coupling && n.starts_with("pressure_to_particles"))
    );
    assert!(
        names_in(Step::Exchange)
            .iter()
            .any(|(p, n)| *p == Part::Coupling && n.starts_with("exchange_to_nodes"))
    );
    // single-physics scenes schedule nothing of the coupling
    for name in ["sod", "bench-gas", "bench-block", "cylinder-mpm"] {
        let scene = (builtin::find(name).unwrap().make)();
        let b = mpmice_systems::setup::build_builder(&scene, &Default::default()).unwrap();
        assert!(
            b.listing().iter().all(|i| i.part != Part::Coupling),
            "{name}: {:?}",
            b.listing()
        );
    }
}

#[test]
fn viscous_cylinder_keeps_its_time_step_and_its_answer() {
    // μ = 1e-2 Pa·s in both gases (the reference's input): the traces left in steel cells
    // under tension (v up to ~1e7 m³/kg) must not set the viscous time step.
    let effects = "effects=[\"solid_mechanics\", \"fluid_flow\", \"momentum_exchange\", \
                   \"artificial_damping\", \"heat_source\", \"viscosity\"]";
    let viscous = run(
        "cylinder",
        &[
            "resolution=24",
            effects,
            "materials.1.viscosity=1e-2",
            "materials.2.viscosity=1e-2",
        ],
    );
    let inviscid = run("cylinder", &["resolution=24"]);
    let (first, min) = (
        viscous.time_step["first"].as_f64().unwrap(),
        viscous.time_step["min"].as_f64().unwrap(),
    );
    assert!(min > 1e-3 * first, "Δt fell from {first:e} to {min:e}");
    let (e, e0) = (
        viscous.metric("stress_error"),
        inviscid.metric("stress_error"),
    );
    assert!((e / e0 - 1.0).abs() < 0.1, "viscous {e}, inviscid {e0}");
    assert!(viscous.schedule.iter().any(|s| s == "viscous_stress"));
}

#[test]
fn a_solid_leaving_its_cells_and_a_solid_in_tension_stay_healthy() {
    // the disk crosses 0.1 m (3 cells) at 50 m/s: the cells it leaves go to θ_s → 0; and a
    // disk stretched along x by v_x = 5 sin(k(x − ½)) m/s goes into tension inside the gas.
    // Unwatched: both clamp a few cells' step-5 pressure to the floor, which the invariant
    // watch treats as a stop (tests/hard_cases.rs); here the rest of their health is checked.
    let moving = run(
        "steel-disk-in-air",
        &[
            "materials.0.regions.0.velocity=[50.0, 0.0, 0.0]",
            "end_time=2e-3",
            "watch_invariants=false",
        ],
    );
    let stretched = run(
        "steel-disk-in-air",
        &[
            "materials.0.regions.0.velocity_profile={ type = \"sine_x\", amplitude = 5.0, \
             wavenumber = 7.853981633974483, origin = 0.5 }",
            "end_time=2e-3",
            "watch_invariants=false",
        ],
    );
    for s in [&moving, &stretched] {
        // Σθ = 1 to the equilibration's tolerance in every cell and every step
        assert!(s.metric("max_vol_frac_error") < 1e-12, "{:?}", s.metrics);
        // the solid's particles keep their mass exactly, the gas its mass to round-off
        let dm = s.metrics["mass_change"].as_array().unwrap();
        assert_eq!(dm[0].as_f64().unwrap(), 0.0);
        assert!(dm[1].as_f64().unwrap().abs() < 1e-12, "{:?}", s.metrics);
    }
    // nothing pushes the moving disk faster than it started (air only drags it)
    assert!(
        moving.metric("max_particle_speed") < 50.5,
        "{:?}",
        moving.metrics
    );
    assert!(
        stretched.metric("max_particle_speed") < 6.0,
        "{:?}",
        stretched.metrics
    );
}
