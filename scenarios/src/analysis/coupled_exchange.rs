//! [`AdiabaticCompression`] (F1), [`UniformTranslation`] (F3) and the uniform solid–gas exchange boxes (`type = "solid_gas_relaxation"`, validation.md §2C
//! F4 and F5): one solid (MPM) and one gas in every cell of a window, where only the implicit
//! exchange of step 10 acts. The solid's state is read from its particles (binned by cell),
//! not from its cell fields, so the test covers the way there and back: nodes → cells in
//! step 1, the exchange increment cells → nodes → particles in steps 10 and 13.
//!
//! Backward Euler on the two-material exchange, q'_s = q_s + β_sg (q'_g − q'_s) and
//! q'_g = q_g + β_gs (q'_s − q'_g), gives for the gap (subtract the two)
//! (q'_s − q'_g)(1 + β_sg + β_gs) = q_s − q_g: the gap shrinks by exactly 1/(1 + λΔt) per
//! step, with λΔt = β_sg + β_gs. For momentum (exchange K per unit volume, K θ_s θ_g Δu, on
//! the phase's bulk density θ/v) β_sg = Δt K θ_g v_s, so λ = K(θ_g v_s + θ_s v_g); for heat
//! (H θ_s θ_g ΔT on ρ̄ c) λ = H(θ_g v_s/c_s + θ_s v_g/c_g) = H(θ_g/(ρ_s c_s) + θ_s/(ρ_g c_g)).
//! θ and v are those of the equilibration at the start of the step, recomputed here from the
//! observed state (the particles' mass per cell, the gas's cell fields) with the
//! equilibration kernel. One exchange at a time (momentum or heat; with both, the drag heat
//! would enter the temperature gap).
//!
//! Metrics: `decay_factor_error` = max over steps and window cells of
//! |Δq_{n+1} − Δq_n/(1 + λ_n Δt_n)|/|Δq_0|, `overshoot` (largest gap of reversed sign),
//! `monotone_violation` (largest growth of |Δq| in a step), `bound_violation` (largest
//! excursion of either material outside the initial [q_min, q_max]), all relative to |Δq_0|;
//! `final_gap_ratio`; `momentum_relative_change` (Σ over the window of m_s u_s + M_g u_g,
//! relative to the initial Σ|m u|; null if that is 0), `energy_relative_change` (the whole box: Σ_p m_p (c_s T_p + ½u_p²) +
//! Σ_c M_g (c_g T_g + ½u_g²)), `internal_energy_relative_change` (the c T part only), and the
//! window's uniformity over the run, `window_gap_spread` (max − min of Δq over the window,
//! relative to |Δq_0|) and `window_pressure_spread` (relative to the mean).

use super::{Analysis, params};
use bevy_ecs::world::World;
use mpmice_engine::components::{CellFields, Material, Particles, SharedCells};
use mpmice_engine::error::SceneError;
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::Scene;
use mpmice_systems::eos::MaterialEos;
use mpmice_systems::ice::equilibrium::{EquilibriumCell, equilibrate};
use mpmice_systems::models::ModelRegistry;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RelaxationParams {
    solid: usize,
    gas: usize,
    /// [x_lo, x_hi] (m): the cells whose centres lie inside are checked (default: all).
    #[serde(default)]
    window: Option<[f64; 2]>,
}

/// Which exchange the box relaxes by.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Momentum,
    Heat,
}

/// One observation of the window cells.
#[derive(Serialize, Deserialize)]
struct State {
    /// Per window cell: (q_s, q_g) — velocity along x or temperature.
    q: Vec<[f64; 2]>,
    /// Per window cell: λ from the equilibration of this state (NaN if it failed).
    lambda: Vec<f64>,
    /// Σ over the window of m_s u_s + M_g u_g, and of |m_s u_s| + |M_g u_g|.
    momentum: (f64, f64),
    /// Σ_p m_p (c_s T_p + ½u²) + Σ_c M (c_g T + ½u²), and its internal part.
    energy: (f64, f64),
    /// Largest and smallest pressure over the window, and the mean.
    press: (f64, f64, f64),
}

