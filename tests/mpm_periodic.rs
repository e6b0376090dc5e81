//! Periodic MPM boundaries (`mpm::periodic`): a block translating through periodic faces
//! comes back round stress-free with its mass on the grid and its momentum kept; an x-uniform
//! elastic layer under gravity gives the same answer on a periodic x axis as between
//! symmetry planes; a steel block and air translating together through a periodic MPM–ICE box
//! stay uniform.

use glam::DVec3;
use mpmice_engine::components::{CellFields, Material, NodeFields, Particles};
use mpmice_engine::effects::Effect;
use mpmice_engine::grid::Grid;
use mpmice_engine::scene::{FaceBc, Scene, Shape, ShapeFunction};
use mpmice_engine::sim::Simulation;
use mpmice_scenarios::scenes::mpm::bench_block_n;
use mpmice_systems::models::linear_elastic::LinearElasticParams;

fn particles(sim: &mut Simulation) -> Particles {
    let mut q = sim.world.query::<&Particles>();
    q.iter(&sim.world).next().unwrap().clone()
}

fn nodes(sim: &mut Simulation) -> NodeFields {
    let mut q = sim.world.query::<&NodeFields>();
    q.iter(&sim.world).next().unwrap().clone()
}

/// An MPM-only scene: one linear-elastic box (E = 10 Pa, ν = 0.3, ρ = 1) of `ppc` particles
/// per cell and axis moving at `velocity`, no gravity, fixed Δt.
fn moving_box(
    dim: usize,
    cells: usize,
    lower: [f64; 3],
    upper: [f64; 3],
    velocity: [f64; 3],
) -> Scene {
    let mut s = bench_block_n(cells);
    s.name = "periodic-box".into();
    s.dimension = dim;
    s.domain.upper = if dim == 3 {
        [1.0, 0.5, 1.0]
    } else {
        [1.0, 0.5, 0.0]
    };
    s.fixed_dt_resolution = None;
    s.effects = vec![Effect::SolidMechanics];
    s.gravity = [0.0; 3];
    s.end_time = 10.0;
    let m = &mut s.materials[0];
    m.particles_per_cell = 2;
    m.model = Some(
        LinearElasticParams {
            youngs_modulus: 10.0,
            poisson_ratio: 0.3,
        }
        .spec(),
    );
    m.regions[0].shape = Shape::Box { lower, upper };
    m.regions[0].velocity = velocity;
    s
}

/// Σ m_i over the distinct nodes of a grid periodic on `axes` (storage indices 1..=n there:
/// the images 0, n + 1, n + 2 repeat them).
fn distinct_node_mass(grid: &Grid, axes: &[usize], mass: &[f64]) -> f64 {
    (0..mass.len())
        .filter(|&k| {
            let ijk = grid.node_ijk(k);
            axes.iter().all(|&d| (1..=grid.cells[d]).contains(&ijk[d]))
        })
        .map(|k| mass[k])
        .sum()
}

