//! Running a scene: build, step to the end time inside the rayon pool, observe the analysis,
//! write VTK frames, checkpoints and `summary.json`, report progress, stop with a diagnosis on
//! failure.
//!
//! A run loses nothing: every file is written atomically; `summary.json` is written when the
//! run starts (status `"running"`) and when it stops; a run stopped by SIGINT/SIGTERM (see
//! [`crate::signals`]) finishes its step and writes its last frame, a checkpoint and the
//! summary with status `"interrupted"`; a failed run writes the checkpoint of its last good
//! state (the last frame or periodic checkpoint). A checkpoint carries what the summary needs
//! (frame numbering and the `.pvd`, the initial totals, the time-step record, the analysis'
//! running state), so a restart continues the output and the invariants and metrics cover
//! the whole run.

use crate::analysis::{self, Analysis};
use crate::invariants::{self, MaterialTotals};
use crate::output::{FrameWriter, at_path};
use crate::watch::{InvariantWatch, Violation};
use bevy_ecs::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};
use mpmice_engine::components::SharedCells;
use mpmice_engine::dist::Comm;
use mpmice_engine::error::{RunFailure, SceneError, SceneErrors};
use mpmice_engine::io::checkpoint;
use mpmice_engine::io::vtk::PvdEntry;
use mpmice_engine::resources::{GridRes, SimClock, TimeStepControl};
use mpmice_engine::scene::Scene;
use mpmice_engine::schedule::Step;
use mpmice_systems::models::ModelRegistry;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use thiserror::Error;

/// The file name of the checkpoint an interrupted or failed run (or `checkpoint_every`)
/// writes into the output directory when no checkpoint path is given.
pub const DEFAULT_CHECKPOINT: &str = "checkpoint.ck";

/// How to run a scene.
#[derive(Clone, Default)]
pub struct RunOptions {
    /// Output directory (VTK frames, `summary.json`); `None` writes nothing.
    pub out_dir: Option<PathBuf>,
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// Show progress on stderr.
    pub progress: bool,
    /// Constitutive models available to the scene.
    pub models: ModelRegistry,
    /// `key=value` overrides applied to the scene.
    pub overrides: Vec<String>,
    /// Stop after this many steps even if the end time is not reached (the state reached is
    /// written as a frame).
    pub max_steps: Option<u64>,
    /// Write a checkpoint here at the end of the run. The periodic checkpoints, that of an
    /// interrupted run and that of a failed run (its last good state: the last frame or
    /// periodic checkpoint) go here too, or to `out_dir/checkpoint.ck` without it. Checked
    /// writable before the run starts.
    pub checkpoint: Option<PathBuf>,
    /// Also write a checkpoint this often during the run.
    pub checkpoint_every: Option<CheckpointEvery>,
    /// Restore this checkpoint before stepping.
    pub restart: Option<PathBuf>,
    /// Write into an output directory that holds another scene's run (or other files).
    pub force: bool,
}

/// How often a run writes a checkpoint besides the final one: every N steps (counted from
/// the start of the whole run, so a restart keeps the cadence) or every T of simulated time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CheckpointEvery {
    /// Every N steps.
    Steps(u64),
    /// Every T seconds of simulated time.
    Time(f64),
}

impl std::str::FromStr for CheckpointEvery {
    type Err = String;

    /// `N` (steps, ≥ 1) or `Ts` (simulated seconds, > 0): `500`, `2e-3s`.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "--checkpoint-every: expected N (steps, an integer ≥ 1) or T followed by `s` (simulated seconds, > 0), e.g. 500 or 2e-3s; got `{s}`"
            )
        };
        if let Some(t) = s.trim().strip_suffix('s') {
            let t: f64 = t.trim().parse().map_err(|_| bad())?;
            return if t > 0.0 && t.is_finite() {
                Ok(CheckpointEvery::Time(t))
            } else {
                Err(bad())
            };
        }
        match s.trim().parse::<u64>() {
            Ok(n) if n >= 1 => Ok(CheckpointEvery::Steps(n)),
            _ => Err(bad()),
        }
    }
}

/// What `summary.json` holds.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Scene name.
    pub scenario: String,
    /// Effects declared by the scene.
    pub effects: Vec<String>,
    /// Systems in run order.
    pub schedule: Vec<String>,
    /// Steps taken (from the start of the whole run, restarts included).
    pub steps: u64,
    /// Simulated time reached (s).
    pub sim_time: f64,
    /// Wall time of the stepping loop including output (s), of this process.
    pub wall_seconds: f64,
    /// Peak resident memory of the process when the run ended (MiB; Linux `VmHWM`, null
    /// where the OS does not report it).
    pub peak_memory_mb: Option<f64>,
    /// Worker threads (per rank on several ranks).
    pub threads: usize,
    /// Ranks of a distributed run (absent on one rank).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ranks: Option<usize>,
    /// A distributed run's ghost-layer exchanges per step: bytes and messages sent, by the
    /// busiest rank and by all ranks (absent on one rank).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub halo: Option<Value>,
    /// Instruction set of the hot loops (`x86-64` or `x86-64-v3`, see `mpmice_engine::cpu`;
    /// the results are the same bits with either).
    pub cpu: String,
    /// Interior cells.
    pub cells: usize,
    /// Particles (all solids).
    pub particles: usize,
    /// The scene's accuracy numbers (observed from `span.metrics_from_step` on).
    pub metrics: Map<String, Value>,
    /// Conservation checks (from the start of the whole run).
    pub invariants: Map<String, Value>,
    /// The time steps taken: first, smallest (and what limited it, at which step), largest.
    pub time_step: Map<String, Value>,
    /// What the numbers cover: `from_step`/`from_time` (start of the whole run),
    /// `to_step`/`to_time`, `metrics_from_step`/`metrics_from_time` (where the analysis
    /// started observing: the start of the whole run, or the restart's state for an analysis
    /// that keeps no state in the checkpoint).
    pub span: Map<String, Value>,
    /// The last checkpoint written, if any.
    pub checkpoint: Option<String>,
    /// `"ok"`, `"running"` (written at the start), `"interrupted"` or a diagnosis
    /// (`"failed: ..."`).
    pub status: String,
}

