//! Systems every scene has: the stable time step (before step 1) and the clock (after 13).

use bevy_ecs::prelude::*;
use mpmice_engine::dist::Rank;
use mpmice_engine::error::RunFailure;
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

/// Several ranks: the smallest proposal over all ranks, folded in rank order with the same
/// rule as one rank's proposals (so Δt, a min, is the 1-rank Δt: cfl/max rate = min of
/// cfl/rate, rounding being monotone).
pub fn reduce_time_step(rank: Res<Rank>, mut ctl: ResMut<TimeStepControl>) {
    let mut mine = ctl.proposal.to_le_bytes().to_vec();
    mine.extend_from_slice(ctl.limited_by.as_bytes());
    let all = rank.comm.all_gather(&mine);
    ctl.proposal = f64::INFINITY;
    ctl.limited_by.clear();
    for bytes in all {
        let (dt, who) = bytes.split_at(8);
        let dt = f64::from_le_bytes(dt.try_into().expect("8 bytes"));
        ctl.propose(dt, &String::from_utf8_lossy(who));
    }
}

/// Several ranks: the first failure of the step on any rank (the lowest rank's) stops every
/// rank, naming the rank and where its block starts (cell indices in messages are the rank's
/// storage indices: add the block's first cell for the global ones); no rank runs on alone.
pub fn reduce_failure(rank: Res<Rank>, mut status: ResMut<RunStatus>) {
    let mine = match &status.failure {
        Some(f) => rmp_serde::to_vec(f).unwrap_or_default(),
        None => Vec::new(),
    };
    let all = rank.comm.all_gather(&mine);
    let first = all.iter().enumerate().find(|(_, b)| !b.is_empty());
    if let Some((r, bytes)) = first {
        let f: Option<RunFailure> = rmp_serde::from_slice(bytes).ok();
        let mut f = f.unwrap_or_else(|| RunFailure {
            step_index: 0,
            time: 0.0,
            set: "14 diagnostics".into(),
            message: "a rank failed (its report could not be read)".into(),
        });
        let lo = rank.decomposition.block(r).lo;
        f.message = format!("rank {r} (block from global cell {lo:?}): {}", f.message);
        status.failure = Some(f);
    }
}

/// t ← t + Δt, step ← step + 1.
pub fn advance_clock(mut clock: ResMut<SimClock>) {
    clock.time += clock.dt;
    clock.step += 1;
}
