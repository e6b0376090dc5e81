//! Accuracy of ICE runs against exact solutions:
//!
//! * [`RiemannTube`] (`type = "riemann"`): a 1D shock tube against the exact Riemann solution
//!   (one or two γ, [`crate::exact::riemann`]). Metrics at the end time:
//!   `l1_density`, `l1_velocity`, `l1_pressure` = Σ_c |q_c − q_exact(x_c, t)| Δx over the
//!   interior cells, with the mixture density Σ_m ρ̄_m, the mass-weighted velocity
//!   Σ M_m u_m / Σ M_m and the cell pressure; the exact solution is sampled at the cell centres.
//!   With `interface_cells = w`, also the behaviour at the material interface, over the cells
//!   within w cells of the exact contact position x0 + u* t, where the exact p and u are the
//!   uniform p*, u*: `interface_pressure_oscillation` = (max p − min p)/p* and
//!   `interface_velocity_oscillation` = (max u − min u)/|u*| (spurious variation across the
//!   contact), and `interface_pressure_error` = max |p − p*|/p*, `interface_velocity_error` =
//!   max |u − u*|/|u*| (which include any error of the star state itself).
//!   `star_velocity_error` and `star_pressure_error` are the mean relative errors
//!   (u − u*)/|u*| and (p − p*)/p* over the star region between the two nonlinear waves
//!   (4 cells in from each): a star state that does not converge shows up here.
//!   `shock_speed_error` = (x_s − x0)/(t s) − 1 of the right-moving shock (x_s where p falls
//!   through ½(p* + p_R)) is also the error of its position relative to its travel.
//!   With `centre = true`, the state at x0 (`centre_density_error`,
//!   `centre_temperature_ratio`, `centre_pressure_error`, `centre_entropy_ratio`: a double
//!   rarefaction's near-vacuum centre), the layer about
//!   it where |ρ/ρ_exact − 1| > `centre_tolerance` (default 0.1; `centre_layer_cells`) and
//!   the star state off it (`mid_star_density_error`), and the mean density over the whole
//!   star region (`star_mean_density_error`); with
//!   `wall_tolerance = ε`, the layer at a reflecting wall at the tube's upper end, x0 there
//!   (`wall_layer_cells`: cells from the wall out to the last one with |ρ/ρ_exact − 1| > ε in
//!   the half of the reflected shock's region next to the wall; `wall_peak_error`,
//!   `wall_cell_*`).
//! * [`ExchangeRelaxation`] (`type = "exchange_relaxation"`): a uniform two-material box where
//!   only the implicit exchange (paper step 10) acts. Each step must shrink the velocity and
//!   temperature gaps by exactly 1/(1 + λΔt), λ = K(θ_2 v_1 + θ_1 v_2) for momentum and
//!   λ = H(θ_2 v_1/c_v1 + θ_1 v_2/c_v2) for heat, with θ, v from the equilibration at the start
//!   of the step (recomputed here with the same kernel); the temperature gap that heat
//!   exchange relaxes includes the step's drag heat (the kinetic energy the momentum exchange
//!   dissipated, computed here from the observed velocities). Metrics: `decay_factor_error` (max over
//!   steps and cells of |Δq_{n+1} − Δq_n/(1 + λΔt_n)| / |Δq_0|, the larger of velocity and
//!   temperature), `velocity_decay_error`, `temperature_decay_error`, `overshoot` (largest
//!   sign reversal of a gap, relative to the initial gap), `momentum_relative_change`,
//!   `energy_relative_change` (total energy Σ M (c_v T + ½u²), which the exchange with its
//!   drag heat conserves) and `kinetic_energy_relative_change` (what the drag dissipated into
//!   heat).

use super::{Analysis, params};
use crate::exact::riemann::Wave;
use crate::exact::stiffened::{StiffenedSolution, StiffenedState, try_solve_stiffened};
use bevy_ecs::world::World;
use mpmice_engine::components::{CellFields, Material, Phase, SharedCells};
use mpmice_engine::error::SceneError;
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::Scene;
use mpmice_systems::eos::MaterialEos;
use mpmice_systems::ice::equilibrium::{EquilibriumCell, equilibrate};
use mpmice_systems::models::ModelRegistry;
use serde::Deserialize;
use serde_json::{Map, Value, json};