/// A block at uniform velocity crossing a periodic face (2D: periodic x; 3D: periodic x and
/// z, moving diagonally) for one full period of travel: every particle back at its start to
/// round-off of the travel, no stress, the particle momentum kept, and the grid mass (over
/// the distinct nodes, folded) equal to the particles' at every step. (With Δx, Δt and u
/// dyadic every one of these is measured exactly 0; unfolded, the grid mass is off by 1/8.)
#[test]
fn block_translating_through_periodic_faces_comes_back_stress_free() {
    for dim in [2, 3] {
        for shape in [ShapeFunction::Linear, ShapeFunction::Gimp] {
            let cells = 16;
            // x in [0.6, 0.9] m moving at 1 m/s: it crosses x = 1 within 0.1 s and is back
            // at its start after 1 s = 128 steps of Δt = 1/128 s (u Δt = Δx/8).
            let (velocity, axes, z) = if dim == 3 {
                ([1.0, 0.0, 1.0], vec![0, 2], [0.55, 0.8])
            } else {
                ([1.0, 0.0, 0.0], vec![0], [0.0, 0.0])
            };
            let mut s = moving_box(dim, cells, [0.6, 0.1, z[0]], [0.9, 0.35, z[1]], velocity);
            let cells = if dim == 3 { 8 } else { cells };
            s.resolution = cells;
            s.shape_function = shape;
            s.domain.boundaries.x_lower = FaceBc::Periodic;
            s.domain.boundaries.x_upper = FaceBc::Periodic;
            if dim == 3 {
                s.domain.boundaries.z_lower = FaceBc::Periodic;
                s.domain.boundaries.z_upper = FaceBc::Periodic;
            }
            let dt = 1.0 / (8.0 * cells as f64);
            s.fixed_dt = Some(dt);
            let mut sim = mpmice_systems::setup::build(&s, 2).expect("periodic MPM scene builds");
            let grid = s.grid();
            let p0 = particles(&mut sim);
            let m_p: f64 = p0.mass.iter().sum();
            let mom0: DVec3 = p0.mass.iter().zip(&p0.v).map(|(m, v)| *m * *v).sum();
            let (mut crossed, mut max_stress, mut max_mass_err) = (false, 0.0f64, 0.0f64);
            let n_steps = 8 * cells;
            for _ in 0..n_steps {
                sim.step().expect("step");
                let p = particles(&mut sim);
                let n = nodes(&mut sim);
                max_mass_err =
                    max_mass_err.max((distinct_node_mass(&grid, &axes, &n.mass) - m_p).abs() / m_p);
                crossed |= p.x.iter().any(|x| x.x < 0.5);
                for sig in &p.stress {
                    max_stress =
                        max_stress.max(sig.abs().to_cols_array().into_iter().fold(0.0, f64::max));
                }
            }
            let p = particles(&mut sim);
            let tag = format!("{dim}D {shape:?}");
            assert!(crossed, "{tag}: the block never crossed the periodic face");
            // one period of travel (1 m per axis) to round-off of the 128 additions u Δt
            let back =
                p0.x.iter()
                    .zip(&p.x)
                    .map(|(a, b)| (*a - *b).abs().max_element())
                    .fold(0.0, f64::max);
            assert!(
                back < 1e-12,
                "{tag}: particles off their start by {back:e} m"
            );
            let mom: DVec3 = p.mass.iter().zip(&p.v).map(|(m, v)| *m * *v).sum();
            let dmom = (mom - mom0).length() / mom0.length();
            assert!(dmom < 1e-13, "{tag}: momentum changed by {dmom:e}");
            let dv =
                p.v.iter()
                    .map(|v| (*v - DVec3::from_array(velocity)).length())
                    .fold(0.0, f64::max);
            assert!(dv < 1e-13, "{tag}: a particle velocity off by {dv:e} m/s");
            eprintln!(
                "{tag}: back {back:.2e} m, momentum {dmom:.2e}, |v − u| {dv:.2e} m/s, |σ| {max_stress:.2e} Pa, grid mass {max_mass_err:.2e}"
            );
            // stress-free to round-off: σ ≤ 1e-12 E
            assert!(
                max_stress < 1e-11,
                "{tag}: |σ| reached {max_stress:e} Pa (E = 10 Pa)"
            );
            assert!(
                max_mass_err < 1e-13,
                "{tag}: grid mass off by {max_mass_err:e}"
            );
        }
    }
}

