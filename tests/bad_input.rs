//! Bad input is refused before anything runs or is allocated: exit code 2, no panic, and a
//! message that names the field (NaN where a number is needed, TOML syntax errors with their
//! line and column, nested field paths with every index, grids larger than the machine's
//! memory). Output that cannot be written names its path.

mod scratch;

use std::process::Command;

fn mpmice(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mpmice"))
        .args(args)
        .output()
        .expect("run mpmice");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> scratch::ScratchDir {
    scratch::ScratchDir::new("bad", name)
}

#[test]
fn bad_values_exit_2_naming_the_field() {
    let dir = tmp("values");
    let syntax = dir.join("syntax.toml");
    std::fs::write(&syntax, "name = \"x\"\ndimension = 2\nresolution = = 4\n").unwrap();
    let syntax = syntax.to_str().unwrap().to_string();
    // (scene, --set values, what stderr must mention)
    let cases: &[(&str, &[&str], &[&str])] = &[
        (
            "elastic-drop",
            &["gravity=[nan, -9.8, 0.0]"],
            &["gravity[0]", "finite"],
        ),
        // a start below the ICE step's absolute pressure floor (LeBlanc's tube at 1000× its
        // pressure ratio) is refused instead of failing at step 1 on 267 clamped cells
        (
            "leblanc",
            &[
                "materials.0.regions.1.pressure=6.7e-14",
                "materials.0.regions.1.temperature=6.7e-11",
            ],
            &["materials[0].regions", "pressure floor"],
        ),
        // gravity without the `gravity` effect was ignored: the disk never fell, status `ok`
        (
            "steel-disk-in-air",
            &["gravity=[0.0, -9.81, 0.0]"],
            &["gravity", "`gravity` effect is off"],
        ),
        (
            "solid-gas-drag",
            &["effects=[\"solid_mechanics\", \"fluid_flow\"]"],
            &["exchange.momentum", "`momentum_exchange` effect is off"],
        ),
        // a 2D gas went unstable at CFL 0.6 (sane at 0.55): the disk at rest stopped at step 8 on the
        // solid energy budget at 0.9, a gas with a 10 % pressure bump at the pressure floor
        (
            "steel-disk-in-air",
            &["cfl=0.9"],
            &["cfl", "(0, 0.5]", "2D scene with fluids"],
        ),
        (
            "bench-gas-3d",
            &["cfl=0.45"],
            &["cfl", "(0, 0.4]", "3D scene with fluids"],
        ),
        (
            "elastic-drop",
            &["materials.0.regions.0.velocity=[nan, 0.0, 0.0]"],
            &["materials[0].regions[0].velocity[0]", "finite"],
        ),
        (
            "sod",
            &["materials.0.viscosity=nan"],
            &["materials[0].viscosity", "≥ 0"],
        ),
        (
            "colliding-disks",
            &["materials.0.regions.1.shape.center=[nan, 0.5, 0.0]"],
            &["materials[0].regions[1].shape.center[0]", "finite"],
        ),
        (
            "air-helium",
            &["materials.1.regions.0.velocity=[1.0, 2.0]"],
            &["materials[1].regions[0].velocity", "length 3"],
        ),
        (
            "elastic-drop",
            &["materials.0.model.poisson_ratio=0.5"],
            &["materials[0].model.poisson_ratio", "(-1, 0.5)"],
        ),
        (
            "elastic-drop",
            &["materials.0.model.poisson_ratio=\"soft\""],
            &["materials[0].model.poisson_ratio", "f64"],
        ),
        (
            "sod",
            &["materials.0.eos.gamma=1.0"],
            &["materials[0].eos.gamma", "> 1"],
        ),
        (
            "elastic-drop",
            &["domain.upper=[1e30, 1.0, 0.0]"],
            &["resolution", "domain.upper", "GiB", "this machine has"],
        ),
        (
            "elastic-drop",
            &["resolution=100000"],
            &["resolution", "GiB", "this machine has"],
        ),
        (
            "solid-gas-heat-exchange",
            &["materials.0.regions.0.volume_fraction=0.0"],
            &["materials[0].regions[0].volume_fraction", "(0, 1]"],
        ),
        (
            "solid-gas-drag",
            &[
                "exchange.heat=[1e3]",
                "effects=[\"solid_mechanics\", \"fluid_flow\", \"momentum_exchange\", \"heat_exchange\"]",
            ],
            &["exchange", "one exchange"],
        ),
        (&syntax, &[], &["scene file", "line 3, column"]),
    ];
    for (scene, sets, needles) in cases {
        let mut args = vec!["run", scene, "--quiet", "--out", dir.to_str().unwrap()];
        for s in *sets {
            args.extend_from_slice(&["--set", s]);
        }
        let (code, err) = mpmice(&args);
        assert_eq!(code, 2, "{scene} {sets:?}: expected exit 2, stderr: {err}");
        for n in *needles {
            assert!(
                err.contains(n),
                "{scene} {sets:?}: stderr does not mention `{n}`: {err}"
            );
        }
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn output_that_cannot_be_written_names_its_path() {
    let dir = tmp("io");
    let file = dir.join("a-file");
    std::fs::write(&file, "").unwrap();
    let out = file.join("out");
    let (code, err) = mpmice(&[
        "run",
        "sod",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "end_time=1e-9",
    ]);
    assert_ne!(code, 0, "{err}");
    assert!(err.contains(out.to_str().unwrap()), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// A restart from a checkpoint that is missing, not a checkpoint, or of another scene is bad
/// input (exit 2, naming the file), and so is a study with a bad `--vary`, override or
/// metric; none panics.
#[test]
fn bad_restart_and_study_input_exit_2() {
    let dir = tmp("restart-study");
    let ck = dir.join("sod.ck");
    let out = dir.join("out");
    let (o, c) = (out.to_str().unwrap(), ck.to_str().unwrap());
    let sod = [
        "run",
        "sod",
        "--quiet",
        "--out",
        o,
        "--set",
        "end_time=1e-4",
    ];
    let (code, err) = mpmice(&[&sod[..], &["--checkpoint", c]].concat());
    assert_eq!(code, 0, "{err}");
    let junk = dir.join("junk.ck");
    std::fs::write(&junk, "not a checkpoint").unwrap();
    let missing = dir.join("missing.ck");
    let (j, m) = (junk.to_str().unwrap(), missing.to_str().unwrap());
    let other = dir.join("other");
    let cases: &[(&[&str], &[&str])] = &[
        (&[&sod[..], &["--restart", m]].concat(), &[m, "cannot read"]),
        (
            &[&sod[..], &["--restart", j]].concat(),
            &[j, "not a valid checkpoint"],
        ),
        (
            &[
                "run",
                "sod",
                "--quiet",
                "--out",
                other.to_str().unwrap(),
                "--set",
                "resolution=50",
                "--restart",
                c,
            ],
            &[c, "different scene"],
        ),
        (
            &[
                "study",
                "sod",
                "--metric",
                "l1_density",
                "--resolutions",
                "8",
                "--vary",
                "cfl",
            ],
            &["--vary", "KEY=V1,V2"],
        ),
        (
            &[
                "study",
                "sod",
                "--metric",
                "l1_density",
                "--resolutions",
                "8",
                "--vary",
                "speed=1,2",
            ],
            &["unknown field `speed`"],
        ),
        (
            &[
                "study",
                "sod",
                "--metric",
                "l1_density",
                "--resolutions",
                "0",
            ],
            &["resolution"],
        ),
        (
            &[
                "study",
                "sod",
                "--metric",
                "nope",
                "--resolutions",
                "8",
                "--set",
                "end_time=1e-4",
            ],
            &["--metric", "no metric `nope`"],
        ),
    ];
    for (args, needles) in cases {
        let (code, err) = mpmice(args);
        assert_eq!(code, 2, "{args:?}: expected exit 2, stderr: {err}");
        for n in *needles {
            assert!(
                err.contains(n),
                "{args:?}: stderr does not mention `{n}`: {err}"
            );
        }
        assert!(!err.contains("panicked"), "{err}");
    }
}
