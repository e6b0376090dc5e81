//! Steps 7–11 of the fluid: viscous stress (step 7/8, only with `viscosity`), momentum and
//! energy sources with the Lagrangian values (steps 8 and 9, one pass), the cell-centred
//! exchange (step 10, only N > 1 with an exchange effect) and the Lagrangian specific volume
//! (step 11).
//!
//! * Step 8: S = Δt[−θ Σ_d (P_f,d+ − P_f,d−) A_d e_d + M g + F_visc]; the energy source is the
//!   material's share f_θ = θκ/Σθκ of the flux-form pressure work W = −Δt Σ_faces ±P_f U_f A
//!   ([`pressure_work`]) less the kinetic energy its pressure force added, Q = f_θ W −
//!   ½(u⁰ + u¹)·F_p Δt. This replaces the paper's p dV form Q = V θκ P ΔP, which is
//!   not conservative: with it Sod's star state kept a bias that did not shrink with
//!   resolution (L1(ρ) order 0.66); with the flux form the order is 0.84. For a single
//!   material at rest or in uniform flow both forms give Q = 0.
//! * Step 9: M_L = M, u_L = u + S/M, T_L = T + Q/(M c_v).
//! * Step 10: (I + B)Δu = b per cell with β_rs = Δt v_r θ_s K_rs (and heat with H_rs/c_v,r);
//!   Ṫ = (T_L − T^n)/Δt.
//! * Step 11: (Mv)_L = M v − θκVΔP + Δt V (θαṪ − f_θ Σ_n θ_n α_n Ṫ_n), f_θ = θκ/Σθκ.

use super::eos::{MAX_MATERIALS, MaterialEos};
use super::exchange::{exchange_scalar, exchange_vec3, frictional_heating};
use super::fields::{
    FaceVelocity, HealthFlag, IceConfig, IceWork, LagrangianCells, Layout, ViscousSource,
};
use super::split::{PerMat, by_index, par_rows};
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::par::MIN_LEN;
use mpmice_engine::resources::{GridRes, RunStatus, SimClock};
use mpmice_engine::schedule::Step;
use rayon::prelude::*;

/// Viscous force of a Newtonian fluid in the incompressible form θ μ ∇²u V (central
/// differences over the ghost-filled velocity), per material with μ > 0.
pub fn viscous_stress(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    mut q: Query<(&Material, &CellFields, &mut ViscousSource)>,
) {
    let l = Layout::new(&grid.0);
    for (mat, cf, mut vs) in q.iter_mut() {
        let mu = cfg.viscosity[mat.index];
        let (vel, th) = (&cf.vel, &cf.vol_frac);
        vs.force
            .par_chunks_mut(l.row())
            .enumerate()
            .for_each(|(row, out)| {
                let start = row * l.row();
                let (j, k) = l.row_jk(start);
                if !l.interior_row(j, k) || mu == 0.0 {
                    return;
                }
                for i in l.interior_i() {
                    let c = start + i;
                    let mut lap = DVec3::ZERO;
                    for d in 0..l.dim {
                        let s = l.stride[d];
                        lap += (vel[c + s] - 2.0 * vel[c] + vel[c - s]) / (l.dx[d] * l.dx[d]);
                    }
                    out[i] = th[c] * mu * l.vol * lap;
                }
            });
    }
}

/// Step 8, energy: the work the face pressures do on the mixture's volume flux through the
/// faces of each interior cell, W_c = −Δt Σ_faces ±P_f U_f A with U_f = Σ_m θ_m,up u_m,f (θ
/// upwind, as in step 5). It is a flux form: summed over cells it telescopes, so the total
/// (internal + kinetic) energy changes only through the domain boundary.
pub fn pressure_work(
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    mut work: ResMut<IceWork>,
    q: Query<(&CellFields, &FaceVelocity)>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let area = [0, 1, 2].map(|d| l.vol / l.dx[d]);
    let mats: Vec<(&[f64], &[Vec<f64>; 3])> = q
        .iter()
        .map(|(cf, fv)| (&cf.vol_frac[..], &fv.vel))
        .collect();
    let IceWork {
        press_face,
        press_work,
        ..
    } = &mut *work;
    let pf = &*press_face;
    let mats = &mats;
    par_rows(
        &mut press_work[..],
        l.len(),
        l.row(),
        MIN_LEN,
        &|off, w: &mut [f64]| {
            l.rows(off, w.len(), |start, j, k| {
                if !l.interior_row(j, k) {
                    return;
                }
                for i in l.interior_i() {
                    let c = start + i;
                    let mut acc = 0.0;
                    for d in 0..l.dim {
                        let s = l.stride[d];
                        let (mut u_hi, mut u_lo) = (0.0, 0.0);
                        for (th, uf) in mats.iter() {
                            let (a, b) = (uf[d][c + s], uf[d][c]);
                            u_hi += a * if a >= 0.0 { th[c] } else { th[c + s] };
                            u_lo += b * if b >= 0.0 { th[c - s] } else { th[c] };
                        }
                        acc -= area[d] * (pf[d][c + s] * u_hi - pf[d][c] * u_lo);
                    }
                    w[c - off] = dt * acc;
                }
            });
        },
    );
}

