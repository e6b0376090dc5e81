//! Step 12: advection of each fluid's mass, momentum, energy and volume (specific volume)
//! with the exchanged face velocities, then conserved → primitive and the ghost-cell BCs.
//!
//! Flux form on face-normal slabs: a face with Courant number f = u_f Δt/Δx moves the slab
//! of depth |f|Δx out of its donor cell (the upwind one). Per interior cell
//! Q^{n+1} = Q_L + Σ_d (F_{d−½} − F_{d+½}); both cells of a face use the same flux value
//! (computed once: x fluxes roll along the row, y/z fluxes are kept in a buffer for the next
//! row/plane, and recomputed with the same arithmetic where a parallel piece starts), so the
//! update telescopes exactly (mass, momentum and thermal energy M c_v T are moved, never
//! created, by this step).
//!
//! * First order: donor-cell values, F_M = f M_D, F_q = f M_D q_D.
//! * Second order (VanderHeyden–Kashiwa type, "compatible fluxes"): mass first, with the
//!   limited central gradient g_M of M; slab mass M_s = M_D + g_M s, s = ±(1 − |f|)/2 the
//!   slab centroid in cell widths; then each specific quantity q ∈ {u, T, v} with its limited
//!   gradient g_q: F_q = f (M_s q_D + M_D g_q s). The limiter (Barth–Jespersen form, axis by
//!   axis, equivalent to the monotonised-central limiter in 1D) keeps the face
//!   extrapolations, including the M_D/M_face weight the compatible flux puts on g_q, within
//!   the range of the cell and its two neighbours along the axis.
//!
//! One material: the donor's mass in a flux is taken at its density half-way through the
//! Lagrangian phase, M_D/(1 + ½ Σ_d f_d,D), with Σ_d f_d,D = Δt Σ_d (u_d+ − u_d−)/Δx_d the
//! donor's relative volume change over the step (the slab of gas that crosses a face is
//! the donor's gas while it expands or is compressed, not at its start-of-step density):
//! the time-centred mass flux ρ^{n+½} u_f, ρ^{n+½} = ρ^n/(1 + ½Δt ∇·u). With ρ^n, a
//! strong rarefaction moved the volume of its gas at the old density while step 8 did the
//! work of the smaller Lagrangian expansion, so its gas came out too hot: LeBlanc's
//! rarefied gas pushed the contact and the shock ahead (the shock 1.3 % of its travel at
//! 800 cells with the central face pressure of step 6 alone, 0.7 % with this). Mixtures keep
//! the donor's M (their Lagrangian volume involves every material's θ).
//!
//! Energy: M T and M v are both carried conservatively, so the internal energy
//! M e(ρ, T) = M c_v T + p∞ M v of a stiffened gas (linear in T and v) is too. A single fluid
//! with p∞ ≠ 0 fills its cell, so its state after advection is ρ = M/V, T = T(ρ, e) with
//! e = e(1/v, T) of the advected v, T (the equilibration of the next step takes ρ = M/V).

use super::bc::{StateMut, fill_gradient_ghosts, fill_state_ghosts};
use super::fields::{
    AdvectionScratch, FaceVelocity, HealthFlag, IceConfig, LagrangianCells, Layout, NQ,
};
use super::split::{PerRow, par_rows};
use crate::eos::FluidEos;
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::CellFields;
use mpmice_engine::par::MIN_LEN;
use mpmice_engine::resources::{Boundaries, GridRes, SimClock};
use mpmice_engine::scene::FaceBc;

/// Number of parallel pieces the flux pass is cut into (at least [`MIN_LEN`] cells each):
/// a piece recomputes the lower y (z) face fluxes of its first row (plane) only.
const ADVECTION_PIECES: usize = 32;

/// Cells of a row whose sums the flux pass forms before converting them to primitives.
const TILE: usize = 32;

/// The first `Q` quantities of cell `c`: [M, T, v, k = ½|u|², u_x, u_y, u_z] (the
/// velocity last, so that the carried quantities are a prefix when velocity components along
/// unresolved axes are not carried). k is always the full ½|u|².
#[inline(always)]
fn load<const Q: usize>(lag: &LagrangianCells, c: usize) -> [f64; Q] {
    let u = lag.vel[c];
    let mut p = [0.0; Q];
    p[..VEL].copy_from_slice(&[
        lag.mass[c],
        lag.temp[c],
        lag.sp_vol[c],
        0.5 * u.length_squared(),
    ]);
    let u = u.to_array();
    p[VEL..].copy_from_slice(&u[..Q - VEL]);
    p
}

