//! Step 8, the MPM part of a coupled scene (paper Eqs. 7–8; `ForcePath::Split`, see the
//! `mpm` module doc; scenes without fluids do this in the step-1 scatter): internal force
//! f_int,i = −Σ_p V_p (σ_p + p_p I) ∇S_ip
//! (p_p is the gauge fluid pressure at the particle in coupled runs, absent otherwise: the
//! fluid pressure is added to the solid stress because the cell source of step 8 gives the
//! solid −θ_s ∇P V; in a cell full of solid the two cancel and leave ∇·σ, see the coupling
//! module doc and the reference notes' pitfall 3), grid
//! acceleration a_i = f_int,i/m_i + g − c_damp v_i and v*_i = v_i + Δt a_i, then the velocity
//! BCs on v* (and a = (v* − v)/Δt on the constrained nodes).
//!
//! Light nodes (`MpmScratch::tiny_mass`): with uGIMP a node below 10⁻¹² of a full node's mass
//! gets no internal-force acceleration (only g and damping; its f/m is round-off). With linear
//! shape functions a node below 0.1 of a full node's mass, whose explicit update would be
//! unstable, is accelerated by f_int,i/m_light, as if it had that mass (see
//! [`super::LIGHT_NODE_MASS_FRACTION_LINEAR`]): it receives m_i/m_light of its force, so linear
//! runs do not conserve momentum exactly.
//!
//! On a grid with periodic axes f_int,i is folded over the periodic images (`mpm::periodic`)
//! before a_i is formed, on every node.

use super::shape::{lanes, mat_vec, scaled_block};
use super::{MpmScratch, apply_constraints};
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{NodeFields, Particles};
use mpmice_engine::resources::{GridRes, Physics, SimClock};
use rayon::prelude::*;

/// The internal-force and grid-acceleration system for `D` active axes and stencil width `N`.
pub fn grid_acceleration<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    physics: Res<Physics>,
    mut q: Query<(&Particles, &mut NodeFields, &mut MpmScratch)>,
) {
    let dt = clock.dt;
    for (p, mut nodes, mut scratch) in &mut q {
        let scratch = &mut *scratch;
        let geom = scratch.geom;
        let (vol, stress, press) = (&p.vol, &p.stress, &p.pressure);
        let coupled = press.len() == p.len();
        scratch.slabs.scatter::<D, N, 4, _>(
            &mut scratch.split_buffers,
            &geom,
            &p.x,
            |i| scaled_block::<D>(&stress[i], if coupled { -press[i] } else { 0.0 }, -vol[i]),
            |vs, _, grad, e| {
                let f = mat_vec::<D>(vs, grad);
                for d in 0..D {
                    e[d] += f[d];
                }
            },
        );
        if scratch.periodic.is_empty() {
            integrate_grid::<D, N>(&mut nodes, scratch, physics.gravity, physics.damping, dt);
        } else {
            let (g, c, tiny) = (physics.gravity, physics.damping, scratch.tiny_mass);
            store_periodic_force::<D>(&mut nodes, scratch);
            periodic_acceleration::<D, N>(&mut nodes, tiny, g, c, dt);
        }
        constrain_updated_velocity(&grid.0, &scratch.constraints, &mut nodes, dt);
    }
}

/// Eq. 8 at one node: a_i = f_int,i/m_i + g − c v_i. A node lighter than `light`
/// (`MpmScratch::tiny_mass`) but not empty: with linear shape functions (N = 2) the internal
/// force accelerates it as if it had the mass m_light, a_i = f_int,i/m_light + g − c v_i (see
/// [`super::LIGHT_NODE_MASS_FRACTION_LINEAR`]); with uGIMP it feels only gravity and damping
/// (its f/m is round-off). An empty node gets nothing. Only the first `D` lanes are computed
/// (the others are 0: see the `mpm` module doc).
#[inline(always)]
pub fn node_acceleration<const D: usize, const N: usize>(
    m: f64,
    v: DVec3,
    f: DVec3,
    light: f64,
    gravity: DVec3,
    damping: f64,
) -> DVec3 {
    let mut a = DVec3::ZERO;
    if m > light || (N == 2 && m > 0.0) {
        // m.max(light) is m on every node above the threshold
        let m_eff = m.max(light);
        for d in 0..D {
            a[d] = f[d] / m_eff + gravity[d] - damping * v[d];
        }
    } else if m > 0.0 {
        for d in 0..D {
            a[d] = gravity[d] - damping * v[d];
        }
    }
    a
}

