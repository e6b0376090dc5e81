//! The node ↔ cell ↔ particle transfers of the coupled step (see the [`super`] module doc
//! for the physics and the step of each): step 1 nodes → cells, step 7 cell pressure →
//! particles, step 8 the solids' Lagrangian cell momentum from v*, step 10 the exchange
//! increment cells → nodes.
//!
//! With heat exchange, also the solids' temperature: step 1 particles → nodes → cells, step
//! 10 the exchange's temperature rate cells → nodes → particles.
//!
//! Node ↔ cell transfers use the plain corner averages of the reference, not the MPM shape
//! functions: cell c (storage index (i, j, k)) has the corner nodes (i..=i+1, j..=j+1,
//! k..=k+1) on the active axes, and node (i, j, k) touches the cells (i−1..=i, …).

use super::{CouplingConfig, NodePressure, SolidCellRate, SolidHeat};
use crate::eos::SolidEos;
use crate::ice::bc::for_face;
use crate::ice::fields::{LagrangianCells, Layout};
use crate::mpm::MpmScratch;
use crate::mpm::forces::constrain_updated_velocity;
use crate::mpm::shape::{ShapeGeom, Stencil};
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{CellFields, NodeFields, Particles, SharedCells};
use mpmice_engine::grid::Grid;
use mpmice_engine::par::MIN_LEN;
use mpmice_engine::resources::{Boundaries, GridRes, SimClock};
use mpmice_engine::scene::FaceBc;
use rayon::prelude::*;

/// Flat offsets of the 2^D corner nodes of a cell from its lower corner node.
fn corner_offsets<const D: usize>(grid: &Grid) -> ([usize; 8], usize) {
    let mut off = [0usize; 8];
    let count = 1usize << D;
    for (b, o) in off.iter_mut().enumerate().take(count) {
        for d in 0..D {
            if b >> d & 1 == 1 {
                *o += grid.node_stride(d);
            }
        }
    }
    (off, count)
}

/// `f(c)` for the 2^D storage cells around node `ijk`: node i touches cells i − 1 and i on
/// each active axis (clamped to storage at the outer ghost layer).
#[inline(always)]
pub(super) fn for_cells_of_node<const D: usize>(
    grid: &Grid,
    cell_dims: [usize; 3],
    ijk: [usize; 3],
    mut f: impl FnMut(usize),
) {
    for b in 0..(1usize << D) {
        let mut cell = [0usize; 3];
        for d in 0..D {
            let x = if b >> d & 1 == 1 {
                ijk[d]
            } else {
                ijk[d].saturating_sub(1)
            };
            cell[d] = x.min(cell_dims[d] - 1);
        }
        f(grid.cell_index(cell[0], cell[1], cell[2]));
    }
}

/// Run `f(c, node)` on every interior cell c with `node` its lower corner node, one parallel
/// task per x-row of cells; `f` writes the row's outputs through the slices it is given.
fn for_interior_rows<T: Send>(
    grid: &Grid,
    rows: impl IndexedParallelIterator<Item = T>,
    f: impl Fn(&mut T, usize, usize, usize) + Sync,
) {
    let l = Layout::new(grid);
    let node_row = grid.node_dims()[0];
    let node_plane = node_row * grid.node_dims()[1];
    rows.enumerate()
        .with_min_len((MIN_LEN / l.row()).max(1))
        .for_each(|(r, mut out)| {
            mpmice_engine::cpu::wide(
                #[inline(always)]
                || {
                    let (j, k) = (r % l.dims[1], r / l.dims[1]);
                    if !l.interior_row(j, k) {
                        return;
                    }
                    let node_base = j * node_row + k * node_plane;
                    for i in l.interior_i() {
                        f(&mut out, i, r * l.row() + i, node_base + i);
                    }
                },
            )
        });
}

