//! Stokes' first problem driven by an MPM plate (`type = "rayleigh_plate"`, validation.md
//! §2C F6), against `exact::rayleigh`.
//!
//! U and the plate's surface y_s are the plate's own: its regions' velocity (along x) and the
//! top of its box regions, so a `--set` of either moves the exact solution with it.
//!
//! **Where the wall is.** The exact profile is taken from the plate's physical surface y_s,
//! as the reference implementation's test compares it. The discrete
//! no-slip surface is not there. With the plate's top on a cell face, the plate's surface
//! nodes are the lower corners of the first cell above it, so the node → cell average of
//! step 1 gives that cell a share of the plate's mass; the exchange then holds the gas of
//! that cell at U, and the viscous term of the next cell sees U at the cell's centre,
//! y_s + Δy/2. That offset is an O(Δy) error: against y_s the error converges at first order
//! (the reference expects about 1); against the effective wall y_s + Δy/2 it is reported
//! beside it (`l1_error_effective_wall`, `linf_error_effective_wall`: about 2nd order,
//! measured 1.94 from 20 to 40 cells over H).
//!
//! Metrics at the end, over the interior cells whose centre lies above y_s (pure gas):
//! `l1_error` = Σ_c |u_x,c − u_exact(y_c)| A_c / (L_x · 2U√(νt/π)) (the error's area against
//! the exact profile's, ∫u dy = 2U√(νt/π)), `linf_error` = max |u_x − u_exact|/U, the same
//! two against the effective wall; over every step `max_pressure_deviation` (max over
//! interior cells of |P − P̄₀|/P̄₀, P̄₀ the initial mean: a shear start sends no pressure wave),
//! `plate_velocity_drift` ((v̄ − U)/U of the plate's mass-weighted mean particle velocity at
//! the end) and `plate_max_velocity_deviation` (max over particles and steps of |v_p − U|/U);
//! at the end `plate_drift_momentum` (the drift the gas's exact momentum 2ρU√(νt/π) per unit
//! area would take from the plate, −ρ∫u dy/(m_plate/A · U)), `gas_momentum_ratio` (the gas's
//! x-momentum against that exact value), `layer_thickness` δ = 2√(νt) and `layer_cells` δ/Δy.

use super::{Analysis, params};
use crate::exact::rayleigh;
use bevy_ecs::world::World;
use mpmice_engine::components::{CellFields, Material, Particles, SharedCells};
use mpmice_engine::error::SceneError;
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::{Scene, Shape};
use serde::Deserialize;
use serde_json::{Map, Value, json};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RayleighParams {
    /// The plate (a solid).
    plate: usize,
    /// The viscous gas over it.
    gas: usize,
}

/// U and y_s of the plate `m`: every region a box moving at the same (U, 0, 0), U ≠ 0; y_s
/// the highest box top.
fn plate_speed_and_top(scene: &Scene, m: usize) -> Result<(f64, f64), SceneError> {
    let regions = &scene.materials[m].regions;
    let field = format!("materials[{m}].regions");
    let mut speed = None;
    let mut top = f64::NEG_INFINITY;
    for (k, r) in regions.iter().enumerate() {
        let Shape::Box { upper, .. } = r.shape else {
            return Err(SceneError::new(
                format!("{field}[{k}].shape"),
                "rayleigh_plate: the plate must be made of boxes",
            ));
        };
        let [ux, uy, uz] = r.velocity;
        if !(ux.is_finite() && ux != 0.0 && uy == 0.0 && uz == 0.0) {
            return Err(SceneError::new(
                format!("{field}[{k}].velocity"),
                "rayleigh_plate: the plate must move along x, [U, 0, 0] with U finite and non-zero",
            ));
        }
        if speed.is_some_and(|s| s != ux) {
            return Err(SceneError::new(
                format!("{field}[{k}].velocity"),
                "rayleigh_plate: every region of the plate must move at the same U",
            ));
        }
        speed = Some(ux);
        top = top.max(upper[1]);
    }
    let speed =
        speed.ok_or_else(|| SceneError::new(field, "rayleigh_plate: the plate has no region"))?;
    Ok((speed, top))
}

/// The analysis of `rayleigh-plate` (see the module doc).
pub struct RayleighPlate {
    plate: usize,
    gas: usize,
    u: f64,
    y_s: f64,
    mu: f64,
    /// The gas's initial density (from its pure cells at the first observation).
    rho: Option<f64>,
    p0: Option<f64>,
    press_dev: f64,
    plate_dev: f64,
}

