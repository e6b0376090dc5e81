//! ICE: cell-centred, fully compressible, multi-material flow (paper §2.2, Eqs. 1–4; steps
//! 2–6 and 8–12 of §2.4), running on its own for fluid-only scenes.
//!
//! Every system loops over all N materials. Per step:
//! * time step: acoustic CFL ([`diagnostics::ice_time_step`]);
//! * 2: equilibrium pressure, ρ, θ, c, κ per material ([`pressure::equilibrium_pressure`]);
//! * 3: face velocities, with the face momentum exchange in the same pass (N > 1 with
//!   `momentum_exchange`), face BCs ([`face`]);
//! * 5: pressure increment ΔP, 6: face pressure ([`pressure`]);
//! * 7: viscous stress (only with `viscosity`); 8–11 in one pass over the cells:
//!   momentum/energy sources, Lagrangian values, cell exchange (N > 1 with an exchange
//!   effect) and Lagrangian specific volume ([`lagrangian`]);
//! * 12: advection, conserved → primitive, ghost BCs ([`advect`]);
//! * diagnostics: health check.
//!
//! Energy bookkeeping: each material carries its thermal energy M c_v T. Mass and momentum
//! are moved by exact flux differences; the exchange conserves Σ M u, and Σ M c_v T for heat
//! exchange. Two choices make the total energy Σ (M e + ½ M |u|²) move only through faces, so
//! a closed box conserves it to round-off (tested): the step-8 energy source is built from the
//! flux-form work W of the face pressures on the mixture's volume flux (each material gets
//! f_θ = θκ/Σθκ of the compression part, and the rest less the cell's kinetic-energy change
//! over steps 8–10, the exchange's drag dissipation included, by mass fraction: see
//! [`lagrangian`]) instead of the paper's p dV form; and advection returns the kinetic energy
//! its momentum remap dissipates as heat. With the p dV form, Sod's star state kept a −0.65 %
//! bias in p* at every resolution and the L1(ρ) order stayed near 0.55.
//!
//! Performance notes (all passes are compute-bound; memory traffic is secondary): cross-
//! material passes hand each rayon task the same row range of all materials' arrays
//! ([`split`], no allocation); one-material scenes skip the iteration of step 2
//! (p = EOS(M/V, T)) and all-ideal-gas mixtures solve it in closed form
//! (p = Σ M_m R_m T_m / Σ M_m v_m, then v, θ, c, κ = 1/(γp) without per-material division);
//! the face velocities and the face exchange are one pass over faces, and steps 8–11 one
//! pass over cells; the hot kernels are specialised on the material count (2) and, for
//! steps 5 and 8–11, the dimension, so their loops over materials and axes unroll (steps
//! 8–11 with D velocity lanes where the other components are zero); the
//! health check only scans the state when a fused pass raised the [`fields::HealthFlag`].
//! Advection is one sweep over memory per material: pieces of many rows, each packing the
//! primitives (4 + D quantities per cell on a D-dimensional grid; velocity components along
//! unresolved axes are neither packed nor advected when they are zero everywhere, and stay
//! zero) and limiting the slopes of all axes (branch-free limiter) row by row just ahead of
//! its flux sweep, in rings of rows that stay in cache, and evaluating every face flux once
//! (the y/z fluxes are reused from the previous row); the two-material exchange solve is
//! inlined into the cell and face loops.

// Loops over materials and axes index several parallel arrays at once; range checks are
// written `!(x > 0.0)` on purpose (they also reject NaN); bevy systems take many resources.
#![allow(
    clippy::needless_range_loop,
    clippy::neg_cmp_op_on_partial_ord,
    clippy::too_many_arguments
)]

pub mod advect;
pub mod bc;
pub mod diagnostics;
pub mod equilibrium;
pub mod exchange;
pub mod face;
pub mod fields;
pub mod halo;
pub mod lagrangian;
pub mod pressure;
pub mod split;