/// `Summary::status` of a run stopped by a signal.
pub const INTERRUPTED: &str = "interrupted";

impl Summary {
    /// Did the run complete without failure?
    pub fn ok(&self) -> bool {
        self.status == "ok"
    }

    /// Was the run stopped by SIGINT or SIGTERM?
    pub fn interrupted(&self) -> bool {
        self.status == INTERRUPTED
    }

    /// A metric as f64 (panics with the metric's name if missing — for tests).
    pub fn metric(&self, name: &str) -> f64 {
        self.metrics
            .get(name)
            .and_then(Value::as_f64)
            .unwrap_or_else(|| {
                panic!(
                    "metric `{name}` missing; have {:?}",
                    self.metrics.keys().collect::<Vec<_>>()
                )
            })
    }

    /// An invariant as f64.
    pub fn invariant(&self, name: &str) -> f64 {
        self.invariants
            .get(name)
            .and_then(Value::as_f64)
            .unwrap_or_else(|| panic!("invariant `{name}` missing"))
    }
}

/// Why a run could not start or write its output.
#[derive(Debug, Error)]
pub enum RunError {
    /// Invalid scene or parameters.
    #[error("{0}")]
    Scene(#[from] SceneErrors),
    /// Invalid run options (output directory, checkpoint path).
    #[error("{0}")]
    Input(String),
    /// Output could not be written.
    #[error("output: {0}")]
    Io(#[from] std::io::Error),
    /// Restart failed (unreadable checkpoint, or one of another scene).
    #[error("restart: {0}")]
    Restart(String),
}

impl RunError {
    /// The process exit code: 2 for bad input (scene, options, checkpoint), 1 for output that
    /// failed during the run.
    pub fn exit_code(&self) -> i32 {
        match self {
            RunError::Io(_) => 1,
            _ => 2,
        }
    }
}

impl From<SceneError> for RunError {
    fn from(e: SceneError) -> Self {
        RunError::Scene(SceneErrors(vec![e]))
    }
}

/// What a checkpoint carries for the run driver (the engine stores it as opaque bytes).
#[derive(Clone, Default, Serialize, Deserialize)]
struct DriverState {
    frames: usize,
    pvd: Vec<PvdEntry>,
    next_frame: f64,
    next_checkpoint_time: f64,
    totals0: Vec<MaterialTotals>,
    time_step: TimeStepStats,
    start_step: u64,
    start_time: f64,
    /// [`Analysis::save_state`] when the checkpoint was written.
    analysis: Option<Vec<u8>>,
    /// The solids' sanity record (energy budget and extremes) when it was written.
    #[serde(default)]
    solid_sanity: Option<mpmice_systems::mpm::sanity::SolidSanity>,
}

impl DriverState {
    /// The state a run starts from: the checkpoint's `driver` block (its `.pvd` limited to the
    /// frames `out_dir` holds, for a restart into another directory), or a fresh one at the
    /// simulation's current state.
    fn resumed(
        driver: Option<DriverState>,
        out_dir: Option<&Path>,
        sim: &mut mpmice_engine::sim::Simulation,
        frame_dt: f64,
    ) -> Self {
        if let Some(mut d) = driver {
            if let Some(dir) = out_dir {
                d.pvd.retain(|e| dir.join(&e.file).exists());
            }
            if let Some(s) = d.solid_sanity.clone() {
                sim.world.insert_resource(s);
            }
            return d;
        }
        let clock = sim.clock().clone();
        DriverState {
            next_frame: clock.time + frame_dt,
            next_checkpoint_time: clock.time,
            totals0: invariants::totals(&mut sim.world),
            start_step: clock.step,
            start_time: clock.time,
            ..Default::default()
        }
    }
}

/// Run `scene` (after `opts.overrides`) to its end time.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Summary, RunError> {
    let scene = scene.with_overrides(&opts.overrides)?;
    opts.models.validate(&scene)?;
    let analysis = analysis::make(&scene)?;
    let mut sim = mpmice_systems::setup::build_with(&scene, &opts.models, opts.threads)?;
    mpmice_systems::setup::check_fixed_time_step(&scene, &opts.models)?;
    let checkpoint_path = prepare_output(&scene, opts)?;
    let driver = match &opts.restart {
        Some(path) => {
            let bytes = checkpoint::restore_with(&mut sim.world, &scene.to_toml(), path)
                .map_err(RunError::Restart)?;
            decode_driver(&bytes, path)?
        }
        None => None,
    };
    let mut run = RunLoop::new(&scene, &mut sim, opts, driver, analysis, checkpoint_path)?;
    run.start(&mut sim, &scene, opts.restart.is_some())?;
    let t0 = Instant::now();
    let (result, stop) = step_loop(&mut sim, &mut run, opts.max_steps);
    run.wall = t0.elapsed().as_secs_f64();
    run.conclude(&mut sim, &scene, &result, stop, opts, |_| {})
}

/// Run `scene` as one rank of a distributed run over `comm` (every rank calls this, with the
/// same arguments): each rank steps its block ([`crate::distributed`]); rank 0 keeps the
/// whole-grid world for the output, gathers the ranks' cells into it whenever the output
/// needs the state (a frame, a checkpoint, an analysis or invariant watch that observes every
/// step, the end), and writes what a 1-rank run writes, the same bits. Returns the summary on
/// rank 0, `None` on the others. `ranks`: the rank grid (`None`: balanced).
pub fn run_on_ranks(
    scene: &Scene,
    opts: &RunOptions,
    comm: Arc<dyn Comm>,
    ranks: Option<[usize; 3]>,
) -> Result<Option<Summary>, RunError> {
    let scene = scene.with_overrides(&opts.overrides)?;
    opts.models.validate(&scene)?;
    if opts.restart.is_some() {
        return Err(RunError::Input(
            "--restart with --ranks: a run on several ranks cannot restart yet (restart it on one rank: the checkpoint is the 1-rank one)".into(),
        ));
    }
    let dec = crate::distributed::decompose(&scene, comm.size(), ranks)?;
    let root = comm.rank() == 0;
    let rank = mpmice_engine::dist::Rank::new(comm.clone(), dec);
    let mut mine = mpmice_systems::setup::build_rank(&scene, &opts.models, rank, opts.threads)?;
    // rank 0's output side; every rank learns whether it could start
    let mut whole = None;
    let set_up = || -> Result<_, RunError> {
        let analysis = analysis::make(&scene)?;
        let mut sim = mpmice_systems::setup::build_with(&scene, &opts.models, opts.threads)?;
        mpmice_systems::setup::check_fixed_time_step(&scene, &opts.models)?;
        let checkpoint_path = prepare_output(&scene, opts)?;
        let mut run = RunLoop::new(&scene, &mut sim, opts, None, analysis, checkpoint_path)?;
        run.start(&mut sim, &scene, false)?;
        Ok((sim, run))
    };
    let mut start_error = None;
    if root {
        match set_up() {
            Ok(w) => whole = Some(w),
            Err(e) => start_error = Some(e),
        }
    }
    if !decided(&*comm, start_error.is_none()) {
        return match start_error {
            Some(e) => Err(e),
            None => Ok(None),
        };
    }
    let t0 = Instant::now();
    let start_step = mine.clock().step;
    let mut stop = None;
    let result = loop {
        let go = whole.as_ref().is_none_or(|(_, run)| {
            let c = mine.clock();
            let more = c.time < c.end_time * (1.0 - 1e-12)
                && run.error.is_none()
                && run.violation.is_none();
            if more && opts.max_steps.is_some_and(|m| c.step - start_step >= m) {
                stop = Some(EarlyStop::MaxSteps);
            } else if more && crate::signals::received().is_some() {
                stop = Some(EarlyStop::Signal);
            }
            more && stop.is_none()
        });
        if !decided(&*comm, go) {
            break Ok(());
        }
        if let Err(f) = mine.step() {
            break Err(f);
        }
        let need = whole
            .as_ref()
            .is_none_or(|(_, run)| run.needs_state(mine.clock()));
        if decided(&*comm, need) {
            crate::distributed::gather_into(
                &mut mine.world,
                whole.as_mut().map(|(s, _)| &mut s.world),
            );
        }
        if let Some((sim, run)) = whole.as_mut() {
            let limited_by = mine.world.resource::<TimeStepControl>().limited_by.clone();
            sim.world.resource_mut::<TimeStepControl>().limited_by = limited_by;
            *sim.world.resource_mut::<SimClock>() = mine.clock().clone();
            let observed = if need {
                run.after_step(&mut sim.world)
            } else {
                run.observe_step(&sim.world)
            };
            if let Err(e) = observed {
                run.error = Some(e);
            }
        }
    };
    crate::distributed::gather_into(&mut mine.world, whole.as_mut().map(|(s, _)| &mut s.world));
    let halo = halo_report(&mine, start_step);
    let Some((mut sim, mut run)) = whole else {
        return Ok(None);
    };
    run.wall = t0.elapsed().as_secs_f64();
    let summary = run.conclude(&mut sim, &scene, &result, stop, opts, |summary| {
        // the schedule a rank ran (with its exchange systems), and its threads
        summary.schedule = mine.listing.iter().map(|s| s.name.clone()).collect();
        summary.threads = mine.threads();
        summary.ranks = Some(comm.size());
        summary.halo = Some(halo);
    })?;
    Ok(Some(summary))
}

/// The ghost-layer traffic per step of every rank (collective), as summary.json reports it.
fn halo_report(sim: &mpmice_engine::sim::Simulation, start_step: u64) -> Value {
    let rank = sim.world.resource::<mpmice_engine::dist::Rank>();
    let steps = (sim.clock().step - start_step).max(1) as f64;
    let (bytes, messages) = rank.traffic.totals();
    let mut mine = bytes.to_le_bytes().to_vec();
    mine.extend_from_slice(&messages.to_le_bytes());
    let all: Vec<(u64, u64)> = rank
        .comm
        .all_gather(&mine)
        .iter()
        .map(|b| {
            let word =
                |i: usize| u64::from_le_bytes(b[8 * i..8 * i + 8].try_into().unwrap_or([0; 8]));
            (word(0), word(1))
        })
        .collect();
    let max = all.iter().copied().max().unwrap_or((0, 0));
    let sum: (u64, u64) = all.iter().fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    json!({
        "bytes_per_step_busiest_rank": max.0 as f64 / steps,
        "messages_per_step_busiest_rank": max.1 as f64 / steps,
        "bytes_per_step_all_ranks": sum.0 as f64 / steps,
        "messages_per_step_all_ranks": sum.1 as f64 / steps,
    })
}

/// Rank 0's decision `mine` (true/false), the same on every rank afterwards.
fn decided(comm: &dyn Comm, mine: bool) -> bool {
    comm.all_gather(&[u8::from(mine)])[0] == [1]
}

/// Step until the end time, `max_steps` more steps, a signal, an output error or a failure.
fn step_loop(
    sim: &mut mpmice_engine::sim::Simulation,
    run: &mut RunLoop,
    max_steps: Option<u64>,
) -> (Result<(), RunFailure>, Option<EarlyStop>) {
    let start_step = sim.clock().step;
    let mut stop = None;
    // set by an output error or a broken invariant (the initial state's too): no further step
    let io_failed = AtomicBool::new(run.violation.is_some());
    let result = sim.run_while(
        |w| {
            let c = w.resource::<SimClock>();
            let more = c.time < c.end_time * (1.0 - 1e-12) && !io_failed.load(Ordering::Relaxed);
            if more && max_steps.is_some_and(|m| c.step - start_step >= m) {
                stop = Some(EarlyStop::MaxSteps);
            } else if more && crate::signals::received().is_some() {
                stop = Some(EarlyStop::Signal);
            }
            more && stop.is_none()
        },
        |w| {
            if let Err(e) = run.after_step(w) {
                run.error = Some(e);
                io_failed.store(true, Ordering::Relaxed);
            }
            if run.violation.is_some() {
                io_failed.store(true, Ordering::Relaxed);
            }
        },
    );
    (result, stop)
}

/// The driver's block of a checkpoint (`None`: a checkpoint written without one, e.g. by
/// `checkpoint::save`).
fn decode_driver(bytes: &[u8], path: &Path) -> Result<Option<DriverState>, RunError> {
    if bytes.is_empty() {
        return Ok(None);
    }
    rmp_serde::from_slice(bytes).map(Some).map_err(|e| {
        RunError::Restart(format!(
            "checkpoint {}: the run driver's block: {e}",
            path.display()
        ))
    })
}

/// Why the step loop stopped before the end time.
#[derive(Clone, Copy, PartialEq)]
enum EarlyStop {
    /// `max_steps` steps were taken.
    MaxSteps,
    /// SIGINT or SIGTERM.
    Signal,
}

/// Check the output before anything runs: the output directory (created; refused if it
/// holds another scene's run, unless `force`) and the checkpoint path (writable). Returns
/// the path of the checkpoints written during the run, if any.
fn prepare_output(scene: &Scene, opts: &RunOptions) -> Result<Option<PathBuf>, RunError> {
    if let Some(dir) = &opts.out_dir {
        if !opts.force {
            check_output_dir(dir, &scene.name)?;
        }
        at_path(dir, std::fs::create_dir_all(dir))
            .map_err(|e| RunError::Input(format!("output directory: {e}")))?;
    }
    let path = opts
        .checkpoint
        .clone()
        .or_else(|| opts.out_dir.as_ref().map(|d| d.join(DEFAULT_CHECKPOINT)));
    if let Some(p) = &path {
        mpmice_engine::io::check_writable(p).map_err(|e| {
            RunError::Input(format!(
                "checkpoint {}: cannot be written: {e}",
                p.display()
            ))
        })?;
    }
    Ok(path)
}

/// An output directory may be written into if it is missing, empty, or holds a
/// `summary.json` of the same scene (a rerun, or a restart that continues it).
fn check_output_dir(dir: &Path, scene: &str) -> Result<(), RunError> {
    let Ok(mut entries) = std::fs::read_dir(dir) else {
        return Ok(()); // missing (or not a directory: creating it reports that)
    };
    if entries.next().is_none() {
        return Ok(());
    }
    let summary = std::fs::read_to_string(dir.join("summary.json")).ok();
    let owner = summary
        .and_then(|s| serde_json::from_str::<Value>(&s).ok())
        .and_then(|v| v.get("scenario")?.as_str().map(str::to_string));
    match owner {
        Some(name) if name == scene => Ok(()),
        Some(name) => Err(RunError::Input(format!(
            "output directory {} holds a run of scene `{name}`, not `{scene}`: choose another --out, or pass --force to write into it",
            dir.display()
        ))),
        None => Err(RunError::Input(format!(
            "output directory {} is not empty and holds no summary.json of scene `{scene}`: choose another --out, or pass --force to write into it",
            dir.display()
        ))),
    }
}

/// The state of the step loop between steps: output, analysis, checkpoint cadence and what
/// the summary reports.
struct RunLoop {
    out_dir: Option<PathBuf>,
    writer: Option<FrameWriter>,
    analysis: Option<Box<dyn Analysis>>,
    state: DriverState,
    frame_dt: f64,
    frames: usize,
    end: f64,
    every: Option<CheckpointEvery>,
    checkpoint_path: Option<PathBuf>,
    last_checkpoint: Option<PathBuf>,
    scene_toml: String,
    /// The encoded checkpoint of the last frame or periodic checkpoint (the last good state
    /// a failed run writes), kept when a checkpoint path is set.
    last_good: Option<Vec<u8>>,
    last_frame_step: Option<u64>,
    metrics_from: (u64, f64),
    /// Did the analysis get its state back from the restart's checkpoint?
    analysis_restored: bool,
    /// The per-step invariants of validation.md §3.0 (scenes with `watch_invariants`).
    watch: Option<InvariantWatch>,
    /// The first invariant the watch found broken: the run stops there, as failed.
    violation: Option<Violation>,
    error: Option<std::io::Error>,
    bar: Option<ProgressBar>,
    last_log: Instant,
    wall: f64,
}

impl RunLoop {
    fn new(
        scene: &Scene,
        sim: &mut mpmice_engine::sim::Simulation,
        opts: &RunOptions,
        driver: Option<DriverState>,
        mut analysis: Option<Box<dyn Analysis>>,
        checkpoint_path: Option<PathBuf>,
    ) -> Result<Self, RunError> {
        let end = scene.end_time;
        let frames = scene.output.frames;
        let frame_dt = if frames > 0 {
            end / frames as f64
        } else {
            f64::INFINITY
        };
        let clock = sim.clock().clone();
        let state = DriverState::resumed(driver, opts.out_dir.as_deref(), sim, frame_dt);
        let analysis_restored = match (analysis.as_mut(), &state.analysis) {
            (Some(a), Some(bytes)) => {
                a.restore_state(bytes).map_err(RunError::Restart)?;
                true
            }
            _ => false,
        };
        let metrics_from = if analysis_restored {
            (state.start_step, state.start_time)
        } else {
            (clock.step, clock.time)
        };
        let writer = match (&opts.out_dir, scene.output.vtk) {
            (Some(dir), true) => Some(FrameWriter::resume(dir, state.frames, state.pvd.clone())?),
            _ => None,
        };
        let mut run = Self {
            out_dir: opts.out_dir.clone(),
            writer,
            analysis,
            state,
            frame_dt,
            frames,
            end,
            every: opts.checkpoint_every,
            checkpoint_path,
            last_checkpoint: None,
            scene_toml: scene.to_toml(),
            last_good: None,
            last_frame_step: None,
            metrics_from,
            analysis_restored,
            watch: scene.watch_invariants.then(|| InvariantWatch::new(scene)),
            violation: None,
            error: None,
            bar: progress_bar(opts.progress, end),
            last_log: Instant::now(),
            wall: 0.0,
        };
        if let Some(CheckpointEvery::Time(t)) = run.every {
            advance_past(&mut run.state.next_checkpoint_time, t, clock.time);
        }
        if opts.restart.is_some() {
            // the restored state is good: a failure before the next frame falls back to it
            run.last_good = run.encode(&mut sim.world).ok();
        }
        Ok(run)
    }

