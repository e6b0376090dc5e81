//! Restart from a checkpoint: N steps equal k steps + checkpoint + restart + (N − k) steps,
//! bit for bit; a checkpoint of another scene is refused with a one-line reason.

use mpmice_engine::components::Particles;
use mpmice_engine::io::checkpoint;
use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{RunOptions, run};

fn particles_after(
    scene: &mpmice_engine::scene::Scene,
    steps: u64,
    restart: Option<&std::path::Path>,
) -> Particles {
    let mut sim = mpmice_systems::setup::build(scene, 2).unwrap();
    if let Some(path) = restart {
        checkpoint::restore(&mut sim.world, &scene.to_toml(), path).unwrap();
    }
    let mut n = 0;
    sim.run_while(
        |_| {
            n += 1;
            n <= steps
        },
        |_| {},
    )
    .unwrap();
    sim.world
        .query::<&Particles>()
        .single(&sim.world)
        .unwrap()
        .clone()
}

#[test]
fn checkpoint_restart_continues_bit_for_bit() {
    let scene = (builtin::find("colliding-disks").unwrap().make)();
    let dir = std::env::temp_dir().join(format!("mpmice-restart-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ck = dir.join("state.ck");
    // k = 25 steps through the runner, which writes the checkpoint.
    let opts = RunOptions {
        threads: 2,
        max_steps: Some(25),
        checkpoint: Some(ck.clone()),
        ..Default::default()
    };
    let s = run(&scene, &opts).unwrap();
    assert_eq!(s.steps, 25);
    let straight = particles_after(&scene, 50, None);
    let resumed = particles_after(&scene, 25, Some(&ck));
    assert_eq!(straight.len(), resumed.len());
    for i in 0..straight.len() {
        assert_eq!(
            straight.x[i].to_array().map(f64::to_bits),
            resumed.x[i].to_array().map(f64::to_bits),
            "x of particle {i}"
        );
        assert_eq!(
            straight.v[i].to_array().map(f64::to_bits),
            resumed.v[i].to_array().map(f64::to_bits),
            "v of particle {i}"
        );
        assert_eq!(
            straight.def_grad[i].to_cols_array().map(f64::to_bits),
            resumed.def_grad[i].to_cols_array().map(f64::to_bits),
            "F of particle {i}"
        );
    }
    // The runner resumes too, and counts the steps from the checkpoint on.
    let opts = RunOptions {
        threads: 2,
        max_steps: Some(25),
        restart: Some(ck.clone()),
        ..Default::default()
    };
    let s = run(&scene, &opts).unwrap();
    assert_eq!(s.steps, 50);
    // Another scene (here: another resolution) is refused.
    let other = scene
        .with_overrides(&["resolution=10".to_string()])
        .unwrap();
    let mut sim = mpmice_systems::setup::build(&other, 1).unwrap();
    let err = checkpoint::restore(&mut sim.world, &other.to_toml(), &ck).unwrap_err();
    assert!(err.contains("different scene"), "{err}");
}
