//! The fluid-only built-in scenes through the runner: `advect` (orders of accuracy, uniform
//! pressure and velocity) and `hydrostatic` (a column at rest stays at rest).

use mpmice_scenarios::runner::{RunOptions, Summary, run};
use mpmice_scenarios::scenes::ice::{ADVECT_SPEED, advect, hydrostatic};

fn run_with(scene: &mpmice_engine::scene::Scene, sets: &[String]) -> Summary {
    let opts = RunOptions {
        threads: 2,
        overrides: sets.to_vec(),
        ..Default::default()
    };
    let s = run(scene, &opts).expect("run");
    assert!(s.ok(), "run failed: {}", s.status);
    s
}

#[test]
fn advect_second_order_beats_first_order_and_keeps_pressure_uniform() {
    let scene = advect();
    let resolutions = [32usize, 64, 128];
    let mut err = [[0.0; 3]; 2];
    for (o, order) in [1u8, 2].iter().enumerate() {
        for (k, n) in resolutions.iter().enumerate() {
            let s = run_with(
                &scene,
                &[
                    format!("resolution={n}"),
                    format!("advection_order={order}"),
                ],
            );
            err[o][k] = s.metric("l1_error_vol_frac");
            // same p and T in both gases: p and u stay uniform to round-off (the level of the
            // equilibration tolerance |Σθ − 1| < 1e-12)
            assert!(
                s.metric("max_pressure_deviation_rel") < 1e-12,
                "{}",
                s.metric("max_pressure_deviation_rel")
            );
            assert!(
                s.metric("max_velocity_deviation") < 1e-10 * ADVECT_SPEED,
                "{}",
                s.metric("max_velocity_deviation")
            );
        }
    }
    let order = |e: &[f64; 3], k: usize| (e[k] / e[k + 1]).log2();
    for (o, e) in err.iter().enumerate() {
        println!(
            "order {}: L1(θ) = {:.3e} {:.3e} {:.3e}, observed orders {:.2} {:.2}",
            o + 1,
            e[0],
            e[1],
            e[2],
            order(e, 0),
            order(e, 1)
        );
    }
    for k in 0..3 {
        assert!(
            err[1][k] < 0.5 * err[0][k],
            "second order not more accurate at n = {}",
            resolutions[k]
        );
    }
    assert!(
        order(&err[1], 1) > 1.5,
        "second-order observed order {}",
        order(&err[1], 1)
    );
    // first order is still pre-asymptotic here (diffusive smearing of the bump): the order
    // rises towards 1 with resolution but must not exceed it
    let o1 = order(&err[0], 1);
    assert!(o1 > 0.4 && o1 < 1.1, "first-order observed order {o1}");
    assert!(
        order(&err[0], 1) > order(&err[0], 0),
        "first-order order does not rise with resolution"
    );
}

#[test]
fn hydrostatic_column_stays_at_rest() {
    let s = run_with(&hydrostatic(), &[]);
    println!(
        "hydrostatic: {} steps, max |u| = {:e} m/s, max |Δp/p| = {:e}",
        s.steps,
        s.metric("max_speed"),
        s.metric("max_pressure_change_rel")
    );
    assert!(s.steps > 200);
    // free fall over one step would be g Δt ≈ 0.35 m/s
    assert!(
        s.metric("max_speed") < 1e-9,
        "max |u| = {}",
        s.metric("max_speed")
    );
    assert!(s.metric("max_pressure_change_rel") < 1e-12);
}

#[test]
fn uniform_column_under_gravity_moves() {
    // the check above can fail: a column started at uniform density (the hydrostatic
    // initialisation skipped by building without gravity) and then put under gravity
    // develops a flow at once
    let mut uniform = hydrostatic();
    uniform.effects = vec![mpmice_engine::effects::Effect::FluidFlow];
    uniform.gravity = [0.0; 3];
    let mut sim = mpmice_systems::setup::build(&uniform, 2).unwrap();
    sim.world
        .resource_mut::<mpmice_systems::ice::fields::IceConfig>()
        .gravity = glam::DVec3::new(0.0, -9.81, 0.0);
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let mut q = sim.world.query::<&mpmice_engine::components::CellFields>();
    let cf = q.single(&sim.world).unwrap();
    let vmax = cf.vel.iter().map(|v| v.length()).fold(0.0, f64::max);
    assert!(vmax > 1e-3, "max |u| = {vmax}");
}