use crate::eos::{FluidEos, MaterialEos};
use bc::{StateMut, fill_state_ghosts};
use bevy_ecs::entity::Entity;
use fields::{
    AdvectionScratch, FaceVelocity, IceConfig, IceWork, LagrangianCells, Layout, PRESSURE_FLOOR,
    ViscousSource,
};
use glam::DVec3;
use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::effects::Effect;
use mpmice_engine::error::{SceneError, SceneErrors};
use mpmice_engine::grid::Grid;
use mpmice_engine::scene::{FaceBc, Scene};
use mpmice_engine::schedule::{Part, SimBuilder, Step};

/// Largest number of materials in one cell the fixed-size kernels handle.
pub const MAX_MATERIALS: usize = 8;

/// Volume fractions of a cell must sum to one within this tolerance at setup.
pub const VOL_FRAC_TOL: f64 = 1e-10;

/// Smallest volume fraction used to form the mass of a material absent from a cell.
pub const TINY_VOL_FRAC: f64 = 1e-12;

/// Add the ICE systems of the scene to the schedule.
pub fn schedule(b: &mut SimBuilder, scene: &Scene) {
    let grid = scene.grid();
    let n_mat = scene.materials.len();
    let effects = b.effects.clone();
    // fluids' EOSs and solids' constitutive EOSs (the coupling builds the table)
    let eos: Vec<MaterialEos> = crate::coupling::material_eos_table(&mut b.world, n_mat)
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            e.unwrap_or_else(|| panic!("material {i} has neither a fluid EOS nor a solid model"))
        })
        .collect();
    // solids and the other fluid EOSs make this None
    let ideal_gas_constants = eos
        .iter()
        .map(|e| match e {
            MaterialEos::Fluid(FluidEos::IdealGas { gamma, cv }) => {
                Some(fields::IdealGasConstants {
                    r_gas: (gamma - 1.0) * cv,
                    gamma: *gamma,
                    inv_gamma: 1.0 / gamma,
                })
            }
            _ => None,
        })
        .collect();
    let matrix = |list: &[f64]| -> Vec<f64> {
        let mut k = vec![0.0; n_mat * n_mat];
        let mut idx = 0;
        for r in 0..n_mat {
            for s in r + 1..n_mat {
                k[r * n_mat + s] = list[idx];
                k[s * n_mat + r] = list[idx];
                idx += 1;
            }
        }
        k
    };
    let momentum = n_mat > 1 && effects.has(Effect::MomentumExchange);
    let heat = n_mat > 1 && effects.has(Effect::HeatExchange);
    let viscous =
        effects.has(Effect::Viscosity) && scene.materials.iter().any(|m| m.viscosity > 0.0);
    let q_visc = scene.artificial_viscosity;
    let cfg = IceConfig {
        n_mat,
        eos,
        cv: scene.materials.iter().map(|m| m.specific_heat).collect(),
        viscosity: scene
            .materials
            .iter()
            .map(|m| if viscous { m.viscosity } else { 0.0 })
            .collect(),
        k_mom: if momentum {
            matrix(&scene.exchange.momentum)
        } else {
            Vec::new()
        },
        k_heat: if heat {
            matrix(&scene.exchange.heat)
        } else {
            Vec::new()
        },
        order: scene.advection_order,
        gravity: if effects.has(Effect::Gravity) {
            DVec3::from_array(scene.gravity)
        } else {
            DVec3::ZERO
        },
        p_ref: scene.reference_pressure,
        solids_present: scene.materials.iter().any(|m| m.model.is_some()),
        heat_source: if effects.has(Effect::HeatSource) {
            scene.heat_source.clone()
        } else {
            None
        },
        ideal_gas_constants,
        artificial_viscosity: q_visc,
    };
    let n = grid.num_cells();
    b.world.insert_resource(IceWork {
        sum_kappa: vec![0.0; n],
        sum_rho: vec![0.0; n],
        face_q: std::array::from_fn(|d| {
            if q_visc > 0.0 && d < grid.dim {
                vec![0.0; n]
            } else {
                Vec::new()
            }
        }),
        expansion_secants: Vec::new(),
    });
    b.world.insert_resource(cfg);
    b.world.insert_resource(fields::HealthFlag::default());
    b.world.insert_resource(fields::PressureClamps::default());
    {
        let l = Layout::new(&grid);
        let bcs = scene.domain.boundaries.as_array();
        let mut shared = b.world.resource_mut::<SharedCells>();
        bc::copy_scalar_ghosts(&l, &bcs, &mut shared.press);
        let p = shared.press.clone();
        shared.press_eq = p;
    }

    b.add(Step::TimeStep, Part::Fluid, diagnostics::ice_time_step);
    b.add(
        Step::EquilibriumPressure,
        Part::Fluid,
        pressure::equilibrium_pressure,
    );
    if momentum {
        b.add(
            Step::FaceVelocities,
            Part::Fluid,
            face::face_velocities_and_exchange,
        );
    } else {
        b.add(Step::FaceVelocities, Part::Fluid, face::face_velocities);
    }
    b.add(
        Step::FaceVelocities,
        Part::Fluid,
        face::face_velocity_boundaries,
    );
    b.add(
        Step::PressureIncrement,
        Part::Fluid,
        pressure::pressure_increment,
    );
    // step 6 (face pressure) has no pass of its own: the fused pass of steps 8–11 forms P_f
    if viscous {
        b.add(
            Step::MaterialStresses,
            Part::Fluid,
            lagrangian::viscous_stress,
        );
    }
    // steps 8–11 are pointwise per cell: one fused pass (see the system's doc)
    if momentum || heat {
        b.add(
            Step::AccumulateSources,
            Part::Fluid,
            lagrangian::sources_exchange_and_specific_volume,
        );
    } else {
        b.add(
            Step::AccumulateSources,
            Part::Fluid,
            lagrangian::sources_and_specific_volume,
        );
    }
    let ranked = b.world.contains_resource::<mpmice_engine::dist::Rank>();
    if ranked {
        // rank faces (several ranks): E2 after step 5's own pressure ghosts
        b.add(
            Step::PressureIncrement,
            Part::Fluid,
            halo::exchange_pressure,
        );
        let mut q = b
            .world
            .query_filtered::<Entity, bevy_ecs::query::With<FluidEos>>();
        let fluids: Vec<Entity> = q.iter(&b.world).collect();
        for e in fluids {
            b.world
                .entity_mut(e)
                .insert(halo::RankFaceDonors::default());
        }
    }
    b.add(Step::AdvectFluids, Part::Fluid, advect::lagrangian_ghosts);
    if ranked {
        // E3 and E4: what the donor ghosts of rank faces hold, from their owners
        b.add(Step::AdvectFluids, Part::Fluid, halo::exchange_lagrangian);
        b.add(Step::AdvectFluids, Part::Fluid, halo::exchange_donors);
    }
    b.add(Step::AdvectFluids, Part::Fluid, advect::advect_fluids);
    if ranked {
        b.add(Step::AdvectFluids, Part::Fluid, halo::exchange_state);
    }
    b.add(
        Step::Diagnostics,
        Part::Fluid,
        diagnostics::ice_health_check,
    );
}