    /// Before the first step: `summary.json` with status `"running"`, the initial frame (not
    /// on a restart, which continues the frames of the run it restarts) and the first
    /// observation.
    fn start(
        &mut self,
        sim: &mut mpmice_engine::sim::Simulation,
        scene: &Scene,
        restarted: bool,
    ) -> std::io::Result<()> {
        let summary = self.summary(sim, scene, "running");
        self.write_summary(&summary)?;
        if !restarted {
            self.frame(&mut sim.world)?;
        }
        if let Some(a) = self.analysis.as_mut()
            && !self.analysis_restored
        {
            // (a restored analysis has observed this state already)
            a.observe(&sim.world);
        }
        self.watch_state(&sim.world);
        Ok(())
    }

    /// Check the invariants (if watched); the first violation is kept and stops the run.
    fn watch_state(&mut self, w: &World) {
        if let Some(watch) = self.watch.as_mut()
            && self.violation.is_none()
            && let Err(v) = watch.check(w)
        {
            self.violation = Some(v);
        }
    }

    /// End a run: the final frame and checkpoint (or the failure's), the summary (`amend`
    /// adds what only the caller knows) and `summary.json`. An output error still leaves a
    /// summary that says so, if it can be written.
    fn conclude(
        &mut self,
        sim: &mut mpmice_engine::sim::Simulation,
        scene: &Scene,
        result: &Result<(), RunFailure>,
        stop: Option<EarlyStop>,
        opts: &RunOptions,
        amend: impl FnOnce(&mut Summary),
    ) -> Result<Summary, RunError> {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        let finished = match self.error.take() {
            Some(e) => Err(e),
            None => self.finish(sim, result, stop, opts.checkpoint.is_some()),
        };
        let status = match &finished {
            Ok(status) => status.clone(),
            Err(e) => format!("failed: output: {e}"),
        };
        let mut summary = self.summary(sim, scene, &status);
        amend(&mut summary);
        let written = self.write_summary(&summary);
        finished?;
        written?;
        Ok(summary)
    }

