//! Is the solid still physical? Per-step checks that stop a run with a diagnosis instead of
//! letting it end "ok" with garbage (issue #9): the energy budget of the solids, a floor on
//! J = det F, and the particle's material support. All are summed in the particle update of
//! step 13 ([`super::g2p`]: per chunk of [`super::g2p::CHUNK`] particles into preallocated
//! slots, combined serially in chunk order) and judged after it (step 14).
//!
//! * **Energy budget.** With E_mech = Σ_p ½ m_p |v_p|² + Σ_p V_p⁰ ψ(F_p) (kinetic plus the
//!   model's stored energy, from its own strain-energy function) and the external work
//!   W(t) = Σ_steps (W_g + W_f + W_P + W_X), a run must keep
//!   E_mech(t) ≤ E_mech(0) + W(t) + τ S(t), S(t) = max_{t' ≤ t} (E_mech(0) + W(t')) the
//!   largest energy the budget has allowed so far and τ = [`ENERGY_TOLERANCE`]. The parts of
//!   W are summed step by step where each force is applied (not as a difference of
//!   potentials, which would lose a small step's work to round-off), all on the velocity
//!   v*_i the particles move with (Δx_p = Δt Σ_i S_ip v*_i):
//!   - W_g = Σ_p m_p g·Δx_p = g·Σ_p m_p Δx_p, gravity (Σ_p m_p Δx_p summed in the particle
//!     update of step 13);
//!   - W_f = Σ_p f_p·Δx_p, the surface-pressure loads ([`super::surface_pressure`]);
//!   - coupled scenes only ([`crate::coupling::work`], after step 10): W_P = −Δt Σ_p V_p p_p
//!     Σ_i ∇S_ip·v*_i, the fluid pressure p_p at the particles in the internal force of step
//!     8 (−Σ_p p_p ΔV_p over the nodes that force reaches), and W_X = Σ_i m_i v*_i·Δv_i, the
//!     cell pressure source and the momentum exchange returned to the nodes in step 10
//!     (negative when the gas drags the solid to rest).
//!
//!   Damping, walls and the grid transfers only remove energy (MPM dissipates at impact and
//!   cell crossing), so growth is the diagnosis. Pairing every force with v*_i (not the
//!   mid-step ½(v_i + v*_i)) is what the explicit update needs: ψ(F) responds to the
//!   displacement Δt v*_i, and a body loaded from rest gains ½ Δt² Σ_i f·Δv_i of strain
//!   energy per step that the mid-step work does not pay (measured: the coupled cylinder
//!   stopped at its 7th step by 5.9 % with it). **Checked in** every scene whose models
//!   have a strain-energy function (solids alone or with fluids), until a boundary that
//!   prescribes a non-zero velocity carries solid mass (its work is not accounted: an inflow
//!   face the solid never reaches does none); otherwise the summary says why it was not
//!   checked. It is
//!   taken at the start of the run (after a restart: from the restored state, the work sums
//!   travel in the checkpoint).
//! * **Volume floor.** J < [`J_FLOOR`]: a solid squeezed below 1 % of its volume. No
//!   built-in model is meant for that (the linear elastic ψ stays finite as J → 0, so the
//!   energy budget alone does not stop a supersonic collapse: colliding disks at 30× their
//!   speed reached J = 3e-6 and ended "ok").
//! * **Support.** A particle whose stencil nodes carry almost only its own mass,
//!   m_p / Σ_{i ∈ stencil} m_i > [`SUPPORT_OWN_FRACTION`] (it gives them Σ_i S_ip m_p = m_p:
//!   1 for an isolated particle, 0.44 at the corner of a body with one particle per cell,
//!   1/16 inside with 2 × 2 per cell and linear shapes), has left its material's support: it
//!   moves on its own velocity with no stress from its neighbours. The nodes are counted
//!   whole, not weighted by S_ip: a linear particle exactly on a node gives all its mass to
//!   that node, and so does each neighbour to its own, yet the body is intact. The check is
//!   armed only for materials none of whose particles is unsupported in the first step of
//!   the run (a single particle is a valid test body).
//!
//! The volume floor and the support are checked in every scene with solids, in step 13;
//! [`start_energy_budget`] (step 0 of the first step) and [`check_solid_sanity`] (step 14:
//! the extremes of J and support for the summary, and the budget) keep the run's record.

