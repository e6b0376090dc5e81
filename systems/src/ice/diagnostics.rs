//! The ICE stable time step (before step 1) and the health check of the fluid state (after
//! step 13).
//!
//! Δt = CFL · min over interior cells, fluid materials (solids propose their own step from
//! their wave speed) and active axes of Δx_d/(c + |u_d|), and with
//! the `viscosity` effect also CFL · ½ / (μ v Σ_d Δx_d⁻²). With `cfl_all_axes` the acoustic
//! bound also runs over the inactive axes, their slab thickness taken as Δx_d (the reference
//! implementation's rule on its one-cell-thick grids). Without viscosity the per-row maxima
//! of c + |u_d| come from the advection of the previous step (step 12 writes u and reads c
//! anyway) unless something changed the cell fields since; else one pass over the cells.

use super::fields::{AdvectionScratch, FaceVelocity, HealthFlag, IceConfig, Layout};
use crate::eos::FluidEos;
use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::resources::{GridRes, RunStatus, SimClock, TimeStepControl};
use mpmice_engine::schedule::Step;
use rayon::prelude::*;

/// What the time step reads of each fluid.
type FluidSpeedItem = (
    &'static Material,
    Ref<'static, CellFields>,
    Option<&'static AdvectionScratch>,
);

/// Propose the acoustic (and viscous) stable time step.
pub fn ice_time_step(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    mut ctl: ResMut<TimeStepControl>,
    q: Query<FluidSpeedItem, With<FluidEos>>,
    all: Query<(&Material, &CellFields)>,
) {
    let l = Layout::new(&grid.0);
    let inv_dx = [0, 1, 2].map(|d| 1.0 / l.dx[d]);
    let sum_inv_dx2: f64 = (0..l.dim).map(|d| inv_dx[d] * inv_dx[d]).sum();
    let cfl_axes = if ctl.all_axes { 3 } else { l.dim };
    let mut rate: f64 = 0.0;
    let rows = l.len() / l.row();
    // With momentum exchange the materials of a cell move together, so momentum diffuses
    // with the mixture's kinematic viscosity Σθμ/Σρ̄ (below), not each material's μv: a trace
    // gas at ~1 Pa in a steel cell has v ~ 1e7 m³/kg, and its own μv would collapse Δt (the
    // reference implementation's Δt fell to 2.7e-8 s on the viscous cylinder for that reason).
    let mixture_viscosity = !cfg.k_mom.is_empty() && cfg.viscosity.iter().any(|&m| m > 0.0);
    // With solids (and momentum exchange), pressure waves cross a cell at the mixture's sound
    // speed (Wood's: c² = 1/(Σρ̄ Σθκ), the speed of the equilibrated, velocity-locked
    // mixture that steps 2, 3, 5 and 10 compute), not at each material's own: a trace gas at
    // ~1e-7 Pa in a steel cell can be at 1e7 K and 90 km/s, and limited the cylinder's step
    // by 10× (38k steps instead of ~6k at 48 cells) though it carries no wave.
    let mixture_waves = cfg.solids_present && !cfg.k_mom.is_empty();
    for (mat, cf, scratch) in q.iter().filter(|_| !mixture_waves) {
        let mu_own = cfg.viscosity.get(mat.index).copied().unwrap_or(0.0);
        let mu = if mixture_viscosity { 0.0 } else { mu_own };
        // the row maxima of c + |u_d| the advection formed from these very fields (not
        // changed since): the same values, so the same maximum
        let fresh = scratch.filter(|s| {
            mu_own == 0.0 && s.speed_tick == Some(cf.last_changed()) && s.row_speed.len() == rows
        });
        if let Some(s) = fresh {
            let r = s
                .row_speed
                .iter()
                .map(|w| {
                    let mut r: f64 = 0.0;
                    for d in 0..cfl_axes {
                        r = r.max(w[d] * inv_dx[d]);
                    }
                    r
                })
                .fold(0.0, f64::max);
            rate = rate.max(r);
            continue;
        }
        let r = (0..rows)
            .into_par_iter()
            .map(|row| {
                let start = row * l.row();
                let (j, k) = l.row_jk(start);
                if !l.interior_row(j, k) {
                    return 0.0;
                }
                // max of c + |u_d| per axis, scaled once per row (the scaling by a positive
                // constant commutes with the max; NaN speeds are skipped as by f64::max)
                let (cs, vel, sp_vol) = (&cf.sound_speed[..], &cf.vel[..], &cf.sp_vol[..]);
                let mut w = [0.0f64; 3];
                let mut v_max = 0.0f64;
                for i in l.interior_i() {
                    let c = start + i;
                    let (s, u) = (cs[c], vel[c]);
                    for d in 0..3 {
                        let x = s + u[d].abs();
                        if x > w[d] {
                            w[d] = x;
                        }
                    }
                    if mu > 0.0 && sp_vol[c] > v_max {
                        v_max = sp_vol[c];
                    }
                }
                let mut r: f64 = 0.0;
                for d in 0..cfl_axes {
                    r = r.max(w[d] * inv_dx[d]);
                }
                if mu > 0.0 {
                    r = r.max(2.0 * mu * v_max * sum_inv_dx2);
                }
                r
            })
            .reduce(|| 0.0, f64::max);
        rate = rate.max(r);
    }
    if mixture_viscosity || mixture_waves {
        let axes = (cfl_axes, &inv_dx, sum_inv_dx2);
        let what = (mixture_waves, mixture_viscosity);
        rate = rate.max(mixture_rate(&cfg, &l, axes, what, &all));
    }
    if rate > 0.0 {
        let dt = ctl.cfl / rate;
        ctl.propose(dt, "ice acoustic CFL");
    } else if !rate.is_finite() || rate.is_nan() {
        ctl.propose(f64::NAN, "ice (non-finite wave speed)");
    }
}

