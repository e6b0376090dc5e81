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

/// Where step 5's linear increment asks for a pressure at or below the floor, the cell's
/// volume condition is solved unlinearised instead (`ice::pressure`): a near-vacuum double
/// rarefaction (Sod's left state on both sides moving apart at ∓5, exact p* = 2.1e-6) drives
/// P_eq + ΔP below the floor in the cells at the centre (it was clamped there before), and now
/// those cells take the gas's isentropic root; `summary.json` counts them, no cell is
/// clamped, and the run stays positive. The Sod tube itself needs neither.
#[test]
fn step5_takes_the_volume_root_where_the_linear_increment_fails_and_counts_it() {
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
    let roots = s.invariant("pressure_expansion_roots");
    eprintln!(
        "near-vacuum: {roots} root cell-steps, {} clamped; status {}",
        s.invariant("pressure_clamped_cells"),
        s.status
    );
    assert!(roots > 0.0, "no cell took the root");
    assert_eq!(s.invariant("pressure_clamped_cells"), 0.0);
    assert!(s.invariants["pressure_clamped_first_step"].is_null());
    assert!(s.ok(), "{}", s.status);
    let sod = run_sod(vec![]);
    assert!(sod.ok(), "{}", sod.status);
    assert_eq!(sod.invariant("pressure_clamped_cells"), 0.0);
    assert_eq!(sod.invariant("pressure_expansion_roots"), 0.0);
}

