//! The MPM–ICE coupling (paper §2.4): what belongs to neither the solid half ([`crate::mpm`])
//! nor the fluid half ([`crate::ice`]). Every material lives on the common grid; a solid also
//! lives on its particles, and its cell fields are the Eulerian image of them. The materials
//! interact only through the cell-centred exchange and the common equilibrium pressure; there
//! is no interface boundary condition anywhere.
//!
//! What the coupling does, by step (the schedule's [`Part::Coupling`] of each):
//!
//! * **Step 1** ([`transfer::nodes_to_cells`]): each solid's nodal mass and velocity go to the
//!   cell centres with the plain corner average of the reference (weights 1/2^D per corner,
//!   doubled on symmetry planes: the mirror half of such a node's support is outside the
//!   domain): M_c = m_tiny + Σ_i w_i m_i, u_c = (m_tiny u_c + Σ_i w_i m_i v_i)/M_c (the floor keeps the
//!   cell's last velocity, which the exchange has brought to the fluids' where the solid is absent). The solid's specific
//!   volume guess for step 2 is 1/ρ_CM(P^n) from its constitutive model, never the
//!   interpolated particle volume (reference notes §2, pitfall 2).
//! * **Step 2**: the solids take part in the equilibration through their model's volumetric
//!   EOS ([`crate::eos::SolidEos`], tension-safe below p_ref when the model asks for it),
//!   in the ICE system, whose per-material EOS table this module's [`material_eos_table`]
//!   builds from fluid EOSs *and* solid models.
//! * **Steps 3, 5**: the ICE face velocities, face exchange and pressure increment run over
//!   every material with cell fields, solids included (their u from step 1).
//! * **Step 7** ([`transfer::pressure_to_particles`]): the cell pressure P reaches the
//!   particles: node pressure P_i = mean of the 2^D cells around node i, p_p = Σ_i S_ip P_i −
//!   p_ref. The MPM internal force then uses σ_p + p_p I (see [`crate::mpm::forces`]), while
//!   the cell source of step 8 gives the solid −θ_s ∇P V: in a cell full of solid the two
//!   pressure terms cancel and leave ∇·σ; at an interface the gas pressure pushes the solid.
//! * **Step 8** ([`transfer::solid_lagrangian_momentum`]): after the MPM grid update has
//!   formed v*_i, the solid's Lagrangian cell velocity before the pressure source is
//!   (m_tiny u_c + Σ_i w_i m_i v*_i)/M_c. The fused ICE pass of steps 8–11 then adds the
//!   pressure source and exchanges momentum (and heat) among all materials of each cell.
//! * **Step 10** ([`transfer::exchange_to_nodes`]): the solid's cell velocity change that the
//!   MPM grid has not seen, du/dt = (u_L^ME − u_L^MPM)/Δt (pressure source plus exchange),
//!   returns to the nodes with flat weights 1/2^D: v*_i += Δt ψ_i ⟨du/dt⟩, a_i += ψ_i ⟨du/dt⟩
//!   (ψ_i = 1, except m_i/m_light on the light nodes of linear shapes, as their internal force:
//!   [`transfer::exchange_share`]); the particle update of step 13 then carries it to the
//!   particles.
//! * **Heat** (only in scenes with heat exchange; otherwise the solid's cell temperature just
//!   keeps its exchanged value and the particles' temperature never changes: the solid EOS is
//!   isothermal, as the reference's). Step 1 ([`transfer::temperature_to_cells`]): node
//!   temperature T_i = Σ_p S_ip m_p T_p / m_i, cell temperature T_c = (m_tiny T_c +
//!   Σ_i w_i m_i T_i)/M_c, like the velocity. Step 10 ([`transfer::heat_to_particles`]): the
//!   exchange's dT/dt = (T^ME − T_L)/Δt to the nodes with the flat weights 1/2^D of du/dt,
//!   and the particles' T_p += Δt Σ_i S_ip ⟨dT/dt⟩_i (step 13's temperature update, made
//!   where the rate is known, with the same S_ip(x^n)). The mass-weighted node → cell average
//!   and the flat cell → node return are adjoint, so Σ_p m_p c_s T_p gains exactly the
//!   solid's Σ_c M_c c_s ΔT_c less its m_tiny part.
//!
//! * **Periodic axes**: the cell ghosts are copies of the partner cells, the node sums of
//!   the temperature scatter are folded over the periodic images and the node fields averaged
//!   from cells (P_i, ⟨du/dt⟩, ⟨dT/dt⟩) synced from their interior member, so a node and its
//!   images stay one node (`mpm::periodic`).
//!
//! Setup ([`spawn_solid_cells`]): a solid's initial cell fields come from its particles
//! (θ_s = Σ_p V_p / V per cell), fluids fill the rest of each cell (their volume fraction is
//! sampled on the particle lattice, see `ice::spawn_fluid`), and Σθ = 1 is checked in every
//! cell before the run starts.

