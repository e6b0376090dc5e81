//! Analyses of the fluid-only scenes: `advect` (L1 error of the advected bump against the
//! exact translated profile, uniformity of pressure and velocity) and `hydrostatic` (the
//! largest speed and pressure change seen in a column that should stay at rest).

use super::Analysis;
use bevy_ecs::world::World;
use glam::DVec3;
use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::{Region, Scene};
use serde_json::{Map, Value, json};

/// Fluid cell fields of every material, in material order.
fn fields(world: &World) -> Vec<CellFields> {
    let mut q = world
        .try_query::<(&Material, &CellFields)>()
        .expect("cell fields registered");
    let mut v: Vec<(usize, CellFields)> =
        q.iter(world).map(|(m, c)| (m.index, c.clone())).collect();
    v.sort_by_key(|(i, _)| *i);
    v.into_iter().map(|(_, c)| c).collect()
}

/// `advect`: each material's first region gives the uniform velocity and the initial
/// volume-fraction profile θ₀(x); the exact solution is θ₀(x − u t) wrapped into the box.
pub struct Advect {
    regions: Vec<Region>,
    velocity: DVec3,
    rho0: Vec<f64>,
    p0: f64,
    max_dp: f64,
    max_du: f64,
}

impl Advect {
    /// From the scene.
    pub fn new(scene: &Scene) -> Self {
        let regions: Vec<Region> = scene
            .materials
            .iter()
            .map(|m| m.regions[0].clone())
            .collect();
        let velocity = DVec3::from_array(regions[0].velocity);
        Self {
            regions,
            velocity,
            rho0: Vec::new(),
            p0: f64::NAN,
            max_dp: 0.0,
            max_du: 0.0,
        }
    }
}

impl Analysis for Advect {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(&self.rho0, &self.p0, &self.max_dp, &self.max_du))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (rho0, p0, max_dp, max_du): (Vec<f64>, f64, f64, f64) = super::decode_state(bytes)?;
        self.rho0 = rho0;
        self.p0 = p0;
        self.max_dp = max_dp;
        self.max_du = max_du;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let grid = &world.resource::<GridRes>().0;
        let p = &world.resource::<SharedCells>().press;
        let f = fields(world);
        if self.rho0.is_empty() {
            let c0 = grid.interior_cells().next().unwrap();
            self.rho0 = f.iter().map(|c| c.rho_micro[c0]).collect();
            self.p0 = p[c0];
        }
        for c in grid.interior_cells() {
            self.max_dp = self.max_dp.max((p[c] / self.p0 - 1.0).abs());
            for m in &f {
                self.max_du = self.max_du.max((m.vel[c] - self.velocity).length());
            }
        }
    }

    fn finish(&mut self, world: &World) -> Map<String, Value> {
        let grid = &world.resource::<GridRes>().0;
        let t = world.resource::<SimClock>().time;
        let f = fields(world);
        let (lo, hi) = (grid.lower, grid.upper());
        let (mut e_theta, mut e_rho, mut n) = (0.0, 0.0, 0.0);
        for c in grid.interior_cells() {
            let x = grid.cell_center(grid.cell_ijk(c));
            let mut x0 = x - self.velocity * t;
            for d in 0..grid.dim {
                let len = hi[d] - lo[d];
                x0[d] = lo[d] + (x0[d] - lo[d]).rem_euclid(len);
            }
            let mut rho_exact = 0.0;
            let mut rho = 0.0;
            for (m, r) in self.regions.iter().enumerate() {
                let th = r.volume_fraction
                    + r.volume_fraction_profile
                        .as_ref()
                        .map_or(0.0, |p| p.at(x0, grid.dim));
                if m == 0 {
                    e_theta += (f[m].vol_frac[c] - th).abs();
                }
                rho_exact += th * self.rho0[m];
                rho += f[m].mass[c] / grid.cell_volume();
            }
            e_rho += (rho - rho_exact).abs();
            n += 1.0;
        }
        let mut out = Map::new();
        out.insert("l1_error_vol_frac".into(), json!(e_theta / n));
        out.insert("l1_error_density".into(), json!(e_rho / n));
        out.insert("max_pressure_deviation_rel".into(), json!(self.max_dp));
        out.insert("max_velocity_deviation".into(), json!(self.max_du));
        out
    }
}

/// `hydrostatic`: max |u| over all steps and materials, and the largest relative change of
/// the cell pressure from its initial value.
#[derive(Default)]
pub struct Hydrostatic {
    p0: Vec<f64>,
    max_speed: f64,
    max_dp: f64,
}

impl Analysis for Hydrostatic {
    fn save_state(&self) -> Option<Vec<u8>> {
        super::encode_state(&(&self.p0, &self.max_speed, &self.max_dp))
    }

    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (p0, max_speed, max_dp): (Vec<f64>, f64, f64) = super::decode_state(bytes)?;
        self.p0 = p0;
        self.max_speed = max_speed;
        self.max_dp = max_dp;
        Ok(())
    }

    fn observe(&mut self, world: &World) {
        let grid = &world.resource::<GridRes>().0;
        let p = &world.resource::<SharedCells>().press;
        if self.p0.is_empty() {
            self.p0 = p.clone();
        }
        let f = fields(world);
        for c in grid.interior_cells() {
            self.max_dp = self.max_dp.max((p[c] / self.p0[c] - 1.0).abs());
            for m in &f {
                self.max_speed = self.max_speed.max(m.vel[c].length());
            }
        }
    }

    fn finish(&mut self, _world: &World) -> Map<String, Value> {
        let mut out = Map::new();
        out.insert("max_speed".into(), json!(self.max_speed));
        out.insert("max_pressure_change_rel".into(), json!(self.max_dp));
        out
    }
}
