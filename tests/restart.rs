//! Restart from a checkpoint: N steps equal k steps + checkpoint + restart + (N − k) steps,
//! bit for bit; a checkpoint of another scene is refused with a one-line reason.

mod scratch;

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
    let dir = scratch::ScratchDir::new("restart", "bits");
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

/// The `file` attributes of a `series.pvd`, in order.
fn pvd_files(dir: &std::path::Path) -> Vec<String> {
    let pvd = std::fs::read_to_string(dir.join("series.pvd")).unwrap();
    pvd.split("file=\"")
        .skip(1)
        .map(|s| s[..s.find('"').unwrap()].to_string())
        .collect()
}

/// The particle frames of a `series.pvd` (each frame also has a `cells_*.vti`), in order.
fn particle_frames(dir: &std::path::Path) -> Vec<String> {
    let files = pvd_files(dir);
    let cells: Vec<&String> = files.iter().filter(|f| f.starts_with("cells_")).collect();
    let particles: Vec<String> = files
        .iter()
        .filter(|f| f.starts_with("particles_"))
        .cloned()
        .collect();
    assert_eq!(
        cells.len(),
        particles.len(),
        "one cell file per frame: {files:?}"
    );
    for (i, c) in cells.iter().enumerate() {
        assert_eq!(*c, &format!("cells_{i:05}.vti"), "{files:?}");
    }
    particles
}

/// A run stopped by `--max-steps` and restarted into the same output directory continues it:
/// frame numbers go on where they stopped, the `.pvd` keeps the earlier frames, the state
/// reached at the stop is a frame, and the invariants and the time-step record cover the
/// whole run, equal to the bit to those of the same run done in one go, and so do the metrics
/// (the analysis' state travels in the checkpoint).
#[test]
fn a_restart_into_its_output_directory_continues_frames_and_whole_run_invariants() {
    let scene = (builtin::find("colliding-disks").unwrap().make)()
        .with_overrides(&["resolution=10".to_string(), "output.frames=300".to_string()])
        .unwrap();
    let root = scratch::ScratchDir::new("restart", "out");
    let opts = |dir: &str, steps: u64, restart: Option<std::path::PathBuf>| RunOptions {
        out_dir: Some(root.join(dir)),
        threads: 2,
        max_steps: Some(steps),
        restart,
        ..Default::default()
    };
    let straight = run(&scene, &opts("straight", 60, None)).unwrap();
    let mut first = opts("split", 25, None);
    first.checkpoint = Some(root.join("split.ck"));
    let part = run(&scene, &first).unwrap();
    let split = root.join("split");
    let frames_before = particle_frames(&split);
    assert_eq!(
        frames_before.last().unwrap(),
        &format!("particles_disks_{:05}.vtp", frames_before.len() - 1),
        "the state at --max-steps is the last frame: {frames_before:?}"
    );
    assert_eq!(part.span["to_step"], 25);
    let resumed = run(&scene, &opts("split", 35, Some(root.join("split.ck")))).unwrap();
    assert_eq!(resumed.steps, straight.steps);
    let frames = particle_frames(&split);
    assert_eq!(frames[..frames_before.len()], frames_before[..]);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f, &format!("particles_disks_{i:05}.vtp"), "{frames:?}");
        assert!(split.join(f).exists(), "{f}");
    }
    assert!(frames.len() > frames_before.len() + 1);
    assert_eq!(
        serde_json::to_string(&resumed.invariants).unwrap(),
        serde_json::to_string(&straight.invariants).unwrap(),
        "whole-run invariants"
    );
    assert_eq!(
        serde_json::to_string(&resumed.time_step).unwrap(),
        serde_json::to_string(&straight.time_step).unwrap()
    );
    assert_eq!(
        serde_json::to_string(&resumed.metrics).unwrap(),
        serde_json::to_string(&straight.metrics).unwrap(),
        "whole-run metrics"
    );
    assert_eq!(resumed.span["from_step"], 0);
    assert_eq!(resumed.span["metrics_from_step"], 0);
    assert_eq!(straight.span["metrics_from_step"], 0);
}

/// Every built-in scene's analysis carries its state: after a few observed steps, a fresh
/// analysis given the saved state saves the same bytes and reports the same metrics.
#[test]
fn every_builtin_analysis_state_round_trips() {
    for b in builtin::all() {
        let scene = (b.make)();
        if b.name.starts_with("bench-") {
            continue; // no analysis; large grids
        }
        let Some(mut a) = mpmice_scenarios::analysis::make(&scene).unwrap() else {
            continue;
        };
        let mut sim = mpmice_systems::setup::build(&scene, 2).unwrap();
        a.observe(&sim.world);
        for _ in 0..3 {
            sim.step().unwrap();
            a.observe(&sim.world);
        }
        let saved = a
            .save_state()
            .unwrap_or_else(|| panic!("{}: no state", b.name));
        let mut fresh = mpmice_scenarios::analysis::make(&scene).unwrap().unwrap();
        fresh.restore_state(&saved).unwrap();
        assert!(fresh.save_state().unwrap() == saved, "{}", b.name);
        assert_eq!(
            serde_json::to_string(&fresh.finish(&sim.world)).unwrap(),
            serde_json::to_string(&a.finish(&sim.world)).unwrap(),
            "{}",
            b.name
        );
    }
}