/// Initial (ρ, T) of a region: `pressure` and `density` fix T; `pressure` alone fixes ρ(p, T);
/// `density` alone or neither (the material's reference density) keep T.
fn region_state(eos: &FluidEos, r: &mpmice_engine::scene::Region, rho0: f64) -> (f64, f64) {
    let t = r.temperature;
    match (r.pressure, r.density) {
        (Some(p), Some(rho)) => {
            // p is affine in T at fixed ρ for the fluid EOSs
            let (p0, p1) = (eos.pressure(rho, 0.0), eos.pressure(rho, 1.0));
            (rho, (p - p0) / (p1 - p0))
        }
        (Some(p), None) => (eos.density(p, t), t),
        (None, Some(rho)) => (rho, t),
        (None, None) => (rho0, t),
    }
}

/// Initialise the cell fields of fluid material `i` on `entity` from its regions (later
/// regions paint over earlier ones; shapes tested at cell centres), with its EOS `eos`
/// (inserted on the entity too).
pub fn spawn_fluid(
    b: &mut SimBuilder,
    scene: &Scene,
    i: usize,
    grid: &Grid,
    entity: Entity,
    eos: FluidEos,
) -> Result<(), SceneErrors> {
    let spec = &scene.materials[i];
    let field = |k: &str| format!("materials[{i}].{k}");
    if scene.materials.len() > MAX_MATERIALS {
        return Err(SceneErrors(vec![SceneError::new(
            "materials",
            format!(
                "at most {MAX_MATERIALS} materials are supported, got {}",
                scene.materials.len()
            ),
        )]));
    }
    let l = Layout::new(grid);
    let n = l.len();
    let vol = l.vol;
    let mut cf = CellFields::new(n);
    let mut press = vec![f64::NAN; n];
    let first_t = spec.regions.first().map(|r| r.temperature).unwrap_or(300.0);
    let mut errors = Vec::new();
    let solid_share = SolidShare::of(scene, grid);
    for c in grid.interior_cells() {
        let centre = grid.cell_center(grid.cell_ijk(c));
        let painted = |x: DVec3| {
            spec.regions
                .iter()
                .rev()
                .find(|r| r.shape.contains(x, grid.dim))
        };
        // with solids in the scene: the state of the first sample point the fluid fills, and
        // θ = the mean over the cell's sample points of the painted θ where no solid is
        let (x, free_theta) = match &solid_share {
            None => (centre, None),
            Some(share) => share.fluid_part(grid, c, centre, |x| {
                painted(x).map(|r| {
                    let mut th = r.volume_fraction;
                    if let Some(p) = &r.volume_fraction_profile {
                        th += p.at(x, grid.dim);
                    }
                    th
                })
            }),
        };
        let (rho, t, theta, u) = match painted(x) {
            Some(r) => {
                let (rho, t) = region_state(&eos, r, spec.density);
                let mut theta = r.volume_fraction;
                if let Some(p) = &r.volume_fraction_profile {
                    theta += p.at(x, grid.dim);
                }
                let mut u = DVec3::from_array(r.velocity);
                if let Some(p) = &r.velocity_profile {
                    u += p.at(x);
                }
                (rho, t, theta, u)
            }
            None => (spec.density, first_t, 0.0, DVec3::ZERO),
        };
        let theta = free_theta.unwrap_or(theta);
        if !(rho > 0.0 && t > 0.0 && rho.is_finite() && t.is_finite()) {
            errors.push(SceneError::new(
                field("regions"),
                format!(
                    "initial state in cell {:?} is not physical: ρ = {rho:e} kg/m³, T = {t:e} K",
                    grid.cell_ijk(c)
                ),
            ));
            break;
        }
        if !(-VOL_FRAC_TOL..=1.0 + VOL_FRAC_TOL).contains(&theta) {
            errors.push(SceneError::new(
                field("regions"),
                format!(
                    "volume fraction {theta} in cell {:?} is outside [0, 1]",
                    grid.cell_ijk(c)
                ),
            ));
            break;
        }
        let theta = theta.clamp(0.0, 1.0);
        cf.mass[c] = rho * vol * theta.max(TINY_VOL_FRAC);
        cf.vel[c] = u;
        cf.temp[c] = t;
        cf.sp_vol[c] = 1.0 / rho;
        cf.rho_micro[c] = rho;
        cf.vol_frac[c] = theta;
        let c2 = eos.sound_speed_sq(rho, t);
        cf.sound_speed[c] = c2.max(0.0).sqrt();
        cf.kappa[c] = 1.0 / (rho * c2);
        if theta > 0.0 {
            press[c] = eos.pressure(rho, t);
            // step 5 keeps the cell pressure above an absolute floor: a start below it would
            // be clamped on the first step, a stop that says nothing about the scene's physics
            if !(press[c] > PRESSURE_FLOOR) {
                errors.push(SceneError::new(
                    field("regions"),
                    format!(
                        "initial pressure {:e} Pa in cell {:?} is at or below the pressure floor {PRESSURE_FLOOR:e} Pa of the ICE step (rescale the scene's units)",
                        press[c],
                        grid.cell_ijk(c)
                    ),
                ));
                break;
            }
        }
    }
    if !errors.is_empty() {
        return Err(SceneErrors(errors));
    }
    let gravity = if scene.effects.contains(&Effect::Gravity) {
        DVec3::from_array(scene.gravity)
    } else {
        DVec3::ZERO
    };
    let n_fluids = scene.materials.iter().filter(|m| m.eos.is_some()).count();
    if n_fluids == 1 && gravity != DVec3::ZERO {
        hydrostatic_balance(
            &l,
            &eos,
            gravity,
            &scene.domain.boundaries.as_array(),
            &mut cf,
            &mut press,
        );
    }
    {
        let bcs = scene.domain.boundaries.as_array();
        fill_state_ghosts(&l, &bcs, &eos, gravity, StateMut::of(&mut cf));
    }
    if !b.world.contains_resource::<SharedCells>() {
        b.world
            .insert_resource(SharedCells::new(n, scene.reference_pressure));
    }
    {
        let mut shared = b.world.resource_mut::<SharedCells>();
        for (c, p) in press.iter().enumerate() {
            if p.is_finite() {
                shared.press[c] = *p;
                shared.press_eq[c] = *p;
            }
        }
    }
    let face = FaceVelocity::zeroed(grid);
    let lag = LagrangianCells::new(n);
    let mut e = b.world.entity_mut(entity);
    e.insert((cf, eos, face, lag));
    e.insert(AdvectionScratch {
        pieces: {
            let l = Layout::new(grid);
            advect::piece_work(&l, scene.advection_order == 2, advect::piece_count(&l))
        },
        row_speed: vec![[0.0; 3]; n / Layout::new(grid).row()],
        speed_tick: None,
    });
    if scene.effects.contains(&Effect::Viscosity) && spec.viscosity > 0.0 {
        e.insert(ViscousSource {
            force: vec![DVec3::ZERO; n],
        });
    }
    let last_fluid = scene.materials.iter().rposition(|m| m.eos.is_some());
    if last_fluid == Some(i) && n_fluids == scene.materials.len() {
        check_volume_fractions(&mut b.world, scene, grid)?;
    }
    Ok(())
}

