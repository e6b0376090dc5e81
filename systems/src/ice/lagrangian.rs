//! Steps 7–11 of the fluid: viscous stress (step 7/8, only with `viscosity`), then in one
//! pass over the cells ([`sources_exchange_and_specific_volume`]) the momentum and energy
//! sources (step 8), the Lagrangian values (step 9), the cell-centred exchange (step 10,
//! only N > 1 with an exchange effect) and the Lagrangian specific volume (step 11).
//!
//! * Step 8: S = Δt[−θ Σ_d (P_f,d+ − P_f,d−) A_d e_d + M g + F_visc]; the energy source is the
//!   material's share f_θ = θκ/Σθκ of the flux-form pressure work W = −Δt Σ_faces ±P_f U_f A
//!   less the kinetic energy its pressure force added, Q = f_θ W −
//!   ½(u⁰ + u¹)·F_p Δt. This replaces the paper's p dV form Q = V θκ P ΔP, which is
//!   not conservative: with it Sod's star state kept a bias that did not shrink with
//!   resolution (L1(ρ) order 0.66); with the flux form the order is 0.84. For a single
//!   material at rest or in uniform flow both forms give Q = 0.
//! * Step 9: M_L = M, u_L = u + S/M, T_L = T + Q/(M c_v).
//! * Step 10: (I + B)Δu = b per cell with β_rs = Δt v_r θ_s K_rs (and heat with H_rs/c_v,r);
//!   Ṫ = (T_L − T^n)/Δt.
//! * Step 11: (Mv)_L = M v − θκVΔP + Δt V (θαṪ − f_θ Σ_n θ_n α_n Ṫ_n), f_θ = θκ/Σθκ.

use super::eos::{MAX_MATERIALS, MaterialEos};
use super::exchange::{exchange_scalar, exchange_vec3};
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

/// Steps 8–11 of the fluids in one pass over the interior cells, all materials of a cell at
/// once: the sources (step 8) with the flux-form pressure work, the Lagrangian values (9),
/// the cell-centred exchange (10, only N > 1 with an exchange effect) and the Lagrangian
/// specific volume (11). Every one of these is pointwise in the cell once the face
/// quantities of steps 3–6 exist, so doing them cell by cell gives the values of four
/// separate sweeps while reading each cell's state once (the four sweeps cost ~20 % of a
/// step, mostly memory traffic). A non-positive (Mv)_L fails the run (step 11's label).
///
/// * Step 8, energy: the work the face pressures do on the mixture's volume flux through the
///   faces of the cell, W_c = −Δt Σ_faces ±P_f U_f A with U_f = Σ_m θ_m,up u_m,f (θ upwind,
///   as in step 5). It is a flux form: summed over cells it telescopes, so the total
///   (internal + kinetic) energy changes only through the domain boundary. Each material
///   gets Q = f_θ W − ½(u⁰ + u¹)·F_p Δt, f_θ = θκ/Σθκ.
/// * Step 8, momentum: F = −θ Σ_d (P_f,d+ − P_f,d−) A_d e_d + M g + F_visc.
/// * Step 9: M_L = M, u_L = u + F Δt/M, T_L = T + Q/(M c_v).
/// * Step 10: pointwise-implicit exchange of u_L and T_L.
/// * Step 11: (Mv)_L = M v − θκVΔP + Δt V (θαṪ − f_θ Σ_n θ_n α_n Ṫ_n), Ṫ = (T_L − T)/Δt.
///
/// Scheduled as [`sources_exchange_and_specific_volume`] when a cell exchange is on (N > 1
/// with `momentum_exchange` or `heat_exchange`), else as [`sources_and_specific_volume`];
/// the exchange runs only for the non-empty K, H of [`IceConfig`].
pub fn sources_exchange_and_specific_volume(p: LagrangianPass) {
    lagrangian_pass(p);
}

