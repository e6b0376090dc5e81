//! A scene on several ranks (ranks as threads, `ThreadComm`) gives the 1-rank state bit for
//! bit: the gathered checkpoint of the N-rank run is byte-equal to the 1-rank checkpoint, on
//! 1D, 2D and 3D rank grids, with even and uneven cuts, across periodic wraps and physical
//! faces, at both advection orders.

use mpmice_engine::components::{CellFields, Material, SharedCells};
use mpmice_engine::dist::Decomposition;
use mpmice_engine::io::checkpoint;
use mpmice_engine::resources::GridRes;
use mpmice_engine::scene::Scene;
use mpmice_engine::sim::Simulation;
use mpmice_scenarios::builtin;
use mpmice_scenarios::distributed::{decompose, run_threads, step_to_end};
use mpmice_systems::models::ModelRegistry;

fn scene(name: &str, sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    (builtin::find(name).expect("built-in").make)()
        .with_overrides(&sets)
        .expect("overrides")
}

/// The 1-rank run after `steps` steps (2 threads).
fn one_rank(scene: &Scene, steps: u64) -> Simulation {
    let mut sim = mpmice_systems::setup::build(scene, 2).expect("builds");
    assert!(
        step_to_end(&mut sim, Some(steps)).is_none(),
        "1-rank run fails"
    );
    sim
}

/// The gathered state of the run on `dec` (1 thread per rank).
fn on_ranks(scene: &Scene, dec: &Decomposition, steps: u64) -> Simulation {
    let (whole, stop) =
        run_threads(scene, &ModelRegistry::default(), dec, 1, Some(steps)).expect("builds");
    assert!(stop.is_none(), "distributed run fails: {stop:?}");
    whole
}

/// The first cell field (material, column, storage cell) where two runs differ, if any.
fn first_difference(a: &mut Simulation, b: &mut Simulation) -> Option<String> {
    let grid = a.world.resource::<GridRes>().0.clone();
    let cols = |w: &mut bevy_ecs::world::World| -> Vec<(usize, Vec<Vec<u64>>)> {
        let mut q = w.query::<(&Material, &CellFields)>();
        let mut v: Vec<_> = q
            .iter(w)
            .map(|(m, c)| {
                let s = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                let vel: Vec<f64> = c.vel.iter().flat_map(|v| v.to_array()).collect();
                (
                    m.index,
                    vec![
                        s(&c.mass),
                        s(&vel),
                        s(&c.temp),
                        s(&c.sp_vol),
                        s(&c.vol_frac),
                        s(&c.rho_micro),
                        s(&c.sound_speed),
                        s(&c.kappa),
                    ],
                )
            })
            .collect();
        v.sort_by_key(|(i, _)| *i);
        let sh = w.resource::<SharedCells>();
        let s = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        v.push((
            usize::MAX,
            vec![s(&sh.press_eq), s(&sh.press), s(&sh.del_press)],
        ));
        v
    };
    let names = [
        "mass",
        "vel",
        "temp",
        "sp_vol",
        "vol_frac",
        "rho_micro",
        "sound_speed",
        "kappa",
    ];
    for ((m, ca), (_, cb)) in cols(&mut a.world).iter().zip(cols(&mut b.world).iter()) {
        for (k, (x, y)) in ca.iter().zip(cb).enumerate() {
            let lanes = x.len() / grid.num_cells();
            let differs = |i: &usize| x[*i] != y[*i];
            let interior = |i: &usize| grid.is_interior_cell(grid.cell_ijk(*i / lanes));
            let first = (0..x.len()).filter(differs).find(interior);
            if let Some(i) = first.or_else(|| (0..x.len()).find(differs)) {
                let name = if *m == usize::MAX {
                    ["press_eq", "press", "del_press"][k]
                } else {
                    names[k]
                };
                return Some(format!(
                    "material {m} {name} at cell {:?}: {} vs {}",
                    grid.cell_ijk(i / lanes),
                    f64::from_bits(x[i]),
                    f64::from_bits(y[i])
                ));
            }
        }
    }
    None
}

fn assert_bitwise(name: &str, sets: &[&str], steps: u64, grids: &[[usize; 3]]) {
    assert_scene_bitwise(&scene(name, sets), steps, grids);
}