/// Index of u_x in the packed quantities.
const VEL: usize = 4;

/// Limited slope of a cell (increment per cell width) from its neighbours along the axis.
/// The face extrapolations q_c + g/(2a) (upper face) and q_c − g/(2b) (lower face) must stay
/// within [min, max] of the three cells; `a`, `b` are the inverse weights the compatible flux
/// puts on the slope (M_face/M_c, 1 for the mass itself), passed as `a2` = 2a and `nb2` = −2b.
/// Without division: for g > 0, φg = min(g, 2a(q_max − q_c), 2b(q_c − q_min)), and
/// symmetrically for g < 0.
#[inline(always)]
fn limited(qm: f64, qc: f64, qp: f64, a2: f64, nb2: f64) -> f64 {
    let g = 0.5 * (qp - qm);
    let (dp, dm) = (qp - qc, qm - qc);
    // q_max − q_c ≥ 0 and q_min − q_c ≤ 0
    let up = max(max(dp, dm), 0.0);
    let dn = min(min(dp, dm), 0.0);
    // branch-free: lo ≤ 0 ≤ hi, so clamping g to [lo, hi] picks the bound of its sign
    let hi = min(a2 * up, nb2 * dn);
    let lo = max(a2 * dn, nb2 * up);
    min(max(g, lo), hi)
}

/// [`limited`] with unit weights (the mass): the bounds are ±h, h = 2 min(q_max − q_c,
/// q_c − q_min) (the monotonised-central limiter).
#[inline(always)]
fn limited_unit(qm: f64, qc: f64, qp: f64) -> f64 {
    let g = 0.5 * (qp - qm);
    let (dp, dm) = (qp - qc, qm - qc);
    let h = 2.0 * min(max(max(dp, dm), 0.0), max(-min(dp, dm), 0.0));
    min(max(g, -h), h)
}

/// [`limited`] for the packed quantities at once with the weights of the cell: the same
/// branch-free arithmetic on an even number of lanes, which LLVM vectorises (`minpd`/`maxpd`,
/// two lanes each). The mass slope `gm` is limited on its own first, since the weights
/// depend on it; it is lane 0 of the result for an odd Q (lanes 1..Q are even), while for
/// an even Q lane 0 goes through the lane arithmetic too, with unit weights (2, −2): that
/// is [`limited_unit`] up to the sign of a zero slope, which the flux M_D + g_M s does not
/// see (M_D > 0).
#[inline(always)]
fn limited_all<const Q: usize>(
    qm: &[f64; Q],
    qc: &[f64; Q],
    qp: &[f64; Q],
    a2: f64,
    nb2: f64,
    gm: f64,
) -> [f64; Q] {
    let mut g = [0.0; Q];
    g[0] = gm;
    for q in Q % 2..Q {
        let (a2, nb2) = if q == 0 { (2.0, -2.0) } else { (a2, nb2) };
        g[q] = limited(qm[q], qc[q], qp[q], a2, nb2);
    }
    g
}

/// max by one comparison (a single `maxsd`; `f64::max` adds NaN handling the limiter does
/// not need: a NaN state is caught by the health check after the step either way).
#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// min by one comparison (see [`max`]).
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// Pack the first `Q` primitive quantities of every storage cell (ghosts included) into
/// `prim` (viewed as `[f64; Q]` per cell); returns whether any cell has a velocity
/// component past the packed ones (along an axis the grid does not resolve) that is not
/// zero.
fn pack_primitives<const Q: usize>(
    l: &Layout,
    lag: &LagrangianCells,
    half_step: Option<HalfStep>,
    prim: &mut [f64],
) -> bool {
    let transverse = HealthFlag::default();
    let prim = &mut prim.as_chunks_mut::<Q>().0[..l.len()];
    par_rows(
        prim,
        l.len(),
        l.row(),
        MIN_LEN,
        &|off, out: &mut [[f64; Q]]| {
            let mut any = false;
            for (r, p) in out.iter_mut().enumerate() {
                *p = load::<Q>(lag, off + r);
                if let Some(h) = &half_step {
                    p[0] *= h.density_factor(l, off + r);
                }
                let u = lag.vel[off + r].to_array();
                for x in &u[Q - VEL..] {
                    any |= *x != 0.0;
                }
            }
            if any {
                transverse.raise();
            }
        },
    );
    transverse.take()
}

