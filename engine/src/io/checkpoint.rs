//! Checkpoint and restart: the state that carries from one step to the next (particle
//! columns, cell fields of every material, shared cell fields, the clock), written as one
//! MessagePack (rmp-serde) file next to the scene it belongs to.
//!
//! A restart rebuilds the simulation from the same scene and then overwrites that state, so
//! N steps equal k steps + checkpoint + restart + (N − k) steps bit for bit. The file records
//! the scene's TOML; a restart with a different scene is refused.

use crate::components::SharedCells;
use crate::components::{CellFields, Material, Particles};
use crate::resources::SimClock;
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format version of checkpoint files.
pub const CHECKPOINT_VERSION: u32 = 1;

/// Per-material state.
#[derive(Serialize, Deserialize)]
struct MaterialState {
    index: usize,
    particles: Option<Particles>,
    cells: Option<CellFields>,
}

/// The whole checkpoint.
#[derive(Serialize, Deserialize)]
struct Checkpoint {
    version: u32,
    scene_toml: String,
    clock: SimClock,
    shared: Option<SharedCells>,
    materials: Vec<MaterialState>,
}

/// Write the state of `world` (built from `scene_toml`) to `path` atomically (tmp + rename).
pub fn save(world: &mut World, scene_toml: &str, path: &Path) -> std::io::Result<()> {
    let mut q = world.query::<(&Material, Option<&Particles>, Option<&CellFields>)>();
    let mut materials: Vec<MaterialState> = q
        .iter(world)
        .map(|(m, p, c)| MaterialState {
            index: m.index,
            particles: p.cloned(),
            cells: c.cloned(),
        })
        .collect();
    materials.sort_by_key(|m| m.index);
    let ck = Checkpoint {
        version: CHECKPOINT_VERSION,
        scene_toml: scene_toml.to_string(),
        clock: world.resource::<SimClock>().clone(),
        shared: world.get_resource::<SharedCells>().cloned(),
        materials,
    };
    let bytes = rmp_serde::to_vec(&ck).map_err(std::io::Error::other)?;
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(tmp, path)
}

/// Load a checkpoint into a `world` freshly built from the same scene. Returns an error
/// message (one line) if the file is unreadable or belongs to another scene.
pub fn restore(world: &mut World, scene_toml: &str, path: &Path) -> Result<(), String> {
    let bytes = std::fs::read(path)
        .map_err(|e| format!("cannot read checkpoint {}: {e}", path.display()))?;
    let ck: Checkpoint = rmp_serde::from_slice(&bytes)
        .map_err(|e| format!("{} is not a valid checkpoint: {e}", path.display()))?;
    if ck.version != CHECKPOINT_VERSION {
        return Err(format!(
            "checkpoint version {} is not supported (expected {CHECKPOINT_VERSION})",
            ck.version
        ));
    }
    if ck.scene_toml != scene_toml {
        return Err(format!(
            "checkpoint {} was written for a different scene (or different --set values)",
            path.display()
        ));
    }
    let mut q = world.query::<(&Material, Option<&mut Particles>, Option<&mut CellFields>)>();
    for (m, p, c) in q.iter_mut(world) {
        let Some(state) = ck.materials.iter().find(|s| s.index == m.index) else {
            return Err(format!("checkpoint has no state for material {}", m.index));
        };
        if let (Some(mut p), Some(sp)) = (p, &state.particles) {
            *p = sp.clone();
        }
        if let (Some(mut c), Some(sc)) = (c, &state.cells) {
            *c = sc.clone();
        }
    }
    if let Some(shared) = ck.shared {
        world.insert_resource(shared);
    }
    world.insert_resource(ck.clock);
    Ok(())
}
