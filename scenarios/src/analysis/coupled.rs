//! Analyses of the coupled (MPM–ICE) scenes: the measured gas pressure the cylinder's Lamé
//! analysis ([`super::cylinder`]) uses, and the health of a coupled state (Σθ = 1, masses,
//! speeds).

use super::Analysis;
use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, Particles, Phase, SharedCells};
use mpmice_engine::resources::GridRes;
use serde_json::{Map, Value, json};

/// The entity of material `index`.
fn material(world: &World, index: usize) -> Option<Entity> {
    world
        .iter_entities()
        .find(|e| e.get::<Material>().is_some_and(|m| m.index == index))
        .map(|e| e.id())
}

/// Mass-weighted mean gauge pressure (Pa) of gas material `gas` over the interior cells where
/// its volume fraction exceeds `min_theta` (validation.md §1.4, "measured P").
pub fn gas_gauge_pressure(world: &World, gas: usize, min_theta: f64, p_ref: f64) -> Option<f64> {
    let grid = &world.get_resource::<GridRes>()?.0;
    let cf = world.get::<CellFields>(material(world, gas)?)?;
    let press = &world.get_resource::<SharedCells>()?.press;
    let (mut m, mut mp) = (0.0, 0.0);
    for c in grid.interior_cells() {
        if cf.vol_frac[c] > min_theta {
            m += cf.mass[c];
            mp += cf.mass[c] * (press[c] - p_ref);
        }
    }
    (m > 0.0).then(|| mp / m)
}

/// Health of a coupled state over the run: largest particle speed and cell speed of any
/// material, worst |Σθ − 1| over interior cells, relative change of the solids' particle mass
/// and of each fluid's cell mass.
#[derive(Default)]
pub struct CoupledHealth {
    started: bool,
    mass0: Vec<f64>,
    mass: Vec<f64>,
    max_particle_speed: f64,
    max_cell_speed: f64,
    max_vol_frac_error: f64,
}

/// Per material: its mass (kg) — particle mass of a solid, interior cell mass of a fluid.
fn material_masses(world: &World) -> Vec<f64> {
    let grid = &world.resource::<GridRes>().0;
    let mut out = Vec::new();
    for e in world.iter_entities() {
        let Some(mat) = e.get::<Material>() else {
            continue;
        };
        if out.len() <= mat.index {
            out.resize(mat.index + 1, 0.0);
        }
        out[mat.index] = match mat.phase {
            Phase::Solid => e.get::<Particles>().map_or(0.0, |p| p.mass.iter().sum()),
            Phase::Fluid => e
                .get::<CellFields>()
                .map_or(0.0, |c| grid.interior_cells().map(|i| c.mass[i]).sum()),
        };
    }
    out
}

impl Analysis for CoupledHealth {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(
            &self.started,
            &self.mass0,
            &self.mass,
            &self.max_particle_speed,
            &self.max_cell_speed,
            &self.max_vol_frac_error,
        ))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (started, mass0, mass, max_particle_speed, max_cell_speed, max_vol_frac_error): (
            bool,
            Vec<f64>,
            Vec<f64>,
            f64,
            f64,
            f64,
        ) = super::decode_state(bytes)?;
        self.started = started;
        self.mass0 = mass0;
        self.mass = mass;
        self.max_particle_speed = max_particle_speed;
        self.max_cell_speed = max_cell_speed;
        self.max_vol_frac_error = max_vol_frac_error;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let grid = &world.resource::<GridRes>().0;
        let mut sum_theta = vec![0.0; grid.num_cells()];
        for e in world.iter_entities() {
            if let Some(p) = e.get::<Particles>() {
                for v in &p.v {
                    self.max_particle_speed = self.max_particle_speed.max(v.length());
                }
            }
            if let Some(cf) = e.get::<CellFields>() {
                for c in grid.interior_cells() {
                    sum_theta[c] += cf.vol_frac[c];
                    if e.get::<Material>().is_some_and(|m| m.phase == Phase::Fluid)
                        || cf.mass[c] > 1e-9 * grid.cell_volume()
                    {
                        self.max_cell_speed = self.max_cell_speed.max(cf.vel[c].length());
                    }
                }
            }
        }
        for c in grid.interior_cells() {
            self.max_vol_frac_error = self.max_vol_frac_error.max((sum_theta[c] - 1.0).abs());
        }
        self.mass = material_masses(world);
        if !self.started {
            self.mass0 = self.mass.clone();
            self.started = true;
        }
    }

    fn finish(&mut self, _world: &World) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("max_particle_speed".into(), json!(self.max_particle_speed));
        m.insert("max_cell_speed".into(), json!(self.max_cell_speed));
        m.insert("max_vol_frac_error".into(), json!(self.max_vol_frac_error));
        let change: Vec<f64> = self
            .mass
            .iter()
            .zip(&self.mass0)
            .map(|(m, m0)| (m - m0) / m0)
            .collect();
        m.insert("mass_change".into(), json!(change));
        m
    }
}
