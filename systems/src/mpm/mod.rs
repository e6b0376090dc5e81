//! MPM for solids (paper §2.3, Eqs. 5–10; steps 1, 7, 8 and 13 of §2.4).
//!
//! * Step 1 ([`p2g`]): lumped nodal mass and momentum, nodal velocity v_i (Eqs. 5–6), velocity BCs.
//! * Step 8 ([`forces`]): internal force f_int = −Σ_p V_p σ_p ∇S_ip (Eq. 7), grid acceleration
//!   a_i = f_int/m_i + g − c·v_i and v*_i = v_i + Δt a_i (Eq. 8), BCs on v*.
//! * Step 13 ([`g2p`]): FLIP particle update (Eqs. 9–10), L_p, F_p, V_p, and the particle
//!   health check (non-finite state, J ≤ 0 or below the floor of [`sanity`], particle leaving
//!   the grid or its material's support); then σ_p^{n+1} from
//!   F_p^{n+1} by the material's constitutive model (update stress last: see the chain's doc
//!   in `mpmice_engine::schedule`), in the same pass for a pointwise model
//!   (`pointwise_stress::PointwiseStress`), else in the model's own system after it.
//!
//! **Where the internal force is scattered ([`ForcePath`]).** f_int uses σ^n, known since the
//! end of the previous step. In a coupled scene it also needs the particle's fluid pressure,
//! which step 7 interpolates from this step's equilibrium pressure, so Eqs. 7–8 run in step 8
//! ([`ForcePath::Split`]). A scene without fluids has no such pressure: the internal force then
//! goes into the step-1 scatter with the mass and momentum, and step 1 finishes with a_i and
//! v*_i ([`ForcePath::Fused`], one scatter and one node pass instead of two each). Both paths
//! do the same arithmetic in the same order (a test checks they agree bit for bit).
//!
//! * Step 14 ([`sanity`]): the solids' energy budget (kinetic + strain energy against its
//!   start plus the work of gravity, surface loads and, in coupled scenes, the fluids),
//!   summed in the step-13 pass (the fluids' work after step 10, `coupling::work`).
//! * With the `surface_pressure` effect ([`surface_pressure`]): the scene's pressure loads as
//!   an external nodal force, added to a_i and v*_i right after they are formed.
//!
//! * Periodic axes ([`periodic`]): a node and its periodic images are one node. The scatters'
//!   node sums are folded (summed over the images, then copied back) before v_i, a_i are
//!   formed, node fields averaged from cells are synced from their interior member, and the
//!   particle update wraps a particle that left through a periodic face back by the period.
//!
//! Each system is monomorphised over the number of active axes `D` and the stencil width `N`
//! (2 linear, 3 uGIMP), see [`shape`]. Scatters go through [`slabs`] (deterministic, no atomics).
//!
//! **Active lanes only.** Particles and nodes store 3-vectors and 3×3 tensors in every
//! dimension, but a D-dimensional scene has no motion along its inactive axes (in 2D, plane
//! strain: no out-of-plane velocity or force). Gravity (`Scene::validate`), initial solid
//! velocities and prescribed boundary velocities ([`schedule`]) along them are rejected, and
//! ∇S_ip is zero along them, so the nodal m v, f_int, v, a and v* are zero on the inactive
//! lanes. The transfers therefore do D-lane arithmetic only (the D×D blocks of σ_p, L_p and
//! F_p): the inactive lanes of the stored vectors stay 0, F_p stays the identity outside its
//! D×D block, and the results are bitwise those of full 3-lane arithmetic. A constitutive
//! model's out-of-plane shear stresses (σ_xz, σ_yz in 2D) therefore exert no force: zero for
//! the isotropic models under plane strain, and the plane-strain assumption for any other.

pub mod forces;
pub mod g2p;
pub mod p2g;
pub mod periodic;
pub mod sanity;
pub mod shape;
pub mod slabs;
pub mod surface_pressure;

use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{Material, NodeFields, ParticleLayout, Particles};
use mpmice_engine::error::{SceneError, SceneErrors};
use mpmice_engine::grid::{Face, Grid, Side};
use mpmice_engine::scene::{FaceBc, Scene, ShapeFunction};
use mpmice_engine::schedule::{Part, SimBuilder, Step};
use shape::ShapeGeom;
use slabs::Slabs;

/// uGIMP: fraction of a full node's mass below which a node gets no internal-force
/// acceleration (f/m of a nearly empty node is round-off).
pub const TINY_NODE_MASS_FRACTION: f64 = 1e-12;

