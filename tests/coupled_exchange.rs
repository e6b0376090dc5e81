//! The coupled exchange tests of validation.md §2C: a uniform dilute steel/air mixture where
//! only the implicit solid–gas exchange acts. The solid's temperature and velocity are read
//! from its particles, so these check the way through the grid as well as the cell kernel:
//! heat (F4) and momentum (F5) gaps shrink by the exact discrete factor 1/(1 + λΔt) of the
//! backward-Euler exchange, with the conserved sums kept to round-off.

use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{self, RunOptions};

fn run(name: &str, overrides: &[String]) -> runner::Summary {
    let opts = RunOptions {
        threads: 2,
        overrides: overrides.to_vec(),
        ..Default::default()
    };
    let scene = (builtin::find(name).expect("registered").make)();
    let s = runner::run(&scene, &opts).expect("runs");
    assert!(s.ok(), "{name} {overrides:?}: {}", s.status);
    s
}

/// Round-off bound on a gap or a conserved sum relative to its scale, for the ~60 steps of
/// these runs (a few ulps per step).
const ROUND_OFF: f64 = 1e-13;

#[test]
fn solid_gas_heat_exchange_decays_at_the_exact_discrete_rate_through_the_particles() {
    // λΔt from ~5e-6 (H = 3e3) through 0.05 (the default) to ~2e4 (H = 1e12)
    for (h, final_ratio_below) in [(3e3, 1.0), (3e7, 0.1), (1e12, 1e-12)] {
        let s = run("solid-gas-heat-exchange", &[format!("exchange.heat=[{h}]")]);
        let m = |k: &str| s.metric(k);
        assert!(m("steps_observed") >= 50.0, "{:?}", s.metrics);
        assert_eq!(m("window_cells"), 16.0, "{:?}", s.metrics);
        // the particles' T_s − T_g per step: exactly 1/(1 + λΔt) (measured 1.4e-15 of the
        // initial 100 K gap at H = 3e7)
        assert!(m("decay_factor_error") < 1e-12, "H = {h}: {:?}", s.metrics);
        // it decays (a solid whose particles never get the exchange would not)
        assert!(
            m("final_gap_ratio") < final_ratio_below,
            "H = {h}: {:?}",
            s.metrics
        );
        for k in ["overshoot", "monotone_violation", "bound_violation"] {
            assert!(m(k) < ROUND_OFF, "H = {h}: {k} {:?}", s.metrics);
        }
        // Σ_p m_p c_s T_p + Σ_c M_g c_g T_g (measured −2.4e-15 at H = 3e7)
        assert!(
            m("energy_relative_change").abs() < ROUND_OFF,
            "H = {h}: {:?}",
            s.metrics
        );
        // nothing moves: every cell stays the same
        assert!(m("window_gap_spread") < ROUND_OFF, "{:?}", s.metrics);
        assert!(m("window_pressure_spread") < ROUND_OFF, "{:?}", s.metrics);
    }
}

#[test]
fn solid_gas_drag_decays_at_the_exact_discrete_rate_for_any_k() {
    // KΔt from ~2e-7 to ~2e11: bounded, monotone, never past the common velocity
    for k in [1.0, 1e3, 1e5, 1e8, 1e12, 1e18] {
        let s = run("solid-gas-drag", &[format!("exchange.momentum=[{k}]")]);
        let m = |key: &str| s.metric(key);
        assert!(m("steps_observed") >= 10.0, "{:?}", s.metrics);
        // the window (16 cells in the middle) stays uniform: no signal from the ends
        assert_eq!(m("window_cells"), 16.0, "{:?}", s.metrics);
        assert!(
            m("window_gap_spread") < ROUND_OFF,
            "K = {k}: {:?}",
            s.metrics
        );
        assert!(
            m("window_pressure_spread") < ROUND_OFF,
            "K = {k}: {:?}",
            s.metrics
        );
        // the particles' u_s − u_g per step (measured ≤ 6e-16 of the initial 15 m/s)
        assert!(m("decay_factor_error") < 1e-12, "K = {k}: {:?}", s.metrics);
        for key in ["overshoot", "monotone_violation", "bound_violation"] {
            assert!(m(key) < ROUND_OFF, "K = {k}: {key} {:?}", s.metrics);
        }
        // particles + gas momentum of the window cells
        assert!(
            m("momentum_relative_change") < ROUND_OFF,
            "K = {k}: {:?}",
            s.metrics
        );
        if k >= 1e8 {
            // one step at KΔt ≥ 20 leaves ≤ 1/20 of the gap, then round-off
            assert!(m("final_gap_ratio") < 1e-12, "K = {k}: {:?}", s.metrics);
        }
    }
}

#[test]
fn the_heat_path_is_scheduled_only_with_heat_exchange() {
    let listing = |name: &str| -> Vec<String> {
        let scene = (builtin::find(name).unwrap().make)();
        let b = mpmice_systems::setup::build_builder(&scene, &Default::default()).unwrap();
        b.listing().iter().map(|i| i.name.clone()).collect()
    };
    let has = |l: &[String], n: &str| l.iter().any(|s| s.starts_with(n));
    let heat = listing("solid-gas-heat-exchange");
    assert!(has(&heat, "temperature_to_cells"), "{heat:?}");
    assert!(has(&heat, "heat_to_particles"), "{heat:?}");
    for name in ["cylinder", "steel-disk-in-air", "solid-gas-drag"] {
        let l = listing(name);
        assert!(
            !has(&l, "temperature_to_cells") && !has(&l, "heat_to_particles"),
            "{name}: {l:?}"
        );
    }
}
