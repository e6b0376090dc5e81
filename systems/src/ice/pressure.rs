//! The pressure of the ICE step: equilibration (step 2, paper Eq. 4), the pressure increment
//! from the divergence of the volume-fraction fluxes (step 5) and the face pressure (step 6,
//! formed inside the fused pass of steps 8–11, its only consumer: see [`face_pressure`]).
//! With the scene's `artificial_viscosity` (C_q > 0), step 5 also forms the compressive
//! artificial viscosity q_f of every face ([`artificial_viscosity`]), which step 6 adds to
//! the face pressure: q_f = C_q ρ_f (Δu/2)² where the face's two cells approach each other.
//!
//! **Step 5 where the linear increment leaves no positive pressure.** ΔP = −Δt ∇·U/Σθκ is the
//! linearisation of the cell's volume condition; in a cell of stretched steel (or one a solid
//! is leaving) Σθκ ≈ κ_steel turns the outflow into a drop of K Δt ∇·U, far below zero, which
//! the floor would clamp (the reference's silent max(P, floor)). There step 5 solves the
//! condition unlinearised instead — each material moved to P along its own law fills what is
//! left of the cell ([`ExpansionCell::root`]) — and a gas, even a trace, expands to fill it at
//! a small positive P. The materials' κ of that cell become the secant compressibilities of the
//! root for the rest of the step, so the fused pass of steps 8–11 gives each its own share of
//! the volume change (with the tangent κ a trace gas beside stretched steel went below 0 K).
//! Only a cell whose laws cannot fill the void is still clamped (and counted): a registered
//! fluid law (linear volume), or a solid without the modified EOS, with no gas in the cell.

use super::MAX_MATERIALS;
use super::bc::pressure_ghosts;
use super::equilibrium::{EquilibriumCell, equilibrate};
use super::fields::{
    FaceVelocity, HealthFlag, IceConfig, IceWork, IdealGasConstants, Layout, PRESSURE_FLOOR,
    PressureClamps,
};
use super::lagrangian::isentrope_volume;
use super::split::{EMPTY3, PerMat, by_index, par_rows};
use crate::eos::MaterialEos;
use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::par::MIN_LEN;
use mpmice_engine::resources::{Boundaries, GridRes, RunStatus, SimClock};
use mpmice_engine::schedule::Step;
use rayon::prelude::*;

/// Iteration count marking a cell whose equilibration failed.
const FAILED: u32 = u32::MAX;

/// Cells of a row whose net volume outflow step 5 forms before their pressures.
const TILE: usize = 32;