    /// Does what follows the step just taken read the state: an analysis or invariant watch
    /// that observes every step, or a frame or checkpoint due?
    fn needs_state(&self, c: &SimClock) -> bool {
        let finished = c.time >= self.end * (1.0 - 1e-12);
        let frame =
            c.time >= self.state.next_frame * (1.0 - 1e-9) || (finished && self.frames == 0);
        let checkpoint = match self.every {
            Some(CheckpointEvery::Steps(n)) => c.step.is_multiple_of(n),
            Some(CheckpointEvery::Time(t)) => {
                c.time >= self.state.next_checkpoint_time * (1.0 - 1e-9) && t > 0.0
            }
            None => false,
        };
        self.analysis
            .as_ref()
            .is_some_and(|a| a.observes_every_step())
            || self.watch.is_some()
            || frame
            || checkpoint
    }

    /// After a step whose state was not gathered ([`RunLoop::needs_state`] false): the
    /// time-step statistics and the progress report only (`w` holds the clock and Δt's cause).
    fn observe_step(&mut self, w: &World) -> std::io::Result<()> {
        let c = w.resource::<SimClock>().clone();
        let limited_by = &w.resource::<TimeStepControl>().limited_by;
        self.state.time_step.observe(&c, limited_by);
        report_progress(&self.bar, &mut self.last_log, &c, self.end);
        Ok(())
    }