/// Step 1: each solid's cell mass, velocity and specific-volume guess from its nodes:
/// M_c = m_tiny + Σ_i w_i m_i, u_c = (m_tiny u_c + Σ_i w_i m_i v_i)/M_c, v_c = 1/ρ_CM(P^n_c) (the
/// equilibration's starting guess: the constitutive model's density at the last pressure).
/// The temperature is [`temperature_to_cells`]'s with heat exchange, else it keeps its cell
/// value. Ghost cells by the domain BCs.
pub fn nodes_to_cells<const D: usize>(
    grid: Res<GridRes>,
    cfg: Res<CouplingConfig>,
    bcs: Res<Boundaries>,
    shared: Res<SharedCells>,
    mut q: Query<(&NodeFields, &SolidEos, &mut CellFields)>,
) {
    let grid = &grid.0;
    let l = Layout::new(grid);
    let (corners, count) = corner_offsets::<D>(grid);
    let (w, tiny, p_ref) = (&cfg.node_weight[..], cfg.tiny_mass, cfg.p_ref);
    let press = &shared.press[..];
    for (nodes, eos, mut cf) in &mut q {
        let (nm, nv) = (&nodes.mass[..], &nodes.vel[..]);
        let CellFields {
            mass, vel, sp_vol, ..
        } = &mut *cf;
        let rows = mass
            .par_chunks_mut(l.row())
            .zip(vel.par_chunks_mut(l.row()))
            .zip(sp_vol.par_chunks_mut(l.row()));
        for_interior_rows(
            grid,
            rows,
            #[inline(always)]
            |((m, u), v), i, c, n0| {
                // the m_tiny floor carries the cell's last velocity (as in step 8's blend): with
                // zero velocity it would be re-accelerated by the exchange every step, a momentum
                // sink of m_tiny u per empty cell and step
                let (mut mc, mut mv) = (tiny, tiny * u[i]);
                for &o in &corners[..count] {
                    let n = n0 + o;
                    let wm = w[n] * nm[n];
                    mc += wm;
                    mv += wm * nv[n];
                }
                m[i] = mc;
                u[i] = mv / mc;
                v[i] = 1.0 / eos.density(press[c], p_ref);
            },
        );
        fill_solid_ghosts(&l, &bcs.0, &mut cf);
    }
}

/// Step 7: node pressure P_i = mean of the 2^D cells around node i (the time-advanced P of
/// step 5, ghosts included), then the gauge pressure at every particle of every solid,
/// p_p = Σ_i S_ip P_i − p_ref, with the MPM shape functions.
pub fn pressure_to_particles<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    cfg: Res<CouplingConfig>,
    shared: Res<SharedCells>,
    mut node_press: ResMut<NodePressure>,
    mut q: Query<(&mut Particles, &MpmScratch)>,
) {
    let grid = &grid.0;
    cells_to_nodes::<D>(grid, &shared.press, &mut node_press.0);
    cfg.periodic.sync(&mut node_press.0);
    let node_press = &node_press.0[..];
    let p_ref = cfg.p_ref;
    for (mut p, scratch) in &mut q {
        let Particles { x, pressure, .. } = &mut *p;
        nodes_to_particles::<D, N>(&scratch.geom, x, node_press, pressure, |pp, at| {
            *pp = at - p_ref;
        });
    }
}

/// ⟨q⟩_i = 2^−D Σ_{c ∋ i} q_c on every node: the flat average of the 2^D cells around it
/// (ghost cells included), one node row per task.
fn cells_to_nodes<const D: usize>(grid: &Grid, cells: &[f64], nodes: &mut [f64]) {
    let cell_dims = grid.cell_dims();
    let node_dims = grid.node_dims();
    let scale = 0.5f64.powi(D as i32);
    nodes
        .par_chunks_mut(node_dims[0])
        .enumerate()
        .with_min_len((MIN_LEN / node_dims[0]).max(1))
        .for_each(|(r, row)| {
            mpmice_engine::cpu::wide(
                #[inline(always)]
                || {
                    let (j, k) = (r % node_dims[1], r / node_dims[1]);
                    for (i, out) in row.iter_mut().enumerate() {
                        let mut sum = 0.0;
                        for_cells_of_node::<D>(grid, cell_dims, [i, j, k], |c| sum += cells[c]);
                        *out = scale * sum;
                    }
                },
            )
        });
}

/// `set(out_p, Σ_i S_ip q_i)` at every particle p at `x_p`, with the MPM shape functions.
fn nodes_to_particles<const D: usize, const N: usize>(
    geom: &ShapeGeom,
    x: &[DVec3],
    nodes: &[f64],
    out: &mut [f64],
    set: impl Fn(&mut f64, f64) + Sync,
) {
    out.par_chunks_mut(MIN_LEN)
        .zip(x.par_chunks(MIN_LEN))
        .for_each(|(out, x)| {
            mpmice_engine::cpu::wide(
                #[inline(always)]
                || {
                    for (o, x) in out.iter_mut().zip(x) {
                        let s = Stencil::<N>::new::<D>(*x, geom);
                        let base: usize = (0..D).map(|d| s.base[d] * geom.strides[d]).sum();
                        let mut acc = 0.0;
                        s.for_each::<D>(geom.strides, |o, w, _| acc += w * nodes[base + o]);
                        set(o, acc);
                    }
                },
            )
        });
}

