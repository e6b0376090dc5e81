//! The hot loops run compiled for x86-64-v3 where the processor has it (`engine::cpu`), and
//! that must not change a bit: each scene's final checkpoint is byte-equal when the baseline
//! path is forced. One test in this file: the level is a process-wide switch.

use mpmice_engine::cpu;
use mpmice_scenarios::builtin;
use mpmice_scenarios::runner::{self, RunOptions};

/// The final checkpoint of `name` with `sets`, run on 2 threads for at most `steps` steps.
fn checkpoint(name: &str, sets: &[&str], steps: u64, dir: &std::path::Path) -> Vec<u8> {
    let path = dir.join(format!("{name}.ck"));
    let opts = RunOptions {
        threads: 2,
        overrides: sets.iter().map(|s| s.to_string()).collect(),
        max_steps: Some(steps),
        checkpoint: Some(path.clone()),
        ..Default::default()
    };
    let scene = (builtin::find(name).expect("built-in scene").make)();
    runner::run(&scene, &opts).expect("runs");
    std::fs::read(&path).expect("checkpoint written")
}

#[test]
fn the_wide_instruction_path_gives_the_baseline_bits() {
    let cases: [(&str, &[&str], u64); 7] = [
        ("bench-block", &["resolution=32"], 40),
        ("bench-block", &["resolution=32", "shape_function=gimp"], 40),
        ("bench-block-3d", &["resolution=8"], 20),
        ("bench-gas", &["resolution=32"], 20),
        ("cylinder", &["resolution=12"], 60),
        ("disk-in-tension", &[], 60),
        ("sod", &["resolution=100"], 60),
    ];
    let dir = std::env::temp_dir().join(format!("mpmice-cpu-dispatch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, sets, steps) in cases {
        cpu::force_baseline(true);
        assert_eq!(cpu::level(), cpu::Level::Baseline);
        let base = checkpoint(name, sets, steps, &dir);
        cpu::force_baseline(false);
        let wide = checkpoint(name, sets, steps, &dir);
        assert!(
            base == wide,
            "{name} {sets:?}: the {} path changed the bits",
            cpu::level().name()
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
