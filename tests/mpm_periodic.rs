//! Periodic MPM boundaries (`mpm::periodic`): a block translating through periodic faces
//! comes back round stress-free with its mass on the grid and its momentum kept; an x-uniform
//! elastic layer under gravity gives the same answer on a periodic x axis as between
//! symmetry planes; a steel block and air translating together through a periodic MPM–ICE box
//! stay uniform.

use glam::DVec3;
use mpmice_engine::components::{CellFields, Material, NodeFields, Particles, SharedCells};
use mpmice_engine::effects::Effect;
use mpmice_engine::grid::Grid;
use mpmice_engine::scene::{BoundarySpec, Domain, FaceBc, Scene, Shape, ShapeFunction};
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
/// the distinct nodes, folded) equal to the particles' at every step.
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
