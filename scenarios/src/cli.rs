//! The `mpmice` command line: `list`, `show`, `run`, `schedule`, `bench`, `study`.
//!
//! Exit codes: 0 success, 1 the run failed (diagnosis printed, last good frames kept),
//! 2 invalid input (unknown scene, bad parameter, unreadable file or checkpoint, an output
//! directory of another scene), 128 + the signal number (130 SIGINT, 143 SIGTERM) for a run
//! stopped by a signal (after its step, with its checkpoint and summary written).

/// `println!` that ignores a closed pipe (`mpmice schedule cylinder | head`) instead of
/// panicking.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

use crate::builtin;
use crate::runner::{self, RunOptions};
use clap::{Parser, Subcommand};
use mpmice_engine::scene::Scene;
use mpmice_systems::models::ModelRegistry;
use std::path::PathBuf;
use std::time::Instant;

/// MPM-ICE: material point method solids in a multi-material compressible Eulerian fluid.
#[derive(Parser, Debug)]
#[command(name = "mpmice", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// List the built-in scenes (NAME<TAB>description).
    List,
    /// Print a scene as TOML (a valid scene file).
    Show {
        /// Built-in scene name or path to a scene .toml file.
        scene: String,
        /// Override a field, e.g. --set resolution=64 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Run a scene: VTK frames, summary.json, progress.
    Run {
        /// Built-in scene name or path to a scene .toml file.
        scene: String,
        /// Output directory (default: out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a field, e.g. --set resolution=64 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// Write a checkpoint at the end of the run (also the file of --checkpoint-every, of
        /// an interrupted run and of a failed one; default for those: OUT/checkpoint.ck).
        #[arg(long, value_name = "FILE")]
        checkpoint: Option<PathBuf>,
        /// Also write the checkpoint every N steps (`500`) or every T of simulated time
        /// (`2e-3s`).
        #[arg(long, value_name = "N|Ts")]
        checkpoint_every: Option<runner::CheckpointEvery>,
        /// Write into an output directory that holds another scene's run.
        #[arg(long)]
        force: bool,
        /// Continue from a checkpoint written by the same scene.
        #[arg(long, value_name = "FILE")]
        restart: Option<PathBuf>,
        /// Stop after N steps.
        #[arg(long, value_name = "N")]
        max_steps: Option<u64>,
        /// Run on several ranks, as threads of this process: a count (`4`: a balanced rank
        /// grid) or a rank grid (`2x2x1`); `--threads` is then per rank (default 1). Fluid-only
        /// scenes; the result is the 1-rank result bit for bit.
        #[arg(long, value_name = "N|PxQxR")]
        ranks: Option<RankSpec>,
    },
    /// Print the scheduled systems of one step, in run order, grouped by step.
    Schedule {
        /// Built-in scene name or path to a scene .toml file.
        scene: String,
        /// Override a field (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// The schedule of rank 0 of a run on these ranks (`4` or `2x2x1`): with its exchange
        /// and reduction systems.
        #[arg(long, value_name = "N|PxQxR")]
        ranks: Option<RankSpec>,
    },
    /// Accuracy against cost: run a scene at several resolutions, tabulate and plot an error
    /// metric against resolution and wall-clock time, fit the order of accuracy.
    Study {
        /// Built-in scene name or path to a scene .toml file.
        scene: String,
        /// Comma-separated resolutions, coarse to fine.
        #[arg(long, value_delimiter = ',', default_values_t = vec![16usize, 32, 64])]
        resolutions: Vec<usize>,
        /// The metric of summary.json to study (e.g. velocity_error, l1_density).
        #[arg(long)]
        metric: String,
        /// Also vary a key: KEY=V1,V2,... (repeatable: one series per combination of the
        /// values of every --vary, their cartesian product).
        #[arg(long, value_name = "KEY=V1,V2")]
        vary: Vec<String>,
        /// Override a field (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output directory for study.md, study.csv, study.svg (default: out/study-<scene>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Time the stepping loop alone (no output, warm-up excluded); prints one JSON object.
    Bench {
        /// Built-in scene name or path to a scene .toml file.
        scene: String,
        /// Override a field (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Timed steps.
        #[arg(long, default_value_t = 50)]
        steps: u64,
        /// Warm-up steps (not timed).
        #[arg(long, default_value_t = 5)]
        warmup: u64,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
}

/// Resolve a scene argument: a file path, or a built-in name.
pub fn load_scene(arg: &str) -> Result<Scene, String> {
    let path = std::path::Path::new(arg);
    if arg.ends_with(".toml") || path.is_file() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read scene file {arg}: {e}"))?;
        return Scene::from_toml(&text).map_err(|e| format!("{arg}: {e}"));
    }
    builtin::find(arg).map(|b| (b.make)()).ok_or_else(|| {
        let names: Vec<_> = builtin::all().iter().map(|b| b.name).collect();
        format!(
            "unknown scene `{arg}`; built-in scenes: {}",
            names.join(", ")
        )
    })
}

fn scene_with(arg: &str, sets: &[String]) -> Result<Scene, String> {
    let scene = load_scene(arg)?;
    let scene = scene.with_overrides(sets).map_err(|e| e.to_string())?;
    ModelRegistry::default()
        .validate(&scene)
        .map_err(|e| e.to_string())?;
    Ok(scene)
}

/// Run the command line; returns the process exit code.
pub fn main_with(args: impl IntoIterator<Item = String>) -> i32 {
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match cli.command {
        Command::List => {
            for b in builtin::all() {
                out!("{}\t{}", b.name, b.description);
            }
            0
        }
        Command::Show { scene, sets } => match scene_with(&scene, &sets) {
            Ok(s) => {
                print!("{}", s.to_toml());
                0
            }
            Err(e) => fail_input(&e),
        },
        Command::Schedule { scene, sets, ranks } => {
            let s = match scene_with(&scene, &sets) {
                Ok(s) => s,
                Err(e) => return fail_input(&e),
            };
            let built = match ranks {
                None => mpmice_systems::setup::build_builder(&s, &Default::default()),
                Some(spec) => {
                    crate::distributed::decompose(&s, spec.count, spec.grid).and_then(|dec| {
                        mpmice_systems::setup::rank_builder(&s, &Default::default(), dec)
                    })
                }
            };
            match built {
                Ok(b) => {
                    out!(
                        "# {} — effects: {}",
                        s.name,
                        s.effect_set().names().join(", ")
                    );
                    // every step of the chain, each system under its part (solid, coupling,
                    // fluid) in run order; a step with no system says so
                    let listing = b.listing();
                    // steps 6, 9–11 of the fluids are done inside the fused step-8 pass
                    use mpmice_engine::schedule::Step as S;
                    let fused = listing.iter().any(|i| {
                        i.name.starts_with("sources_") && i.name.contains("specific_volume")
                    });
                    let fused_steps = [
                        S::FacePressure,
                        S::LagrangianValues,
                        S::Exchange,
                        S::SpecificVolume,
                    ];
                    for step in mpmice_engine::schedule::Step::ALL {
                        out!("{}", step.label());
                        let mut any = false;
                        for item in listing.iter().filter(|i| i.step == step) {
                            out!("    {:<9} {}", item.part.name(), item.name);
                            any = true;
                        }
                        if fused && fused_steps.contains(&step) {
                            out!("    fluid     (in the step-8 fluid pass)");
                        } else if !any {
                            out!("    (nothing in this scene)");
                        }
                    }
                    0
                }
                Err(e) => fail_input(&e.to_string()),
            }
        }
        Command::Run {
            scene,
            out,
            sets,
            threads,
            quiet,
            checkpoint,
            checkpoint_every,
            force,
            restart,
            max_steps,
            ranks,
        } => {
            let s = match scene_with(&scene, &[]) {
                Ok(s) => s,
                Err(e) => return fail_input(&e),
            };
            let name = s.name.clone();
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(&name));
            let opts = RunOptions {
                out_dir: Some(out.clone()),
                threads,
                progress: !quiet,
                overrides: sets,
                checkpoint,
                checkpoint_every,
                restart,
                max_steps,
                force,
                ..Default::default()
            };
            crate::signals::install();
            // under mpirun (built with the `mpi` feature): this process is one rank
            #[cfg(feature = "mpi")]
            if let Some(rank) = mpi_rank() {
                let (session, comm) = match rank {
                    Ok(r) => r,
                    Err(e) => {
                        eprintln!("error: MPI: {e}");
                        return 2;
                    }
                };
                let root = comm.rank() == 0;
                let grid = ranks.and_then(|r| r.grid);
                let code = match runner::run_on_ranks(&s, &opts, comm, grid) {
                    Ok(Some(summary)) => report_run(&summary, &out),
                    Ok(None) => 0,
                    Err(e) => {
                        if root {
                            eprintln!("error: {e}");
                        }
                        e.exit_code()
                    }
                };
                // MPI_Finalize before the process exits
                drop(session);
                return code;
            }
            let result = match ranks {
                None => runner::run(&s, &opts),
                Some(spec) => run_on_thread_ranks(&s, opts, spec),
            };
            match result {
                Ok(summary) => report_run(&summary, &out),
                Err(e) => {
                    eprintln!("error: {e}");
                    e.exit_code()
                }
            }
        }
        Command::Study {
            scene,
            resolutions,
            metric,
            vary,
            sets,
            out,
            threads,
        } => {
            let s = match scene_with(&scene, &sets) {
                Ok(s) => s,
                Err(e) => return fail_input(&e),
            };
            let dir = out.unwrap_or_else(|| PathBuf::from("out").join(format!("study-{}", s.name)));
            let title = format!("{}: {metric} vs cost", s.name);
            // every finished run is written at once, so a failed or interrupted study keeps
            // the runs it has done
            let mut write_error = None;
            let mut written = 0;
            let mut write_points = |points: &[crate::study::StudyPoint]| {
                if write_error.is_none() {
                    match crate::study::write(&dir, points, &title, &metric) {
                        Ok(()) => written = points.len(),
                        Err(e) => write_error = Some(e),
                    }
                }
            };
            crate::signals::install();
            let result = crate::study::run_study(
                &s,
                &[],
                &resolutions,
                &metric,
                &vary,
                threads,
                &mut write_points,
            );
            if let Some(e) = write_error {
                eprintln!("error: writing the study into {}: {e}", dir.display());
                return 1;
            }
            match result {
                Ok(points) => {
                    print!("{}", crate::study::markdown(&points, &metric));
                    eprintln!("wrote {}/study.{{md,csv,svg}}", dir.display());
                    0
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    if written > 0 {
                        eprintln!(
                            "kept the {written} finished run(s) in {}/study.{{md,csv,svg}}",
                            dir.display()
                        );
                    }
                    e.exit_code()
                }
            }
        }
        Command::Bench {
            scene,
            sets,
            steps,
            warmup,
            threads,
        } => {
            let s = match scene_with(&scene, &sets) {
                Ok(s) => s,
                Err(e) => return fail_input(&e),
            };
            if let Err(e) =
                mpmice_systems::setup::check_fixed_time_step(&s, &ModelRegistry::default())
            {
                return fail_input(&e.to_string());
            }
            match bench(&s, steps, warmup, threads) {
                Ok(json) => {
                    out!("{json}");
                    0
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    1
                }
            }
        }
    }
}