fn assert_scene_bitwise(s: &Scene, steps: u64, grids: &[[usize; 3]]) {
    let (name, sets) = (&s.name, "");
    let mut reference = one_rank(s, steps);
    let reference_bytes = checkpoint::encode(&mut reference.world, "", &[]).expect("encodes");
    for ranks in grids {
        let n = ranks.iter().product();
        let dec = decompose(s, n, Some(*ranks)).expect("decomposes");
        let mut got = on_ranks(s, &dec, steps);
        let bytes = checkpoint::encode(&mut got.world, "", &[]).expect("encodes");
        assert!(
            bytes == reference_bytes,
            "{name} {sets} on ranks {ranks:?} differs from 1 rank after {steps} steps: {}",
            first_difference(&mut reference, &mut got).unwrap_or("in the clock".into())
        );
    }
}

#[test]
fn shock_tubes_on_2_3_and_4_ranks_equal_one_rank() {
    assert_bitwise(
        "sod",
        &["resolution=64"],
        60,
        &[[2, 1, 1], [3, 1, 1], [4, 1, 1]],
    );
    assert_bitwise("air-helium", &["resolution=48"], 40, &[[3, 1, 1]]);
    assert_bitwise(
        "sod",
        &["resolution=40", "advection_order=1"],
        40,
        &[[3, 1, 1]],
    );
}

#[test]
fn periodic_advection_across_the_wrap_equals_one_rank() {
    assert_bitwise("advect", &["resolution=24"], 30, &[[2, 1, 1], [3, 1, 1]]);
}

/// One gas in a periodic box with a pressure and velocity pulse across the wrap: a single
/// fluid's donor ghosts carry the half-step density factor of their owner inside the domain,
/// and across the periodic wrap none (as the periodic ghost of one rank), in 1D and 2D.
#[test]
fn a_single_gas_pulse_across_the_periodic_wrap_equals_one_rank() {
    let toml = |dim: usize| {
        format!(
            r#"
format_version = 1
name = "periodic-pulse-{dim}d"
dimension = {dim}
resolution = 24
end_time = 1.0
effects = ["fluid_flow"]
[domain]
lower = [0.0, 0.0, 0.0]
upper = [1.0, {y}, 0.0]
[domain.boundaries]
x_lower = {{ type = "periodic" }}
x_upper = {{ type = "periodic" }}
y_lower = {{ type = "periodic" }}
y_upper = {{ type = "periodic" }}
[[materials]]
name = "air"
density = 1.18
specific_heat = 716.0
eos = {{ type = "ideal_gas", gamma = 1.4 }}
regions = [
  {{ shape = {{ type = "everywhere" }}, velocity = [30.0, 20.0, 0.0], temperature = 300.0, pressure = 101325.0 }},
  {{ shape = {{ type = "box", lower = [0.0, 0.0, -1.0], upper = [0.15, 0.2, 1.0] }}, velocity = [-60.0, 40.0, 0.0], temperature = 300.0, pressure = 202650.0 }},
]
"#,
            y = if dim == 2 { 1.0 } else { 0.0 }
        )
    };
    let one_d = Scene::from_toml(&toml(1)).expect("1D scene");
    assert_scene_bitwise(&one_d, 40, &[[2, 1, 1], [3, 1, 1]]);
    let two_d = Scene::from_toml(&toml(2)).expect("2D scene");
    assert_scene_bitwise(&two_d, 25, &[[2, 2, 1], [1, 3, 1]]);
}

#[test]
fn two_gas_2d_and_3d_benches_on_rank_grids_equal_one_rank() {
    assert_bitwise(
        "bench-gas",
        &["resolution=24"],
        20,
        &[[2, 2, 1], [3, 1, 1], [1, 3, 1]],
    );
    assert_bitwise("bench-gas-3d", &["resolution=12"], 8, &[[1, 2, 2]]);
}

#[test]
fn a_hydrostatic_column_cut_across_gravity_equals_one_rank() {
    assert_bitwise(
        "hydrostatic",
        &["resolution=48"],
        30,
        &[[2, 1, 1], [3, 1, 1]],
    );
}