    /// Observe, write the frame and checkpoint due after a step, report progress.
    fn after_step(&mut self, w: &mut World) -> std::io::Result<()> {
        if let Some(a) = self.analysis.as_mut() {
            a.observe(w);
        }
        self.watch_state(w);
        if self.violation.is_some() {
            // a broken state is neither a frame nor a checkpoint: `finish` writes it as the
            // failure frame and falls back to the last good state
            return Ok(());
        }
        let c = w.resource::<SimClock>().clone();
        let limited_by = &w.resource::<TimeStepControl>().limited_by;
        self.state.time_step.observe(&c, limited_by);
        let finished = c.time >= self.end * (1.0 - 1e-12);
        if c.time >= self.state.next_frame * (1.0 - 1e-9) || (finished && self.frames == 0) {
            advance_past(&mut self.state.next_frame, self.frame_dt, c.time);
            self.frame(w)?;
        }
        if self.checkpoint_due(&c) {
            self.checkpoint(w)?;
        }
        report_progress(&self.bar, &mut self.last_log, &c, self.end);
        Ok(())
    }

    fn checkpoint_due(&mut self, c: &SimClock) -> bool {
        match self.every {
            Some(CheckpointEvery::Steps(n)) => c.step.is_multiple_of(n),
            Some(CheckpointEvery::Time(t))
                if c.time >= self.state.next_checkpoint_time * (1.0 - 1e-9) =>
            {
                advance_past(&mut self.state.next_checkpoint_time, t, c.time);
                true
            }
            _ => false,
        }
    }