pub mod transfer;
pub mod work;

use crate::eos::SolidEos;
use crate::eos::{FluidEos, MaterialEos};
use crate::ice::fields::{FaceVelocity, LagrangianCells, Layout};
use crate::mpm::MpmScratch;
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{CellFields, Material, NodeFields, Particles, SharedCells};
use mpmice_engine::effects::Effect;
use mpmice_engine::grid::Grid;
use mpmice_engine::scene::{FaceBc, Scene, ShapeFunction};
use mpmice_engine::schedule::{Part, SimBuilder, Step};

/// Mass floor of a solid in a cell, per unit volume (kg/m³): m_tiny = 1e-12·V, as the
/// reference (it keeps u = p/M and the blends defined where the solid is absent).
pub const TINY_SOLID_DENSITY: f64 = 1e-12;

/// Constants of the node ↔ cell transfers.
#[derive(Resource, Clone, Debug)]
pub struct CouplingConfig {
    /// Weight of each storage node in the node → cell average of step 1 and step 8: 1/2^D,
    /// times 2 per symmetry plane the node lies on.
    pub node_weight: Vec<f64>,
    /// m_tiny = [`TINY_SOLID_DENSITY`]·V (kg).
    pub tiny_mass: f64,
    /// Reference pressure (Pa): particles see the gauge pressure P − p_ref.
    pub p_ref: f64,
    /// The periodic axes of the node storage (node fields averaged from cells are synced over
    /// their images, sums folded; see `mpm::periodic`).
    pub periodic: crate::mpm::periodic::PeriodicNodes,
}

/// Node pressure P_i of step 7 (Pa, absolute), one value per storage node.
#[derive(Resource, Clone, Debug, Default)]
pub struct NodePressure(pub Vec<f64>);

/// Per-solid work array: the cell velocity rate du/dt of step 10 (m/s²), every storage cell.
#[derive(Component, Clone, Debug, Default)]
pub struct SolidCellRate(pub Vec<DVec3>);

/// Per-solid work arrays of the heat path (scenes with heat exchange only), allocated at
/// setup.
#[derive(Component, Clone, Debug)]
pub struct SolidHeat {
    /// Slab buffers of the scatter Σ_p S_ip m_p T_p (one value per node).
    pub slab: Vec<[f64; 1]>,
    /// Node temperature T_i of step 1 (K; 0 where the node has no mass).
    pub node_temp: Vec<f64>,
    /// Cell temperature rate dT/dt of the exchange (K/s), every storage cell.
    pub cell_rate: Vec<f64>,
    /// Node temperature rate ⟨dT/dt⟩_i (K/s).
    pub node_rate: Vec<f64>,
}

/// The per-material EOS table of the equilibration (step 2), in material order: a fluid's EOS
/// and a solid's constitutive model's volumetric EOS.
pub fn material_eos_table(world: &mut World, n_mat: usize) -> Vec<Option<MaterialEos>> {
    let mut table = vec![None; n_mat];
    let mut q = world.query::<(&Material, Option<&FluidEos>, Option<&SolidEos>)>();
    for (m, fluid, solid) in q.iter(world) {
        table[m.index] = match (fluid, solid) {
            (Some(f), _) => Some(MaterialEos::Fluid(f.clone())),
            (None, Some(s)) => Some(MaterialEos::Solid(*s)),
            (None, None) => None,
        };
    }
    table
}

