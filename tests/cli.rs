//! The user-facing contract of the `mpmice` binary: `run` on a scene file writes VTK and a
//! `summary.json` with the documented keys; invalid input exits with code 2 and a message that
//! names the field and the allowed range; `show` prints a scene file that parses back.

mod scratch;

use std::path::Path;
use std::process::Command;

const BLOCK: &str = r#"
name = "cli-block"
dimension = 2
resolution = 8
end_time = 0.02
fixed_dt = 1e-3
shape_function = "linear"
effects = ["solid_mechanics", "gravity"]
gravity = [0.0, -9.8, 0.0]
[domain]
lower = [0.0, 0.0, 0.0]
upper = [1.0, 1.0, 0.0]
[domain.boundaries]
y_lower = { type = "wall" }
[[materials]]
name = "block"
density = 1000.0
model = { type = "linear_elastic", youngs_modulus = 1e5, poisson_ratio = 0.3 }
[[materials.regions]]
shape = { type = "box", lower = [0.25, 0.25, 0.0], upper = [0.75, 0.75, 0.0] }
"#;

fn tmp(name: &str) -> scratch::ScratchDir {
    scratch::ScratchDir::new("cli", name)
}

fn mpmice(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mpmice"))
        .args(args)
        .output()
        .expect("run mpmice");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn scene_file(dir: &Path) -> String {
    let p = dir.join("block.toml");
    std::fs::write(&p, BLOCK).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn run_writes_vtk_series_and_summary_with_contract_keys() {
    let dir = tmp("run");
    let scene = scene_file(&dir);
    let out = dir.join("out");
    let (code, _, err) = mpmice(&[
        "run",
        &scene,
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
        "--quiet",
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "effects",
        "schedule",
        "steps",
        "sim_time",
        "wall_seconds",
        "threads",
        "cells",
        "particles",
        "metrics",
        "invariants",
        "status",
    ] {
        assert!(
            summary.get(key).is_some(),
            "summary.json lacks `{key}`: {summary}"
        );
    }
    assert_eq!(summary["status"], "ok");
    assert_eq!(summary["threads"], 2);
    assert_eq!(summary["cells"], 64);
    assert_eq!(
        summary["particles"], 64,
        "2×2 particles in each of 16 cells"
    );
    assert!((summary["sim_time"].as_f64().unwrap() - 0.02).abs() < 1e-12);
    assert!(
        summary["invariants"]["mass_relative_change"]
            .as_f64()
            .unwrap()
            .abs()
            < 1e-14
    );
    let pvd = std::fs::read_to_string(out.join("series.pvd")).unwrap();
    let particle_frames = pvd.matches("file=\"particles_block_").count();
    let cell_frames = pvd.matches("file=\"cells_").count();
    assert_eq!(particle_frames, 21, "initial frame + 20 frames: {pvd}");
    assert_eq!(
        cell_frames, 21,
        "an MPM-only scene writes the solid's cells too: {pvd}"
    );
    let first = out.join("particles_block_00000.vtp");
    let vtp = std::fs::read_to_string(first).unwrap();
    assert!(vtp.contains("NumberOfPoints=\"64\""));
    assert!(vtp.contains("Name=\"stress\" NumberOfComponents=\"9\""));
    let vti = std::fs::read_to_string(out.join("cells_00000.vti")).unwrap();
    for field in ["block/density", "block/velocity", "block/vol_frac"] {
        assert!(
            vti.contains(&format!("Name=\"{field}\"")),
            "cells_00000.vti lacks {field}"
        );
    }
}

#[test]
fn invalid_input_exits_2_and_names_the_field() {
    let dir = tmp("invalid");
    let scene = scene_file(&dir);
    let cases: [(&[&str], &[&str]); 9] = [
        (
            &["--set", "fixed_dt=5e-2"],
            &["fixed_dt", "stable step", "solid `block` wave speed"],
        ),
        (
            &["--set", "effects=[\"solid_mechanics\", \"heat_source\"]"],
            &["heat_source", "needs a [heat_source] table"],
        ),
        (
            &[
                "--set",
                "heat_source={ material = 0, power = 1.0, end = 1.0 }",
            ],
            &["heat_source.material", "not a fluid"],
        ),
        (
            &["--set", "materials.0.density=-1"],
            &["materials[0].density", "> 0"],
        ),
        (&["--set", "cfl=1.5"], &["cfl", "(0, 1)"]),
        (
            &["--set", "materials[0].model.poisson_ratio=0.5"],
            &["materials[0].model.poisson_ratio", "(-1, 0.5)"],
        ),
        (&["--set", "speed=3"], &["unknown field `speed`"]),
        (
            &[
                "--set",
                "materials.0.regions.0.shape.upper=[1.5, 0.75, 0.0]",
            ],
            &["materials[0].regions[0].shape", "outside the domain"],
        ),
        (
            &["--set", "shape_function=cubic"],
            &["shape_function", "linear", "gimp"],
        ),
    ];
    for (sets, needles) in cases {
        let mut args = vec![
            "run",
            scene.as_str(),
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend_from_slice(sets);
        let (code, _, err) = mpmice(&args);
        assert_eq!(code, 2, "{sets:?}: expected exit 2, stderr: {err}");
        for n in needles {
            assert!(
                err.contains(n),
                "{sets:?}: stderr does not mention `{n}`: {err}"
            );
        }
        assert!(!err.contains("panicked"), "{err}");
    }
    let (code, _, err) = mpmice(&["run", "no-such-scene"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown scene `no-such-scene`"), "{err}");
}

#[test]
fn show_prints_a_scene_file_that_runs_the_same() {
    let dir = tmp("show");
    let scene = scene_file(&dir);
    let (code, toml, err) = mpmice(&["show", &scene, "--set", "resolution=4"]);
    assert_eq!(code, 0, "{err}");
    assert!(toml.contains("resolution = 4"));
    let shown = dir.join("shown.toml");
    std::fs::write(&shown, &toml).unwrap();
    let a = mpmice_engine::scene::Scene::from_toml(&toml).unwrap();
    let mut b = mpmice_engine::scene::Scene::from_toml(BLOCK).unwrap();
    b.resolution = 4;
    assert_eq!(a, b);
    let (code, out, err) = mpmice(&["schedule", shown.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("13 advect solids"), "{out}");
    assert!(
        out.contains("advect_particles_with_stress<2, 2, LinearElastic>"),
        "{out}"
    );
}

#[test]
fn an_unstable_run_exits_1_with_a_diagnosis_keeps_the_frames_and_the_last_good_state() {
    let dir = tmp("unstable");
    let scene = scene_file(&dir);
    let out = dir.join("out");
    // Δt 1.9× the stable step (allowed up to 2×): the solid's energy budget breaks at step 9
    // (the block would invert at step 12).
    let (code, _, err) = mpmice(&[
        "run",
        &scene,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "fixed_dt=2e-2",
        "--set",
        "end_time=2.0",
    ]);
    assert_eq!(code, 1, "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let status = summary["status"].as_str().unwrap();
    assert!(status.starts_with("failed: timestep"), "{status}");
    assert!(status.contains("material `block` particle"), "{status}");
    assert!(
        out.join("particles_block_00000.vtp").exists(),
        "the initial frame is kept"
    );
    assert!(
        out.join("particles_block_failure.vtp").exists(),
        "the failing state is written for inspection"
    );
    // the checkpoint of the last good frame (a frame every 5 steps) restarts
    let failed_at: u64 = status["failed: timestep ".len()..]
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{status}"));
    let last_frame = failed_at / 5 * 5;
    let ck = out.join("checkpoint.ck");
    assert_eq!(summary["checkpoint"], ck.to_str().unwrap());
    let (code, _, err) = mpmice(&[
        "run",
        &scene,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "fixed_dt=2e-2",
        "--set",
        "end_time=2.0",
        "--restart",
        ck.to_str().unwrap(),
        "--max-steps",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(summary_of(&out)["steps"], last_frame + 1);
}

/// Every `.vtp`/`.vti` in `dir` ends with the XML end tag (none was cut short), and no
/// temporary file of an atomic write is left.
fn assert_frames_complete(dir: &Path) -> usize {
    let mut frames = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "temporary file left: {name}");
        if name.ends_with(".vtp") || name.ends_with(".vti") {
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(text.ends_with("</VTKFile>\n"), "{name} is truncated");
            frames += 1;
        }
    }
    frames
}

fn summary_of(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Start a long run (a steel disk in air, with particles and cells), wait until the summary
/// `status` is `running`, send `signal` with `kill`, and return the exit code.
fn interrupt(out: &Path, extra: &[&str], signal: &str) -> i32 {
    let mut args = vec![
        "run",
        "steel-disk-in-air",
        "--quiet",
        "--threads",
        "2",
        "--set",
        "resolution=16",
        "--set",
        "end_time=100",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let mut child = Command::new(env!("CARGO_BIN_EXE_mpmice"))
        .args(&args)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("run mpmice");
    let running = || {
        std::fs::read_to_string(out.join("summary.json"))
            .is_ok_and(|s| s.contains("\"status\": \"running\""))
    };
    for _ in 0..3000 {
        if running() {
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(running(), "the run did not start");
    let pid = child.id().to_string();
    let sent = Command::new("kill").args([signal, &pid]).status().unwrap();
    assert!(sent.success());
    child.wait().unwrap().code().unwrap_or(-1)
}

/// SIGINT: the run finishes its step, writes its last frame, a checkpoint and the summary
/// (status `interrupted`), exits 130; every frame file is complete. A restart from that
/// checkpoint into the same directory continues the frame numbers, and SIGTERM stops it the
/// same way with exit code 143.
#[test]
fn a_signal_stops_the_run_cleanly_with_checkpoint_and_summary() {
    let dir = tmp("signal");
    let out = dir.join("out");
    let code = interrupt(&out, &[], "-INT");
    assert_eq!(code, 130);
    let summary = summary_of(&out);
    assert_eq!(summary["status"], "interrupted", "{summary}");
    let ck = out.join("checkpoint.ck");
    assert_eq!(summary["checkpoint"], ck.to_str().unwrap());
    assert!(ck.exists());
    let frames = assert_frames_complete(&out);
    assert!(
        frames >= 4,
        "initial + interrupted frame, particles and cells: {frames}"
    );
    assert!(out.join("particles_steel_00001.vtp").exists());
    let steps = summary["steps"].as_u64().unwrap();
    let code = interrupt(&out, &["--restart", ck.to_str().unwrap()], "-TERM");
    assert_eq!(code, 143);
    let resumed = summary_of(&out);
    assert_eq!(resumed["status"], "interrupted");
    assert!(resumed["steps"].as_u64().unwrap() >= steps);
    assert_eq!(resumed["span"]["from_step"], 0);
    assert_eq!(
        resumed["span"]["metrics_from_step"], 0,
        "the analysis state is carried"
    );
    assert_frames_complete(&out);
    assert!(out.join("cells_00002.vti").exists(), "frame numbers go on");
}

/// `--checkpoint-every 5` (steps) and `2e-3s` (simulated time) write the checkpoint during
/// the run (a run cut at 7 steps has one from step 5, resp. 6, although no final checkpoint
/// was asked for); a bad value is refused with exit 2.
#[test]
fn checkpoint_every_writes_checkpoints_during_the_run() {
    let dir = tmp("every");
    let scene = scene_file(&dir);
    for (every, at) in [("5", 5), ("2e-3s", 6)] {
        let out = dir.join(format!("out-{every}"));
        let o = out.to_str().unwrap();
        let (code, _, err) = mpmice(&[
            "run",
            &scene,
            "--quiet",
            "--out",
            o,
            "--max-steps",
            "7",
            "--checkpoint-every",
            every,
        ]);
        assert_eq!(code, 0, "{err}");
        let ck = out.join("checkpoint.ck");
        assert_eq!(summary_of(&out)["checkpoint"], ck.to_str().unwrap());
        let (code, _, err) = mpmice(&[
            "run",
            &scene,
            "--quiet",
            "--out",
            o,
            "--max-steps",
            "1",
            "--restart",
            ck.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        assert_eq!(summary_of(&out)["steps"], at + 1, "{every}");
    }
    for bad in ["0", "0s", "often", "1e-3"] {
        let (code, _, err) = mpmice(&["run", &scene, "--quiet", "--checkpoint-every", bad]);
        assert_eq!(code, 2, "{bad}: {err}");
        assert!(err.contains("--checkpoint-every"), "{err}");
    }
}

/// The checkpoint path is checked before the run: one that cannot be written is refused with
/// exit 2, naming it, and nothing runs (no summary).
#[test]
fn an_unwritable_checkpoint_path_is_refused_before_the_run() {
    let dir = tmp("ckpath");
    let scene = scene_file(&dir);
    let out = dir.join("out");
    let ck = dir.join("no-such-dir").join("state.ck");
    let (code, _, err) = mpmice(&[
        "run",
        &scene,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--checkpoint",
        ck.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(ck.to_str().unwrap()), "{err}");
    assert!(!out.join("summary.json").exists());
}

/// An output directory that holds another scene's run, or other files, is refused (exit 2,
/// naming it and `--force`); the same scene may rerun into it, and `--force` writes anyway.
#[test]
fn an_output_directory_of_another_scene_is_refused_without_force() {
    let dir = tmp("force");
    let scene = scene_file(&dir);
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let block = ["run", &scene, "--quiet", "--out", o, "--max-steps", "2"];
    assert_eq!(mpmice(&block).0, 0);
    assert_eq!(mpmice(&block).0, 0, "the same scene reruns");
    let sod = [
        "run",
        "sod",
        "--quiet",
        "--out",
        o,
        "--set",
        "end_time=1e-4",
    ];
    let (code, _, err) = mpmice(&sod);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(o) && err.contains("cli-block") && err.contains("--force"),
        "{err}"
    );
    let (code, _, err) = mpmice(&[&sod[..], &["--force"]].concat());
    assert_eq!(code, 0, "{err}");
    assert_eq!(summary_of(&out)["scenario"], "sod");
    let (code, _, err) = mpmice(&["run", &scene, "--quiet", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "a directory of other files: {err}");
    assert!(err.contains("--force"), "{err}");
}

#[test]
fn study_says_a_metric_is_not_numeric_and_varies_several_keys() {
    let dir = tmp("study");
    let out = dir.join("study");
    let (code, _, err) = mpmice(&[
        "study",
        "colliding-disks",
        "--metric",
        "rebounded",
        "--resolutions",
        "8",
        "--set",
        "end_time=1e-3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "stderr: {err}");
    assert!(
        err.contains("`rebounded`") && err.contains("not numeric"),
        "stderr: {err}"
    );
    let (code, table, err) = mpmice(&[
        "study",
        "sod",
        "--metric",
        "l1_density",
        "--resolutions",
        "25,50",
        "--vary",
        "advection_order=1,2",
        "--vary",
        "cfl=0.5,0.25",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    for series in [
        "advection_order=1 cfl=0.5",
        "advection_order=1 cfl=0.25",
        "advection_order=2 cfl=0.5",
        "advection_order=2 cfl=0.25",
    ] {
        assert_eq!(
            table.matches(&format!("| {series} |")).count(),
            3,
            "two runs and the order of `{series}`: {table}"
        );
    }
    assert!(err.contains("[8/8]"), "progress per run: {err}");
    let csv = std::fs::read_to_string(out.join("study.csv")).unwrap();
    assert!(
        csv.starts_with(
            "variant,resolution,cells,particles,steps,wall_seconds,peak_memory_mb,error"
        )
    );
    let svg = std::fs::read_to_string(out.join("study.svg")).unwrap();
    assert!(
        svg.contains("advection_order=2 cfl=0.25 (order"),
        "legend with the fitted order"
    );
}

/// A study stopped by SIGINT during its second run exits 130 and keeps the first run's row
/// in study.csv (written when that run finished); the table is never half written. A bad
/// resolution anywhere in the list is refused (exit 2) before the first run.
#[test]
fn an_interrupted_study_keeps_its_finished_runs() {
    let dir = tmp("study-signal");
    let out = dir.join("study");
    let (code, _, err) = mpmice(&[
        "study",
        "sod",
        "--metric",
        "l1_density",
        "--resolutions",
        "50,400000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "stderr: {err}");
    assert!(
        err.contains("resolution") && err.contains("100000"),
        "{err}"
    );
    assert!(
        !err.contains("running") && !out.exists(),
        "no run started: {err}"
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_mpmice"))
        .args([
            "study",
            "sod",
            "--metric",
            "l1_density",
            "--resolutions",
            "50,100000",
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run mpmice");
    let csv = out.join("study.csv");
    for _ in 0..3000 {
        if csv.exists() {
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the study ended early");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(csv.exists(), "the first run's row was not written");
    std::thread::sleep(std::time::Duration::from_millis(200));
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(130), "stderr: {err}");
    assert!(err.contains("interrupted by SIGINT"), "stderr: {err}");
    assert!(err.contains("kept the 1 finished run"), "stderr: {err}");
    let rows: Vec<String> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect();
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert!(rows[0].starts_with(",50,"), "{rows:?}");
}

/// Peak memory of `bench-gas` at 512² over two steps, with or without a VTK frame per step.
fn peak_memory_mb(dir: &Path, vtk: bool) -> f64 {
    let out = dir.join(format!("vtk-{vtk}"));
    let (code, _, err) = mpmice(&[
        "run",
        "bench-gas",
        "--set",
        "resolution=512",
        "--set",
        &format!("output.vtk={vtk}"),
        "--set",
        "output.frames=1",
        "--set",
        "end_time=2e-6",
        "--threads",
        "1",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["steps"].as_u64().unwrap() >= 2, "{summary}");
    summary["peak_memory_mb"]
        .as_f64()
        .expect("Linux reports the peak")
}

/// Writing frames streams the columns into the files: no whole-file string, no copies of
/// stored columns (it used to add ~1.5× the state's memory).
#[test]
fn vtk_frames_add_little_to_the_peak_memory() {
    let dir = tmp("memory");
    let without = peak_memory_mb(&dir, false);
    let with = peak_memory_mb(&dir, true);
    let frame = std::fs::metadata(dir.join("vtk-true/cells_00000.vti"))
        .unwrap()
        .len() as f64
        / (1024.0 * 1024.0);
    assert!(
        with - without < 0.25 * frame,
        "peak {without:.0} MiB without frames, {with:.0} MiB with frames of {frame:.0} MiB"
    );
}