/// The mixture's stable-step rates, max over interior cells, in one pass over the cells of
/// every material: with `waves`, (c_mix + |u_mix,d|)/Δx_d over the CFL axes, Wood's mixture
/// sound speed c_mix² = 1/(Σρ̄ Σθκ) (the last equilibration's θ and κ) and the mixture velocity
/// u_mix = Σ M u / Σ M; with `viscous`, 2 ν Σ_d Δx_d⁻² with ν = Σ_m θ_m μ_m / Σ_m ρ̄_m (the
/// stable viscous step is ½/(ν Σ_d Δx_d⁻²) per unit CFL).
fn mixture_rate(
    cfg: &IceConfig,
    l: &Layout,
    (cfl_axes, inv_dx, sum_inv_dx2): (usize, &[f64; 3], f64),
    (waves, viscous): (bool, bool),
    all: &Query<(&Material, &CellFields)>,
) -> f64 {
    let vol = l.vol;
    let mats: Vec<(f64, &CellFields)> = all
        .iter()
        .map(|(m, cf)| (cfg.viscosity.get(m.index).copied().unwrap_or(0.0), cf))
        .collect();
    let rows = l.len() / l.row();
    (0..rows)
        .into_par_iter()
        .map(|row| {
            let start = row * l.row();
            let (j, k) = l.row_jk(start);
            if !l.interior_row(j, k) {
                return 0.0;
            }
            let mut r: f64 = 0.0;
            for i in l.interior_i() {
                let c = start + i;
                let (mut mom, mut mass) = (glam::DVec3::ZERO, 0.0);
                let (mut th_ka, mut th_mu) = (0.0, 0.0);
                for (mu, cf) in &mats {
                    mom += cf.mass[c] * cf.vel[c];
                    mass += cf.mass[c];
                    th_ka += cf.vol_frac[c] * cf.kappa[c];
                    th_mu += cf.vol_frac[c] * mu;
                }
                if waves {
                    let u = mom / mass;
                    let c_mix = 1.0 / (mass / vol * th_ka).sqrt();
                    for d in 0..cfl_axes {
                        r = r.max((c_mix + u[d].abs()) * inv_dx[d]);
                    }
                }
                if viscous {
                    r = r.max(2.0 * th_mu * vol / mass * sum_inv_dx2);
                }
            }
            r
        })
        .reduce(|| 0.0, f64::max)
}

fn bad_cell(cf: &CellFields, c: usize) -> Option<String> {
    let (m, t, th) = (cf.mass[c], cf.temp[c], cf.vol_frac[c]);
    if !(m.is_finite() && m > 0.0) {
        return Some(format!("mass {m:e} kg"));
    }
    if !(t.is_finite() && t > 0.0) {
        return Some(format!("temperature {t:e} K"));
    }
    if !(-1e-10..=1.0 + 1e-10).contains(&th) {
        return Some(format!("volume fraction {th:e} outside [0, 1]"));
    }
    if !cf.vel[c].is_finite() {
        return Some(format!("velocity {:?} m/s", cf.vel[c]));
    }
    None
}