/// Step 8, after the MPM grid update: the solid's Lagrangian cell velocity before the cell
/// pressure source, u_c ← (m_tiny u_c + Σ_i w_i m_i v*_i)/M_c (the reference's blend
/// (1 − χ) M u + χ p^MPM with χ = (M − m_tiny)/M). The fused ICE pass of steps 8–11 starts
/// the solid's u_L from it and adds only −θ_s ∇P (gravity and the solid's stress are in v*).
pub fn solid_lagrangian_momentum<const D: usize>(
    grid: Res<GridRes>,
    cfg: Res<CouplingConfig>,
    mut q: Query<(&NodeFields, &mut CellFields)>,
) {
    let grid = &grid.0;
    let l = Layout::new(grid);
    let (corners, count) = corner_offsets::<D>(grid);
    let (w, tiny) = (&cfg.node_weight[..], cfg.tiny_mass);
    for (nodes, mut cf) in &mut q {
        let (nm, nv) = (&nodes.mass[..], &nodes.vel_new[..]);
        let CellFields { mass, vel, .. } = &mut *cf;
        let rows = mass.par_chunks(l.row()).zip(vel.par_chunks_mut(l.row()));
        for_interior_rows(
            grid,
            rows,
            #[inline(always)]
            |(m, u), i, _, n0| {
                let mut mv = tiny * u[i];
                for &o in &corners[..count] {
                    let n = n0 + o;
                    mv += w[n] * nm[n] * nv[n];
                }
                u[i] = mv / m[i];
            },
        );
    }
}

/// The share ψ_i of the cell velocity change ⟨du/dt⟩ that node i of mass `m` takes in step
/// 10 (stencil width `N`): with linear shapes a node lighter than the light-node mass m_light
/// is moved by the force m_i⟨du/dt⟩ as if it had the mass m_light (ψ_i = m_i/m_light), the
/// rule its internal force and the surface loads follow (`mpm::forces`); otherwise ψ_i = 1 on
/// nodes with mass (with uGIMP m_light is a round-off guard on f/m, which ⟨du/dt⟩, already
/// an acceleration, does not need).
///
/// Without it a clipped particle of a few per cent of a sub-cell alone in its cell (the
/// cylinder's bore, linear shapes) sits on two nodes that only it reaches: they took almost
/// none of its internal force (m_i/m_light ~ 10⁻³) but all of the bore gas cells' velocity
/// change, so its strain followed the gas and E_Σ drifted by 1.4 % over the last 0.5 ms at
/// 24 cells (0.04 % with ψ).
#[inline(always)]
pub fn exchange_share<const N: usize>(m: f64, light: f64) -> f64 {
    if N == 2 && m < light { m / light } else { 1.0 }
}

/// Step 10, after the cell exchange: the solid's cell velocity rate du/dt = (u_L^ME −
/// u_L^MPM)/Δt (the pressure source and the exchange, which the MPM grid has not seen; ghosts
/// by the BCs), averaged onto each node with flat weights 1/2^D over its cells: v*_i += Δt
/// ψ_i ⟨du/dt⟩ and a_i += ψ_i ⟨du/dt⟩ on nodes with mass ([`exchange_share`] ψ_i), then the
/// velocity BCs on v* again. The solid's cell velocity and temperature take their exchanged
/// values.
pub fn exchange_to_nodes<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    bcs: Res<Boundaries>,
    mut q: Query<(
        &LagrangianCells,
        &mut CellFields,
        &mut SolidCellRate,
        &mut NodeFields,
        &MpmScratch,
    )>,
) {
    let grid = &grid.0;
    let l = Layout::new(grid);
    let dt = clock.dt;
    if dt.is_nan() || dt <= 0.0 {
        return;
    }
    let inv_dt = 1.0 / dt;
    let cell_dims = grid.cell_dims();
    let node_dims = grid.node_dims();
    let scale = 0.5f64.powi(D as i32);
    for (lag, mut cf, mut rate, mut nodes, scratch) in &mut q {
        let rate = &mut rate.0;
        {
            let CellFields { vel, temp, .. } = &mut *cf;
            let rows = rate
                .par_chunks_mut(l.row())
                .zip(vel.par_chunks_mut(l.row()))
                .zip(temp.par_chunks_mut(l.row()));
            for_interior_rows(
                grid,
                rows,
                #[inline(always)]
                |((r, u), t), i, c, _| {
                    r[i] = (lag.vel[c] - u[i]) * inv_dt;
                    u[i] = lag.vel[c];
                    t[i] = lag.temp[c];
                },
            );
        }
        fill_vector_ghosts(&l, &bcs.0, rate);
        let rate = &rate[..];
        let light = scratch.tiny_mass;
        let NodeFields {
            mass, vel_new, acc, ..
        } = &mut *nodes;
        mass.par_chunks(node_dims[0])
            .zip(vel_new.par_chunks_mut(node_dims[0]))
            .zip(acc.par_chunks_mut(node_dims[0]))
            .enumerate()
            .with_min_len((MIN_LEN / node_dims[0]).max(1))
            .for_each(|(r, ((m, vn), a))| {
                mpmice_engine::cpu::wide(
                    #[inline(always)]
                    || {
                        let (j, k) = (r % node_dims[1], r / node_dims[1]);
                        for i in 0..m.len() {
                            if m[i] <= 0.0 {
                                continue;
                            }
                            let mut sum = DVec3::ZERO;
                            for_cells_of_node::<D>(grid, cell_dims, [i, j, k], |c| sum += rate[c]);
                            let dv = scale * sum;
                            // (× 1 exactly on every node but the light ones of linear shapes)
                            let dv = exchange_share::<N>(m[i], light) * dv;
                            vn[i] += dt * dv;
                            a[i] += dv;
                        }
                    },
                )
            });
        scratch.periodic.sync(vel_new);
        scratch.periodic.sync(acc);
        constrain_updated_velocity(grid, &scratch.constraints, &mut nodes, dt);
    }
}

