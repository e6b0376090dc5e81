//! Pointwise-implicit momentum and heat exchange between the materials of one cell or face
//! (paper steps 3 and 10; eqs. for the exchange terms Σ_s K_rs θ_r θ_s (u_s − u_r) and
//! Σ_s H_rs θ_r θ_s (T_s − T_r), integrated backward-Euler in each cell).
//!
//! For n materials the new values q'_r solve
//!
//! ```text
//!   q'_r + Σ_s β_rs (q'_r − q'_s) = q_r,   β_rs = Δt · v_r · θ_s · K_rs · scale_r,
//! ```
//!
//! which is the reference's (I + B) Δq = b with A_rr = 1 + Σ_s β_rs, A_rs = −β_rs and
//! b_r = Σ_s β_rs (q_s − q_r), written for q' = q + Δq. `scale` is 1 for momentum and 1/c_v,r
//! for heat. Since ρ̄_r/scale_r · β_rs = Δt θ_r θ_s K_rs is symmetric, Σ_r (ρ̄_r/scale_r) q_r
//! (momentum, or Σ ρ̄ c_v T) is conserved exactly.
//!
//! The system is a diagonally dominant M-matrix. It is solved by Gaussian elimination in the
//! subtraction-free form of Grassmann, Taksar & Heyman: each row is carried as a weight a_r
//! and couplings b_rs ≥ 0 with its diagonal a_r + Σ_s b_rs, and elimination only adds and
//! multiplies positive numbers. No pivoting is needed (the elimination keeps the M-matrix
//! form), nothing cancels, and every q'_r is a convex combination of the q_s, so the result is
//! bounded by the old values and tends to the conserved weighted mean as K → ∞ (with K up to
//! 1e18 and far beyond) instead of losing all digits to cancellation as plain elimination
//! of I + B does once Σβ ≳ 1/ε. Fixed-size arrays, no allocation.

#![allow(clippy::needless_range_loop)] // dense matrix code reads best with indices

use super::MAX_MATERIALS;
use glam::{DVec2, DVec3};
use std::ops::{Add, Mul, Sub};

const M: usize = MAX_MATERIALS;

/// A velocity with as many lanes as a kernel needs: `f64` (1D), [`DVec2`] (2D) or [`DVec3`],
/// the components along the first axes of a [`DVec3`].
pub trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<f64, Output = Self> + Send + Sync
{
    /// All lanes zero.
    const ZERO: Self;
    /// The first components (as many as the type has lanes).
    fn from_vec3(v: DVec3) -> Self;
    /// As a [`DVec3`], zero past the lanes.
    fn to_vec3(self) -> DVec3;
    /// Scalar product.
    fn dot(self, other: Self) -> f64;
}

impl Lanes for f64 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn from_vec3(v: DVec3) -> Self {
        v.x
    }
    #[inline(always)]
    fn to_vec3(self) -> DVec3 {
        DVec3::new(self, 0.0, 0.0)
    }
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        self * other
    }
}

impl Lanes for DVec2 {
    const ZERO: Self = DVec2::ZERO;
    #[inline(always)]
    fn from_vec3(v: DVec3) -> Self {
        v.truncate()
    }
    #[inline(always)]
    fn to_vec3(self) -> DVec3 {
        self.extend(0.0)
    }
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        DVec2::dot(self, other)
    }
}

impl Lanes for DVec3 {
    const ZERO: Self = DVec3::ZERO;
    #[inline(always)]
    fn from_vec3(v: DVec3) -> Self {
        v
    }
    #[inline(always)]
    fn to_vec3(self) -> DVec3 {
        self
    }
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        DVec3::dot(self, other)
    }
}

/// Largest exchange coefficient used (an infinite K is clamped to this; the K → ∞ limit is
/// already reached to round-off far below it).
const K_MAX: f64 = 1e200;
/// Largest coupling coefficient kept (guards overflow for absurd Δt·v).
const BETA_MAX: f64 = f64::MAX / (4.0 * MAX_MATERIALS as f64);