/// Non-finite or non-positive mass, temperature or pressure, θ ∉ [0, 1], a non-finite
/// velocity, or a cell whose total outflux Courant number exceeds one → `RunStatus::fail`
/// naming the material and the cell.
pub fn ice_health_check(
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    shared: Res<SharedCells>,
    mut status: ResMut<RunStatus>,
    flag: Res<HealthFlag>,
    q: Query<(&Material, &CellFields, &FaceVelocity)>,
) {
    if !flag.take() {
        return;
    }
    let l = Layout::new(&grid.0);
    let label = Step::Diagnostics.label();
    let rows = l.len() / l.row();
    let courant = [0, 1, 2].map(|d| clock.dt / l.dx[d]);
    // first bad interior cell in flat order, found row by row
    let first_bad = |bad: &(dyn Fn(usize) -> bool + Sync)| -> Option<usize> {
        let row = (0..rows).into_par_iter().find_first(|row| {
            let start = row * l.row();
            let (j, k) = l.row_jk(start);
            l.interior_row(j, k) && l.interior_i().any(|i| bad(start + i))
        })?;
        let start = row * l.row();
        l.interior_i().map(|i| start + i).find(|c| bad(*c))
    };
    for (mat, cf, fv) in q.iter() {
        let outflux = |c: usize| -> f64 {
            (0..l.dim)
                .map(|d| (fv.vel[d][c + l.stride[d]].max(0.0) - fv.vel[d][c].min(0.0)) * courant[d])
                .sum()
        };
        if let Some(c) = first_bad(&|c| bad_cell(cf, c).is_some() || outflux(c) > 1.0) {
            let why = bad_cell(cf, c)
                .unwrap_or_else(|| format!("outflux {} cell volumes in one step", outflux(c)));
            status.fail(
                &clock,
                label,
                format!(
                    "material {} (`{}`), cell {:?}: {why}",
                    mat.index,
                    mat.name,
                    grid.0.cell_ijk(c)
                ),
            );
            return;
        }
    }
    let p = &shared.press;
    if let Some(c) = first_bad(&|c| !(p[c].is_finite() && p[c] > 0.0)) {
        status.fail(
            &clock,
            label,
            format!("cell {:?}: pressure {:e} Pa", grid.0.cell_ijk(c), p[c]),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy_ecs::change_detection::DetectChangesMut;
    use mpmice_engine::scene::Scene;

    /// Two gases in a periodic box with a fast, dense blob: the wave speeds change from step
    /// to step, so a stale or wrong row maximum would change Δt.
    const SCENE: &str = r#"
format_version = 1
name = "time-step-rows"
dimension = 2
resolution = 12
end_time = 1.0
effects = ["fluid_flow", "momentum_exchange", "heat_exchange"]
[domain]
lower = [0.0, 0.0, 0.0]
upper = [1.0, 1.0, 0.0]
[domain.boundaries]
x_lower = { type = "periodic" }
x_upper = { type = "periodic" }
y_lower = { type = "periodic" }
y_upper = { type = "periodic" }
[exchange]
momentum = [1e5]
heat = [1e5]
[[materials]]
name = "air"
density = 1.18
specific_heat = 716.0
eos = { type = "ideal_gas", gamma = 1.4 }
regions = [
  { shape = { type = "everywhere" }, velocity = [50.0, 30.0, 0.0], temperature = 300.0, pressure = 101325.0, volume_fraction = 0.5 },
  { shape = { type = "sphere", center = [0.3, 0.3, 0.0], radius = 0.2 }, velocity = [-80.0, 10.0, 0.0], temperature = 300.0, pressure = 202650.0, volume_fraction = 0.5 },
]
[[materials]]
name = "helium"
density = 0.16
specific_heat = 3116.0
eos = { type = "ideal_gas", gamma = 1.6666666666666667 }
regions = [
  { shape = { type = "everywhere" }, velocity = [50.0, 30.0, 0.0], temperature = 300.0, pressure = 101325.0, volume_fraction = 0.5 },
]
"#;

    /// The time steps from the advection's row maxima are those of a full pass over the
    /// cells: a run whose cell fields are marked changed before every step (so each time
    /// step scans) takes bitwise the same steps and ends in the same state.
    #[test]
    fn time_step_from_advection_rows_equals_full_scan() {
        let scene = Scene::from_toml(SCENE).unwrap();
        let mut cached = crate::setup::build(&scene, 1).unwrap();
        let mut scanned = crate::setup::build(&scene, 1).unwrap();
        for step in 0..30 {
            for mut cf in scanned
                .world
                .query::<&mut CellFields>()
                .iter_mut(&mut scanned.world)
            {
                cf.set_changed();
            }
            cached.step().unwrap();
            scanned.step().unwrap();
            // the next time step of `cached` will use the row maxima
            let mut q = cached.world.query::<(Ref<CellFields>, &AdvectionScratch)>();
            for (cf, s) in q.iter(&cached.world) {
                assert_eq!(s.speed_tick, Some(cf.last_changed()), "step {step}");
            }
            let (a, b) = (cached.clock(), scanned.clock());
            assert_eq!(a.dt.to_bits(), b.dt.to_bits(), "step {step}: dt");
            assert_eq!(a.time.to_bits(), b.time.to_bits(), "step {step}: time");
        }
        let state = |sim: &mut mpmice_engine::sim::Simulation| -> Vec<u64> {
            let mut q = sim.world.query::<(&Material, &CellFields)>();
            let mut items: Vec<_> = q.iter(&sim.world).collect();
            items.sort_by_key(|(m, _)| m.index);
            items
                .iter()
                .flat_map(|(_, cf)| {
                    cf.vel
                        .iter()
                        .flat_map(|u| u.to_array())
                        .chain(cf.temp.iter().copied())
                        .map(f64::to_bits)
                        .collect::<Vec<_>>()
                })
                .collect()
        };
        assert_eq!(state(&mut cached), state(&mut scanned));
    }
}
