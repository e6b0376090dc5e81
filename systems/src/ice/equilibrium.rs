//! Equilibration pressure of one cell (paper step 2): find the single pressure p_eq at which
//! every material, at its own temperature T_m, has the micro-density ρ_m(p_eq, T_m) that makes
//! the volume fractions fill the cell, Σ_m θ_m = 1 with θ_m = ρ̂_m/ρ_m(p).
//!
//! ρ̂_m = M_m/TMV is the normalised macroscopic density, TMV = Σ_m M_m v_m the total material
//! volume from the current specific-volume guesses (the reference iterates on ρ̂, not on
//! M/V). Both fluids ([`FluidEos`]) and solids
//! ([`SolidEos`](crate::eos::SolidEos)) take part, in any mix.
//!
//! A guess that already satisfies the tolerance is returned as is. For cells of ideal gases
//! only, Σθ = Σ_m ρ̂_m (γ_m − 1) c_v,m T_m / p and p_eq is explicit. Otherwise the root of
//! r(p) = Σθ(p) − 1 is found by Newton's method on R(s) = ln Σθ(e^s) in s = ln p (exact in
//! one step for ideal gases, where Σθ ∝ 1/p), safeguarded by a bracket that every evaluation
//! narrows and by bisection in ln p whenever the Newton step leaves the bracket or does not
//! shrink fast enough. Pressures are kept in [`PRESS_MIN`, `PRESS_MAX`].

use super::MAX_MATERIALS;
use crate::eos::{FluidEos, MaterialEos};

/// Convergence tolerance on |Σθ − 1|.
pub const EQUILIBRIUM_TOLERANCE: f64 = 1e-12;
/// Iteration limit (Newton and bisection steps together).
pub const MAX_EQUILIBRIUM_ITERATIONS: u32 = 100;
/// Lowest pressure searched (Pa).
pub const PRESS_MIN: f64 = f64::EPSILON;
/// Highest pressure searched (Pa).
pub const PRESS_MAX: f64 = 1.0 / f64::EPSILON;

/// The state of one cell as the equilibration needs it.
pub struct EquilibriumCell<'a> {
    /// Per-material volumetric EOS.
    pub eos: &'a [MaterialEos],
    /// Cell mass M_m (kg).
    pub mass: &'a [f64],
    /// Current specific-volume guess v_m (m³/kg); for solids 1/ρ_CM(p^n) as the reference does.
    pub sp_vol: &'a [f64],
    /// Temperature T_m (K).
    pub temp: &'a [f64],
    /// Cell volume V (m³); used only to check the inputs.
    pub cell_volume: f64,
    /// Reference pressure of the solid EOS (Pa).
    pub p_ref: f64,
}

/// The converged equilibrium of one cell.
#[derive(Clone, Copy, Debug)]
pub struct EquilibriumResult {
    /// p_eq (Pa).
    pub press: f64,
    /// ρ_m(p_eq, T_m) (kg/m³); entries ≥ n are 0.
    pub rho_micro: [f64; MAX_MATERIALS],
    /// θ_m, Σθ = 1 to [`EQUILIBRIUM_TOLERANCE`]; entries ≥ n are 0.
    pub vol_frac: [f64; MAX_MATERIALS],
    /// Iterations used (evaluations of the residual).
    pub iterations: u32,
}

/// Why a cell did not equilibrate.
#[derive(Debug, Clone)]
pub struct EquilibriumFailure {
    /// What went wrong, with the cell's numbers.
    pub message: String,
    /// Iterations used.
    pub iterations: u32,
    /// The last pressure tried (Pa).
    pub last_press: f64,
}

/// Σθ and d ln Σθ / d ln p at one pressure, with the per-material values.
struct Evaluation {
    sum_theta: f64,
    dlog_sum: f64,
    rho: [f64; MAX_MATERIALS],
    theta: [f64; MAX_MATERIALS],
}

/// Iteration statistics (for tests and diagnostics).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EquilibriumStats {
    /// Accepted Newton steps.
    pub newton: u32,
    /// Bisection (fallback) steps.
    pub bisections: u32,
}

/// Newton on r(p) = Σθ_m(p) − 1 (θ_m = ρ̂_m/ρ_m(p), ρ̂ = M/TMV normalised), with a safeguarded
/// bracket / bisection fallback in log p; tolerance |Σθ − 1| < [`EQUILIBRIUM_TOLERANCE`].
pub fn equilibrate(
    cell: &EquilibriumCell,
    p_guess: f64,
) -> Result<EquilibriumResult, EquilibriumFailure> {
    equilibrate_with_stats(cell, p_guess).0
}