/// Run a built-in scene at a resolution with overrides on 2 threads (no VTK frames).
fn run_builtin(name: &str, resolution: usize, extra: &[&str]) -> mpmice_scenarios::runner::Summary {
    let scene = (builtin::find(name).unwrap().make)();
    let mut overrides = vec![format!("resolution={resolution}"), "output.frames=0".into()];
    overrides.extend(extra.iter().map(|s| s.to_string()));
    let s = run(
        &scene,
        &RunOptions {
            threads: 2,
            overrides,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(s.ok(), "{name} at {resolution} cells: {}", s.status);
    assert_eq!(s.metric("nonfinite_cells"), 0.0, "{name} at {resolution}");
    s
}

/// Cold gas driven into a reflecting wall (`wall-shock`): with the compressive artificial
/// viscosity of the face pressures, the gas is stopped at the wall by the shock pressure at
/// once, so the layer where the density departs from the exact ρ* = 6 by more than 2 % is
/// the classic wall-heating cell (≤ 2 cells) at every resolution, i.e. it shrinks like h,
/// and L1(ρ) falls at first order. Without it the wall cell's gas piles up nearly
/// isentropically (ρ +35 %, T 0.74× exact) and the layer is ~15 cells at every resolution.
#[test]
fn wall_shock_layer_is_a_cell_or_two_and_shrinks_with_h() {
    let (coarse, fine) = (
        run_builtin("wall-shock", 100, &[]),
        run_builtin("wall-shock", 200, &[]),
    );
    let layer = |s: &mpmice_scenarios::runner::Summary| s.metric("wall_layer_cells");
    let width = |s: &mpmice_scenarios::runner::Summary| s.metric("wall_layer_width");
    let (l1_c, l1_f) = (coarse.metric("l1_density"), fine.metric("l1_density"));
    eprintln!(
        "wall shock: layer {} / {} cells, peak error {:.3} / {:.3}, wall T ratio {:.3}, L1(ρ) {l1_c:.3e} / {l1_f:.3e}",
        layer(&coarse),
        layer(&fine),
        coarse.metric("wall_peak_error"),
        fine.metric("wall_peak_error"),
        fine.metric("wall_cell_temperature_ratio"),
    );
    for s in [&coarse, &fine] {
        assert!(layer(s) <= 2.0, "wall layer of {} cells", layer(s));
        assert!(
            s.metric("wall_peak_error") < 0.15,
            "peak wall error {}",
            s.metric("wall_peak_error")
        );
    }
    assert!(width(&fine) <= 0.5 * width(&coarse) + 1e-12);
    assert!(l1_c / l1_f > 1.8, "L1(ρ) {l1_c:e} → {l1_f:e}");
    // the same run without the artificial viscosity: the wall cell's gas piles up far above
    // ρ* (and, since the one-material changes of issue #9 A.4, the run stops there with a
    // negative temperature in the wall cell, named by the health check)
    let scene = (builtin::find("wall-shock").unwrap().make)();
    let off = run(
        &scene,
        &RunOptions {
            threads: 2,
            overrides: vec![
                "resolution=100".into(),
                "output.frames=0".into(),
                "artificial_viscosity=0".into(),
            ],
            ..Default::default()
        },
    )
    .unwrap();
    eprintln!(
        "wall shock without artificial viscosity: layer {} cells, wall ρ error {:.3}, status {}",
        layer(&off),
        off.metric("wall_cell_density_error"),
        off.status
    );
    assert!(off.ok() || off.status.contains("cell [99, 0, 0]: temperature"));
    assert!(off.metric("wall_cell_density_error") > 0.3);
}

/// LeBlanc's tube (pressure ratio 1e9, density ratio 1e3): positive and finite, and the
/// shock within 2 % of its travel at 100, 200 and 400 cells. With the paper's
/// inverse-density face pressure and the start-of-step donor density in the advection (the
/// method before, for one material) it ran 14.8, 12.7 and 7.5 % ahead.
#[test]
fn leblanc_shock_position_is_within_two_percent_of_its_travel() {
    let errs: Vec<f64> = [100, 200, 400]
        .iter()
        .map(|&n| run_builtin("leblanc", n, &[]).metric("shock_speed_error"))
        .collect();
    eprintln!("LeBlanc: shock position error / travel {errs:?}");
    assert!(errs.iter().all(|e| e.abs() < 0.02), "{errs:?}");
}

/// Toro's 1-2-3 double rarefaction (`vacuum-tube`): positive and finite with no pressure
/// clamp, L1(ρ) falls at about first order, and the near-vacuum star state off the centre
/// (¼ to ¾ of the star region's half-width from x0) converges to ρ* = 0.0219: its mean
/// relative density error falls over 100/200/400 cells, by more than 2× from 200 to 400, and the
/// mean density over the whole star region (|x − x0| < c* t) falls by more than 1.6× per
/// doubling. The gas at x0 keeps the entropy it gained while the velocity jump was a cell
/// wide (no mass crosses x0), the same at every resolution (see the test below), so the
/// centre density does not converge to ρ* (nor in an exact-Riemann Godunov scheme): what the
/// test checks there is that the centre's entropy settles to that resolution-independent
/// value, the change from 200 to 400 cells less than half that from 100 to 200 (5.64, 4.15,
/// 3.77; 3.743 at 800, 3.742 at 1600 and 3200 cells, where the centre pressure is within
/// 0.5 % of p*). (The star-region mean converged before the one-material changes of issue #9
/// A.4 too: −0.76, −0.35, −0.19.)
#[test]
fn vacuum_tube_stays_positive_and_its_star_state_converges() {
    let runs: Vec<_> = [100, 200, 400]
        .iter()
        .map(|&n| run_builtin("vacuum-tube", n, &[]))
        .collect();
    let errs: Vec<f64> = runs.iter().map(|s| s.metric("l1_density")).collect();
    let star: Vec<f64> = runs
        .iter()
        .map(|s| s.metric("mid_star_density_error"))
        .collect();
    let centre: Vec<f64> = runs.iter().map(|s| s.metric("centre_density")).collect();
    let mean: Vec<f64> = runs
        .iter()
        .map(|s| s.metric("star_mean_density_error"))
        .collect();
    let entropy: Vec<f64> = runs
        .iter()
        .map(|s| s.metric("centre_entropy_ratio"))
        .collect();
    eprintln!(
        "vacuum tube: L1(ρ) {errs:?}, mid-star ρ error {star:?}, star-region mean ρ error \
         {mean:?}, centre ρ {centre:?} (exact 0.0219), centre entropy / exact {entropy:?}"
    );
    for s in &runs {
        assert_eq!(s.invariant("pressure_clamped_cells"), 0.0);
        assert!(s.metric("centre_density") > 0.0);
    }
    assert!(errs.windows(2).all(|w| w[0] / w[1] > 1.7), "{errs:?}");
    // (from 200 cells: at 100 the mid-star band is ~5 cells; 0.81 → 0.45 there since the
    // one-material changes of issue #9 A.4, 0.81 → 0.38 before)
    assert!(star[1] / star[2] > 2.0, "{star:?}");
    assert!(star[0] > star[1], "{star:?}");
    assert!(star[2] < 0.2, "{star:?}");
    // the mass of the star region converges (the start-up layer at x0 is O(Δx) of it)
    assert!(mean.windows(2).all(|w| w[0] / w[1] > 1.6), "{mean:?}");
    assert!(mean[2].abs() < 0.25, "{mean:?}");
    // the gas at x0 settles to its start-up entropy
    assert!(
        entropy.iter().all(|s| s.is_finite() && *s > 0.0),
        "{entropy:?}"
    );
    assert!(
        (entropy[2] - entropy[1]).abs() < 0.5 * (entropy[1] - entropy[0]).abs(),
        "{entropy:?}"
    );
}

/// The 1-2-3 problem has no length scale and neither has the scheme (Δt ∝ Δx by the CFL
/// condition): the discrete solution after n steps is the same, cell by cell about x0, at
/// every resolution. So the state the gas at x0 reaches in the steps while the velocity jump
/// spans a few cells (here after 60 steps, over-expanded to ρ ≈ 1.3e-3 ρ*) does not depend on
/// Δx, which is why the centre value carries a fixed start-up error instead of converging
/// (see `centre_metrics` in the Riemann analysis). Checked at 100 and 200 cells: the
/// centre metrics agree and L1(ρ) scales exactly with Δx; an absolute floor, tolerance or
/// length entering the scheme breaks this.
#[test]
fn vacuum_tube_start_up_is_the_same_at_every_resolution() {
    let at = |n: usize| {
        let scene = (builtin::find("vacuum-tube").unwrap().make)();
        let s = run(
            &scene,
            &RunOptions {
                threads: 2,
                overrides: vec![format!("resolution={n}"), "output.frames=0".into()],
                max_steps: Some(60),
                ..Default::default()
            },
        )
        .unwrap();
        assert!(s.ok(), "{n} cells: {}", s.status);
        assert_eq!(s.steps, 60);
        s
    };
    let (coarse, fine) = (at(100), at(200));
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
    for key in [
        "centre_density",
        "centre_entropy_ratio",
        "centre_temperature_ratio",
        "centre_pressure_error",
        "centre_layer_cells",
    ] {
        let (a, b) = (coarse.metric(key), fine.metric(key));
        eprintln!("after 60 steps, {key}: {a} (100 cells), {b} (200 cells)");
        assert!(same(a, b), "{key}: {a} vs {b}");
    }
    let (l1_c, l1_f) = (coarse.metric("l1_density"), fine.metric("l1_density"));
    assert!(
        (l1_c / (2.0 * l1_f) - 1.0).abs() < 1e-10,
        "{l1_c} vs 2 × {l1_f}"
    );
}
