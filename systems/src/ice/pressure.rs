//! The pressure of the ICE step: equilibration (step 2, paper Eq. 4), the pressure increment
//! from the divergence of the volume-fraction fluxes (step 5) and the face pressure (step 6,
//! formed inside the fused pass of steps 8–11, its only consumer: see [`face_pressure`]).
//! With the scene's `artificial_viscosity` (C_q > 0), step 5 also forms the compressive
//! artificial viscosity q_f of every face ([`artificial_viscosity`]), which step 6 adds to
//! the face pressure: q_f = C_q ρ_f (Δu/2)² where the face's two cells approach each other.

use super::MAX_MATERIALS;
use super::bc::pressure_ghosts;
use super::equilibrium::{EquilibriumCell, equilibrate};
use super::fields::{
    FaceVelocity, HealthFlag, IceConfig, IceWork, IdealGasConstants, Layout, PRESSURE_FLOOR,
    PressureClamps,
};
use super::split::{EMPTY3, PerMat, by_index, par_rows};
use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::par::MIN_LEN;
use mpmice_engine::resources::{Boundaries, GridRes, RunStatus, SimClock};
use mpmice_engine::schedule::Step;
use rayon::prelude::*;

/// Iteration count marking a cell whose equilibration failed.
const FAILED: u32 = u32::MAX;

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
    par_rows(bundle, l.len(), l.row(), MIN_LEN / 4, &|off,
                                                      (
        mut o,
        pe,
        it,
        sk,
        sr,
    )| {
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
    });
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
#[inline(never)]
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
    let mut sv: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut rm: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut vf: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut ss: [&mut [f64]; MAX_MATERIALS] = Default::default();
    let mut ka: [&mut [f64]; MAX_MATERIALS] = Default::default();
    for (m, slot) in o.0.iter_mut().enumerate().take(nm) {
        let (a, b, c, d, e) = slot.as_mut().expect("material slot");
        (sv[m], rm[m], vf[m], ss[m], ka[m]) = (&mut **a, &mut **b, &mut **c, &mut **d, &mut **e);
    }
    let mut g = [IdealGasConstants {
        r_gas: 0.0,
        gamma: 0.0,
        inv_gamma: 0.0,
    }; MAX_MATERIALS];
    g[..nm].copy_from_slice(&gas[..nm]);
    for k in 0..pe.len() {
        let c = off + k;
        let mut m_c = [0.0; MAX_MATERIALS];
        let mut rt = [0.0; MAX_MATERIALS];
        let mut tmv = 0.0;
        let mut mrt = 0.0;
        let mut rho_sum = 0.0;
        for m in 0..nm {
            m_c[m] = mass[m][c];
            tmv += m_c[m] * sv[m][k];
            rt[m] = g[m].r_gas * temp[m][c];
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
            if !(-1e-10..=1.0 + 1e-10).contains(&theta) {
                flag.raise();
            }
            ss[m][k] = (g[m].gamma * rt[m]).sqrt();
            ka[m][k] = kappa;
            skap += theta * kappa;
        }
        pe[k] = p;
        it[k] = 1;
        sk[k] = skap;
        sr[k] = rho_sum;
    }
}

/// θ_up f: the volume-fraction flux through the face between `lo` and `hi`, with θ of the
/// upwind cell, for a face velocity or Courant number `f` (≥ 0: flow to `hi`).
#[inline(always)]
pub fn upwind(f: f64, theta: &[f64], lo: usize, hi: usize) -> f64 {
    upwind_flux(f, theta[lo], theta[hi])
}

/// [`upwind`] from the two cells' θ values: `theta_lo` if f ≥ 0, else `theta_hi`, times f.
#[inline(always)]
pub fn upwind_flux(f: f64, theta_lo: f64, theta_hi: f64) -> f64 {
    if f >= 0.0 { theta_lo * f } else { theta_hi * f }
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
    q: Query<(&Material, &CellFields, &FaceVelocity)>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let mut theta: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut face: [&[Vec<f64>; 3]; MAX_MATERIALS] = [&EMPTY3; MAX_MATERIALS];
    for (mat, cf, fv) in q.iter() {
        theta[mat.index] = &cf.vol_frac;
        face[mat.index] = &fv.vel;
    }
    let n = cfg.n_mat;
    let IceWork {
        sum_kappa,
        sum_rho,
        face_q,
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
    par_rows(
        (&mut press[..], &mut del_press[..]),
        l.len(),
        l.row(),
        MIN_LEN,
        &|off, (p, dp)| {
            let mut n_clamped = 0u64;
            let mut first = usize::MAX;
            l.rows(off, p.len(), |start, j, k| {
                let r = start - off;
                let interior = l.interior_row(j, k);
                for i in 0..l.row() {
                    let c = start + i;
                    if !interior || !l.inside(0, i) {
                        p[r + i] = press_eq[c];
                        dp[r + i] = 0.0;
                        continue;
                    }
                    let outflow = match (n, l.dim) {
                        (2, 2) => outflow::<2, 2>(&faces, c),
                        (1, 1) => outflow::<1, 1>(&faces, c),
                        _ => outflow::<0, 0>(&faces, c),
                    };
                    let delta = -outflow / sum_kappa[c];
                    dp[r + i] = delta;
                    let pc = press_eq[c] + delta;
                    if !(pc > PRESSURE_FLOOR) {
                        flag.raise();
                        n_clamped += 1;
                        first = first.min(c);
                    }
                    p[r + i] = pc.max(PRESSURE_FLOOR);
                }
            });
            if n_clamped > 0 {
                clamped.fetch_add(n_clamped, std::sync::atomic::Ordering::Relaxed);
                first_clamped.fetch_min(first, std::sync::atomic::Ordering::Relaxed);
            }
        },
    );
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
        &|off, out: &mut [f64]| {
            l.rows(off, out.len(), |start, j, k| {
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
            });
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

/// Net outflow Σ_m Σ_faces ±θ_m,up f of cell `c`; `N` materials and `DIM` axes if non-zero
/// (unrolled loops), else from `v`.
#[inline(always)]
fn outflow<const N: usize, const DIM: usize>(v: &VolumeFluxes, c: usize) -> f64 {
    let nm = if N > 0 { N } else { v.n };
    let dim = if DIM > 0 { DIM } else { v.dim };
    let mut outflow = 0.0;
    for m in 0..nm {
        let th = v.theta[m];
        for d in 0..dim {
            let s = v.stride[d];
            let f_lo = v.face[m][d][c] * v.courant[d];
            let f_hi = v.face[m][d][c + s] * v.courant[d];
            outflow += upwind(f_hi, th, c, c + s) - upwind(f_lo, th, c - s, c);
        }
    }
    outflow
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
