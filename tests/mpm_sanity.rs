//! Solids must not end "ok" with garbage (issue #9): a run either stays physically sane or
//! stops with a diagnosis naming the step, the particle and the invariant (`mpm::sanity`).
//!
//! * Sulsky's colliding disks at their own speed stay ok and within the energy budget; at
//!   5×, 15×, 30× and 1000× the speed (the dilatational wave speed is 1.16 m/s, so 15× and up
//!   collide supersonically) they stop: 5× by the energy budget (its energy grew to 6× its
//!   start before J ≤ 0 was reached), the others by the volume-ratio floor (they ended "ok"
//!   with J down to 3e-6 before).
//! * A particle moved away from its body is reported as having left its material's support.
//! * A rigidly translating, stress-free block stays exactly stress-free with both shape
//!   functions when particles sit exactly on node lines at its leading edge (linear shapes
//!   gave L = −v/Δx there).

mod mpm_common;

use glam::{DMat3, DVec3};
use mpmice_engine::components::{ParticleLayout, Particles};
use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{Scene, Shape, ShapeFunction};
use mpmice_scenarios::runner::{RunOptions, Summary, run};
use mpmice_scenarios::scenes::mpm::{bench_block_n, colliding_disks};
use mpmice_systems::models::linear_elastic::LinearElasticParams;
use mpmice_systems::mpm::MpmScratch;
use mpmice_systems::mpm::sanity::{ENERGY_TOLERANCE, J_FLOOR};
use std::process::Command;

/// The colliding disks with both initial speeds scaled by `factor`.
fn disks(factor: f64, shape: ShapeFunction) -> Scene {
    let mut s = colliding_disks();
    s.shape_function = shape;
    for r in s.materials[0].regions.iter_mut() {
        for v in r.velocity.iter_mut() {
            *v *= factor;
        }
    }
    s
}

fn run_scene(s: &Scene) -> Summary {
    let opts = RunOptions {
        threads: 2,
        ..Default::default()
    };
    run(s, &opts).expect("scene runs")
}

/// The checked energy budget's largest excess (panics if the budget was not checked).
fn budget_excess(s: &Summary) -> f64 {
    let b = &s.invariants["solid_energy_budget"];
    assert_eq!(b["checked"], serde_json::Value::Bool(true), "{b}");
    b["max_excess"].as_f64().expect("max_excess")
}

#[test]
fn colliding_disks_at_their_speed_stay_ok_within_the_energy_budget() {
    for shape in [ShapeFunction::Gimp, ShapeFunction::Linear] {
        let s = run_scene(&disks(1.0, shape));
        let excess = budget_excess(&s);
        // the analysis sums K + Ψ on its own (the model's ψ through the strain-energy probe)
        let dev = s.metric("energy_max_deviation");
        let min_j = s.invariant("solid_min_volume_ratio");
        eprintln!(
            "disks ×1 {shape:?}: {}; budget excess {excess:.4}, max |ΔE|/E0 {dev:.4}, min J {min_j:.3}",
            s.status
        );
        assert!(s.ok(), "{shape:?}: {}", s.status);
        assert!(excess <= ENERGY_TOLERANCE, "{shape:?}: {excess}");
        assert!(min_j > J_FLOOR, "{shape:?}: {min_j}");
        if shape == ShapeFunction::Gimp {
            assert!(dev < 0.10, "{shape:?}: energy change {dev}");
        }
    }
}

#[test]
fn colliding_disks_at_five_times_their_speed_stop_on_the_energy_budget() {
    for shape in [ShapeFunction::Gimp, ShapeFunction::Linear] {
        let s = run_scene(&disks(5.0, shape));
        eprintln!("disks ×5 {shape:?}: {} steps: {}", s.steps, s.status);
        assert!(!s.ok());
        assert!(s.status.contains("solid energy budget"), "{}", s.status);
        assert!(s.status.contains("14 diagnostics"), "{}", s.status);
        assert!(s.status.contains("fastest: material `disks` particle"));
        // stopped where the budget was first exceeded, long before the end (3 s)
        assert!(s.sim_time < 1.0, "{}", s.sim_time);
        assert!(budget_excess(&s) > ENERGY_TOLERANCE);
    }
}

#[test]
fn supersonic_colliding_disks_stop_at_the_volume_ratio_floor() {
    for factor in [15.0, 30.0, 1000.0] {
        for shape in [ShapeFunction::Gimp, ShapeFunction::Linear] {
            let s = run_scene(&disks(factor, shape));
            eprintln!("disks ×{factor} {shape:?}: {} steps: {}", s.steps, s.status);
            assert!(!s.ok(), "×{factor} {shape:?} ended ok");
            assert!(s.status.contains("volume-ratio floor"), "{}", s.status);
            assert!(
                s.status.contains("material `disks` particle"),
                "{}",
                s.status
            );
            assert!(s.status.contains("13 advect solids"), "{}", s.status);
            assert!(s.sim_time < 0.5, "{}", s.sim_time);
        }
    }
}