/// A gas state in the `[analysis]` table.
#[derive(Deserialize, Clone, Copy, Debug)]
#[serde(deny_unknown_fields)]
struct StateParams {
    rho: f64,
    u: f64,
    p: f64,
    gamma: f64,
    /// Stiffening pressure p∞ of a stiffened gas (0, the default: an ideal gas).
    #[serde(default)]
    p_inf: f64,
}

impl From<StateParams> for StiffenedState {
    fn from(s: StateParams) -> Self {
        StiffenedState {
            rho: s.rho,
            u: s.u,
            p: s.p,
            gamma: s.gamma,
            p_inf: s.p_inf,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TubeParams {
    x0: f64,
    left: StateParams,
    right: StateParams,
    #[serde(default)]
    interface_cells: Option<usize>,
    /// Report the state at x0 (`centre_*` metrics).
    #[serde(default)]
    centre: bool,
    /// Relative density error that marks a cell of the centre layer (`centre_layer_*`).
    #[serde(default = "default_centre_tolerance")]
    centre_tolerance: f64,
    /// Relative density error that marks a cell of the wall layer (`wall_*` metrics, for a
    /// reflecting wall at the tube's upper end, x0 = its position); none if absent.
    #[serde(default)]
    wall_tolerance: Option<f64>,
}

fn default_centre_tolerance() -> f64 {
    0.1
}

/// Fluid materials of the world, in material order: (index, c_v, cell fields).
fn fluids(world: &World) -> Vec<(usize, f64, &CellFields)> {
    let mut out: Vec<(usize, f64, &CellFields)> = world
        .iter_entities()
        .filter_map(|e| {
            let m = e.get::<Material>()?;
            let c = e.get::<CellFields>()?;
            (m.phase == Phase::Fluid).then_some((m.index, m.specific_heat, c))
        })
        .collect();
    out.sort_by_key(|f| f.0);
    out
}

/// Shock tube against the exact Riemann solution.
pub struct RiemannTube {
    x0: f64,
    exact: StiffenedSolution,
    interface_cells: Option<usize>,
    centre: bool,
    centre_tolerance: f64,
    wall_tolerance: Option<f64>,
}

/// One interior cell at the end time: centre x, mixture density and cell pressure, and the
/// exact density and pressure there.
#[derive(Clone, Copy)]
struct CellSample {
    x: f64,
    rho: f64,
    p: f64,
    rho_exact: f64,
    p_exact: f64,
}

/// `centre_*` metrics: the mean state of the two cells nearest x0 (one if a cell centre is
/// at x0) against the exact one there: `centre_density`, `centre_density_exact`,
/// `centre_density_error` = ρ/ρ_exact − 1, `centre_temperature_ratio` =
/// (p/ρ)/(p/ρ)_exact, which is T/T_exact for an ideal gas, `centre_pressure_error` =
/// p/p_exact − 1 and `centre_entropy_ratio` = s/s_exact of the entropy function
/// s = (p + p∞)/ρ^γ (γ, p∞ of the gas at x0). Over the star region between
/// the two waves' inner edges [x_lo, x_hi] (half-width w about x0): `centre_layer_cells`,
/// the cells whose |ρ/ρ_exact − 1| exceeds `tol`, and `centre_layer_width` = that × Δx; and
/// `mid_star_density_error`, the mean |ρ/ρ_exact − 1| over the cells with ¼w < |x − x0| <
/// ¾w (the star state off the centre); `star_mean_density_error` = ∫ρ dx / ∫ρ_exact dx − 1
/// over [x_lo, x_hi] (each cell weighted by its overlap with it).
///
/// The point value ρ at x0 of a symmetric double rarefaction does not converge, in ICE as in
/// an exact-Riemann Godunov scheme; p there does. No mass crosses x0 (u_f = 0 there by
/// symmetry), so the gas at x0 at the end is the gas that sat at the velocity jump while it
/// was a cell wide and expanded by O(1) of its volume per step: its cell-averaged state
/// gained entropy then (as wall heating at a reflecting wall). A scheme without a length
/// scale gives the same discrete solution at step n, cell by cell, at every resolution, so
/// that entropy does not depend on Δx: `centre_entropy_ratio` settles to a fixed value
/// (1-2-3 problem: 3.742 in ICE at 800–3200 cells, 4.46 with MUSCL–Hancock Godunov, 5.52
/// first order) while `centre_pressure_error` → 0, so ρ → ρ* 3.742^(−1/γ) = 0.39 ρ* and
/// T → 2.57 T*. The error is carried by a fixed *mass*, about one initial cell ρ_L Δx,
/// which fills ρ_L/ρ* ≈ 46 cells of the star region per initial cell: `centre_layer_cells`
/// is a fixed count (~50, its width shrinking like h) once the star region holds more than
/// that mass (ρ* 2c*t = 0.0023, i.e. 0.23 initial cells at 100 cells, 1.8 at 800); below
/// ~400 cells the layer is the whole star region. The star region's mean converges whenever
/// the solution does in L1, since the layer's mass is O(Δx).
fn centre_metrics(
    cells: &[CellSample],
    ((x0, x_lo, x_hi), (gamma, p_inf)): ((f64, f64, f64), (f64, f64)),
    dx: f64,
    tol: f64,
    m: &mut Map<String, Value>,
) {
    let err = |c: &CellSample| (c.rho / c.rho_exact - 1.0).abs();
    let star: Vec<&CellSample> = cells.iter().filter(|c| c.x > x_lo && c.x < x_hi).collect();
    let layer = star.iter().filter(|c| err(c) > tol).count();
    m.insert("centre_layer_cells".into(), json!(layer));
    m.insert("centre_layer_width".into(), json!(layer as f64 * dx));
    let overlap =
        |c: &CellSample| ((c.x + 0.5 * dx).min(x_hi) - (c.x - 0.5 * dx).max(x_lo)).max(0.0);
    let (mass, mass_exact) = cells.iter().fold((0.0, 0.0), |(a, b), c| {
        let o = overlap(c);
        (a + o * c.rho, b + o * c.rho_exact)
    });
    if mass_exact > 0.0 {
        m.insert(
            "star_mean_density_error".into(),
            json!(mass / mass_exact - 1.0),
        );
    }
    let w = 0.5 * (x_hi - x_lo);
    let mid: Vec<f64> = star
        .iter()
        .filter(|c| (c.x - x0).abs() > 0.25 * w && (c.x - x0).abs() < 0.75 * w)
        .map(|c| err(c))
        .collect();
    if !mid.is_empty() {
        m.insert(
            "mid_star_density_error".into(),
            json!(mid.iter().sum::<f64>() / mid.len() as f64),
        );
    }
    let near: Vec<&CellSample> = cells
        .iter()
        .filter(|c| (c.x - x0).abs() <= 0.5 * dx * (1.0 + 1e-9))
        .collect();
    if near.is_empty() {
        return;
    }
    let k = near.len() as f64;
    let mean = |f: &dyn Fn(&CellSample) -> f64| near.iter().map(|c| f(c)).sum::<f64>() / k;
    let (rho, p) = (mean(&|c| c.rho), mean(&|c| c.p));
    let (rho_e, p_e) = (mean(&|c| c.rho_exact), mean(&|c| c.p_exact));
    m.insert("centre_density".into(), json!(rho));
    m.insert("centre_density_exact".into(), json!(rho_e));
    m.insert("centre_density_error".into(), json!(rho / rho_e - 1.0));
    m.insert(
        "centre_temperature_ratio".into(),
        json!((p / rho) / (p_e / rho_e)),
    );
    m.insert("centre_pressure_error".into(), json!(p / p_e - 1.0));
    // the entropy function (p + p∞)/ρ^γ of the gas at x0 against the exact one
    let entropy = |p: f64, rho: f64| (p + p_inf) / rho.powf(gamma);
    m.insert(
        "centre_entropy_ratio".into(),
        json!(entropy(p, rho) / entropy(p_e, rho_e)),
    );
}

/// `wall_*` metrics of a reflecting wall at the upper end of the tube, over the half of the
/// shocked region (between the exact reflected shock and the wall) next to the wall, which
/// keeps the shock's own structure out: `wall_layer_cells`,
/// the number of cells from the wall to the farthest one whose |ρ/ρ_exact − 1| exceeds
/// `tol` (0 if none), and `wall_layer_width` = that × Δx; `wall_peak_error`, the largest
/// |ρ/ρ_exact − 1| there; `wall_cell_density_error` = ρ/ρ_exact − 1 and
/// `wall_cell_temperature_ratio` = (p/ρ)/(p/ρ)_exact of the cell at the wall.
fn wall_metrics(cells: &[CellSample], shock_x: f64, dx: f64, tol: f64, m: &mut Map<String, Value>) {
    let Some(last) = cells.last() else {
        return;
    };
    // the wall: the upper face of the last cell
    let mid = 0.5 * (shock_x + last.x + 0.5 * dx);
    let shocked: Vec<&CellSample> = cells.iter().rev().take_while(|c| c.x > mid).collect();
    let Some(wall) = shocked.first() else {
        return;
    };
    let err = |c: &CellSample| (c.rho / c.rho_exact - 1.0).abs();
    let layer = shocked
        .iter()
        .rposition(|c| err(c) > tol)
        .map_or(0, |i| i + 1);
    let peak = shocked.iter().map(|c| err(c)).fold(0.0, f64::max);
    m.insert("wall_layer_cells".into(), json!(layer));
    m.insert("wall_layer_width".into(), json!(layer as f64 * dx));
    m.insert("wall_peak_error".into(), json!(peak));
    m.insert(
        "wall_cell_density_error".into(),
        json!(wall.rho / wall.rho_exact - 1.0),
    );
    m.insert(
        "wall_cell_temperature_ratio".into(),
        json!((wall.p / wall.rho) / (wall.p_exact / wall.rho_exact)),
    );
}

impl RiemannTube {
    /// From the scene's `[analysis]` table.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let p: TubeParams = params(scene)?;
        let exact = try_solve_stiffened(p.left.into(), p.right.into())
            .map_err(|m| SceneError::new("analysis.left", m))?;
        Ok(Self {
            x0: p.x0,
            exact,
            interface_cells: p.interface_cells,
            centre: p.centre,
            centre_tolerance: p.centre_tolerance,
            wall_tolerance: p.wall_tolerance,
        })
    }
}

impl RiemannTube {
    /// |u*|, or the larger initial speed if that is larger (u* = 0 in symmetric problems).
    fn velocity_scale(&self) -> f64 {
        let (l, r) = self.exact.shifted().states();
        self.exact
            .u_star()
            .abs()
            .max(l.u.abs())
            .max(r.u.abs())
            .max(f64::MIN_POSITIVE)
    }
}

impl Analysis for RiemannTube {
    fn observe(&mut self, _world: &World) {}
    fn observes_every_step(&self) -> bool {
        false
    }

    /// Nothing observed before the end: the state is empty.
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&())
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        super::decode_state::<()>(bytes)
    }

