//! Every built-in scene is a valid scene file: `show` round-trips through TOML, it validates,
//! it accepts the shared keys through `--set`, builds, and takes a step; `mpmice list` prints
//! one `NAME<TAB>description` line per scene.

use mpmice_engine::scene::Scene;
use mpmice_scenarios::builtin;
use std::process::Command;

#[test]
fn every_builtin_round_trips_validates_and_steps() {
    let all = builtin::all();
    assert!(all.len() >= 11, "built-in scenes: {}", all.len());
    let mut names: Vec<&str> = all.iter().map(|b| b.name).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), all.len(), "scene names are unique");
    for b in &all {
        let scene = (b.make)();
        assert!(!b.description.is_empty());
        scene
            .validate()
            .unwrap_or_else(|e| panic!("{}: {e}", b.name));
        let back = Scene::from_toml(&scene.to_toml()).unwrap_or_else(|e| panic!("{}: {e}", b.name));
        assert_eq!(back, scene, "{}: TOML round trip", b.name);
        let solids = scene.materials.iter().any(|m| m.model.is_some());
        let fluids = scene.materials.iter().any(|m| m.eos.is_some());
        // shorter than any scene's first step (`rayleigh-plate`'s micrometre cells: 1e-10 s)
        let mut sets = vec!["end_time=1e-12".to_string()];
        sets.push(format!("resolution={}", (scene.resolution / 2).max(4)));
        if solids {
            sets.push("shape_function=linear".into());
        }
        if fluids {
            sets.push("advection_order=1".into());
        }
        let small = scene
            .with_overrides(&sets)
            .unwrap_or_else(|e| panic!("{}: {e}", b.name));
        small
            .validate()
            .unwrap_or_else(|e| panic!("{} with {sets:?}: {e}", b.name));
        let mut sim =
            mpmice_systems::setup::build(&small, 1).unwrap_or_else(|e| panic!("{}: {e}", b.name));
        sim.step().unwrap_or_else(|f| panic!("{}: {f}", b.name));
        assert!(
            sim.clock().step == 1 && sim.finished(),
            "{}: one step reaches end_time",
            b.name
        );
    }
}

#[test]
fn list_prints_name_tab_description() {
    let out = Command::new(env!("CARGO_BIN_EXE_mpmice"))
        .arg("list")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), builtin::all().len());
    for (line, b) in lines.iter().zip(builtin::all()) {
        assert_eq!(*line, format!("{}\t{}", b.name, b.description));
    }
}

#[test]
fn a_coupled_scene_must_fill_every_cell_exactly_once() {
    // a fluid fills what the solids leave of its regions; without the air's `everywhere`
    // region nothing fills the cells around the disk (Σθ = 0 there)
    let mut scene = (builtin::find("steel-disk-in-air").unwrap().make)();
    scene.materials[1].regions.remove(0);
    let err = mpmice_systems::setup::build(&scene, 1)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("materials[*].regions") && err.contains("Σθ = 1"),
        "{err}"
    );
    // as built in, the regions fill every cell exactly
    let scene = (builtin::find("steel-disk-in-air").unwrap().make)();
    assert!(mpmice_systems::setup::build(&scene, 1).is_ok());
}