    /// Write the current state as the next frame (if VTK is on) and keep it as the last good
    /// state.
    fn frame(&mut self, w: &mut World) -> std::io::Result<()> {
        if let Some(wr) = self.writer.as_mut() {
            wr.write(w, None)?;
            self.state.frames = wr.frames;
            self.state.pvd = wr.entries().to_vec();
        }
        self.last_frame_step = Some(w.resource::<SimClock>().step);
        if self.checkpoint_path.is_some() {
            self.last_good = Some(self.encode(w)?);
        }
        Ok(())
    }

    /// Write a checkpoint of the current state to the checkpoint path.
    fn checkpoint(&mut self, w: &mut World) -> std::io::Result<()> {
        let Some(path) = self.checkpoint_path.clone() else {
            return Ok(());
        };
        let bytes = self.encode(w)?;
        at_path(&path, mpmice_engine::io::write_atomic(&path, &bytes))?;
        self.last_good = Some(bytes);
        self.last_checkpoint = Some(path);
        Ok(())
    }

    fn encode(&mut self, w: &mut World) -> std::io::Result<Vec<u8>> {
        self.state.analysis = self.analysis.as_ref().and_then(|a| a.save_state());
        self.state.solid_sanity = w
            .get_resource::<mpmice_systems::mpm::sanity::SolidSanity>()
            .cloned();
        let driver = rmp_serde::to_vec_named(&self.state).map_err(std::io::Error::other)?;
        checkpoint::encode(w, &self.scene_toml, &driver)
    }