    fn finish(&mut self, world: &World) -> Map<String, Value> {
        let grid = &world.resource::<GridRes>().0;
        let t = world.resource::<SimClock>().time;
        let shared = world.get_resource::<SharedCells>();
        let mats = fluids(world);
        let vol = grid.cell_volume();
        // Per unit cross-section: Δx = V_c / A, with A the cross-section of the whole tube.
        let area = grid.num_interior_cells() as f64 * vol / (grid.cells[0] as f64 * grid.dx.x);
        let dx = vol / area;
        let (mut l1_rho, mut l1_u, mut l1_p) = (0.0, 0.0, 0.0);
        let (p_star, u_star) = (self.exact.p_star(), self.exact.u_star());
        let x_contact = self.x0 + u_star * t;
        // The star region between the two nonlinear waves, 4 cells in from each edge.
        let edge = |w: Wave, left: bool| match w {
            Wave::Shock { speed } => speed,
            Wave::Rarefaction { tail, .. } => tail,
        } + if left { 1.0 } else { -1.0 } * 4.0 * grid.dx.x / t.max(f64::MIN_POSITIVE);
        let (wl, wr) = self.exact.waves();
        let (xi_lo, xi_hi) = (edge(wl, true), edge(wr, false));
        let (mut star_n, mut star_du, mut star_dp) = (0usize, 0.0, 0.0);
        // Within the interface window: extreme values of p and u (the exact ones are p*, u*).
        let (mut p_lo, mut p_hi, mut u_lo, mut u_hi) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let mut nonfinite = 0usize;
        // the right-moving shock's position: where p last exceeds ½(p* + p_R) from the left
        let right_shock = match self.exact.waves().1 {
            Wave::Shock { speed } if t > 0.0 => Some(speed),
            _ => None,
        };
        let p_right = self.exact.sample(f64::INFINITY).2;
        let p_mid = 0.5 * (p_star + p_right);
        let mut shock_at: Option<f64> = None;
        let mut prev: Option<(f64, f64)> = None;
        let mut samples = Vec::new();
        for c in grid.interior_cells() {
            let x = grid.cell_center(grid.cell_ijk(c)).x;
            let (re, ue, pe) = if t > 0.0 {
                self.exact.sample((x - self.x0) / t)
            } else {
                self.exact.sample(if x < self.x0 {
                    f64::NEG_INFINITY
                } else {
                    f64::INFINITY
                })
            };
            let mass: f64 = mats.iter().map(|m| m.2.mass[c]).sum();
            let mom: f64 = mats.iter().map(|m| m.2.mass[c] * m.2.vel[c].x).sum();
            let rho = mass / vol;
            let u = if mass > 0.0 { mom / mass } else { 0.0 };
            let p = shared.map_or(f64::NAN, |s| s.press.get(c).copied().unwrap_or(f64::NAN));
            if !(rho.is_finite() && u.is_finite() && p.is_finite()) {
                nonfinite += 1;
            }
            if let Some((x_prev, p_prev)) = prev
                && p_prev > p_mid
                && p <= p_mid
            {
                shock_at = Some(x_prev + (p_prev - p_mid) / (p_prev - p) * (x - x_prev));
            }
            prev = Some((x, p));
            samples.push(CellSample {
                x,
                rho,
                p,
                rho_exact: re,
                p_exact: pe,
            });
            if t > 0.0 {
                let xi = (x - self.x0) / t;
                if xi > xi_lo && xi < xi_hi {
                    star_n += 1;
                    star_du += u - u_star;
                    star_dp += p - p_star;
                }
            }
            l1_rho += (rho - re).abs() * dx;
            l1_u += (u - ue).abs() * dx;
            l1_p += (p - pe).abs() * dx;
            if let Some(w) = self.interface_cells
                && (x - x_contact).abs() <= w as f64 * grid.dx.x
            {
                (p_lo, p_hi) = (p_lo.min(p), p_hi.max(p));
                (u_lo, u_hi) = (u_lo.min(u), u_hi.max(u));
            }
        }
        let mut m = Map::new();
        m.insert("l1_density".into(), json!(l1_rho));
        m.insert("l1_velocity".into(), json!(l1_u));
        m.insert("l1_pressure".into(), json!(l1_p));
        m.insert("exact_p_star".into(), json!(p_star));
        m.insert("exact_u_star".into(), json!(u_star));
        m.insert("time".into(), json!(t));
        m.insert("cells".into(), json!(grid.cells[0]));
        m.insert("nonfinite_cells".into(), json!(nonfinite));
        if let (Some(exact), Some(x_s)) = (right_shock, shock_at) {
            let speed = (x_s - self.x0) / t;
            m.insert("exact_shock_speed".into(), json!(exact));
            m.insert("shock_speed".into(), json!(speed));
            m.insert("shock_speed_error".into(), json!((speed - exact) / exact));
        }
        if star_n > 0 {
            let n = star_n as f64;
            m.insert(
                "star_velocity_error".into(),
                json!(star_du / n / self.velocity_scale()),
            );
            m.insert("star_pressure_error".into(), json!(star_dp / n / p_star));
        }
        if self.centre {
            // the star region: between the inner edges of the two waves
            let inner = |w: Wave| match w {
                Wave::Shock { speed } => speed,
                Wave::Rarefaction { tail, .. } => tail,
            };
            let (wl, wr) = self.exact.waves();
            let span = (self.x0, self.x0 + inner(wl) * t, self.x0 + inner(wr) * t);
            // the gas at x0 (left of the contact if u* ≥ 0), for its entropy
            let gas = (self.exact.shifted().gamma_at(0.0), self.exact.p_inf());
            let star = (span, gas);
            centre_metrics(&samples, star, grid.dx.x, self.centre_tolerance, &mut m);
        }
        if let (Some(tol), Wave::Shock { speed }) = (self.wall_tolerance, self.exact.waves().0) {
            wall_metrics(&samples, self.x0 + speed * t, grid.dx.x, tol, &mut m);
        }
        if self.interface_cells.is_some() {
            let u_scale = self.velocity_scale();
            m.insert(
                "interface_pressure_oscillation".into(),
                json!((p_hi - p_lo) / p_star),
            );
            m.insert(
                "interface_velocity_oscillation".into(),
                json!((u_hi - u_lo) / u_scale),
            );
            let p_err = (p_hi - p_star).abs().max((p_lo - p_star).abs()) / p_star;
            let u_err = (u_hi - u_star).abs().max((u_lo - u_star).abs()) / u_scale;
            m.insert("interface_pressure_error".into(), json!(p_err));
            m.insert("interface_velocity_error".into(), json!(u_err));
            m.insert("contact_position".into(), json!(x_contact));
        }
        m
    }
}

