//! Analyses of the coupled (MPM–ICE) scenes: the pressurized cylinder against the Lamé
//! solution (validation.md §1.5), and the health of a coupled state (Σθ = 1, masses, speeds).

use super::Analysis;
use crate::exact::lame::Lame;
use bevy_ecs::prelude::*;
use mpmice_engine::components::{CellFields, Material, Particles, Phase, SharedCells};
use mpmice_engine::error::SceneError;
use mpmice_engine::resources::{GridRes, SimClock};
use mpmice_engine::scene::Scene;
use serde::Deserialize;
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

/// Parameters of [`Cylinder`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderParams {
    /// Index of the solid material.
    pub solid: usize,
    /// Index of the inner (pressurizing) gas.
    pub gas: usize,
    /// r_i (m).
    pub inner_radius: f64,
    /// r_o (m).
    pub outer_radius: f64,
}

/// The cylinder's metrics at the end of the run (validation.md §1.5) with the measured inner
/// pressure, plus the history needed for the quasi-static check.
pub struct Cylinder {
    p: CylinderParams,
    youngs: f64,
    poisson: f64,
    p_ref: f64,
    end_time: f64,
    /// (t, E_Σ) samples over the last 0.5 ms.
    tail: Vec<(f64, f64)>,
}

/// Start of the quasi-static sampling window before the end (s).
const TAIL: f64 = 0.5e-3;

impl Cylinder {
    /// From the scene's analysis table.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let p: CylinderParams = super::params(scene)?;
        if !(p.inner_radius > 0.0 && p.outer_radius > p.inner_radius) {
            return Err(SceneError::new(
                "analysis.outer_radius",
                "needs 0 < inner_radius < outer_radius",
            ));
        }
        let (youngs, poisson) = match scene.materials.get(p.solid).and_then(|m| m.model.as_ref()) {
            Some(
                mpmice_engine::scene::ConstitutiveSpec::NeoHookean {
                    youngs_modulus,
                    poisson_ratio,
                    ..
                }
                | mpmice_engine::scene::ConstitutiveSpec::LinearElastic {
                    youngs_modulus,
                    poisson_ratio,
                },
            ) => (*youngs_modulus, *poisson_ratio),
            _ => {
                return Err(SceneError::new(
                    "analysis.solid",
                    "must be a linear-elastic or neo-Hookean solid material",
                ));
            }
        };
        Ok(Self {
            p,
            youngs,
            poisson,
            p_ref: scene.reference_pressure,
            end_time: scene.end_time,
            tail: Vec::new(),
        })
    }

    fn lame(&self, press: f64) -> Lame {
        Lame {
            r_i: self.p.inner_radius,
            r_o: self.p.outer_radius,
            press,
            youngs: self.youngs,
            poisson: self.poisson,
        }
    }

    fn inner_pressure(&self, world: &World) -> Option<f64> {
        gas_gauge_pressure(world, self.p.gas, 0.99, self.p_ref)
    }

    fn particles<'w>(&self, world: &'w World) -> Option<&'w Particles> {
        world.get::<Particles>(material(world, self.p.solid)?)
    }
}

impl Analysis for Cylinder {
    fn observe(&mut self, world: &World) {
        let t = world.resource::<SimClock>().time;
        if t < self.end_time - TAIL {
            return;
        }
        if let (Some(pr), Some(p)) = (self.inner_pressure(world), self.particles(world)) {
            let lame = self.lame(pr);
            self.tail.push((t, lame.errors(p).stress_error));
        }
    }

    fn finish(&mut self, world: &World) -> Map<String, Value> {
        let mut m = Map::new();
        let (Some(pr), Some(p)) = (self.inner_pressure(world), self.particles(world)) else {
            return m;
        };
        let lame = self.lame(pr);
        let e = lame.errors(p);
        m.insert("stress_error".into(), json!(e.stress_error));
        m.insert("stress_error_rtheta".into(), json!(e.stress_error_rtheta));
        m.insert("pressure_error".into(), json!(e.pressure_error));
        m.insert("inner_pressure".into(), json!(pr));
        let (kin, strain) = super::mpm::solid_energies(world);
        let (lo, hi) = self
            .tail
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, e)| {
                (a.min(*e), b.max(*e))
            });
        let drift = if self.tail.is_empty() {
            f64::NAN
        } else {
            (hi - lo) / e.stress_error
        };
        let ratio = kin / strain;
        m.insert(
            "quasi_static".into(),
            json!({
                "ok": ratio < 1e-6 && drift < 0.01,
                "kinetic_to_strain_energy": ratio,
                "stress_error_change_last_0.5ms": drift,
            }),
        );
        m.insert(
            "radial_displacement".into(),
            json!({
                "inner": e.displacement_inner,
                "inner_exact": lame.displacement(self.p.inner_radius),
                "outer": e.displacement_outer,
                "outer_exact": lame.displacement(self.p.outer_radius),
            }),
        );
        m
    }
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