/// Uniform solid–gas relaxation (see the module doc).
pub struct SolidGasRelaxation {
    solid: usize,
    gas: usize,
    window: Option<[f64; 2]>,
    kind: Kind,
    coef: f64,
    cv: [f64; 2],
    eos: Vec<MaterialEos>,
    p_ref: f64,
    first: Option<State>,
    prev: Option<State>,
    err: f64,
    overshoot: f64,
    monotone: f64,
    bound: f64,
    gap_spread: f64,
    press_spread: f64,
    steps: u64,
    failures: usize,
}

impl SolidGasRelaxation {
    /// From the scene: a solid and a gas material, one exchange coefficient.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let p: RelaxationParams = params(scene)?;
        let mats = &scene.materials;
        if mats.len() != 2 || p.solid > 1 || p.gas > 1 || p.solid == p.gas {
            return Err(SceneError::new(
                "analysis",
                "solid_gas_relaxation needs two materials: `solid` and `gas` are 0 and 1",
            ));
        }
        let reg = ModelRegistry::default();
        if mats[p.solid].model.is_none() {
            return Err(SceneError::new(
                format!("materials[{}].model", p.solid),
                "solid_gas_relaxation: `solid` must be a solid",
            ));
        }
        let mut eos = vec![MaterialEos::Solid(
            reg.solid_model(p.solid, &mats[p.solid])?.eos,
        )];
        eos.push(MaterialEos::Fluid(reg.fluid_eos(p.gas, &mats[p.gas])?));
        let coef = |v: &Vec<f64>| v.first().copied().unwrap_or(0.0);
        let effects = scene.effect_set();
        let k = if effects.has(mpmice_engine::effects::Effect::MomentumExchange) {
            coef(&scene.exchange.momentum)
        } else {
            0.0
        };
        let h = if effects.has(mpmice_engine::effects::Effect::HeatExchange) {
            coef(&scene.exchange.heat)
        } else {
            0.0
        };
        let (kind, coef) = match (k > 0.0, h > 0.0) {
            (true, false) => (Kind::Momentum, k),
            (false, true) => (Kind::Heat, h),
            _ => {
                return Err(SceneError::new(
                    "exchange",
                    "solid_gas_relaxation checks one exchange: exactly one of momentum and heat must be on and > 0",
                ));
            }
        };
        Ok(Self {
            solid: p.solid,
            gas: p.gas,
            window: p.window,
            kind,
            coef,
            cv: [mats[p.solid].specific_heat, mats[p.gas].specific_heat],
            eos,
            p_ref: scene.reference_pressure,
            first: None,
            prev: None,
            err: 0.0,
            overshoot: 0.0,
            monotone: 0.0,
            bound: 0.0,
            gap_spread: 0.0,
            press_spread: 0.0,
            steps: 0,
            failures: 0,
        })
    }

    /// The state of the window now (None before the materials exist).
    fn observe_state(&mut self, world: &World) -> Option<State> {
        let grid = &world.get_resource::<GridRes>()?.0;
        let (mut particles, mut solid_cells, mut gas) = (None, None, None);
        for e in world.iter_entities() {
            let Some(m) = e.get::<Material>() else {
                continue;
            };
            if m.index == self.solid {
                particles = e.get::<Particles>();
                solid_cells = e.get::<CellFields>();
            } else if m.index == self.gas {
                gas = e.get::<CellFields>();
            }
        }
        let (p, sc, g) = (particles?, solid_cells?, gas?);
        let press = &world.get_resource::<SharedCells>()?.press;
        let n = grid.num_cells();
        // the solid per cell from its particles: Σ m, Σ m u, Σ m T
        let mut ms = vec![[0.0; 3]; n];
        let [cs, cg] = self.cv;
        let (mut e_tot, mut e_int) = (0.0, 0.0);
        for i in 0..p.len() {
            let mut ijk = [0usize; 3];
            for (d, v) in ijk.iter_mut().enumerate().take(grid.dim) {
                *v = grid.cell_of(p.x[i][d], d).clamp(1, grid.cells[d] as isize) as usize;
            }
            let c = grid.cell_index(ijk[0], ijk[1], ijk[2]);
            let (m, u) = (p.mass[i], p.v[i]);
            ms[c][0] += m;
            ms[c][1] += m * u.x;
            ms[c][2] += m * p.temp[i];
            e_int += m * cs * p.temp[i];
            e_tot += m * (cs * p.temp[i] + 0.5 * u.length_squared());
        }
        for c in grid.interior_cells() {
            let (m, u) = (g.mass[c], g.vel[c]);
            e_int += m * cg * g.temp[c];
            e_tot += m * (cg * g.temp[c] + 0.5 * u.length_squared());
        }
        let vol = grid.cell_volume();
        let mut st = State {
            q: Vec::new(),
            lambda: Vec::new(),
            momentum: (0.0, 0.0),
            energy: (e_tot, e_int),
            press: (f64::NEG_INFINITY, f64::INFINITY, 0.0),
        };
        let mut count = 0usize;
        for c in grid.interior_cells() {
            let x = grid.cell_center(grid.cell_ijk(c)).x;
            if let Some([lo, hi]) = self.window
                && !(x >= lo && x <= hi)
            {
                continue;
            }
            let [m_s, mu_s, mt_s] = ms[c];
            if m_s <= 0.0 {
                continue;
            }
            let (u_s, t_s) = (mu_s / m_s, mt_s / m_s);
            let (m_g, u_g, t_g) = (g.mass[c], g.vel[c].x, g.temp[c]);
            st.q.push(match self.kind {
                Kind::Momentum => [u_s, u_g],
                Kind::Heat => [t_s, t_g],
            });
            st.momentum.0 += mu_s + m_g * u_g;
            st.momentum.1 += mu_s.abs() + (m_g * u_g).abs();
            let pc = press[c];
            st.press = (st.press.0.max(pc), st.press.1.min(pc), st.press.2 + pc);
            count += 1;
            let mass = [m_s, m_g];
            let sp_vol = [sc.sp_vol[c], g.sp_vol[c]];
            let temp = [t_s, t_g];
            let cell = EquilibriumCell {
                eos: &self.eos,
                mass: &mass,
                sp_vol: &sp_vol,
                temp: &temp,
                cell_volume: vol,
                p_ref: self.p_ref,
            };
            st.lambda.push(match equilibrate(&cell, pc) {
                Ok(r) => {
                    let (th_s, th_g) = (r.vol_frac[0], r.vol_frac[1]);
                    let (v_s, v_g) = (1.0 / r.rho_micro[0], 1.0 / r.rho_micro[1]);
                    match self.kind {
                        Kind::Momentum => self.coef * (th_g * v_s + th_s * v_g),
                        Kind::Heat => self.coef * (th_g * v_s / cs + th_s * v_g / cg),
                    }
                }
                Err(_) => {
                    self.failures += 1;
                    f64::NAN
                }
            });
        }
        st.press.2 /= count.max(1) as f64;
        Some(st)
    }
}

