//! Checkpoint and restart: the state that carries from one step to the next (particle
//! columns, cell fields of every material, shared cell fields, the clock, and the state a
//! plug-in model keeps of its own through its [`ModelStateHook`]), written as one MessagePack
//! (rmp-serde) file next to the scene it belongs to, plus an opaque block the run driver
//! owns (frame numbering, the run's initial totals: whatever its summary needs).
//!
//! A restart rebuilds the simulation from the same scene and then overwrites that state, so
//! N steps equal k steps + checkpoint + restart + (N − k) steps bit for bit. The file records
//! the scene's TOML; a restart with a different scene is refused. Files are written
//! atomically (temporary file + rename, [`crate::io::write_atomic`]).

use crate::components::SharedCells;
use crate::components::{CellFields, Material, Particles};
use crate::resources::SimClock;
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format version of checkpoint files (2: model state and the driver's block).
pub const CHECKPOINT_VERSION: u32 = 2;

/// How a material's model saves and restores the state it keeps outside the particle
/// columns (per-particle history in the model component): a component on the material
/// entity, inserted by the model registry for models that have such state.
#[derive(Component, Clone, Copy)]
pub struct ModelStateHook {
    /// The model's state as bytes (`None`: nothing to save).
    pub save: fn(&World, Entity) -> Option<Vec<u8>>,
    /// Put saved bytes back into the model of the entity.
    pub restore: fn(&mut World, Entity, &[u8]) -> Result<(), String>,
}

/// Per-material state.
#[derive(Serialize, Deserialize)]
struct MaterialState {
    index: usize,
    particles: Option<Particles>,
    cells: Option<CellFields>,
    model: Option<Vec<u8>>,
}

/// Just the version, read first so an old file gets a clear message rather than a decode
/// error.
#[derive(Deserialize)]
struct Version {
    version: u32,
}

/// The whole checkpoint.
#[derive(Serialize, Deserialize)]
struct Checkpoint {
    version: u32,
    scene_toml: String,
    clock: SimClock,
    shared: Option<SharedCells>,
    materials: Vec<MaterialState>,
    driver: Vec<u8>,
}

/// The checkpoint of `world` (built from `scene_toml`) with the driver's block `driver`, as
/// the bytes of a checkpoint file.
pub fn encode(world: &mut World, scene_toml: &str, driver: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut q = world.query::<(
        Entity,
        &Material,
        Option<&Particles>,
        Option<&CellFields>,
        Option<&ModelStateHook>,
    )>();
    let mut materials: Vec<MaterialState> = q
        .iter(world)
        .map(|(e, m, p, c, hook)| MaterialState {
            index: m.index,
            particles: p.cloned(),
            cells: c.cloned(),
            model: hook.and_then(|h| (h.save)(world, e)),
        })
        .collect();
    materials.sort_by_key(|m| m.index);
    let ck = Checkpoint {
        version: CHECKPOINT_VERSION,
        scene_toml: scene_toml.to_string(),
        clock: world.resource::<SimClock>().clone(),
        shared: world.get_resource::<SharedCells>().cloned(),
        materials,
        driver: driver.to_vec(),
    };
    rmp_serde::to_vec_named(&ck).map_err(std::io::Error::other)
}

/// Write the state of `world` (built from `scene_toml`) to `path` atomically.
pub fn save(world: &mut World, scene_toml: &str, path: &Path) -> std::io::Result<()> {
    save_with(world, scene_toml, &[], path)
}

/// [`save`] with the driver's block.
pub fn save_with(
    world: &mut World,
    scene_toml: &str,
    driver: &[u8],
    path: &Path,
) -> std::io::Result<()> {
    crate::io::write_atomic(path, encode(world, scene_toml, driver)?)
}

/// Load a checkpoint into a `world` freshly built from the same scene. Returns an error
/// message (one line, naming the file) if the file is unreadable or belongs to another scene.
pub fn restore(world: &mut World, scene_toml: &str, path: &Path) -> Result<(), String> {
    restore_with(world, scene_toml, path).map(|_| ())
}

/// [`restore`], returning the driver's block.
pub fn restore_with(world: &mut World, scene_toml: &str, path: &Path) -> Result<Vec<u8>, String> {
    let bytes = std::fs::read(path)
        .map_err(|e| format!("cannot read checkpoint {}: {e}", path.display()))?;
    let invalid =
        |e: rmp_serde::decode::Error| format!("{} is not a valid checkpoint: {e}", path.display());
    let version: Version = rmp_serde::from_slice(&bytes).map_err(invalid)?;
    if version.version != CHECKPOINT_VERSION {
        return Err(format!(
            "checkpoint {}: version {} is not supported (expected {CHECKPOINT_VERSION})",
            path.display(),
            version.version
        ));
    }
    let ck: Checkpoint = rmp_serde::from_slice(&bytes).map_err(invalid)?;
    if ck.scene_toml != scene_toml {
        return Err(format!(
            "checkpoint {} was written for a different scene (or different --set values)",
            path.display()
        ));
    }
    restore_materials(world, ck.materials)
        .map_err(|e| format!("checkpoint {}: {e}", path.display()))?;
    if let Some(shared) = ck.shared {
        world.insert_resource(shared);
    }
    world.insert_resource(ck.clock);
    Ok(ck.driver)
}

fn restore_materials(world: &mut World, states: Vec<MaterialState>) -> Result<(), String> {
    let mut q = world.query::<(Entity, &Material, Option<&ModelStateHook>)>();
    let entities: Vec<(Entity, usize, Option<ModelStateHook>)> = q
        .iter(world)
        .map(|(e, m, h)| (e, m.index, h.copied()))
        .collect();
    for (entity, index, hook) in entities {
        let Some(state) = states.iter().find(|s| s.index == index) else {
            return Err(format!("no state for material {index}"));
        };
        match (hook, &state.model) {
            (Some(h), Some(bytes)) => (h.restore)(world, entity, bytes)
                .map_err(|e| format!("model state of material {index}: {e}"))?,
            (Some(h), None) if (h.save)(world, entity).is_some() => {
                return Err(format!("no model state for material {index}"));
            }
            (None, Some(_)) => {
                return Err(format!(
                    "model state for material {index}, whose model keeps none"
                ));
            }
            _ => {}
        }
        let mut e = world.entity_mut(entity);
        if let (Some(mut p), Some(sp)) = (e.get_mut::<Particles>(), &state.particles) {
            *p = sp.clone();
        }
        if let (Some(mut c), Some(sc)) = (e.get_mut::<CellFields>(), &state.cells) {
            *c = sc.clone();
        }
    }
    Ok(())
}