use super::MpmScratch;
use crate::eos::SolidEos;
use crate::models::StrainEnergyProbe;
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{Material, NodeFields, Particles};
use mpmice_engine::resources::{GridRes, Physics, RunStatus, SimClock};

/// The smallest volume ratio J = det F a solid particle may reach.
pub const J_FLOOR: f64 = 1e-2;

/// The share of the mass a particle's stencil nodes carry that may come from the particle
/// alone (see the module doc).
pub const SUPPORT_OWN_FRACTION: f64 = 0.9;

/// τ: the energy growth above E_mech(0) + W allowed, as a fraction of the energy scale S.
pub const ENERGY_TOLERANCE: f64 = 0.05;

/// In coupled scenes the energy scale S is at least ½ Σ_s M_s (ε c_s)², ε this fraction and
/// c_s the solid's sound speed at its reference density: a body at rest in a gas moves at
/// round-off speeds (measured 2e-21 m/s in the 2D `solid-gas-heat-exchange`, 3e-12 m/s in
/// `steel-disk-in-air`), whose energies (1e-39 J against an S of 5e-68 J) the budget cannot
/// judge. 1e-9 of steel's c is 5e-6 m/s.
pub const ROUND_OFF_SPEED_FRACTION: f64 = 1e-9;

/// "No particle" in a chunk's record of its first unsupported particle.
pub const NO_PARTICLE: usize = usize::MAX;

/// Why a particle failed the health check of step 13.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sick {
    /// Non-finite position or velocity.
    NonFinite,
    /// J ≤ 0.
    Inverted,
    /// Outside the grid.
    LeftGrid,
    /// 0 < J < [`J_FLOOR`].
    Compressed,
    /// Its own share of the mass its nodes carry exceeds [`SUPPORT_OWN_FRACTION`].
    Unsupported(f64),
}

/// What one chunk of the particle update reports (one slot per chunk, overwritten each step).
#[derive(Clone, Copy, Debug)]
pub struct ChunkHealth {
    /// Σ m |v|², twice the kinetic energy (J; halved once per material, see
    /// [`Self::kinetic`]).
    pub mass_speed_sq: f64,
    /// Σ V⁰ ψ(F) (J; 0 unless the model's ψ is evaluated in the update).
    pub strain: f64,
    /// Σ m Δx over the step (kg·m): the work of gravity is g·Σ m Δx ([`Self::gravity_work`]),
    /// so the particle loop sums D lanes and leaves the dot product with g to the total.
    pub mass_displacement: [f64; 3],
    /// Smallest J.
    pub min_j: f64,
    /// Largest own-mass fraction of the support, m_p / Σ_{i ∈ stencil} m_i.
    pub max_own: f64,
    /// First particle above [`SUPPORT_OWN_FRACTION`] ([`NO_PARTICLE`]: none) and its
    /// own-mass fraction (kept without a branch per particle, see [`Self::support`]).
    pub unsupported: (usize, f64),
    /// First particle failing the other checks.
    pub sick: Option<(usize, Sick)>,
}

impl Default for ChunkHealth {
    fn default() -> Self {
        Self {
            mass_speed_sq: 0.0,
            strain: 0.0,
            mass_displacement: [0.0; 3],
            min_j: f64::INFINITY,
            max_own: 0.0,
            unsupported: (NO_PARTICLE, 0.0),
            sick: None,
        }
    }
}

impl ChunkHealth {
    /// Add a particle's energies (mass `m`, velocity `v`, stored energy `psi`) and its
    /// displacement `dx` weighted by its mass, over the `D` active lanes. (The others are
    /// zero in v: their terms would only add ±0 to a non-negative |v|², which cannot change
    /// the sum, so it equals the 3-lane sum bitwise.) The factor ½ of the kinetic energy is
    /// taken once per material: halving is exact, so Σ m|v|²/2 = Σ ½ m|v|² bitwise.
    #[inline(always)]
    pub fn energy<const D: usize>(&mut self, m: f64, v: &DVec3, psi: f64, dx: &[f64; 3]) {
        let mut v2 = v.x * v.x;
        for d in 1..D {
            v2 += v[d] * v[d];
        }
        self.mass_speed_sq += m * v2;
        self.strain += psi;
        for (sum, dx) in self.mass_displacement.iter_mut().zip(dx).take(D) {
            *sum += m * dx;
        }
    }

