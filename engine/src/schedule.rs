//! The timestep as a bevy_ecs schedule: the paper's 13 steps (§2.4) as named system sets,
//! chained in a fixed order, bracketed by a time-step selection set and a diagnostics set.
//!
//! # Order of the chain
//!
//! `TimeStep → 1 → 2 → … → 13 → Diagnostics`, i.e. the paper's numbering. Where the reference
//! implementation (Uintah) reorders, we decided as follows:
//!
//! * **Steps 3 and 4.** Uintah schedules the phase-change sources (4) before the face
//!   velocities (3) so that the face exchange sees the θ modified by the sources. We have no
//!   phase-change model yet (no effect schedules a system in step 4), so the paper's order is
//!   kept; a phase-change model will have to move its volume-fraction update into step 3.
//! * **Solid stress: update stress last (USL), as Uintah does.** Uintah computes σ_p^{n+1}
//!   at the end of step 13, right after the grid→particle update has produced F_p^{n+1} from
//!   L_p evaluated with the exchanged grid velocity v*; the internal force of the next step
//!   uses that σ. We do the same: each constitutive-model system runs in step 13, after the
//!   particle update, and the initial stress σ(F⁰) is evaluated once when the simulation is
//!   built ([`SimBuilder::add_initial`]). Step 7 keeps what it does in the paper for the
//!   current step: the fluid viscous stress and, in coupled scenes, the fluid pressure the
//!   solid stress is combined with. Because σ^n is known before step 1, a scene without
//!   fluids (no pressure to add) scatters the internal force together with mass and momentum
//!   in step 1 and forms v* there (the MPM module's `ForcePath`); coupled scenes keep the
//!   internal force and grid acceleration in step 8.
//! * **Steps 8–11 of the fluids, one pass.** Once the face quantities of steps 3–5 exist
//!   (face velocities, ΔP), the fluid sources (8), Lagrangian values (9), cell exchange (10)
//!   and Lagrangian specific volume (11) are pointwise in each cell: step 9 reads only step
//!   8's values of the same cell, 10 only 9's, 11 only 10's. ICE therefore runs them as one
//!   system in step 8 that does the four steps cell by cell (same values as four sweeps, one
//!   read of each cell's state); steps 9–11 hold no fluid system. Step 6 (face pressure) has
//!   one consumer, step 8's −∇p and p dV terms, so that pass forms each face pressure from
//!   the cell pressures P = p_eq + ΔP and Σρ̄ on both sides where it needs it (the same
//!   formula and values; no face-pressure arrays and no pass of its own): step 6 holds no
//!   fluid system either. MPM work of these steps, which is not pointwise per cell, keeps its
//!   own systems in its steps.
//! * **Steps 12 and 13.** Uintah runs 13 (particles) before 12 (fluid advection); the two are
//!   independent (different materials, different fields), so the paper's order is kept.
//!
//! # Order inside a step
//!
//! Inside a step the order is declared, not implied by call order: each system joins the
//! schedule through [`SimBuilder::add`] with its step and its [`Part`] of the method, and the
//! parts of every step run in the order `Setup → Solid → Coupling → Fluid → Finish`. The
//! coupled step needs exactly this order wherever two parts meet:
//!
//! * step 1: the solids' particle → node scatter, then the coupling's node → cell transfer;
//! * step 7: the coupling interpolates the cell pressure to the particles;
//! * step 8: the solids' internal force and grid velocity v*, then the coupling's Lagrangian
//!   cell momentum of the solids from v*, then the fluid pass of steps 8–11, which exchanges
//!   momentum among all materials of a cell;
//! * step 10: the coupling returns the solids' exchange increment from the cells to the nodes;
//! * step 0: the time-step proposals of solids and fluids between `Setup` (reset) and
//!   `Finish` (the minimum).
//!
//! Systems of the same step and part run in the order they were added (a model's systems
//! after the particle update that feeds them, say). The whole schedule is therefore one total
//! order (no ambiguity), the listing printed by `mpmice schedule` is the run order, and the
//! single-threaded executor runs it. Data parallelism lives inside systems (rayon).

use crate::effects::Effects;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use bevy_ecs::system::ScheduleSystem;
use serde::Serialize;
use std::time::Instant;