impl RayleighPlate {
    /// From the scene's `[analysis]` table.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let p: RayleighParams = params(scene)?;
        if scene
            .materials
            .get(p.plate)
            .is_none_or(|m| m.model.is_none())
        {
            return Err(SceneError::new(
                "analysis.plate",
                "rayleigh_plate: `plate` must be the index of a solid material",
            ));
        }
        let Some(gas) = scene.materials.get(p.gas).filter(|m| m.eos.is_some()) else {
            return Err(SceneError::new(
                "analysis.gas",
                "rayleigh_plate: `gas` must be the index of a fluid material",
            ));
        };
        if gas.viscosity.is_nan() || gas.viscosity <= 0.0 {
            return Err(SceneError::new(
                format!("materials[{}].viscosity", p.gas),
                "rayleigh_plate needs a viscous gas (μ > 0 Pa·s)",
            ));
        }
        let (u, y_s) = plate_speed_and_top(scene, p.plate)?;
        Ok(Self {
            plate: p.plate,
            gas: p.gas,
            u,
            y_s,
            mu: gas.viscosity,
            rho: None,
            p0: None,
            press_dev: 0.0,
            plate_dev: 0.0,
        })
    }

    /// (Σ m_p, Σ m_p v_p,x) of the plate.
    fn plate_totals(&self, world: &World) -> (f64, f64) {
        let mut out = (0.0, 0.0);
        for e in world.iter_entities() {
            if let (Some(m), Some(p)) = (e.get::<Material>(), e.get::<Particles>())
                && m.index == self.plate
            {
                for i in 0..p.len() {
                    out.0 += p.mass[i];
                    out.1 += p.mass[i] * p.v[i].x;
                }
            }
        }
        out
    }

    fn gas_cells<'w>(&self, world: &'w World) -> Option<&'w CellFields> {
        world.iter_entities().find_map(|e| {
            e.get::<Material>()
                .filter(|m| m.index == self.gas)
                .and_then(|_| e.get::<CellFields>())
        })
    }
}

impl Analysis for RayleighPlate {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(self.rho, self.p0, self.press_dev, self.plate_dev))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        (self.rho, self.p0, self.press_dev, self.plate_dev) = super::decode_state(bytes)?;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let (Some(grid), Some(shared)) = (
            world.get_resource::<GridRes>(),
            world.get_resource::<SharedCells>(),
        ) else {
            return;
        };
        let grid = &grid.0;
        let Some(gas) = self.gas_cells(world) else {
            return;
        };
        if self.rho.is_none() {
            let (mut m, mut v) = (0.0, 0.0);
            for c in grid.interior_cells() {
                if gas.vol_frac[c] > 0.999 {
                    m += gas.mass[c];
                    v += gas.vol_frac[c] * grid.cell_volume();
                }
            }
            self.rho = Some(m / v);
        }
        let press = &shared.press;
        let p0 = *self.p0.get_or_insert_with(|| {
            grid.interior_cells().map(|c| press[c]).sum::<f64>() / grid.num_interior_cells() as f64
        });
        for c in grid.interior_cells() {
            self.press_dev = self.press_dev.max((press[c] - p0).abs() / p0);
        }
        for e in world.iter_entities() {
            if let (Some(m), Some(p)) = (e.get::<Material>(), e.get::<Particles>())
                && m.index == self.plate
            {
                for v in &p.v {
                    let dev = ((v.x - self.u).powi(2) + v.y * v.y).sqrt() / self.u.abs();
                    self.plate_dev = self.plate_dev.max(dev);
                }
            }
        }
    }

    fn finish(&mut self, world: &World) -> Map<String, Value> {
        let mut out = Map::new();
        let grid = &world.resource::<GridRes>().0;
        let t = world.resource::<SimClock>().time;
        let rho = self.rho.unwrap_or(f64::NAN);
        let nu = self.mu / rho;
        let dy = grid.dx.y;
        let area = grid.dx.x * dy;
        let width = grid.cells[0] as f64 * grid.dx.x;
        let profile_area = rayleigh::momentum_per_area(t, self.u, nu, 1.0);
        let (mut l1, mut linf, mut l1_c, mut linf_c, mut gas_mom) = (0.0, 0.0f64, 0.0, 0.0f64, 0.0);
        if let Some(gas) = self.gas_cells(world) {
            for c in grid.interior_cells() {
                gas_mom += gas.mass[c] * gas.vel[c].x;
                let y = grid.cell_center(grid.cell_ijk(c)).y;
                if y <= self.y_s {
                    continue;
                }
                let u = gas.vel[c].x;
                let e = (u - rayleigh::velocity(y, t, self.u, nu, self.y_s)).abs();
                let e_c = (u - rayleigh::velocity(y, t, self.u, nu, self.y_s + 0.5 * dy)).abs();
                l1 += e * area;
                linf = linf.max(e);
                l1_c += e_c * area;
                linf_c = linf_c.max(e_c);
            }
        }
        let norm = width * profile_area;
        out.insert("l1_error".into(), json!(l1 / norm));
        out.insert("linf_error".into(), json!(linf / self.u.abs()));
        out.insert("l1_error_effective_wall".into(), json!(l1_c / norm));
        out.insert(
            "linf_error_effective_wall".into(),
            json!(linf_c / self.u.abs()),
        );
        out.insert("max_pressure_deviation".into(), json!(self.press_dev));
        let (m_plate, mom_plate) = self.plate_totals(world);
        out.insert(
            "plate_velocity_drift".into(),
            json!((mom_plate / m_plate - self.u) / self.u),
        );
        out.insert("plate_max_velocity_deviation".into(), json!(self.plate_dev));
        // per unit area of the plate (the grid's slab thickness dz cancels)
        let plate_per_area = m_plate / (width * grid.dx.z);
        let gas_exact = rayleigh::momentum_per_area(t, self.u, nu, rho);
        out.insert(
            "plate_drift_momentum".into(),
            json!(-gas_exact / (plate_per_area * self.u)),
        );
        out.insert(
            "gas_momentum_ratio".into(),
            json!(gas_mom / (width * grid.dx.z) / gas_exact),
        );
        let delta = 2.0 * (nu * t).sqrt();
        out.insert("layer_thickness".into(), json!(delta));
        out.insert("layer_cells".into(), json!(delta / dy));
        out.insert("kinematic_viscosity".into(), json!(nu));
        out
    }
}
