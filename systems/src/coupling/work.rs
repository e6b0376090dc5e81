//! The work the fluids do on each solid in one coupled step, for the solids' energy budget
//! ([`crate::mpm::sanity`]). The coupling changes a solid's nodal velocity in two places that
//! are neither its elastic stress, damping, gravity nor a surface load:
//!
//! * **step 8**, the particle pressure in the internal force: f_P,i = −Σ_p V_p p_p ∇S_ip
//!   (gauge p_p of step 7), of which a node receives the share χ_i = min(1, m_i/m_light) with
//!   linear shapes, and χ_i = 1 above the light-node mass, else 0, with uGIMP (see
//!   [`crate::mpm::forces`]);
//! * **step 10**, the cell velocity change of the pressure source −θ_s∇P and the momentum
//!   exchange returned to the nodes: Δv_i = Δt ψ_i 2^−D Σ_{c ∋ i} (du/dt)_c on nodes with mass
//!   (ψ_i: [`super::transfer::exchange_share`]).
//!
//! Both are measured here, after step 10, on the velocity the particles then move with,
//! v*_i after the exchange and the velocity BCs (Δx_p = Δt Σ_i S_ip v*_i, as the work of
//! gravity and of the surface loads; see [`crate::mpm::sanity`] for why not the mid-step
//! velocity):
//!
//! W_P = Δt Σ_i χ_i f_P,i · v*_i = −Δt Σ_p V_p p_p Σ_i χ_i ∇S_ip · v*_i,
//! W_X = Σ_i m_i v*_i · Δv_i.
//!
//! W_P is −Σ_p p_p ΔV_p, the gauge pressure's work on the particles' volume change, as far as
//! the force reaches the nodes. The constrained components of v* are zero on a symmetry or wall
//! plane, so the part of Δv_i the BCs remove does no work. Partial sums go per chunk of
//! particles and per node row into preallocated slots, combined serially in order: bitwise
//! independent of the thread count. Nothing here changes the state.

use super::SolidCellRate;
use super::transfer::for_cells_of_node;
use crate::mpm::MpmScratch;
use crate::mpm::g2p::CHUNK;
use crate::mpm::sanity::SolidSanity;
use crate::mpm::shape::Stencil;
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{NodeFields, Particles};
use mpmice_engine::resources::{GridRes, SimClock};
use rayon::prelude::*;

/// Per-solid slots of the partial sums (allocated at setup, resized only when the particle
/// count changes).
#[derive(Component, Clone, Debug, Default)]
pub struct CouplingWorkSlots {
    /// W_P of each chunk of [`CHUNK`] particles (J).
    pub particle_chunks: Vec<f64>,
    /// W_X of each node row (J).
    pub node_rows: Vec<f64>,
}

impl CouplingWorkSlots {
    /// Slots for `particles` particles on `grid`.
    pub fn new(particles: usize, grid: &mpmice_engine::grid::Grid) -> Self {
        let dims = grid.node_dims();
        Self {
            particle_chunks: vec![0.0; particles.div_ceil(CHUNK)],
            node_rows: vec![0.0; dims[1] * dims[2]],
        }
    }
}

/// Step 10, after [`super::transfer::exchange_to_nodes`]: add each solid's W_P and W_X (module
/// doc) to the energy budget's coupling work.
pub fn coupling_work<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    sanity: Option<ResMut<SolidSanity>>,
    mut q: Query<(
        &Particles,
        &NodeFields,
        &MpmScratch,
        &SolidCellRate,
        &mut CouplingWorkSlots,
    )>,
) {
    let Some(mut sanity) = sanity else {
        return;
    };
    let dt = clock.dt;
    if dt.is_nan() || dt <= 0.0 {
        return;
    }
    let (mut pressure_work, mut exchange_work) = (0.0, 0.0);
    for (p, nodes, scratch, rate, mut slots) in &mut q {
        let slots = &mut *slots;
        pressure_work += particle_pressure_work::<D, N>(p, nodes, scratch, dt, slots);
        exchange_work += node_exchange_work::<D, N>(&grid.0, nodes, scratch, &rate.0, dt, slots);
    }
    sanity.pressure_work += pressure_work;
    sanity.exchange_work += exchange_work;
}