/// The face velocities and Δt/Δx of a single material, for the donor mass at its density
/// half-way through the Lagrangian phase (see the module doc).
struct HalfStep<'a> {
    fvel: &'a [Vec<f64>; 3],
    courant: [f64; 3],
}

impl HalfStep<'_> {
    /// 1/(1 + ½ Σ_d Δt (u_d+ − u_d−)/Δx_d) of an interior cell `c`; 1 for a ghost (its state
    /// is the boundary's, with no Lagrangian phase).
    #[inline(always)]
    fn density_factor(&self, l: &Layout, c: usize) -> f64 {
        let i = c % l.row();
        let (j, k) = l.row_jk(c - i);
        if !(l.interior_row(j, k) && l.inside(0, i)) {
            return 1.0;
        }
        let mut change = 0.0;
        for d in 0..l.dim {
            change += self.courant[d] * (self.fvel[d][c + l.stride[d]] - self.fvel[d][c]);
        }
        1.0 / (1.0 + 0.5 * change)
    }
}

/// Limited gradients of all quantities on interior cells, all axes in one pass (second
/// order only).
fn gradients<const Q: usize>(l: &Layout, prim: &[[f64; Q]], grad: [&mut [[f64; Q]]; 3]) {
    match l.dim {
        1 => gradients_dim::<Q, 1>(l, prim, grad),
        2 => gradients_dim::<Q, 2>(l, prim, grad),
        _ => gradients_dim::<Q, 3>(l, prim, grad),
    }
}

/// [`gradients`] on a `DIM`-dimensional grid: per row, the cells and their neighbours along
/// each axis as slices of the row's length (no bounds checks in the loop).
fn gradients_dim<const Q: usize, const DIM: usize>(
    l: &Layout,
    prim: &[[f64; Q]],
    grad: [&mut [[f64; Q]]; 3],
) {
    let [g0, g1, g2] = grad;
    par_rows(
        (g0, g1, g2),
        l.len(),
        l.row(),
        MIN_LEN,
        &|off, (o0, o1, o2)| {
            let mut out: [&mut [[f64; Q]]; 3] = [o0, o1, o2];
            let len = out[0].len();
            l.rows(off, len, |start, j, k| {
                if !l.interior_row(j, k) {
                    return;
                }
                let range = l.interior_i();
                let (a, n) = (start + range.start, range.len());
                // tiles of the row: 1/M_c of the tile's cells (the divisions overlap), then
                // the slopes along each axis, with the cells, their neighbours and the
                // slopes as zipped slices (no bounds checks)
                let mut inv_m = [0.0; TILE];
                let mut t0 = 0;
                while t0 < n {
                    let nt = TILE.min(n - t0);
                    let c0 = a + t0;
                    let qc_tile = &prim[c0..c0 + nt];
                    for (inv, qc) in inv_m.iter_mut().zip(qc_tile) {
                        *inv = 1.0 / qc[0];
                    }
                    for (d, o) in out.iter_mut().enumerate().take(DIM) {
                        let s = l.stride[d];
                        let cells = qc_tile.iter().zip(&inv_m[..nt]);
                        let nbrs = prim[c0 - s..c0 - s + nt]
                            .iter()
                            .zip(&prim[c0 + s..c0 + s + nt]);
                        let g = &mut o[c0 - off..c0 - off + nt];
                        for (g, ((qc, &inv_mc), (qm, qp))) in g.iter_mut().zip(cells.zip(nbrs)) {
                            let gm = limited_unit(qm[0], qc[0], qp[0]);
                            // M_face/M_c on the upper and lower faces
                            let a = 1.0 + 0.5 * gm * inv_mc;
                            let b = 1.0 - 0.5 * gm * inv_mc;
                            *g = limited_all::<Q>(qm, qc, qp, 2.0 * a, -(2.0 * b), gm);
                        }
                    }
                    t0 += nt;
                }
            });
        },
    );
}

