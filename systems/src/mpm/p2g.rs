//! Step 1, particles → grid (paper Eqs. 5–6): lumped nodal mass m_i = Σ_p S_ip m_p, momentum
//! Σ_p S_ip m_p v_p and nodal velocity v_i = (Σ_p S_ip m_p v_p)/m_i, then the velocity BCs.
//! Mass and momentum go in one fused scatter.

use super::{MpmScratch, apply_constraints};
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::{NodeFields, Particles};
use mpmice_engine::resources::GridRes;
use rayon::prelude::*;

/// The P2G system for `D` active axes and stencil width `N`.
pub fn particles_to_grid<const D: usize, const N: usize>(
    grid: Res<GridRes>,
    mut q: Query<(&Particles, &mut NodeFields, &mut MpmScratch)>,
) {
    for (p, mut nodes, mut scratch) in &mut q {
        let scratch = &mut *scratch;
        let geom = scratch.geom;
        if !scratch.slabs.keys_valid || scratch.slabs.keys.len() != p.len() {
            scratch.slabs.compute_keys::<D, N>(&p.x, &geom);
        }
        scratch.slabs.sort();
        scratch.slabs.keys_valid = false;
        let (mass, vel) = (&p.mass, &p.v);
        scratch.slabs.scatter::<D, N, 4, (f64, DVec3)>(
            &geom,
            &p.x,
            |i| (mass[i], mass[i] * vel[i]),
            |&(m, mv), w, _| [w * m, w * mv.x, w * mv.y, w * mv.z],
        );
        reduce_mass_and_velocity(&mut nodes, scratch);
        apply_constraints(&grid.0, &scratch.constraints, &mut nodes.vel);
    }
}

/// Sum the slab buffers into m_i and v_i, plane by plane, over the in-plane range the
/// particles reach; nodes that leave that range are zeroed once and skipped afterwards.
fn reduce_mass_and_velocity(nodes: &mut NodeFields, scratch: &mut MpmScratch) {
    let slabs = &scratch.slabs;
    let ps = slabs.plane_size;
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
        .zip(scratch.plane_range.par_iter_mut())
        .enumerate()
        .with_min_len(min_len)
        .for_each(|(k, (((((m, v), vn), a), f), range))| {
            let src = slabs.sources(k);
            let [lo, hi] = src.range.unwrap_or([0, 0]);
            if let Some([old_lo, old_hi]) = *range {
                // Zero what the old range covered outside the new one.
                for part in [old_lo..old_hi.min(lo).max(old_lo), hi.max(old_lo)..old_hi] {
                    if part.is_empty() {
                        continue;
                    }
                    m[part.clone()].fill(0.0);
                    v[part.clone()].fill(DVec3::ZERO);
                    vn[part.clone()].fill(DVec3::ZERO);
                    a[part.clone()].fill(DVec3::ZERO);
                    f[part].fill(DVec3::ZERO);
                }
            }
            *range = src.range;
            let (m, v) = (&mut m[lo..hi], &mut v[lo..hi]);
            src.for_each_node(|i, s| {
                m[i - lo] = s[0];
                v[i - lo] = if s[0] > 0.0 {
                    DVec3::new(s[1], s[2], s[3]) / s[0]
                } else {
                    DVec3::ZERO
                };
            });
        });
}