/// Σ_m θ_m = 1 ± [`VOL_FRAC_TOL`] in every interior cell at setup: fluid-only scenes (their
/// painted θ) and coupled scenes (the solids' θ from their particles and the fluids' share of
/// what the solids leave). The message names the first bad cell and every material's θ.
pub fn check_volume_fractions(
    world: &mut bevy_ecs::world::World,
    scene: &Scene,
    grid: &Grid,
) -> Result<(), SceneErrors> {
    let mut q = world.query::<(&Material, &CellFields)>();
    let mut fracs: Vec<(usize, &CellFields)> = q.iter(world).map(|(m, c)| (m.index, c)).collect();
    fracs.sort_by_key(|(m, _)| *m);
    for c in grid.interior_cells() {
        let sum: f64 = fracs.iter().map(|(_, f)| f.vol_frac[c]).sum();
        if (sum - 1.0).abs() > VOL_FRAC_TOL {
            let ijk = grid.cell_ijk(c);
            let parts: Vec<String> = fracs
                .iter()
                .map(|(m, f)| format!("`{}` θ = {}", scene.materials[*m].name, f.vol_frac[c]))
                .collect();
            return Err(SceneErrors(vec![SceneError::new(
                "materials[*].regions.volume_fraction",
                format!(
                    "volume fractions sum to {sum} in cell {ijk:?} at {:?} ({}); they must sum to 1 in every cell (Σθ = 1; with solids the fluids fill what the solids leave of their regions)",
                    grid.cell_center(ijk).to_array(),
                    parts.join(", ")
                ),
            )]));
        }
    }
    Ok(())
}

