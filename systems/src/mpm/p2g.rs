//! Step 1, particles → grid (paper Eqs. 5–6): lumped nodal mass m_i = Σ_p S_ip m_p, momentum
//! Σ_p S_ip m_p v_p and nodal velocity v_i = (Σ_p S_ip m_p v_p)/m_i, then the velocity BCs.
//! Mass and momentum go in one fused scatter.
//!
//! In a scene without fluids (`ForcePath::Fused`, see the `mpm` module doc) the same scatter
//! also carries the internal force f_int,i = −Σ_p V_p σ_p^n ∇S_ip (Eq. 7), and the node pass
//! that forms v_i goes on to a_i and v*_i = v_i + Δt a_i (Eq. 8), as step 8 does otherwise.
//!
//! On a grid with periodic axes the node pass stores the sums m_i, (m v)_i (and f_int,i),
//! folds them over the periodic images (`mpm::periodic`) and only then divides.

use super::forces::{constrain_updated_velocity, node_acceleration};
use super::shape::{lanes, mat_vec, scaled_block};
use super::slabs::PlaneSources;
use super::{MpmScratch, apply_constraints};
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{NodeFields, Particles};
use mpmice_engine::resources::{GridRes, Physics, SimClock};
use rayon::prelude::*;

/// The P2G system for `D` active axes and stencil width `N` (mass and momentum).
pub fn particles_to_grid<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    mut q: Query<(&Particles, &mut NodeFields, &mut MpmScratch)>,
) {
    for (p, mut nodes, mut scratch) in &mut q {
        let scratch = &mut *scratch;
        bin_particles::<D, N>(p, scratch);
        let (mass, vel) = (&p.mass, &p.v);
        scratch.slabs.scatter::<D, N, 4, _>(
            &mut scratch.split_buffers,
            &scratch.geom,
            &p.x,
            |i| (mass[i], momentum::<D>(mass[i], vel[i])),
            |(m, mv), w, _, e| {
                e[0] += w * m;
                for d in 0..D {
                    e[1 + d] += w * mv[d];
                }
            },
        );
        if scratch.periodic.is_empty() {
            split_nodes::<D, false>(&mut nodes, scratch);
        } else {
            split_nodes::<D, true>(&mut nodes, scratch);
            fold_periodic(&mut nodes, scratch, false);
            periodic_velocity::<D>(&mut nodes);
        }
        apply_constraints(&grid.0, &scratch.constraints, &mut nodes.vel);
    }
}

/// The split path's node pass: m_i and v_i (with `RAW`, a periodic grid's (m v)_i, divided
/// after the fold) on every plane the slab buffers reach.
fn split_nodes<const D: usize, const RAW: bool>(nodes: &mut NodeFields, scratch: &mut MpmScratch) {
    let slabs = &scratch.slabs;
    let buffers = &scratch.split_buffers;
    for_each_plane(
        nodes,
        &mut scratch.plane_range,
        slabs.plane_size,
        #[inline(always)]
        |k, n| {
            let src = slabs.sources(buffers, k);
            let [lo, hi] = src.range.unwrap_or([0, 0]);
            let (m, v) = (&mut n.m[lo..hi], &mut n.v[lo..hi]);
            src.for_each_node(
                #[inline(always)]
                |i, s| {
                    m[i - lo] = s[0];
                    v[i - lo] = if RAW {
                        lanes::<D>(&s[1..])
                    } else {
                        velocity::<D, 4>(&s)
                    };
                },
            );
            src.range
        },
    );
}

/// Periodic grids: fold the node sums m_i, (m v)_i (stored in `vel`) and, with `force`,
/// f_int,i over the periodic images ([`super::periodic`]); every plane's range becomes the
/// whole plane (the images lie outside the scatter's ranges), so the next P2G clears it.
fn fold_periodic(nodes: &mut NodeFields, scratch: &mut MpmScratch, force: bool) {
    let per = &scratch.periodic;
    per.fold(&mut nodes.mass);
    per.fold(&mut nodes.vel);
    if force {
        per.fold(&mut nodes.f_int);
    }
    let ps = scratch.slabs.plane_size;
    scratch
        .plane_range
        .iter_mut()
        .for_each(|r| *r = Some([0, ps]));
}

/// v_i = (m v)_i / m_i on every node (zero where m_i = 0), after the fold.
fn periodic_velocity<const D: usize>(nodes: &mut NodeFields) {
    let NodeFields { mass, vel, .. } = nodes;
    vel.par_iter_mut()
        .zip(mass.par_iter())
        .with_min_len(mpmice_engine::par::MIN_LEN)
        .for_each(|(v, &m)| *v = momentum_to_velocity::<D>(m, *v));
}