#[test]
fn supersonic_run_exits_non_zero_with_the_diagnosis() {
    let dir = std::env::temp_dir().join(format!("mpmice-sanity-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_mpmice"))
        .args([
            "run",
            "colliding-disks",
            "--set",
            "materials.0.regions.0.velocity=[3.0,3.0,0.0]",
            "--set",
            "materials.0.regions.1.velocity=[-3.0,-3.0,0.0]",
            "--set",
            "output.vtk=false",
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .expect("run mpmice");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("volume-ratio floor"), "{text}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let status = summary["status"].as_str().unwrap();
    assert!(status.starts_with("failed: timestep"), "{status}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A linear-elastic block of `ppc` × `ppc` particles per cell in the 16 × 16 `bench-block`
/// grid (Δx = 1/16 m), E = 1000 Pa, ν = 0.3, ρ = 1 kg/m³, no gravity.
fn block(lower: [f64; 2], upper: [f64; 2], ppc: usize, velocity: [f64; 3]) -> Scene {
    let mut s = bench_block_n(16);
    s.name = "sanity-block".into();
    s.fixed_dt_resolution = None;
    s.effects = vec![Effect::SolidMechanics];
    s.gravity = [0.0; 3];
    let m = &mut s.materials[0];
    m.particles_per_cell = ppc;
    m.model = Some(
        LinearElasticParams {
            youngs_modulus: 1000.0,
            poisson_ratio: 0.3,
        }
        .spec(),
    );
    m.regions[0].shape = Shape::Box {
        lower: [lower[0], lower[1], 0.0],
        upper: [upper[0], upper[1], 0.0],
    };
    m.regions[0].velocity = velocity;
    s
}

fn particles(sim: &mut mpmice_engine::sim::Simulation) -> Particles {
    let mut q = sim.world.query::<&Particles>();
    q.iter(&sim.world).next().unwrap().clone()
}

#[test]
fn particle_moved_out_of_its_body_is_reported_as_unsupported() {
    let mut s = block([0.25, 0.25], [0.5, 0.5], 2, [0.0; 3]);
    s.fixed_dt = Some(1e-3);
    let mut sim = mpmice_systems::setup::build(&s, 2).unwrap();
    sim.step().expect("first step");
    let moved = 17;
    {
        let mut q = sim
            .world
            .query::<(&mut Particles, &mut MpmScratch, &ParticleLayout)>();
        let (mut p, mut scratch, _) = q.iter_mut(&mut sim.world).next().unwrap();
        p.x[moved] = DVec3::new(0.8, 0.8, p.x[moved].z);
        scratch.slabs.keys_valid = false;
    }
    let err = sim.step().expect_err("the lone particle must be reported");
    eprintln!("reported: {err}");
    assert!(err.message.contains("left its material's support"), "{err}");
    assert!(
        err.message
            .contains(&format!("material `block` particle {moved} ")),
        "{err}"
    );
    assert_eq!(err.set, "13 advect solids");
}

/// A stress-free block (F = I) translating at v = (32, 32) m/s with Δt = 2⁻¹¹ s moves Δx/4
/// per step (all positions dyadic, so exact): with 1 and 2 particles per cell its particles
/// land exactly on node lines, the leading ones next to nodes no particle reaches. A rigid
/// translation has L = 0, so F and σ must stay exactly I and 0.
#[test]
fn rigidly_translating_block_stays_exactly_stress_free() {
    let (dx, speed, dt) = (1.0 / 16.0, 32.0, 1.0 / 2048.0);
    let mut failures = Vec::new();
    for shape in [ShapeFunction::Linear, ShapeFunction::Gimp] {
        for ppc in [1, 2] {
            let mut s = block([0.125, 0.125], [0.375, 0.375], ppc, [speed, speed, 0.0]);
            s.shape_function = shape;
            s.fixed_dt = Some(dt);
            let mut sim = mpmice_systems::setup::build(&s, 2).unwrap();
            let (mut on_node, mut max_stress, mut max_df) = (0usize, 0.0f64, 0.0f64);
            let mut first_bad = None;
            let mut stopped = None;
            for step in 1..=32 {
                let p = particles(&mut sim);
                on_node +=
                    p.x.iter()
                        .filter(|x| (0..2).any(|d| (x[d] / dx).fract() == 0.0))
                        .count();
                if let Err(e) = sim.step() {
                    stopped = Some(format!("step {step}: {e}"));
                    break;
                }
                let p = particles(&mut sim);
                for (f, sigma) in p.def_grad.iter().zip(&p.stress) {
                    let ds = sigma
                        .to_cols_array()
                        .iter()
                        .fold(0.0f64, |a, b| a.max(b.abs()));
                    let df = (*f - DMat3::IDENTITY)
                        .to_cols_array()
                        .iter()
                        .fold(0.0f64, |a, b| a.max(b.abs()));
                    if (ds > 0.0 || df > 0.0) && first_bad.is_none() {
                        first_bad = Some(step);
                    }
                    max_stress = max_stress.max(ds);
                    max_df = max_df.max(df);
                }
            }
            let p = particles(&mut sim);
            let moved = p.x[0] - p.x0[0];
            let case = format!(
                "{shape:?} {ppc} ppc: moved {moved:.4}, particle-steps on a node line {on_node}, max |σ|/E = {:.3e}, max |F − I| = {max_df:.3e}, first at step {first_bad:?}, stopped: {stopped:?}",
                max_stress / 1000.0
            );
            eprintln!("translating block {case}");
            assert!(on_node > 0, "the test must put particles on node lines");
            if stopped.is_some() || max_stress != 0.0 || max_df != 0.0 {
                failures.push(case);
            } else {
                assert_eq!(moved, DVec3::new(0.5, 0.5, 0.0), "{shape:?} {ppc}");
            }
        }
    }
    assert!(
        failures.is_empty(),
        "a rigid translation must stay stress-free:\n{}",
        failures.join("\n")
    );
}
