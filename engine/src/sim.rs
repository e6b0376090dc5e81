//! A built simulation: the world, its timestep schedule and the rayon pool the step loop runs
//! in. The whole loop runs inside `pool.install` so that every parallel loop in a system is
//! started from a worker thread (no cross-thread inject per loop).

use crate::error::RunFailure;
use crate::resources::{RunStatus, SimClock};
use crate::schedule::{ScheduledSystem, StepTimings};
use bevy_ecs::prelude::*;

/// World + schedule + thread pool.
pub struct Simulation {
    /// All state.
    pub world: World,
    /// The timestep schedule (one run = one step).
    pub schedule: Schedule,
    /// The scheduled systems in run order.
    pub listing: Vec<ScheduledSystem>,
    /// The pool the step loop runs in.
    pub pool: rayon::ThreadPool,
}

impl Simulation {
    /// Wrap a built world and schedule with a pool of `threads` workers (0 = all cores).
    pub fn new(
        world: World,
        schedule: Schedule,
        listing: Vec<ScheduledSystem>,
        threads: usize,
    ) -> Self {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("rayon pool");
        Self {
            world,
            schedule,
            listing,
            pool,
        }
    }

    /// Number of worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// The clock.
    pub fn clock(&self) -> &SimClock {
        self.world.resource::<SimClock>()
    }

    /// Number of material points over all solid materials.
    pub fn particle_count(&mut self) -> usize {
        let mut q = self.world.query::<&crate::components::Particles>();
        q.iter(&self.world).map(|p| p.len()).sum()
    }

    /// Has the run reached its end time?
    pub fn finished(&self) -> bool {
        let c = self.clock();
        c.time >= c.end_time * (1.0 - 1e-12)
    }

    /// Run one step (inside the pool). Returns the failure, if a system reported one.
    pub fn step(&mut self) -> Result<(), RunFailure> {
        let Simulation {
            world,
            schedule,
            pool,
            ..
        } = self;
        pool.install(|| schedule.run(world));
        match world.resource::<RunStatus>().failure.clone() {
            Some(f) => Err(f),
            None => Ok(()),
        }
    }

    /// Run steps while `keep_going(self)` is true and no failure occurs; the loop itself
    /// runs inside the pool. `after_step` is called after every successful step.
    pub fn run_while(
        &mut self,
        mut keep_going: impl FnMut(&World) -> bool + Send,
        mut after_step: impl FnMut(&mut World) + Send,
    ) -> Result<(), RunFailure> {
        let Simulation {
            world,
            schedule,
            pool,
            ..
        } = self;
        pool.install(|| {
            while keep_going(world) {
                schedule.run(world);
                if let Some(f) = world.resource::<RunStatus>().failure.clone() {
                    return Err(f);
                }
                after_step(world);
            }
            Ok(())
        })
    }

    /// Accumulated wall time per step set.
    pub fn timings(&self) -> &StepTimings {
        self.world.resource::<StepTimings>()
    }
}
