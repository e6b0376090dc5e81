//! ICE pipeline on its own: a 1D shock tube (smoke test against Sod's star state), bad input.

use mpmice_engine::components::{CellFields, SharedCells};
use mpmice_engine::effects::Effect;
use mpmice_engine::resources::GridRes;
use mpmice_engine::scene::{FaceBc, Shape};
use mpmice_scenarios::scenes::ice::{all_faces, fluid_scene, ideal_gas, region};

fn sod(resolution: usize, order: u8) -> mpmice_engine::scene::Scene {
    let mut left = region(Shape::Box {
        lower: [0.0; 3],
        upper: [0.5, 1.0, 1.0],
    });
    left.pressure = Some(1e5);
    left.density = Some(1.0);
    let mut right = region(Shape::Box {
        lower: [0.5, 0.0, 0.0],
        upper: [1.0, 1.0, 1.0],
    });
    right.pressure = Some(1e4);
    right.density = Some(0.125);
    let mut s = fluid_scene(
        "sod-smoke",
        "",
        1,
        resolution,
        [1.0, 0.0, 0.0],
        6.3e-4,
        vec![Effect::FluidFlow],
        all_faces(FaceBc::ZeroGradient),
        vec![ideal_gas("air", 1.4, 716.0, vec![left, right])],
    );
    s.advection_order = order;
    s
}

#[test]
fn sod_shock_tube_reaches_the_star_state() {
    for order in [1, 2] {
        let scene = sod(200, order);
        let mut sim = mpmice_systems::setup::build(&scene, 2).expect("build");
        let mut steps = 0;
        while !sim.finished() {
            sim.step().expect("step");
            steps += 1;
        }
        let w = &mut sim.world;
        let grid = w.resource::<GridRes>().0.clone();
        let p = w.resource::<SharedCells>().press.clone();
        let cf = w.query::<&CellFields>().single(w).unwrap().clone();
        // star region sits between the contact (x ≈ 0.5 + u* t ≈ 0.685) and the shock (≈ 0.85)
        let (mut ps, mut us, mut n) = (0.0, 0.0, 0.0);
        for c in grid.interior_cells() {
            let x = grid.cell_center(grid.cell_ijk(c)).x;
            if (0.72..0.80).contains(&x) {
                ps += p[c];
                us += cf.vel[c].x;
                n += 1.0;
            }
        }
        let (ps, us) = (ps / n, us / n);
        println!("order {order}: {steps} steps, p* = {ps:.1} Pa, u* = {us:.2} m/s");
        // Toro: p* = 0.30313 p_L, u* = 0.92745 √(p_L/ρ_L)
        assert!((ps / 30313.0 - 1.0).abs() < 0.02, "p* = {ps}");
        assert!(
            (us / (0.92745 * 316.227766) - 1.0).abs() < 0.02,
            "u* = {us}"
        );
    }
}