/// Ghost cells of a solid's cell state: a copy of the adjacent interior cell (of the partner
/// across a periodic axis), with the normal velocity mirrored across a symmetry face and the
/// whole velocity across a wall.
pub fn fill_solid_ghosts(l: &Layout, bcs: &[FaceBc; 6], cf: &mut CellFields) {
    let CellFields {
        mass,
        vel,
        temp,
        sp_vol,
        ..
    } = cf;
    for d in 0..l.dim {
        for upper in [false, true] {
            let bc = &bcs[2 * d + usize::from(upper)];
            for_face(l, d, upper, |g, ic, _, pc| {
                let src = if *bc == FaceBc::Periodic { pc } else { ic };
                mass[g] = mass[src];
                temp[g] = temp[src];
                sp_vol[g] = sp_vol[src];
                vel[g] = mirrored(vel[src], bc, d);
            });
        }
    }
}

/// Ghost cells of a cell vector field (e.g. the solid's du/dt), by the rules of
/// [`fill_solid_ghosts`].
pub fn fill_vector_ghosts(l: &Layout, bcs: &[FaceBc; 6], a: &mut [DVec3]) {
    for d in 0..l.dim {
        for upper in [false, true] {
            let bc = &bcs[2 * d + usize::from(upper)];
            for_face(l, d, upper, |g, ic, _, pc| {
                let src = if *bc == FaceBc::Periodic { pc } else { ic };
                a[g] = mirrored(a[src], bc, d);
            });
        }
    }
}

/// A cell vector seen across face `bc` normal to axis `d`.
fn mirrored(mut v: DVec3, bc: &FaceBc, d: usize) -> DVec3 {
    match bc {
        FaceBc::Symmetry => v[d] = -v[d],
        FaceBc::Wall => v = -v,
        _ => {}
    }
    v
}

