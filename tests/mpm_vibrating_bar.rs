//! Vibrating bar (fixed-free, first mode) against its exact solution at three resolutions,
//! for both shape functions: the velocity error must fall with resolution.

mod mpm_common;

use mpmice_engine::scene::{Scene, ShapeFunction};
use mpmice_scenarios::scenes::mpm::vibrating_bar;

fn error_at(shape: ShapeFunction, resolution: usize) -> f64 {
    let mut s: Scene = vibrating_bar();
    s.shape_function = shape;
    s.resolution = resolution;
    let (_, m) = mpm_common::run(&s, 2);
    mpm_common::num(&m, "velocity_error")
}

fn convergence(shape: ShapeFunction, res: [usize; 3]) {
    let errs: Vec<f64> = res.iter().map(|&r| error_at(shape, r)).collect();
    let orders: Vec<f64> = (1..3)
        .map(|k| (errs[k - 1] / errs[k]).ln() / 2f64.ln())
        .collect();
    eprintln!(
        "vibrating bar {shape:?}: resolution {res:?} velocity_error {errs:?} observed orders {orders:?}"
    );
    for k in 1..3 {
        assert!(
            errs[k] < errs[k - 1],
            "{shape:?}: error did not fall from {} to {} cells: {errs:?}",
            res[k - 1],
            res[k]
        );
    }
    // A consistent discretisation: the error at the finest grid is a small fraction of v0.
    assert!(
        errs[2] < 0.02,
        "{shape:?}: error {} at {} cells",
        errs[2],
        res[2]
    );
}

#[test]
fn vibrating_bar_converges_with_gimp() {
    convergence(ShapeFunction::Gimp, [16, 32, 64]);
}

/// Linear shape functions suffer grid-crossing error (Steffen et al. 2008): once the free-end
/// particle crosses into a cell with no other material, its new node is light and the
/// light-node rule of `mpm::forces` scales its internal force. The end displacement v0/ω =
/// 6.4 mm crosses the end particle's quarter-cell offset above 39 cells/m: at 64 cells/m the
/// error jumps to about 0.075 (measured; 0.17 when the rule dropped the force). The linear
/// study therefore uses 8, 16, 32 cells/m, the range without crossing at the free end.
#[test]
fn vibrating_bar_converges_with_linear() {
    convergence(ShapeFunction::Linear, [8, 16, 32]);
}

/// The `artificial_damping` effect: a_i gets −c·v_i, so the bar's mode obeys
/// ü + c u̇ + ω²u = 0 and its kinetic energy after one period (all energy kinetic) is the
/// undamped run's times exp(−cT). Without the effect a `damping` value is refused (it would be
/// ignored).
#[test]
fn artificial_damping_decays_the_bar_at_the_modal_rate() {
    use mpmice_engine::components::Particles;
    use mpmice_engine::effects::Effect;
    let kinetic = |s: &Scene| {
        let (mut sim, _) = mpm_common::run(s, 2);
        let mut q = sim.world.query::<&Particles>();
        q.iter(&sim.world)
            .map(|p| {
                (0..p.len())
                    .map(|i| 0.5 * p.mass[i] * p.v[i].length_squared())
                    .sum::<f64>()
            })
            .sum::<f64>()
    };
    let plain = vibrating_bar();
    let mut ignored = plain.clone();
    ignored.damping = 0.5;
    let mut damped = ignored.clone();
    damped.effects.push(Effect::ArtificialDamping);
    let refused = ignored.validate().expect_err("damping without its effect");
    assert!(
        refused.to_string().contains("damping")
            && refused.to_string().contains("artificial_damping"),
        "{refused}"
    );
    let (k0, k_damped) = (kinetic(&plain), kinetic(&damped));
    let expected = (-0.5 * plain.end_time).exp();
    eprintln!(
        "artificial damping c = 0.5/s: KE(T) ratio {:.4}, modal theory {expected:.4}",
        k_damped / k0
    );
    assert!(
        (k_damped / k0 - expected).abs() < 0.01,
        "ratio {} vs {expected}",
        k_damped / k0
    );
}