/// `mpmice run` with its arguments in a fresh output directory `dir`; (exit code, stderr).
fn mpmice(dir: &std::path::Path, args: &[&str]) -> (i32, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mpmice"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("mpmice runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `mpmice run --ranks 3` (ranks as threads) writes the 1-rank run's checkpoint, frames and
/// exact-solution error; a bad rank grid and a scene with solids get clear messages.
#[test]
fn the_cli_on_ranks_writes_what_one_rank_writes() {
    let dir = std::env::temp_dir().join(format!("mpmice-ranks-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run = |out: &str, extra: &[&str]| {
        let ck = format!("{out}.ck");
        let mut args = vec![
            "run",
            "sod",
            "--set",
            "resolution=90",
            "--quiet",
            "--out",
            out,
        ];
        args.extend_from_slice(&["--checkpoint", &ck]);
        args.extend_from_slice(extra);
        let (code, err) = mpmice(&dir, &args);
        assert_eq!(code, 0, "{args:?}: {err}");
    };
    run("one", &["--threads", "2"]);
    run("three", &["--ranks", "3"]);
    let read = |p: &str| std::fs::read(dir.join(p)).unwrap_or_else(|e| panic!("{p}: {e}"));
    assert!(read("one.ck") == read("three.ck"), "checkpoints differ");
    assert!(
        read("one/cells_00005.vti") == read("three/cells_00005.vti"),
        "frames differ"
    );
    let metrics = |p: &str| {
        let s: serde_json::Value = serde_json::from_slice(&read(p)).unwrap();
        (s["metrics"].clone(), s["ranks"].clone())
    };
    let (m1, r1) = metrics("one/summary.json");
    let (m3, r3) = metrics("three/summary.json");
    assert_eq!(m1, m3);
    assert!(m1["l1_density"].as_f64().unwrap() > 0.0);
    assert_eq!((r1, r3), (serde_json::Value::Null, serde_json::json!(3)));

    let (code, err) = mpmice(&dir, &["run", "sod", "--ranks", "2x0", "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("rank grid"), "{err}");
    let (code, err) = mpmice(&dir, &["run", "sod", "--ranks", "500", "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("ranks along x must be in 1..="), "{err}");
    let (code, err) = mpmice(&dir, &["run", "vibrating-bar", "--ranks", "2", "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("fluid-only"), "{err}");
    // the 1-rank schedule holds no exchange and no reduction; rank 0's holds each of them
    let listing = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_mpmice"))
            .args(args)
            .output()
            .expect("mpmice runs");
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let one = listing(&["schedule", "bench-gas"]);
    let four = listing(&["schedule", "bench-gas", "--ranks", "2x2"]);
    for system in [
        "reduce_time_step",
        "exchange_pressure",
        "exchange_lagrangian",
        "exchange_donors",
        "exchange_state",
        "reduce_failure",
    ] {
        assert!(!one.contains(system), "1 rank schedules {system}");
        assert!(
            four.contains(system),
            "4 ranks do not schedule {system}:\n{four}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A set-up error in one block only (a cell of the right state below the pressure floor)
/// reaches every rank before the first exchange: the run on 2 ranks returns the error, naming
/// the rank, instead of leaving rank 0 waiting for a rank that stopped.
#[test]
fn a_set_up_error_in_one_block_stops_every_rank() {
    let mut s = scene("sod", &["resolution=40"]);
    s.materials[0].regions[1].pressure = Some(1e-13);
    let (tx, rx) = std::sync::mpsc::channel();
    let dec = decompose(&s, 2, Some([2, 1, 1])).expect("decomposes");
    for comm in mpmice_engine::dist::ThreadComm::world(2) {
        let (s, dec, tx) = (s.clone(), dec.clone(), tx.clone());
        std::thread::spawn(move || {
            let comm: std::sync::Arc<dyn mpmice_engine::dist::Comm> = std::sync::Arc::new(comm);
            let rank = mpmice_engine::dist::Rank::new(comm, dec);
            let built = mpmice_systems::setup::build_rank(&s, &ModelRegistry::default(), rank, 1);
            let _ = tx.send(built.map(|_| ()).map_err(|e| e.to_string()));
        });
    }
    for _ in 0..2 {
        let got = rx
            .recv_timeout(std::time::Duration::from_secs(60))
            .expect("every rank returned (none waits forever)");
        let text = got.expect_err("the bad cell is refused on every rank");
        assert!(
            text.contains("(rank 1)") && text.contains("pressure floor"),
            "{text}"
        );
    }
}