/// State of the previous observation of [`ExchangeRelaxation`].
#[derive(serde::Serialize, serde::Deserialize)]
struct Previous {
    /// Per interior cell: velocity gap u_1 − u_2 and temperature gap T_1 − T_2.
    du: Vec<f64>,
    dtemp: Vec<f64>,
    /// Per interior cell: λ_u and λ_T from the equilibration of that state.
    lambda_u: Vec<f64>,
    lambda_t: Vec<f64>,
    /// Per interior cell: both velocities and both bulk densities ρ̄ = θ/v (for the drag heat).
    vel: Vec<[f64; 2]>,
    rho_bar: Vec<[f64; 2]>,
}

/// The temperature rise of both materials from the drag heat of one step, for velocities
/// u → u': the kinetic energy the two lose per unit volume, ½Σ ρ̄_r (u_r² − u_r'²), shared
/// by mass fraction (as the cell's fused pass shares what is left of the pressure work and
/// kinetic energy), so both rise by that energy over (Σ ρ̄) c_v,r.
fn drag_heating(rho_bar: [f64; 2], cv: [f64; 2], u: [f64; 2], u_new: [f64; 2]) -> [f64; 2] {
    let lost: f64 = (0..2)
        .map(|r| 0.5 * rho_bar[r] * (u[r] * u[r] - u_new[r] * u_new[r]))
        .sum();
    let per_mass = lost / (rho_bar[0] + rho_bar[1]);
    std::array::from_fn(|r| per_mass / cv[r])
}

