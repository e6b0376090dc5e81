//! Global sums that a run must conserve (or account for): mass, momentum and energy of every
//! material, over particles (solids) and interior cells (fluids).
//!
//! Energy = kinetic + strain (solids, from the constitutive model's ψ) + internal (fluids,
//! M·e(ρ, T) from the fluid's own EOS at ρ = 1/v: c_v T for an ideal gas, c_v T + p∞/ρ for a
//! stiffened gas) + gravitational potential −m g·x + the solids' heat Σ m_p c_v T_p when
//! heat is exchanged with them (otherwise it cannot change, and would only dilute the
//! relative change of the mechanical energy).

use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{CellFields, Material, Particles, Phase};
use mpmice_engine::par::sum_by;
use mpmice_engine::resources::{GridRes, Physics};
use mpmice_systems::eos::FluidEos;
use mpmice_systems::ice::fields::IceConfig;
use mpmice_systems::models::StrainEnergyProbe;
use serde::Serialize;

/// Totals of one material.
#[derive(Clone, Debug, Default, Serialize, serde::Deserialize)]
pub struct MaterialTotals {
    /// Material name.
    pub name: String,
    /// Mass (kg).
    pub mass: f64,
    /// Momentum (kg·m/s).
    pub momentum: [f64; 3],
    /// Kinetic energy (J).
    pub kinetic: f64,
    /// Strain (solids) or internal (fluids) energy (J).
    pub stored: f64,
    /// Gravitational potential energy relative to the origin (J).
    pub potential: f64,
    /// Heat of a solid, Σ m_p c_v T_p (J), when the scene exchanges heat (else 0; fluids carry
    /// theirs in `stored`).
    #[serde(default)]
    pub thermal: f64,
}

impl MaterialTotals {
    /// Kinetic + stored + potential + thermal.
    pub fn energy(&self) -> f64 {
        self.kinetic + self.stored + self.potential + self.thermal
    }
}

/// Totals of every material, in material order.
pub fn totals(world: &mut World) -> Vec<MaterialTotals> {
    let g = world
        .get_resource::<Physics>()
        .map(|p| p.gravity)
        .unwrap_or(DVec3::ZERO);
    let grid = world.resource::<GridRes>().0.clone();
    // the solid–fluid heat exchange moves m c_v T between particles and cells
    let solids_exchange_heat = world
        .get_resource::<IceConfig>()
        .is_some_and(|c| c.k_heat.iter().any(|&k| k > 0.0));
    let mut out = Vec::new();
    let mut q = world.query::<(
        Entity,
        &Material,
        Option<&Particles>,
        Option<&CellFields>,
        Option<&StrainEnergyProbe>,
    )>();
    let eos_of = |world: &World, e: Entity| world.entity(e).get::<FluidEos>().cloned();
    let items: Vec<_> = q
        .iter(world)
        .map(|(e, m, _, _, probe)| (e, m.clone(), probe.copied()))
        .collect();
    for (e, mat, probe) in items {
        let mut t = MaterialTotals {
            name: mat.name.clone(),
            ..Default::default()
        };
        let ent = world.entity(e);
        if mat.phase == Phase::Solid {
            if let Some(p) = ent.get::<Particles>() {
                let n = p.len();
                t.mass = sum_by(n, |i| p.mass[i]);
                for d in 0..3 {
                    t.momentum[d] = sum_by(n, |i| p.mass[i] * p.v[i][d]);
                }
                t.kinetic = sum_by(n, |i| 0.5 * p.mass[i] * p.v[i].length_squared());
                t.potential = sum_by(n, |i| -p.mass[i] * g.dot(p.x[i]));
                if solids_exchange_heat {
                    let cv = mat.specific_heat;
                    t.thermal = sum_by(n, |i| p.mass[i] * cv * p.temp[i]);
                }
            }
            if let Some(probe) = probe {
                t.stored = (probe.0)(world, e).unwrap_or(0.0);
            }
        } else if let Some(c) = ent.get::<CellFields>() {
            let cells: Vec<usize> = grid.interior_cells().collect();
            let n = cells.len();
            let cv = mat.specific_heat;
            // the fluid's own e(ρ, T); c_v T if the entity carries no EOS
            let eos = eos_of(world, e);
            let specific_energy = |i: usize| match &eos {
                Some(f) => f.internal_energy(1.0 / c.sp_vol[cells[i]], c.temp[cells[i]]),
                None => cv * c.temp[cells[i]],
            };
            t.mass = sum_by(n, |i| c.mass[cells[i]]);
            for d in 0..3 {
                t.momentum[d] = sum_by(n, |i| c.mass[cells[i]] * c.vel[cells[i]][d]);
            }
            t.kinetic = sum_by(n, |i| {
                0.5 * c.mass[cells[i]] * c.vel[cells[i]].length_squared()
            });
            t.stored = sum_by(n, |i| c.mass[cells[i]] * specific_energy(i));
            t.potential = sum_by(n, |i| {
                -c.mass[cells[i]] * g.dot(grid.cell_center(grid.cell_ijk(cells[i])))
            });
        }
        out.push(t);
    }
    out
}
