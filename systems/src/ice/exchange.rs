//! Steps 3 and 10: pointwise-implicit inter-material exchange (paper Eqs. 2–3 exchange terms).
//!
//! PLACEHOLDER written by helper "ice" against the agreed kernel API (Gaussian elimination
//! with partial pivoting); the "ice-kernels" branch owns this file and replaces it.

use super::eos::MAX_MATERIALS;
use glam::DVec3;

fn matrix(
    n: usize,
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    scale: &[f64],
    dt: f64,
) -> [[f64; MAX_MATERIALS]; MAX_MATERIALS] {
    let mut a = [[0.0; MAX_MATERIALS]; MAX_MATERIALS];
    for r in 0..n {
        a[r][r] = 1.0;
        for s in 0..n {
            if s != r {
                let beta = dt * sp_vol[r] * vol_frac[s] * k[r * n + s] * scale[r];
                a[r][s] = -beta;
                a[r][r] += beta;
            }
        }
    }
    a
}

fn solve(
    n: usize,
    mut a: [[f64; MAX_MATERIALS]; MAX_MATERIALS],
    b: &mut [[f64; 3]; MAX_MATERIALS],
    ncol: usize,
) {
    for c in 0..n {
        let mut piv = c;
        for r in c + 1..n {
            if a[r][c].abs() > a[piv][c].abs() {
                piv = r;
            }
        }
        a.swap(c, piv);
        b.swap(c, piv);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for j in c..n {
                a[r][j] -= f * a[c][j];
            }
            for j in 0..ncol {
                b[r][j] -= f * b[c][j];
            }
        }
    }
    for c in (0..n).rev() {
        for j in 0..ncol {
            let mut s = b[c][j];
            for k in c + 1..n {
                s -= a[c][k] * b[k][j];
            }
            b[c][j] = s / a[c][c];
        }
    }
}

/// (I + B) Δq = b, q += Δq, for a scalar per material.
pub fn exchange_scalar(
    n: usize,
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    scale: &[f64],
    dt: f64,
    q: &mut [f64],
) {
    if n == 2 {
        // closed form: Δq₀ = β₀₁(q₁ − q₀)/(1 + β₀₁ + β₁₀), Δq₁ = β₁₀(q₀ − q₁)/(…)
        let b01 = dt * sp_vol[0] * vol_frac[1] * k[1] * scale[0];
        let b10 = dt * sp_vol[1] * vol_frac[0] * k[2] * scale[1];
        let d = (q[1] - q[0]) / (1.0 + b01 + b10);
        q[0] += b01 * d;
        q[1] -= b10 * d;
        return;
    }
    let a = matrix(n, k, sp_vol, vol_frac, scale, dt);
    let mut b = [[0.0; 3]; MAX_MATERIALS];
    for r in 0..n {
        for s in 0..n {
            if s != r {
                b[r][0] -= a[r][s] * (q[s] - q[r]);
            }
        }
    }
    solve(n, a, &mut b, 1);
    for r in 0..n {
        q[r] += b[r][0];
    }
}

/// Same for the three components of a velocity.
pub fn exchange_vec3(
    n: usize,
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    dt: f64,
    u: &mut [DVec3],
) {
    if n == 2 {
        let b01 = dt * sp_vol[0] * vol_frac[1] * k[1];
        let b10 = dt * sp_vol[1] * vol_frac[0] * k[2];
        let d = (u[1] - u[0]) / (1.0 + b01 + b10);
        u[0] += b01 * d;
        u[1] -= b10 * d;
        return;
    }
    let ones = [1.0; MAX_MATERIALS];
    let a = matrix(n, k, sp_vol, vol_frac, &ones, dt);
    let mut b = [[0.0; 3]; MAX_MATERIALS];
    for r in 0..n {
        for s in 0..n {
            if s != r {
                let d = u[s] - u[r];
                for j in 0..3 {
                    b[r][j] -= a[r][s] * d[j];
                }
            }
        }
    }
    solve(n, a, &mut b, 3);
    for r in 0..n {
        u[r] += DVec3::new(b[r][0], b[r][1], b[r][2]);
    }
}