/// [`equilibrate`], also returning how many Newton and bisection steps were taken.
pub fn equilibrate_with_stats(
    cell: &EquilibriumCell,
    p_guess: f64,
) -> (
    Result<EquilibriumResult, EquilibriumFailure>,
    EquilibriumStats,
) {
    mpmice_engine::cpu::wide(
        #[inline(always)]
        || equilibrate_in(cell, p_guess),
    )
}

/// [`equilibrate_with_stats`]' body.
#[inline(always)]
fn equilibrate_in(
    cell: &EquilibriumCell,
    p_guess: f64,
) -> (
    Result<EquilibriumResult, EquilibriumFailure>,
    EquilibriumStats,
) {
    let mut stats = EquilibriumStats::default();
    let fail = |message: String, iterations: u32, last_press: f64| EquilibriumFailure {
        message,
        iterations,
        last_press,
    };
    let rho_hat = match normalised_densities(cell) {
        Ok(r) => r,
        Err(m) => return (Err(fail(m, 0, p_guess)), stats),
    };
    let n = cell.eos.len();

    // A guess that already satisfies the tolerance is kept (no drift of an equilibrated cell).
    if p_guess.is_finite()
        && (PRESS_MIN..=PRESS_MAX).contains(&p_guess)
        && let Some(ev) = evaluate(cell, &rho_hat, p_guess)
        && (ev.sum_theta - 1.0).abs() < EQUILIBRIUM_TOLERANCE
    {
        return (Ok(converged(p_guess, &ev, n, 1)), stats);
    }
    // Ideal gases only: Σθ = Σ ρ̂_m (γ_m − 1) c_v,m T_m / p, so p_eq is explicit.
    let p_ideal = ideal_gas_pressure(cell, &rho_hat);
    if let Some(p) = p_ideal
        && let Some(ev) = evaluate(cell, &rho_hat, p)
        && (ev.sum_theta - 1.0).abs() < EQUILIBRIUM_TOLERANCE
    {
        return (Ok(converged(p, &ev, n, 2)), stats);
    }

    let (mut lo, mut hi) = (PRESS_MIN.ln(), PRESS_MAX.ln());
    let (mut lo_seen, mut hi_seen) = (false, false);
    let p0 = match p_ideal {
        Some(p) => p,
        None if p_guess.is_finite() && p_guess > 0.0 => p_guess,
        None => cell.p_ref,
    };
    let mut s = p0.clamp(PRESS_MIN, PRESS_MAX).ln();
    let mut step_old = hi - lo;
    let mut step = step_old;
    let mut last = f64::NAN;
    let mut used = 0;

    for it in 1..=MAX_EQUILIBRIUM_ITERATIONS {
        used = it;
        let p = s.exp();
        let eval = evaluate(cell, &rho_hat, p);
        let Some(ev) = eval else {
            // A material has no valid density at p (e.g. a linear solid above p_ref + K): too high.
            hi = s;
            hi_seen = true;
            s = 0.5 * (lo + hi);
            stats.bisections += 1;
            continue;
        };
        let r = ev.sum_theta - 1.0;
        last = r;
        if r.abs() < EQUILIBRIUM_TOLERANCE {
            return (Ok(converged(p, &ev, n, it)), stats);
        }
        // Σθ decreases with p: r > 0 means the root lies at higher pressure.
        if r > 0.0 {
            lo = s;
            lo_seen = true;
        } else {
            hi = s;
            hi_seen = true;
        }
        if hi - lo <= 4.0 * f64::EPSILON * s.abs().max(1.0) {
            break;
        }
        let big_r = ev.sum_theta.ln();
        let newton = s - big_r / ev.dlog_sum;
        let inside = newton.is_finite() && newton > lo && newton < hi;
        // Bisect when Newton leaves the bracket or the steps do not at least halve.
        if inside && (2.0 * big_r).abs() <= (step_old * ev.dlog_sum).abs() {
            step_old = step;
            step = newton - s;
            s = newton;
            stats.newton += 1;
        } else {
            step_old = step;
            step = 0.5 * (hi - lo);
            s = 0.5 * (lo + hi);
            stats.bisections += 1;
        }
    }
    let p = s.exp();
    let why = match (lo_seen, hi_seen) {
        (true, false) => format!(
            "Σθ > 1 up to p = {:.3e} Pa (no root below PRESS_MAX)",
            hi.exp()
        ),
        (false, true) => format!(
            "Σθ < 1 down to p = {:.3e} Pa (no positive-pressure root)",
            lo.exp()
        ),
        _ => format!("bracket [{:.6e}, {:.6e}] Pa", lo.exp(), hi.exp()),
    };
    let mut msg = format!(
        "equilibration pressure did not converge in {used} iterations: |Σθ − 1| = {:.3e} at p = {p:.6e} Pa; {why}; materials:",
        last.abs()
    );
    for m in 0..n {
        msg.push_str(&format!(
            " [{m}: M={:.3e} kg, v={:.3e} m³/kg, T={:.1} K]",
            cell.mass[m], cell.sp_vol[m], cell.temp[m]
        ));
    }
    (Err(fail(msg, used, p)), stats)
}

