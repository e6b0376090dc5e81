//! Hard case: a strong shock tube (pressure ratio 1e5, left state of Sod, right
//! p = 1e-5) stays positive and finite and its L1 density error against the exact Riemann
//! solution falls with resolution.

use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{RunOptions, run};

fn strong_tube(resolution: usize) -> mpmice_scenarios::runner::Summary {
    let cv = (builtin::find("sod").unwrap().make)().materials[0].specific_heat;
    let (p_r, rho_r) = (1e-5, 0.125);
    // T = p/(ρ (γ − 1) c_v) with the scene's c_v (T = 1 for ρ = p = 1, γ = 1.4)
    let t_r = p_r / (rho_r * 0.4 * cv);
    let sets = vec![
        format!("resolution={resolution}"),
        "end_time=0.1".into(),
        format!("materials.0.regions.1.pressure={p_r:e}"),
        format!("materials.0.regions.1.temperature={t_r:e}"),
        format!("analysis.right.p={p_r:e}"),
    ];
    let s = run_sod(sets);
    assert!(s.ok(), "resolution {resolution}: {}", s.status);
    s
}

/// Run the built-in `sod` scene with overrides on 2 threads.
fn run_sod(sets: Vec<String>) -> mpmice_scenarios::runner::Summary {
    let scene = (builtin::find("sod").unwrap().make)();
    run(
        &scene,
        &RunOptions {
            threads: 2,
            overrides: sets,
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn strong_shock_tube_stays_positive_and_converges() {
    let errs: Vec<f64> = [100, 200, 400]
        .iter()
        .map(|&n| {
            let s = strong_tube(n);
            assert_eq!(s.metric("nonfinite_cells"), 0.0);
            // step 5's pressure floor must not have been needed
            assert_eq!(s.invariant("pressure_clamped_cells"), 0.0, "{n} cells");
            s.metric("l1_density")
        })
        .collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("strong shock (p ratio 1e5): L1(ρ) {errs:?}, orders {orders:?}");
    assert!(
        errs[1] < errs[0] && errs[2] < errs[1],
        "L1(ρ) must fall: {errs:?}"
    );
}

/// The energy source is in flux form, so in a closed shock tube (symmetry ends, one gas) the
/// total internal + kinetic energy is conserved to round-off while the shock converts kinetic
/// into internal energy.
#[test]
fn shock_tube_conserves_total_energy_to_round_off() {
    for order in [1, 2] {
        let sets = vec![
            "resolution=200".to_string(),
            format!("advection_order={order}"),
        ];
        let s = run_sod(sets);
        assert!(s.ok(), "{}", s.status);
        let de = s.invariant("energy_relative_change");
        let dm = s.invariant("mass_relative_change");
        eprintln!("sod order {order}: energy change {de:e}, mass change {dm:e}");
        assert!(
            de.abs() < 1e-12 && dm.abs() < 1e-12,
            "order {order}: ΔE/E = {de:e}, ΔM/M = {dm:e}"
        );
    }
}

/// A clamp of the step-5 pressure at its floor is counted and reported, not silent: a
/// near-vacuum double rarefaction (Sod's left state on both sides moving apart at ∓5,
/// exact p* = 2.1e-6) drives P_eq + ΔP below the floor in the cells at the centre, and
/// `summary.json` names how many cells, in how many steps, from which step on.
#[test]
fn pressure_clamps_are_counted_and_reported() {
    let u = 5.0;
    let sets = vec![
        format!("materials.0.regions.0.velocity=[{},0,0]", -u),
        format!("materials.0.regions.1.velocity=[{u},0,0]"),
        "materials.0.regions.1.density=1".into(),
        "materials.0.regions.1.pressure=1".into(),
        "materials.0.regions.1.temperature=1".into(),
        format!("analysis.left.u={}", -u),
        format!("analysis.right.u={u}"),
        "analysis.right.rho=1".into(),
        "analysis.right.p=1".into(),
        "end_time=0.05".into(),
    ];
    let s = run_sod(sets);
    let cells = s.invariant("pressure_clamped_cells");
    let steps = s.invariant("pressure_clamped_steps");
    let per_step = s.invariant("pressure_clamped_max_per_step");
    let first = s.invariant("pressure_clamped_first_step");
    eprintln!(
        "near-vacuum: {cells} clamped cell-steps in {steps} steps (≤ {per_step} per step) from step {first}; status {}",
        s.status
    );
    assert!(cells > 0.0 && steps > 0.0, "no clamp reported");
    assert!(per_step >= 1.0 && per_step <= cells && steps <= cells);
    assert!(first >= 0.0 && first < s.steps as f64);
    // and the Sod tube itself needs none
    let sod = run_sod(vec![]);
    assert!(sod.ok(), "{}", sod.status);
    assert_eq!(sod.invariant("pressure_clamped_cells"), 0.0);
    assert!(sod.invariants["pressure_clamped_first_step"].is_null());
}
