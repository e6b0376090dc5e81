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

fn errors_of(scene: &mpmice_engine::scene::Scene) -> Vec<mpmice_engine::error::SceneError> {
    match mpmice_systems::setup::build(scene, 1) {
        Ok(_) => panic!("scene should be rejected"),
        Err(e) => e.0,
    }
}

#[test]
fn bad_fluid_input_is_rejected_with_the_field_named() {
    let mut s = sod(20, 1);
    s.materials[0].regions[1].pressure = Some(-5.0);
    let e = errors_of(&s);
    assert!(
        e.iter()
            .any(|e| e.field == "materials[0].regions[1].pressure"),
        "{e:?}"
    );

    let mut s = sod(20, 1);
    s.materials[0].eos = Some(mpmice_systems::eos::ideal_gas::IdealGasParams { gamma: 1.0 }.spec());
    let e = errors_of(&s);
    assert!(
        e.iter()
            .any(|e| e.field == "materials[0].eos.gamma" && e.message.contains("> 1")),
        "{e:?}"
    );

    // two gases whose volume fractions sum to 0.9 in the right half
    let mut s = sod(20, 1);
    let mut other = s.materials[0].clone();
    other.name = "other".into();
    s.materials[0].regions[1].volume_fraction = 0.5;
    other.regions[0].volume_fraction = 0.0;
    other.regions[1].volume_fraction = 0.4;
    s.materials.push(other);
    let e = errors_of(&s);
    let msg = &e[0].message;
    assert!(
        msg.contains("sum to") && msg.contains("`air`") && msg.contains("`other`"),
        "{msg}"
    );
    assert!(
        msg.contains("[11, 0, 0]"),
        "names the first bad cell: {msg}"
    );
}