/// Uniform two-material relaxation by the implicit exchange.
pub struct ExchangeRelaxation {
    k_mom: f64,
    k_heat: f64,
    /// c_v of both materials (J/(kg·K)).
    cv: [f64; 2],
    eos: Vec<MaterialEos>,
    p_ref: f64,
    prev: Option<Previous>,
    du0: f64,
    dtemp0: f64,
    err_u: f64,
    err_t: f64,
    overshoot: f64,
    totals0: Option<(f64, f64, f64, f64)>,
    steps: u64,
    equilibration_failures: usize,
}

impl ExchangeRelaxation {
    /// From the scene: two fluid materials and their exchange coefficients.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        if scene.materials.len() != 2 {
            return Err(SceneError::new(
                "materials",
                "exchange_relaxation needs exactly two materials",
            ));
        }
        let mut eos = Vec::new();
        for (i, m) in scene.materials.iter().enumerate() {
            if m.eos.is_none() {
                return Err(SceneError::new(
                    format!("materials[{i}].eos"),
                    "exchange_relaxation needs fluids",
                ));
            }
            eos.push(MaterialEos::Fluid(
                ModelRegistry::default().fluid_eos(i, m)?,
            ));
        }
        let coef = |v: &Vec<f64>| v.first().copied().unwrap_or(0.0);
        Ok(Self {
            k_mom: coef(&scene.exchange.momentum),
            k_heat: coef(&scene.exchange.heat),
            cv: [
                scene.materials[0].specific_heat,
                scene.materials[1].specific_heat,
            ],
            eos,
            p_ref: scene.reference_pressure,
            prev: None,
            du0: 0.0,
            dtemp0: 0.0,
            err_u: 0.0,
            err_t: 0.0,
            overshoot: 0.0,
            totals0: None,
            steps: 0,
            equilibration_failures: 0,
        })
    }

    /// (momentum, internal energy, kinetic energy, Σ M|u|) over the interior cells.
    fn totals(world: &World) -> (f64, f64, f64, f64) {
        let grid = &world.resource::<GridRes>().0;
        let (mut mom, mut e_int, mut e_kin, mut abs_mom) = (0.0, 0.0, 0.0, 0.0);
        for (_, cv, f) in fluids(world) {
            for c in grid.interior_cells() {
                let (m, u) = (f.mass[c], f.vel[c].x);
                mom += m * u;
                abs_mom += (m * u).abs();
                e_int += m * cv * f.temp[c];
                e_kin += 0.5 * m * u * u;
            }
        }
        (mom, e_int, e_kin, abs_mom)
    }

    fn snapshot(&mut self, world: &World) -> Previous {
        let grid = &world.resource::<GridRes>().0;
        let mats = fluids(world);
        let vol = grid.cell_volume();
        let shared = world.get_resource::<SharedCells>();
        let n = grid.num_interior_cells();
        let mut prev = Previous {
            du: Vec::with_capacity(n),
            dtemp: Vec::with_capacity(n),
            lambda_u: Vec::with_capacity(n),
            lambda_t: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            rho_bar: Vec::with_capacity(n),
        };
        let cv = [mats[0].1, mats[1].1];
        for c in grid.interior_cells() {
            let (a, b) = (mats[0].2, mats[1].2);
            prev.du.push(a.vel[c].x - b.vel[c].x);
            prev.dtemp.push(a.temp[c] - b.temp[c]);
            let mass = [a.mass[c], b.mass[c]];
            let sp_vol = [a.sp_vol[c], b.sp_vol[c]];
            let temp = [a.temp[c], b.temp[c]];
            let guess = shared
                .and_then(|s| s.press.get(c).copied())
                .unwrap_or(self.p_ref);
            let cell = EquilibriumCell {
                eos: &self.eos,
                mass: &mass,
                sp_vol: &sp_vol,
                temp: &temp,
                cell_volume: vol,
                p_ref: self.p_ref,
            };
            let (theta, v) = match equilibrate(&cell, guess) {
                Ok(r) => (
                    [r.vol_frac[0], r.vol_frac[1]],
                    [1.0 / r.rho_micro[0], 1.0 / r.rho_micro[1]],
                ),
                Err(_) => {
                    self.equilibration_failures += 1;
                    ([f64::NAN; 2], [f64::NAN; 2])
                }
            };
            prev.vel.push([a.vel[c].x, b.vel[c].x]);
            prev.rho_bar.push([theta[0] / v[0], theta[1] / v[1]]);
            prev.lambda_u
                .push(self.k_mom * (theta[1] * v[0] + theta[0] * v[1]));
            prev.lambda_t
                .push(self.k_heat * (theta[1] * v[0] / cv[0] + theta[0] * v[1] / cv[1]));
        }
        prev
    }
}