/// Step 2 over every storage cell (ghosts included, their state set by the BCs):
/// p_eq with Σθ = 1, then per material ρ, v = 1/ρ, θ, c, κ = v/c², and Σθκ, Σρ̄.
/// A single material needs no iteration: θ = 1, ρ = M/V, p = EOS(ρ, T) (iteration count 0).
/// Mixtures of ideal gases only take the closed-form root p = Σ_m M_m R_m T_m / Σ_m M_m v_m
/// of the same equation (iteration count 1: one evaluation); any other EOS in the mix goes
/// through the safeguarded Newton of [`equilibrate`] (its count of residual evaluations).
#[allow(clippy::too_many_arguments)]
pub fn equilibrium_pressure(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    mut shared: ResMut<SharedCells>,
    mut work: ResMut<IceWork>,
    mut status: ResMut<RunStatus>,
    flag: Res<HealthFlag>,
    mut q: Query<(&Material, &mut CellFields)>,
) {
    let l = Layout::new(&grid.0);
    let n = cfg.n_mat;
    let vol = l.vol;
    let mut mass: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut temp: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut outs = PerMat::new();
    let mut items = by_index(q.iter_mut());
    for (m, slot) in items.iter_mut().enumerate() {
        let Some(cf) = slot else { continue };
        let CellFields {
            mass: ms,
            temp: ts,
            sp_vol,
            vol_frac,
            rho_micro,
            sound_speed,
            kappa,
            ..
        } = &mut **cf;
        mass[m] = ms;
        temp[m] = ts;
        outs.0[m] = Some((
            &mut sp_vol[..],
            &mut rho_micro[..],
            &mut vol_frac[..],
            &mut sound_speed[..],
            &mut kappa[..],
        ));
    }
    let SharedCells {
        press_eq,
        press_eq_iters,
        press: press_old,
        ..
    } = &mut *shared;
    let press_old = &*press_old;
    let IceWork {
        sum_kappa, sum_rho, ..
    } = &mut *work;
    let eos = &cfg.eos;
    let p_ref = cfg.p_ref;
    let ideal = cfg.ideal_gas_constants.as_deref();
    // raised by a cell that failed to equilibrate (the failure scan runs only then)
    let failed = &HealthFlag::default();
    let bundle = (
        outs,
        &mut press_eq[..],
        &mut press_eq_iters[..],
        &mut sum_kappa[..],
        &mut sum_rho[..],
    );
    par_rows(
        bundle,
        l.len(),
        l.row(),
        MIN_LEN / 4,
        #[inline(always)]
        |off, (mut o, pe, it, sk, sr)| {
            if n > 1
                && let Some(gas) = ideal
            {
                let piece = IdealPiece {
                    off,
                    vol,
                    gas,
                    mass: &mass,
                    temp: &temp,
                    flag: &flag,
                };
                // two gases (the common mixture) with the loops over materials unrolled
                if n == 2 {
                    ideal_gas_piece::<2>(&piece, n, &mut o, pe, it, sk, sr);
                } else {
                    ideal_gas_piece::<0>(&piece, n, &mut o, pe, it, sk, sr);
                }
                return;
            }
            for k in 0..pe.len() {
                let c = off + k;
                let mut m_c = [0.0; MAX_MATERIALS];
                let mut t_c = [0.0; MAX_MATERIALS];
                let mut v_c = [0.0; MAX_MATERIALS];
                let mut rho_sum = 0.0;
                for m in 0..n {
                    m_c[m] = mass[m][c];
                    t_c[m] = temp[m][c];
                    v_c[m] = o.get(m).0[k];
                    rho_sum += m_c[m] / vol;
                }
                let (press, rho, theta, iters) = if n == 1 {
                    let rho = m_c[0] / vol;
                    let (p, _) = eos[0].pressure(rho, t_c[0], p_ref);
                    let mut r = [0.0; MAX_MATERIALS];
                    let mut th = [0.0; MAX_MATERIALS];
                    r[0] = rho;
                    th[0] = 1.0;
                    (p, r, th, 0)
                } else {
                    let cell = EquilibriumCell {
                        eos: &eos[..n],
                        mass: &m_c[..n],
                        sp_vol: &v_c[..n],
                        temp: &t_c[..n],
                        cell_volume: vol,
                        p_ref,
                    };
                    match equilibrate(&cell, press_old[c]) {
                        Ok(r) => (r.press, r.rho_micro, r.vol_frac, r.iterations),
                        Err(_) => {
                            it[k] = FAILED;
                            failed.raise();
                            continue;
                        }
                    }
                };
                let mut skap = 0.0;
                for m in 0..n {
                    let (sv, rm, vf, ss, ka) = o.get(m);
                    let c2 = eos[m].sound_speed_sq(rho[m], t_c[m]);
                    rm[k] = rho[m];
                    sv[k] = 1.0 / rho[m];
                    vf[k] = theta[m];
                    if !(-1e-10..=1.0 + 1e-10).contains(&theta[m]) {
                        flag.raise();
                    }
                    ss[k] = c2.max(0.0).sqrt();
                    ka[k] = sv[k] / c2;
                    skap += theta[m] * ka[k];
                }
                pe[k] = press;
                it[k] = iters;
                sk[k] = skap;
                sr[k] = rho_sum;
            }
        },
    );
    if !failed.take() {
        return;
    }
    if let Some(c) = press_eq_iters.par_iter().position_first(|&x| x == FAILED) {
        let ijk = grid.0.cell_ijk(c);
        let detail: Vec<String> = (0..n)
            .map(|m| format!("M{m} = {:e} kg, T{m} = {:e} K", mass[m][c], temp[m][c]))
            .collect();
        status.fail(
            &clock,
            Step::EquilibriumPressure.label(),
            format!(
                "equilibrium pressure did not converge in cell {ijk:?} ({})",
                detail.join(", ")
            ),
        );
    }
}

/// One material's step-2 outputs on a piece: (v, ρ, θ, c, κ).
type EquilibriumRows<'a> = (
    &'a mut [f64],
    &'a mut [f64],
    &'a mut [f64],
    &'a mut [f64],
    &'a mut [f64],
);

/// What the closed-form equilibration of a piece reads.
struct IdealPiece<'a> {
    off: usize,
    vol: f64,
    gas: &'a [IdealGasConstants],
    mass: &'a [&'a [f64]; MAX_MATERIALS],
    temp: &'a [&'a [f64]; MAX_MATERIALS],
    flag: &'a HealthFlag,
}