/// The velocity BCs on v*, then a = (v* − v)/Δt on the constrained node planes, so the FLIP
/// update sees the BCs.
pub fn constrain_updated_velocity(
    grid: &mpmice_engine::grid::Grid,
    constraints: &[super::NodeConstraint],
    nodes: &mut NodeFields,
    dt: f64,
) {
    let NodeFields {
        vel, vel_new, acc, ..
    } = nodes;
    apply_constraints(grid, constraints, vel_new);
    if dt > 0.0 {
        super::for_each_constrained_node(grid, constraints, |n, _| {
            acc[n] = (vel_new[n] - vel[n]) / dt;
        });
    }
}

/// f_int from the slab buffers, then a_i and v*_i on every plane that holds mass.
fn integrate_grid<const D: usize, const N: usize>(
    nodes: &mut NodeFields,
    scratch: &MpmScratch,
    gravity: DVec3,
    damping: f64,
    dt: f64,
) {
    let slabs = &scratch.slabs;
    let ps = slabs.plane_size;
    let tiny = scratch.tiny_mass;
    let NodeFields {
        mass,
        vel,
        vel_new,
        acc,
        f_int,
        ..
    } = nodes;
    let min_len = (mpmice_engine::par::MIN_LEN / ps).max(1);
    mass.par_chunks(ps)
        .zip(vel.par_chunks(ps))
        .zip(vel_new.par_chunks_mut(ps))
        .zip(acc.par_chunks_mut(ps))
        .zip(f_int.par_chunks_mut(ps))
        .zip(scratch.plane_range.par_iter())
        .enumerate()
        .with_min_len(min_len)
        .for_each(|(k, (((((m, v), vn), a), f), range))| {
            mpmice_engine::cpu::wide(
                #[inline(always)]
                || {
                    if range.is_none() {
                        return;
                    }
                    // The same binning as the P2G: the sources cover exactly `range`.
                    let src = slabs.sources(&scratch.split_buffers, k);
                    src.for_each_node(
                        #[inline(always)]
                        |i, s| {
                            let fi = lanes::<D>(&s[..3]);
                            f[i] = fi;
                            let ai =
                                node_acceleration::<D, N>(m[i], v[i], fi, tiny, gravity, damping);
                            a[i] = ai;
                            vn[i] = v[i] + dt * ai;
                        },
                    );
                },
            )
        });
}

/// Periodic grids: f_int from the slab buffers, folded over the periodic images (the nodes
/// outside the scatter's range were cleared by this step's P2G).
fn store_periodic_force<const D: usize>(nodes: &mut NodeFields, scratch: &MpmScratch) {
    let slabs = &scratch.slabs;
    let ps = slabs.plane_size;
    nodes
        .f_int
        .par_chunks_mut(ps)
        .enumerate()
        .with_min_len((mpmice_engine::par::MIN_LEN / ps).max(1))
        .for_each(|(k, f)| {
            mpmice_engine::cpu::wide(
                #[inline(always)]
                || {
                    let src = slabs.sources(&scratch.split_buffers, k);
                    src.for_each_node(
                        #[inline(always)]
                        |i, s| f[i] = lanes::<D>(&s[..3]),
                    );
                },
            )
        });
    scratch.periodic.fold(&mut nodes.f_int);
}

/// Periodic grids: a_i and v*_i = v_i + Δt a_i (Eq. 8) on every node, from the folded m_i,
/// v_i and f_int,i.
pub fn periodic_acceleration<const D: usize, const N: usize>(
    nodes: &mut NodeFields,
    tiny: f64,
    gravity: DVec3,
    damping: f64,
    dt: f64,
) {
    let NodeFields {
        mass,
        vel,
        vel_new,
        acc,
        f_int,
        ..
    } = nodes;
    acc.par_iter_mut()
        .zip(vel_new.par_iter_mut())
        .zip(mass.par_iter().zip(vel.par_iter()).zip(f_int.par_iter()))
        .with_min_len(mpmice_engine::par::MIN_LEN)
        .for_each(|((a, vn), ((&m, &v), &f))| {
            *a = node_acceleration::<D, N>(m, v, f, tiny, gravity, damping);
            *vn = v + dt * *a;
        });
}