/// 0 for a completed run, 128 + the signal for an interrupted one, 1 for a failed one.
fn run_exit_code(summary: &runner::Summary) -> i32 {
    if summary.ok() {
        0
    } else if summary.interrupted() {
        let signal = crate::signals::received().unwrap_or(2);
        eprintln!(
            "interrupted by {}: stopped after step {}",
            crate::signals::name(signal),
            summary.steps
        );
        128 + signal
    } else {
        1
    }
}

fn fail_input(msg: &str) -> i32 {
    eprintln!("error: {msg}");
    2
}

/// Time `steps` steps after `warmup` steps; end time is ignored.
pub fn bench(scene: &Scene, steps: u64, warmup: u64, threads: usize) -> Result<String, String> {
    let mut scene = scene.clone();
    scene.end_time = f64::MAX / 4.0;
    let mut sim = mpmice_systems::setup::build(&scene, threads).map_err(|e| e.to_string())?;
    let particles = sim.particle_count();
    let cells = sim
        .world
        .resource::<mpmice_engine::resources::GridRes>()
        .0
        .num_interior_cells();
    let mut n = 0;
    sim.run_while(
        |_| {
            n += 1;
            n <= warmup
        },
        |_| {},
    )
    .map_err(|f| f.to_string())?;
    sim.world
        .resource_mut::<mpmice_engine::schedule::StepTimings>()
        .reset();
    let t0 = Instant::now();
    let mut k = 0;
    sim.run_while(
        |_| {
            k += 1;
            k <= steps
        },
        |_| {},
    )
    .map_err(|f| f.to_string())?;
    let wall = t0.elapsed().as_secs_f64();
    let per_sec = steps as f64 / wall;
    let json = serde_json::json!({
        "scenario": scene.name,
        "resolution": scene.resolution,
        "shape_function": scene.shape_function,
        "advection_order": scene.advection_order,
        "steps": steps,
        "threads": sim.threads(),
        "cpu": mpmice_engine::cpu::level().name(),
        "particles": particles,
        "cells": cells,
        "wall_seconds": wall,
        "steps_per_second": per_sec,
        "particle_steps_per_second": per_sec * particles as f64,
        "cell_steps_per_second": per_sec * cells as f64,
        "step_share": runner::step_shares(&sim),
    });
    Ok(serde_json::to_string_pretty(&json).unwrap())
}