/// Step 2 for mixtures of ideal gases only, on one piece: Σθ(p) = Σ ρ̂_m R_m T_m / p, so
/// Σθ = 1 in closed form, and the derived quantities follow from p with the two reciprocals
/// 1/p and 1/TMV of the cell: v = RT/p, θ = M v/TMV, c² = γRT, κ = v/c² = 1/(γp) (only
/// ρ = p/(RT) divides per material). `N` materials if non-zero
/// (unrolled loops), else `n`.
#[inline(always)]
fn ideal_gas_piece<const N: usize>(
    piece: &IdealPiece,
    n: usize,
    o: &mut PerMat<EquilibriumRows>,
    pe: &mut [f64],
    it: &mut [u32],
    sk: &mut [f64],
    sr: &mut [f64],
) {
    let nm = if N > 0 { N } else { n };
    let IdealPiece {
        off,
        vol,
        gas,
        mass,
        temp,
        flag,
    } = *piece;
    // every row of the piece sliced to its length once (no bounds checks in the cell loop)
    let len = pe.len();
    let (it, sk, sr) = (&mut it[..len], &mut sk[..len], &mut sr[..len]);
    let mut sv: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut rm: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut vf: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut ss: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut ka: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut ms: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut ts: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    for (m, slot) in o.0.iter_mut().enumerate().take(nm) {
        let (a, b, c, d, e) = slot.as_mut().expect("material slot");
        (sv[m], rm[m], vf[m], ss[m], ka[m]) = (
            &mut a[..len],
            &mut b[..len],
            &mut c[..len],
            &mut d[..len],
            &mut e[..len],
        );
        (ms[m], ts[m]) = (&mass[m][off..off + len], &temp[m][off..off + len]);
    }
    let mut g = [IdealGasConstants {
        r_gas: 0.0,
        gamma: 0.0,
        inv_gamma: 0.0,
    }; MAX_MATERIALS];
    g[..nm].copy_from_slice(&gas[..nm]);
    // a θ outside [0, 1] (beyond round-off) raises the flag after the loop
    let mut theta_ok = true;
    for k in 0..len {
        let mut m_c = [0.0; MAX_MATERIALS];
        let mut rt = [0.0; MAX_MATERIALS];
        let mut tmv = 0.0;
        let mut mrt = 0.0;
        let mut rho_sum = 0.0;
        for m in 0..nm {
            m_c[m] = ms[m][k];
            tmv += m_c[m] * sv[m][k];
            rt[m] = g[m].r_gas * ts[m][k];
            mrt += m_c[m] * rt[m];
            rho_sum += m_c[m] / vol;
        }
        let inv_tmv = 1.0 / tmv;
        let p = mrt * inv_tmv;
        let inv_p = 1.0 / p;
        let mut skap = 0.0;
        for m in 0..nm {
            let v = rt[m] * inv_p;
            let theta = m_c[m] * v * inv_tmv;
            let kappa = inv_p * g[m].inv_gamma;
            sv[m][k] = v;
            rm[m][k] = p / rt[m];
            vf[m][k] = theta;
            theta_ok &= (-1e-10..=1.0 + 1e-10).contains(&theta);
            ss[m][k] = (g[m].gamma * rt[m]).sqrt();
            ka[m][k] = kappa;
            skap += theta * kappa;
        }
        pe[k] = p;
        it[k] = 1;
        sk[k] = skap;
        sr[k] = rho_sum;
    }
    if !theta_ok {
        flag.raise();
    }
}

/// θ_up f: the volume-fraction flux through the face between `lo` and `hi`, with θ of the
/// upwind cell, for a face velocity or Courant number `f` (≥ 0: flow to `hi`).
#[inline(always)]
pub fn upwind(f: f64, theta: &[f64], lo: usize, hi: usize) -> f64 {
    upwind_flux(f, theta[lo], theta[hi])
}

