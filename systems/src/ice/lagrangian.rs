//! Steps 7–11 of the fluid: viscous stress (step 7/8, only with `viscosity`), then in one
//! pass over the cells ([`sources_exchange_and_specific_volume`]) the momentum and energy
//! sources (step 8), the Lagrangian values (step 9), the cell-centred exchange (step 10,
//! only N > 1 with an exchange effect) and the Lagrangian specific volume (step 11).
//! The face pressures of step 6 are formed in this pass too, per tile of cells from P and
//! Σρ̄ ([`super::pressure::face_pressure`]; for a single material the central mean,
//! [`super::pressure::central_face_pressures`]): it is their only consumer, and a pass of
//! their own cost a write and a re-read of D face arrays per step. With the artificial viscosity,
//! each face pressure gets its q_f of step 5 added (momentum and flux-form work alike).
//!
//! * Step 8: S = Δt[−θ Σ_d (P_f,d+ − P_f,d−) A_d e_d + M g + F_visc]. The energy source is
//!   built from the flux-form pressure work on the cell, W = −Δt Σ_faces ±P_f U_f A, which
//!   telescopes over cells (total energy moves only through faces). W is split in two:
//!   the compression work C = −P_c Δt Σ_faces ±U_f A goes to each material by its share of
//!   the volume change, f_θ = θκ/Σθκ (the paper's p dV work); the rest, less the change of
//!   the cell's kinetic energy Σ_m ½M_m|u_m|² over steps 8–10 (the exchange's drag
//!   dissipation included), goes to each material by its mass fraction M_m/ΣM. For one
//!   material this is Q = W − ΔK, the flux form that made Sod's star state converge (with
//!   the paper's Q = V θκ P ΔP it kept a bias: L1(ρ) order 0.66 against 0.84).
//!   Splitting the remainder by mass matters for traces: a material with θ ~ 1e-12 in a
//!   solid's cell at near-zero pressure has a specific volume up to ~1e7 m³/kg, so any
//!   share by volume of the work that moves the mixture, θ_m/M_m = v_m per unit mass, would
//!   swamp its internal energy (the cylinder's trace air cooled to 0 K within ~50 steps).
//! * Step 9: M_L = M, u_L = u + S/M, T_L = T + f_θ C/(M c_v) (+ the heat source); for an
//!   EOS whose energy depends on density (stiffened gas, e = c_v T + p∞/ρ),
//!   T_L = T(1/v_L, e(1/v, T) + Q/M) at the Lagrangian volume v_L of step 11's pressure part.
//! * Step 10: (I + B)Δu = b per cell with β_rs = Δt v_r θ_s K_rs; then the remainder of the
//!   work above; then the heat exchange with H_rs/c_v,r; Ṫ = (T_L − T^n)/Δt.
//! * Step 11: (Mv)_L = M v − θκVΔP + Δt V (θαṪ − f_θ Σ_n θ_n α_n Ṫ_n), f_θ = θκ/Σθκ; where
//!   a fluid's |ΔP| exceeds 1 % of p + p∞ the first two terms are its isentrope,
//!   M v ((p_eq + p∞)/(P + p∞))^{1/γ}, which the linear form approximates and which stays
//!   positive (a trace next to a stiff solid can see ΔP ≫ p); where the thermal terms
//!   (N > 1) would remove more than half of the volume, the positive tail (Mv)²/(−4Δ),
//!   continuous with the explicit update in value and slope.
//! * Solids (coupled scenes): u_L starts from the velocity of their MPM grid update (see
//!   [`crate::coupling`]) and gets only the pressure force; they get no energy source.