/// The sets of one timestep, in run order.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum Step {
    /// Stable time step from the wave speeds (CFL), before step 1.
    TimeStep,
    /// 1: interpolate particle state to the grid (and nodes → cell centres).
    ParticlesToGrid,
    /// 2: equilibrium pressure per cell (Eq. 4).
    EquilibriumPressure,
    /// 3: face-centred velocities with face momentum exchange.
    FaceVelocities,
    /// 4: phase-change (chemistry) sources.
    PhaseChange,
    /// 5: pressure increment from the divergence of volume-fraction fluxes.
    PressureIncrement,
    /// 6: face-centred pressure.
    FacePressure,
    /// 7: material stresses (fluid viscous stress; the solid constitutive update runs last,
    /// in step 13, see the module doc).
    MaterialStresses,
    /// 8: accumulate momentum/energy sources (and the MPM grid acceleration).
    AccumulateSources,
    /// 9: Lagrangian cell values.
    LagrangianValues,
    /// 10: cell-centred momentum and heat exchange.
    Exchange,
    /// 11: Lagrangian specific volume.
    SpecificVolume,
    /// 12: advect fluids.
    AdvectFluids,
    /// 13: advect solids (grid → particles), then the solid stress σ^{n+1}.
    AdvectSolids,
    /// Invariant checks and advancing the clock, after step 13.
    Diagnostics,
}

impl Step {
    /// All sets in run order.
    pub const ALL: [Step; 15] = [
        Step::TimeStep,
        Step::ParticlesToGrid,
        Step::EquilibriumPressure,
        Step::FaceVelocities,
        Step::PhaseChange,
        Step::PressureIncrement,
        Step::FacePressure,
        Step::MaterialStresses,
        Step::AccumulateSources,
        Step::LagrangianValues,
        Step::Exchange,
        Step::SpecificVolume,
        Step::AdvectFluids,
        Step::AdvectSolids,
        Step::Diagnostics,
    ];

    /// Position in the chain (0 = TimeStep, 1..=13 the paper's steps, 14 = Diagnostics).
    pub fn position(self) -> usize {
        Step::ALL.iter().position(|s| *s == self).unwrap()
    }

    /// Human-readable label with the paper's step number.
    pub fn label(self) -> &'static str {
        match self {
            Step::TimeStep => "0 time step",
            Step::ParticlesToGrid => "1 particles to grid",
            Step::EquilibriumPressure => "2 equilibrium pressure",
            Step::FaceVelocities => "3 face velocities",
            Step::PhaseChange => "4 phase-change sources",
            Step::PressureIncrement => "5 pressure increment",
            Step::FacePressure => "6 face pressure",
            Step::MaterialStresses => "7 material stresses",
            Step::AccumulateSources => "8 accumulate sources",
            Step::LagrangianValues => "9 Lagrangian values",
            Step::Exchange => "10 momentum/heat exchange",
            Step::SpecificVolume => "11 specific volume",
            Step::AdvectFluids => "12 advect fluids",
            Step::AdvectSolids => "13 advect solids",
            Step::Diagnostics => "14 diagnostics",
        }
    }
}

/// Which part of the method a system belongs to; inside every step the parts run in this
/// order (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    /// Bookkeeping that opens a step (e.g. resetting the time-step proposals).
    Setup,
    /// MPM: particles and the solids' nodal fields.
    Solid,
    /// MPM–ICE coupling: transfers between the solids' nodes and the common cells.
    Coupling,
    /// ICE: the cell-centred fields of all materials (steps 2–11) and fluid advection.
    Fluid,
    /// Bookkeeping that closes a step (e.g. the time-step minimum, the clock).
    Finish,
}

impl Part {
    /// Name shown in the schedule listing.
    pub fn name(self) -> &'static str {
        match self {
            Part::Setup => "setup",
            Part::Solid => "solid",
            Part::Coupling => "coupling",
            Part::Fluid => "fluid",
            Part::Finish => "finish",
        }
    }
}

/// One system's place in the total order.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Slot(usize);

/// Timing boundary before step set `n` (and after the last one).
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Mark(usize);

/// The label of the timestep schedule.
#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct TimestepSchedule;

/// The label of the schedule run once when the simulation is built.
#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct InitialSchedule;