/// (m v)/m on the first `D` lanes (zero if m = 0), as [`velocity`] forms it from a slab sum.
#[inline(always)]
fn momentum_to_velocity<const D: usize>(m: f64, mv: DVec3) -> DVec3 {
    let mut v = DVec3::ZERO;
    if m > 0.0 {
        for d in 0..D {
            v[d] = mv[d] / m;
        }
    }
    v
}

/// The P2G system of scenes without fluids: mass, momentum and internal force in one scatter,
/// then v_i, a_i and v*_i in one node pass (Eqs. 5–8), then the velocity BCs on v and v*.
pub fn particles_to_grid_with_forces<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    physics: Res<Physics>,
    mut q: Query<(&Particles, &mut NodeFields, &mut MpmScratch)>,
) {
    let ctx = FusedCtx {
        grid: &grid.0,
        dt: clock.dt,
        gravity: physics.gravity,
        damping: physics.damping,
    };
    for (p, mut nodes, mut scratch) in &mut q {
        // The slab buffers hold 1 + 2D values per node (m, m v, f_int), see `fused_width`.
        match D {
            1 => fused::<D, N, 3>(p, &mut nodes, &mut scratch, &ctx),
            2 => fused::<D, N, 5>(p, &mut nodes, &mut scratch, &ctx),
            _ => fused::<D, N, 8>(p, &mut nodes, &mut scratch, &ctx),
        }
    }
}

/// Values per node of the fused path's slab buffers for `dim` active axes: mass, `dim`
/// momentum and `dim` force components (3D pads to 8).
pub fn fused_width(dim: usize) -> usize {
    match dim {
        1 => 3,
        2 => 5,
        _ => 8,
    }
}

/// What the fused P2G needs besides the particles and nodes.
struct FusedCtx<'a> {
    grid: &'a mpmice_engine::grid::Grid,
    dt: f64,
    gravity: DVec3,
    damping: f64,
}

/// One material's fused P2G with slab buffers of `W` = [`fused_width`]`(D)` values per node:
/// `[m, (m v)_0..D, f_0..D]`.
fn fused<const D: usize, const N: usize, const W: usize>(
    p: &Particles,
    nodes: &mut NodeFields,
    scratch: &mut MpmScratch,
    ctx: &FusedCtx,
) {
    debug_assert_eq!(W, fused_width(D));
    bin_particles::<D, N>(p, scratch);
    let (mass, vel, vol, stress) = (&p.mass, &p.v, &p.vol, &p.stress);
    let (buffers, _) = scratch.fused_buffers.as_chunks_mut::<W>();
    scratch.slabs.scatter::<D, N, W, _>(
        buffers,
        &scratch.geom,
        &p.x,
        |i| {
            let vs = scaled_block::<D>(&stress[i], 0.0, -vol[i]);
            (mass[i], momentum::<D>(mass[i], vel[i]), vs)
        },
        |(m, mv, vs), w, grad, e| {
            let f = mat_vec::<D>(vs, grad);
            e[0] += w * m;
            for d in 0..D {
                e[1 + d] += w * mv[d];
                e[1 + D + d] += f[d];
            }
        },
    );
    let buffers: &[[f64; W]] = buffers;
    let tiny = scratch.tiny_mass;
    let (dt, gravity, damping) = (ctx.dt, ctx.gravity, ctx.damping);
    if scratch.periodic.is_empty() {
        let slabs = &scratch.slabs;
        for_each_plane(
            nodes,
            &mut scratch.plane_range,
            slabs.plane_size,
            #[inline(always)]
            |k, n| {
                let src: PlaneSources<'_, W> = slabs.sources(buffers, k);
                src.for_each_node(
                    #[inline(always)]
                    |i, s| {
                        let (mi, vi) = (s[0], velocity::<D, W>(&s));
                        let fi = lanes::<D>(&s[1 + D..]);
                        let ai = node_acceleration::<D, N>(mi, vi, fi, tiny, gravity, damping);
                        n.m[i] = mi;
                        n.v[i] = vi;
                        n.f[i] = fi;
                        n.a[i] = ai;
                        n.vn[i] = vi + dt * ai;
                    },
                );
                src.range
            },
        );
    } else {
        // the sums m, m v, f first; v, a and v* once the periodic images are folded
        let slabs = &scratch.slabs;
        for_each_plane(
            nodes,
            &mut scratch.plane_range,
            slabs.plane_size,
            #[inline(always)]
            |k, n| {
                let src: PlaneSources<'_, W> = slabs.sources(buffers, k);
                src.for_each_node(
                    #[inline(always)]
                    |i, s| {
                        n.m[i] = s[0];
                        n.v[i] = lanes::<D>(&s[1..]);
                        n.f[i] = lanes::<D>(&s[1 + D..]);
                    },
                );
                src.range
            },
        );
        fold_periodic(nodes, scratch, true);
        periodic_velocity::<D>(nodes);
        super::forces::periodic_acceleration::<D, N>(nodes, tiny, gravity, damping, dt);
    }
    apply_constraints(ctx.grid, &scratch.constraints, &mut nodes.vel);
    constrain_updated_velocity(ctx.grid, &scratch.constraints, nodes, dt);
}