/// Give solid material `entity` its cell fields, initialised from its particles: M_c = Σ_p m_p
/// of the particles in cell c (plus m_tiny), θ_s = Σ_p V_p/V, ρ = ρ₀, v = 1/ρ₀, c² = K/ρ₀, the
/// region's velocity and temperature (mass-weighted means), and its ICE face and Lagrangian
/// arrays so the steps 2–11 passes treat it as one of the materials.
pub fn spawn_solid_cells(world: &mut World, grid: &Grid, bcs: &[FaceBc; 6], entity: Entity) {
    let l = Layout::new(grid);
    let n = l.len();
    let vol = l.vol;
    let eos = *world.get::<SolidEos>(entity).expect("a solid has its EOS");
    let p = world
        .get::<Particles>(entity)
        .expect("a solid has particles");
    let mut cf = CellFields::new(n);
    let mut temp_mass = vec![0.0; n];
    for i in 0..p.len() {
        let x = p.x[i];
        let mut ijk = [0usize; 3];
        for d in 0..grid.dim {
            ijk[d] = grid.cell_of(x[d], d).clamp(1, grid.cells[d] as isize) as usize;
        }
        let c = grid.cell_index(ijk[0], ijk[1], ijk[2]);
        cf.mass[c] += p.mass[i];
        cf.vel[c] += p.mass[i] * p.v[i];
        temp_mass[c] += p.mass[i] * p.temp[i];
        cf.vol_frac[c] += p.vol[i] / vol;
    }
    let tiny = TINY_SOLID_DENSITY * vol;
    let t_default = p.temp.first().copied().unwrap_or(300.0);
    let rho0 = eos.density0;
    for (c, tm) in temp_mass.iter().enumerate() {
        let m = cf.mass[c];
        if m > 0.0 {
            cf.vel[c] /= m;
            cf.temp[c] = tm / m;
        } else {
            cf.temp[c] = t_default;
        }
        cf.mass[c] = m + tiny;
        cf.sp_vol[c] = 1.0 / rho0;
        cf.rho_micro[c] = rho0;
        let c2 = eos.sound_speed_sq(rho0);
        cf.sound_speed[c] = c2.sqrt();
        cf.kappa[c] = 1.0 / (rho0 * c2);
    }
    transfer::fill_solid_ghosts(&l, bcs, &mut cf);
    let face = FaceVelocity::zeroed(grid);
    let lag = LagrangianCells::new(n);
    let np = world.get::<Particles>(entity).map_or(0, |p| p.len());
    let mut e = world.entity_mut(entity);
    e.insert((cf, face, lag, SolidCellRate(vec![DVec3::ZERO; n])));
    // the fluid pressure each particle sees (step 7), used by the internal force (step 8)
    e.get_mut::<Particles>().expect("particles").pressure = vec![0.0; np];
}

/// The node weights of the node → cell average: 1/2^D, doubled per symmetry plane a node lies
/// on (storage index 1 on a lower face, n + 1 on an upper one).
fn node_weights(grid: &Grid, bcs: &[FaceBc; 6]) -> Vec<f64> {
    let base = 0.5f64.powi(grid.dim as i32);
    let dims = grid.node_dims();
    let mut w = vec![base; grid.num_nodes()];
    for (n, wn) in w.iter_mut().enumerate() {
        let ijk = [
            n % dims[0],
            (n / dims[0]) % dims[1],
            n / (dims[0] * dims[1]),
        ];
        for d in 0..grid.dim {
            if bcs[2 * d] == FaceBc::Symmetry && ijk[d] == 1 {
                *wn *= 2.0;
            }
            if bcs[2 * d + 1] == FaceBc::Symmetry && ijk[d] == grid.cells[d] + 1 {
                *wn *= 2.0;
            }
        }
    }
    w
}