/// Wall time spent in each step set, accumulated over steps.
#[derive(Resource, Clone, Debug, Default)]
pub struct StepTimings {
    /// Seconds per set, indexed by [`Step::position`].
    pub seconds: [f64; 15],
    last: Option<Instant>,
}

impl StepTimings {
    /// Reset the accumulators (e.g. after warm-up).
    pub fn reset(&mut self) {
        self.seconds = [0.0; 15];
        self.last = None;
    }
}

fn mark_system(n: usize) -> impl FnMut(ResMut<StepTimings>) {
    move |mut t: ResMut<StepTimings>| {
        let now = Instant::now();
        if n > 0
            && let Some(prev) = t.last
        {
            t.seconds[n - 1] += (now - prev).as_secs_f64();
        }
        t.last = if n < 15 { Some(now) } else { None };
    }
}

/// An entry of the schedule listing.
#[derive(Clone, Debug, Serialize)]
pub struct ScheduledSystem {
    /// The step set.
    pub step: Step,
    /// The part of the method inside the step.
    pub part: Part,
    /// Short system name.
    pub name: String,
}

/// Assembles the world and the timestep schedule of one simulation.
pub struct SimBuilder {
    /// The world (materials, resources).
    pub world: World,
    /// The effects the scene declared.
    pub effects: Effects,
    schedule: Schedule,
    initial: Schedule,
    initial_count: usize,
    systems: Vec<(Step, Part, usize, String)>,
    registered: std::collections::BTreeSet<String>,
}

impl SimBuilder {
    /// A new builder with an empty world.
    pub fn new(effects: Effects) -> Self {
        let mut schedule = Schedule::new(TimestepSchedule);
        schedule.set_executor(SingleThreadedExecutor::new());
        schedule.set_apply_final_deferred(false);
        let mut initial = Schedule::new(InitialSchedule);
        initial.set_executor(SingleThreadedExecutor::new());
        let mut world = World::new();
        world.init_resource::<StepTimings>();
        Self {
            world,
            effects,
            schedule,
            initial,
            initial_count: 0,
            systems: Vec::new(),
            registered: Default::default(),
        }
    }

    /// Add `system` to `part` of `step`, after every system already added to that part of
    /// that step (parts run in the order of [`Part`]).
    pub fn add<M>(
        &mut self,
        step: Step,
        part: Part,
        system: impl IntoScheduleConfigs<ScheduleSystem, M> + 'static,
    ) {
        let name = short_name(std::any::type_name_of_val(&system));
        let slot = self.systems.len();
        self.schedule.add_systems(system.in_set(Slot(slot)));
        self.systems.push((step, part, slot, name));
    }

    /// Add `system` to the systems run once, in insertion order, when the simulation is built
    /// (after every material exists; e.g. the initial stress σ(F⁰)). A restart then
    /// overwrites the state they computed with the checkpoint's.
    pub fn add_initial<M>(
        &mut self,
        system: impl IntoScheduleConfigs<ScheduleSystem, M> + 'static,
    ) {
        let n = self.initial_count;
        self.initial.add_systems(system.in_set(Slot(n)));
        if n > 0 {
            self.initial.configure_sets(Slot(n).after(Slot(n - 1)));
        }
        self.initial_count += 1;
    }

    /// Run `f` only the first time `key` is seen (e.g. register a model's systems once even
    /// if several materials use it). Returns whether `f` ran.
    pub fn once(&mut self, key: &str, f: impl FnOnce(&mut SimBuilder)) -> bool {
        if self.registered.insert(key.to_string()) {
            f(self);
            true
        } else {
            false
        }
    }

    /// Was `key` registered through [`SimBuilder::once`]?
    pub fn is_registered(&self, key: &str) -> bool {
        self.registered.contains(key)
    }

    /// The systems in run order, grouped by step.
    pub fn listing(&self) -> Vec<ScheduledSystem> {
        let mut v: Vec<_> = self.systems.clone();
        v.sort_by_key(|(s, part, slot, _)| (s.position(), *part, *slot));
        v.into_iter()
            .map(|(step, part, _, name)| ScheduledSystem { step, part, name })
            .collect()
    }