    /// Σ ½ m |v|² (J).
    pub fn kinetic(&self) -> f64 {
        0.5 * self.mass_speed_sq
    }

    /// The work of gravity `g` in the step, W_g = Σ_p m_p g·Δx_p = g·Σ_p m_p Δx_p (J).
    pub fn gravity_work(&self, g: DVec3) -> f64 {
        g.dot(DVec3::from_array(self.mass_displacement))
    }

    /// Record particle `i` of mass `own` whose stencil nodes carry `stencil` (kg). Selects,
    /// not branches: the chunk's first unsupported particle is kept by a conditional move.
    #[inline(always)]
    pub fn support(&mut self, i: usize, own: f64, stencil: f64) {
        let fraction = own / stencil;
        self.max_own = self.max_own.max(fraction);
        let first = (own > SUPPORT_OWN_FRACTION * stencil) & (self.unsupported.0 == NO_PARTICLE);
        self.unsupported = if first {
            (i, fraction)
        } else {
            self.unsupported
        };
    }

    /// The first unsupported particle and its own-mass fraction.
    pub fn first_unsupported(&self) -> Option<(usize, f64)> {
        (self.unsupported.0 != NO_PARTICLE).then_some(self.unsupported)
    }

    /// Record a particle's J.
    #[inline(always)]
    pub fn volume_ratio(&mut self, j: f64) {
        self.min_j = self.min_j.min(j);
    }
}

/// One solid material's health sums of the last particle update (in `MpmScratch`).
#[derive(Clone, Debug, Default)]
pub struct SolidHealth {
    /// The chunks' slots (resized only when the particle count changes).
    pub chunks: Vec<ChunkHealth>,
    /// Did the update sum the strain energy (a pointwise model with ψ)?
    pub strain_summed: bool,
    /// Is the support check armed (`None`: not decided before the first update)?
    pub support_armed: Option<bool>,
    /// The material's sums, combined in chunk order.
    pub total: ChunkHealth,
}

impl SolidHealth {
    /// Combine the chunks in order into `total`; the first unhealthy particle, if any.
    pub fn combine(&mut self) -> Option<(usize, Sick)> {
        let mut t = ChunkHealth::default();
        for c in &self.chunks {
            t.mass_speed_sq += c.mass_speed_sq;
            t.strain += c.strain;
            for (sum, part) in t.mass_displacement.iter_mut().zip(c.mass_displacement) {
                *sum += part;
            }
            t.min_j = t.min_j.min(c.min_j);
            t.max_own = t.max_own.max(c.max_own);
            if t.unsupported.0 == NO_PARTICLE {
                t.unsupported = c.unsupported;
            }
            t.sick = t.sick.or(c.sick);
        }
        let armed = *self
            .support_armed
            .get_or_insert(t.max_own <= SUPPORT_OWN_FRACTION);
        let unsupported = t
            .first_unsupported()
            .filter(|_| armed)
            .map(|(i, fraction)| (i, Sick::Unsupported(fraction)));
        // the lowest index of the two kinds (deterministic)
        let first = match (t.sick, unsupported) {
            (Some(a), Some(b)) => Some(if a.0 <= b.0 { a } else { b }),
            (a, b) => a.or(b),
        };
        self.total = t;
        first
    }
}

/// The diagnosis of particle `i` of `mat`.
pub fn particle_report(mat: &Material, p: &Particles, i: usize, why: &Sick) -> String {
    let (x, v, j) = (p.x[i], p.v[i], p.def_grad[i].determinant());
    let what = match why {
        Sick::NonFinite => "non-finite position or velocity".to_string(),
        Sick::Inverted => "J = det F ≤ 0".to_string(),
        Sick::LeftGrid => "left the grid".to_string(),
        Sick::Compressed => format!(
            "volume-ratio floor: J = det F below {J_FLOOR} (compressed to under 1 % of its volume)"
        ),
        Sick::Unsupported(f) => format!(
            "left its material's support: its stencil nodes' mass is {:.1} % its own (limit {} %)",
            100.0 * f,
            100.0 * SUPPORT_OWN_FRACTION
        ),
    };
    format!(
        "material `{}` particle {} (id {}): {what}: x = {x}, v = {v}, J = {j:e}",
        mat.name, i, p.id[i]
    )
}

