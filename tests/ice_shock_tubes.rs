//! ICE shock tubes against the exact Riemann solution (one and two γ) and the exchange
//! relaxation box against the exact discrete decay (validation I1, I4, F4/F5, §3.2).

use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{RunOptions, Summary, run};
use std::time::Instant;

const RESOLUTIONS: [usize; 4] = [100, 200, 400, 800];

fn run_scene(name: &str, sets: &[String]) -> Summary {
    let scene = (builtin::find(name)
        .unwrap_or_else(|| panic!("no built-in `{name}`"))
        .make)();
    let opts = RunOptions {
        threads: 2,
        overrides: sets.to_vec(),
        ..Default::default()
    };
    let s = run(&scene, &opts).unwrap_or_else(|e| panic!("{name} {sets:?}: {e}"));
    assert!(s.ok(), "{name} {sets:?}: {}", s.status);
    s
}

fn sets(pairs: &[(&str, String)]) -> Vec<String> {
    pairs.iter().map(|(k, v)| format!("{k}={v}")).collect()
}

/// Least-squares slope of −log(error) against log(resolution).
fn fitted_order(res: &[usize], err: &[f64]) -> f64 {
    let x: Vec<f64> = res.iter().map(|&n| (n as f64).ln()).collect();
    let y: Vec<f64> = err.iter().map(|e| -e.ln()).collect();
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

/// L1 errors (ρ, u, p) of `scene` at each resolution, for one advection order.
fn study(scene: &str, order: u8) -> [Vec<f64>; 3] {
    let mut out = [vec![], vec![], vec![]];
    for n in RESOLUTIONS {
        let s = run_scene(
            scene,
            &sets(&[
                ("resolution", n.to_string()),
                ("advection_order", order.to_string()),
            ]),
        );
        for (k, key) in ["l1_density", "l1_velocity", "l1_pressure"]
            .iter()
            .enumerate()
        {
            out[k].push(s.metric(key));
        }
    }
    out
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.4e}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn assert_falls(label: &str, err: &[f64]) {
    for w in err.windows(2) {
        assert!(
            w[1] < w[0],
            "{label}: error does not fall with resolution: {err:?}"
        );
    }
}

#[test]
fn sod_errors_fall_with_resolution_and_orders_are_reported() {
    for order in [1u8, 2] {
        let [rho, u, p] = study("sod", order);
        eprintln!(
            "sod, advection order {order}: L1(ρ) {} (order {:.3}), L1(u) {} (order {:.3}), L1(p) {} (order {:.3})",
            list(&rho),
            fitted_order(&RESOLUTIONS, &rho),
            list(&u),
            fitted_order(&RESOLUTIONS, &u),
            list(&p),
            fitted_order(&RESOLUTIONS, &p)
        );
        assert_falls("sod L1(ρ)", &rho);
        assert_falls("sod L1(u)", &u);
        assert_falls("sod L1(p)", &p);
    }
}

#[test]
fn sod_second_order_l1_density_order_at_least_0_6() {
    let mut rho = vec![];
    let mut star = String::new();
    for n in RESOLUTIONS {
        let s = run_scene("sod", &sets(&[("resolution", n.to_string())]));
        rho.push(s.metric("l1_density"));
        star += &format!(
            " {n}: u {:+.2e} p {:+.2e};",
            s.metric("star_velocity_error"),
            s.metric("star_pressure_error")
        );
    }
    let order = fitted_order(&RESOLUTIONS, &rho);
    eprintln!(
        "sod second order: L1(ρ) {}, fitted order {order:.3}; mean star-state errors{star}",
        list(&rho)
    );
    assert!(
        order >= 0.6,
        "fitted L1(ρ) order {order:.3} < 0.6: {rho:?}; mean star-state errors{star}"
    );
}

#[test]
fn sod_si_matches_the_reference_table() {
    // Uintah (riemann_sm.ups, test1_dx.tst) L1(ρ) in kg/m³ at 100/200/400/800 cells.
    const UINTAH: [f64; 4] = [1.09e-2, 6.36e-3, 4.15e-3, 2.88e-3];
    let mut rho = vec![];
    eprintln!(
        "sod-si (second order, CFL 0.25 over all axes of the 1 m × 1 mm × 1 mm tube):\n  cells   L1(rho) kg/m3   Uintah      ratio   wall s"
    );
    for (i, n) in RESOLUTIONS.into_iter().enumerate() {
        let t0 = Instant::now();
        let s = run_scene("sod-si", &sets(&[("resolution", n.to_string())]));
        let wall = t0.elapsed().as_secs_f64();
        let e = s.metric("l1_density");
        eprintln!(
            "  {n:5}   {e:.4e}      {:.3e}   {:.3}   {wall:.3}",
            UINTAH[i],
            e / UINTAH[i]
        );
        rho.push(e);
    }
    let order = fitted_order(&RESOLUTIONS, &rho);
    eprintln!(
        "  fitted L1(ρ) order {order:.3} (Uintah's table: {:.3})",
        fitted_order(&RESOLUTIONS, &UINTAH)
    );
    assert_falls("sod-si L1(ρ)", &rho);
    assert!(order >= 0.6, "sod-si fitted L1(ρ) order {order:.3} < 0.6");
    // Same grid and time-step rule as the reference (the scene's `cfl_all_axes`): a lower
    // L1(ρ) than the reference at every resolution.
    for (e, r) in rho.iter().zip(UINTAH) {
        assert!(e < &r, "L1(ρ) {e:.4e} is not below the reference's {r:.4e}");
    }
}

#[test]
fn air_helium_interface_stays_quiet() {
    let mut rho = vec![];
    let mut osc = vec![];
    for n in [100usize, 200, 400] {
        let s = run_scene("air-helium", &sets(&[("resolution", n.to_string())]));
        let (op, ou) = (
            s.metric("interface_pressure_oscillation"),
            s.metric("interface_velocity_oscillation"),
        );
        eprintln!(
            "air-helium {n}: L1 ρ {:.4e} u {:.4e} p {:.4e}; interface Δp/p* {op:.2e}, Δu/u* {ou:.2e}, max|p−p*|/p* {:.2e}, max|u−u*|/u* {:.2e}",
            s.metric("l1_density"),
            s.metric("l1_velocity"),
            s.metric("l1_pressure"),
            s.metric("interface_pressure_error"),
            s.metric("interface_velocity_error"),
        );
        assert_eq!(s.metric("nonfinite_cells"), 0.0);
        // Exact p and u are uniform across the contact: any spread is spurious.
        assert!(
            op < 0.05 && ou < 0.05,
            "interface oscillation Δp/p* = {op:.3e}, Δu/u* = {ou:.3e}"
        );
        rho.push(s.metric("l1_density"));
        osc.push((op, ou));
    }
    assert_falls("air-helium L1(ρ)", &rho);
    assert!(
        osc[2].0 < osc[0].0 && osc[2].1 < osc[0].1,
        "interface oscillation does not shrink: {osc:?}"
    );
}

#[test]
fn exchange_relaxation_decays_at_the_exact_discrete_rate_for_any_k() {
    for e in [0, 3, 6, 9, 12, 15, 18, 20] {
        let k = format!("[1e{e}]");
        let s = run_scene(
            "exchange-relaxation",
            &sets(&[("exchange.momentum", k.clone()), ("exchange.heat", k)]),
        );
        let (err, over) = (s.metric("decay_factor_error"), s.metric("overshoot"));
        let (dm, de) = (
            s.metric("momentum_relative_change"),
            s.metric("energy_relative_change"),
        );
        eprintln!(
            "exchange K = H = 1e{e}: {} steps, decay error {err:.2e}, overshoot {over:.2e}, momentum {dm:.2e}, energy {de:.2e}, gaps u {:.3e} T {:.3e}",
            s.steps,
            s.metric("final_velocity_gap_ratio"),
            s.metric("final_temperature_gap_ratio"),
        );
        assert!(s.steps >= 10);
        // Per step Δq_{n+1} = Δq_n/(1 + λΔt) to round-off (relative to the initial gap).
        assert!(err <= 1e-12, "K = 1e{e}: decay factor error {err:e}");
        assert!(
            over <= 1e-14,
            "K = 1e{e}: overshoot past the common value {over:e}"
        );
        assert!(dm <= 1e-13, "K = 1e{e}: momentum change {dm:e}");
        assert!(de.abs() <= 1e-13, "K = 1e{e}: total energy change {de:e}");
    }
}

#[test]
fn water_tube_converges_to_the_exact_stiffened_gas_solution() {
    // One stiffened gas (γ = 4.4, p∞ = 6e8 Pa), 1e9 | 1e5 Pa at ρ = 1000: the temperature
    // update and conserved → primitive use e = c_v T + p∞/ρ. Before they did (e = c_v T), the
    // run converged to u* +37 %, p* −8 % with the shock at 1315 m/s (exact 1967).
    let mut err = [vec![], vec![], vec![]];
    eprintln!(
        "water-tube:  cells  L1 rho      L1 u        L1 p        u* err     p* err     shock speed err  energy change"
    );
    for n in RESOLUTIONS {
        let s = run_scene("water-tube", &sets(&[("resolution", n.to_string())]));
        let (du, dp, ds) = (
            s.metric("star_velocity_error"),
            s.metric("star_pressure_error"),
            s.metric("shock_speed_error"),
        );
        let de = s.invariant("energy_relative_change");
        eprintln!(
            "            {n:5}  {:.4e}  {:.4e}  {:.4e}  {du:+.2e}  {dp:+.2e}  {ds:+.2e}        {de:+.1e}",
            s.metric("l1_density"),
            s.metric("l1_velocity"),
            s.metric("l1_pressure"),
        );
        for (k, key) in ["l1_density", "l1_velocity", "l1_pressure"]
            .iter()
            .enumerate()
        {
            err[k].push(s.metric(key));
        }
        // closed tube: total energy Σ M (e(ρ, T) + ½u²) moves only through faces
        assert!(de.abs() < 1e-12, "{n} cells: energy change {de:e}");
        if n >= 400 {
            // the star state and the shock within a few per cent
            for (what, e) in [("u*", du), ("p*", dp), ("shock speed", ds)] {
                assert!(e.abs() < 0.02, "{n} cells: {what} error {e:+.3e}");
            }
        }
    }
    for (k, name) in ["ρ", "u", "p"].iter().enumerate() {
        eprintln!(
            "water-tube L1({name}) fitted order {:.3}",
            fitted_order(&RESOLUTIONS, &err[k])
        );
        assert_falls(&format!("water-tube L1({name})"), &err[k]);
    }
}
