//! The coupled exchange tests of validation.md §2C: a uniform dilute steel/air mixture where
//! only the implicit solid–gas exchange acts. The solid's temperature and velocity are read
//! from its particles, so these check the way through the grid as well as the cell kernel:
//! heat (F4) and momentum (F5) gaps shrink by the exact discrete factor 1/(1 + λΔt) of the
//! backward-Euler exchange, with the conserved sums kept to round-off; and a steel block
//! translating with the air through an inflow/outflow tube (F3) keeps the uniform state, and
//! an air column compressed slowly by a heavy piston (F1) follows the isentrope.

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
    // the same through the 2D and 3D transfers (GIMP), and with linear shape functions
    // (measured 1.7e-15 and 2.9e-15)
    let variants: [&[&str]; 3] = [
        &[
            "dimension=2",
            "domain.upper=[1.0, 0.25, 0.0]",
            "resolution=8",
        ],
        &[
            "dimension=3",
            "domain.upper=[1.0, 0.25, 0.25]",
            "resolution=8",
        ],
        &["shape_function=linear"],
    ];
    for sets in variants {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let s = run("solid-gas-heat-exchange", &sets);
        let m = |k: &str| s.metric(k);
        assert!(m("decay_factor_error") < 1e-12, "{sets:?}: {:?}", s.metrics);
        assert!(m("final_gap_ratio") < 0.1, "{sets:?}: {:?}", s.metrics);
        assert!(
            m("energy_relative_change").abs() < ROUND_OFF,
            "{sets:?}: {:?}",
            s.metrics
        );
        assert!(m("overshoot") < ROUND_OFF, "{sets:?}: {:?}", s.metrics);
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

#[test]
fn a_steel_block_translating_with_the_air_keeps_the_uniform_state() {
    // F3: block and air at u₀ = 100 m/s, inflow/outflow tube, K = 1e15, two cells of travel;
    // and with the first-order advection and with linear shape functions
    for sets in [
        vec![],
        vec!["advection_order=1".to_string()],
        vec!["shape_function=linear".to_string()],
    ] {
        let s = run("solid-translation", &sets);
        let m = |k: &str| s.metric(k);
        assert!(
            (m("translation") - 2.0 / 64.0).abs() < 1e-12,
            "{:?}",
            s.metrics
        );
        // velocities at u₀ (measured 3.7e-14 on the particles, 8.5e-13 in the cells; before
        // the solid's m_tiny floor kept its velocity in step 1 the air lost m_tiny u₀ per
        // empty cell and step to it: 3.1e-10)
        assert!(
            m("max_particle_velocity_error") < 1e-12,
            "{sets:?} {:?}",
            s.metrics
        );
        assert!(
            m("max_cell_velocity_error") < 1e-10,
            "{sets:?} {:?}",
            s.metrics
        );
        // the centroid moves by u₀t to round-off of the translation (measured 1.7e-13)
        assert!(
            m("centroid_relative_error") < 1e-11,
            "{sets:?} {:?}",
            s.metrics
        );
        // the pressure where the air holds ≥ 1e-3 of a cell: 1e-8 (measured 8.1e-9, 6.2e-10
        // first order); everywhere, including the cells just inside the block where the air is
        // a trace (θ 1e-5..1e-9) and Σθκ ≈ κ_steel = 1/117 GPa, so that δp = δθ/Σθκ turns a
        // volume mismatch of 1e-13 of a cell into 1.2e-7 p: 1e-7 (measured 3.0e-8)
        assert!(
            m("max_pressure_error_fluid_cells") < 1e-8,
            "{sets:?} {:?}",
            s.metrics
        );
        assert!(m("max_pressure_error") < 1e-7, "{sets:?} {:?}", s.metrics);
        // masses and momentum: what flows in flows out (measured 3.5e-14 and 1.2e-14)
        let dm = s.metrics["mass_change"].as_array().unwrap();
        assert_eq!(dm[0].as_f64().unwrap(), 0.0, "{:?}", s.metrics);
        assert!(dm[1].as_f64().unwrap().abs() < 1e-12, "{:?}", s.metrics);
        assert!(m("momentum_relative_change") < 1e-12, "{:?}", s.metrics);
    }
}

#[test]
fn an_air_column_compressed_by_a_heavy_piston_follows_the_isentrope() {
    // F1: ~9 % compression over 20 ms (the column's acoustic time is 1.4 ms); the air's own
    // volume V against the piston's face L: the same compression ratio
    let coarse = run("adiabatic-piston", &["resolution=32".to_string()]);
    let fine = run("adiabatic-piston", &[]);
    for s in [&coarse, &fine] {
        let m = |k: &str| s.metric(k);
        assert!(m("volume_ratio") < 0.92, "{:?}", s.metrics);
        // V/V₀ and L/L₀ agree (measured 1.7e-5 at 32 cells, 3.7e-6 at 64)
        assert!(m("length_mismatch") < 1e-4, "{:?}", s.metrics);
    }
    // T̄ and p̄ against T₀(V₀/V)^(γ−1), p₀(V₀/V)^γ over the whole run: measured 2.3e-4 and
    // 1.1e-3 at 32 cells, 8.3e-5 and 3.8e-4 at 64 (3.5e-5 and 1.4e-4 at 128)
    let (t32, p32) = (
        coarse.metric("temperature_error"),
        coarse.metric("pressure_error"),
    );
    let (t64, p64) = (
        fine.metric("temperature_error"),
        fine.metric("pressure_error"),
    );
    assert!(t32 < 5e-4 && p32 < 2e-3, "{:?}", coarse.metrics);
    assert!(t64 < 2e-4 && p64 < 1e-3, "{:?}", fine.metrics);
    // and they fall with the grid
    assert!(
        t64 < 0.6 * t32 && p64 < 0.6 * p32,
        "T {t32} → {t64}, p {p32} → {p64}"
    );
}

#[test]
fn the_heat_path_and_the_translation_do_not_depend_on_the_thread_count() {
    let with_threads = |name: &str, sets: &[&str], threads: usize| {
        let opts = RunOptions {
            threads,
            overrides: sets.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        };
        let scene = (builtin::find(name).unwrap().make)();
        runner::run(&scene, &opts).expect("runs").metrics
    };
    let cases: [(&str, &[&str]); 2] = [
        (
            "solid-gas-heat-exchange",
            &[
                "dimension=2",
                "domain.upper=[1.0, 0.25, 0.0]",
                "resolution=8",
            ],
        ),
        ("solid-translation", &["end_time=5e-5"]),
    ];
    for (name, sets) in cases {
        let (one, two) = (with_threads(name, sets, 1), with_threads(name, sets, 2));
        // every metric to the last bit (serde_json compares the f64 values exactly)
        assert_eq!(one, two, "{name}");
    }
}

#[test]
fn the_energy_invariant_counts_the_heat_the_solid_gives_the_gas() {
    // The summary's `energy_relative_change` left out the solid's m c_v T: with the exchange
    // alone acting it reported +0.31 for this box, while the analysis's own total was 2e-15.
    let s = run("solid-gas-heat-exchange", &[]);
    let totals = |when: &str, name: &str, key: &str| {
        s.invariants[when]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["name"] == name)
            .unwrap_or_else(|| panic!("{when} {name}"))[key]
            .as_f64()
            .unwrap()
    };
    let gas_gain = totals("final", "air", "stored") - totals("initial", "air", "stored");
    let solid_loss = totals("initial", "steel", "thermal") - totals("final", "steel", "thermal");
    // the heat moved (the gas gained 47 kJ, 31 % of its energy) and came from the particles
    assert!(
        gas_gain > 0.1 * totals("initial", "air", "stored"),
        "{gas_gain}"
    );
    // to round-off of the solid's heat, 6.6e8 J (the difference of two such sums)
    let solid_heat = totals("initial", "steel", "thermal");
    assert!(
        (solid_loss - gas_gain).abs() < ROUND_OFF * solid_heat,
        "solid gave {solid_loss} J, gas gained {gas_gain} J"
    );
    let de = s.invariant("energy_relative_change");
    assert!(de.abs() < ROUND_OFF, "energy_relative_change = {de}");
}
