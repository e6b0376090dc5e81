//! World-wide resources: the grid, the clock and time-step proposals, global physics
//! constants, boundary conditions, and the run status that systems use to report failures.

use crate::error::RunFailure;
use crate::grid::Grid;
use crate::scene::FaceBc;
use bevy_ecs::prelude::*;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The common grid.
#[derive(Resource, Clone, Debug, Serialize, Deserialize)]
pub struct GridRes(pub Grid);

/// Simulated time and step counter.
#[derive(Resource, Clone, Debug, Default, Serialize, Deserialize)]
pub struct SimClock {
    /// Time at the start of the current step (s).
    pub time: f64,
    /// Time step of the current step (s).
    pub dt: f64,
    /// Number of completed steps.
    pub step: u64,
    /// End time of the run (s).
    pub end_time: f64,
}

/// Time-step control and the per-step proposals from each physics (reduced by minimum).
#[derive(Resource, Clone, Debug, Serialize, Deserialize)]
pub struct TimeStepControl {
    /// CFL-like safety factor (0, 1).
    pub cfl: f64,
    /// Fixed time step (s); when set, proposals are ignored.
    pub fixed: Option<f64>,
    /// Upper bound on the time step (s).
    pub max: f64,
    /// Does the fluid CFL count the inactive axes too (see `Scene::cfl_all_axes`)?
    #[serde(default)]
    pub all_axes: bool,
    /// Smallest stable step proposed this step (s); reset to +∞ before the proposals.
    pub proposal: f64,
    /// Who proposed `proposal` (for diagnostics).
    pub limited_by: String,
}

impl TimeStepControl {
    /// Offer a stable step; the smallest wins.
    pub fn propose(&mut self, dt: f64, who: &str) {
        if dt < self.proposal {
            self.proposal = dt;
            self.limited_by = who.to_string();
        }
    }
}

/// Global physical constants of a scene.
#[derive(Resource, Clone, Debug, Serialize, Deserialize)]
pub struct Physics {
    /// Gravitational acceleration (m/s²), zero unless the scene has the `gravity` effect.
    pub gravity: DVec3,
    /// Mass-proportional damping coefficient of the MPM grid acceleration (1/s).
    pub damping: f64,
    /// Reference pressure p_ref (Pa): solids' stresses are relative to it.
    pub reference_pressure: f64,
}

/// Boundary condition of each of the six domain faces, indexed by [`crate::grid::Face::slot`].
#[derive(Resource, Clone, Debug, Serialize, Deserialize)]
pub struct Boundaries(pub [FaceBc; 6]);

/// First failure detected during the current step, if any. Systems record failures here
/// instead of panicking; the driver stops after the step and reports it.
#[derive(Resource, Clone, Debug, Default)]
pub struct RunStatus {
    /// The failure, if one was detected.
    pub failure: Option<RunFailure>,
}

impl RunStatus {
    /// Record a failure (the first one is kept).
    pub fn fail(&mut self, clock: &SimClock, set: &str, message: impl Into<String>) {
        if self.failure.is_none() {
            self.failure = Some(RunFailure {
                step_index: clock.step,
                time: clock.time,
                set: set.to_string(),
                message: message.into(),
            });
        }
    }

    /// Has a failure been recorded?
    pub fn failed(&self) -> bool {
        self.failure.is_some()
    }
}