/// `--ranks`: a rank count or a rank grid `PxQxR`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RankSpec {
    /// Number of ranks.
    pub count: usize,
    /// The rank grid, if given.
    pub grid: Option<[usize; 3]>,
}

impl std::str::FromStr for RankSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: give a rank count (4) or a rank grid (2x2x1), each ≥ 1");
        let parts: Vec<usize> = s
            .split('x')
            .map(|p| p.trim().parse::<usize>().map_err(|_| bad()))
            .collect::<Result<_, _>>()?;
        if parts.is_empty() || parts.len() > 3 || parts.contains(&0) {
            return Err(bad());
        }
        let count = parts.iter().product();
        let grid = (parts.len() > 1).then(|| {
            let mut g = [1; 3];
            g[..parts.len()].copy_from_slice(&parts);
            g
        });
        Ok(Self { count, grid })
    }
}

/// `mpmice run --ranks`: the ranks as threads of this process (one rayon worker each unless
/// `--threads` says otherwise); rank 0's summary.
fn run_on_thread_ranks(
    scene: &mpmice_engine::scene::Scene,
    mut opts: RunOptions,
    spec: RankSpec,
) -> Result<runner::Summary, runner::RunError> {
    if opts.threads == 0 {
        opts.threads = 1;
    }
    let comms = mpmice_engine::dist::ThreadComm::world(spec.count);
    let opts = &opts;
    let results: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = comms
            .into_iter()
            .map(|c| {
                s.spawn(move || {
                    let comm: std::sync::Arc<dyn mpmice_engine::dist::Comm> =
                        std::sync::Arc::new(c);
                    runner::run_on_ranks(scene, opts, comm, spec.grid)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join()).collect()
    });
    let mut summary = None;
    for r in results {
        match r {
            Ok(Ok(Some(s))) => summary = Some(s),
            Ok(Ok(None)) => {}
            Ok(Err(e)) => return Err(e),
            Err(_) => {
                return Err(runner::RunError::Io(std::io::Error::other(
                    "a rank thread panicked",
                )));
            }
        }
    }
    summary.ok_or_else(|| runner::RunError::Io(std::io::Error::other("rank 0 returned no summary")))
}

/// The closing lines of `mpmice run` and its exit code.
fn report_run(summary: &runner::Summary, out: &std::path::Path) -> i32 {
    let metrics = serde_json::to_string(&summary.metrics).unwrap_or_default();
    let ranks = summary
        .ranks
        .map(|r| format!("{r} ranks × "))
        .unwrap_or_default();
    eprintln!(
        "{}: {} steps, t = {:.4e} s, {:.2} s wall, {ranks}{} threads; metrics {metrics}; status {}",
        summary.scenario,
        summary.steps,
        summary.sim_time,
        summary.wall_seconds,
        summary.threads,
        summary.status
    );
    if let Some(c) = &summary.checkpoint {
        eprintln!("wrote checkpoint {c}");
    }
    eprintln!("wrote {}", out.join("summary.json").display());
    run_exit_code(summary)
}

/// This process's MPI rank when `mpirun` (Open MPI, or a PMI launcher) started it with more
/// than one rank: the session guard (dropped before the process exits) and the world.
/// What `mpi_rank` starts: the session guard and the world communicator.
#[cfg(feature = "mpi")]
type MpiRank = (
    mpmice_engine::dist::mpi::MpiSession,
    std::sync::Arc<dyn mpmice_engine::dist::Comm>,
);

#[cfg(feature = "mpi")]
fn mpi_rank() -> Option<Result<MpiRank, mpmice_engine::dist::mpi::MpiInitError>> {
    let size = ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .find_map(|k| std::env::var(k).ok()?.parse::<usize>().ok())?;
    if size < 2 {
        return None;
    }
    let r = mpmice_engine::dist::mpi::init();
    if r.is_ok() {
        mpmice_engine::dist::mpi::abort_on_panic();
    }
    Some(r)
}