/// Step 1 (scenes with heat exchange): each solid's node temperature, mass-weighted from its
/// particles, T_i = Σ_p S_ip m_p T_p / m_i (one deterministic slab scatter on the binning the
/// P2G of this step made), then its cell temperature from the nodes as its velocity is:
/// T_c = (m_tiny T_c + Σ_i w_i m_i T_i)/M_c (the old cell value carries the m_tiny floor, so a
/// cell without solid keeps its temperature). Ghost cells by the domain BCs.
pub fn temperature_to_cells<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    cfg: Res<CouplingConfig>,
    bcs: Res<Boundaries>,
    mut q: Query<(
        &Particles,
        &MpmScratch,
        &NodeFields,
        &mut SolidHeat,
        &mut CellFields,
    )>,
) {
    let grid = &grid.0;
    let l = Layout::new(grid);
    let (corners, count) = corner_offsets::<D>(grid);
    let (w, tiny) = (&cfg.node_weight[..], cfg.tiny_mass);
    for (p, scratch, nodes, mut heat, mut cf) in &mut q {
        let SolidHeat {
            slab, node_temp, ..
        } = &mut *heat;
        let (mass, temp) = (&p.mass[..], &p.temp[..]);
        let slabs = &scratch.slabs;
        slabs.scatter::<D, N, 1, _>(
            slab,
            &scratch.geom,
            &p.x,
            |i| mass[i] * temp[i],
            |mt, s, _, e| e[0] += s * mt,
        );
        let ps = slabs.plane_size;
        let (nm, slab) = (&nodes.mass[..], &slab[..]);
        if scratch.periodic.is_empty() {
            node_temp
                .par_chunks_mut(ps)
                .enumerate()
                .with_min_len((MIN_LEN / ps).max(1))
                .for_each(|(k, row)| {
                    mpmice_engine::cpu::wide(
                        #[inline(always)]
                        || {
                            row.fill(0.0);
                            let m = &nm[k * ps..(k + 1) * ps];
                            slabs.sources(slab, k).for_each_node(|i, s| {
                                if m[i] > 0.0 {
                                    row[i] = s[0] / m[i];
                                }
                            });
                        },
                    )
                });
        } else {
            // the sums (m T)_i folded over the periodic images, then divided by the folded m_i
            node_temp
                .par_chunks_mut(ps)
                .enumerate()
                .with_min_len((MIN_LEN / ps).max(1))
                .for_each(|(k, row)| {
                    mpmice_engine::cpu::wide(
                        #[inline(always)]
                        || {
                            row.fill(0.0);
                            slabs.sources(slab, k).for_each_node(|i, s| row[i] = s[0]);
                        },
                    )
                });
            scratch.periodic.fold(node_temp);
            node_temp
                .par_iter_mut()
                .zip(nm.par_iter())
                .for_each(|(t, &m)| {
                    *t = if m > 0.0 { *t / m } else { 0.0 };
                });
        }
        let node_temp = &node_temp[..];
        let CellFields { mass, temp, .. } = &mut *cf;
        let rows = mass.par_chunks(l.row()).zip(temp.par_chunks_mut(l.row()));
        for_interior_rows(
            grid,
            rows,
            #[inline(always)]
            |(m, t), i, _, n0| {
                let mut mt = tiny * t[i];
                for &o in &corners[..count] {
                    let n = n0 + o;
                    mt += w[n] * nm[n] * node_temp[n];
                }
                t[i] = mt / m[i];
            },
        );
        fill_scalar_ghosts(&l, &bcs.0, temp);
    }
}

/// Step 10 (scenes with heat exchange), before [`exchange_to_nodes`]: the solid's cell
/// temperature rate of the exchange, dT/dt = (T^ME − T_L)/Δt (T_L: its step-1 value, which
/// the fused pass leaves unchanged for a solid; ghosts by the BCs), averaged onto each node with
/// the flat weights 1/2^D of du/dt, and the particles' part of step 13,
/// T_p += Δt Σ_i S_ip ⟨dT/dt⟩_i. It is done here, where the rate is known: the particles have
/// not moved since step 1, so S_ip is the one the particle update of step 13 uses, and no
/// nodal rate has to be kept until then.
pub fn heat_to_particles<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    bcs: Res<Boundaries>,
    mut q: Query<(
        &LagrangianCells,
        &CellFields,
        &mut SolidHeat,
        &mut Particles,
        &MpmScratch,
    )>,
) {
    let grid = &grid.0;
    let l = Layout::new(grid);
    let dt = clock.dt;
    if dt.is_nan() || dt <= 0.0 {
        return;
    }
    let inv_dt = 1.0 / dt;
    for (lag, cf, mut heat, mut p, scratch) in &mut q {
        let SolidHeat {
            cell_rate,
            node_rate,
            ..
        } = &mut *heat;
        let temp = &cf.temp[..];
        for_interior_rows(
            grid,
            cell_rate.par_chunks_mut(l.row()),
            #[inline(always)]
            |r, i, c, _| {
                r[i] = (lag.temp[c] - temp[c]) * inv_dt;
            },
        );
        fill_scalar_ghosts(&l, &bcs.0, cell_rate);
        cells_to_nodes::<D>(grid, cell_rate, node_rate);
        scratch.periodic.sync(node_rate);
        let Particles { x, temp, .. } = &mut *p;
        nodes_to_particles::<D, N>(&scratch.geom, x, node_rate, temp, |tp, rate| {
            *tp += dt * rate;
        });
    }
}

/// Ghost cells of a cell scalar field (a copy of the adjacent interior cell, of the partner
/// across a periodic axis).
pub fn fill_scalar_ghosts(l: &Layout, bcs: &[FaceBc; 6], a: &mut [f64]) {
    for d in 0..l.dim {
        for upper in [false, true] {
            let bc = &bcs[2 * d + usize::from(upper)];
            for_face(l, d, upper, |g, ic, _, pc| {
                a[g] = a[if *bc == FaceBc::Periodic { pc } else { ic }];
            });
        }
    }
}