/// Largest minus smallest of `x`.
fn spread(x: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = x.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    hi - lo
}

impl Analysis for SolidGasRelaxation {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(
            (&self.first, &self.prev),
            (self.err, self.overshoot, self.monotone, self.bound),
            (
                self.gap_spread,
                self.press_spread,
                self.steps,
                self.failures,
            ),
        ))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        type Saved = (
            (Option<State>, Option<State>),
            (f64, f64, f64, f64),
            (f64, f64, u64, usize),
        );
        let ((first, prev), (err, overshoot, monotone, bound), (gap, press, steps, failures)): Saved =
            super::decode_state(bytes)?;
        (self.first, self.prev) = (first, prev);
        (self.err, self.overshoot, self.monotone, self.bound) = (err, overshoot, monotone, bound);
        (
            self.gap_spread,
            self.press_spread,
            self.steps,
            self.failures,
        ) = (gap, press, steps, failures);
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let Some(now) = self.observe_state(world) else {
            return;
        };
        let dt = world.resource::<SimClock>().dt;
        let gap0 = match &self.first {
            Some(f) => f.q.iter().fold(0.0_f64, |a, q| a.max((q[0] - q[1]).abs())),
            None => now
                .q
                .iter()
                .fold(0.0_f64, |a, q| a.max((q[0] - q[1]).abs())),
        };
        let scale = gap0.max(f64::MIN_POSITIVE);
        self.gap_spread = self
            .gap_spread
            .max(spread(now.q.iter().map(|q| q[0] - q[1])) / scale);
        self.press_spread = self
            .press_spread
            .max((now.press.0 - now.press.1) / now.press.2.abs());
        if let (Some(prev), Some(first)) = (&self.prev, &self.first) {
            self.steps += 1;
            for i in 0..now.q.len().min(prev.q.len()) {
                let (gap, gap_prev) = (now.q[i][0] - now.q[i][1], prev.q[i][0] - prev.q[i][1]);
                let factor = 1.0 / (1.0 + prev.lambda[i] * dt);
                self.err = self.err.max((gap - factor * gap_prev).abs() / scale);
                if gap != 0.0 && gap_prev != 0.0 && gap.signum() != gap_prev.signum() {
                    self.overshoot = self.overshoot.max(gap.abs() / scale);
                }
                self.monotone = self.monotone.max((gap.abs() - gap_prev.abs()) / scale);
                let q0 = first.q[i];
                let (lo, hi) = (q0[0].min(q0[1]), q0[0].max(q0[1]));
                for q in now.q[i] {
                    self.bound = self.bound.max((lo - q).max(q - hi) / scale);
                }
            }
        }
        if self.first.is_none() {
            self.first = Some(State {
                q: now.q.clone(),
                lambda: now.lambda.clone(),
                momentum: now.momentum,
                energy: now.energy,
                press: now.press,
            });
        }
        self.prev = Some(now);
    }

    fn finish(&mut self, _world: &World) -> Map<String, Value> {
        let mut m = Map::new();
        let (Some(first), Some(last)) = (&self.first, &self.prev) else {
            return m;
        };
        let gap = |s: &State| s.q.iter().fold(0.0_f64, |a, q| a.max((q[0] - q[1]).abs()));
        let err = if self.failures > 0 {
            f64::NAN
        } else {
            self.err
        };
        m.insert("decay_factor_error".into(), json!(err));
        m.insert("overshoot".into(), json!(self.overshoot));
        m.insert("monotone_violation".into(), json!(self.monotone.max(0.0)));
        m.insert("bound_violation".into(), json!(self.bound.max(0.0)));
        m.insert("initial_gap".into(), json!(gap(first)));
        m.insert(
            "final_gap_ratio".into(),
            json!(gap(last) / gap(first).max(f64::MIN_POSITIVE)),
        );
        // null where nothing moved at the start (no momentum scale)
        let momentum_change = if first.momentum.1 > 0.0 {
            (last.momentum.0 - first.momentum.0).abs() / first.momentum.1
        } else {
            f64::NAN
        };
        m.insert("momentum_relative_change".into(), json!(momentum_change));
        m.insert(
            "energy_relative_change".into(),
            json!((last.energy.0 - first.energy.0) / first.energy.0),
        );
        m.insert(
            "internal_energy_relative_change".into(),
            json!((last.energy.1 - first.energy.1) / first.energy.1),
        );
        m.insert("window_gap_spread".into(), json!(self.gap_spread));
        m.insert("window_pressure_spread".into(), json!(self.press_spread));
        m.insert("window_cells".into(), json!(last.q.len()));
        m.insert("steps_observed".into(), json!(self.steps));
        m.insert("equilibration_failures".into(), json!(self.failures));
        m
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TranslationParams {
    /// The common velocity u₀ (m/s).
    velocity: [f64; 3],
    /// The solid whose centroid must translate by u₀t.
    solid: usize,
}

/// Uniform translation of solids and fluids at one velocity (`type = "uniform_translation"`,
/// validation.md §2C F3): over every observation, `max_particle_velocity_error` (max_p
/// |v_p − u₀|/|u₀|), `max_cell_velocity_error` (every fluid cell, and every cell where a
/// solid has more than 1e-6 of a full cell's mass), `max_pressure_error` (max |P − P̄₀|/P̄₀
/// over interior cells, P̄₀ the initial mean; where and when: `max_pressure_error_x`,
/// `max_pressure_error_time`; `max_pressure_error_fluid_cells` over the cells where the
/// fluids hold at least 1e-3 of the volume); at the end `centroid_error` (m: the solid's
/// particle centroid against x̄₀ + u₀t) and `centroid_relative_error` (over |u₀|t),
/// `mass_change` per material (particles of a solid, interior cells of a fluid) and
/// `momentum_relative_change` (particles + fluid cells).
pub struct UniformTranslation {
    u0: glam::DVec3,
    solid: usize,
    p0: Option<f64>,
    x0: Option<glam::DVec3>,
    start: Option<(Vec<f64>, glam::DVec3)>,
    particle_err: f64,
    cell_err: f64,
    press_err: f64,
    /// Where and when the largest pressure error was seen: (x (m), t (s)).
    press_err_at: (f64, f64),
    /// The largest pressure error over cells where the fluids hold ≥ 1e-3 of the volume.
    press_err_fluid: f64,
    /// Per cell, Σ θ of the fluids (work array of `observe`).
    fluid_theta: Vec<f64>,
}

impl UniformTranslation {
    /// From the scene's `[analysis]` table.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let p: TranslationParams = params(scene)?;
        let u0 = glam::DVec3::from_array(p.velocity);
        if !u0.is_finite() || u0.length() == 0.0 {
            return Err(SceneError::new(
                "analysis.velocity",
                "uniform_translation needs a non-zero, finite velocity",
            ));
        }
        if scene
            .materials
            .get(p.solid)
            .is_none_or(|m| m.model.is_none())
        {
            return Err(SceneError::new(
                "analysis.solid",
                "uniform_translation: `solid` must be the index of a solid material",
            ));
        }
        Ok(Self {
            u0,
            solid: p.solid,
            p0: None,
            x0: None,
            start: None,
            particle_err: 0.0,
            cell_err: 0.0,
            press_err: 0.0,
            press_err_at: (f64::NAN, f64::NAN),
            press_err_fluid: 0.0,
            fluid_theta: Vec::new(),
        })
    }

    /// (mass per material, total momentum) and the solid's particle centroid.
    fn totals(&self, world: &World) -> (Vec<f64>, glam::DVec3, glam::DVec3) {
        let grid = &world.resource::<GridRes>().0;
        let (mut masses, mut mom, mut centroid) = (Vec::new(), glam::DVec3::ZERO, None);
        for e in world.iter_entities() {
            let Some(mat) = e.get::<Material>() else {
                continue;
            };
            if masses.len() <= mat.index {
                masses.resize(mat.index + 1, 0.0);
            }
            if let Some(p) = e.get::<Particles>() {
                let (mut m, mut mx) = (0.0, glam::DVec3::ZERO);
                for i in 0..p.len() {
                    m += p.mass[i];
                    mx += p.mass[i] * p.x[i];
                    mom += p.mass[i] * p.v[i];
                }
                masses[mat.index] = m;
                if mat.index == self.solid {
                    centroid = Some(mx / m);
                }
            } else if let Some(cf) = e.get::<CellFields>() {
                let mut m = 0.0;
                for c in grid.interior_cells() {
                    m += cf.mass[c];
                    mom += cf.mass[c] * cf.vel[c];
                }
                masses[mat.index] = m;
            }
        }
        (masses, mom, centroid.unwrap_or(glam::DVec3::NAN))
    }
}