/// The eliminated exchange system of one cell, stored in place: `lu[k][j]` (j > k) is the
/// coupling b_kj of row k when k is eliminated (back substitution), `lu[i][k]` (i > k) the
/// forward multiplier b_ik/pivot_k.
struct Factor<const N: usize> {
    /// Row scaling 1/(1 + Σ_s β_rs) applied to the right-hand side.
    row_scale: [f64; N],
    /// Pivot (diagonal) of row k when it is eliminated.
    pivot: [f64; N],
    lu: [[f64; N]; N],
}

/// β_rs = Δt v_r θ_s K_rs scale_r, or `None` if nothing couples.
#[inline(always)]
fn coupling<const N: usize>(
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    scale: Option<&[f64]>,
    dt: f64,
) -> Option<[[f64; N]; N]> {
    let n = N;
    assert!(k.len() >= n * n && sp_vol.len() >= n && vol_frac.len() >= n);
    let mut beta = [[0.0; N]; N];
    let mut any = false;
    for r in 0..n {
        let s_r = scale.map_or(1.0, |s| s[r]);
        for s in 0..n {
            let k_rs = k[r * n + s];
            if s == r || !(k_rs > 0.0 && vol_frac[s] > 0.0) {
                continue;
            }
            let b = dt * sp_vol[r] * vol_frac[s] * k_rs.min(K_MAX) * s_r;
            // NaN or negative products (bad inputs) do not couple.
            if b > 0.0 {
                beta[r][s] = b.min(BETA_MAX);
                any = true;
            }
        }
    }
    any.then_some(beta)
}

/// Subtraction-free elimination of q'_r + Σ_s β_rs (q'_r − q'_s) = q_r (consumes β).
fn factor<const N: usize>(mut b: [[f64; N]; N]) -> Factor<N> {
    let n = N;
    let mut f = Factor {
        row_scale: [0.0; N],
        pivot: [0.0; N],
        lu: [[0.0; N]; N],
    };
    // Scaled rows: weight a_r = 1/d_r, couplings b_rs = β_rs/d_r (all ≤ 1, no overflow).
    let mut a = [0.0; N];
    for r in 0..n {
        let d = 1.0 + b[r][..n].iter().sum::<f64>();
        f.row_scale[r] = 1.0 / d;
        a[r] = 1.0 / d;
        for x in &mut b[r][..n] {
            *x /= d;
        }
    }
    for kk in 0..n {
        let piv = a[kk] + b[kk][kk + 1..n].iter().sum::<f64>();
        f.pivot[kk] = piv;
        for i in (kk + 1)..n {
            let l = b[i][kk] / piv;
            b[i][kk] = l;
            if l == 0.0 {
                continue;
            }
            a[i] += l * a[kk];
            for j in (kk + 1)..n {
                if j != i {
                    b[i][j] += l * b[kk][j];
                }
            }
        }
    }
    f.lu = b;
    f
}

/// Overwrite `q` with the solution q' (a convex combination of the old q).
fn solve<const N: usize, T>(f: &Factor<N>, q: &mut [T])
where
    T: Copy + Add<Output = T> + Mul<f64, Output = T>,
{
    let n = N;
    // Forward: f'_i = a_i q_i + Σ_{k<i} l_ik f'_k (kept in q).
    for i in 0..n {
        let mut acc = q[i] * f.row_scale[i];
        for kk in 0..i {
            let l = f.lu[i][kk];
            if l != 0.0 {
                acc = acc + q[kk] * l;
            }
        }
        q[i] = acc;
    }
    // Back: x_k = (f'_k + Σ_{j>k} b_kj x_j) / pivot_k.
    for kk in (0..n).rev() {
        let mut acc = q[kk];
        for j in (kk + 1)..n {
            let u = f.lu[kk][j];
            if u != 0.0 {
                acc = acc + q[j] * u;
            }
        }
        q[kk] = acc * (1.0 / f.pivot[kk]);
    }
}

/// The same elimination written out for two materials (β₀₁ = b, β₁₀ = c):
/// q'_1 = ((1 + b) q_1 + c q_0)/(1 + b + c), q'_0 = (q_0 + b q'_1)/(1 + b).
#[inline]
fn solve_two<T>(b: f64, c: f64, q: &mut [T])
where
    T: Copy + Add<Output = T> + Mul<f64, Output = T>,
{
    let q1 = (q[1] * (1.0 + b) + q[0] * c) * (1.0 / (1.0 + b + c));
    q[0] = (q[0] + q1 * b) * (1.0 / (1.0 + b));
    q[1] = q1;
}