/// The run's solid sanity record: the energy budget and the extremes seen (for the summary).
/// A checkpoint carries it (in the run driver's block), so a restarted run keeps its budget.
#[derive(Resource, Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolidSanity {
    /// Why the energy budget is not checked (`None`: it is).
    pub unchecked: Option<String>,
    /// E_mech(0) at the start of the run (J), once taken.
    pub start: Option<f64>,
    /// External work of the surface loads since the start (J).
    pub load_work: f64,
    /// Work of gravity since the start (J).
    pub gravity_work: f64,
    /// Does a boundary prescribe a non-zero velocity (the budget is then dropped once one
    /// carries solid mass)?
    #[serde(default)]
    pub prescribed_motion: bool,
    /// Does a fluid do work on the solids (a coupled scene: the two entries below count)?
    #[serde(default)]
    pub coupled: bool,
    /// Work of the fluid pressure at the particles in the internal force (step 8) since the
    /// start (J; `coupling::work`).
    #[serde(default)]
    pub pressure_work: f64,
    /// Work of the exchange increment the cells return to the nodes (step 10: the cell
    /// pressure source and the momentum exchange) since the start (J; `coupling::work`).
    #[serde(default)]
    pub exchange_work: f64,
    /// S: the largest E_mech(0) + W so far (J).
    pub scale: f64,
    /// Largest (E_mech − E_mech(0) − W)/S so far.
    pub max_excess: f64,
    /// Smallest J seen.
    pub min_j: f64,
    /// Largest own-mass fraction of a particle's support seen.
    pub max_own_fraction: f64,
}

impl SolidSanity {
    /// The work of the fluids on the solids since the start (J; 0 without fluids).
    pub fn coupling_work(&self) -> f64 {
        self.pressure_work + self.exchange_work
    }

    /// A record whose energy budget is checked unless `unchecked` gives why not.
    pub fn new(unchecked: Option<String>) -> Self {
        Self {
            unchecked,
            start: None,
            load_work: 0.0,
            gravity_work: 0.0,
            prescribed_motion: false,
            coupled: false,
            pressure_work: 0.0,
            exchange_work: 0.0,
            scale: 0.0,
            max_excess: f64::NEG_INFINITY,
            min_j: f64::INFINITY,
            max_own_fraction: 0.0,
        }
    }
}

/// E_mech = kinetic + strain energy of one material (J; `None`: its model has no ψ), with
/// the strain energy `from_update` if the particle update summed it.
fn mechanical_energy(
    world: &World,
    e: Entity,
    p: &Particles,
    from_update: Option<f64>,
) -> Option<f64> {
    let kinetic =
        mpmice_engine::par::sum_by(p.len(), |i| 0.5 * p.mass[i] * p.v[i].length_squared());
    let strain = from_update.or_else(|| {
        let probe = world.get::<StrainEnergyProbe>(e)?;
        (probe.0)(world, e)
    })?;
    Some(kinetic + strain)
}

/// Step 0 (first step of a run only): take E_mech(0) from the state the run starts from
/// (after any restart), or mark the budget unchecked if a model has no ψ.
pub fn start_energy_budget(world: &mut World) {
    let ready = world
        .get_resource::<SolidSanity>()
        .is_none_or(|s| s.start.is_some() || s.unchecked.is_some());
    if ready {
        return;
    }
    let mut q = world.query::<(Entity, &Material, &Particles)>();
    let (mut mech, mut missing, mut floor) = (0.0, None, 0.0);
    for (e, mat, p) in q.iter(world) {
        match mechanical_energy(world, e, p, None) {
            Some(m) => mech += m,
            None => missing = missing.or(Some(mat.name.clone())),
        }
        if let Some(eos) = world.get::<SolidEos>(e) {
            let c2 = eos.sound_speed_sq(eos.density0);
            let mass = mpmice_engine::par::sum_by(p.len(), |i| p.mass[i]);
            floor += 0.5 * mass * ROUND_OFF_SPEED_FRACTION.powi(2) * c2;
        }
    }
    let mut s = world.resource_mut::<SolidSanity>();
    match missing {
        Some(name) => {
            s.unchecked = Some(format!(
                "the model of material `{name}` has no strain-energy function"
            ))
        }
        None => {
            s.start = Some(mech);
            // (the floor is 0 without fluids: only coupled solids have a `SolidEos`)
            s.scale = mech.max(floor);
        }
    }
}

