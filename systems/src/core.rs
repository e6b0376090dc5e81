//! Systems every scene has: the stable time step (before step 1) and the clock (after 13).

use bevy_ecs::prelude::*;
use mpmice_engine::resources::{RunStatus, SimClock, TimeStepControl};

/// Start a new round of time-step proposals.
pub fn reset_time_step_proposal(mut ctl: ResMut<TimeStepControl>) {
    ctl.proposal = f64::INFINITY;
    ctl.limited_by.clear();
}

/// Δt = fixed, or min(proposals, max_dt), never past the end time.
pub fn choose_time_step(
    mut clock: ResMut<SimClock>,
    ctl: Res<TimeStepControl>,
    mut status: ResMut<RunStatus>,
) {
    let mut dt = ctl.fixed.unwrap_or(ctl.proposal.min(ctl.max));
    let remaining = clock.end_time - clock.time;
    if dt > remaining && remaining > 0.0 {
        dt = remaining;
    }
    if !(dt.is_finite() && dt > 0.0) {
        let why = if ctl.limited_by.is_empty() {
            "no physics proposed a time step".to_string()
        } else {
            ctl.limited_by.clone()
        };
        status.fail(
            &clock,
            "0 time step",
            format!("time step {dt:e} s is not positive and finite (limited by {why})"),
        );
        dt = 0.0;
    }
    clock.dt = dt;
}

/// t ← t + Δt, step ← step + 1.
pub fn advance_clock(mut clock: ResMut<SimClock>) {
    clock.time += clock.dt;
    clock.step += 1;
}