/// What step 5 needs of a cell's materials where the linear increment fails: θ_m and κ_m
/// of step 2, and each material's EOS.
struct ExpansionCell<'a> {
    n: usize,
    eos: &'a [MaterialEos],
    p_ref: f64,
    theta: [&'a [f64]; MAX_MATERIALS],
    kappa: [&'a [f64]; MAX_MATERIALS],
}

/// Bisection steps in ln P of [`ExpansionCell::root`] (from a bracket of at most ~75 in
/// ln P to below 1e-16 of it).
const EXPANSION_ROOT_STEPS: u32 = 64;

impl ExpansionCell<'_> {
    /// Step 5 where the linear increment P = p_eq − outflow/Σθκ leaves no positive pressure
    /// (a solid stretched or leaving its cell, which Σθκ ≈ κ_solid turns into a pressure
    /// drop of K Δt ∇·U). Step 5's condition before it is linearised is that the cell's
    /// materials, each moved to P along its own law, fill what is left of the cell:
    /// Σ_m θ_m V_m(P)/V_m(p_eq) = 1 + outflow, whose linearisation −Σθκ ΔP = outflow is
    /// the usual increment. The volume laws are the ones step 11 moves the materials with
    /// (a built-in fluid's isentrope ((p_eq + p∞)/(P + p∞))^(1/γ), the linear 1 − κ ΔP of a
    /// registered law) and a solid's own ρ(p) (the modified EOS in tension, reference §3).
    /// The left side falls monotonically with P from 1 at p_eq; a gas, even a trace, makes
    /// it grow without bound as P → 0, so the root lies in (0, p_eq): bisection in ln P
    /// between [`PRESSURE_FLOOR`] and p_eq; a solid alone has one through its modified EOS,
    /// ρ → 0 as p → 0. `None` if even the floor leaves the materials short of the volume (a
    /// registered fluid law, or a solid without the modified EOS, with no gas: the floor
    /// stays, counted as a clamp).
    #[cold]
    #[inline(never)]
    fn root(&self, c: usize, press_eq: f64, outflow: f64) -> Option<f64> {
        let target = 1.0 + outflow;
        let filled = |p: f64| self.relative_volume(c, press_eq, p) >= target;
        if !(press_eq > PRESSURE_FLOOR) || !filled(PRESSURE_FLOOR) {
            return None;
        }
        // filled(lo) holds, filled(hi) does not (at p_eq the left side is Σθ = 1 < target)
        let (mut lo, mut hi) = (PRESSURE_FLOOR.ln(), press_eq.ln());
        for _ in 0..EXPANSION_ROOT_STEPS {
            let mid = 0.5 * (lo + hi);
            if filled(mid.exp()) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(lo.exp())
    }

    /// The secant compressibilities κ_m = (V_m(P)/V_m(p_eq) − 1)/(p_eq − P) of the root P
    /// and Σ_m θ_m κ_m (= outflow/(p_eq − P) to the root's accuracy).
    fn secant_kappa(&self, c: usize, press_eq: f64, p: f64) -> ([f64; MAX_MATERIALS], f64) {
        let mut kappa = [0.0; MAX_MATERIALS];
        let mut sum = 0.0;
        for (m, k) in kappa.iter_mut().enumerate().take(self.n) {
            *k = (self.volume_ratio(m, c, press_eq, p) - 1.0) / (press_eq - p);
            sum += self.theta[m][c] * *k;
        }
        (kappa, sum)
    }

    /// Σ_m θ_m V_m(p)/V_m(p_eq) over the cell's materials.
    fn relative_volume(&self, c: usize, press_eq: f64, p: f64) -> f64 {
        (0..self.n)
            .map(|m| self.theta[m][c] * self.volume_ratio(m, c, press_eq, p))
            .sum()
    }

    /// V_m(p)/V_m(p_eq) of material `m` along its law (see [`Self::root`]).
    fn volume_ratio(&self, m: usize, c: usize, press_eq: f64, p: f64) -> f64 {
        match &self.eos[m] {
            MaterialEos::Fluid(fl) => match fl.stiffened_constants() {
                Some((gamma, p_inf)) => {
                    isentrope_volume(1.0, press_eq + p_inf, p + p_inf, 1.0 / gamma)
                }
                None => 1.0 - self.kappa[m][c] * (p - press_eq),
            },
            MaterialEos::Solid(s) => s.density(press_eq, self.p_ref) / s.density(p, self.p_ref),
        }
    }
}

/// In the cells where step 5 took the root of its volume condition, the secant
/// compressibilities replace step 2's κ for the rest of the step: the fused pass of steps
/// 8–11 gives each material the share f_θ = θκ/Σθκ of the compression work and moves a
/// solid's volume by θκVΔP, and with the tangent κ (a solid's 1/K) the shares were those of
/// a linear response the root has left behind (a trace gas next to stretched steel took
/// ~3× its own expansion's work per step and went below 0 K). With the secant, each
/// material's share is its own volume change along its law. Step 2 of the next step
/// recomputes κ from the state.
#[cold]
#[inline(never)]
fn use_secant_kappa(
    secants: &[(usize, ([f64; MAX_MATERIALS], f64))],
    q: &mut Query<(&Material, &mut CellFields, &FaceVelocity)>,
    sum_kappa: &mut [f64],
) {
    for (mat, mut cf, _) in q.iter_mut() {
        for (c, (kappa, _)) in secants {
            cf.kappa[*c] = kappa[mat.index];
        }
    }
    for (c, (_, sum)) in secants {
        sum_kappa[*c] = *sum;
    }
}

/// [`upwind`] from the two cells' θ values: `theta_lo` if f ≥ 0, else `theta_hi`, times f.
#[inline(always)]
pub fn upwind_flux(f: f64, theta_lo: f64, theta_hi: f64) -> f64 {
    select(f >= 0.0, theta_lo, theta_hi) * f
}

/// `if c { a } else { b }` through a bit mask: the same bits, and a form LLVM vectorises
/// across cells (a float select it leaves scalar, a branch or a pointer choice per cell).
#[inline(always)]
pub fn select(c: bool, a: f64, b: f64) -> f64 {
    let mask = 0u64.wrapping_sub(u64::from(c));
    f64::from_bits((a.to_bits() & mask) | (b.to_bits() & !mask))
}

/// Step 5: ΔP = −Σ_m (net outflow of θ_m through the faces)/Σθκ on interior cells, with
/// first-order upwind θ and the exchanged face velocities; P = p_eq + ΔP. Ghosts keep
/// P = p_eq (their equilibrium was computed from the BC-filled ghost state).
pub fn pressure_increment(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    mut work: ResMut<IceWork>,
    bcs: Res<Boundaries>,
    flag: Res<HealthFlag>,
    mut shared: ResMut<SharedCells>,
    mut clamps: ResMut<PressureClamps>,
    mut q: Query<(&Material, &mut CellFields, &FaceVelocity)>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let mut theta: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut face: [&[Vec<f64>; 3]; MAX_MATERIALS] = [&EMPTY3; MAX_MATERIALS];
    let mut kappa: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    for (mat, cf, fv) in q.iter() {
        theta[mat.index] = &cf.vol_frac;
        face[mat.index] = &fv.vel;
        kappa[mat.index] = &cf.kappa;
    }
    let n = cfg.n_mat;
    let expansion = ExpansionCell {
        n,
        eos: &cfg.eos,
        p_ref: cfg.p_ref,
        theta,
        kappa,
    };
    let IceWork {
        sum_kappa,
        sum_rho,
        face_q,
        expansion_secants,
    } = &mut *work;
    let courant = [0, 1, 2].map(|d| dt / l.dx[d]);
    let SharedCells {
        press_eq,
        press,
        del_press,
        ..
    } = &mut *shared;
    let press_eq = &*press_eq;
    let faces = VolumeFluxes {
        n,
        dim: l.dim,
        stride: l.stride,
        courant,
        theta,
        face: face.map(|f| [0, 1, 2].map(|d| &f[d][..])),
    };
    let clamped = std::sync::atomic::AtomicU64::new(0);
    let first_clamped = std::sync::atomic::AtomicUsize::new(usize::MAX);
    let expansion_roots = std::sync::atomic::AtomicU64::new(0);
    // (cell, secant κ_m, Σθκ) of the cells that took the root: rare, collected off the
    // hot path (into a buffer kept between steps) and written after the pass
    let secants = std::sync::Mutex::new(std::mem::take(expansion_secants));
    par_rows(
        (&mut press[..], &mut del_press[..]),
        l.len(),
        l.row(),
        MIN_LEN,
        #[inline(always)]
        |off, (p, dp)| {
            let (mut n_clamped, mut n_roots) = (0u64, 0u64);
            let mut first = usize::MAX;
            l.rows(
                off,
                p.len(),
                #[inline(always)]
                |start, j, k| {
                    let r = start - off;
                    let (p, dp) = (&mut p[r..r + l.row()], &mut dp[r..r + l.row()]);
                    let eq = &press_eq[start..start + l.row()];
                    let cells = if l.interior_row(j, k) {
                        l.interior_i()
                    } else {
                        0..0
                    };
                    // ghosts keep P = p_eq
                    for i in (0..cells.start).chain(cells.end..l.row()) {
                        p[i] = eq[i];
                        dp[i] = 0.0;
                    }
                    let mut outflow = [0.0; TILE];
                    let mut t0 = cells.start;
                    while t0 < cells.end {
                        let nt = TILE.min(cells.end - t0);
                        let outflow = &mut outflow[..nt];
                        outflow.fill(0.0);
                        faces.add_outflow(start + t0, outflow);
                        let sk = &sum_kappa[start + t0..start + t0 + nt];
                        let cells = (&mut p[t0..t0 + nt], &mut dp[t0..t0 + nt], &eq[t0..t0 + nt]);
                        let tile = outflow
                            .iter()
                            .zip(sk)
                            .zip(cells.0.iter_mut().zip(cells.1).zip(cells.2));
                        for (i, ((&outflow, &sk), ((p, dp), &eq))) in tile.enumerate() {
                            let c = start + t0 + i;
                            let mut delta = -outflow / sk;
                            let mut pc = eq + delta;
                            if !(pc > PRESSURE_FLOOR)
                                && let Some(root) = expansion.root(c, eq, outflow)
                            {
                                n_roots += 1;
                                (pc, delta) = (root, root - eq);
                                let secant = expansion.secant_kappa(c, eq, root);
                                if let Ok(mut list) = secants.lock() {
                                    list.push((c, secant));
                                }
                            }
                            if !(pc > PRESSURE_FLOOR) {
                                flag.raise();
                                n_clamped += 1;
                                first = first.min(c);
                            }
                            *dp = delta;
                            *p = pc.max(PRESSURE_FLOOR);
                        }
                        t0 += nt;
                    }
                },
            );
            if n_roots > 0 {
                expansion_roots.fetch_add(n_roots, std::sync::atomic::Ordering::Relaxed);
            }
            if n_clamped > 0 {
                clamped.fetch_add(n_clamped, std::sync::atomic::Ordering::Relaxed);
                first_clamped.fetch_min(first, std::sync::atomic::Ordering::Relaxed);
            }
        },
    );
    clamps.expansion_roots += expansion_roots.into_inner();
    let mut secants = secants.into_inner().unwrap_or_default();
    if !secants.is_empty() {
        use_secant_kappa(&secants, &mut q, sum_kappa);
        secants.clear();
    }
    *expansion_secants = secants;
    let n_clamped = clamped.into_inner();
    if n_clamped > 0 {
        clamps.cells += n_clamped;
        clamps.steps += 1;
        clamps.max_per_step = clamps.max_per_step.max(n_clamped);
        clamps.first_step.get_or_insert(clock.step);
        let c = first_clamped.into_inner();
        clamps.latest_cell = Some((c, press_eq[c] + del_press[c]));
    }
    pressure_ghosts(&l, &bcs.0, press_eq, press, del_press);
    if cfg.artificial_viscosity > 0.0 {
        let mut mass: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
        let mut vel: [&[glam::DVec3]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
        for (mat, cf, _) in q.iter() {
            mass[mat.index] = &cf.mass;
            vel[mat.index] = &cf.vel;
        }
        let cells = ViscosityCells {
            n,
            c_q: cfg.artificial_viscosity,
            sum_rho,
            mass,
            vel,
        };
        for (d, fq) in face_q.iter_mut().enumerate().take(l.dim) {
            artificial_viscosity(&l, d, &cells, fq);
        }
    }
}

/// What the artificial viscosity of step 5 reads: every material's cell mass and velocity
/// (ghosts filled by the BCs) and Σρ̄.
struct ViscosityCells<'a> {
    n: usize,
    c_q: f64,
    sum_rho: &'a [f64],
    mass: [&'a [f64]; MAX_MATERIALS],
    vel: [&'a [glam::DVec3]; MAX_MATERIALS],
}

/// The mixture's velocity along axis `d` in cell `c`, Σ M u_d / Σ M.
#[inline(always)]
fn mixture_velocity(v: &ViscosityCells, c: usize, d: usize) -> f64 {
    let (mut mom, mut mass) = (0.0, 0.0);
    for m in 0..v.n {
        mom += v.mass[m][c] * v.vel[m][c][d];
        mass += v.mass[m][c];
    }
    mom / (mass + 1e-300)
}

/// The compressive artificial viscosity of the faces along axis `d` (step 5, for step 6):
/// where the two cells of a face approach each other (their mixture velocities differ by
/// Δu = u_R − u_L < 0), q_f = C_q ρ_f (Δu/2)², ρ_f the harmonic mean of their Σρ̄ (the
/// von Neumann–Richtmyer quadratic form on the face). C_q = (γ + 1)/2 makes q_f the
/// strong-shock pressure ρ (γ + 1)/2 w² of two cold streams colliding at ±w (w = |Δu|/2): a
/// gas driven into a wall (whose ghost mirrors its velocity) is stopped by the shock pressure
/// at once instead of piling up nearly isentropically in the wall cell. Added to the face
/// pressure, q does work on the face's volume flux in step 8's flux-form energy, so the
/// kinetic energy it removes returns as heat and total energy stays conserved. Smooth flow
/// has |Δu| = O(Δx), so q = O(Δx²) there.
fn artificial_viscosity(l: &Layout, d: usize, v: &ViscosityCells, face_q: &mut [f64]) {
    let s = l.stride[d];
    par_rows(
        face_q,
        l.len(),
        l.row(),
        MIN_LEN,
        #[inline(always)]
        |off, out: &mut [f64]| {
            l.rows(
                off,
                out.len(),
                #[inline(always)]
                |start, j, k| {
                    let Some(range) = l.face_i(d, j, k) else {
                        return;
                    };
                    for i in range {
                        let hi = start + i;
                        let lo = hi - s;
                        let du = mixture_velocity(v, hi, d) - mixture_velocity(v, lo, d);
                        let w = 0.5 * du.min(0.0);
                        let (ra, rb) = (v.sum_rho[lo], v.sum_rho[hi]);
                        let rho_f = 2.0 * ra * rb / (ra + rb + 1e-300);
                        out[hi - off] = v.c_q * rho_f * w * w;
                    }
                },
            );
        },
    );
}

/// The face velocities and volume fractions of step 5.
struct VolumeFluxes<'a> {
    n: usize,
    dim: usize,
    stride: [usize; 3],
    courant: [f64; 3],
    theta: [&'a [f64]; MAX_MATERIALS],
    face: [[&'a [f64]; 3]; MAX_MATERIALS],
}

impl VolumeFluxes<'_> {
    /// Adds the net outflow Σ_m Σ_faces ±θ_m,up f of the consecutive cells from `c0` on to
    /// `out` (one per cell), material by material and axis by axis in that order, each as one
    /// loop over the cells (the upwind choice a select, so LLVM vectorises it).
    #[inline(always)]
    fn add_outflow(&self, c0: usize, out: &mut [f64]) {
        let n = out.len();
        for m in 0..self.n {
            let th = self.theta[m];
            let th_c = &th[c0..c0 + n];
            for d in 0..self.dim {
                let (s, courant) = (self.stride[d], self.courant[d]);
                let face = self.face[m][d];
                let (f_lo, f_hi) = (&face[c0..c0 + n], &face[c0 + s..c0 + s + n]);
                let (th_lo, th_hi) = (&th[c0 - s..c0 - s + n], &th[c0 + s..c0 + s + n]);
                let faces = f_lo.iter().zip(f_hi).zip(th_lo.iter().zip(th_hi));
                for ((o, &th_c), ((&f_lo, &f_hi), (&th_lo, &th_hi))) in
                    out.iter_mut().zip(th_c).zip(faces)
                {
                    let (f_lo, f_hi) = (f_lo * courant, f_hi * courant);
                    *o += upwind_flux(f_hi, th_c, th_hi) - upwind_flux(f_lo, th_lo, th_c);
                }
            }
        }
    }
}

/// Step 6: the pressure of the face between cells `lo` and `hi`,
/// P_f = (P_L Σρ̄_R + P_R Σρ̄_L)/(Σρ̄_L + Σρ̄_R). It has no pass of its own: the fused pass of
/// steps 8–11 (its only consumer) forms the face pressures of each tile of cells it works on
/// from P (step 5) and Σρ̄ (step 2), so P_f is never stored.
#[inline(always)]
pub fn face_pressure(p_lo: f64, p_hi: f64, rho_lo: f64, rho_hi: f64) -> f64 {
    (p_lo * rho_hi + p_hi * rho_lo) / (rho_lo + rho_hi + 1e-100)
}

/// [`face_pressure`] of consecutive faces: `out[i]` of the face between the cells of
/// `p_lo[i]`, `rho_lo[i]` and `p_hi[i]`, `rho_hi[i]`.
#[inline(always)]
pub fn face_pressures(out: &mut [f64], p_lo: &[f64], p_hi: &[f64], rho_lo: &[f64], rho_hi: &[f64]) {
    for ((((o, &a), &b), &ra), &rb) in out.iter_mut().zip(p_lo).zip(p_hi).zip(rho_lo).zip(rho_hi) {
        *o = face_pressure(a, b, ra, rb);
    }
}

/// Step 6 for a single material: the central face pressure
/// P_f = (P_L + P_R)/2 + ¼ g Δx (ρ_L − ρ_R) of consecutive faces (`out[i]` between the cells
/// of `p_lo[i]`, `rho_lo[i]` and `p_hi[i]`, `rho_hi[i]`; `g_dx_quarter` = ¼ g_d Δx_d along the
/// faces' axis, L the lower cell).
///
/// The inverse-density weighting of [`face_pressure`] gives both half-cells of a face the same
/// acceleration, which keeps a material interface of a mixture together (an air | helium
/// contact fails without it). In one material it is the pressure at the face, continuous
/// across it, that the momentum equation ρ Du/Dt = −∇p needs, and the weighting takes it
/// from the light side where a strong wave front has a large density jump: the first cells of
/// LeBlanc's cold gas (density ratio 1e3) got the heavy gas's acceleration instead of its
/// push, the heavy gas over-expanded and the shocked gas next to the contact came out too
/// hot, the shock 4.5 % of its travel ahead at 800 cells. The two forms differ by
/// (P_R − P_L)(ρ_L − ρ_R)/(2(ρ_L + ρ_R)) = O(Δx²) in smooth flow. The gravity term is that
/// difference in a hydrostatic state, P_R − P_L = g Δx (ρ_L + ρ_R)/2 (step 3's balance with
/// the harmonic v̂_f): with it the cell force −(P_f+ − P_f−)A + M g vanishes there exactly, as
/// with the weighted form (a column at rest stays at rest to round-off).
#[inline(always)]
pub fn central_face_pressures(
    out: &mut [f64],
    (p_lo, p_hi): (&[f64], &[f64]),
    (rho_lo, rho_hi): (&[f64], &[f64]),
    g_dx_quarter: f64,
) {
    let sides = p_lo.iter().zip(p_hi).zip(rho_lo.iter().zip(rho_hi));
    for (o, ((&a, &b), (&ra, &rb))) in out.iter_mut().zip(sides) {
        *o = 0.5 * (a + b) + g_dx_quarter * (ra - rb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bit-mask `select` (and so the upwind θ flux) gives the bits of `if c { a } else
    /// { b }` for signed zeros, infinities, subnormals and NaNs, and a NaN or −0 face
    /// velocity takes the upper (−0: lower) cell's θ as the plain comparison does.
    #[test]
    fn bit_mask_select_is_the_plain_choice() {
        let values = [
            0.0,
            -0.0,
            1.5,
            -2.25,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE / 4.0,
            f64::NAN,
            -f64::NAN,
        ];
        for &a in &values {
            for &b in &values {
                for c in [false, true] {
                    let plain = if c { a } else { b };
                    assert_eq!(select(c, a, b).to_bits(), plain.to_bits(), "{c} {a} {b}");
                }
                for &f in &values {
                    let plain = if f >= 0.0 { a * f } else { b * f };
                    let flux = upwind_flux(f, a, b);
                    assert_eq!(flux.to_bits(), plain.to_bits(), "f = {f}, θ = {a}, {b}");
                }
            }
        }
    }
    use crate::eos::{FluidEos, SolidEos, SolidEosKind};

    const P_REF: f64 = 101_325.0;

    fn steel() -> MaterialEos {
        MaterialEos::Solid(SolidEos {
            kind: SolidEosKind::NeoHookean,
            bulk_modulus: 117e9,
            density0: 8900.0,
            modified: true,
        })
    }

    fn air() -> MaterialEos {
        MaterialEos::Fluid(FluidEos::IdealGas {
            gamma: 1.4,
            cv: 716.0,
        })
    }

    /// Steel with a trace of air (θ = 1e-9) at p_eq just below p_ref, stretched by a
    /// relative volume outflow of 1e-5 in one step: the linear increment asks for
    /// −outflow/Σθκ ≈ −1.2 MPa; the root is the small positive P at which the trace (along its
    /// isentrope) and the steel (along its modified EOS) fill the void, checked against the
    /// volume condition written out here, and the secant κ reproduce the outflow.
    #[test]
    fn a_stretched_solid_cell_with_a_gas_trace_gets_the_positive_root_of_its_volume_condition() {
        let eos = [steel(), air()];
        let (p_eq, outflow) = (1.0e5, 1.0e-5);
        let theta = [[1.0 - 1e-9], [1e-9]];
        let kappa = [[1.0 / 117e9], [1.0 / (1.4 * p_eq)]];
        let linear = p_eq - outflow / (theta[0][0] * kappa[0][0] + theta[1][0] * kappa[1][0]);
        assert!(
            linear < 0.0,
            "the linear increment must fail here: {linear}"
        );
        let mut th: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
        let mut ka: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
        for m in 0..2 {
            th[m] = &theta[m];
            ka[m] = &kappa[m];
        }
        let cell = ExpansionCell {
            n: 2,
            eos: &eos,
            p_ref: P_REF,
            theta: th,
            kappa: ka,
        };
        let p = cell
            .root(0, p_eq, outflow)
            .expect("a gas trace always has a root");
        assert!(p > PRESSURE_FLOOR && p < p_eq, "P = {p}");
        // Σθ V(P)/V(p_eq) = 1 + outflow: steel by its modified EOS in tension
        // ρ = ρ₀ (p/p_ref)^(p_ref/K), air by its isentrope V ∝ p^(−1/γ)
        let steel_ratio = (p_eq / p).powf(P_REF / 117e9);
        let air_ratio = (p_eq / p).powf(1.0 / 1.4);
        let filled = theta[0][0] * steel_ratio + theta[1][0] * air_ratio;
        assert!((filled - (1.0 + outflow)).abs() < 1e-12, "{filled}");
        let (secant, sum) = cell.secant_kappa(0, p_eq, p);
        assert!((sum * (p_eq - p) / outflow - 1.0).abs() < 1e-9, "Σθκ {sum}");
        assert!(
            secant[1] > kappa[1][0],
            "the gas's secant exceeds its tangent at p_eq"
        );
    }

    /// A cell of solid alone: the modified EOS in tension, ρ = ρ₀ (p/p_ref)^(p_ref/K), is what
    /// gives it a root (reference §3), P = p_eq (1 + outflow)^(−K/p_ref); without the
    /// modification no positive pressure fills the void and the floor stays.
    #[test]
    fn a_stretched_cell_of_solid_alone_has_the_root_of_its_modified_eos_only() {
        let theta = [1.0];
        let kappa = [1.0 / 117e9];
        let (p_eq, outflow) = (1.0e5, 1.0e-5);
        for modified in [true, false] {
            let eos = [MaterialEos::Solid(SolidEos {
                kind: SolidEosKind::NeoHookean,
                bulk_modulus: 117e9,
                density0: 8900.0,
                modified,
            })];
            let mut th: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
            let mut ka: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
            (th[0], ka[0]) = (&theta, &kappa);
            let cell = ExpansionCell {
                n: 1,
                eos: &eos,
                p_ref: P_REF,
                theta: th,
                kappa: ka,
            };
            let root = cell.root(0, p_eq, outflow);
            if modified {
                let exact = p_eq * (1.0 + outflow).powf(-117e9 / P_REF);
                let p = root.expect("the modified EOS has a root");
                assert!((p / exact - 1.0).abs() < 1e-6, "{p} vs {exact}");
            } else {
                assert_eq!(root, None);
            }
        }
    }
}
