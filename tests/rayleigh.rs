//! `rayleigh-plate` (validation.md §2C F6): Stokes' first problem driven by a steel MPM plate
//! across a periodic x axis, the no-slip condition made by the momentum exchange alone. At 20
//! and 40 cells over H the gas's x-velocity must converge to U erfc((y − y_p)/(2√(νt))) at an
//! order ≥ 0.7 (measured 1.06; the reference expects about 1), and at second order against
//! the effective wall half a cell above the plate (see `analysis::rayleigh`); the heavy plate
//! must keep U to the drift the gas's momentum takes from it, and the shear start must send
//! no pressure wave. The run is bitwise the same on 1 and 2 threads.

mod mpm_common;

use mpm_common::{num, run};
use mpmice_scenarios::scenes::rayleigh::rayleigh_plate;
use serde_json::{Map, Value};

fn at(resolution: usize, threads: usize) -> Map<String, Value> {
    let mut s = rayleigh_plate();
    s.resolution = resolution;
    run(&s, threads).1
}

#[test]
fn gas_over_the_plate_converges_to_the_erfc_profile() {
    let (coarse, fine) = (at(20, 2), at(40, 2));
    let order = |k: &str| (num(&coarse, k) / num(&fine, k)).log2();
    let l1_order = order("l1_error");
    eprintln!(
        "rayleigh-plate l1_error {:.4e} -> {:.4e} (order {l1_order:.3}), linf {:.4e} -> {:.4e}, effective wall l1 {:.4e} -> {:.4e} (order {:.3})",
        num(&coarse, "l1_error"),
        num(&fine, "l1_error"),
        num(&coarse, "linf_error"),
        num(&fine, "linf_error"),
        num(&coarse, "l1_error_effective_wall"),
        num(&fine, "l1_error_effective_wall"),
        order("l1_error_effective_wall"),
    );
    // the layer is resolved (4.5 and 9 cells across δ) and well inside the box
    assert!((num(&fine, "layer_cells") - 9.0).abs() < 1e-9, "{fine:?}");
    // first order against the plate's surface (measured 0.213 -> 0.102, order 1.06)
    assert!(l1_order >= 0.7, "L1 order {l1_order} {coarse:?} {fine:?}");
    assert!(num(&fine, "l1_error") < 0.15, "{fine:?}");
    assert!(order("linf_error") >= 0.7, "{coarse:?} {fine:?}");
    // second order against the wall at y_p + Δy/2 (measured 5.9e-3 -> 1.5e-3, order 1.94)
    assert!(
        order("l1_error_effective_wall") >= 1.7,
        "{coarse:?} {fine:?}"
    );
    assert!(num(&fine, "l1_error_effective_wall") < 3e-3, "{fine:?}");
    for m in [&coarse, &fine] {
        // the plate keeps U: its mean drifts by what the gas's momentum takes from it
        // (measured −1.8e-4, −1.5e-4 against the exact profile's −1.7e-4) ...
        let drift = num(m, "plate_velocity_drift");
        let expected = num(m, "plate_drift_momentum");
        assert!(
            drift < 0.0 && drift.abs() < 1.5 * expected.abs(),
            "drift {drift:e} against {expected:e}"
        );
        // ... and no particle strays from U by more than 5e-4 of it (measured 2.0e-4)
        assert!(num(m, "plate_max_velocity_deviation") < 5e-4, "{m:?}");
        // no pressure waves from the shear start: |P − P̄₀| ≤ 1e-4 P̄₀ everywhere, every
        // step (measured 1.8e-5, 2.6e-5)
        assert!(num(m, "max_pressure_deviation") < 1e-4, "{m:?}");
    }
}

#[test]
fn rayleigh_plate_is_bitwise_independent_of_the_thread_count() {
    assert_eq!(at(20, 1), at(20, 2));
}

/// The exact solution follows the plate: at ten times the speed (U = 100 m/s, Mach 0.3) the
/// analysis takes U from the plate's region, and the relative error stays that of U = 10 m/s
/// (Stokes' problem is linear in U while the gas stays nearly incompressible: measured 0.1002
/// against 0.1024 at 40 cells; the pressure rises by 0.26 % from the viscous heating).
#[test]
fn the_exact_profile_follows_the_plate_speed() {
    let mut slow = rayleigh_plate();
    slow.resolution = 20;
    let mut fast = slow.clone();
    fast.materials[0].regions[0].velocity = [100.0, 0.0, 0.0];
    let (slow, fast) = (run(&slow, 2).1, run(&fast, 2).1);
    let (e_slow, e_fast) = (num(&slow, "l1_error"), num(&fast, "l1_error"));
    eprintln!("rayleigh-plate at 20 cells: l1_error {e_slow:.4e} (10 m/s), {e_fast:.4e} (100 m/s)");
    assert!((e_fast / e_slow - 1.0).abs() < 0.05, "{slow:?} {fast:?}");
    assert!(
        num(&fast, "plate_max_velocity_deviation") < 5e-4,
        "{fast:?}"
    );
}