/// With gravity along one grid axis and a single fluid, re-initialise each column in
/// discrete hydrostatic balance: keeping every cell's temperature and volume fraction and the
/// painted state of the top cell (the end gravity points away from), march down solving the
/// face balance v̂_f (p_R − p_L)/Δx = g_d of step 3 for the lower cell's pressure. For an
/// isothermal ideal gas the result is the geometric profile p_{k+1}/p_k = (1+h)/(1−h),
/// h = g Δx/(2 R T), which also makes the step-8 force −(P_f+ − P_f−)A + M g vanish exactly.
fn hydrostatic_balance(
    l: &Layout,
    eos: &FluidEos,
    g: DVec3,
    bcs: &[FaceBc; 6],
    cf: &mut CellFields,
    press: &mut [f64],
) {
    let axes: Vec<usize> = (0..3).filter(|d| g[*d] != 0.0).collect();
    let [d] = axes[..] else { return };
    if d >= l.dim || bcs[2 * d] == FaceBc::Periodic {
        return;
    }
    let s = l.stride[d];
    let nd = l.n[d];
    let (gd, dx) = (g[d], l.dx[d]);
    for c0 in 0..l.len() {
        let ijk = [
            c0 % l.dims[0],
            (c0 / l.dims[0]) % l.dims[1],
            c0 / (l.dims[0] * l.dims[1]),
        ];
        if ijk[d] != 1 || !(0..3).all(|a| a == d || l.inside(a, ijk[a])) {
            continue;
        }
        // storage index along d of the top cell and the marching direction
        let (top, step_down): (usize, isize) = if gd < 0.0 { (nd, -1) } else { (1, 1) };
        let at = |k: usize| c0 + (k - 1) * s;
        let mut p_hi = eos.pressure(cf.rho_micro[at(top)], cf.temp[at(top)]);
        press[at(top)] = p_hi;
        let mut k = top as isize;
        for _ in 1..nd {
            let (hi, lo) = (at(k as usize), at((k + step_down) as usize));
            let v_hi = cf.sp_vol[hi];
            // face between lo and hi; along the axis the pressure rises towards gravity:
            // (p_up − p_down)/Δx = ρ̂ g with ρ̂ = 1/v̂ and p_up at the higher coordinate
            let sign = if step_down < 0 { 1.0 } else { -1.0 };
            let t_lo = cf.temp[lo];
            let mut p_lo = p_hi;
            for _ in 0..100 {
                let v_lo = 1.0 / eos.density(p_lo, t_lo);
                let next = p_hi - sign * gd * dx / face::harmonic(v_lo, v_hi);
                if next == p_lo {
                    break;
                }
                p_lo = next;
            }
            let rho = eos.density(p_lo, t_lo);
            let theta = cf.vol_frac[lo].max(TINY_VOL_FRAC);
            cf.mass[lo] = rho * l.vol * theta;
            cf.rho_micro[lo] = rho;
            cf.sp_vol[lo] = 1.0 / rho;
            let c2 = eos.sound_speed_sq(rho, t_lo);
            cf.sound_speed[lo] = c2.sqrt();
            cf.kappa[lo] = 1.0 / (rho * c2);
            press[lo] = p_lo;
            p_hi = p_lo;
            k += step_down;
        }
    }
}