/// The result at a converged pressure.
fn converged(p: f64, ev: &Evaluation, n: usize, iterations: u32) -> EquilibriumResult {
    let mut out = EquilibriumResult {
        press: p,
        rho_micro: [0.0; MAX_MATERIALS],
        vol_frac: [0.0; MAX_MATERIALS],
        iterations,
    };
    out.rho_micro[..n].copy_from_slice(&ev.rho[..n]);
    out.vol_frac[..n].copy_from_slice(&ev.theta[..n]);
    out
}

/// p = Σ_m ρ̂_m (γ_m − 1) c_v,m T_m if every material present is an ideal gas.
fn ideal_gas_pressure(cell: &EquilibriumCell, rho_hat: &[f64; MAX_MATERIALS]) -> Option<f64> {
    let mut p = 0.0;
    for (m, eos) in cell.eos.iter().enumerate() {
        if cell.mass[m] == 0.0 {
            continue;
        }
        match eos {
            MaterialEos::Fluid(FluidEos::IdealGas { gamma, cv }) => {
                p += rho_hat[m] * (gamma - 1.0) * cv * cell.temp[m];
            }
            _ => return None,
        }
    }
    (PRESS_MIN..=PRESS_MAX).contains(&p).then_some(p)
}

/// Check the cell and return ρ̂_m = M_m/TMV with TMV = Σ M_m v_m.
#[inline(always)]
fn normalised_densities(cell: &EquilibriumCell) -> Result<[f64; MAX_MATERIALS], String> {
    let n = cell.eos.len();
    if n == 0 || n > MAX_MATERIALS {
        return Err(format!(
            "equilibration needs 1..={MAX_MATERIALS} materials, got {n}"
        ));
    }
    if cell.mass.len() != n || cell.sp_vol.len() != n || cell.temp.len() != n {
        return Err(format!(
            "equilibration inputs disagree in length: eos {n}, mass {}, sp_vol {}, temp {}",
            cell.mass.len(),
            cell.sp_vol.len(),
            cell.temp.len()
        ));
    }
    if !(cell.cell_volume > 0.0 && cell.cell_volume.is_finite()) {
        return Err(format!(
            "cell volume must be > 0 m³, got {}",
            cell.cell_volume
        ));
    }
    let mut tmv = 0.0;
    for m in 0..n {
        let (mass, v, t) = (cell.mass[m], cell.sp_vol[m], cell.temp[m]);
        if !(mass >= 0.0 && mass.is_finite()) {
            return Err(format!(
                "material {m}: mass must be finite and ≥ 0 kg, got {mass}"
            ));
        }
        if mass > 0.0 {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!(
                    "material {m}: specific volume must be > 0 m³/kg, got {v}"
                ));
            }
            if !(t > 0.0 && t.is_finite()) {
                return Err(format!("material {m}: temperature must be > 0 K, got {t}"));
            }
            tmv += mass * v;
        }
    }
    if tmv <= 0.0 || tmv.is_nan() {
        return Err("equilibration of a cell without material (Σ M v = 0)".to_string());
    }
    let mut rho_hat = [0.0; MAX_MATERIALS];
    for (rh, mass) in rho_hat.iter_mut().zip(cell.mass) {
        *rh = mass / tmv;
    }
    Ok(rho_hat)
}

