//! Rank faces of a distributed run (issue #11): the ghost cells across a block face that
//! another rank owns hold that rank's cells, copied at the points of the step where a later
//! system reads them. ICE stencils are axis-aligned, so every exchange is face-neighbour only;
//! the axes are exchanged one after the other over the full extent of the other axes (ghosts
//! included), which also fills the edge and corner ghosts with the 1-rank values.
//!
//! The exchange points (design note table 1.2; each system is scheduled only on several ranks):
//! * E1 after step 12, [`exchange_state`]: M, u, T, v of every fluid (step 2 then evaluates
//!   every ghost cell itself, pointwise, so ρ, θ, c, κ and p_eq need no exchange);
//! * E2 after step 5, [`exchange_pressure`]: P and ΔP (step 8's face pressure, the next
//!   step's Newton guess);
//! * E3 in step 12, [`exchange_lagrangian`]: the Lagrangian state M_L, u_L, T_L, v_L the
//!   donor-cell fluxes read;
//! * E4 in step 12, [`exchange_donors`]: what a donor ghost cell needs beyond its state, which
//!   only its owner can form: a single fluid's half-step density factor of the cell (from the
//!   face velocities of its own faces) and, at second order, the cell's limited slope along the
//!   face normal (from the cell beyond it).

use super::advect;
use super::fields::{LagrangianCells, Layout};
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{CellFields, SharedCells};
use mpmice_engine::dist::{Rank, Tag};
use mpmice_engine::resources::GridRes;

/// Tags of the exchange points (one per point and direction: `2·point + upper`).
pub mod tags {
    use mpmice_engine::dist::Tag;
    /// Set-up: every cell field of the initial state.
    pub const INITIAL: Tag = 0;
    /// E1: the state after step 12.
    pub const STATE: Tag = 1;
    /// E2: the pressure after step 5.
    pub const PRESSURE: Tag = 2;
    /// E3: the Lagrangian state.
    pub const LAGRANGIAN: Tag = 3;
    /// E4, first round: density factors.
    pub const FACTORS: Tag = 4;
    /// E4, second round: donor slopes.
    pub const SLOPES: Tag = 5;
}

/// Flat indices of the cells with index `s` along axis `d`, over the full storage extent of
/// the other axes (x fastest).
pub fn layer(l: &Layout, d: usize, s: usize) -> impl Iterator<Item = usize> + '_ {
    let (a, b) = match d {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let (na, nb) = (l.dims[a], l.dims[b]);
    (0..nb).flat_map(move |y| {
        (0..na).map(move |x| x * l.stride[a] + y * l.stride[b] + s * l.stride[d])
    })
}

/// A column of cell values with `lanes` f64 per cell.
pub struct Column<'a> {
    /// The values, `lanes` per cell.
    pub data: &'a mut [f64],
    /// f64 per cell.
    pub lanes: usize,
}

impl<'a> Column<'a> {
    /// One f64 per cell.
    pub fn scalar(data: &'a mut [f64]) -> Self {
        Self { data, lanes: 1 }
    }
    /// A vector per cell.
    pub fn vector(data: &'a mut [DVec3]) -> Self {
        Self {
            data: bytemuck::cast_slice_mut(data),
            lanes: 3,
        }
    }
}

/// Fill the rank-face ghost layers of `cols` from the neighbours, axis by axis: along each
/// axis, send the last interior layer up and receive the lower ghost layer from below, then
/// the first interior layer down and the upper ghost layer from above (as `MPI_Sendrecv`
/// shifts, which cannot deadlock, a periodic ring of ranks included).
pub fn exchange(rank: &Rank, l: &Layout, tag: Tag, cols: &mut [Column]) {
    for d in 0..l.dim {
        exchange_axis(rank, l, d, tag, cols);
    }
}

/// [`exchange`] along axis `d` only.
pub fn exchange_axis(rank: &Rank, l: &Layout, d: usize, tag: Tag, cols: &mut [Column]) {
    let (down, up) = (rank.neighbors[2 * d], rank.neighbors[2 * d + 1]);
    if down.is_none() && up.is_none() {
        return;
    }
    let n = l.n[d];
    let mut buf = Vec::new();
    // (layer sent, neighbour it goes to, layer received, neighbour it comes from, direction)
    for (send, to, recv, from, dir) in [(n, up, 0, down, 0), (1, down, n + 1, up, 1)] {
        buf.clear();
        if to.is_some() {
            for col in cols.iter() {
                for c in layer(l, d, send) {
                    let v = &col.data[c * col.lanes..(c + 1) * col.lanes];
                    buf.extend(v.iter().flat_map(|x| x.to_le_bytes()));
                }
            }
            rank.traffic.sent(buf.len());
        }
        let got = rank.comm.sendrecv(to, &buf, from, 2 * tag + dir);
        if from.is_some() {
            unpack(l, d, recv, cols, &got);
        }
    }
}