    /// Fix the total order and initialise the schedule.
    pub fn build(mut self) -> (World, Schedule, Vec<ScheduledSystem>) {
        let listing = self.listing();
        let mut order: Vec<(Step, Part, usize)> = self
            .systems
            .iter()
            .map(|(s, part, slot, _)| (*s, *part, *slot))
            .collect();
        order.sort_by_key(|(s, part, slot)| (s.position(), *part, *slot));
        // Chain: Mark(0), slots of set 0, Mark(1), slots of set 1, ..., Mark(15).
        for n in 0..=15 {
            self.schedule.add_systems(mark_system(n).in_set(Mark(n)));
        }
        let mut seq: Vec<Node> = Vec::new();
        for n in 0..15 {
            seq.push(Node::Mark(n));
            for (s, _, slot) in &order {
                if s.position() == n {
                    seq.push(Node::Slot(*slot));
                }
            }
        }
        seq.push(Node::Mark(15));
        for w in seq.windows(2) {
            match (w[0], w[1]) {
                (Node::Mark(a), Node::Mark(b)) => {
                    self.schedule.configure_sets(Mark(b).after(Mark(a)))
                }
                (Node::Mark(a), Node::Slot(b)) => {
                    self.schedule.configure_sets(Slot(b).after(Mark(a)))
                }
                (Node::Slot(a), Node::Mark(b)) => {
                    self.schedule.configure_sets(Mark(b).after(Slot(a)))
                }
                (Node::Slot(a), Node::Slot(b)) => {
                    self.schedule.configure_sets(Slot(b).after(Slot(a)))
                }
            };
        }
        self.schedule
            .initialize(&mut self.world)
            .expect("schedule graph");
        self.initial.run(&mut self.world);
        (self.world, self.schedule, listing)
    }
}

#[derive(Clone, Copy)]
enum Node {
    Mark(usize),
    Slot(usize),
}

/// `a::b::c<d::E>` → `c<E>`; closures keep their enclosing function name.
pub fn short_name(full: &str) -> String {
    fn last(seg: &str) -> &str {
        seg.rsplit("::").next().unwrap_or(seg)
    }
    let full = full.trim_start_matches('&');
    if let Some(open) = full.find('<') {
        let head = last(&full[..open]);
        let inner = &full[open + 1..full.len().saturating_sub(1)];
        let args: Vec<&str> = inner.split(',').map(|a| last(a.trim())).collect();
        format!("{head}<{}>", args.join(", "))
    } else if full.contains("{{closure}}") {
        let parts: Vec<&str> = full.split("::").collect();
        let f = parts
            .iter()
            .rev()
            .find(|p| !p.contains("closure"))
            .unwrap_or(&"closure");
        format!("{f}::closure")
    } else {
        last(full).to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Resource, Default)]
    struct Log(Vec<&'static str>);

    fn a(mut l: ResMut<Log>) {
        l.0.push("a");
    }
    fn b(mut l: ResMut<Log>) {
        l.0.push("b");
    }
    fn c(mut l: ResMut<Log>) {
        l.0.push("c");
    }
    fn d(mut l: ResMut<Log>) {
        l.0.push("d");
    }
    fn e(mut l: ResMut<Log>) {
        l.0.push("e");
    }

    #[test]
    fn systems_run_in_step_then_part_then_insertion_order() {
        let mut sb = SimBuilder::new(Effects::default());
        sb.world.init_resource::<Log>();
        sb.add(Step::AdvectSolids, Part::Fluid, c);
        sb.add(Step::ParticlesToGrid, Part::Coupling, a);
        sb.add(Step::AdvectSolids, Part::Solid, b);
        sb.add(Step::ParticlesToGrid, Part::Solid, d);
        sb.add(Step::AdvectSolids, Part::Solid, e);
        let (mut world, mut schedule, listing) = sb.build();
        schedule.run(&mut world);
        assert_eq!(world.resource::<Log>().0, vec!["d", "a", "b", "e", "c"]);
        let names: Vec<_> = listing.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, vec!["d", "a", "b", "e", "c"]);
        let t = world.resource::<StepTimings>();
        assert!(t.seconds.iter().all(|s| *s >= 0.0));
    }

    #[test]
    fn short_names() {
        assert_eq!(short_name("x::y::p2g"), "p2g");
        assert_eq!(
            short_name("x::y::stress<z::NeoHookean>"),
            "stress<NeoHookean>"
        );
    }
}
