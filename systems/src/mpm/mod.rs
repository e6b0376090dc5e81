//! MPM for solids (paper §2.3, Eqs. 5–10; steps 1, 7, 8 and 13).

use mpmice_engine::scene::Scene;
use mpmice_engine::schedule::SimBuilder;

/// Add the MPM systems of the scene to the schedule.
pub fn schedule(_b: &mut SimBuilder, _scene: &Scene) {}
