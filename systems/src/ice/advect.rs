//! Step 12: advection of each fluid's mass, momentum, energy and volume (specific volume)
//! with the exchanged face velocities, then conserved → primitive and the ghost-cell BCs.
//!
//! Flux form on face-normal slabs: a face with Courant number f = u_f Δt/Δx moves the slab
//! of depth |f|Δx out of its donor cell (the upwind one). Per interior cell
//! Q^{n+1} = Q_L + Σ_d (F_{d−½} − F_{d+½}); both cells of a face evaluate the same flux
//! with the same arithmetic, so the update telescopes exactly (mass, momentum and thermal
//! energy M c_v T are moved, never created, by this step).
//!
//! * First order: donor-cell values, F_M = f M_D, F_q = f M_D q_D.
//! * Second order (VanderHeyden–Kashiwa type, "compatible fluxes"): mass first, with the
//!   limited central gradient g_M of M; slab mass M_s = M_D + g_M s, s = ±(1 − |f|)/2 the
//!   slab centroid in cell widths; then each specific quantity q ∈ {u, T, v} with its limited
//!   gradient g_q: F_q = f (M_s q_D + M_D g_q s). The limiter (Barth–Jespersen form, axis by
//!   axis, equivalent to the monotonised-central limiter in 1D) keeps the face
//!   extrapolations, including the M_D/M_face weight the compatible flux puts on g_q, within
//!   the range of the cell and its two neighbours along the axis.

use super::bc::{StateMut, fill_gradient_ghosts, fill_state_ghosts};
use super::eos::FluidEos;
use super::fields::{AdvectionScratch, FaceVelocity, IceConfig, LagrangianCells, Layout, NQ};
use super::split::par_rows;
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::CellFields;
use mpmice_engine::par::MIN_LEN;
use mpmice_engine::resources::{Boundaries, GridRes, SimClock};

const TINY: f64 = 1e-100;

/// Quantity `q` of cell `c`: 0 mass, 1–3 velocity, 4 temperature, 5 specific volume.
#[inline]
fn value(lag: &LagrangianCells, q: usize, c: usize) -> f64 {
    match q {
        0 => lag.mass[c],
        1 => lag.vel[c].x,
        2 => lag.vel[c].y,
        3 => lag.vel[c].z,
        4 => lag.temp[c],
        _ => lag.sp_vol[c],
    }
}

/// Limited slope of a cell (increments per cell width) given the neighbours along the axis
/// and the weights (w₋, w₊) by which the face extrapolations q ∓ w₋ g/2, q ± w₊ g/2 are scaled.
#[inline]
fn limited(qm: f64, qc: f64, qp: f64, wm: f64, wp: f64) -> f64 {
    let g = 0.5 * (qp - qm);
    if g == 0.0 {
        return 0.0;
    }
    let (qmax, qmin) = (qc.max(qm).max(qp), qc.min(qm).min(qp));
    let (inc_p, inc_m) = (0.5 * wp * g, -0.5 * wm * g);
    let (hi, lo) = (inc_p.max(inc_m), inc_p.min(inc_m));
    let mut phi: f64 = 1.0;
    if hi > 0.0 {
        phi = phi.min((qmax - qc) / (hi + TINY));
    }
    if lo < 0.0 {
        phi = phi.min((qmin - qc) / (lo - TINY));
    }
    phi.clamp(0.0, 1.0) * g
}

/// Limited gradients of all quantities on interior cells (second order only).
fn gradients(l: &Layout, lag: &LagrangianCells, scratch: &mut AdvectionScratch) {
    for d in 0..l.dim {
        let s = l.stride[d];
        let [g0, g1, g2, g3, g4, g5] = &mut scratch.grad[d];
        let bundle = (
            &mut g0[..],
            &mut g1[..],
            &mut g2[..],
            &mut g3[..],
            &mut g4[..],
            &mut g5[..],
        );
        par_rows(bundle, l.len(), l.row(), MIN_LEN, &|off,
                                                      (
            a0,
            a1,
            a2,
            a3,
            a4,
            a5,
        )| {
            let mut out: [&mut [f64]; NQ] = [a0, a1, a2, a3, a4, a5];
            let len = out[0].len();
            l.rows(off, len, |start, j, k| {
                if !l.interior_row(j, k) {
                    return;
                }
                for i in l.interior_i() {
                    let c = start + i;
                    let r = c - off;
                    let (mm, mc, mp) = (lag.mass[c - s], lag.mass[c], lag.mass[c + s]);
                    let gm = limited(mm, mc, mp, 1.0, 1.0);
                    out[0][r] = gm;
                    let wp = mc / (mc + 0.5 * gm);
                    let wm = mc / (mc - 0.5 * gm);
                    for (q, o) in out.iter_mut().enumerate().skip(1) {
                        o[r] = limited(
                            value(lag, q, c - s),
                            value(lag, q, c),
                            value(lag, q, c + s),
                            wm,
                            wp,
                        );
                    }
                }
            });
        });
    }
}