    /// After the loop: the last frame, checkpoint or failure output; returns the status.
    fn finish(
        &mut self,
        sim: &mut mpmice_engine::sim::Simulation,
        result: &Result<(), RunFailure>,
        stop: Option<EarlyStop>,
        final_checkpoint: bool,
    ) -> std::io::Result<String> {
        let step = sim.clock().step;
        let violation = self.violation.as_ref().map(|v| v.to_string());
        match (result, violation) {
            (Ok(()), Some(v)) => self.failed(sim, &v),
            (Err(f), _) => self.failed(sim, &f.to_string()),
            (Ok(()), None) => {
                if stop.is_some() && self.last_frame_step != Some(step) {
                    self.frame(&mut sim.world)?;
                }
                let interrupted = stop == Some(EarlyStop::Signal);
                if final_checkpoint || interrupted {
                    self.checkpoint(&mut sim.world)?;
                }
                Ok(if interrupted {
                    INTERRUPTED.to_string()
                } else {
                    "ok".to_string()
                })
            }
        }
    }

    /// A failed run: the state it reached as the `failure` frame, the last good state as the
    /// checkpoint, and the status naming the diagnosis.
    fn failed(
        &mut self,
        sim: &mut mpmice_engine::sim::Simulation,
        diagnosis: &str,
    ) -> std::io::Result<String> {
        if let Some(w) = self.writer.as_mut() {
            w.write(&mut sim.world, Some("failure"))?;
        }
        if let (Some(path), Some(bytes)) = (&self.checkpoint_path, &self.last_good) {
            at_path(path, mpmice_engine::io::write_atomic(path, bytes))?;
            self.last_checkpoint = Some(path.clone());
        }
        Ok(format!("failed: {diagnosis}"))
    }

    fn summary(
        &mut self,
        sim: &mut mpmice_engine::sim::Simulation,
        scene: &Scene,
        status: &str,
    ) -> Summary {
        let totals1 = invariants::totals(&mut sim.world);
        let metrics = match (status, self.analysis.as_mut()) {
            ("running", _) | (_, None) => Map::new(),
            (_, Some(a)) => a.finish(&sim.world),
        };
        let clock = sim.clock().clone();
        let mut span = Map::new();
        span.insert("from_step".into(), json!(self.state.start_step));
        span.insert("from_time".into(), json!(self.state.start_time));
        span.insert("to_step".into(), json!(clock.step));
        span.insert("to_time".into(), json!(clock.time));
        span.insert("metrics_from_step".into(), json!(self.metrics_from.0));
        span.insert("metrics_from_time".into(), json!(self.metrics_from.1));
        Summary {
            scenario: scene.name.clone(),
            effects: scene.effect_set().names(),
            schedule: sim.listing.iter().map(|s| s.name.clone()).collect(),
            steps: clock.step,
            sim_time: clock.time,
            wall_seconds: self.wall,
            peak_memory_mb: crate::memory::peak_memory().map(|b| b as f64 / (1024.0 * 1024.0)),
            threads: sim.threads(),
            ranks: None,
            halo: None,
            cpu: mpmice_engine::cpu::level().name().to_string(),
            cells: sim.world.resource::<GridRes>().0.num_interior_cells(),
            particles: sim.particle_count(),
            metrics,
            invariants: {
                let mut inv = invariant_report(&self.state.totals0, &totals1, &mut sim.world);
                if let Some(w) = &self.watch {
                    inv.insert("watch".into(), Value::Object(w.report()));
                }
                inv
            },
            time_step: self.state.time_step.report(),
            span,
            checkpoint: self
                .last_checkpoint
                .as_ref()
                .map(|p| p.display().to_string()),
            status: status.to_string(),
        }
    }