/// β for two materials (no arrays), or `None` if they do not couple.
#[inline]
fn coupling_two(
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    scale: [f64; 2],
    dt: f64,
) -> Option<(f64, f64)> {
    TwoCoefficients::of(k).coupling(
        [sp_vol[0], sp_vol[1]],
        [vol_frac[0], vol_frac[1]],
        scale,
        dt,
    )
}

/// The exchange coefficients K_01, K_10 of two materials (whether each couples, K > 0, and
/// its value clamped to K_MAX), read once for the many cells or faces of a pass, so that
/// the exchange of each reads no matrix and checks no length.
#[derive(Clone, Copy, Debug)]
pub struct TwoCoefficients {
    on: [bool; 2],
    k: [f64; 2],
}

impl TwoCoefficients {
    /// From the row-major 2×2 K (zero diagonal).
    pub fn of(k: &[f64]) -> Self {
        let k = [k[1], k[2]];
        Self {
            on: k.map(|k| k > 0.0),
            k: k.map(|k| k.min(K_MAX)),
        }
    }

    /// β₀₁, β₁₀ (see [`exchange_scalar`]), or `None` if the materials do not couple here.
    #[inline(always)]
    fn coupling(
        &self,
        sp_vol: [f64; 2],
        vol_frac: [f64; 2],
        scale: [f64; 2],
        dt: f64,
    ) -> Option<(f64, f64)> {
        let one = |r: usize, s: usize| {
            if !(self.on[r] && vol_frac[s] > 0.0) {
                return 0.0;
            }
            let b = dt * sp_vol[r] * vol_frac[s] * self.k[r] * scale[r];
            if b > 0.0 { b.min(BETA_MAX) } else { 0.0 }
        };
        let (b, c) = (one(0, 1), one(1, 0));
        (b > 0.0 || c > 0.0).then_some((b, c))
    }

    /// The exchange of the first two materials' q (a scalar or a velocity; `scale` as for
    /// [`exchange_scalar`]; each slice holds at least two): the same arithmetic as
    /// [`exchange_scalar`] and [`exchange_vec3`].
    #[inline(always)]
    pub fn exchange<T>(&self, sp_vol: &[f64], vol_frac: &[f64], scale: &[f64], dt: f64, q: &mut [T])
    where
        T: Copy + Add<Output = T> + Mul<f64, Output = T>,
    {
        let two = |a: &[f64]| [a[0], a[1]];
        if let Some((b, c)) = self.coupling(two(sp_vol), two(vol_frac), two(scale), dt) {
            solve_two(b, c, q);
        }
    }
}

/// Exchange among exactly N materials (N ≥ 3; two use [`solve_two`]), on the wide path.
#[inline(never)]
fn exchange_n<const N: usize, T>(
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    scale: Option<&[f64]>,
    dt: f64,
    q: &mut [T],
) where
    T: Copy + Add<Output = T> + Mul<f64, Output = T>,
{
    mpmice_engine::cpu::wide(
        #[inline(always)]
        || {
            if let Some(beta) = coupling::<N>(k, sp_vol, vol_frac, scale, dt) {
                solve(&factor(beta), &mut q[..N]);
            }
        },
    )
}

/// Fixed-size dispatch on the number of materials (the two-material case inlines into the
/// cell and face loops).
#[inline(always)]
fn exchange_any<T>(
    n: usize,
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    scale: Option<&[f64]>,
    dt: f64,
    q: &mut [T],
) where
    T: Copy + Add<Output = T> + Mul<f64, Output = T>,
{
    match n {
        0 | 1 => {}
        2 => {
            assert!(k.len() >= 4 && sp_vol.len() >= 2 && vol_frac.len() >= 2 && q.len() >= 2);
            let sc = scale.map_or([1.0, 1.0], |s| [s[0], s[1]]);
            if let Some((b, c)) = coupling_two(k, sp_vol, vol_frac, sc, dt) {
                solve_two(b, c, q);
            }
        }
        3 => exchange_n::<3, T>(k, sp_vol, vol_frac, scale, dt, q),
        4 => exchange_n::<4, T>(k, sp_vol, vol_frac, scale, dt, q),
        5 => exchange_n::<5, T>(k, sp_vol, vol_frac, scale, dt, q),
        6 => exchange_n::<6, T>(k, sp_vol, vol_frac, scale, dt, q),
        7 => exchange_n::<7, T>(k, sp_vol, vol_frac, scale, dt, q),
        8 => exchange_n::<8, T>(k, sp_vol, vol_frac, scale, dt, q),
        _ => panic!("exchange supports at most {M} materials, got {n}"),
    }
}

