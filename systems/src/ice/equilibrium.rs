//! Step 2 (paper Eq. 4): the pressure at which every material's EOS gives volume fractions
//! summing to one, in one cell.
//!
//! PLACEHOLDER written by helper "ice" against the agreed kernel API (plain Newton with a
//! bisection fallback in log p); the "ice-kernels" branch owns this file and replaces it.

use super::eos::{MAX_MATERIALS, MaterialEos};

/// Inputs of one cell.
pub struct EquilibriumCell<'a> {
    /// EOS per material.
    pub eos: &'a [MaterialEos],
    /// Cell mass per material (kg).
    pub mass: &'a [f64],
    /// Specific volume guess per material (m³/kg).
    pub sp_vol: &'a [f64],
    /// Temperature per material (K).
    pub temp: &'a [f64],
    /// Cell volume (m³).
    pub cell_volume: f64,
    /// Reference pressure (Pa).
    pub p_ref: f64,
}

/// Converged state of one cell.
pub struct EquilibriumResult {
    /// p_eq (Pa).
    pub press: f64,
    /// ρ_m(p_eq, T_m).
    pub rho_micro: [f64; MAX_MATERIALS],
    /// θ_m.
    pub vol_frac: [f64; MAX_MATERIALS],
    /// Iterations.
    pub iterations: u32,
}

/// Non-convergence.
#[derive(Debug, Clone)]
pub struct EquilibriumFailure {
    /// Why.
    pub message: String,
    /// Iterations used.
    pub iterations: u32,
    /// Last pressure.
    pub last_press: f64,
}

const TOL: f64 = 1e-12;

/// Newton on r(p) = Σθ_m(p) − 1 with θ_m = ρ̂_m/ρ_m(p).
pub fn equilibrate(
    cell: &EquilibriumCell,
    p_guess: f64,
) -> Result<EquilibriumResult, EquilibriumFailure> {
    let n = cell.eos.len();
    let mut rho = [0.0; MAX_MATERIALS];
    let mut theta = [0.0; MAX_MATERIALS];
    let mut rho_hat = [0.0; MAX_MATERIALS];
    let mut tmv = 0.0;
    for m in 0..n {
        tmv += cell.mass[m] * cell.sp_vol[m];
    }
    for m in 0..n {
        rho_hat[m] = cell.mass[m] / tmv;
    }
    let resid = |p: f64, rho: &mut [f64; MAX_MATERIALS], theta: &mut [f64; MAX_MATERIALS]| -> f64 {
        let mut s = 0.0;
        for m in 0..n {
            rho[m] = cell.eos[m].density(p, cell.temp[m], cell.p_ref);
            theta[m] = rho_hat[m] / rho[m];
            s += theta[m];
        }
        s - 1.0
    };
    let mut p = p_guess;
    let mut r = resid(p, &mut rho, &mut theta);
    let mut it = 0;
    while r.abs() >= TOL && it < 100 {
        it += 1;
        let (mut num, mut den) = (r, 0.0);
        for m in 0..n {
            let (pm, dp) = cell.eos[m].pressure(rho[m], cell.temp[m], cell.p_ref);
            let y = theta[m] / (rho[m] * dp + 1e-100);
            num -= (p - pm) * y;
            den += y;
        }
        let dp = num / den;
        p += dp;
        if !(p > 0.0) {
            p = dp.abs().max(1e-12);
        }
        r = resid(p, &mut rho, &mut theta);
    }
    if r.abs() >= TOL || !p.is_finite() {
        // bisection in log p on [1e-6, 1e15]
        let (mut lo, mut hi) = (1e-6f64.ln(), 1e15f64.ln());
        for _ in 0..200 {
            it += 1;
            let mid = 0.5 * (lo + hi);
            r = resid(mid.exp(), &mut rho, &mut theta);
            if r > 0.0 {
                lo = mid
            } else {
                hi = mid
            }
            if r.abs() < TOL {
                break;
            }
        }
        p = (0.5 * (lo + hi)).exp();
        r = resid(p, &mut rho, &mut theta);
        if r.abs() >= 1e-9 {
            return Err(EquilibriumFailure {
                message: format!("|Σθ − 1| = {:e}", r.abs()),
                iterations: it,
                last_press: p,
            });
        }
    }
    Ok(EquilibriumResult {
        press: p,
        rho_micro: rho,
        vol_frac: theta,
        iterations: it,
    })
}