/// An elastic layer (E = 1e4 Pa, ν = 0.3, ρ = 1) filling the whole width, 0.25 m thick on a
/// symmetry floor, released under gravity, for 200 steps (four periods of its vertical
/// vibration). The motion is uniform in x, so on a periodic x axis every particle of a row
/// must move as every other, to round-off (the images at the faces folded; unfolded, the
/// face nodes would hold part of the mass or force), and it must be what symmetry planes at
/// x = 0 and x = L give (there the face nodes hold half the mass and force of an interior
/// node): to round-off with linear shape functions; with uGIMP the symmetry run itself is
/// not quite x-uniform at the free surface's corners (its top-row particles next to the
/// planes get v_x ~ 1e-6 v_y; the periodic run has none), so there to 5e-4 (measured
/// 5.5e-5 of the sag in position, 2.3e-4 of max σ_yy in stress, both at those corners).
#[test]
fn x_uniform_layer_is_the_same_with_periodic_and_symmetry_faces() {
    for (shape, tol) in [(ShapeFunction::Linear, 1e-9), (ShapeFunction::Gimp, 5e-4)] {
        let run = |bc: FaceBc| {
            let mut s = moving_box(2, 16, [0.0, 0.0, 0.0], [1.0, 0.25, 0.0], [0.0; 3]);
            s.shape_function = shape;
            s.materials[0].model = Some(
                LinearElasticParams {
                    youngs_modulus: 1.0e4,
                    poisson_ratio: 0.3,
                }
                .spec(),
            );
            s.effects.push(Effect::Gravity);
            s.gravity = [0.0, -9.8, 0.0];
            s.fixed_dt = Some(2e-4);
            s.domain.boundaries.x_lower = bc.clone();
            s.domain.boundaries.x_upper = bc;
            let mut sim = mpmice_systems::setup::build(&s, 2).expect("layer builds");
            let x0 = particles(&mut sim).x;
            for _ in 0..200 {
                sim.step().expect("step");
            }
            (x0, particles(&mut sim))
        };
        let (x0, periodic) = run(FaceBc::Periodic);
        let (_, symmetric) = run(FaceBc::Symmetry);
        let max = |f: &dyn Fn(usize) -> f64| (0..x0.len()).map(f).fold(0.0, f64::max);
        let sag = max(&|i| (periodic.x[i].y - x0[i].y).abs());
        let speed = max(&|i| periodic.v[i].length());
        // x-uniformity of the periodic run: against the row's particle nearest x = L/2
        let row_ref = |i: usize| {
            (0..x0.len())
                .filter(|&k| x0[k].y == x0[i].y)
                .min_by(|&a, &b| (x0[a].x - 0.5).abs().total_cmp(&(x0[b].x - 0.5).abs()))
                .unwrap()
        };
        let refs: Vec<usize> = (0..x0.len()).map(row_ref).collect();
        let row_dy =
            max(&|i| ((periodic.x[i].y - x0[i].y) - (periodic.x[refs[i]].y - x0[refs[i]].y)).abs());
        let row_dv = max(&|i| (periodic.v[i] - periodic.v[refs[i]]).length());
        let drift_x = max(&|i| (periodic.x[i].x - x0[i].x).abs());
        let dx = max(&|i| (periodic.x[i] - symmetric.x[i]).abs().max_element());
        let sigma = max(&|i| symmetric.stress[i].y_axis.y.abs());
        let dsigma = max(&|i| (periodic.stress[i].y_axis.y - symmetric.stress[i].y_axis.y).abs());
        eprintln!(
            "{shape:?}: sag {sag:.3e} m; periodic rows: |Δy| {row_dy:.2e} m, |Δv| {row_dv:.2e} m/s, x drift {drift_x:.2e} m; against symmetry: |Δx| {dx:.3e} m, |Δσ_yy| {dsigma:.3e} of {sigma:.3e} Pa"
        );
        assert!(sag > 1e-5, "{shape:?}: the layer did not move ({sag:e} m)");
        assert!(
            row_dy < 1e-10 * sag,
            "{shape:?}: a row is not uniform: {row_dy:e} m"
        );
        assert!(
            row_dv < 1e-10 * speed,
            "{shape:?}: a row is not uniform: {row_dv:e} m/s"
        );
        assert!(
            drift_x < 1e-10 * sag,
            "{shape:?}: particles moved along x by {drift_x:e} m"
        );
        assert!(
            dx < tol * sag,
            "{shape:?}: positions differ by {dx:e} m (sag {sag:e} m)"
        );
        assert!(
            dsigma < tol * sigma,
            "{shape:?}: σ_yy differs by {dsigma:e} Pa of {sigma:e}"
        );
    }
}