/// What [`ExchangeRelaxation`] has observed, as a checkpoint carries it.
type RelaxationState = (
    Option<Previous>,
    f64,
    f64,
    f64,
    f64,
    f64,
    Option<(f64, f64, f64, f64)>,
    u64,
    usize,
);

impl Analysis for ExchangeRelaxation {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(
            &self.prev,
            &self.du0,
            &self.dtemp0,
            &self.err_u,
            &self.err_t,
            &self.overshoot,
            &self.totals0,
            &self.steps,
            &self.equilibration_failures,
        ))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (prev, du0, dtemp0, err_u, err_t, overshoot, totals0, steps, equilibration_failures): RelaxationState = super::decode_state(bytes)?;
        self.prev = prev;
        self.du0 = du0;
        self.dtemp0 = dtemp0;
        self.err_u = err_u;
        self.err_t = err_t;
        self.overshoot = overshoot;
        self.totals0 = totals0;
        self.steps = steps;
        self.equilibration_failures = equilibration_failures;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        if fluids(world).len() != 2 {
            return;
        }
        let dt = world.resource::<SimClock>().dt;
        let now = self.snapshot(world);
        match &self.prev {
            None => {
                let (mom, e_int, e_kin, abs_mom) = Self::totals(world);
                self.totals0 = Some((mom, e_int, e_kin, abs_mom));
                self.du0 = now.du.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
                self.dtemp0 = now.dtemp.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            }
            Some(prev) => {
                self.steps += 1;
                let cv = self.cv;
                for i in 0..now.du.len() {
                    let fu = 1.0 / (1.0 + prev.lambda_u[i] * dt);
                    let ft = 1.0 / (1.0 + prev.lambda_t[i] * dt);
                    // The drag heat is added before the heat exchange relaxes the gap.
                    let heat = drag_heating(prev.rho_bar[i], cv, prev.vel[i], now.vel[i]);
                    let heated_gap = prev.dtemp[i] + heat[0] - heat[1];
                    for (gap, gap_prev, factor, gap0, err) in [
                        (now.du[i], prev.du[i], fu, self.du0, &mut self.err_u),
                        (now.dtemp[i], heated_gap, ft, self.dtemp0, &mut self.err_t),
                    ] {
                        if gap0 == 0.0 {
                            continue;
                        }
                        *err = err.max((gap - factor * gap_prev).abs() / gap0);
                        if gap_prev != 0.0 && gap != 0.0 && gap.signum() != gap_prev.signum() {
                            self.overshoot = self.overshoot.max(gap.abs() / gap0);
                        }
                    }
                }
            }
        }
        self.prev = Some(now);
    }

    fn finish(&mut self, world: &World) -> Map<String, Value> {
        let mut m = Map::new();
        let (mom, e_int, e_kin, abs_mom) = Self::totals(world);
        let (mom0, e_int0, e_kin0, abs_mom0) = self.totals0.unwrap_or((mom, e_int, e_kin, abs_mom));
        let gaps = self.prev.as_ref().map(|p| {
            (
                p.du.iter().fold(0.0_f64, |a, x| a.max(x.abs())),
                p.dtemp.iter().fold(0.0_f64, |a, x| a.max(x.abs())),
            )
        });
        // null (NaN) if the reference λ could not be computed in some cell.
        let err = if self.equilibration_failures > 0 {
            f64::NAN
        } else {
            self.err_u.max(self.err_t)
        };
        m.insert("decay_factor_error".into(), json!(err));
        m.insert("velocity_decay_error".into(), json!(self.err_u));
        m.insert("temperature_decay_error".into(), json!(self.err_t));
        m.insert("overshoot".into(), json!(self.overshoot));
        m.insert(
            "momentum_relative_change".into(),
            json!((mom - mom0).abs() / abs_mom0.max(f64::MIN_POSITIVE)),
        );
        m.insert(
            "energy_relative_change".into(),
            json!((e_int + e_kin - e_int0 - e_kin0) / (e_int0 + e_kin0)),
        );
        m.insert(
            "kinetic_energy_relative_change".into(),
            json!(if e_kin0 > 0.0 {
                (e_kin - e_kin0) / e_kin0
            } else {
                0.0
            }),
        );
        m.insert("steps_observed".into(), json!(self.steps));
        m.insert(
            "equilibration_failures".into(),
            json!(self.equilibration_failures),
        );
        if let Some((du, dtemp)) = gaps {
            m.insert(
                "final_velocity_gap_ratio".into(),
                json!(du / self.du0.max(f64::MIN_POSITIVE)),
            );
            m.insert(
                "final_temperature_gap_ratio".into(),
                json!(dtemp / self.dtemp0.max(f64::MIN_POSITIVE)),
            );
        }
        m
    }
}