/// Where solids are in a coupled scene at setup: the lattice of particle seeds per cell
/// (`particles_per_cell`^D points, the finest of the solids) and the solids' regions. A
/// fluid's initial volume fraction in a cell is the mean over those points of its painted θ
/// times what the solids leave of the point (1 − Σ θ_r of the solid regions seeding it: 0
/// under a dense solid); in a sub-cell whose particle a solid clips (`fill = "clipped"`, see
/// [`crate::seeding`]) the mean runs over that sub-cell's samples instead of its centre. So
/// with the solids' θ = Σ_p V_p/V the cell is exactly full (Σθ = 1) at the start.
struct SolidShare<'a> {
    per_axis: usize,
    /// Every solid's regions (the first one containing a point seeds it) and fill rule.
    solids: Vec<(
        &'a [mpmice_engine::scene::Region],
        mpmice_engine::scene::Fill,
    )>,
}

impl<'a> SolidShare<'a> {
    fn of(scene: &'a Scene, _grid: &Grid) -> Option<Self> {
        let solids: Vec<_> = scene
            .materials
            .iter()
            .filter(|m| m.model.is_some())
            .collect();
        if solids.is_empty() {
            return None;
        }
        Some(Self {
            per_axis: solids
                .iter()
                .map(|m| m.particles_per_cell)
                .max()
                .unwrap_or(1)
                .max(1),
            solids: solids.iter().map(|m| (&m.regions[..], m.fill)).collect(),
        })
    }