/// The translation box with the block at x in [lo, lo + 0.25] m, moved 0.2 m: (particles,
/// final positions after u₀t, the uniform-translation metrics).
fn translation(
    shape: ShapeFunction,
    periodic: bool,
    lo: f64,
) -> (
    Vec<DVec3>,
    Simulation,
    serde_json::Map<String, serde_json::Value>,
) {
    let mut s = mpmice_scenarios::scenes::coupled_exchange::solid_translation();
    s.resolution = 32;
    s.shape_function = shape;
    if periodic {
        s.domain.boundaries.x_lower = FaceBc::Periodic;
        s.domain.boundaries.x_upper = FaceBc::Periodic;
    }
    s.materials[0].regions[0].shape = Shape::Box {
        lower: [lo, 0.0, 0.0],
        upper: [lo + 0.25, 0.0, 0.0],
    };
    let u0 = mpmice_scenarios::scenes::coupled_exchange::TRANSLATION_SPEED;
    s.end_time = 0.2 / u0;
    let mut sim = mpmice_systems::setup::build(&s, 2).expect("translation scene builds");
    let mut analysis = mpmice_scenarios::analysis::make(&s).unwrap().unwrap();
    analysis.observe(&sim.world);
    let x0 = particles(&mut sim).x;
    while !sim.finished() {
        sim.step().expect("step");
        analysis.observe(&sim.world);
    }
    let m = analysis.finish(&sim.world);
    (x0, sim, m)
}

/// F3 across a periodic face: a steel block (x in [0.7, 0.95] m) and the air around it, all at
/// u₀ = 100 m/s in a 1D box periodic in x (32 cells, uGIMP and linear), momentum exchange
/// K = 1e15, until the block has moved 0.2 m (through x = 1 and back in at x = 0). Every
/// particle and cell keeps u₀ and the pressure stays uniform as well as in the same run on
/// the inflow/outflow tube with the block away from its ends (errors within 2× of that run's
/// and its bounds), and each particle sits at its start plus u₀t, wrapped into [0, 1).
#[test]
fn steel_block_and_air_translate_uniformly_through_a_periodic_box() {
    for shape in [ShapeFunction::Gimp, ShapeFunction::Linear] {
        let (_, _, tube) = translation(shape, false, 0.2);
        let (x0, mut sim, m) = translation(shape, true, 0.7);
        let num = |m: &serde_json::Map<String, serde_json::Value>, k: &str| m[k].as_f64().unwrap();
        let u0 = mpmice_scenarios::scenes::coupled_exchange::TRANSLATION_SPEED;
        let t = sim.clock().time;
        let p = particles(&mut sim);
        let crossed = p.x.iter().filter(|x| x.x < 0.5).count();
        let place = (0..x0.len())
            .map(|i| (p.x[i].x - (x0[i].x + u0 * t).rem_euclid(1.0)).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{shape:?}: {crossed} of {} particles wrapped, placement {place:.2e} m",
            p.len()
        );
        assert!(
            crossed > p.len() / 2,
            "{shape:?}: the block did not cross x = 1"
        );
        assert!(
            place < 1e-11,
            "{shape:?}: a particle is {place:e} m off u₀t"
        );
        for (k, bound) in [
            ("max_particle_velocity_error", 1e-12),
            ("max_cell_velocity_error", 1e-9),
            ("max_pressure_error_fluid_cells", 5e-8),
            ("max_pressure_error", 2e-7),
        ] {
            let (per, open) = (num(&m, k), num(&tube, k));
            eprintln!("  {k}: periodic {per:.3e}, tube {open:.3e}");
            assert!(
                per < bound && per <= 2.0 * open.max(1e-15),
                "{shape:?} {k}: periodic {per:e}, tube {open:e}"
            );
        }
        for dm in m["mass_change"].as_array().unwrap() {
            assert!(dm.as_f64().unwrap().abs() < 1e-13, "{shape:?} {m:?}");
        }
        // the air's ghost cells hold the partner cells' state across the periodic face
        let n = 32;
        let mut q = sim.world.query::<(&Material, &CellFields)>();
        for (mat, cf) in q.iter(&sim.world) {
            if mat.index == 1 {
                assert_eq!(cf.vel[0], cf.vel[n], "{shape:?}: lower ghost");
                assert_eq!(cf.vel[n + 1], cf.vel[1], "{shape:?}: upper ghost");
            }
        }
    }
}