use super::MAX_MATERIALS;
use super::exchange::{Lanes, TwoCoefficients, exchange_scalar, exchange_vec3};
use super::fields::{
    FaceVelocity, HealthFlag, IceConfig, IceWork, LagrangianCells, Layout, ViscousSource,
};
use super::pressure::{central_face_pressures, face_pressures, upwind_flux};
use super::split::{EMPTY3, PerMat, by_index, par_rows};
use crate::eos::FluidEos;
use crate::eos::MaterialEos;
use bevy_ecs::prelude::*;
use glam::{DVec2, DVec3};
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
/// velocities of steps 3–4 and the pressure of step 5 exist, so doing them cell by cell gives
/// the values of four separate sweeps while reading each cell's state once (the four sweeps
/// cost ~20 % of a step, mostly memory traffic). The face pressures of step 6 are formed
/// here per tile of cells, the same values a separate step-6 pass would store.
/// A non-positive (Mv)_L fails the run (step 11's label).
///
/// * Step 8, energy: the work the face pressures do on the mixture's volume flux through the
///   faces of the cell, W_c = −Δt Σ_faces ±P_f U_f A with U_f = Σ_m θ_m,up u_m,f (θ upwind,
///   as in step 5). It is a flux form: summed over cells it telescopes, so the total
///   (internal + kinetic) energy changes only through the domain boundary. Each material
///   gets f_θ C of its compression part C = −P_c Δt Σ ±U_f A (f_θ = θκ/Σθκ) and, after the
///   exchange, M_m/ΣM of W − C − ΔK_cell (see the module doc).
/// * Step 8, momentum: F = −θ Σ_d (P_f,d+ − P_f,d−) A_d e_d + M g + F_visc.
/// * Step 9: M_L = M, u_L = u + F Δt/M, T_L = T + Q/(M c_v) (density-dependent e: from
///   e(ρ, T) + Q/M at the Lagrangian volume).
/// * Step 10: pointwise-implicit exchange of u_L and T_L; the kinetic energy the momentum
///   exchange dissipates is part of ΔK_cell above, so it returns as heat by mass fraction.
/// * Step 11: (Mv)_L = M v − θκVΔP + Δt V (θαṪ − f_θ Σ_n θ_n α_n Ṫ_n), Ṫ = (T_L − T)/Δt
///   (a fluid's isentrope instead of the linear term when |ΔP| > 1 % of p + p∞).
///
/// On a D < 3 grid a row whose velocity components along the unresolved axes are zero for
/// every material (and nothing sources them: no gravity along those axes, no viscosity) does
/// the velocity arithmetic with D lanes only (`f64`, [`DVec2`]); those components stay zero.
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
    let (sum_rho, sum_kappa) = (&work.sum_rho[..], &work.sum_kappa[..]);
    let press = &shared.press[..];
    // the artificial viscosity of the faces per axis (empty arrays without it)
    let face_q: [&[f64]; 3] = [0, 1, 2].map(|d| &work.face_q[d][..]);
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
    // every array as a plain slice, copied into each task (no Vec headers re-read per cell)
    let fields = CellSlices::of(&cfs, &uf);
    let visc_any = visc[..n].iter().any(|v| v.is_some());
    let del_press = &del_press[..];
    // solids (coupled scenes) get only the pressure force here: their u_L starts from the
    // velocity the MPM grid update produced (gravity and stress included), see `coupling`
    let mut solid = [false; MAX_MATERIALS];
    for m in 0..n {
        solid[m] = matches!(eos[m], MaterialEos::Solid(_));
    }
    let mut volume_law = [VolumeLaw::LINEAR; MAX_MATERIALS];
    let mut expansivity = [Expansivity::Zero; MAX_MATERIALS];
    for m in 0..n {
        if let MaterialEos::Fluid(fl) = &eos[m] {
            volume_law[m] = VolumeLaw::of(fl);
            expansivity[m] = match fl.stiffened_constants() {
                Some(_) => Expansivity::InverseTemperature,
                None => Expansivity::Law,
            };
        }
    }
    // the heat source's specific power per material this step (W/kg)
    let mut heat_power = [0.0; MAX_MATERIALS];
    let mut heat_min_theta = 1.0;
    if let Some(h) = &cfg.heat_source
        && clock.time >= h.start
        && clock.time < h.end
    {
        heat_power[h.material] = h.power;
        heat_min_theta = h.min_volume_fraction;
    }
    let ctx = PassCtx {
        l,
        n,
        dt,
        inv_dt,
        vol,
        area,
        grav,
        eos,
        k_mom,
        k_heat,
        inv_cv,
        fields,
        visc,
        visc_any,
        solid,
        volume_law,
        expansivity,
        heat_power,
        heat_min_theta,
        press,
        face_q,
        sum_rho,
        sum_kappa,
        del_press,
        bad,
    };
    let ctx = &ctx;
    // the material count (one to three) and the dimension as constants for the common cases
    // (fully unrolled loops over materials and axes); otherwise up to MAX_MATERIALS materials and
    // DIM = 0, both read at run time (all three velocity components, only the D resolved ones)
    // and, for one or two materials, whether the step has plain fluids only: no solid, no
    // active heat source, no density-dependent energy (the branches for those compiled out)
    let plain = (0..n).all(|m| !solid[m] && heat_power[m] <= 0.0)
        && (0..n).all(|m| !matches!(&eos[m], MaterialEos::Fluid(fl) if fl.p_inf() != 0.0));
    let (rows, rows_d): (RowFn, RowFn) = match (n, l.dim, plain) {
        (1, 1, true) => (pass_rows::<1, 1, true, DVec3>, pass_rows::<1, 1, true, f64>),
        (1, 2, true) => (
            pass_rows::<1, 2, true, DVec3>,
            pass_rows::<1, 2, true, DVec2>,
        ),
        (1, 3, true) => (
            pass_rows::<1, 3, true, DVec3>,
            pass_rows::<1, 3, true, DVec3>,
        ),
        (2, 1, true) => (pass_rows::<2, 1, true, DVec3>, pass_rows::<2, 1, true, f64>),
        (2, 2, true) => (
            pass_rows::<2, 2, true, DVec3>,
            pass_rows::<2, 2, true, DVec2>,
        ),
        (2, 3, true) => (
            pass_rows::<2, 3, true, DVec3>,
            pass_rows::<2, 3, true, DVec3>,
        ),
        (1, 1, _) => (
            pass_rows::<1, 1, false, DVec3>,
            pass_rows::<1, 1, false, f64>,
        ),
        (1, 2, _) => (
            pass_rows::<1, 2, false, DVec3>,
            pass_rows::<1, 2, false, DVec2>,
        ),
        (1, 3, _) => (
            pass_rows::<1, 3, false, DVec3>,
            pass_rows::<1, 3, false, DVec3>,
        ),
        (2, 1, _) => (
            pass_rows::<2, 1, false, DVec3>,
            pass_rows::<2, 1, false, f64>,
        ),
        (2, 2, _) => (
            pass_rows::<2, 2, false, DVec3>,
            pass_rows::<2, 2, false, DVec2>,
        ),
        (2, 3, _) => (
            pass_rows::<2, 3, false, DVec3>,
            pass_rows::<2, 3, false, DVec3>,
        ),
        // three materials (a solid between two gases, three gases): with the branches
        (3, 1, _) => (
            pass_rows::<3, 1, false, DVec3>,
            pass_rows::<3, 1, false, f64>,
        ),
        (3, 2, _) => (
            pass_rows::<3, 2, false, DVec3>,
            pass_rows::<3, 2, false, DVec2>,
        ),
        (3, 3, _) => (
            pass_rows::<3, 3, false, DVec3>,
            pass_rows::<3, 3, false, DVec3>,
        ),
        (_, 1, _) => (
            pass_rows::<MAX_MATERIALS, 0, false, DVec3>,
            pass_rows::<MAX_MATERIALS, 0, false, f64>,
        ),
        (_, 2, _) => (
            pass_rows::<MAX_MATERIALS, 0, false, DVec3>,
            pass_rows::<MAX_MATERIALS, 0, false, DVec2>,
        ),
        _ => (
            pass_rows::<MAX_MATERIALS, 0, false, DVec3>,
            pass_rows::<MAX_MATERIALS, 0, false, DVec3>,
        ),
    };
    // Only the D velocity components along resolved axes need arithmetic in a row where
    // the others are zero for every material and nothing sources them (gravity along an
    // unresolved axis, viscosity: then every row takes all three): they stay zero.
    let unresolved_sources = visc_any || (l.dim..3).any(|d| grav[d] != 0.0);
    let reduced = l.dim < 3 && !unresolved_sources;
    par_rows(
        out,
        l.len(),
        l.row(),
        MIN_LEN / 4,
        #[inline(always)]
        |off, mut o: PerMat<LagrangianRows>| {
            let len = o.get(0).0.len();
            l.rows(
                off,
                len,
                #[inline(always)]
                |start, j, k| {
                    if !l.interior_row(j, k) {
                        return;
                    }
                    if reduced && unresolved_zero(ctx, start) {
                        rows_d(ctx, off, start, &mut o);
                    } else {
                        rows(ctx, off, start, &mut o);
                    }
                },
            );
        },
    );
    if !bad.take() {
        return;
    }
    for (m, slot) in items.iter().enumerate() {
        let Some((_, _, lag, _)) = slot else { continue };
        if let Some(c) = grid.0.interior_cells().find(|&c| !(lag.sp_vol[c] > 0.0)) {
            // the cell's state, for the diagnosis: every material's θ, v and κ, and p, ΔP
            let f = &ctx.fields;
            let mats: Vec<String> = (0..n)
                .map(|k| {
                    format!(
                        "[{k}] θ = {:.3e}, v = {:.3e} m³/kg, θκ = {:.3e} 1/Pa",
                        f.vol_frac[k][c],
                        f.sp_vol[k][c],
                        f.vol_frac[k][c] * f.kappa[k][c]
                    )
                })
                .collect();
            status.fail(
                &clock,
                Step::SpecificVolume.label(),
                format!(
                    "material {m}: Lagrangian specific volume {:e} m³/kg in cell {:?} (P = {:.4e} Pa, ΔP = {:.4e} Pa; {})",
                    lag.sp_vol[c],
                    grid.0.cell_ijk(c),
                    press[c],
                    del_press[c],
                    mats.join("; ")
                ),
            );
        }
    }
}