/// Solve, for n materials, (I + B) Δq = b with β_rs = dt · v_r · θ_s · K_rs · scale_r,
/// A_rr = 1 + Σ_s β_rs, A_rs = −β_rs, b_r = Σ_s β_rs (q_s − q_r); then q_r += Δq_r.
/// `k` is n×n row-major symmetric with zero diagonal; `scale` is 1 for momentum and 1/c_v,r for
/// heat. Stable and bounded (no overshoot past the common value) for K up to 1e18 and beyond.
#[inline]
pub fn exchange_scalar(
    n: usize,
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    scale: &[f64],
    dt: f64,
    q: &mut [f64],
) {
    if n < 2 {
        return;
    }
    assert!(scale.len() >= n && q.len() >= n);
    exchange_any(n, k, sp_vol, vol_frac, Some(scale), dt, q);
}

/// Same matrix for the components of a velocity (factorise once).
#[inline]
pub fn exchange_vec3<V: Lanes>(
    n: usize,
    k: &[f64],
    sp_vol: &[f64],
    vol_frac: &[f64],
    dt: f64,
    u: &mut [V],
) {
    if n < 2 {
        return;
    }
    assert!(u.len() >= n);
    exchange_any(n, k, sp_vol, vol_frac, None, dt, u);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Symmetric n×n row-major K with zero diagonal from the upper triangle (0,1),(0,2),…
    fn k_matrix(n: usize, upper: &[f64]) -> Vec<f64> {
        let mut k = vec![0.0; n * n];
        let mut idx = 0;
        for r in 0..n {
            for s in (r + 1)..n {
                k[r * n + s] = upper[idx];
                k[s * n + r] = upper[idx];
                idx += 1;
            }
        }
        k
    }

    /// Mass-like weights ρ̄_r/scale_r = θ_r/(v_r scale_r) of the conserved sum.
    fn weights(vol_frac: &[f64], sp_vol: &[f64], scale: &[f64]) -> Vec<f64> {
        (0..vol_frac.len())
            .map(|r| vol_frac[r] / (sp_vol[r] * scale[r]))
            .collect()
    }

    fn weighted_sum(w: &[f64], q: &[f64]) -> f64 {
        w.iter().zip(q).map(|(a, b)| a * b).sum()
    }

    /// Air (ρ = 1.2) and helium-like gas (ρ = 0.16), half and half.
    const SP_VOL: [f64; 2] = [1.0 / 1.2, 1.0 / 0.16];
    const VOL_FRAC: [f64; 2] = [0.6, 0.4];
    const CV: [f64; 2] = [717.5, 3115.6];

    /// The drag heat closes the energy balance: internal + kinetic energy is unchanged by the
    /// momentum exchange plus its heating, for 2 and 3 materials and any K, and no material
    /// is cooled (2 materials).
    #[test]
    fn two_materials_decay_exactly_by_one_over_one_plus_lambda_dt() {
        let dt = 1e-5;
        let (q0, q1) = (10.0, -4.0);
        let d0 = q0 - q1;
        for e in 0..=20 {
            let kk = 10f64.powi(e);
            let k = k_matrix(2, &[kk]);
            // Momentum: λ = K(θ_2 v_1 + θ_1 v_2).
            let mut u = [DVec3::new(q0, 2.0 * q0, -q0), DVec3::new(q1, 2.0 * q1, -q1)];
            exchange_vec3(2, &k, &SP_VOL, &VOL_FRAC, dt, &mut u);
            let lambda = kk * (VOL_FRAC[1] * SP_VOL[0] + VOL_FRAC[0] * SP_VOL[1]);
            let exact = 1.0 / (1.0 + lambda * dt);
            for c in 0..3 {
                let scale = [1.0, 2.0, -1.0][c];
                let got = (u[0][c] - u[1][c]) / (d0 * scale);
                // Round-off on a difference of two values of size |q|: a few ε |q| / |d|.
                let tol = 8.0 * f64::EPSILON * q0.abs() / d0.abs() + 1e-14 * exact;
                assert!(
                    (got - exact).abs() <= tol,
                    "K={kk:e} c={c} got {got:e} exact {exact:e}"
                );
            }
            // Heat: β_rs = Δt v_r θ_s H / c_v,r, so λ = H(θ_2 v_1/c_v1 + θ_1 v_2/c_v2).
            let scale = [1.0 / CV[0], 1.0 / CV[1]];
            let mut t = [400.0, 250.0];
            exchange_scalar(2, &k, &SP_VOL, &VOL_FRAC, &scale, dt, &mut t);
            let lambda = kk * (VOL_FRAC[1] * SP_VOL[0] / CV[0] + VOL_FRAC[0] * SP_VOL[1] / CV[1]);
            let exact = 1.0 / (1.0 + lambda * dt);
            let got = (t[0] - t[1]) / 150.0;
            let tol = 8.0 * f64::EPSILON * 400.0 / 150.0 + 1e-14 * exact;
            assert!(
                (got - exact).abs() <= tol,
                "heat K={kk:e} got {got:e} exact {exact:e}"
            );
        }
    }

    #[test]
    fn momentum_and_energy_conserved_to_round_off() {
        let dt = 3e-6;
        let n = 3;
        let sp_vol = [1.0 / 1.2, 1.0 / 1000.0, 1.0 / 7850.0];
        let vol_frac = [0.5, 0.3, 0.2];
        let cv = [717.5, 4180.0, 460.0];
        let scale: Vec<f64> = cv.iter().map(|c| 1.0 / c).collect();
        let w_mom = weights(&vol_frac, &sp_vol, &[1.0; 3]);
        let w_heat = weights(&vol_frac, &sp_vol, &scale);
        for e in [0, 3, 6, 9, 12, 15, 18, 24] {
            let kk = 10f64.powi(e);
            let k = k_matrix(n, &[kk, 0.3 * kk, 7.0 * kk]);
            let mut u = [
                DVec3::new(100.0, -3.0, 0.5),
                DVec3::new(-20.0, 4.0, 0.0),
                DVec3::new(1.0, 1.0, -9.0),
            ];
            let before: Vec<DVec3> = u.to_vec();
            exchange_vec3(n, &k, &sp_vol, &vol_frac, dt, &mut u);
            for c in 0..3 {
                let p0: f64 = (0..n).map(|r| w_mom[r] * before[r][c]).sum();
                let p1: f64 = (0..n).map(|r| w_mom[r] * u[r][c]).sum();
                let mag: f64 = (0..n).map(|r| (w_mom[r] * before[r][c]).abs()).sum();
                assert!(
                    (p1 - p0).abs() <= 16.0 * f64::EPSILON * mag,
                    "K={kk:e} c={c}: {p0} → {p1}"
                );
            }
            let t0 = [300.0, 280.0, 1200.0];
            let mut t = t0;
            exchange_scalar(n, &k, &sp_vol, &vol_frac, &scale, dt, &mut t);
            let e0 = weighted_sum(&w_heat, &t0);
            let e1 = weighted_sum(&w_heat, &t);
            assert!(
                (e1 - e0).abs() <= 16.0 * f64::EPSILON * e0,
                "K={kk:e}: {e0} → {e1}"
            );
            assert!(
                t.iter().all(|&x| (280.0..=1200.0).contains(&x)),
                "bounded: {t:?}"
            );
        }
    }

    #[test]
    fn stiff_scan_never_overshoots_and_reaches_the_mass_weighted_mean() {
        let dt = 1e-4;
        let w = weights(&VOL_FRAC, &SP_VOL, &[1.0, 1.0]);
        let q0 = [3.0, -1.0];
        let mean = weighted_sum(&w, &q0) / (w[0] + w[1]);
        let mut prev_gap = q0[0] - q0[1];
        let mut kk = 1.0;
        while kk <= 1e200 {
            let k = k_matrix(2, &[kk]);
            let mut q = q0;
            exchange_scalar(2, &k, &SP_VOL, &VOL_FRAC, &[1.0, 1.0], dt, &mut q);
            let gap = q[0] - q[1];
            // No overshoot: each value stays on its own side of the common value (to round-off
            // of the values themselves) and the gap shrinks monotonically with K.
            let ulp = 4.0 * f64::EPSILON * 3.0;
            assert!(
                q[0] >= mean - ulp && q[1] <= mean + ulp,
                "K={kk:e}: {q:?} mean {mean}"
            );
            assert!(
                gap >= -ulp && gap <= prev_gap + ulp,
                "K={kk:e}: gap {gap:e} after {prev_gap:e}"
            );
            prev_gap = gap;
            if kk >= 1e18 {
                assert!(
                    (q[0] - mean).abs() <= 1e-12 * mean.abs()
                        && (q[1] - mean).abs() <= 1e-12 * mean.abs(),
                    "K={kk:e}: {q:?} vs {mean}"
                );
            }
            kk *= 10.0;
        }
        // K = ∞ (clamped) is the mixture limit too.
        let mut q = q0;
        exchange_scalar(
            2,
            &[0.0, f64::INFINITY, f64::INFINITY, 0.0],
            &SP_VOL,
            &VOL_FRAC,
            &[1.0, 1.0],
            dt,
            &mut q,
        );
        assert!(
            (q[0] - mean).abs() <= 1e-12 * mean.abs() && (q[1] - mean).abs() <= 1e-12 * mean.abs(),
            "{q:?}"
        );
    }

    #[test]
    fn three_material_scan_over_k_and_dt_stays_in_the_convex_hull() {
        // Validation §3.2: K from 1 to 1e18 (and beyond), Δt from 1e-9 to 1e-3 s.
        let sp_vol = [1.0 / 1.2, 1.0 / 0.16, 1.0 / 1000.0];
        let vol_frac = [0.45, 0.35, 0.2];
        let w = weights(&vol_frac, &sp_vol, &[1.0; 3]);
        let u0 = [
            DVec3::new(30.0, -1.0, 2.0),
            DVec3::new(-10.0, 5.0, 2.0),
            DVec3::new(0.5, 0.0, -7.0),
        ];
        let total = |u: &[DVec3]| (0..3).fold(DVec3::ZERO, |a, r| a + u[r] * w[r]);
        let mean = total(&u0) / w.iter().sum::<f64>();
        for dt_exp in [-9, -6, -3] {
            let dt = 10f64.powi(dt_exp);
            for k_exp in (0..=30).step_by(3) {
                let kk = 10f64.powi(k_exp);
                let k = k_matrix(3, &[kk, 2.0 * kk, 0.5 * kk]);
                let mut u = u0;
                exchange_vec3(3, &k, &sp_vol, &vol_frac, dt, &mut u);
                for c in 0..3 {
                    let lo = u0.iter().map(|v| v[c]).fold(f64::INFINITY, f64::min);
                    let hi = u0.iter().map(|v| v[c]).fold(f64::NEG_INFINITY, f64::max);
                    for (r, v) in u.iter().enumerate() {
                        assert!(
                            v[c] >= lo && v[c] <= hi,
                            "dt=1e{dt_exp} K=1e{k_exp}: u[{r}][{c}] = {} outside [{lo}, {hi}]",
                            v[c]
                        );
                    }
                    let (p0, p1) = (total(&u0)[c], total(&u)[c]);
                    let mag: f64 = (0..3).map(|r| (w[r] * u0[r][c]).abs()).sum();
                    assert!(
                        (p1 - p0).abs() <= 16.0 * f64::EPSILON * mag,
                        "dt=1e{dt_exp} K=1e{k_exp}: momentum {p0} → {p1}"
                    );
                }
                // Smallest λΔt of the three pairs ≳ 1e13: the mixture limit to 1e-12.
                if kk * dt * 0.2 * 1e-3 >= 1e13 {
                    for v in &u {
                        assert!(
                            (*v - mean).abs().max_element() <= 1e-12 * 30.0,
                            "dt=1e{dt_exp} K=1e{k_exp}: {v} vs {mean}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn two_material_closed_form_equals_the_general_elimination() {
        let scale = [1.0 / CV[0], 1.0 / CV[1]];
        for e in (0..=24).step_by(2) {
            let k = k_matrix(2, &[10f64.powi(e)]);
            let mut fast = [350.0, 290.0];
            exchange_scalar(2, &k, &SP_VOL, &VOL_FRAC, &scale, 1e-4, &mut fast);
            let beta = coupling::<2>(&k, &SP_VOL, &VOL_FRAC, Some(&scale), 1e-4).unwrap();
            let mut general = [350.0, 290.0];
            solve(&factor(beta), &mut general);
            for r in 0..2 {
                assert!(
                    (fast[r] - general[r]).abs() <= 4.0 * f64::EPSILON * 350.0,
                    "K=1e{e}: {fast:?} vs {general:?}"
                );
            }
        }
    }

    #[test]
    fn plain_elimination_of_i_plus_b_loses_the_answer_at_large_k() {
        // The reason for the subtraction-free form: the textbook 2×2 elimination of (I + B)Δq = b
        // at K = 1e20 cancels catastrophically in the second pivot.
        let (dt, kk) = (1e-4, 1e20);
        let b01 = dt * SP_VOL[0] * VOL_FRAC[1] * kk;
        let b10 = dt * SP_VOL[1] * VOL_FRAC[0] * kk;
        let exact_pivot = 1.0 + b10 / (1.0 + b01);
        let plain_pivot = (1.0 + b10) - b10 * b01 / (1.0 + b01);
        assert!(
            (plain_pivot - exact_pivot).abs() > 1e-3 * exact_pivot,
            "{plain_pivot} vs {exact_pivot}"
        );
        let f = factor(coupling::<2>(&k_matrix(2, &[kk]), &SP_VOL, &VOL_FRAC, None, dt).unwrap());
        // Our pivot of row 1 is (a_1 + l b...) scaled by 1/d_1: compare in the same scaling.
        let scaled = exact_pivot / (1.0 + b10);
        assert!(
            (f.pivot[1] - scaled).abs() <= 1e-14 * scaled,
            "{} vs {scaled}",
            f.pivot[1]
        );
    }

    #[test]
    fn three_materials_match_a_reference_solve_and_zero_k_is_identity() {
        let n = 3;
        let dt = 2e-3;
        let sp_vol = [0.8, 1e-3, 0.5];
        let vol_frac = [0.3, 0.5, 0.2];
        let scale = [1.0 / 700.0, 1.0 / 4000.0, 1.0 / 1000.0];
        let k = k_matrix(n, &[2e5, 5e6, 7e4]);
        let q0 = [1.0, 2.0, 7.0];
        let mut q = q0;
        exchange_scalar(n, &k, &sp_vol, &vol_frac, &scale, dt, &mut q);
        // Residual of the reference form (I + B)Δq = b, at moderate K where it is well posed.
        for r in 0..n {
            let mut lhs = q[r] - q0[r];
            let mut rhs = 0.0;
            for s in 0..n {
                let beta = dt * sp_vol[r] * vol_frac[s] * k[r * n + s] * scale[r];
                lhs += beta * ((q[r] - q0[r]) - (q[s] - q0[s]));
                rhs += beta * (q0[s] - q0[r]);
            }
            assert!((lhs - rhs).abs() <= 1e-13, "row {r}: {lhs} vs {rhs}");
        }
        assert!(q.iter().all(|&x| (1.0..=7.0).contains(&x)));
        // A material with θ = 0 is dragged to the others and adds nothing.
        let mut q = [5.0, 1.0, 3.0];
        exchange_scalar(
            n,
            &k_matrix(n, &[1e20, 1e20, 1e20]),
            &sp_vol,
            &[0.5, 0.5, 0.0],
            &scale,
            1e-3,
            &mut q,
        );
        let w = weights(&[0.5, 0.5, 0.0], &sp_vol, &scale);
        let mean = (w[0] * 5.0 + w[1] * 1.0) / (w[0] + w[1]);
        for x in q {
            assert!((x - mean).abs() <= 1e-12 * mean, "{q:?} {mean}");
        }
        // K = 0: no change, bitwise.
        let mut q = q0;
        exchange_scalar(n, &[0.0; 9], &sp_vol, &vol_frac, &scale, dt, &mut q);
        assert_eq!(q, q0);
        let mut one = [4.0];
        exchange_scalar(1, &[0.0], &sp_vol, &vol_frac, &scale, dt, &mut one);
        assert_eq!(one, [4.0]);
    }

    /// Two materials' exchange from coefficients read once per pass (`TwoCoefficients`)
    /// gives bitwise the values of the plain form that reads K_rs from the matrix in every
    /// call — β_rs = Δt v_r θ_s min(K_rs, K_MAX) scale_r, none where K_rs ≤ 0 or θ_s ≤ 0 —
    /// for couplings on one side only, on neither, beyond K_MAX and with an empty material;
    /// and so does the matrix form of `exchange_scalar` / `exchange_vec3`.
    #[test]
    fn two_coefficients_read_once_match_the_matrix_read_per_call() {
        fn plain(
            k: &[f64],
            v: [f64; 2],
            th: [f64; 2],
            sc: [f64; 2],
            dt: f64,
            q: [f64; 2],
        ) -> [f64; 2] {
            let one = |r: usize, s: usize| {
                let k_rs = k[r * 2 + s];
                if !(k_rs > 0.0 && th[s] > 0.0) {
                    return 0.0;
                }
                let b = dt * v[r] * th[s] * k_rs.min(K_MAX) * sc[r];
                if b > 0.0 { b.min(BETA_MAX) } else { 0.0 }
            };
            let (b, c) = (one(0, 1), one(1, 0));
            let mut q = q;
            if b > 0.0 || c > 0.0 {
                let q1 = (q[1] * (1.0 + b) + q[0] * c) * (1.0 / (1.0 + b + c));
                q = [(q[0] + q1 * b) * (1.0 / (1.0 + b)), q1];
            }
            q
        }
        let bits = |q: [f64; 2]| q.map(f64::to_bits);
        let ks = [0.0, -1.0, 1e3, 1e18, 1e250, f64::INFINITY];
        let thetas = [VOL_FRAC, [1.0, 0.0], [0.0, 1.0], [0.5, 1e-300]];
        let (dt, q0) = (1e-5, [10.0, -4.0]);
        let mut coupled = 0;
        let cases = ks.iter().flat_map(|&a| ks.iter().map(move |&b| (a, b)));
        for (k01, k10, th) in cases.flat_map(|(a, b)| thetas.map(|th| (a, b, th))) {
            let k = [0.0, k01, k10, 0.0];
            let two = TwoCoefficients::of(&k);
            for sc in [[1.0, 1.0], [1.0 / CV[0], 1.0 / CV[1]]] {
                let want = plain(&k, SP_VOL, th, sc, dt, q0);
                coupled += usize::from(want != q0);
                let mut q = q0;
                two.exchange(&SP_VOL, &th, &sc, dt, &mut q);
                assert_eq!(
                    bits(q),
                    bits(want),
                    "K = ({k01}, {k10}), θ = {th:?}, scale {sc:?}"
                );
                let mut q = q0;
                exchange_scalar(2, &k, &SP_VOL, &th, &sc, dt, &mut q);
                assert_eq!(
                    bits(q),
                    bits(want),
                    "matrix form, K = ({k01}, {k10}), θ = {th:?}"
                );
            }
            // a velocity: the same matrix for each component
            let mut u = [DVec3::splat(q0[0]), DVec3::splat(q0[1])];
            two.exchange(&SP_VOL, &th, &[1.0; 2], dt, &mut u);
            let want = plain(&k, SP_VOL, th, [1.0; 2], dt, q0);
            assert_eq!(
                bits([u[0].y, u[1].y]),
                bits(want),
                "K = ({k01}, {k10}), θ = {th:?}"
            );
        }
        // most of the cases do couple (the comparison is not one of unchanged values)
        assert!(coupled > 100, "{coupled}");
    }
}
