//! Two-gas shock tubes with pressure ratios 10 to 1e5 across the material interface (issue
//! #8; validation §3.5 "strong shocks", §3.3 "nearly empty cells"): air on the left, a cold
//! helium on the right (ρ = 0.117683 kg/m³ at every ratio, so its temperature falls with
//! the right pressure), every cell holding both gases (the absent one as a trace, θ ≈ 1e-12).
//! Coupled as the reference's MPMICE inputs are (momentum exchange K = 1e15, heat H = 1e10),
//! each run must reach the end time with every material positive and finite, and its L1
//! errors against the exact two-γ Riemann solution must fall with resolution.

use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{RunOptions, Summary, run};

/// Left pressure of the tube (Pa); the right one is this over the ratio.
const P_LEFT: f64 = 101_325.0;

/// The `air-helium` scene with the right pressure p_L/ratio (temperature consistent with the
/// scene's ρ and c_v), the exact solution to match, both exchanges on, at `cells`.
fn two_gas_tube(ratio: f64, cells: usize) -> Summary {
    let scene = (builtin::find("air-helium").unwrap().make)();
    let helium = &scene.materials[1];
    let (rho_r, cv) = (helium.regions[0].density.unwrap(), helium.specific_heat);
    let p_r = P_LEFT / ratio;
    let t_r = p_r / ((5.0 / 3.0 - 1.0) * rho_r * cv);
    let sets = vec![
        format!("resolution={cells}"),
        format!("materials.1.regions.0.pressure={p_r:e}"),
        format!("materials.1.regions.0.temperature={t_r:e}"),
        format!("analysis.right.p={p_r:e}"),
        r#"effects=["fluid_flow","momentum_exchange","heat_exchange"]"#.into(),
        "exchange.momentum=[1e15]".into(),
        "exchange.heat=[1e10]".into(),
    ];
    let s = run(
        &scene,
        &RunOptions {
            threads: 2,
            overrides: sets,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("ratio {ratio:e}, {cells} cells: {e}"));
    assert!(s.ok(), "ratio {ratio:e}, {cells} cells: {}", s.status);
    assert_eq!(s.metric("nonfinite_cells"), 0.0, "ratio {ratio:e}");
    // no cell needed step 5's pressure floor
    assert_eq!(
        s.invariant("pressure_clamped_cells"),
        0.0,
        "ratio {ratio:e}, {cells} cells"
    );
    s
}

#[test]
fn two_gas_tubes_run_to_the_end_at_every_pressure_ratio() {
    eprintln!("ratio   cells  steps  L1 rho        L1 u          L1 p          p* err     u* err");
    for ratio in [10.0, 1e2, 1e3, 1e4, 1e5] {
        let mut rho = vec![];
        for cells in [100, 200] {
            let s = two_gas_tube(ratio, cells);
            eprintln!(
                "{ratio:6.0e} {cells:6} {:6}  {:.4e}  {:.4e}  {:.4e}  {:+.2e}  {:+.2e}",
                s.steps,
                s.metric("l1_density"),
                s.metric("l1_velocity"),
                s.metric("l1_pressure"),
                s.metric("star_pressure_error"),
                s.metric("star_velocity_error"),
            );
            assert!((s.sim_time - s.metric("time")).abs() <= 1e-12 * s.sim_time);
            rho.push(s.metric("l1_density"));
        }
        assert!(
            rho[1] < rho[0],
            "ratio {ratio:e}: L1(ρ) does not fall from 100 to 200 cells: {rho:?}"
        );
    }
}

#[test]
fn two_gas_tube_at_ratio_1e3_converges() {
    let cells = [100, 200, 400];
    let mut err = [vec![], vec![], vec![]];
    for n in cells {
        let s = two_gas_tube(1e3, n);
        for (k, key) in ["l1_density", "l1_velocity", "l1_pressure"]
            .iter()
            .enumerate()
        {
            err[k].push(s.metric(key));
        }
    }
    for (k, name) in ["ρ", "u", "p"].iter().enumerate() {
        let e = &err[k];
        let orders: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        eprintln!("ratio 1e3: L1({name}) at {cells:?} cells: {e:?}, orders {orders:.2?}");
        assert!(
            e[1] < e[0] && e[2] < e[1],
            "L1({name}) does not fall with resolution: {e:?}"
        );
    }
}