/// The rows of the fused pass, specialised on the material count, dimension and velocity
/// lanes.
type RowFn = fn(&PassCtx, usize, usize, &mut PerMat<LagrangianRows>);

/// Are the velocity components along unresolved axes zero in every interior cell of the row
/// starting at `start`, for every material?
fn unresolved_zero(ctx: &PassCtx, start: usize) -> bool {
    let l = &ctx.l;
    let range = l.interior_i();
    let (lo, hi) = (start + range.start, start + range.end);
    // the bits of every such component but the sign, or-ed (zero iff all are ±0)
    let mut bits = 0u64;
    for vel in &ctx.fields.vel[..ctx.n] {
        for u in &vel[lo..hi] {
            bits |= u.z.to_bits();
            if l.dim == 1 {
                bits |= u.y.to_bits();
            }
        }
    }
    bits << 1 == 0
}

/// Cells of a row that each loop of the fused pass covers before the next loop starts.
const TILE: usize = 32;

/// What every row of the fused pass reads.
struct PassCtx<'a> {
    l: Layout,
    n: usize,
    dt: f64,
    inv_dt: f64,
    vol: f64,
    area: [f64; 3],
    grav: DVec3,
    eos: &'a [MaterialEos],
    k_mom: &'a [f64],
    k_heat: &'a [f64],
    inv_cv: [f64; MAX_MATERIALS],
    fields: CellSlices<'a>,
    visc: [Option<&'a [DVec3]>; MAX_MATERIALS],
    visc_any: bool,
    /// Solid materials (no gravity or energy source here: see `lagrangian_pass`).
    solid: [bool; MAX_MATERIALS],
    /// Step 11's pressure part of the volume per material, its EOS read once per step.
    volume_law: [VolumeLaw; MAX_MATERIALS],
    /// Step 11's thermal expansivity per material, its EOS read once per step.
    expansivity: [Expansivity; MAX_MATERIALS],
    /// Specific power of the heat source per material this step (W/kg; 0 if none).
    heat_power: [f64; MAX_MATERIALS],
    /// Cells where the heated material's θ exceeds this are heated.
    heat_min_theta: f64,
    press: &'a [f64],
    /// Per axis, the artificial viscosity q_f of the faces (indexed by the upper cell), added
    /// to step 6's face pressures; empty without it.
    face_q: [&'a [f64]; 3],
    sum_rho: &'a [f64],
    sum_kappa: &'a [f64],
    del_press: &'a [f64],
    bad: &'a HealthFlag,
}

/// Steps 8–11 on the interior cells of the row starting at `start` (piece offset `off`);
/// `N` materials when below [`MAX_MATERIALS`], else as many as `ctx` says (at most `N`; the
/// per-cell arrays have `N` entries), `DIM` axes when non-zero, else taken from `ctx`;
/// velocities with the lanes of `V` (the components past them are zero and stay zero);
/// `PLAIN`: fluids only, no heat source and no density-dependent energy (else read per
/// material). The cells are taken a tile at a time, every array as a slice over the tile's
/// cells ([`TileCells`]), so that indexing inside a tile needs no bounds checks.
#[inline(never)]
fn pass_rows<const N: usize, const DIM: usize, const PLAIN: bool, V: Lanes>(
    ctx: &PassCtx,
    off: usize,
    start: usize,
    o: &mut PerMat<LagrangianRows>,
) {
    // chosen per row through a function pointer, so the wide path is entered here
    mpmice_engine::cpu::wide(
        #[inline(always)]
        || pass_rows_in::<N, DIM, PLAIN, V>(ctx, off, start, o),
    )
}

/// [`pass_rows`]' body.
#[inline(always)]
fn pass_rows_in<const N: usize, const DIM: usize, const PLAIN: bool, V: Lanes>(
    ctx: &PassCtx,
    off: usize,
    start: usize,
    o: &mut PerMat<LagrangianRows>,
) {
    let PassCtx {
        l,
        n,
        dt,
        inv_dt,
        vol,
        area,
        grav,
        eos,
        k_mom,
        k_heat,
        inv_cv,
        fields,
        visc,
        visc_any,
        solid,
        volume_law,
        expansivity,
        heat_power,
        heat_min_theta,
        press,
        face_q,
        sum_rho,
        sum_kappa,
        del_press,
        bad,
    } = ctx;
    let nm = if N < MAX_MATERIALS { N } else { *n };
    let heat_min_theta = *heat_min_theta;
    // per-material constants as locals of N entries (not re-read through `ctx` after each
    // store)
    let solid: [bool; N] = std::array::from_fn(|m| solid[m]);
    let volume_law: [VolumeLaw; N] = std::array::from_fn(|m| volume_law[m]);
    let expansivity: [Expansivity; N] = std::array::from_fn(|m| expansivity[m]);
    let heat_power: [f64; N] = std::array::from_fn(|m| heat_power[m]);
    let inv_cv: [f64; N] = std::array::from_fn(|m| inv_cv[m]);
    let area = *area;
    let (dt, inv_dt, vol, grav, visc_any) = (*dt, *inv_dt, *vol, *grav, *visc_any);
    let (k_mom, k_heat, sum_kappa, del_press) = (*k_mom, *k_heat, *sum_kappa, *del_press);
    let (press, face_q, sum_rho) = (*press, *face_q, *sum_rho);
    // materials whose e(ρ, T) has a density term (p∞ ≠ 0)
    let density_energy: [bool; N] = std::array::from_fn(|m| {
        !PLAIN && m < nm && matches!(&eos[m], MaterialEos::Fluid(fl) if fl.p_inf() != 0.0)
    });
    let dim = if DIM > 0 { DIM } else { l.dim };
    let stride = l.stride;
    // the output rows of every material, taken out of their slots once per row (not
    // re-read through `o` and checked after every store)
    let mut out: [LagrangianRows; N] =
        std::array::from_fn(|_| (&mut [][..], &mut [][..], &mut [][..], &mut [][..]));
    for (rows, slot) in out.iter_mut().zip(o.0.iter_mut()).take(nm) {
        let (ml, ul, tl, svl) = slot.as_mut().expect("material slot");
        *rows = (&mut ml[..], &mut ul[..], &mut tl[..], &mut svl[..]);
    }
    let rho_micro = &fields.rho_micro;
    // two materials: the exchange coefficients read once
    let two = |k: &[f64]| (nm == 2 && !k.is_empty()).then(|| TwoCoefficients::of(k));
    let (two_mom, two_heat) = (two(k_mom), two(k_heat));
    // tiles of the row: steps 8 + 9 of a tile first (into the output rows), then the
    // exchange and step 11, so that each loop's division chains overlap across cells
    let mut inv_m = [[0.0; N]; TILE];
    let mut inv_sk = [0.0; TILE];
    // per cell of the tile: W − C + Σ_m ½ M_m |u_m⁰|² and 1/Σ_m M_m (the mixture's share)
    let mut rest_and_ke0 = [0.0; TILE];
    let mut inv_mass_sums = [0.0; TILE];
    let range = l.interior_i();
    let mut t_start = range.start;
    while t_start < range.end {
        let n_t = TILE.min(range.end - t_start);
        let base = start + t_start;
        // step 6: the face pressures of the tile's cells, x faces shared by neighbours
        // (pf_x[ti], pf_x[ti + 1] bound cell ti), the other axes' lower and upper faces
        let mut pf_x = [0.0; TILE + 1];
        let mut pf_lo = [[0.0; TILE]; 3];
        let mut pf_hi = [[0.0; TILE]; 3];
        // one material: the central face pressure with its hydrostatic term per axis
        let single = |d: usize| (nm == 1).then(|| 0.25 * grav[d] * l.dx[d]);
        tile_face_pressures(
            single(0),
            &mut pf_x[..n_t + 1],
            (&press[base - 1..base + n_t], &press[base..base + n_t + 1]),
            (
                &sum_rho[base - 1..base + n_t],
                &sum_rho[base..base + n_t + 1],
            ),
        );
        for d in 1..dim {
            let s = stride[d];
            let (lo, mid, hi) = (base - s, base, base + s);
            tile_face_pressures(
                single(d),
                &mut pf_lo[d][..n_t],
                (&press[lo..lo + n_t], &press[mid..mid + n_t]),
                (&sum_rho[lo..lo + n_t], &sum_rho[mid..mid + n_t]),
            );
            tile_face_pressures(
                single(d),
                &mut pf_hi[d][..n_t],
                (&press[mid..mid + n_t], &press[hi..hi + n_t]),
                (&sum_rho[mid..mid + n_t], &sum_rho[hi..hi + n_t]),
            );
        }
        if !face_q[0].is_empty() {
            add_face_viscosity(
                &mut pf_x, &mut pf_lo, &mut pf_hi, &face_q, base, n_t, dim, &stride,
            );
        }
        // the tile's cells of every array (index ti = cell base + ti)
        let tc = TileCells::<N>::of(fields, nm, base, n_t, dim, &stride);
        let (press_t, dp_t, sk_t) = (
            &press[base..base + n_t],
            &del_press[base..base + n_t],
            &sum_kappa[base..base + n_t],
        );
        // step 8's volume fluxes Σ_m θ_m,up U_f of the tile's lower and upper faces per axis
        let mut vol_flux = [[[0.0; TILE]; 3]; 2];
        tile_volume_fluxes::<N>(&tc, nm, dim, n_t, &mut vol_flux);
        let r0 = base - off;
        let mut out_t: [LagrangianRows; N] =
            std::array::from_fn(|_| (&mut [][..], &mut [][..], &mut [][..], &mut [][..]));
        for (t, rows) in out_t.iter_mut().zip(out.iter_mut()).take(nm) {
            let (ml, ul, tl, svl) = rows;
            *t = (
                &mut ml[r0..r0 + n_t],
                &mut ul[r0..r0 + n_t],
                &mut tl[r0..r0 + n_t],
                &mut svl[r0..r0 + n_t],
            );
        }
        for ti in 0..n_t {
            let c = base + ti;
            // step 8: pressure work of the face pressures on the mixture's volume flux
            let mut pf = [(0.0, 0.0); 3];
            pf[0] = (pf_x[ti], pf_x[ti + 1]);
            for d in 1..dim {
                pf[d] = (pf_lo[d][ti], pf_hi[d][ti]);
            }
            let (mut acc, mut div) = (0.0, 0.0);
            for d in 0..dim {
                let (u_lo, u_hi) = (vol_flux[0][d][ti], vol_flux[1][d][ti]);
                acc -= area[d] * (pf[d].1 * u_hi - pf[d].0 * u_lo);
                div += area[d] * (u_hi - u_lo);
            }
            let press_work = dt * acc;
            let inv_sum_kappa = 1.0 / sk_t[ti];
            let mut dpf = [0.0; 3];
            for d in 0..dim {
                dpf[d] = (pf[d].1 - pf[d].0) * area[d];
            }
            // W = C + (W − C): the compression work C = −P_c Δt Σ ±U_f A goes to each
            // material by its share of the volume change, f_θ; what is left after the
            // change of the cell's kinetic energy (known after the exchange) goes to each
            // material by its mass fraction (see the system's doc)
            let compression_work = -dt * press_t[ti] * div;
            let (mut ke0, mut mass_sum) = (0.0, 0.0);
            for m in 0..nm {
                let u = V::from_vec3(tc.vel[m][ti]);
                ke0 += 0.5 * tc.mass[m][ti] * u.dot(u);
                mass_sum += tc.mass[m][ti];
            }
            rest_and_ke0[ti] = press_work - compression_work + ke0;
            inv_mass_sums[ti] = 1.0 / mass_sum;
            inv_sk[ti] = inv_sum_kappa;
            let inv_mass = &mut inv_m[ti];
            // steps 8 + 9 per material
            for m in 0..nm {
                let (mass, th) = (tc.mass[m][ti], tc.vol_frac[m][ti]);
                let (u0, t0, ka) = (V::from_vec3(tc.vel[m][ti]), tc.temp[m][ti], tc.kappa[m][ti]);
                inv_mass[m] = 1.0 / mass;
                let mut press_force = [0.0; 3];
                for d in 0..dim {
                    press_force[d] -= th * dpf[d];
                }
                let press_force = V::from_vec3(DVec3::from_array(press_force));
                let (ml, ul, tl, _) = &mut out_t[m];
                if !PLAIN && solid[m] {
                    // a solid: u⁰ is its MPM Lagrangian velocity (gravity and stress in it);
                    // only the cell pressure force −θ_s ∇P V is added, no energy source
                    ml[ti] = mass;
                    ul[ti] = (u0 + press_force * (dt * inv_mass[m])).to_vec3();
                    tl[ti] = t0;
                    continue;
                }
                let mut force = V::from_vec3(grav) * mass + press_force;
                if visc_any && let Some(vs) = visc[m] {
                    force = force + V::from_vec3(vs[c]);
                }
                let u1 = u0 + force * (dt * inv_mass[m]);
                // The material's share f_θ = θκ/Σθκ of the pressure work, less the
                // kinetic energy the pressure force gave it (½(u⁰ + u¹)·F_p Δt):
                // internal + kinetic energy then move only through faces.
                let f_theta = th * ka * inv_sum_kappa;
                let mut q_work = f_theta * compression_work;
                // the heat source: q Δt M where the heated material's θ exceeds the threshold
                if !PLAIN && heat_power[m] > 0.0 && th > heat_min_theta {
                    q_work += heat_power[m] * dt * mass;
                }
                ml[ti] = mass;
                ul[ti] = u1.to_vec3();
                tl[ti] = if density_energy[m]
                    && let MaterialEos::Fluid(fl) = &eos[m]
                {
                    let cell = (press_t[ti], dp_t[ti], vol);
                    let mat = (mass, tc.sp_vol[m][ti], t0, th * ka);
                    density_energy_temperature(fl, volume_law[m], cell, mat, q_work * inv_mass[m])
                } else {
                    t0 + q_work * inv_mass[m] * inv_cv[m]
                };
            }
        }
        for ti in 0..n_t {
            let c = base + ti;
            let (inv_mass, inv_sum_kappa) = (&inv_m[ti], inv_sk[ti]);
            // this cell's state of every material, with u_L and T_L of steps 8 + 9
            let mut m_c = [0.0; N];
            let mut t0 = [0.0; N];
            let mut v = [0.0; N];
            let mut f = [0.0; N];
            let mut ka = [0.0; N];
            let mut u = [V::ZERO; N];
            let mut t = [0.0; N];
            for m in 0..nm {
                m_c[m] = tc.mass[m][ti];
                t0[m] = tc.temp[m][ti];
                v[m] = tc.sp_vol[m][ti];
                f[m] = tc.vol_frac[m][ti];
                ka[m] = tc.kappa[m][ti];
                let (_, ul, tl, _) = &out_t[m];
                (u[m], t[m]) = (V::from_vec3(ul[ti]), tl[ti]);
            }
            // step 10
            if let Some(two) = &two_mom {
                two.exchange(&v, &f, &[1.0; 2], dt, &mut u);
            } else if !k_mom.is_empty() {
                exchange_vec3(nm, k_mom, &v[..nm], &f[..nm], dt, &mut u[..nm]);
            }
            // the rest of the pressure work less the cell's kinetic-energy change (the drag
            // dissipation of the exchange included), per unit mass of the mixture
            let mut ke1 = 0.0;
            for m in 0..nm {
                ke1 += 0.5 * m_c[m] * u[m].dot(u[m]);
            }
            let heat_per_mass = (rest_and_ke0[ti] - ke1) * inv_mass_sums[ti];
            for m in 0..nm {
                if PLAIN || !solid[m] {
                    t[m] += heat_per_mass * inv_cv[m];
                }
            }
            if let Some(two) = &two_heat {
                two.exchange(&v, &f, &inv_cv, dt, &mut t);
            } else if !k_heat.is_empty() {
                exchange_scalar(
                    nm,
                    k_heat,
                    &v[..nm],
                    &f[..nm],
                    &inv_cv[..nm],
                    dt,
                    &mut t[..nm],
                );
            }
            // step 11: Σ_n θ_n α_n Ṫ_n (fluids, α = 1/T; solids have α = 0)
            let mut th_al_td = [0.0; N];
            let mut sum = 0.0;
            if nm > 1 {
                for m in 0..nm {
                    let alpha = match expansivity[m] {
                        Expansivity::Zero => continue,
                        Expansivity::InverseTemperature => 1.0 / t0[m],
                        Expansivity::Law => law_expansivity(&eos[m], rho_micro[m][c], t0[m]),
                    };
                    let tdot = (t[m] - t0[m]) * inv_dt;
                    th_al_td[m] = f[m] * alpha * tdot;
                    sum += th_al_td[m];
                }
            }
            let (p, dp) = (press_t[ti], dp_t[ti]);
            let dp_vol = vol * dp;
            for m in 0..nm {
                let th_k = f[m] * ka[m];
                let mut mv = pressure_volume(volume_law[m], m_c[m] * v[m], th_k, dp_vol, p, dp);
                if nm > 1 {
                    // The thermal change Δ: explicit, Mv + Δ, while it removes at most half
                    // the volume; beyond, the tail (Mv)²/(−4Δ), which continues it with the
                    // same value and slope at Δ = −Mv/2 and stays positive (the implicit
                    // treatment of a sink, ~ 1/|Δ| as Patankar's (Mv)²/(Mv − Δ)): a trace
                    // squeezed by its share f_θ Σθαṫ of a shocked gas's heating in one step
                    // (4.6 Mv next to a 1e3 pressure-ratio contact) keeps a positive volume.
                    let change = dt * vol * (th_al_td[m] - th_k * inv_sum_kappa * sum);
                    mv = if change >= -0.5 * mv {
                        mv + change
                    } else {
                        mv * mv / (-4.0 * change)
                    };
                }
                let sv = mv * inv_mass[m];
                if !(sv > 0.0) {
                    bad.raise();
                }
                let (_, ul, tl, svl) = &mut out_t[m];
                ul[ti] = u[m].to_vec3();
                tl[ti] = t[m];
                svl[ti] = sv;
            }
        }
        t_start += n_t;
    }
}

/// The cell arrays of every material over one tile of a row, as slices of the tile's length
/// (index 0 = the tile's first cell), so that the passes over the tile index them without
/// bounds checks; per axis the face velocities at the cells' (lower, upper) faces and θ of
/// the (lower, upper) neighbours (the upwind θ of step 8's volume flux). Axes past D and
/// materials past the count are empty.
struct TileCells<'a, const N: usize> {
    mass: [&'a [f64]; N],
    vel: [&'a [DVec3]; N],
    temp: [&'a [f64]; N],
    sp_vol: [&'a [f64]; N],
    vol_frac: [&'a [f64]; N],
    kappa: [&'a [f64]; N],
    face_vel: [[(&'a [f64], &'a [f64]); 3]; N],
    vol_frac_nb: [[(&'a [f64], &'a [f64]); 3]; N],
}

impl<'a, const N: usize> TileCells<'a, N> {
    /// The `n_t` cells from flat index `base` of `nm` ≤ N materials on a `dim`-axis grid.
    #[inline(always)]
    fn of(
        f: &CellSlices<'a>,
        nm: usize,
        base: usize,
        n_t: usize,
        dim: usize,
        stride: &[usize; 3],
    ) -> Self {
        let at = |a: &'a [f64], from: usize| &a[from..from + n_t];
        let none: &'a [f64] = &[];
        let mut t = Self {
            mass: [none; N],
            vel: [&[]; N],
            temp: [none; N],
            sp_vol: [none; N],
            vol_frac: [none; N],
            kappa: [none; N],
            face_vel: [[(none, none); 3]; N],
            vol_frac_nb: [[(none, none); 3]; N],
        };
        for m in 0..nm {
            t.mass[m] = at(f.mass[m], base);
            t.vel[m] = &f.vel[m][base..base + n_t];
            t.temp[m] = at(f.temp[m], base);
            t.sp_vol[m] = at(f.sp_vol[m], base);
            t.vol_frac[m] = at(f.vol_frac[m], base);
            t.kappa[m] = at(f.kappa[m], base);
            for d in 0..dim {
                let (s, fv, th) = (stride[d], f.face_vel[m][d], f.vol_frac[m]);
                t.face_vel[m][d] = (at(fv, base), at(fv, base + s));
                t.vol_frac_nb[m][d] = (at(th, base - s), at(th, base + s));
            }
        }
        t
    }
}

/// Step 8's volume fluxes of the tile's cells: `out[0][d][ti]` = Σ_m θ_m,up U_f,m of cell
/// ti's lower face along axis d, `out[1][d][ti]` of its upper face (upwind θ; summed over the
/// materials in order from 0.0), each (axis, material) as one loop over the tile's cells
/// (the upwind choice a select, so LLVM vectorises it).
#[inline(always)]
fn tile_volume_fluxes<const N: usize>(
    tc: &TileCells<N>,
    nm: usize,
    dim: usize,
    n_t: usize,
    out: &mut [[[f64; TILE]; 3]; 2],
) {
    let [lo, hi] = out;
    for d in 0..dim {
        let (lo, hi) = (&mut lo[d][..n_t], &mut hi[d][..n_t]);
        for m in 0..nm {
            let ((f_lo, f_hi), (th_lo, th_hi)) = (tc.face_vel[m][d], tc.vol_frac_nb[m][d]);
            let cells = tc.vol_frac[m][..n_t].iter().zip(th_lo.iter().zip(th_hi));
            let faces = lo.iter_mut().zip(hi.iter_mut()).zip(f_lo.iter().zip(f_hi));
            for (((u_lo, u_hi), (&f_lo, &f_hi)), (&th, (&th_lo, &th_hi))) in faces.zip(cells) {
                *u_hi += upwind_flux(f_hi, th, th_hi);
                *u_lo += upwind_flux(f_lo, th_lo, th);
            }
        }
    }
}

/// Step 6 on consecutive faces from the (lower, upper) cells' P and Σρ̄: for a single
/// material the central P_f = (P_L + P_R)/2 + ¼ g Δx (ρ_L − ρ_R) (`g_dx_quarter` = ¼ g_d Δx_d
/// along the faces' axis), else the paper's inverse-density weighting (see
/// [`central_face_pressures`]).
#[inline(always)]
fn tile_face_pressures(
    single: Option<f64>,
    out: &mut [f64],
    press: (&[f64], &[f64]),
    rho: (&[f64], &[f64]),
) {
    match single {
        Some(g_dx_quarter) => central_face_pressures(out, press, rho, g_dx_quarter),
        None => face_pressures(out, press.0, press.1, rho.0, rho.1),
    }
}

/// Step 6 with the artificial viscosity: q_f of each face of the tile's cells added to its
/// face pressure (x faces shared along the row, the other axes' lower and upper faces).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn add_face_viscosity(
    pf_x: &mut [f64; TILE + 1],
    pf_lo: &mut [[f64; TILE]; 3],
    pf_hi: &mut [[f64; TILE]; 3],
    face_q: &[&[f64]; 3],
    base: usize,
    n_t: usize,
    dim: usize,
    stride: &[usize; 3],
) {
    for (p, q) in pf_x[..n_t + 1]
        .iter_mut()
        .zip(&face_q[0][base..base + n_t + 1])
    {
        *p += q;
    }
    for d in 1..dim {
        let s = stride[d];
        for ti in 0..n_t {
            pf_lo[d][ti] += face_q[d][base + ti];
            pf_hi[d][ti] += face_q[d][base + ti + s];
        }
    }
}

/// Step 11's pressure part of a fluid's Lagrangian volume (Mv)_L from Mv, θκ, VΔP and the
/// cell's P and ΔP: M v − θκVΔP; a fluid whose pressure changes by more than 1 % of p + p∞ (a trace
/// at near-zero pressure next to a stiff solid, say) takes the volume of its isentrope,
/// V ∝ (p + p∞)^(−1/γ), whose linearisation is the first form (θκ = θ/(γ(p + p∞)) = M v κ/V):
/// it stays positive however large ΔP is. Also the volume at which step 9 evaluates a
/// density-dependent e(ρ, T).
#[inline(always)]
fn pressure_volume(law: VolumeLaw, mv0: f64, th_k: f64, dp_vol: f64, press: f64, dp: f64) -> f64 {
    // (a registered EOS, whose isentropes are not known here, keeps the linear form)
    if law.isentrope {
        let p_inf = law.p_inf;
        let base = press - dp + p_inf;
        if dp.abs() > 0.01 * base {
            return isentrope_volume(mv0, base, press + p_inf, law.inv_gamma);
        }
    }
    mv0 - th_k * dp_vol
}

/// α(ρ, T) of a registered fluid law (0 for a solid), out of line: rare.
#[cold]
#[inline(never)]
fn law_expansivity(eos: &MaterialEos, rho: f64, temp: f64) -> f64 {
    match eos {
        MaterialEos::Fluid(fl) => fl.thermal_expansivity(rho, temp),
        MaterialEos::Solid(_) => 0.0,
    }
}

/// The isentrope's (Mv)_L = Mv ((p − ΔP + p∞)/(p + p∞))^(1/γ), out of line: rare, and its
/// `powf` call would otherwise hold the hot loop's registers across it. Step 5's volume root
/// (`ice::pressure`) moves a fluid along the same law.
#[cold]
#[inline(never)]
pub(super) fn isentrope_volume(mv0: f64, base: f64, press_p_inf: f64, inv_gamma: f64) -> f64 {
    let ratio = base / press_p_inf;
    mv0 * ratio.powf(inv_gamma)
}

/// Step 9 for a fluid whose e(ρ, T) has a density term: e_L = e(ρ, T) + Q/M at the
/// Lagrangian volume of step 11's pressure part, as T_L; `cell` = (P, ΔP, V), `mat` =
/// (M, v, T, θκ), `q_per_mass` = Q/M. Out of line (EOS calls), off the fluids-only path.
#[inline(never)]
fn density_energy_temperature(
    fl: &FluidEos,
    law: VolumeLaw,
    cell: (f64, f64, f64),
    mat: (f64, f64, f64, f64),
    q_per_mass: f64,
) -> f64 {
    let (press, del_press, vol) = cell;
    let (mass, v0, t0, th_k) = mat;
    let mv_l = pressure_volume(law, mass * v0, th_k, vol * del_press, press, del_press);
    let e_l = fl.internal_energy(1.0 / v0, t0) + q_per_mass;
    fl.temperature(mass / mv_l, e_l)
}

/// A material's law for step 11's pressure part of the volume ([`pressure_volume`]), read
/// from its EOS once per step: the isentrope of a built-in fluid law, else the linear form.
#[derive(Clone, Copy)]
struct VolumeLaw {
    isentrope: bool,
    p_inf: f64,
    /// 1/γ
    inv_gamma: f64,
}

impl VolumeLaw {
    /// The linear form only (a solid, a registered fluid law).
    const LINEAR: Self = Self {
        isentrope: false,
        p_inf: 0.0,
        inv_gamma: 0.0,
    };

    fn of(fl: &FluidEos) -> Self {
        match fl.stiffened_constants() {
            Some((gamma, p_inf)) => Self {
                isentrope: true,
                p_inf,
                inv_gamma: 1.0 / gamma,
            },
            None => Self::LINEAR,
        }
    }
}

/// A material's thermal expansivity α in step 11, by kind, read from its EOS once per step.
#[derive(Clone, Copy)]
enum Expansivity {
    /// A solid: α = 0 (no term).
    Zero,
    /// A built-in fluid law: α = 1/T.
    InverseTemperature,
    /// A registered fluid law: its own α(ρ, T).
    Law,
}

/// The cell arrays of every material the fused pass reads, as plain slices.
#[derive(Clone, Copy)]
struct CellSlices<'a> {
    mass: [&'a [f64]; MAX_MATERIALS],
    vel: [&'a [DVec3]; MAX_MATERIALS],
    temp: [&'a [f64]; MAX_MATERIALS],
    sp_vol: [&'a [f64]; MAX_MATERIALS],
    vol_frac: [&'a [f64]; MAX_MATERIALS],
    kappa: [&'a [f64]; MAX_MATERIALS],
    rho_micro: [&'a [f64]; MAX_MATERIALS],
    face_vel: [[&'a [f64]; 3]; MAX_MATERIALS],
}

impl<'a> CellSlices<'a> {
    fn of(cfs: &[&'a CellFields; MAX_MATERIALS], uf: &[&'a [Vec<f64>; 3]; MAX_MATERIALS]) -> Self {
        Self {
            mass: cfs.map(|c| &c.mass[..]),
            vel: cfs.map(|c| &c.vel[..]),
            temp: cfs.map(|c| &c.temp[..]),
            sp_vol: cfs.map(|c| &c.sp_vol[..]),
            vol_frac: cfs.map(|c| &c.vol_frac[..]),
            kappa: cfs.map(|c| &c.kappa[..]),
            rho_micro: cfs.map(|c| &c.rho_micro[..]),
            face_vel: uf.map(|f| [0, 1, 2].map(|d| &f[d][..])),
        }
    }
}