/// Linear shape functions: fraction of a full node's mass below which a node's internal-force
/// acceleration is f_int,i/m_light (m_light this fraction of a full node) instead of f_int,i/m_i.
///
/// With the tent function ∇S_ip does not shrink with S_ip, so a node that a particle has just
/// reached (mass fraction s of a full node) feels a full-size internal force: its explicit
/// stiffness-to-mass ratio grows as 1/s, and its stable step as √s. With CFL ≈ 0.4 the node
/// update is unstable below s ≈ 0.05–0.15: the falling `bench-block` inverted particles at the
/// second node crossing with 1e-12, 1e-3 and still at floor impact with 1e-2 (when such nodes
/// had f/m). Raising the mass of the node to m_light in the division bounds that ratio like a
/// node of 0.1 of a full mass. uGIMP does not need it (∇S → 0 as S → 0).
///
/// Before (issue #8) these nodes got no internal-force acceleration at all. The dropped force
/// created energy on the staircased surfaces of the cylinders: `cylinder` with linear shapes
/// at 24 cells ended "ok" with E_Σ = 0.86, `cylinder-mpm` stopped on its energy budget; with
/// the scaled mass both give E_Σ = 0.0447 (uGIMP 0.0473), the vibrating bar at 64 cells/m
/// gains 0.49 % instead of 4.4 % (velocity error 0.075 instead of 0.174), the linear colliding
/// disks lose 9.9 % of their energy instead of 20.5 %, `bench-block` runs 5000 steps through
/// its floor impact (min J 0.84; 0.62 before). Such a node gets m_i/m_light of its force, so
/// Σ_i f_int,i is not conserved exactly (no exact momentum conservation). A massless stencil
/// node is a separate case: it carries no velocity and is left out of L_p (see [`g2p`]).
pub const LIGHT_NODE_MASS_FRACTION_LINEAR: f64 = 0.1;

/// What a boundary does to the nodal velocity on its boundary-plane and ghost nodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NodeBc {
    /// Zero the component normal to the face (`symmetry`).
    ZeroNormal,
    /// Zero all components (`wall`).
    ZeroAll,
    /// Prescribe the velocity (`dirichlet` with a velocity).
    Value(DVec3),
}

/// One velocity constraint: the node planes `planes` along `axis` get `bc`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeConstraint {
    /// Axis normal to the face.
    pub axis: usize,
    /// Storage node indices along `axis` of the boundary plane and the ghost plane beyond.
    pub planes: [usize; 2],
    /// The constraint.
    pub bc: NodeBc,
}

/// Per-material MPM scratch state created at setup (no allocation during a step).
#[derive(Component, Clone, Debug)]
pub struct MpmScratch {
    /// Shape-function constants of this material.
    pub geom: ShapeGeom,
    /// Particle binning into slabs.
    pub slabs: Slabs,
    /// Slab buffers of the split path: mass and momentum in step 1, then the internal force
    /// in step 8 (4 values per node).
    pub split_buffers: Vec<[f64; 4]>,
    /// Slab buffers of the fused path: mass, momentum and internal force, flat
    /// ([`p2g::fused_width`] values per node: 1 + 2D, 8 in 3D).
    pub fused_buffers: Vec<f64>,
    /// In-plane node range of plane k written by the last P2G (`None`: no mass; such planes
    /// and the nodes outside the range are zero and skipped).
    pub plane_range: Vec<Option<[usize; 2]>>,
    /// The light-node mass m_light (kg): below it a node gets no internal-force acceleration
    /// (uGIMP) or f/m_light (linear; see [`LIGHT_NODE_MASS_FRACTION_LINEAR`]).
    pub tiny_mass: f64,
    /// Velocity BCs of the domain faces.
    pub constraints: Vec<NodeConstraint>,
    /// Lower and upper limit of particle positions (the grid with its half ghost layer).
    pub bounds: [DVec3; 2],
    /// The health sums of the last particle update ([`sanity`]).
    pub health: sanity::SolidHealth,
    /// The periodic axes (empty without any: the transfers then skip the fold).
    pub periodic: periodic::PeriodicNodes,
}