#[test]
fn single_material_schedules_no_exchange_or_viscosity() {
    let names = |s: &mpmice_engine::scene::Scene| -> Vec<String> {
        let b = mpmice_systems::setup::build_builder(s, &Default::default()).unwrap();
        b.listing().into_iter().map(|x| x.name).collect()
    };
    let one = names(&sod(20, 2));
    for absent in [
        "face_velocities_and_exchange",
        "cell_exchange",
        "viscous_stress",
    ] {
        assert!(
            !one.iter().any(|n| n == absent),
            "{absent} scheduled: {one:?}"
        );
    }
    let two = names(&mpmice_scenarios::scenes::ice::bench_gas());
    for present in [
        "face_velocities_and_exchange",
        "sources_exchange_and_specific_volume",
        "advect_fluids",
        "equilibrium_pressure",
    ] {
        assert!(
            two.iter().any(|n| n == present),
            "{present} missing: {two:?}"
        );
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let scene = mpmice_scenarios::scenes::ice::bench_gas()
        .with_overrides(&["resolution=24".into()])
        .unwrap();
    let state = |threads: usize| {
        let mut sim = mpmice_systems::setup::build(&scene, threads).unwrap();
        for _ in 0..15 {
            sim.step().unwrap();
        }
        let w = &mut sim.world;
        let mut q = w.query::<(&mpmice_engine::components::Material, &CellFields)>();
        let mut v: Vec<(usize, CellFields)> =
            q.iter(w).map(|(m, c)| (m.index, c.clone())).collect();
        v.sort_by_key(|x| x.0);
        let p = w.resource::<SharedCells>().press.clone();
        (v, p)
    };
    let (a, pa) = state(1);
    let (b, pb) = state(2);
    assert!(pa.iter().zip(&pb).all(|(x, y)| x.to_bits() == y.to_bits()));
    for ((_, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x.mass
                .iter()
                .zip(&y.mass)
                .all(|(p, q)| p.to_bits() == q.to_bits())
        );
        assert!(
            x.temp
                .iter()
                .zip(&y.temp)
                .all(|(p, q)| p.to_bits() == q.to_bits())
        );
        assert!(
            x.vel
                .iter()
                .zip(&y.vel)
                .all(|(p, q)| p.x.to_bits() == q.x.to_bits() && p.y.to_bits() == q.y.to_bits())
        );
    }
}

/// The bits of every material's cell mass, temperature and velocity after `steps` steps
/// at 1 thread, with the advection cut into `pieces` pieces (`None`: the default cut).
fn cell_bits(scene: &mpmice_engine::scene::Scene, pieces: Option<usize>, steps: usize) -> Vec<u64> {
    use mpmice_systems::ice::{advect, fields::AdvectionScratch, fields::Layout};
    let mut sim = mpmice_systems::setup::build(scene, 1).unwrap();
    if let Some(k) = pieces {
        let l = Layout::new(&sim.world.resource::<GridRes>().0);
        let mut q = sim.world.query::<&mut AdvectionScratch>();
        for mut s in q.iter_mut(&mut sim.world) {
            s.pieces = advect::piece_work(&l, scene.advection_order == 2, k);
        }
    }
    for _ in 0..steps {
        sim.step().unwrap();
    }
    let w = &mut sim.world;
    let mut q = w.query::<(&mpmice_engine::components::Material, &CellFields)>();
    let mut v: Vec<(usize, Vec<u64>)> = q
        .iter(w)
        .map(|(m, c)| {
            let vel = c.vel.iter().flat_map(|u| u.to_array());
            let bits = c.mass.iter().chain(&c.temp).copied().chain(vel);
            (m.index, bits.map(f64::to_bits).collect())
        })
        .collect();
    v.sort_by_key(|x| x.0);
    v.into_iter().flat_map(|x| x.1).collect()
}

#[test]
fn advection_does_not_depend_on_where_its_pieces_are_cut() {
    // a piece forms the packed rows, gradients and lower-face fluxes of its first rows again:
    // any cut (here cutting z-planes too, next to periodic, wall, symmetry and zero-gradient
    // faces) must give the fluxes of one sweep bit for bit, at both orders
    let gas_2d = mpmice_scenarios::scenes::ice::bench_gas()
        .with_overrides(&["resolution=20".into()])
        .unwrap();
    let mut walls_3d = mpmice_scenarios::scenes::ice::bench_gas_3d()
        .with_overrides(&["resolution=7".into()])
        .unwrap();
    let faces = &mut walls_3d.domain.boundaries;
    (faces.x_lower, faces.x_upper) = (FaceBc::Wall, FaceBc::ZeroGradient);
    (faces.z_lower, faces.z_upper) = (FaceBc::Symmetry, FaceBc::Wall);
    for mut scene in [gas_2d, walls_3d] {
        for order in [2, 1] {
            scene.advection_order = order;
            let one = cell_bits(&scene, Some(1), 6);
            for pieces in [2, 5, 13] {
                assert!(
                    cell_bits(&scene, Some(pieces), 6) == one,
                    "{} order {order}: {pieces} pieces differ from one",
                    scene.name
                );
            }
        }
    }
}

#[test]
fn non_finite_state_fails_the_run_naming_material_and_cell() {
    let scene = sod(20, 1);
    let mut sim = mpmice_systems::setup::build(&scene, 1).unwrap();
    {
        let w = &mut sim.world;
        let mut q = w.query::<&mut CellFields>();
        let mut cf = q.single_mut(w).unwrap();
        cf.temp[5] = f64::NAN;
    }
    let err = sim.step().expect_err("NaN temperature must fail the step");
    // caught where it first shows (the NaN reaches cell 4 through the face velocities)
    assert!(
        err.message.contains("material 0") && err.message.contains("cell [4, 0, 0]"),
        "{}",
        err.message
    );
}

#[test]
fn viscous_shear_wave_decays_at_the_viscous_rate() {
    // transverse velocity u_y = A sin(2πx) in a periodic 1D box decays as exp(−μ v k² t)
    let mut air = region(Shape::Everywhere);
    air.pressure = Some(1e5);
    let mut s = fluid_scene(
        "shear",
        "",
        1,
        32,
        [1.0, 0.0, 0.0],
        0.02,
        vec![Effect::FluidFlow, Effect::Viscosity],
        all_faces(FaceBc::Periodic),
        vec![ideal_gas("air", 1.4, 716.0, vec![air])],
    );
    s.materials[0].viscosity = 1.0;
    let k = 2.0 * std::f64::consts::PI;
    let amp = 1.0;
    let mut sim = mpmice_systems::setup::build(&s, 1).unwrap();
    let grid = sim.world.resource::<GridRes>().0.clone();
    let project = |cf: &CellFields| -> f64 {
        let n = grid.cells[0] as f64;
        grid.interior_cells()
            .map(|c| cf.vel[c].y * (k * grid.cell_center(grid.cell_ijk(c)).x).sin())
            .sum::<f64>()
            * 2.0
            / n
    };
    {
        let w = &mut sim.world;
        let mut q = w.query::<&mut CellFields>();
        let mut cf = q.single_mut(w).unwrap();
        let n = grid.cells[0];
        for i in 0..n + 2 {
            // ghosts 0 and n+1 carry the periodic images
            let x = grid.cell_center([i, 0, 0]).x;
            cf.vel[i].y = amp * (k * x).sin();
        }
    }
    let rho = {
        let w = &mut sim.world;
        let mut q = w.query::<&CellFields>();
        q.single(w).unwrap().rho_micro[1]
    };
    while !sim.finished() {
        sim.step().unwrap();
    }
    let t = sim.clock().time;
    let w = &mut sim.world;
    let mut q = w.query::<&CellFields>();
    let a = project(q.single(w).unwrap());
    let dx = grid.dx.x;
    // decay rate of the discrete Laplacian's sine mode
    let k2 = 2.0 * (1.0 - (k * dx).cos()) / (dx * dx);
    let exact = amp * (-(1.0 / rho) * k2 * t).exp();
    println!("shear wave: amplitude {a:.6} vs {exact:.6} after {t} s");
    assert!(exact < 0.8, "decay too weak to test");
    assert!((a / exact - 1.0).abs() < 0.01, "amplitude {a} vs {exact}");
}

#[test]
fn dirichlet_inflow_adds_exactly_rho_u_t() {
    let mut s = sod(100, 2);
    s.domain.boundaries.x_lower = FaceBc::Dirichlet {
        pressure: None,
        velocity: Some([50.0, 0.0, 0.0]),
        temperature: None,
        density: Some(1.0),
    };
    let mut sim = mpmice_systems::setup::build(&s, 1).unwrap();
    let m0: f64 = mpmice_scenarios::invariants::totals(&mut sim.world)[0].mass;
    while !sim.finished() {
        sim.step().unwrap();
    }
    let t = sim.clock().time;
    let m1: f64 = mpmice_scenarios::invariants::totals(&mut sim.world)[0].mass;
    // the face velocity is the prescribed 50 m/s and the ghost donor carries ρ = 1 kg/m³
    // over the 1 m² face; the waves have not reached either end
    let expected = 1.0 * 50.0 * t;
    assert!(
        ((m1 - m0) / expected - 1.0).abs() < 1e-10,
        "inflow {} vs {expected}",
        m1 - m0
    );
}

#[test]
fn ice_checkpoint_restart_continues_bit_for_bit() {
    use mpmice_engine::io::checkpoint;
    let scene = mpmice_scenarios::scenes::ice::bench_gas()
        .with_overrides(&["resolution=16".into()])
        .unwrap();
    let fields_after = |steps: usize, restart: Option<&std::path::Path>| {
        let mut sim = mpmice_systems::setup::build(&scene, 2).unwrap();
        if let Some(p) = restart {
            checkpoint::restore(&mut sim.world, &scene.to_toml(), p).unwrap();
        }
        for _ in 0..steps {
            sim.step().unwrap();
        }
        let w = &mut sim.world;
        let mut q = w.query::<(&mpmice_engine::components::Material, &CellFields)>();
        let mut v: Vec<(usize, CellFields)> =
            q.iter(w).map(|(m, c)| (m.index, c.clone())).collect();
        v.sort_by_key(|x| x.0);
        v
    };
    let dir = std::env::temp_dir().join(format!("mpmice-ice-restart-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ck = dir.join("state.ck");
    {
        let mut sim = mpmice_systems::setup::build(&scene, 2).unwrap();
        for _ in 0..10 {
            sim.step().unwrap();
        }
        checkpoint::save(&mut sim.world, &scene.to_toml(), &ck).unwrap();
    }
    let straight = fields_after(20, None);
    let resumed = fields_after(10, Some(&ck));
    for ((_, a), (_, b)) in straight.iter().zip(&resumed) {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.mass), bits(&b.mass));
        assert_eq!(bits(&a.temp), bits(&b.temp));
        assert_eq!(bits(&a.sp_vol), bits(&b.sp_vol));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn transverse_velocity_of_a_1d_tube_is_carried_not_dropped() {
    // The advection skips velocity components along unresolved axes only when they are zero
    // everywhere; a uniform transverse u_y must be carried through the shock tube unchanged.
    let mut scene = sod(100, 2);
    for r in &mut scene.materials[0].regions {
        r.velocity = [0.0, 10.0, 0.0];
    }
    let mut sim = mpmice_systems::setup::build(&scene, 1).unwrap();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let grid = sim.world.resource::<GridRes>().0.clone();
    let w = &mut sim.world;
    let mut q = w.query::<&CellFields>();
    let cf = q.single(w).unwrap();
    for c in grid.interior_cells() {
        let u = cf.vel[c];
        assert!((u.y - 10.0).abs() < 1e-9, "cell {c}: u_y = {}", u.y);
        assert_eq!(u.z, 0.0, "cell {c}");
    }
    // the tube did move: the normal velocity is non-zero somewhere
    assert!(grid.interior_cells().any(|c| cf.vel[c].x.abs() > 1.0));
}

#[test]
fn cfl_all_axes_limits_the_step_by_the_slab_thickness() {
    // A 1D tube 1 mm thick: the acoustic CFL over the resolved axis alone gives
    // Δt = CFL·Δx/c; counting the inactive axes (the reference's rule) gives CFL·1 mm/c.
    let first_dt = |all_axes: bool| {
        let mut scene = sod(100, 2);
        scene.domain.upper = [1.0, 1e-3, 1e-3];
        scene.cfl_all_axes = all_axes;
        let mut sim = mpmice_systems::setup::build(&scene, 1).unwrap();
        sim.step().unwrap();
        sim.world
            .resource::<mpmice_engine::resources::SimClock>()
            .dt
    };
    // the fastest signal at t = 0 is the left state's sound speed, at rest
    let c_left = (1.4f64 * 1e5 / 1.0).sqrt();
    let cfl = sod(100, 2).cfl;
    let (dt_x, dt_all) = (first_dt(false), first_dt(true));
    assert!(
        (dt_x / (cfl * 0.01 / c_left) - 1.0).abs() < 1e-9,
        "Δt = {dt_x:e}"
    );
    assert!(
        (dt_all / (cfl * 1e-3 / c_left) - 1.0).abs() < 1e-9,
        "Δt = {dt_all:e}"
    );
}