/// Fluxes (mass, then mass-weighted q for q = 1..Q) through the face from `lo` to `hi`.
/// `SECOND`: second order, with the limited gradients `grad` of the axis (first order
/// reads none).
#[inline(always)]
fn face_flux<const Q: usize, const SECOND: bool>(
    prim: &[[f64; Q]],
    grad: &[[f64; Q]],
    f: f64,
    lo: usize,
    hi: usize,
) -> [f64; Q] {
    let (donor, s) = if f >= 0.0 {
        (lo, 0.5 * (1.0 - f))
    } else {
        (hi, -0.5 * (1.0 + f))
    };
    let q = prim[donor];
    let g = if SECOND { grad[donor] } else { [0.0; Q] };
    let md = q[0];
    let ms = md + g[0] * s;
    let mut out = [0.0; Q];
    // F_q = f (M_s q_D + M_D g_q s) with the two weights formed once per face
    let (w_q, w_g) = (f * ms, f * md * s);
    out[0] = w_q;
    for k in 1..Q {
        out[k] = w_q * q[k] + w_g * g[k];
    }
    out
}

/// Step 12 for every fluid material.
pub fn advect_fluids(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    bcs: Res<Boundaries>,
    flag: Res<HealthFlag>,
    mut q: Query<(
        &FluidEos,
        &FaceVelocity,
        &mut LagrangianCells,
        &mut CellFields,
        &mut AdvectionScratch,
    )>,
) {
    let flag = &*flag;
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let courant = [0, 1, 2].map(|d| dt / l.dx[d]);
    for (eos, fv, mut lag, mut cf, mut scratch) in q.iter_mut() {
        let inv_cv = 1.0 / eos.cv();
        {
            let LagrangianCells {
                mass,
                vel,
                temp,
                sp_vol,
            } = &mut *lag;
            fill_state_ghosts(
                &l,
                &bcs.0,
                eos,
                cfg.gravity,
                StateMut {
                    mass,
                    vel,
                    temp,
                    sp_vol,
                    vol_frac: &cf.vol_frac,
                },
            );
        }
        let second = cfg.order == 2 && !scratch.grad[0].is_empty();
        let scratch = &mut *scratch;
        let ctx = MaterialPass {
            l: &l,
            bcs: &bcs.0,
            courant,
            inv_cv,
            density_energy: (cfg.n_mat == 1 && eos.p_inf() != 0.0).then_some((eos, l.vol)),
            flag,
            fvel: &fv.vel,
        };
        // 4 + D quantities: velocity components along unresolved axes that are zero in every
        // cell (the usual 1D/2D case) are neither packed nor advected and stay exactly zero;
        // if one is not zero anywhere (detected while packing), all 7 are carried
        let half = || {
            (cfg.n_mat == 1).then_some(HalfStep {
                fvel: &fv.vel,
                courant,
            })
        };
        let prim = &mut scratch.prim;
        let carried = match l.dim {
            1 if !pack_primitives::<{ VEL + 1 }>(&l, &lag, half(), prim) => VEL + 1,
            2 if !pack_primitives::<{ VEL + 2 }>(&l, &lag, half(), prim) => VEL + 2,
            _ => {
                pack_primitives::<NQ>(&l, &lag, half(), prim);
                NQ
            }
        };
        match (carried, second) {
            (5, true) => advect_material::<5, true>(&ctx, scratch, &lag.mass, &mut cf),
            (6, true) => advect_material::<6, true>(&ctx, scratch, &lag.mass, &mut cf),
            (_, true) => advect_material::<NQ, true>(&ctx, scratch, &lag.mass, &mut cf),
            (5, false) => advect_material::<5, false>(&ctx, scratch, &lag.mass, &mut cf),
            (6, false) => advect_material::<6, false>(&ctx, scratch, &lag.mass, &mut cf),
            (_, false) => advect_material::<NQ, false>(&ctx, scratch, &lag.mass, &mut cf),
        }
        fill_state_ghosts(&l, &bcs.0, eos, cfg.gravity, StateMut::of(&mut cf));
        // the tick the writes above gave the cell fields (this system's run)
        scratch.speed_tick = Some(cf.last_changed());
    }
}