    /// (the point whose painted state the cell takes, the fluid's θ in cell `c`), where
    /// `theta_at(x)` is the fluid's painted θ at x (`None` outside its regions).
    fn fluid_part(
        &self,
        grid: &Grid,
        c: usize,
        centre: DVec3,
        theta_at: impl Fn(DVec3) -> Option<f64>,
    ) -> (DVec3, Option<f64>) {
        let n = self.per_axis;
        let ijk = grid.cell_ijk(c);
        let count = n.pow(grid.dim as u32);
        let mut sum = 0.0;
        let mut state_at = None;
        for s in 0..count {
            let mut x = centre;
            let mut rest = s;
            for d in 0..grid.dim {
                let a = rest % n;
                rest /= n;
                x[d] = grid.lower[d]
                    + ((ijk[d] - 1) as f64 + (a as f64 + 0.5) / n as f64) * grid.dx[d];
            }
            let half = grid.dx * (0.5 / n as f64);
            // the solids whose particle in this sub-cell is clipped
            let mut clipped = [false; MAX_MATERIALS];
            for (k, (regions, rule)) in self.solids.iter().enumerate() {
                clipped[k] = crate::seeding::clips(regions, *rule, x, half, grid.dim);
            }
            // the fluid fills what the solids leave of each point: the sub-cell's centre, or
            // where a solid clips it, the samples of `seeding::sub_cell_fill` (the other
            // solids still judged at the centre)
            let sampled = clipped.iter().any(|c| *c);
            let points: Box<dyn Iterator<Item = DVec3>> = if sampled {
                Box::new(crate::seeding::samples(x, half, grid.dim))
            } else {
                Box::new(std::iter::once(x))
            };
            let (mut part, mut m) = (0.0, 0usize);
            for y in points {
                m += 1;
                // the solids' share of the point: θ_r of the region seeding it (1: dense)
                let solid: f64 = self
                    .solids
                    .iter()
                    .zip(&clipped)
                    .map(|((regions, _), c)| {
                        crate::seeding::solid_share_at(regions, if *c { y } else { x }, grid.dim)
                    })
                    .sum();
                if solid >= 1.0 {
                    continue;
                }
                if let Some(th) = theta_at(y) {
                    let th = if solid > 0.0 { th * (1.0 - solid) } else { th };
                    part += th;
                    if th > 0.0 && state_at.is_none() {
                        state_at = Some(y);
                    }
                }
            }
            // (one point: part / 1 is part, the centre rule's sum bit for bit)
            sum += part / m as f64;
        }
        (state_at.unwrap_or(centre), Some(sum / count as f64))
    }
}