/// Steps 8, 9 and 11 in one pass, without exchange (see
/// [`sources_exchange_and_specific_volume`]).
pub fn sources_and_specific_volume(p: LagrangianPass) {
    lagrangian_pass(p);
}

/// The inputs and outputs of the fused steps 8–11.
#[derive(bevy_ecs::system::SystemParam)]
pub struct LagrangianPass<'w, 's> {
    cfg: Res<'w, IceConfig>,
    grid: Res<'w, GridRes>,
    clock: Res<'w, SimClock>,
    shared: Res<'w, SharedCells>,
    work: Res<'w, IceWork>,
    status: ResMut<'w, RunStatus>,
    q: Query<'w, 's, (&'static Material, LagrangianItem)>,
}

/// What the fused pass reads and writes of one material.
type LagrangianItem = (
    &'static CellFields,
    &'static FaceVelocity,
    &'static mut LagrangianCells,
    Option<&'static ViscousSource>,
);

/// One material's Lagrangian output rows: (M_L, u_L, T_L, v_L).
type LagrangianRows<'a> = (&'a mut [f64], &'a mut [DVec3], &'a mut [f64], &'a mut [f64]);

fn lagrangian_pass(p: LagrangianPass) {
    let LagrangianPass {
        cfg,
        grid,
        clock,
        shared,
        work,
        mut status,
        mut q,
    } = p;
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let n = cfg.n_mat;
    let eos = &cfg.eos;
    let grav = cfg.gravity;
    let vol = l.vol;
    let area = [0, 1, 2].map(|d| l.vol / l.dx[d]);
    let (pf, sum_kappa) = (&work.press_face, &work.sum_kappa);
    let del_press = &shared.del_press;
    let (k_mom, k_heat) = (&cfg.k_mom[..], &cfg.k_heat[..]);
    let mut inv_cv = [0.0; MAX_MATERIALS];
    for m in 0..n {
        inv_cv[m] = 1.0 / cfg.cv[m];
    }
    let bad = &HealthFlag::default();
    let inv_dt = 1.0 / dt;
    let mut items = by_index(q.iter_mut());
    let mut cfs: [Option<&CellFields>; MAX_MATERIALS] = [None; MAX_MATERIALS];
    let mut uf: [&[Vec<f64>; 3]; MAX_MATERIALS] = [&EMPTY3; MAX_MATERIALS];
    let mut visc: [Option<&[DVec3]>; MAX_MATERIALS] = [None; MAX_MATERIALS];
    let mut out = PerMat::new();
    for (m, slot) in items.iter_mut().enumerate() {
        let Some((cf, fv, lag, vs)) = slot else {
            continue;
        };
        cfs[m] = Some(*cf);
        uf[m] = &fv.vel;
        visc[m] = vs.map(|v| &v.force[..]);
        let LagrangianCells {
            mass,
            vel,
            temp,
            sp_vol,
        } = &mut **lag;
        out.0[m] = Some((&mut mass[..], &mut vel[..], &mut temp[..], &mut sp_vol[..]));
    }
    let cfs: [&CellFields; MAX_MATERIALS] =
        std::array::from_fn(|m| cfs[m].unwrap_or(cfs[0].expect("a fluid material")));
    par_rows(out, l.len(), l.row(), MIN_LEN / 4, &|off,
                                                   mut o: PerMat<
        LagrangianRows,
    >| {
        let len = o.get(0).0.len();
        l.rows(off, len, |start, j, k| {
            if !l.interior_row(j, k) {
                return;
            }
            for i in l.interior_i() {
                let c = start + i;
                let r = c - off;
                // step 8: pressure work of the face pressures on the mixture's volume flux
                let mut acc = 0.0;
                for d in 0..l.dim {
                    let s = l.stride[d];
                    let (mut u_hi, mut u_lo) = (0.0, 0.0);
                    for m in 0..n {
                        let th = &cfs[m].vol_frac;
                        let (a, b) = (uf[m][d][c + s], uf[m][d][c]);
                        u_hi += a * if a >= 0.0 { th[c] } else { th[c + s] };
                        u_lo += b * if b >= 0.0 { th[c - s] } else { th[c] };
                    }
                    acc -= area[d] * (pf[d][c + s] * u_hi - pf[d][c] * u_lo);
                }
                let press_work = dt * acc;
                let inv_sum_kappa = 1.0 / sum_kappa[c];
                let mut inv_mass = [0.0; MAX_MATERIALS];
                // steps 8 + 9 per material
                let mut u = [DVec3::ZERO; MAX_MATERIALS];
                let mut t = [0.0; MAX_MATERIALS];
                let mut v = [0.0; MAX_MATERIALS];
                let mut f = [0.0; MAX_MATERIALS];
                for m in 0..n {
                    let cf = cfs[m];
                    let (mass, th) = (cf.mass[c], cf.vol_frac[c]);
                    inv_mass[m] = 1.0 / mass;
                    let mut press_force = DVec3::ZERO;
                    for d in 0..l.dim {
                        press_force[d] -= th * (pf[d][c + l.stride[d]] - pf[d][c]) * area[d];
                    }
                    let mut force = mass * grav + press_force;
                    if let Some(vs) = visc[m] {
                        force += vs[c];
                    }
                    let (u0, u1) = (cf.vel[c], cf.vel[c] + force * (dt * inv_mass[m]));
                    // The material's share f_θ = θκ/Σθκ of the pressure work, less the
                    // kinetic energy the pressure force gave it (½(u⁰ + u¹)·F_p Δt):
                    // internal + kinetic energy then move only through faces.
                    let f_theta = th * cf.kappa[c] * inv_sum_kappa;
                    let q_work = f_theta * press_work - 0.5 * (u0 + u1).dot(press_force) * dt;
                    u[m] = u1;
                    t[m] = cf.temp[c] + q_work * inv_mass[m] * inv_cv[m];
                    v[m] = cf.sp_vol[c];
                    f[m] = th;
                }
                // step 10
                if !k_mom.is_empty() {
                    exchange_vec3(n, k_mom, &v[..n], &f[..n], dt, &mut u[..n]);
                }
                if !k_heat.is_empty() {
                    exchange_scalar(n, k_heat, &v[..n], &f[..n], &inv_cv[..n], dt, &mut t[..n]);
                }
                // step 11: Σ_n θ_n α_n Ṫ_n (fluids; solids have α = 0)
                let mut th_al_td = [0.0; MAX_MATERIALS];
                let mut sum = 0.0;
                if n > 1 {
                    for m in 0..n {
                        let cf = cfs[m];
                        if let MaterialEos::Fluid(fl) = &eos[m] {
                            let tdot = (t[m] - cf.temp[c]) * inv_dt;
                            th_al_td[m] = cf.vol_frac[c]
                                * fl.thermal_expansivity(cf.rho_micro[c], cf.temp[c])
                                * tdot;
                            sum += th_al_td[m];
                        }
                    }
                }
                for m in 0..n {
                    let cf = cfs[m];
                    let th_k = cf.vol_frac[c] * cf.kappa[c];
                    let mut mv = cf.mass[c] * cf.sp_vol[c] - th_k * vol * del_press[c];
                    if n > 1 {
                        mv += dt * vol * (th_al_td[m] - th_k * inv_sum_kappa * sum);
                    }
                    let sv = mv * inv_mass[m];
                    if !(sv > 0.0) {
                        bad.raise();
                    }
                    let (ml, ul, tl, svl) = o.get(m);
                    ml[r] = cf.mass[c];
                    ul[r] = u[m];
                    tl[r] = t[m];
                    svl[r] = sv;
                }
            }
        });
    });
    if !bad.take() {
        return;
    }
    for (m, slot) in items.iter().enumerate() {
        let Some((_, _, lag, _)) = slot else { continue };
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

static EMPTY3: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