impl Analysis for UniformTranslation {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(
            (self.p0, self.x0, &self.start),
            (self.particle_err, self.cell_err, self.press_err),
            (self.press_err_at, self.press_err_fluid),
        ))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        type Saved = (
            (
                Option<f64>,
                Option<glam::DVec3>,
                Option<(Vec<f64>, glam::DVec3)>,
            ),
            (f64, f64, f64),
            ((f64, f64), f64),
        );
        let ((p0, x0, start), (particle, cell, press), (press_at, press_fluid)): Saved =
            super::decode_state(bytes)?;
        (self.p0, self.x0, self.start) = (p0, x0, start);
        (self.particle_err, self.cell_err, self.press_err) = (particle, cell, press);
        (self.press_err_at, self.press_err_fluid) = (press_at, press_fluid);
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let Some(grid) = world.get_resource::<GridRes>() else {
            return;
        };
        let grid = &grid.0;
        let Some(press) = world.get_resource::<SharedCells>().map(|s| &s.press) else {
            return;
        };
        let u_scale = self.u0.length();
        self.fluid_theta.iter_mut().for_each(|t| *t = 0.0);
        let full = 1e-6 * grid.cell_volume();
        for e in world.iter_entities() {
            let Some(mat) = e.get::<Material>() else {
                continue;
            };
            if let Some(p) = e.get::<Particles>() {
                for v in &p.v {
                    self.particle_err = self.particle_err.max((*v - self.u0).length() / u_scale);
                }
            }
            if let Some(cf) = e.get::<CellFields>() {
                let solid = e.get::<Particles>().is_some();
                if !solid {
                    self.fluid_theta.resize(grid.num_cells(), 0.0);
                    for c in grid.interior_cells() {
                        self.fluid_theta[c] += cf.vol_frac[c];
                    }
                }
                for c in grid.interior_cells() {
                    if !solid || cf.mass[c] > full * mat.density {
                        let err = (cf.vel[c] - self.u0).length() / u_scale;
                        self.cell_err = self.cell_err.max(err);
                    }
                }
            }
        }
        let p0 = *self.p0.get_or_insert_with(|| {
            grid.interior_cells().map(|c| press[c]).sum::<f64>() / grid.num_interior_cells() as f64
        });
        let t = world.resource::<SimClock>().time;
        for c in grid.interior_cells() {
            let err = (press[c] - p0).abs() / p0;
            if self.fluid_theta.get(c).is_some_and(|&t| t >= 1e-3) {
                self.press_err_fluid = self.press_err_fluid.max(err);
            }
            if err > self.press_err {
                self.press_err = err;
                self.press_err_at = (grid.cell_center(grid.cell_ijk(c)).x, t);
            }
        }
        if self.start.is_none() {
            let (m, mom, x) = self.totals(world);
            self.start = Some((m, mom));
            self.x0 = Some(x);
        }
    }

    fn finish(&mut self, world: &World) -> Map<String, Value> {
        let mut out = Map::new();
        let t = world.resource::<SimClock>().time;
        let (masses, mom, x) = self.totals(world);
        let (m0, mom0) = self.start.clone().unwrap_or((masses.clone(), mom));
        let x0 = self.x0.unwrap_or(x);
        let shift = self.u0 * t;
        let centroid_err = (x - x0 - shift).length();
        out.insert(
            "max_particle_velocity_error".into(),
            json!(self.particle_err),
        );
        out.insert("max_cell_velocity_error".into(), json!(self.cell_err));
        out.insert("max_pressure_error".into(), json!(self.press_err));
        out.insert(
            "max_pressure_error_fluid_cells".into(),
            json!(self.press_err_fluid),
        );
        out.insert("max_pressure_error_x".into(), json!(self.press_err_at.0));
        out.insert("max_pressure_error_time".into(), json!(self.press_err_at.1));
        out.insert("centroid_error".into(), json!(centroid_err));
        out.insert(
            "centroid_relative_error".into(),
            json!(centroid_err / shift.length().max(f64::MIN_POSITIVE)),
        );
        out.insert("translation".into(), json!(shift.length()));
        let dm: Vec<f64> = masses
            .iter()
            .zip(&m0)
            .map(|(m, m0)| (m - m0) / m0)
            .collect();
        out.insert("mass_change".into(), json!(dm));
        out.insert(
            "momentum_relative_change".into(),
            json!((mom - mom0).length() / mom0.length().max(f64::MIN_POSITIVE)),
        );
        out
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CompressionParams {
    /// The compressed ideal gas.
    gas: usize,
    /// Its γ.
    gamma: f64,
    /// The piston (a solid): its face gives the column length from the particles.
    solid: usize,
}

/// Slow compression of an ideal-gas column (`type = "adiabatic_compression"`, validation.md
/// §2C F1). Every step: the gas's volume V = Σ_c M v, its mass-weighted temperature T̄ and
/// pressure p̄ = Σ_c M (γ − 1) c_v T/v / Σ M, against the isentrope through the initial state,
/// T₀(V₀/V)^(γ−1) and p₀(V₀/V)^γ. Metrics: `temperature_error`, `pressure_error` (max over
/// the run of |T̄/T_s − 1|, |p̄/p_s − 1|), `final_temperature_error`, `final_pressure_error`,
/// `volume_ratio` (V/V₀ at the end), `piston_length_ratio` (L/L₀ from the piston's lowest
/// particle face, x_min − half a particle spacing) and `length_mismatch` (|V/V₀ − L/L₀|).
pub struct AdiabaticCompression {
    gas: usize,
    gamma: f64,
    solid: usize,
    cv: f64,
    half_spacing: f64,
    initial: Option<(f64, f64, f64, f64)>,
    last: (f64, f64, f64, f64),
    t_err: f64,
    p_err: f64,
}

impl AdiabaticCompression {
    /// From the scene's `[analysis]` table.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let p: CompressionParams = params(scene)?;
        let gas = scene.materials.get(p.gas).filter(|m| m.eos.is_some());
        let Some(gas) = gas else {
            return Err(SceneError::new(
                "analysis.gas",
                "adiabatic_compression: `gas` must be the index of a fluid material",
            ));
        };
        let Some(solid) = scene.materials.get(p.solid).filter(|m| m.model.is_some()) else {
            return Err(SceneError::new(
                "analysis.solid",
                "adiabatic_compression: `solid` must be the index of a solid material",
            ));
        };
        if !(p.gamma > 1.0 && p.gamma.is_finite()) {
            return Err(SceneError::new(
                "analysis.gamma",
                format!("must be > 1, got {}", p.gamma),
            ));
        }
        let grid = scene.grid();
        Ok(Self {
            gas: p.gas,
            gamma: p.gamma,
            solid: p.solid,
            cv: gas.specific_heat,
            half_spacing: 0.5 * grid.dx.x / solid.particles_per_cell as f64,
            initial: None,
            last: (f64::NAN, f64::NAN, f64::NAN, f64::NAN),
            t_err: 0.0,
            p_err: 0.0,
        })
    }

    /// (V, T̄, p̄, L) now.
    fn state(&self, world: &World) -> Option<(f64, f64, f64, f64)> {
        let grid = &world.get_resource::<GridRes>()?.0;
        let (mut cells, mut parts) = (None, None);
        for e in world.iter_entities() {
            match e.get::<Material>() {
                Some(m) if m.index == self.gas => cells = e.get::<CellFields>(),
                Some(m) if m.index == self.solid => parts = e.get::<Particles>(),
                _ => {}
            }
        }
        let (cf, p) = (cells?, parts?);
        let (mut m, mut vol, mut mt, mut mp) = (0.0, 0.0, 0.0, 0.0);
        let r = (self.gamma - 1.0) * self.cv;
        for c in grid.interior_cells() {
            let (mc, v, t) = (cf.mass[c], cf.sp_vol[c], cf.temp[c]);
            m += mc;
            vol += mc * v;
            mt += mc * t;
            mp += mc * r * t / v;
        }
        let x_min = p.x.iter().fold(f64::INFINITY, |a, x| a.min(x.x));
        Some((
            vol,
            mt / m,
            mp / m,
            x_min - self.half_spacing - grid.lower.x,
        ))
    }
}