    /// Write `summary.json` (and, at the end, the analysis' files) atomically.
    fn write_summary(&self, summary: &Summary) -> std::io::Result<()> {
        let Some(dir) = &self.out_dir else {
            return Ok(());
        };
        if summary.status != "running"
            && let Some(a) = self.analysis.as_ref()
        {
            a.write_files(dir)?;
        }
        let path = dir.join("summary.json");
        let text = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
        at_path(&path, mpmice_engine::io::write_atomic(&path, text))
    }
}

/// Move `next` (a multiple of `period` ahead) past `time`.
fn advance_past(next: &mut f64, period: f64, time: f64) {
    while *next <= time * (1.0 + 1e-9) {
        *next += period;
    }
}

fn progress_bar(enabled: bool, end: f64) -> Option<ProgressBar> {
    if !enabled || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {percent:>3}% ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(format!("t = 0 / {end:.3e} s"));
    Some(bar)
}

fn report_progress(bar: &Option<ProgressBar>, last_log: &mut Instant, c: &SimClock, end: f64) {
    if let Some(b) = bar {
        if c.step.is_multiple_of(16) || c.time >= end {
            b.set_position(((c.time / end) * 1000.0) as u64);
            b.set_message(format!(
                "step {} t = {:.3e} / {end:.3e} s dt = {:.2e}",
                c.step, c.time, c.dt
            ));
        }
    } else if last_log.elapsed().as_secs_f64() > 10.0 {
        *last_log = Instant::now();
        eprintln!(
            "step {} t = {:.4e} / {end:.4e} s ({:.1}%) dt = {:.3e}",
            c.step,
            c.time,
            100.0 * c.time / end,
            c.dt
        );
    }
}

fn rel(a: f64, b: f64) -> f64 {
    if a.abs() > 0.0 {
        (b - a) / a.abs()
    } else {
        b - a
    }
}

fn invariant_report(
    t0: &[MaterialTotals],
    t1: &[MaterialTotals],
    world: &mut World,
) -> Map<String, Value> {
    let sum =
        |t: &[MaterialTotals], f: &dyn Fn(&MaterialTotals) -> f64| t.iter().map(f).sum::<f64>();
    let m0 = sum(t0, &|t| t.mass);
    let m1 = sum(t1, &|t| t.mass);
    let e0 = sum(t0, &|t| t.energy());
    let e1 = sum(t1, &|t| t.energy());
    let mut dp = [0.0; 3];
    let mut p_scale: f64 = 0.0;
    for (a, b) in t0.iter().zip(t1) {
        for (d, dpd) in dp.iter_mut().enumerate() {
            *dpd += b.momentum[d] - a.momentum[d];
        }
        p_scale += (a.kinetic * 2.0 * a.mass).sqrt();
    }
    let mut m = Map::new();
    m.insert("mass_relative_change".into(), json!(rel(m0, m1)));
    m.insert("energy_relative_change".into(), json!(rel(e0, e1)));
    m.insert("momentum_change".into(), json!(dp));
    m.insert("momentum_scale".into(), json!(p_scale));
    m.insert("initial".into(), serde_json::to_value(t0).unwrap());
    m.insert("final".into(), serde_json::to_value(t1).unwrap());
    if let Some(s) = world.get_resource::<mpmice_systems::mpm::sanity::SolidSanity>() {
        // the solids' sanity checks (mpm::sanity): the energy budget and the extremes seen
        let budget = match (&s.unchecked, s.start) {
            (Some(why), _) => json!({ "checked": false, "why_not": why }),
            (None, Some(_)) => {
                let mut b = json!({
                    "checked": true,
                    "max_excess": s.max_excess,
                    "tolerance": mpmice_systems::mpm::sanity::ENERGY_TOLERANCE,
                    "energy_scale": s.scale,
                    "load_work": s.load_work,
                    "gravity_work": s.gravity_work,
                });
                if s.coupled {
                    // the fluids' work on the solids (coupling::work), its two parts
                    b["coupling_work"] = json!(s.coupling_work());
                    b["coupling_pressure_work"] = json!(s.pressure_work);
                    b["coupling_exchange_work"] = json!(s.exchange_work);
                }
                b
            }
            (None, None) => json!({ "checked": false, "why_not": "no step taken" }),
        };
        m.insert("solid_energy_budget".into(), budget);
        m.insert("solid_min_volume_ratio".into(), json!(s.min_j));
        m.insert(
            "solid_max_own_mass_fraction".into(),
            json!(s.max_own_fraction),
        );
    }
    if let Some(s) = world.get_resource::<SharedCells>() {
        let max_iters = s.press_eq_iters.iter().copied().max().unwrap_or(0);
        m.insert("press_eq_max_iterations".into(), json!(max_iters));
    }
    if let Some(c) = world.get_resource::<mpmice_systems::ice::fields::PressureClamps>() {
        // step 5's pressure floor: cells clamped (a diagnosis, not a failure)
        m.insert("pressure_clamped_cells".into(), json!(c.cells));
        m.insert("pressure_clamped_steps".into(), json!(c.steps));
        m.insert(
            "pressure_clamped_max_per_step".into(),
            json!(c.max_per_step),
        );
        m.insert("pressure_clamped_first_step".into(), json!(c.first_step));
        // cells where step 5 solved its volume condition unlinearised instead of clamping
        m.insert("pressure_expansion_roots".into(), json!(c.expansion_roots));
    }
    m
}

/// Per-step-set share of wall time, for `mpmice bench`.
pub fn step_shares(sim: &mpmice_engine::sim::Simulation) -> Map<String, Value> {
    let t = sim.timings();
    let total: f64 = t.seconds.iter().sum();
    let mut m = Map::new();
    for s in Step::ALL {
        let sec = t.seconds[s.position()];
        if sim.listing.iter().any(|l| l.step == s) {
            m.insert(
                s.label().to_string(),
                json!(if total > 0.0 { sec / total } else { 0.0 }),
            );
        }
    }
    m
}

/// The time steps of a run: first, smallest with its limiter and step, largest.
#[derive(Clone, Default, Serialize, Deserialize)]
struct TimeStepStats {
    first: Option<f64>,
    min: Option<(f64, u64, String)>,
    max: f64,
}

impl TimeStepStats {
    fn observe(&mut self, clock: &SimClock, limited_by: &str) {
        let dt = clock.dt;
        self.first.get_or_insert(dt);
        // the last step is cut to reach the end time exactly: not a stability limit
        let last = clock.time >= clock.end_time * (1.0 - 1e-12);
        if !last && self.min.as_ref().is_none_or(|(m, _, _)| dt < *m) {
            self.min = Some((dt, clock.step, limited_by.to_string()));
        }
        self.max = self.max.max(dt);
    }

    fn report(&self) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("first".into(), json!(self.first));
        if let Some((dt, step, by)) = &self.min {
            m.insert("min".into(), json!(dt));
            m.insert("min_at_step".into(), json!(step));
            m.insert("min_limited_by".into(), json!(by));
        }
        m.insert("max".into(), json!(self.max));
        m
    }
}