/// Add the coupling systems and resources (a scene with solids and fluids).
pub fn schedule(b: &mut SimBuilder, scene: &Scene) {
    let grid = scene.grid();
    let bcs = scene.domain.boundaries.as_array();
    b.world.insert_resource(CouplingConfig {
        node_weight: node_weights(&grid, &bcs),
        tiny_mass: TINY_SOLID_DENSITY * grid.cell_volume(),
        p_ref: scene.reference_pressure,
        periodic: crate::mpm::periodic::PeriodicNodes::new(&grid, &bcs),
    });
    b.world.insert_resource(NodePressure(vec![
        scene.reference_pressure;
        grid.num_nodes()
    ]));
    let width = match scene.shape_function {
        ShapeFunction::Linear => 2,
        ShapeFunction::Gimp => 3,
    };
    // the fluids' work on the solids, for their energy budget (`work`)
    let solids: Vec<(Entity, usize)> = b
        .world
        .query_filtered::<(Entity, &Particles), With<MpmScratch>>()
        .iter(&b.world)
        .map(|(e, p)| (e, p.len()))
        .collect();
    for (e, n) in solids {
        let slots = work::CouplingWorkSlots::new(n, &grid);
        b.world.entity_mut(e).insert(slots);
    }
    if let Some(mut s) = b
        .world
        .get_resource_mut::<crate::mpm::sanity::SolidSanity>()
    {
        s.coupled = true;
    }
    // the solids' temperature path, only with heat exchange (effect-driven)
    let heat = scene.effect_set().has(Effect::HeatExchange);
    if heat {
        let mut q = b.world.query::<(Entity, &MpmScratch, &NodeFields)>();
        let solids: Vec<(Entity, SolidHeat)> = q
            .iter(&b.world)
            .map(|(e, scratch, nodes)| {
                let n_nodes = nodes.mass.len();
                let heat = SolidHeat {
                    slab: scratch.slabs.buffer::<1>(),
                    node_temp: vec![0.0; n_nodes],
                    cell_rate: vec![0.0; grid.num_cells()],
                    node_rate: vec![0.0; n_nodes],
                };
                (e, heat)
            })
            .collect();
        for (e, h) in solids {
            b.world.entity_mut(e).insert(h);
        }
    }
    macro_rules! add_all {
        ($d:literal, $n:literal) => {{
            b.add(
                Step::ParticlesToGrid,
                Part::Coupling,
                transfer::nodes_to_cells::<$d>,
            );
            if heat {
                b.add(
                    Step::ParticlesToGrid,
                    Part::Coupling,
                    transfer::temperature_to_cells::<$d, $n>,
                );
            }
            b.add(
                Step::MaterialStresses,
                Part::Coupling,
                transfer::pressure_to_particles::<$d, $n>,
            );
            b.add(
                Step::AccumulateSources,
                Part::Coupling,
                transfer::solid_lagrangian_momentum::<$d>,
            );
            if heat {
                b.add(
                    Step::Exchange,
                    Part::Coupling,
                    transfer::heat_to_particles::<$d, $n>,
                );
            }
            b.add(
                Step::Exchange,
                Part::Coupling,
                transfer::exchange_to_nodes::<$d, $n>,
            );
            b.add(
                Step::Exchange,
                Part::Coupling,
                work::coupling_work::<$d, $n>,
            );
        }};
    }
    match (grid.dim, width) {
        (1, 2) => add_all!(1, 2),
        (1, _) => add_all!(1, 3),
        (2, 2) => add_all!(2, 2),
        (2, _) => add_all!(2, 3),
        (_, 2) => add_all!(3, 2),
        _ => add_all!(3, 3),
    }
}

/// Does the scene need the coupling (solids and fluids)?
pub fn is_coupled(scene: &Scene) -> bool {
    scene.materials.iter().any(|m| m.model.is_some())
        && scene.materials.iter().any(|m| m.eos.is_some())
}

/// The shared cell fields every material needs, created before any material (pressures at the
/// reference pressure until a fluid sets its own).
pub fn ensure_shared_cells(world: &mut World, grid: &Grid, p_ref: f64) {
    if !world.contains_resource::<SharedCells>() {
        world.insert_resource(SharedCells::new(grid.num_cells(), p_ref));
    }
}