/// Fluxes (mass, then mass-weighted q for q = 1..NQ) through the face from `lo` to `hi`.
#[inline]
fn face_flux(
    lag: &LagrangianCells,
    grad: Option<&[Vec<f64>; NQ]>,
    f: f64,
    lo: usize,
    hi: usize,
) -> [f64; NQ] {
    let (donor, s) = if f >= 0.0 {
        (lo, 0.5 * (1.0 - f))
    } else {
        (hi, -0.5 * (1.0 + f))
    };
    let md = lag.mass[donor];
    let mut out = [0.0; NQ];
    match grad {
        None => {
            out[0] = f * md;
            for (q, o) in out.iter_mut().enumerate().skip(1) {
                *o = f * md * value(lag, q, donor);
            }
        }
        Some(g) => {
            let ms = md + g[0][donor] * s;
            out[0] = f * ms;
            for (q, o) in out.iter_mut().enumerate().skip(1) {
                *o = f * (ms * value(lag, q, donor) + md * g[q][donor] * s);
            }
        }
    }
    out
}

/// Step 12 for every fluid material.
pub fn advect_fluids(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    bcs: Res<Boundaries>,
    mut q: Query<(
        &FluidEos,
        &FaceVelocity,
        &mut LagrangianCells,
        &mut CellFields,
        Option<&mut AdvectionScratch>,
    )>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let courant = [0, 1, 2].map(|d| dt / l.dx[d]);
    for (eos, fv, mut lag, mut cf, mut scratch) in q.iter_mut() {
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
                },
            );
        }
        if let Some(sc) = scratch.as_deref_mut() {
            gradients(&l, &lag, sc);
            for d in 0..l.dim {
                for g in sc.grad[d].iter_mut() {
                    fill_gradient_ghosts(&l, &bcs.0, g);
                }
            }
        }
        let grad: [Option<&[Vec<f64>; NQ]>; 3] = match scratch.as_deref() {
            Some(sc) => [0, 1, 2].map(|d| Some(&sc.grad[d])),
            None => [None; 3],
        };
        let lag = &*lag;
        let fvel = &fv.vel;
        {
            let CellFields {
                mass,
                vel,
                temp,
                sp_vol,
                ..
            } = &mut *cf;
            par_rows(
                (&mut mass[..], &mut vel[..], &mut temp[..], &mut sp_vol[..]),
                l.len(),
                l.row(),
                MIN_LEN / 2,
                &|off, (mo, uo, to, vo)| {
                    l.rows(off, mo.len(), |start, j, k| {
                        if !l.interior_row(j, k) {
                            return;
                        }
                        for i in l.interior_i() {
                            let c = start + i;
                            let r = c - off;
                            let mut acc = [0.0; NQ];
                            acc[0] = lag.mass[c];
                            for (qi, a) in acc.iter_mut().enumerate().skip(1) {
                                *a = lag.mass[c] * value(lag, qi, c);
                            }
                            for d in 0..l.dim {
                                let s = l.stride[d];
                                let f_lo =
                                    face_flux(lag, grad[d], fvel[d][c] * courant[d], c - s, c);
                                let f_hi =
                                    face_flux(lag, grad[d], fvel[d][c + s] * courant[d], c, c + s);
                                for qi in 0..NQ {
                                    acc[qi] += f_lo[qi] - f_hi[qi];
                                }
                            }
                            let m = acc[0];
                            mo[r] = m;
                            uo[r] = DVec3::new(acc[1], acc[2], acc[3]) / m;
                            to[r] = acc[4] / m;
                            vo[r] = acc[5] / m;
                        }
                    });
                },
            );
        }
        let CellFields {
            mass,
            vel,
            temp,
            sp_vol,
            ..
        } = &mut *cf;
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
            },
        );
    }
}