/// The velocity constraints of the faces of `grid` (a `periodic` face has none: its nodes are
/// the images of the opposite face's, see [`periodic`]).
pub fn node_constraints(
    grid: &Grid,
    faces: &[FaceBc; 6],
) -> Result<Vec<NodeConstraint>, SceneError> {
    let mut out = Vec::new();
    for face in Face::ALL {
        if !grid.active(face.axis) {
            continue;
        }
        let n = grid.cells[face.axis];
        let planes = match face.side {
            Side::Lower => [1, 0],
            Side::Upper => [n + 1, n + 2],
        };
        let bc = match &faces[face.slot()] {
            FaceBc::Symmetry => NodeBc::ZeroNormal,
            FaceBc::Wall => NodeBc::ZeroAll,
            FaceBc::Dirichlet {
                velocity: Some(v), ..
            } => {
                if let Some(d) = (grid.dim..3).find(|&d| v[d] != 0.0) {
                    return Err(inactive_velocity(
                        format!("domain.boundaries.{}.velocity", face.name()),
                        grid.dim,
                        d,
                        v[d],
                    ));
                }
                NodeBc::Value(DVec3::from_array(*v))
            }
            FaceBc::Dirichlet { velocity: None, .. } | FaceBc::ZeroGradient => continue,
            FaceBc::Periodic | FaceBc::Neighbor => continue,
        };
        out.push(NodeConstraint {
            axis: face.axis,
            planes,
            bc,
        });
    }
    Ok(out)
}

/// The error for a velocity with a non-zero component `v` on the inactive axis `d` of a
/// `dim`-dimensional grid (the MPM transfers carry only the active lanes).
fn inactive_velocity(field: String, dim: usize, d: usize, v: f64) -> SceneError {
    SceneError::new(
        field,
        format!(
            "component {d} must be 0 on the inactive {} axis of a {dim}D scene (solids move only in the active axes), got {v} m/s",
            ["x", "y", "z"][d]
        ),
    )
}

/// Initial solid velocities with a non-zero component on an inactive axis of `grid`.
fn inactive_region_velocities(scene: &Scene, grid: &Grid) -> Vec<SceneError> {
    let mut errs = Vec::new();
    for (i, m) in scene.materials.iter().enumerate() {
        if m.model.is_none() {
            continue;
        }
        for (j, r) in m.regions.iter().enumerate() {
            if let Some(d) = (grid.dim..3).find(|&d| r.velocity[d] != 0.0) {
                errs.push(inactive_velocity(
                    format!("materials[{i}].regions[{j}].velocity"),
                    grid.dim,
                    d,
                    r.velocity[d],
                ));
            }
        }
    }
    errs
}

/// Does a boundary prescribe a non-zero velocity? Its work is not accounted: the energy budget
/// of [`sanity`] stops being checked once such a boundary carries solid mass.
fn prescribes_velocity(constraints: &[NodeConstraint]) -> bool {
    constraints.iter().any(|c| c.bc.is_prescribed_motion())
}

impl NodeBc {
    /// A prescribed non-zero velocity (which does work on what it touches)?
    pub fn is_prescribed_motion(&self) -> bool {
        matches!(self, NodeBc::Value(u) if *u != DVec3::ZERO)
    }
}

/// Calls `f(node, constraint)` for every node of every constrained plane.
pub fn for_each_constrained_node(
    grid: &Grid,
    constraints: &[NodeConstraint],
    mut f: impl FnMut(usize, &NodeConstraint),
) {
    let dims = grid.node_dims();
    for c in constraints {
        let (a, b) = ((c.axis + 1) % 3, (c.axis + 2) % 3);
        for &k in &c.planes {
            for j in 0..dims[b] {
                for i in 0..dims[a] {
                    let mut ijk = [0; 3];
                    ijk[c.axis] = k;
                    ijk[a] = i;
                    ijk[b] = j;
                    f(grid.node_index(ijk[0], ijk[1], ijk[2]), c);
                }
            }
        }
    }
}

/// Apply the velocity constraints to `vel` (all nodes of the constrained planes).
pub fn apply_constraints(grid: &Grid, constraints: &[NodeConstraint], vel: &mut [DVec3]) {
    for_each_constrained_node(grid, constraints, |n, c| {
        let v = &mut vel[n];
        match c.bc {
            NodeBc::ZeroNormal => v[c.axis] = 0.0,
            NodeBc::ZeroAll => *v = DVec3::ZERO,
            NodeBc::Value(u) => *v = u,
        }
    });
}

/// Marks a solid material whose model evaluates its stress inside the particle update
/// (`pointwise_stress::PointwiseStress`); the plain particle update skips it.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct StressInParticleUpdate;

/// The scene's MPM stencil: active axes and nodes per axis (2 linear, 3 uGIMP).
#[derive(Resource, Clone, Copy, Debug)]
pub struct MpmStencil {
    /// Active axes.
    pub dim: usize,
    /// Nodes per axis.
    pub width: usize,
}

