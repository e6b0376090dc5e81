//! ICE: cell-centred multi-material compressible flow (paper §2.2; steps 2–6 and 8–12).

pub mod eos;
pub mod equilibrium;
pub mod exchange;

use bevy_ecs::entity::Entity;
use mpmice_engine::error::{SceneError, SceneErrors};
use mpmice_engine::grid::Grid;
use mpmice_engine::scene::Scene;
use mpmice_engine::schedule::SimBuilder;

/// Add the ICE systems of the scene to the schedule.
pub fn schedule(_b: &mut SimBuilder, _scene: &Scene) {}

/// Initialise the cell fields of fluid material `i` on `entity`.
pub fn spawn_fluid(
    _b: &mut SimBuilder,
    _scene: &Scene,
    i: usize,
    _grid: &Grid,
    _entity: Entity,
) -> Result<(), SceneErrors> {
    Err(SceneErrors(vec![SceneError::new(
        format!("materials[{i}].eos"),
        "fluids are not implemented yet",
    )]))
}