/// "; fastest: material … particle …" for the energy diagnosis (a scan, on failure only).
fn fastest_particle(world: &mut World) -> String {
    let mut q = world.query::<(&Material, &Particles)>();
    let mut best: Option<(f64, String)> = None;
    for (m, p) in q.iter(world) {
        let Some((i, v2)) = (0..p.len()).map(|i| (i, p.v[i].length_squared())).fold(
            None,
            |b: Option<(usize, f64)>, (i, v2)| match b {
                Some((_, w)) if w >= v2 => b,
                _ => Some((i, v2)),
            },
        ) else {
            continue;
        };
        if best.as_ref().is_none_or(|b| v2 > b.0) {
            let text = format!(
                "; fastest: material `{}` particle {i} (id {}), |v| = {:.6e} m/s at x = {}",
                m.name,
                p.id[i],
                v2.sqrt(),
                p.x[i]
            );
            best = Some((v2, text));
        }
    }
    best.map(|b| b.1).unwrap_or_default()
}

/// Does a node of a plane with a prescribed non-zero velocity carry solid mass in this step?
fn prescribed_motion_touches_solid(world: &mut World) -> bool {
    let Some(grid) = world.get_resource::<GridRes>().map(|g| g.0.clone()) else {
        return false;
    };
    let mut q = world.query::<(&MpmScratch, &NodeFields)>();
    let mut touched = false;
    for (scratch, nodes) in q.iter(world) {
        super::for_each_constrained_node(&grid, &scratch.constraints, |n, c| {
            touched |= c.bc.is_prescribed_motion() && nodes.mass[n] > 0.0;
        });
    }
    touched
}

/// Step 14: the extremes of J and support, and the energy budget (module doc).
pub fn check_solid_sanity(world: &mut World) {
    let watch_motion = world
        .get_resource::<SolidSanity>()
        .is_some_and(|s| s.prescribed_motion && s.unchecked.is_none());
    if watch_motion && prescribed_motion_touches_solid(world) {
        let step = world.resource::<SimClock>().step;
        world.resource_mut::<SolidSanity>().unchecked = Some(format!(
            "a boundary with a prescribed non-zero velocity carried solid mass at step {step} (its work is not accounted)"
        ));
    }
    let gravity = world
        .get_resource::<Physics>()
        .map_or(DVec3::ZERO, |p| p.gravity);
    let mut q = world.query::<(Entity, &Particles, &MpmScratch)>();
    let (mut mech, mut gravity_work) = (0.0, 0.0);
    let (mut min_j, mut max_own) = (f64::INFINITY, 0.0f64);
    let checked = world
        .get_resource::<SolidSanity>()
        .is_some_and(|s| s.start.is_some() && s.unchecked.is_none());
    for (e, p, scratch) in q.iter(world) {
        let t = &scratch.health.total;
        min_j = min_j.min(t.min_j);
        max_own = max_own.max(t.max_own);
        if !checked {
            continue;
        }
        mech += if scratch.health.strain_summed {
            t.kinetic() + t.strain
        } else {
            mechanical_energy(world, e, p, None).unwrap_or(f64::NAN)
        };
        gravity_work += t.gravity_work(gravity);
    }
    let Some(mut s) = world.get_resource_mut::<SolidSanity>() else {
        return;
    };
    s.min_j = s.min_j.min(min_j);
    s.max_own_fraction = s.max_own_fraction.max(max_own);
    let (Some(mech0), None) = (s.start, &s.unchecked) else {
        return;
    };
    s.gravity_work += gravity_work;
    // (in this order: a scene without fluids adds an exact 0)
    let allowed = mech0 + s.gravity_work + s.load_work + s.coupling_work();
    s.scale = s.scale.max(allowed);
    let excess = if s.scale > 0.0 {
        (mech - allowed) / s.scale
    } else if mech > allowed {
        f64::INFINITY
    } else {
        0.0
    };
    s.max_excess = s.max_excess.max(excess);
    let scale = s.scale;
    if excess > ENERGY_TOLERANCE {
        let clock = world.resource::<SimClock>().clone();
        let where_ = fastest_particle(world);
        world.resource_mut::<RunStatus>().fail(
            &clock,
            "14 diagnostics",
            format!(
                "solid energy budget: kinetic + strain energy {mech:.6e} J exceeds its start plus the external work, {allowed:.6e} J, by {excess:.3} of the energy scale {scale:.6e} J (tolerance {ENERGY_TOLERANCE}){where_}"
            ),
        );
    }
}
