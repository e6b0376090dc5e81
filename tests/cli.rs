//! The user-facing contract of the `mpmice` binary: `run` on a scene file writes VTK and a
//! `summary.json` with the documented keys; invalid input exits with code 2 and a message that
//! names the field and the allowed range; `show` prints a scene file that parses back.

use std::path::{Path, PathBuf};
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

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mpmice-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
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
    let cases: [(&[&str], &[&str]); 8] = [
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
fn an_unstable_run_exits_1_with_a_diagnosis_and_keeps_the_frames_before() {
    let dir = tmp("unstable");
    let scene = scene_file(&dir);
    let out = dir.join("out");
    // Δt 50× the stable step: the block inverts within a few steps.
    let (code, _, err) = mpmice(&[
        "run",
        &scene,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "fixed_dt=5e-2",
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