/// Write the received layer `s` along `d` of every column (a short message leaves NaN, which
/// the health checks then name).
fn unpack(l: &Layout, d: usize, s: usize, cols: &mut [Column], got: &[u8]) {
    let mut words = got
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")));
    for col in cols.iter_mut() {
        for c in layer(l, d, s) {
            for x in &mut col.data[c * col.lanes..(c + 1) * col.lanes] {
                *x = words.next().unwrap_or(f64::NAN);
            }
        }
    }
}

/// The state columns M, u, T, v of one material's cell fields.
fn state_columns(cf: &mut CellFields) -> [Column<'_>; 4] {
    let CellFields {
        mass,
        vel,
        temp,
        sp_vol,
        ..
    } = cf;
    [
        Column::scalar(mass),
        Column::vector(vel),
        Column::scalar(temp),
        Column::scalar(sp_vol),
    ]
}

/// Set-up: every cell-field column of every material and the shared pressures, so that the
/// first step starts from the 1-rank ghost values.
pub fn exchange_initial(world: &mut World) {
    let Some(rank) = world.get_resource::<Rank>().cloned() else {
        return;
    };
    let l = Layout::new(&world.resource::<GridRes>().0);
    let mut q = world.query::<(&mpmice_engine::components::Material, &mut CellFields)>();
    let mut mats: Vec<_> = q.iter_mut(world).collect();
    mats.sort_by_key(|(m, _)| m.index);
    for (_, cf) in mats.iter_mut() {
        let cf: &mut CellFields = cf;
        let CellFields {
            mass,
            vel,
            temp,
            sp_vol,
            vol_frac,
            rho_micro,
            sound_speed,
            kappa,
        } = cf;
        exchange(
            &rank,
            &l,
            tags::INITIAL,
            &mut [
                Column::scalar(mass),
                Column::vector(vel),
                Column::scalar(temp),
                Column::scalar(sp_vol),
                Column::scalar(vol_frac),
                Column::scalar(rho_micro),
                Column::scalar(sound_speed),
                Column::scalar(kappa),
            ],
        );
    }
    if let Some(mut shared) = world.get_resource_mut::<SharedCells>() {
        let SharedCells {
            press_eq,
            press,
            del_press,
            ..
        } = &mut *shared;
        exchange(
            &rank,
            &l,
            tags::INITIAL,
            &mut [
                Column::scalar(press_eq),
                Column::scalar(press),
                Column::scalar(del_press),
            ],
        );
    }
}

/// The fluids in material order (every rank exchanges them in the same order).
fn in_material_order<'a, T>(
    items: impl Iterator<Item = (&'a mpmice_engine::components::Material, T)>,
) -> Vec<T> {
    let mut v: Vec<_> = items.collect();
    v.sort_by_key(|(m, _)| m.index);
    v.into_iter().map(|(_, t)| t).collect()
}

/// E1: the state of every fluid after step 12 (without marking the fields changed: the next
/// time step may reuse the row speeds step 12 formed of these very values).
pub fn exchange_state(
    rank: Res<Rank>,
    grid: Res<GridRes>,
    mut q: Query<
        (&mpmice_engine::components::Material, &mut CellFields),
        With<crate::eos::FluidEos>,
    >,
) {
    let l = Layout::new(&grid.0);
    for mut cf in in_material_order(q.iter_mut()) {
        exchange(
            &rank,
            &l,
            tags::STATE,
            &mut state_columns(cf.bypass_change_detection()),
        );
    }
}

/// E2: P and ΔP after step 5.
pub fn exchange_pressure(rank: Res<Rank>, grid: Res<GridRes>, mut shared: ResMut<SharedCells>) {
    let l = Layout::new(&grid.0);
    let SharedCells {
        press, del_press, ..
    } = &mut *shared;
    exchange(
        &rank,
        &l,
        tags::PRESSURE,
        &mut [Column::scalar(press), Column::scalar(del_press)],
    );
}