/// Where the internal force of Eq. 7 is scattered (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForcePath {
    /// Mass and momentum in step 1, internal force and grid acceleration in step 8.
    Split,
    /// Mass, momentum and internal force in one step-1 scatter, which also computes a_i and v*_i.
    Fused,
}

impl ForcePath {
    /// The path a scene needs: split when fluids add their pressure to the solid stress.
    pub fn for_scene(scene: &Scene) -> Self {
        if scene
            .effect_set()
            .has(mpmice_engine::effects::Effect::FluidFlow)
        {
            ForcePath::Split
        } else {
            ForcePath::Fused
        }
    }
}

/// Add the MPM systems of the scene to the schedule and the MPM scratch components to the
/// solid material entities.
pub fn schedule(b: &mut SimBuilder, scene: &Scene, path: ForcePath) -> Result<(), SceneErrors> {
    let grid = scene.grid();
    let faces = scene.domain.boundaries.as_array();
    let mut errs = inactive_region_velocities(scene, &grid);
    let constraints = node_constraints(&grid, &faces).unwrap_or_else(|e| {
        errs.push(e);
        Vec::new()
    });
    if !errs.is_empty() {
        return Err(SceneErrors(errs));
    }
    let width = match scene.shape_function {
        ShapeFunction::Linear => 2,
        ShapeFunction::Gimp => 3,
    };
    let light_fraction = match scene.shape_function {
        ShapeFunction::Linear => LIGHT_NODE_MASS_FRACTION_LINEAR,
        ShapeFunction::Gimp => TINY_NODE_MASS_FRACTION,
    };
    let mut lo = grid.lower;
    let mut hi = grid.upper();
    for d in 0..grid.dim {
        lo[d] -= 0.5 * grid.dx[d];
        hi[d] += 0.5 * grid.dx[d];
    }
    b.world.insert_resource(MpmStencil {
        dim: grid.dim,
        width,
    });
    let mut q = b.world.query::<(
        Entity,
        &Material,
        &mut Particles,
        &ParticleLayout,
        Has<StressInParticleUpdate>,
    )>();
    let mut solids = Vec::new();
    let mut plain_update = false;
    for (e, m, mut p, l, in_update) in q.iter_mut(&mut b.world) {
        plain_update |= !in_update;
        // L_p is stored only for models that ask for it.
        let n = p.len();
        if l.store_vel_grad && p.vel_grad.len() != n {
            p.vel_grad = vec![glam::DMat3::ZERO; n];
        }
        solids.push((e, m.density, n, l.half_width));
    }
    for (e, density, n, half_width) in solids {
        let slabs = Slabs::new(&grid, width, n);
        let (split_buffers, fused_buffers) = match path {
            ForcePath::Split => (slabs.buffer(), Vec::new()),
            ForcePath::Fused => (Vec::new(), slabs.flat_buffer(p2g::fused_width(grid.dim))),
        };
        let scratch = MpmScratch {
            geom: ShapeGeom::new(&grid, half_width),
            slabs,
            split_buffers,
            fused_buffers,
            plane_range: vec![None; grid.node_dims()[grid.dim - 1]],
            tiny_mass: light_fraction * density * grid.cell_volume(),
            constraints: constraints.clone(),
            bounds: [lo, hi],
            health: sanity::SolidHealth::default(),
            periodic: periodic::PeriodicNodes::new(&grid, &faces),
        };
        b.world
            .entity_mut(e)
            .insert((NodeFields::new(grid.num_nodes()), scratch));
    }
    let mut record = sanity::SolidSanity::new(None);
    record.prescribed_motion = prescribes_velocity(&constraints);
    b.world.insert_resource(record);
    b.add(Step::TimeStep, Part::Solid, sanity::start_energy_budget);
    b.add(Step::Diagnostics, Part::Solid, sanity::check_solid_sanity);
    macro_rules! add_all {
        ($d:literal, $n:literal) => {{
            match path {
                ForcePath::Split => {
                    b.add(
                        Step::ParticlesToGrid,
                        Part::Solid,
                        p2g::particles_to_grid::<$d, $n>,
                    );
                    b.add(
                        Step::AccumulateSources,
                        Part::Solid,
                        forces::grid_acceleration::<$d, $n>,
                    );
                }
                ForcePath::Fused => {
                    b.add(
                        Step::ParticlesToGrid,
                        Part::Solid,
                        p2g::particles_to_grid_with_forces::<$d, $n>,
                    );
                }
            }
            if plain_update {
                b.add(
                    Step::AdvectSolids,
                    Part::Solid,
                    g2p::advect_particles::<$d, $n>,
                );
            }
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
    Ok(())
}
