//! Exactness and bookkeeping of the MPM update: a particle in free flight, a translating
//! block under constant stress, mass conservation, bitwise determinism, the MPM-only
//! schedule, and the health check and BC validation.

mod mpm_common;

use glam::{DMat3, DVec3};
use mpmice_engine::components::{NodeFields, Particles};
use mpmice_engine::effects::Effect;
use mpmice_engine::scene::{BoundarySpec, FaceBc, Scene, Shape, ShapeFunction};
use mpmice_engine::schedule::Step;
use mpmice_engine::sim::Simulation;
use mpmice_scenarios::scenes::mpm::{
    bench_block_3d, bench_block_n, colliding_disks, elastic_drop, vibrating_bar,
};
use mpmice_systems::models::linear_elastic::LinearElasticParams;

/// A copy of a scene with one solid box region (used by the small tests below).
fn box_scene(
    lower: [f64; 2],
    upper: [f64; 2],
    ppc: usize,
    velocity: [f64; 3],
    youngs: f64,
    poisson: f64,
) -> Scene {
    let mut s = bench_block_n(16);
    s.name = "test-box".into();
    s.fixed_dt_resolution = None;
    s.effects = vec![Effect::SolidMechanics];
    s.gravity = [0.0; 3];
    s.end_time = 10.0;
    let m = &mut s.materials[0];
    m.particles_per_cell = ppc;
    m.model = Some(
        LinearElasticParams {
            youngs_modulus: youngs,
            poisson_ratio: poisson,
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

fn particles(sim: &mut Simulation) -> Particles {
    let mut q = sim.world.query::<&Particles>();
    q.iter(&sim.world).next().unwrap().clone()
}

fn steps(sim: &mut Simulation, n: usize) {
    for _ in 0..n {
        sim.step().expect("step");
    }
}

/// One particle under gravity: with a partition of unity, v_i = v_p at every node it touches,
/// a_i = g, so v_n = v0 + n g Δt and x_n = x0 + n Δt v0 + g Δt² n(n+1)/2 (x moves with v*).
#[test]
fn particle_in_free_flight_follows_the_discrete_exact_trajectory() {
    for shape in [ShapeFunction::Linear, ShapeFunction::Gimp] {
        // A box around the centre of one cell of a 16×16 grid, one particle per cell.
        let c = [5.5 / 16.0, 9.5 / 16.0];
        let mut s = box_scene(
            [c[0] - 0.01, c[1] - 0.01],
            [c[0] + 0.01, c[1] + 0.01],
            1,
            [0.3, 0.5, 0.0],
            100.0,
            0.3,
        );
        s.shape_function = shape;
        s.effects.push(Effect::Gravity);
        s.gravity = [0.0, -9.8, 0.0];
        let dt = 1e-3;
        s.fixed_dt = Some(dt);
        let mut sim = mpmice_systems::setup::build(&s, 2).unwrap();
        let p0 = particles(&mut sim);
        assert_eq!(p0.len(), 1);
        let n = 150;
        steps(&mut sim, n);
        let p = particles(&mut sim);
        let g = DVec3::new(0.0, -9.8, 0.0);
        let nf = n as f64;
        let v_exact = p0.v[0] + nf * dt * g;
        let x_exact = p0.x[0] + nf * dt * p0.v[0] + g * (dt * dt * nf * (nf + 1.0) / 2.0);
        let (ev, ex) = ((p.v[0] - v_exact).length(), (p.x[0] - x_exact).length());
        eprintln!("free flight {shape:?}: |v − v_exact| = {ev:e} m/s, |x − x_exact| = {ex:e} m");
        assert!(
            ev < 1e-12 && ex < 1e-12,
            "{shape:?}: velocity error {ev}, position error {ex}"
        );
        assert!((p.def_grad[0] - DMat3::IDENTITY).abs_diff_eq(DMat3::ZERO, 1e-12));
    }
}

/// A block filling the domain across x (symmetry faces), pre-stretched along x
/// (F_xx = 1.01, ν = 0, so σ = diag(E·0.01, 0, 0) is an equilibrium state), translating at
/// 1 m/s along y across cells and scatter slabs. Exact: v and σ stay uniform and constant.
#[test]
fn translating_block_with_constant_stress_stays_uniform() {
    for shape in [ShapeFunction::Linear, ShapeFunction::Gimp] {
        let mut s = box_scene([0.0, 0.25], [1.0, 0.5], 2, [0.0, 1.0, 0.0], 100.0, 0.0);
        s.resolution = 32;
        s.shape_function = shape;
        s.fixed_dt = Some(1e-3);
        s.domain.boundaries = BoundarySpec {
            y_lower: FaceBc::ZeroGradient,
            y_upper: FaceBc::ZeroGradient,
            ..Default::default()
        };
        let mut sim = mpmice_systems::setup::build(&s, 2).unwrap();
        {
            let mut q = sim.world.query::<&mut Particles>();
            for mut p in q.iter_mut(&mut sim.world) {
                for f in p.def_grad.iter_mut() {
                    f.x_axis.x = 1.01;
                }
            }
        }
        let sigma0 = 100.0 * 0.01;
        let (mut dv, mut ds) = (0.0f64, 0.0f64);
        for _ in 0..250 {
            sim.step().unwrap();
            let p = particles(&mut sim);
            for i in 0..p.len() {
                dv = dv.max((p.v[i] - DVec3::Y).length());
                let mut s_dev = p.stress[i];
                s_dev.x_axis.x -= sigma0;
                ds = ds.max(
                    s_dev
                        .to_cols_array()
                        .iter()
                        .fold(0.0f64, |a, b| a.max(b.abs()))
                        / sigma0,
                );
            }
        }
        let p = particles(&mut sim);
        let moved = p.x[0].y - p.x0[0].y;
        eprintln!(
            "translating block {shape:?}: moved {moved:.3} m; max |v − v0| = {dv:e} m/s, max |σ − σ0|/σ0 = {ds:e}"
        );
        assert!((moved - 0.25).abs() < 1e-9, "moved {moved}");
        assert!(
            dv < 1e-10 && ds < 1e-10,
            "{shape:?}: cell-crossing noise dv = {dv}, dσ = {ds}"
        );
    }
}

fn state_bits(sim: &mut Simulation) -> Vec<u64> {
    let p = particles(sim);
    let mut out: Vec<u64> =
        p.x.iter()
            .chain(p.v.iter())
            .flat_map(|v| v.to_array())
            .map(f64::to_bits)
            .collect();
    out.extend(
        p.def_grad
            .iter()
            .flat_map(|f| f.to_cols_array())
            .map(f64::to_bits),
    );
    let mut q = sim.world.query::<&NodeFields>();
    let n = q.iter(&sim.world).next().unwrap();
    out.extend(n.mass.iter().map(|m| m.to_bits()));
    out
}

/// Same scene, same or different thread counts: bitwise-identical particle and node state.
#[test]
fn runs_are_bitwise_deterministic_for_any_thread_count() {
    for shape in [ShapeFunction::Linear, ShapeFunction::Gimp] {
        let mut s = bench_block_n(48);
        s.shape_function = shape;
        let run = |threads| {
            let mut sim = mpmice_systems::setup::build(&s, threads).unwrap();
            steps(&mut sim, 40);
            state_bits(&mut sim)
        };
        let (a, b, c) = (run(2), run(2), run(1));
        assert!(a == b, "{shape:?}: two runs on 2 threads differ");
        assert!(a == c, "{shape:?}: 1 thread and 2 threads differ");
    }
}

/// Particle mass is constant and the lumped grid mass equals it to round-off every step.
#[test]
fn mass_is_conserved_on_particles_and_grid() {
    let mut s = elastic_drop();
    s.end_time = 0.5;
    let (_, m) = mpm_common::run(&s, 2);
    let dm = mpm_common::num(&m, "mass_change");
    let grid = mpm_common::num(&m, "grid_mass_relative_error");
    eprintln!("elastic drop: mass change {dm:e}, max |Σm_i − Σm_p|/Σm_p = {grid:e}");
    assert_eq!(dm, 0.0);
    assert!(grid < 1e-13, "grid mass error {grid}");
}

/// An MPM-only scene schedules nothing in the fluid steps 2–6 and 9–12, nothing for gravity
/// or damping it does not declare, and its P2G/force/G2P systems in steps 1, 8 and 13.
#[test]
fn mpm_only_schedule_has_no_fluid_systems() {
    let sim = mpmice_systems::setup::build(&colliding_disks(), 1).unwrap();
    let fluid = [
        Step::EquilibriumPressure,
        Step::FaceVelocities,
        Step::PhaseChange,
        Step::PressureIncrement,
        Step::FacePressure,
        Step::LagrangianValues,
        Step::Exchange,
        Step::SpecificVolume,
        Step::AdvectFluids,
    ];
    for e in &sim.listing {
        assert!(
            !fluid.contains(&e.step),
            "fluid-step system `{}` in {:?}",
            e.name,
            e.step
        );
    }
    let names = |step: Step| {
        sim.listing
            .iter()
            .filter(|e| e.step == step)
            .map(|e| e.name.clone())
            .collect::<Vec<_>>()
    };
    // Without fluids the internal force joins the step-1 scatter (nothing in steps 7 and 8),
    // and the (pointwise) linear-elastic stress is updated last, inside the particle update.
    assert_eq!(
        names(Step::ParticlesToGrid),
        vec!["particles_to_grid_with_forces<2, 3>"]
    );
    assert!(names(Step::AccumulateSources).is_empty());
    assert!(names(Step::MaterialStresses).is_empty());
    assert_eq!(
        names(Step::AdvectSolids),
        vec!["advect_particles_with_stress<2, 3, LinearElastic>"]
    );
}

/// A particle thrown out of the domain is reported (not a panic), naming the particle.
#[test]
fn particle_leaving_the_grid_is_reported() {
    let mut s = box_scene([0.8, 0.45], [0.9, 0.55], 2, [400.0, 0.0, 0.0], 100.0, 0.3);
    s.fixed_dt = Some(1e-4);
    s.domain.boundaries.x_upper = FaceBc::ZeroGradient;
    let mut sim = mpmice_systems::setup::build(&s, 2).unwrap();
    let err = (0..100)
        .find_map(|_| sim.step().err())
        .expect("the particle must be reported");
    eprintln!("reported: {err}");
    assert!(err.message.contains("left the grid"), "{err}");
    assert!(err.message.contains("material `block` particle"), "{err}");
    assert_eq!(err.set, "13 advect solids");
}

/// Periodic faces for solids (`mpm::periodic`, tested in `tests/mpm_periodic.rs`): both faces
/// of an axis must be periodic (the error names the face), and surface loads are refused on a
/// periodic grid (the error names `loads`); both faces periodic without loads build.
#[test]
fn periodic_solid_boundaries_are_validated() {
    let mut s = colliding_disks();
    s.domain.boundaries.x_lower = FaceBc::Periodic;
    let err = mpmice_systems::setup::build(&s, 1)
        .err()
        .expect("one periodic face must be rejected");
    assert!(
        err.0.iter().any(|e| e.field == "domain.boundaries.x_lower"
            && e.message.contains("both x_lower and x_upper")),
        "{err}"
    );
    s.domain.boundaries.x_upper = FaceBc::Periodic;
    assert!(mpmice_systems::setup::build(&s, 1).is_ok());
    let mut c = mpmice_scenarios::scenes::mpm::cylinder_mpm();
    c.resolution = 12;
    // the whole annulus inside the box, so only the periodic faces are in question
    c.domain.lower = [-1.2, -1.2, 0.0];
    c.domain.boundaries.x_lower = FaceBc::Periodic;
    c.domain.boundaries.x_upper = FaceBc::Periodic;
    let err = mpmice_systems::setup::build(&c, 1)
        .err()
        .expect("loads on a periodic grid must be rejected");
    assert!(
        err.0
            .iter()
            .any(|e| e.field == "loads" && e.message.contains("periodic")),
        "{err}"
    );
}

/// A 2D (plane strain) or 1D scene has no motion along its inactive axes: gravity, an initial
/// solid velocity or a prescribed boundary velocity along one is rejected, naming the field;
/// the same inputs with the inactive components zero are accepted.
#[test]
fn inactive_axis_gravity_and_velocities_are_rejected() {
    let rejected_field = |s: &Scene| -> Option<Vec<String>> {
        mpmice_systems::setup::build(s, 1)
            .err()
            .map(|e| e.0.iter().map(|e| e.field.clone()).collect())
    };
    let mut s = box_scene([0.3, 0.3], [0.6, 0.6], 2, [0.1, 0.2, 0.0], 100.0, 0.3);
    s.effects.push(Effect::Gravity);
    s.gravity = [0.0, -9.8, 0.0];
    s.domain.boundaries.x_lower = FaceBc::Dirichlet {
        pressure: None,
        velocity: Some([0.0, 0.5, 0.0]),
        temperature: None,
        density: None,
    };
    assert_eq!(rejected_field(&s), None, "in-plane input must be accepted");
    let mut g = s.clone();
    g.gravity[2] = 1.0;
    assert_eq!(rejected_field(&g), Some(vec!["gravity[2]".to_string()]));
    let mut v = s.clone();
    v.materials[0].regions[0].velocity[2] = -0.1;
    assert_eq!(
        rejected_field(&v),
        Some(vec!["materials[0].regions[0].velocity".to_string()])
    );
    let mut b = s.clone();
    b.domain.boundaries.x_lower = FaceBc::Dirichlet {
        pressure: None,
        velocity: Some([0.0, 0.5, 2.0]),
        temperature: None,
        density: None,
    };
    assert_eq!(
        rejected_field(&b),
        Some(vec!["domain.boundaries.x_lower.velocity".to_string()])
    );
    let mut bar = vibrating_bar();
    bar.effects.push(Effect::Gravity);
    bar.gravity = [-9.8, 0.0, 0.0];
    assert_eq!(rejected_field(&bar), None, "1D gravity along x is accepted");
    bar.gravity = [-9.8, 1.0, 0.0];
    assert_eq!(rejected_field(&bar), Some(vec!["gravity[1]".to_string()]));
}

/// Every built-in MPM scene stays valid when the conventional knobs are overridden
/// (`resolution`, `shape_function`, `end_time`) and runs a few healthy steps.
#[test]
fn builtin_mpm_scenes_accept_the_conventional_overrides() {
    for b in mpmice_scenarios::builtin::all() {
        if ![
            "vibrating-bar",
            "colliding-disks",
            "elastic-drop",
            "bench-block",
        ]
        .contains(&b.name)
        {
            continue;
        }
        for (res, shape) in [(12, "linear"), (24, "gimp")] {
            let sets = [
                format!("resolution={res}"),
                format!("shape_function={shape}"),
                "end_time=0.01".to_string(),
            ];
            let s = (b.make)().with_overrides(&sets).expect("overrides apply");
            let mut sim = mpmice_systems::setup::build(&s, 2)
                .unwrap_or_else(|e| panic!("{} with {sets:?}: {e}", b.name));
            steps(&mut sim, 3);
            let p = particles(&mut sim);
            assert!(
                !p.is_empty() && p.v.iter().all(|v| v.is_finite()),
                "{}",
                b.name
            );
        }
    }
}

/// 1D and 3D runs: the same bitwise determinism, and a 3D block under gravity (the
/// `bench-block-3d` scene) keeps its momentum change equal to the gravity impulse while no
/// particle touches a wall.
#[test]
fn one_and_three_dimensional_runs_are_deterministic() {
    let three_d = |shape: &str| {
        bench_block_3d()
            .with_overrides(&[
                "resolution=16".to_string(),
                format!("shape_function={shape}"),
            ])
            .unwrap()
    };
    let mut bar = mpmice_scenarios::scenes::mpm::vibrating_bar();
    bar.resolution = 64;
    for s in [three_d("linear"), three_d("gimp"), bar] {
        let run = |threads| {
            let mut sim = mpmice_systems::setup::build(&s, threads).unwrap();
            steps(&mut sim, 20);
            state_bits(&mut sim)
        };
        assert!(
            run(1) == run(2),
            "{} (dimension {}): 1 and 2 threads differ",
            s.name,
            s.dimension
        );
    }
    let s = three_d("gimp");
    let mut sim = mpmice_systems::setup::build(&s, 2).unwrap();
    let p0 = particles(&mut sim);
    steps(&mut sim, 20);
    let p = particles(&mut sim);
    let mass: f64 = p.mass.iter().sum();
    let momentum: DVec3 = (0..p.len()).map(|i| p.mass[i] * p.v[i]).sum();
    let expected = mass * DVec3::new(0.0, -9.8, 0.0) * (20.0 * s.effective_fixed_dt().unwrap());
    assert_eq!(p0.len(), 8 * 8 * 8 * 8);
    assert!(
        (momentum - expected).length() < 1e-12 * expected.length(),
        "{momentum} vs {expected}"
    );
}

/// Two solid materials have separate grid fields (no contact model): each disk of the
/// colliding-disks scene, made its own material, keeps its rigid velocity exactly while they
/// overlap on the grid, and the two share no systems beyond one set per step.
#[test]
fn two_solid_materials_do_not_interact_without_contact() {
    let mut s = colliding_disks();
    let mut second = s.materials[0].clone();
    second.name = "disk-b".into();
    second.regions = vec![s.materials[0].regions.remove(1)];
    s.materials.push(second);
    let mut sim = mpmice_systems::setup::build(&s, 2).unwrap();
    assert_eq!(
        sim.listing
            .iter()
            .filter(|e| e.step == Step::ParticlesToGrid)
            .count(),
        1
    );
    // Until t = 2 s the disks would have collided (first touch near t ≈ 1.1 s).
    while sim.clock().time < 2.0 {
        sim.step().unwrap();
    }
    let mut q = sim
        .world
        .query::<(&mpmice_engine::components::Material, &Particles)>();
    for (m, p) in q.iter(&sim.world) {
        let v0 = if m.index == 0 {
            DVec3::new(0.1, 0.1, 0.0)
        } else {
            DVec3::new(-0.1, -0.1, 0.0)
        };
        let dv = p.v.iter().fold(0.0f64, |a, v| a.max((*v - v0).length()));
        assert!(dv < 1e-12, "material {}: velocity changed by {dv}", m.name);
    }
}

/// The two places the internal force can be scattered (`ForcePath`: in step 8 after the fluid
/// pressure, as coupled scenes need, or fused into the step-1 scatter) give bitwise-identical
/// particle and node states, in 1D, 2D and 3D with both shape functions, through wall contact
/// (elastic drop) and damping-free free flight.
#[test]
fn fused_and_split_internal_force_paths_agree_bitwise() {
    use mpmice_systems::mpm::ForcePath;
    let three_d = bench_block_n(12)
        .with_overrides(&[
            "dimension=3".to_string(),
            "domain.upper=[1.0, 1.0, 1.0]".to_string(),
            "materials.0.regions.0.shape={ type = \"box\", lower = [0.25, 0.25, 0.25], upper = [0.75, 0.75, 0.75] }".to_string(),
        ])
        .unwrap();
    let mut bar = mpmice_scenarios::scenes::mpm::vibrating_bar();
    bar.resolution = 32;
    let mut drop = elastic_drop();
    drop.resolution = 24;
    let mut scenes = Vec::new();
    for shape in [ShapeFunction::Linear, ShapeFunction::Gimp] {
        for s in [&three_d, &bar, &drop] {
            let mut s = s.clone();
            s.shape_function = shape;
            scenes.push(s);
        }
    }
    for s in &scenes {
        let run = |path| {
            let models = mpmice_systems::models::ModelRegistry::default();
            let b = mpmice_systems::setup::build_builder_on(s, &models, path).unwrap();
            let (world, schedule, listing) = b.build();
            let mut sim = Simulation::new(world, schedule, listing, 2);
            steps(&mut sim, 60);
            let mut bits = state_bits(&mut sim);
            let mut q = sim.world.query::<&NodeFields>();
            let n = q.iter(&sim.world).next().unwrap();
            for field in [&n.vel, &n.vel_new, &n.acc, &n.f_int] {
                bits.extend(field.iter().flat_map(|v| v.to_array()).map(f64::to_bits));
            }
            (bits, sim.listing)
        };
        let (split, split_listing) = run(ForcePath::Split);
        let (fused, fused_listing) = run(ForcePath::Fused);
        assert!(
            split_listing
                .iter()
                .any(|e| e.step == Step::AccumulateSources)
                && !fused_listing
                    .iter()
                    .any(|e| e.step == Step::AccumulateSources),
            "{}: the paths must differ in their schedules",
            s.name
        );
        assert!(
            split == fused,
            "{} ({:?}, dimension {}): split and fused paths differ",
            s.name,
            s.shape_function,
            s.dimension
        );
    }
}
