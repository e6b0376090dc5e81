//! Analysis of a run against its exact solution: the scene's `[analysis]` table selects one.
//! An analysis is called at the start and after every step, and at the end returns the
//! scene's metrics for `summary.json`. What it has observed so far travels in a checkpoint
//! ([`Analysis::save_state`]), so the metrics of a restarted run cover the whole run.

pub mod coupled;
pub mod coupled_exchange;
pub mod cylinder;
pub mod ice;

use bevy_ecs::world::World;
use mpmice_engine::error::SceneError;
use mpmice_engine::scene::Scene;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};

pub mod mpm;
pub mod rayleigh;
pub mod riemann;

/// A scene-specific measurement of accuracy.
pub trait Analysis: Send {
    /// Observe the state (called once before the first step and after every step; cheap
    /// unless a sample is due).
    fn observe(&mut self, world: &World);
    /// Does [`Analysis::observe`] read the state after every step? (A distributed run
    /// gathers the state for it only if so.)
    fn observes_every_step(&self) -> bool {
        true
    }
    /// Final metrics (name → number or object).
    fn finish(&mut self, world: &World) -> Map<String, Value>;
    /// Write the analysis' own files (profiles, plots) into the run's output directory,
    /// after [`Analysis::finish`]; most analyses have none.
    fn write_files(&self, _dir: &std::path::Path) -> std::io::Result<()> {
        Ok(())
    }
    /// What the analysis has observed so far, as the bytes a checkpoint carries (see
    /// [`encode_state`]); `None` (the default) if it cannot be carried, and then a restart's
    /// metrics cover only the steps after it (`summary.json`'s `span` says so).
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }
    /// Put back what [`Analysis::save_state`] returned.
    fn restore_state(&mut self, _bytes: &[u8]) -> Result<(), String> {
        Err("this analysis keeps no state to restore".into())
    }
}

/// The bytes of an analysis' running state (MessagePack: floats exact, ±∞ and NaN kept).
pub fn encode_state<T: Serialize>(state: &T) -> Option<Vec<u8>> {
    rmp_serde::to_vec(state).ok()
}

/// The running state [`encode_state`] wrote.
pub fn decode_state<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    rmp_serde::from_slice(bytes).map_err(|e| format!("analysis state: {e}"))
}

/// Build the analysis named by `scene.analysis.type`, if any.
pub fn make(scene: &Scene) -> Result<Option<Box<dyn Analysis>>, SceneError> {
    let Some(kind) = scene.analysis.get("type") else {
        return Ok(None);
    };
    let kind = kind
        .as_str()
        .ok_or_else(|| SceneError::new("analysis.type", "must be a string"))?;
    match kind {
        "vibrating_bar" => Ok(Some(Box::new(mpm::VibratingBar::new(scene)?))),
        "colliding_disks" => Ok(Some(Box::new(mpm::CollidingDisks::new(scene)?))),
        "elastic_drop" => Ok(Some(Box::new(mpm::SolidHealth::new()))),
        "riemann" => Ok(Some(Box::new(riemann::RiemannTube::new(scene)?))),
        "exchange_relaxation" => Ok(Some(Box::new(riemann::ExchangeRelaxation::new(scene)?))),
        "advect" => Ok(Some(Box::new(ice::Advect::new(scene)))),
        "hydrostatic" => Ok(Some(Box::<ice::Hydrostatic>::default())),
        "cylinder" => Ok(Some(Box::new(cylinder::Cylinder::new(scene)?))),
        "coupled_health" => Ok(Some(Box::<coupled::CoupledHealth>::default())),
        "adiabatic_compression" => Ok(Some(Box::new(coupled_exchange::AdiabaticCompression::new(
            scene,
        )?))),
        "uniform_translation" => Ok(Some(Box::new(coupled_exchange::UniformTranslation::new(
            scene,
        )?))),
        "rayleigh_plate" => Ok(Some(Box::new(rayleigh::RayleighPlate::new(scene)?))),
        "solid_gas_relaxation" => Ok(Some(Box::new(coupled_exchange::SolidGasRelaxation::new(
            scene,
        )?))),
        other => Err(SceneError::new(
            "analysis.type",
            format!("unknown analysis `{other}`"),
        )),
    }
}

/// Deserialize an analysis table into its parameter struct (unknown keys are errors).
pub fn params<T: serde::de::DeserializeOwned>(scene: &Scene) -> Result<T, SceneError> {
    let mut t = scene.analysis.clone();
    t.remove("type");
    toml::Value::Table(t)
        .try_into()
        .map_err(|e: toml::de::Error| SceneError::new("analysis", e.message().to_string()))
}