/// W_P = −Δt Σ_p V_p p_p Σ_i χ_i ∇S_ip · v*_i (J).
fn particle_pressure_work<const D: usize, const N: usize>(
    p: &Particles,
    nodes: &NodeFields,
    scratch: &MpmScratch,
    dt: f64,
    slots: &mut CouplingWorkSlots,
) -> f64 {
    if p.pressure.len() != p.len() {
        return 0.0;
    }
    let n_chunks = p.len().div_ceil(CHUNK);
    if slots.particle_chunks.len() != n_chunks {
        slots.particle_chunks.resize(n_chunks, 0.0);
    }
    let geom = &scratch.geom;
    let light = scratch.tiny_mass;
    let (mass, vel_new) = (&nodes.mass[..], &nodes.vel_new[..]);
    p.x.par_chunks(CHUNK)
        .zip(p.vol.par_chunks(CHUNK))
        .zip(p.pressure.par_chunks(CHUNK))
        .zip(slots.particle_chunks.par_iter_mut())
        .for_each(|(((x, vol), press), out)| {
            mpmice_engine::cpu::wide(
                #[inline(always)]
                || {
                    let mut sum = 0.0;
                    for ((x, vol), press) in x.iter().zip(vol).zip(press) {
                        let st = Stencil::<N>::new::<D>(*x, geom);
                        let base: usize = (0..D).map(|d| st.base[d] * geom.strides[d]).sum();
                        // tr L_p over the nodes the pressure force reaches
                        let mut div = 0.0;
                        st.for_each::<D>(geom.strides, |o, _, grad| {
                            let n = base + o;
                            div += force_share::<N>(mass[n], light) * grad.dot(vel_new[n]);
                        });
                        sum -= vol * press * div;
                    }
                    *out = dt * sum;
                },
            )
        });
    slots.particle_chunks.iter().sum()
}

/// χ_i: the share of its internal force a node of mass `m` receives (`mpm::forces`).
#[inline(always)]
fn force_share<const N: usize>(m: f64, light: f64) -> f64 {
    if m > light {
        1.0
    } else if N == 2 && m > 0.0 {
        m / light
    } else {
        0.0
    }
}

/// W_X = Σ_i m_i v*_i · Δv_i with Δv_i = Δt ψ_i 2^−D Σ_{c ∋ i} (du/dt)_c on nodes with mass
/// (J).
fn node_exchange_work<const D: usize, const N: usize>(
    grid: &mpmice_engine::grid::Grid,
    nodes: &NodeFields,
    scratch: &MpmScratch,
    rate: &[DVec3],
    dt: f64,
    slots: &mut CouplingWorkSlots,
) -> f64 {
    let node_dims = grid.node_dims();
    let cell_dims = grid.cell_dims();
    let rows = node_dims[1] * node_dims[2];
    if slots.node_rows.len() != rows {
        slots.node_rows.resize(rows, 0.0);
    }
    let scale = 0.5f64.powi(D as i32);
    let light = scratch.tiny_mass;
    let row = node_dims[0];
    nodes
        .mass
        .par_chunks(row)
        .zip(nodes.vel_new.par_chunks(row))
        .zip(slots.node_rows.par_iter_mut())
        .enumerate()
        .for_each(|(r, ((m, vn), out))| {
            mpmice_engine::cpu::wide(
                #[inline(always)]
                || {
                    let (j, k) = (r % node_dims[1], r / node_dims[1]);
                    let mut sum = 0.0;
                    for i in 0..m.len() {
                        if m[i] <= 0.0 {
                            continue;
                        }
                        let mut du = DVec3::ZERO;
                        for_cells_of_node::<D>(grid, cell_dims, [i, j, k], |c| du += rate[c]);
                        let dv = dt * (scale * du);
                        let dv = super::transfer::exchange_share::<N>(m[i], light) * dv;
                        sum += m[i] * vn[i].dot(dv);
                    }
                    *out = sum;
                },
            )
        });
    slots.node_rows.iter().sum()
}
