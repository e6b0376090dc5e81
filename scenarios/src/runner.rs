//! Running a scene: build, step to the end time inside the rayon pool, observe the analysis,
//! write VTK frames and `summary.json`, report progress, stop with a diagnosis on failure.

use crate::analysis;
use crate::invariants::{self, MaterialTotals};
use crate::output::FrameWriter;
use bevy_ecs::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};
use mpmice_engine::components::SharedCells;
use mpmice_engine::error::{SceneError, SceneErrors};
use mpmice_engine::resources::{GridRes, SimClock, TimeStepControl};
use mpmice_engine::scene::Scene;
use mpmice_engine::schedule::Step;
use mpmice_systems::models::ModelRegistry;
use serde::Serialize;
use serde_json::{Map, Value, json};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;
use thiserror::Error;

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
    /// Stop after this many steps even if the end time is not reached.
    pub max_steps: Option<u64>,
    /// Write a checkpoint here at the end of the run (or at the failure's last good frame).
    pub checkpoint: Option<PathBuf>,
    /// Restore this checkpoint before stepping.
    pub restart: Option<PathBuf>,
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
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached (s).
    pub sim_time: f64,
    /// Wall time of the stepping loop including output (s).
    pub wall_seconds: f64,
    /// Worker threads.
    pub threads: usize,
    /// Interior cells.
    pub cells: usize,
    /// Particles (all solids).
    pub particles: usize,
    /// The scene's accuracy numbers.
    pub metrics: Map<String, Value>,
    /// Conservation checks.
    pub invariants: Map<String, Value>,
    /// The time steps taken: first, smallest (and what limited it, at which step), largest.
    pub time_step: Map<String, Value>,
    /// `"ok"` or a diagnosis.
    pub status: String,
}

impl Summary {
    /// Did the run complete without failure?
    pub fn ok(&self) -> bool {
        self.status == "ok"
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
    /// Output could not be written.
    #[error("output: {0}")]
    Io(#[from] std::io::Error),
    /// Restart failed.
    #[error("restart: {0}")]
    Restart(String),
}

impl From<SceneError> for RunError {
    fn from(e: SceneError) -> Self {
        RunError::Scene(SceneErrors(vec![e]))
    }
}

/// Run `scene` (after `opts.overrides`) to its end time.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Summary, RunError> {
    let scene = scene.with_overrides(&opts.overrides)?;
    opts.models.validate(&scene)?;
    let mut analysis = analysis::make(&scene)?;
    let mut sim = mpmice_systems::setup::build_with(&scene, &opts.models, opts.threads)?;
    let scene_toml = scene.to_toml();
    if let Some(path) = &opts.restart {
        mpmice_engine::io::checkpoint::restore(&mut sim.world, &scene_toml, path)
            .map_err(RunError::Restart)?;
    }
    let grid = sim.world.resource::<GridRes>().0.clone();
    let particles = sim.particle_count();
    let totals0 = invariants::totals(&mut sim.world);
    let mut writer = match (&opts.out_dir, scene.output.vtk) {
        (Some(dir), true) => Some(FrameWriter::new(dir)?),
        (Some(dir), false) => {
            crate::output::at_path(dir, std::fs::create_dir_all(dir))?;
            None
        }
        _ => None,
    };
    if let Some(w) = writer.as_mut() {
        w.write(&mut sim.world, None)?;
    }
    if let Some(a) = analysis.as_mut() {
        a.observe(&sim.world);
    }

    let end = scene.end_time;
    let frames = scene.output.frames;
    let frame_dt = if frames > 0 {
        end / frames as f64
    } else {
        f64::INFINITY
    };
    let mut next_frame = sim.clock().time + frame_dt;
    let start_step = sim.clock().step;
    let max_steps = opts.max_steps;
    let bar = progress_bar(opts.progress, end);
    let mut last_log = Instant::now();
    let mut io_error: Option<std::io::Error> = None;
    let io_failed = std::sync::atomic::AtomicBool::new(false);
    let t0 = Instant::now();
    let mut steps_taken = TimeStepStats::default();

    let result = {
        let steps_taken = &mut steps_taken;
        let writer = &mut writer;
        let analysis = &mut analysis;
        let io_error = &mut io_error;
        let bar = &bar;
        let last_log = &mut last_log;
        let io_failed = &io_failed;
        sim.run_while(
            |w| {
                let c = w.resource::<SimClock>();
                c.time < c.end_time * (1.0 - 1e-12)
                    && max_steps.is_none_or(|m| c.step - start_step < m)
                    && !io_failed.load(std::sync::atomic::Ordering::Relaxed)
            },
            |w| {
                if let Some(a) = analysis.as_mut() {
                    a.observe(w);
                }
                let c = w.resource::<SimClock>().clone();
                steps_taken.observe(&c, &w.resource::<TimeStepControl>().limited_by);
                let finished = c.time >= end * (1.0 - 1e-12);
                if let Some(wr) = writer.as_mut()
                    && (c.time >= next_frame * (1.0 - 1e-9) || (finished && frames == 0))
                {
                    if let Err(e) = wr.write(w, None) {
                        *io_error = Some(e);
                        io_failed.store(true, std::sync::atomic::Ordering::Relaxed);
                    }
                    while next_frame <= c.time * (1.0 + 1e-9) {
                        next_frame += frame_dt;
                    }
                }
                report_progress(bar, last_log, &c, end);
            },
        )
    };
    let wall = t0.elapsed().as_secs_f64();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Some(e) = io_error {
        return Err(RunError::Io(e));
    }
    let status = match &result {
        Ok(()) => "ok".to_string(),
        Err(f) => {
            if let Some(w) = writer.as_mut() {
                w.write(&mut sim.world, Some("failure"))?;
            }
            format!("failed: {f}")
        }
    };
    if let Some(path) = &opts.checkpoint
        && result.is_ok()
    {
        crate::output::at_path(
            path,
            mpmice_engine::io::checkpoint::save(&mut sim.world, &scene_toml, path),
        )?;
    }
    let totals1 = invariants::totals(&mut sim.world);
    let metrics = analysis
        .as_mut()
        .map(|a| a.finish(&sim.world))
        .unwrap_or_default();
    if let (Some(dir), Some(a)) = (&opts.out_dir, analysis.as_ref()) {
        a.write_files(dir)?;
    }
    let clock = sim.clock().clone();
    let summary = Summary {
        scenario: scene.name.clone(),
        effects: scene.effect_set().names(),
        schedule: sim.listing.iter().map(|s| s.name.clone()).collect(),
        steps: clock.step,
        sim_time: clock.time,
        wall_seconds: wall,
        threads: sim.threads(),
        cells: grid.num_interior_cells(),
        particles,
        metrics,
        invariants: invariant_report(&totals0, &totals1, &mut sim.world),
        time_step: steps_taken.report(),
        status,
    };
    if let Some(dir) = &opts.out_dir {
        let path = dir.join("summary.json");
        crate::output::at_path(
            &path,
            std::fs::write(&path, serde_json::to_string_pretty(&summary).unwrap()),
        )?;
    }
    Ok(summary)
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
            (None, Some(_)) => json!({
                "checked": true,
                "max_excess": s.max_excess,
                "tolerance": mpmice_systems::mpm::sanity::ENERGY_TOLERANCE,
                "energy_scale": s.scale,
                "load_work": s.load_work,
                "gravity_work": s.gravity_work,
            }),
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
#[derive(Default)]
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