/// Σθ(p), d ln Σθ/d ln p = −p Σ_m θ_m/(ρ_m ∂p_m/∂ρ) / Σθ, or `None` if an EOS has no valid
/// density at p.
#[allow(clippy::needless_range_loop)] // per-material parallel arrays
#[inline(always)]
fn evaluate(cell: &EquilibriumCell, rho_hat: &[f64; MAX_MATERIALS], p: f64) -> Option<Evaluation> {
    let n = cell.eos.len();
    let mut ev = Evaluation {
        sum_theta: 0.0,
        dlog_sum: 0.0,
        rho: [0.0; MAX_MATERIALS],
        theta: [0.0; MAX_MATERIALS],
    };
    let mut sum_y = 0.0;
    for m in 0..n {
        let t = if cell.mass[m] > 0.0 {
            cell.temp[m]
        } else {
            cell.temp[m].max(f64::MIN_POSITIVE)
        };
        let rho = cell.eos[m].density(p, t, cell.p_ref);
        if cell.mass[m] == 0.0 {
            ev.rho[m] = if rho.is_finite() && rho > 0.0 {
                rho
            } else {
                0.0
            };
            continue;
        }
        if !(rho > 0.0 && rho.is_finite()) {
            return None;
        }
        let (_, dp_drho) = cell.eos[m].pressure(rho, t, cell.p_ref);
        let theta = rho_hat[m] / rho;
        ev.rho[m] = rho;
        ev.theta[m] = theta;
        ev.sum_theta += theta;
        sum_y += theta / (rho * dp_drho);
    }
    ev.dlog_sum = -p * sum_y / ev.sum_theta;
    Some(ev)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eos::{SolidEos, SolidEosKind};

    const P_REF: f64 = 101325.0;
    const AIR: FluidEos = FluidEos::IdealGas {
        gamma: 1.4,
        cv: 717.5,
    };
    const HELIUM: FluidEos = FluidEos::IdealGas {
        gamma: 5.0 / 3.0,
        cv: 3115.6,
    };
    const WATER: FluidEos = FluidEos::StiffenedGas {
        gamma: 4.4,
        p_inf: 6.0e8,
        cv: 1816.0,
    };

    fn steel(modified: bool) -> SolidEos {
        SolidEos {
            kind: SolidEosKind::NeoHookean,
            bulk_modulus: 1.6e11,
            density0: 7850.0,
            modified,
        }
    }

    /// A cell whose materials, at their own T, have the given pressures `p_m` and volumes
    /// `vol_m` (m³, V = Σ vol): returns (eos, mass, sp_vol, temp).
    fn cell_from(
        eos: &[MaterialEos],
        p_m: &[f64],
        vol_m: &[f64],
        temp: &[f64],
    ) -> (Vec<f64>, Vec<f64>, f64) {
        let mut mass = vec![];
        let mut sp_vol = vec![];
        for m in 0..eos.len() {
            let rho = eos[m].density(p_m[m], temp[m], P_REF);
            mass.push(rho * vol_m[m]);
            sp_vol.push(1.0 / rho);
        }
        (mass, sp_vol, vol_m.iter().sum())
    }

    /// Solve and check: converged, Σθ = 1, every EOS gives p_eq, ρ_m θ_m = ρ̂_m.
    fn check(
        eos: &[MaterialEos],
        mass: &[f64],
        sp_vol: &[f64],
        temp: &[f64],
        volume: f64,
        p_guess: f64,
    ) -> (EquilibriumResult, EquilibriumStats) {
        let cell = EquilibriumCell {
            eos,
            mass,
            sp_vol,
            temp,
            cell_volume: volume,
            p_ref: P_REF,
        };
        let (res, stats) = equilibrate_with_stats(&cell, p_guess);
        let r = res.unwrap_or_else(|f| panic!("{}", f.message));
        let n = eos.len();
        let sum: f64 = r.vol_frac[..n].iter().sum();
        assert!(
            (sum - 1.0).abs() < EQUILIBRIUM_TOLERANCE,
            "Σθ − 1 = {}",
            sum - 1.0
        );
        let tmv: f64 = (0..n).map(|m| mass[m] * sp_vol[m]).sum();
        for m in 0..n {
            let (p_m, _) = eos[m].pressure(r.rho_micro[m], temp[m], P_REF);
            assert!(
                (p_m - r.press).abs() <= 1e-9 * r.press.max(1.0),
                "material {m}: p_m = {p_m}, p_eq = {}",
                r.press
            );
            let theta = mass[m] / tmv / r.rho_micro[m];
            assert!((theta - r.vol_frac[m]).abs() <= 1e-14, "θ_{m}");
        }
        eprintln!(
            "p_eq = {:.9e} Pa, iterations = {}, {:?}",
            r.press, r.iterations, stats
        );
        (r, stats)
    }

    #[test]
    fn air_helium_ideal_gases_equilibrate_explicitly() {
        let eos = [MaterialEos::Fluid(AIR), MaterialEos::Fluid(HELIUM)];
        let temp = [300.0, 450.0];
        // Air at 2 bar in 0.3 of the cell, helium at 0.5 bar in 0.7: out of equilibrium.
        let (mass, sp_vol, v) = cell_from(&eos, &[2e5, 5e4], &[0.3e-6, 0.7e-6], &temp);
        let (r, stats) = check(&eos, &mass, &sp_vol, &temp, v, 101325.0);
        // Isothermal ideal gases: p_eq = Σ p_m V_m / V = 0.3·2e5 + 0.7·5e4.
        assert!((r.press - 95_000.0).abs() < 1e-8 * 95_000.0, "{}", r.press);
        assert!((r.vol_frac[0] - 0.6 / 0.95).abs() < 1e-12);
        assert!(
            r.iterations <= 3 && stats.bisections == 0,
            "{} {stats:?}",
            r.iterations
        );
    }

    #[test]
    fn air_and_stiffened_water() {
        let eos = [MaterialEos::Fluid(AIR), MaterialEos::Fluid(WATER)];
        let temp = [300.0, 290.0];
        for (pa, pw, va) in [
            (101325.0, 5e6, 0.5),
            (3e5, 101325.0, 0.01),
            (1e5, 2e5, 0.999),
        ] {
            let (mass, sp_vol, v) = cell_from(&eos, &[pa, pw], &[va, 1.0 - va], &temp);
            let (r, _) = check(&eos, &mass, &sp_vol, &temp, v, pa.min(pw));
            assert!(r.press > pa.min(pw) && r.press < pa.max(pw), "{}", r.press);
            assert!(r.iterations < 30);
        }
    }

    #[test]
    fn three_materials_air_helium_water() {
        let eos = [
            MaterialEos::Fluid(AIR),
            MaterialEos::Fluid(HELIUM),
            MaterialEos::Fluid(WATER),
        ];
        let temp = [300.0, 250.0, 280.0];
        let (mass, sp_vol, v) = cell_from(&eos, &[1e5, 3e5, 2e6], &[0.2, 0.3, 0.5], &temp);
        for guess in [1.0, 1e5, 1e9, 1e14] {
            let (r, _) = check(&eos, &mass, &sp_vol, &temp, v, guess);
            assert!(r.press > 1e5 && r.press < 2e6);
            assert!(r.iterations < 60, "{}", r.iterations);
        }
    }

    #[test]
    fn gas_and_steel_including_modified_eos_in_tension() {
        let temp = [300.0, 300.0];
        for modified in [false, true] {
            let eos = [MaterialEos::Fluid(AIR), MaterialEos::Solid(steel(modified))];
            // Compressed steel next to 1 bar air.
            let (mass, sp_vol, v) = cell_from(&eos, &[101325.0, 1e8], &[0.5, 0.5], &temp);
            let (r, _) = check(&eos, &mass, &sp_vol, &temp, v, 101325.0);
            assert!(r.press > 101325.0);
        }
        // Tension: steel stretched below ρ₀ (gauge < 0) and air at 0.1 bar in 1 % of the cell.
        let eos = [MaterialEos::Fluid(AIR), MaterialEos::Solid(steel(true))];
        let tmp = MaterialEos::Solid(steel(true));
        let rho_s = 7850.0 * (1.0 - 1e-7);
        let p_s = tmp.pressure(rho_s, 300.0, P_REF).0;
        assert!(p_s < P_REF);
        let (mass, sp_vol, v) = cell_from(&eos, &[1e4, p_s], &[0.01, 0.99], &temp);
        let (r, _) = check(&eos, &mass, &sp_vol, &temp, v, P_REF);
        assert!(r.press > 0.0 && r.press < P_REF, "{}", r.press);
        assert!(r.rho_micro[1] < 7850.0, "solid on the modified branch");
    }

    #[test]
    fn three_materials_gas_water_solid() {
        let eos = [
            MaterialEos::Fluid(HELIUM),
            MaterialEos::Fluid(WATER),
            MaterialEos::Solid(steel(true)),
        ];
        let temp = [400.0, 300.0, 300.0];
        let (mass, sp_vol, v) = cell_from(&eos, &[5e5, 1e6, 5e7], &[0.1, 0.4, 0.5], &temp);
        check(&eos, &mass, &sp_vol, &temp, v, 1e5);
    }

    /// The reference's plain Newton in p (with its P < ε → |ΔP| guard).
    fn plain_newton(cell: &EquilibriumCell, p_guess: f64, max_it: u32) -> Option<f64> {
        let rho_hat = normalised_densities(cell).unwrap();
        let mut p = p_guess;
        for _ in 0..max_it {
            let ev = evaluate(cell, &rho_hat, p)?;
            if (ev.sum_theta - 1.0).abs() < EQUILIBRIUM_TOLERANCE {
                return Some(p);
            }
            let dsum_dp = ev.dlog_sum * ev.sum_theta / p;
            let dp = -(ev.sum_theta - 1.0) / dsum_dp;
            p += dp;
            if p < 100.0 * f64::EPSILON {
                p = dp.abs();
            }
            if !p.is_finite() {
                return None;
            }
        }
        None
    }

    #[test]
    fn overshooting_newton_is_caught_by_the_bracket() {
        // A few parts per million of gas in a stiff solid, started far above the root: the
        // curve Σθ(p) is nearly flat there, so Newton's first step lands at p ≤ 0 (plain) or
        // far below the root (in log p); the bracket then takes over.
        let eos = [MaterialEos::Fluid(AIR), MaterialEos::Solid(steel(false))];
        let temp = [300.0, 300.0];
        let (mass, sp_vol, v) = cell_from(&eos, &[101325.0, 101325.0], &[3e-6, 1.0 - 3e-6], &temp);
        let cell = EquilibriumCell {
            eos: &eos,
            mass: &mass,
            sp_vol: &sp_vol,
            temp: &temp,
            cell_volume: v,
            p_ref: P_REF,
        };
        let guess = 1e10;
        // Plain Newton from here: the first step overshoots below zero.
        let rho_hat = normalised_densities(&cell).unwrap();
        let ev = evaluate(&cell, &rho_hat, guess).unwrap();
        let dp = -(ev.sum_theta - 1.0) / (ev.dlog_sum * ev.sum_theta / guess);
        assert!(
            guess + dp < 0.0,
            "plain Newton step from {guess} lands at {}",
            guess + dp
        );
        let plain = plain_newton(&cell, guess, 100);
        eprintln!("plain Newton from {guess:e}: {plain:?}");
        let (r, stats) = check(&eos, &mass, &sp_vol, &temp, v, guess);
        // |Σθ − 1| < 1e-12 with θ_gas = 3e-6 pins ln p to ~1e-12/3e-6.
        assert!((r.press - 101325.0).abs() < 1e-6 * 101325.0, "{}", r.press);
        assert!(
            stats.bisections > 0,
            "the fallback was exercised: {stats:?}"
        );
    }

    #[test]
    fn no_positive_root_fails_with_message() {
        // Stiffened water stretched below its density at p = 0: Σθ < 1 at every p > 0.
        let eos = [MaterialEos::Fluid(WATER)];
        let rho0 = WATER.density(0.0, 300.0);
        let mass = [0.5 * rho0];
        let sp_vol = [1.0 / (0.5 * rho0)];
        let temp = [300.0];
        let cell = EquilibriumCell {
            eos: &eos,
            mass: &mass,
            sp_vol: &sp_vol,
            temp: &temp,
            cell_volume: 1.0,
            p_ref: P_REF,
        };
        // With one material ρ̂ = 1/v, so Σθ = ρ̂/ρ(p) = 1 at ρ = ρ̂ < ρ(0): needs p < 0.
        let err = equilibrate(&cell, 1e5).unwrap_err();
        assert!(
            err.message.contains("no positive-pressure root"),
            "{}",
            err.message
        );
        assert!(err.iterations > 0 && err.iterations <= MAX_EQUILIBRIUM_ITERATIONS);
        // Bad input is reported, not panicked on.
        let bad = EquilibriumCell {
            eos: &eos,
            mass: &[-1.0],
            sp_vol: &sp_vol,
            temp: &temp,
            cell_volume: 1.0,
            p_ref: P_REF,
        };
        assert!(
            equilibrate(&bad, 1e5)
                .unwrap_err()
                .message
                .contains("material 0: mass")
        );
    }

    #[test]
    fn absent_material_gets_zero_fraction() {
        let eos = [MaterialEos::Fluid(AIR), MaterialEos::Fluid(HELIUM)];
        let temp = [300.0, 300.0];
        let rho = AIR.density(2e5, 300.0);
        let (r, _) = check(&eos, &[rho, 0.0], &[1.0 / rho, 1.0], &temp, 1.0, 1e5);
        assert_eq!(r.vol_frac[1], 0.0);
        assert!((r.press - 2e5).abs() < 1e-6);
    }
}