/// Steps 8 and 9 in one pass over the interior cells of each material.
#[allow(clippy::too_many_arguments)]
pub fn sources_and_lagrangian_values(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    work: Res<IceWork>,
    mut q: Query<(
        &Material,
        &CellFields,
        &mut LagrangianCells,
        Option<&ViscousSource>,
    )>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let (pf, press_work, sum_kappa) = (&work.press_face, &work.press_work, &work.sum_kappa);
    let area = [0, 1, 2].map(|d| l.vol / l.dx[d]);
    for (mat, cf, mut lag, visc) in q.iter_mut() {
        let cv = cfg.cv[mat.index];
        let grav = cfg.gravity;
        let visc = visc.map(|v| &v.force[..]);
        let LagrangianCells {
            mass: ml,
            vel: ul,
            temp: tl,
            ..
        } = &mut *lag;
        par_rows(
            (&mut ml[..], &mut ul[..], &mut tl[..]),
            l.len(),
            l.row(),
            MIN_LEN,
            &|off, (ml, ul, tl)| {
                l.rows(off, ml.len(), |start, j, k| {
                    if !l.interior_row(j, k) {
                        return;
                    }
                    for i in l.interior_i() {
                        let c = start + i;
                        let r = c - off;
                        let (m, th) = (cf.mass[c], cf.vol_frac[c]);
                        let mut press_force = DVec3::ZERO;
                        for d in 0..l.dim {
                            press_force[d] -= th * (pf[d][c + l.stride[d]] - pf[d][c]) * area[d];
                        }
                        let mut force = m * grav + press_force;
                        if let Some(v) = visc {
                            force += v[c];
                        }
                        let (u0, u1) = (cf.vel[c], cf.vel[c] + force * (dt / m));
                        // The material's share f_θ = θκ/Σθκ of the pressure work, less the
                        // kinetic energy the pressure force gave it (½(u⁰ + u¹)·F_p Δt):
                        // internal + kinetic energy then move only through faces.
                        let f_theta = th * cf.kappa[c] / sum_kappa[c];
                        let q_work =
                            f_theta * press_work[c] - 0.5 * (u0 + u1).dot(press_force) * dt;
                        ml[r] = m;
                        ul[r] = u1;
                        tl[r] = cf.temp[c] + q_work / (m * cv);
                    }
                });
            },
        );
    }
}

/// Step 10: cell-centred momentum and/or heat exchange on interior cells.
pub fn cell_exchange(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    mut q: Query<(&Material, (&CellFields, &mut LagrangianCells))>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let n = cfg.n_mat;
    let (k_mom, k_heat) = (&cfg.k_mom[..], &cfg.k_heat[..]);
    let cv = &cfg.cv[..];
    let mut scale = [0.0; MAX_MATERIALS];
    for m in 0..n {
        scale[m] = 1.0 / cfg.cv[m];
    }
    let mut items = by_index(q.iter_mut());
    let mut sv: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut th: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut out = PerMat::new();
    for (m, slot) in items.iter_mut().enumerate() {
        let Some((cf, lag)) = slot else { continue };
        sv[m] = &cf.sp_vol;
        th[m] = &cf.vol_frac;
        let LagrangianCells { vel, temp, .. } = &mut **lag;
        out.0[m] = Some((&mut vel[..], &mut temp[..]));
    }
    par_rows(out, l.len(), l.row(), MIN_LEN / 4, &|off,
                                                   mut o: PerMat<(
        &mut [DVec3],
        &mut [f64],
    )>| {
        let len = o.get(0).0.len();
        l.rows(off, len, |start, j, k| {
            if !l.interior_row(j, k) {
                return;
            }
            for i in l.interior_i() {
                let c = start + i;
                let r = c - off;
                let mut u = [DVec3::ZERO; MAX_MATERIALS];
                let mut t = [0.0; MAX_MATERIALS];
                let mut v = [0.0; MAX_MATERIALS];
                let mut f = [0.0; MAX_MATERIALS];
                for m in 0..n {
                    let x = o.get(m);
                    u[m] = x.0[r];
                    t[m] = x.1[r];
                    v[m] = sv[m][c];
                    f[m] = th[m][c];
                }
                if !k_mom.is_empty() {
                    let u_old = u;
                    exchange_vec3(n, k_mom, &v[..n], &f[..n], dt, &mut u[..n]);
                    frictional_heating(n, &v, &f, cv, &u_old, &u, &mut t);
                }
                if !k_heat.is_empty() {
                    exchange_scalar(n, k_heat, &v[..n], &f[..n], &scale[..n], dt, &mut t[..n]);
                }
                for m in 0..n {
                    let x = o.get(m);
                    x.0[r] = u[m];
                    x.1[r] = t[m];
                }
            }
        });
    });
}