/// Bin the particles into slabs (keys from step 13, or recomputed if the positions changed
/// elsewhere).
fn bin_particles<const D: usize, const N: usize>(p: &Particles, scratch: &mut MpmScratch) {
    if !scratch.slabs.keys_valid || scratch.slabs.keys.len() != p.len() {
        scratch.slabs.compute_keys::<D, N>(&p.x, &scratch.geom);
    }
    scratch.slabs.sort();
    scratch.slabs.keys_valid = false;
}

/// The first `D` lanes of m_p v_p (the others are 0: see the `mpm` module doc).
#[inline(always)]
fn momentum<const D: usize>(m: f64, v: DVec3) -> [f64; 3] {
    let mut mv = [0.0; 3];
    for d in 0..D {
        mv[d] = m * v[d];
    }
    mv
}

/// v_i = (m v)_i / m_i from a slab sum `[m, (m v)_x, (m v)_y, (m v)_z, …]` (zero if empty), on
/// the first `D` lanes (the others 0).
#[inline(always)]
fn velocity<const D: usize, const W: usize>(s: &[f64; W]) -> DVec3 {
    let mut v = DVec3::ZERO;
    if s[0] > 0.0 {
        for d in 0..D {
            v[d] = s[1 + d] / s[0];
        }
    }
    v
}

/// One node plane of the node fields.
struct PlaneMut<'a> {
    m: &'a mut [f64],
    v: &'a mut [DVec3],
    vn: &'a mut [DVec3],
    a: &'a mut [DVec3],
    f: &'a mut [DVec3],
}

/// Run `fill(k, plane)` on every node plane k in parallel; `fill` writes the in-plane range
/// its particles reach and returns it. Then the nodes the previous range covered and the new
/// one does not are zeroed, so nodes outside the range are zero and later passes skip them.
fn for_each_plane(
    nodes: &mut NodeFields,
    plane_range: &mut [Option<[usize; 2]>],
    ps: usize,
    fill: impl Fn(usize, &mut PlaneMut) -> Option<[usize; 2]> + Sync,
) {
    let NodeFields {
        mass,
        vel,
        vel_new,
        acc,
        f_int,
        ..
    } = nodes;
    let min_len = (mpmice_engine::par::MIN_LEN / ps).max(1);
    mass.par_chunks_mut(ps)
        .zip(vel.par_chunks_mut(ps))
        .zip(vel_new.par_chunks_mut(ps))
        .zip(acc.par_chunks_mut(ps))
        .zip(f_int.par_chunks_mut(ps))
        .zip(plane_range.par_iter_mut())
        .enumerate()
        .with_min_len(min_len)
        .for_each(|(k, (((((m, v), vn), a), f), range))| {
            let mut plane = PlaneMut { m, v, vn, a, f };
            let new = mpmice_engine::cpu::wide(
                #[inline(always)]
                || fill(k, &mut plane),
            );
            let [lo, hi] = new.unwrap_or([0, 0]);
            if let Some([old_lo, old_hi]) = *range {
                for part in [old_lo..old_hi.min(lo).max(old_lo), hi.max(old_lo)..old_hi] {
                    if part.is_empty() {
                        continue;
                    }
                    plane.m[part.clone()].fill(0.0);
                    plane.v[part.clone()].fill(DVec3::ZERO);
                    plane.vn[part.clone()].fill(DVec3::ZERO);
                    plane.a[part.clone()].fill(DVec3::ZERO);
                    plane.f[part].fill(DVec3::ZERO);
                }
            }
            *range = new;
        });
}