impl Analysis for AdiabaticCompression {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(self.initial, self.last, self.t_err, self.p_err))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        type Saved = (Option<(f64, f64, f64, f64)>, (f64, f64, f64, f64), f64, f64);
        let (initial, last, t_err, p_err): Saved = super::decode_state(bytes)?;
        (self.initial, self.last, self.t_err, self.p_err) = (initial, last, t_err, p_err);
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let Some(now) = self.state(world) else {
            return;
        };
        let (v0, t0, p0, _) = *self.initial.get_or_insert(now);
        let ratio = v0 / now.0;
        let t_s = t0 * ratio.powf(self.gamma - 1.0);
        let p_s = p0 * ratio.powf(self.gamma);
        self.t_err = self.t_err.max((now.1 / t_s - 1.0).abs());
        self.p_err = self.p_err.max((now.2 / p_s - 1.0).abs());
        self.last = now;
    }

    fn finish(&mut self, _world: &World) -> Map<String, Value> {
        let mut m = Map::new();
        let Some((v0, t0, p0, l0)) = self.initial else {
            return m;
        };
        let (v, t, p, l) = self.last;
        let ratio = v0 / v;
        m.insert("temperature_error".into(), json!(self.t_err));
        m.insert("pressure_error".into(), json!(self.p_err));
        m.insert(
            "final_temperature_error".into(),
            json!(t / (t0 * ratio.powf(self.gamma - 1.0)) - 1.0),
        );
        m.insert(
            "final_pressure_error".into(),
            json!(p / (p0 * ratio.powf(self.gamma)) - 1.0),
        );
        m.insert("volume_ratio".into(), json!(v / v0));
        m.insert("piston_length_ratio".into(), json!(l / l0));
        m.insert("length_mismatch".into(), json!((v / v0 - l / l0).abs()));
        m.insert("final_temperature".into(), json!(t));
        m.insert("final_pressure".into(), json!(p));
        m
    }
}