/// Step 11 on interior cells; a non-positive (Mv)_L fails the run.
#[allow(clippy::too_many_arguments)]
pub fn lagrangian_specific_volume(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    shared: Res<SharedCells>,
    work: Res<IceWork>,
    mut status: ResMut<RunStatus>,
    mut q: Query<(&Material, (&CellFields, &mut LagrangianCells))>,
) {
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let n = cfg.n_mat;
    let eos = &cfg.eos;
    let bad = HealthFlag::default();
    let bad = &bad;
    let del_press = &shared.del_press;
    let sum_kappa = &work.sum_kappa;
    let mut items = by_index(q.iter_mut());
    let mut cfs: [Option<&CellFields>; MAX_MATERIALS] = [None; MAX_MATERIALS];
    let mut tl: [&[f64]; MAX_MATERIALS] = [&[]; MAX_MATERIALS];
    let mut out = PerMat::new();
    for (m, slot) in items.iter_mut().enumerate() {
        let Some((cf, lag)) = slot else { continue };
        cfs[m] = Some(*cf);
        let LagrangianCells { temp, sp_vol, .. } = &mut **lag;
        tl[m] = temp;
        out.0[m] = Some(&mut sp_vol[..]);
    }
    let vol = l.vol;
    par_rows(out, l.len(), l.row(), MIN_LEN / 2, &|off,
                                                   mut o: PerMat<
        &mut [f64],
    >| {
        let len = o.get(0).len();
        l.rows(off, len, |start, j, k| {
            if !l.interior_row(j, k) {
                return;
            }
            for i in l.interior_i() {
                let c = start + i;
                let r = c - off;
                // Σ_n θ_n α_n Ṫ_n (fluids; solids have α = 0)
                let mut th_al_td = [0.0; MAX_MATERIALS];
                let mut sum = 0.0;
                if n > 1 {
                    for m in 0..n {
                        let cf = cfs[m].unwrap();
                        if let MaterialEos::Fluid(f) = &eos[m] {
                            let tdot = (tl[m][c] - cf.temp[c]) / dt;
                            th_al_td[m] = cf.vol_frac[c]
                                * f.thermal_expansivity(cf.rho_micro[c], cf.temp[c])
                                * tdot;
                            sum += th_al_td[m];
                        }
                    }
                }
                for m in 0..n {
                    let cf = cfs[m].unwrap();
                    let th_k = cf.vol_frac[c] * cf.kappa[c];
                    let mut mv = cf.mass[c] * cf.sp_vol[c] - th_k * vol * del_press[c];
                    if n > 1 {
                        mv += dt * vol * (th_al_td[m] - th_k / sum_kappa[c] * sum);
                    }
                    let v = mv / cf.mass[c];
                    if !(v > 0.0) {
                        bad.raise();
                    }
                    o.get(m)[r] = v;
                }
            }
        });
    });
    if !bad.take() {
        return;
    }
    for (m, slot) in items.iter().enumerate() {
        let Some((_, lag)) = slot else { continue };
        if let Some(c) = grid.0.interior_cells().find(|&c| !(lag.sp_vol[c] > 0.0)) {
            status.fail(
                &clock,
                Step::SpecificVolume.label(),
                format!(
                    "material {m}: Lagrangian specific volume {:e} m³/kg in cell {:?}",
                    lag.sp_vol[c],
                    grid.0.cell_ijk(c)
                ),
            );
        }
    }
}