/// E3: the Lagrangian state of every fluid, after its physical ghosts are filled.
pub fn exchange_lagrangian(
    rank: Res<Rank>,
    grid: Res<GridRes>,
    mut q: Query<(&mpmice_engine::components::Material, &mut LagrangianCells)>,
) {
    let l = Layout::new(&grid.0);
    for mut lag in in_material_order(q.iter_mut()) {
        let LagrangianCells {
            mass,
            vel,
            temp,
            sp_vol,
        } = &mut *lag;
        exchange(
            &rank,
            &l,
            tags::LAGRANGIAN,
            &mut [
                Column::scalar(mass),
                Column::vector(vel),
                Column::scalar(temp),
                Column::scalar(sp_vol),
            ],
        );
    }
}

/// What the donor cells across the rank faces need of their owner (E4), per face slot
/// (x−, x+, y−, y+, z−, z+), indexed by the ghost cell's flat storage index: the half-step
/// density factor of a single fluid (1 where none applies) and the limited slope along the
/// face normal of the packed quantities (second order).
#[derive(Component, Default)]
pub struct RankFaceDonors {
    /// Density factor per storage cell (ghost cells of rank faces only are read).
    pub factor: Vec<f64>,
    /// Slope along each axis per storage cell (ghosts of the rank faces normal to the axis
    /// only are read).
    pub slope: [Vec<[f64; super::fields::NQ]>; 3],
    /// Which faces are rank faces.
    pub rank_face: [bool; 6],
}

/// E4: the density factors of the boundary layers (round 1), then, at second order, the
/// slopes of the boundary cells that need the neighbour's factors (round 2).
pub fn exchange_donors(
    rank: Res<Rank>,
    grid: Res<GridRes>,
    clock: Res<mpmice_engine::resources::SimClock>,
    cfg: Res<super::fields::IceConfig>,
    mut q: Query<(
        &mpmice_engine::components::Material,
        &super::fields::FaceVelocity,
        &LagrangianCells,
        &mut RankFaceDonors,
    )>,
) {
    let l = Layout::new(&grid.0);
    let courant = [0, 1, 2].map(|d| clock.dt / l.dx[d]);
    let single = cfg.n_mat == 1;
    let second = cfg.order == 2;
    for (fv, lag, mut donors) in
        in_material_order(q.iter_mut().map(|(m, f, lg, d)| (m, (f, lg, d))))
    {
        let donors = &mut *donors;
        let n = l.len();
        if donors.factor.len() != n {
            donors.factor = vec![1.0; n];
            donors.slope = std::array::from_fn(|d| {
                if d < l.dim {
                    vec![[0.0; super::fields::NQ]; n]
                } else {
                    Vec::new()
                }
            });
        }
        donors.rank_face = std::array::from_fn(|s| rank.neighbors[s].is_some());
        if single {
            // each rank's own boundary cells, then the neighbours' into the ghosts
            for d in 0..l.dim {
                for s in [1, l.n[d]] {
                    for c in layer(&l, d, s) {
                        donors.factor[c] = advect::density_factor(&l, &fv.vel, courant, c);
                    }
                }
            }
            exchange(
                &rank,
                &l,
                tags::FACTORS,
                &mut [Column::scalar(&mut donors.factor)],
            );
            // across a periodic wrap the ghost is a boundary ghost on one rank, whose donor
            // mass the flux pass does not scale: keep the 1-rank value 1 there
            let block = rank.decomposition.block(rank.comm.rank());
            for d in 0..l.dim {
                for (upper, ghost) in [(false, 0), (true, l.n[d] + 1)] {
                    let at_domain_face = if upper {
                        block.hi[d] == block.global[d]
                    } else {
                        block.lo[d] == 0
                    };
                    if at_domain_face && donors.rank_face[2 * d + usize::from(upper)] {
                        for c in layer(&l, d, ghost) {
                            donors.factor[c] = 1.0;
                        }
                    }
                }
            }
        }
        if second {
            for d in 0..l.dim {
                if rank.neighbors[2 * d].is_none() && rank.neighbors[2 * d + 1].is_none() {
                    continue;
                }
                for s in [1, l.n[d]] {
                    for c in layer(&l, d, s) {
                        donors.slope[d][c] = advect::packed_slope(
                            &l,
                            lag,
                            &fv.vel,
                            courant,
                            &donors.factor,
                            single,
                            d,
                            c,
                        );
                    }
                }
                let slope: &mut [f64] = bytemuck::cast_slice_mut(&mut donors.slope[d]);
                exchange_axis(
                    &rank,
                    &l,
                    d,
                    tags::SLOPES,
                    &mut [Column {
                        data: slope,
                        lanes: super::fields::NQ,
                    }],
                );
            }
        }
    }
}