/// What the advection of one material reads besides its packed quantities.
struct MaterialPass<'a> {
    l: &'a Layout,
    bcs: &'a [FaceBc; 6],
    /// Δt/Δx per axis.
    courant: [f64; 3],
    inv_cv: f64,
    /// A single fluid whose internal energy depends on density (e = e(ρ, T), p∞ ≠ 0), with
    /// the cell volume: its state after advection is (ρ = M/V, T(ρ, e)) (see
    /// [`advect_fluids`]); `None` keeps T as advected.
    density_energy: Option<(&'a FluidEos, f64)>,
    flag: &'a HealthFlag,
    /// Face velocities per axis.
    fvel: &'a [Vec<f64>; 3],
}

/// Step 12 for one material with the first `Q` quantities packed in `scratch.prim` (the
/// others are velocity components along unresolved axes, zero in every cell: no flux moves
/// them, and they are set to zero).
fn advect_material<const Q: usize, const SECOND: bool>(
    ctx: &MaterialPass,
    scratch: &mut AdvectionScratch,
    own_mass: &[f64],
    cf: &mut CellFields,
) where
    [f64; Q]: Default,
{
    let MaterialPass {
        l,
        bcs,
        courant,
        inv_cv,
        density_energy,
        flag,
        fvel,
    } = *ctx;
    let n_cells = l.len();
    let AdvectionScratch {
        grad,
        flux_up,
        prim,
        row_speed,
        ..
    } = scratch;
    let prim = &prim.as_chunks::<Q>().0[..n_cells];
    // the packed arrays of an axis (empty if the axis has none)
    fn view<const Q: usize>(a: &mut [f64], n: usize) -> &mut [[f64; Q]] {
        let v = a.as_chunks_mut::<Q>().0;
        let n = n.min(v.len());
        &mut v[..n]
    }
    let [g0, g1, g2] = grad;
    let mut grad = [view::<Q>(g0, n_cells), view(g1, n_cells), view(g2, n_cells)];
    if SECOND {
        let [a, b, c] = &mut grad;
        gradients::<Q>(l, prim, [&mut **a, &mut **b, &mut **c]);
        for g in grad.iter_mut().take(l.dim) {
            fill_gradient_ghosts(l, bcs, g);
        }
    }
    let grad: [&[[f64; Q]]; 3] = grad.map(|g| -> &[[f64; Q]] { g });
    let [_, flux_1, flux_2] = flux_up;
    let (flux_1, flux_2) = (view::<Q>(flux_1, n_cells), view::<Q>(flux_2, n_cells));
    // pieces of many rows, so that most y (z) face fluxes are reused from the previous
    // row (plane) of the same piece rather than computed again where a piece starts
    let band = (l.len() / ADVECTION_PIECES).max(MIN_LEN);
    {
        let CellFields {
            mass,
            vel,
            temp,
            sp_vol,
            sound_speed,
            ..
        } = cf;
        let sound_speed = &sound_speed[..];
        par_rows(
            (
                &mut mass[..],
                &mut vel[..],
                &mut temp[..],
                &mut sp_vol[..],
                flux_1,
                flux_2,
                PerRow {
                    rows: &mut row_speed[..],
                    row: l.row(),
                },
            ),
            l.len(),
            l.row(),
            band,
            &|off, (mo, uo, to, vo, f1, f2, speeds)| {
                let mut flux_up: [&mut [[f64; Q]]; 2] = [f1, f2];
                // Σ of the cell and its fluxes, and the outflow Courant number, per tile cell
                let mut sums = [[0.0; Q]; TILE];
                let mut outflow = [0.0; TILE];
                l.rows(off, mo.len(), |start, j, k| {
                    if !l.interior_row(j, k) {
                        return;
                    }
                    // the lower-face fluxes along y (z) of this row were stored by the
                    // previous row (plane) if that one is interior and in this piece
                    let jk = [j, k];
                    let reuse = [1, 2].map(|d| {
                        d < l.dim
                            && !flux_up[d - 1].is_empty()
                            && start >= off + l.stride[d]
                            && l.inside(d, jk[d - 1] - 1)
                    });
                    let range = l.interior_i();
                    // the row's largest c + |u_d| per axis (NaN skipped, as by the time step)
                    let mut w = [0.0f64; 3];
                    // x fluxes: the upper face of one cell is the lower face of the next
                    let first = start + range.start;
                    // Courant number of the lower x face
                    let mut cx_lo = fvel[0][first] * courant[0];
                    let mut f_x_lo = face_flux::<Q, SECOND>(prim, grad[0], cx_lo, first - 1, first);
                    // tiles of the row: the fluxes and sums of a tile first, then the
                    // conversions to primitives, whose divisions then overlap
                    let mut t0 = range.start;
                    while t0 < range.end {
                        let n = TILE.min(range.end - t0);
                        let base = start + t0;
                        for i in 0..n {
                            let c = base + i;
                            let r = c - off;
                            let qc = prim[c];
                            // the cell's own M (the packed one may be its half-step value)
                            let m_c = own_mass[c];
                            let mut acc = [0.0; Q];
                            acc[0] = m_c;
                            for q in 1..Q {
                                acc[q] = m_c * qc[q];
                            }
                            let cx_hi = fvel[0][c + 1] * courant[0];
                            let f_x_hi = face_flux::<Q, SECOND>(prim, grad[0], cx_hi, c, c + 1);
                            // outflow Courant number of the cell (the health check's CFL test)
                            let mut out_c = max(cx_hi, 0.0) - min(cx_lo, 0.0);
                            cx_lo = cx_hi;
                            for q in 0..Q {
                                acc[q] += f_x_lo[q] - f_x_hi[q];
                            }
                            f_x_lo = f_x_hi;
                            for d in 1..l.dim {
                                let s = l.stride[d];
                                let buf = &mut *flux_up[d - 1];
                                let (c_lo, c_hi) =
                                    (fvel[d][c] * courant[d], fvel[d][c + s] * courant[d]);
                                out_c += max(c_hi, 0.0) - min(c_lo, 0.0);
                                let f_lo = if reuse[d - 1] {
                                    buf[r - s]
                                } else {
                                    face_flux::<Q, SECOND>(prim, grad[d], c_lo, c - s, c)
                                };
                                let f_hi = face_flux::<Q, SECOND>(prim, grad[d], c_hi, c, c + s);
                                if !buf.is_empty() {
                                    buf[r] = f_hi;
                                }
                                for q in 0..Q {
                                    acc[q] += f_lo[q] - f_hi[q];
                                }
                            }
                            (sums[i], outflow[i]) = (acc, out_c);
                        }
                        let mut ok_all = true;
                        let r0 = base - off;
                        let tile = sums[..n].iter().zip(&outflow[..n]);
                        let outs = mo[r0..r0 + n]
                            .iter_mut()
                            .zip(&mut uo[r0..r0 + n])
                            .zip(&mut to[r0..r0 + n])
                            .zip(&mut vo[r0..r0 + n])
                            .zip(&sound_speed[base..base + n]);
                        for ((acc, &out_c), ((((mo, uo), to), vo), &cs)) in tile.zip(outs) {
                            let m = acc[0];
                            let inv = 1.0 / m;
                            // components not carried are set to exactly zero
                            let mut mom = [0.0; 3];
                            mom[..Q - VEL].copy_from_slice(&acc[VEL..Q]);
                            let u = DVec3::from_array(mom) * inv;
                            let u2 = u.length_squared();
                            // Kinetic energy the momentum remap dissipates, returned as heat:
                            // ΔK = (advected M·½|u|²) − ½ M_new |u_new|² (≥ 0 for donor cell).
                            let dissipated = acc[3] - 0.5 * m * u2;
                            let mut t = (acc[1] + dissipated * inv_cv) * inv;
                            let mut v = acc[2] * inv;
                            if let Some((eos, vol)) = density_energy {
                                // e = e(1/v, T) is what M T and M v carried; the cell's
                                // one fluid fills it: ρ = M/V, T = T(ρ, e)
                                let e = eos.internal_energy(1.0 / v, t);
                                v = vol * inv;
                                t = eos.temperature(m / vol, e);
                            }
                            (*mo, *uo, *to, *vo) = (m, u, t, v);
                            for d in 0..3 {
                                let x = cs + u[d].abs();
                                if x > w[d] {
                                    w[d] = x;
                                }
                            }
                            // the health check scans only if something looks wrong (|u|² is
                            // not finite if u is not, or if it overflows: then it scans too)
                            let ok = (m > 0.0)
                                & (t > 0.0)
                                & (t < f64::INFINITY)
                                & (u2 < f64::INFINITY)
                                & (out_c <= 1.0);
                            ok_all &= ok;
                        }
                        if !ok_all {
                            flag.raise();
                        }
                        t0 += n;
                    }
                    speeds.rows[(start - off) / l.row()] = w;
                });
            },
        );
    }
}
