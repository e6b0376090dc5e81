//! Step 13, grid → particles (paper Eqs. 9–10), in one fused gather per particle:
//! v_p ← v_p + Δt Σ_i S_ip a_i (FLIP), x_p ← x_p + Δt Σ_i S_ip v*_i,
//! L_p = Σ_i v*_i ⊗ ∇S_ip, F_p ← (I + Δt L_p) F_p, V_p = V_p⁰ det F_p.
//!
//! The same pass bins the moved particle for the next step's scatter and checks its health
//! (finite x and v, J > 0, inside the grid); the first offending particle (lowest index, so the
//! report is deterministic) is recorded in `RunStatus`.

use super::shape::{ShapeGeom, Stencil};
use super::{MpmScratch, slabs::Slabs};
use bevy_ecs::prelude::*;
use glam::{DMat3, DVec3};
use mpmice_engine::components::{Material, NodeFields, Particles};
use mpmice_engine::resources::{RunStatus, SimClock};
use rayon::prelude::*;

/// Particles per parallel work item.
const CHUNK: usize = 1024;

/// Why a particle failed the health check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sick {
    NonFinite,
    Inverted,
    LeftGrid,
}

/// The G2P system for `D` active axes and stencil width `N`.
pub fn advect_particles<const D: usize, const N: usize>(
    clock: Res<SimClock>,
    mut status: ResMut<RunStatus>,
    mut q: Query<(&Material, &mut Particles, &NodeFields, &mut MpmScratch)>,
) {
    let dt = clock.dt;
    for (mat, mut p, nodes, mut scratch) in &mut q {
        let scratch = &mut *scratch;
        let p = &mut *p;
        let geom = scratch.geom;
        let bounds = scratch.bounds;
        let slabs = &mut scratch.slabs;
        if slabs.keys.len() != p.len() {
            slabs.keys.resize(p.len(), 0);
        }
        let ctx = Ctx {
            geom: &geom,
            nodes,
            bounds,
            dt,
        };
        let sick = if p.vel_grad.len() == p.len() {
            update::<D, N, true>(p, slabs, &ctx)
        } else {
            update::<D, N, false>(p, slabs, &ctx)
        };
        slabs.keys_valid = true;
        if let Some((i, why)) = sick {
            let (x, v, j) = (p.x[i], p.v[i], p.def_grad[i].determinant());
            let what = match why {
                Sick::NonFinite => "non-finite position or velocity",
                Sick::Inverted => "J = det F ≤ 0",
                Sick::LeftGrid => "left the grid",
            };
            status.fail(
                &clock,
                "13 advect solids",
                format!(
                    "material `{}` particle {} (id {}): {what}: x = {x}, v = {v}, J = {j:e}",
                    mat.name, i, p.id[i]
                ),
            );
        }
    }
}

struct Ctx<'a> {
    geom: &'a ShapeGeom,
    nodes: &'a NodeFields,
    bounds: [DVec3; 2],
    dt: f64,
}

fn update<const D: usize, const N: usize, const STORE_L: bool>(
    p: &mut Particles,
    slabs: &mut Slabs,
    ctx: &Ctx,
) -> Option<(usize, Sick)> {
    let keyer = slabs.keyer();
    let Particles {
        x,
        v,
        def_grad,
        vol,
        vol0,
        vel_grad,
        ..
    } = p;
    let chunks = x
        .par_chunks_mut(CHUNK)
        .zip(v.par_chunks_mut(CHUNK))
        .zip(def_grad.par_chunks_mut(CHUNK))
        .zip(vol.par_chunks_mut(CHUNK))
        .zip(vol0.par_chunks(CHUNK))
        .zip(slabs.keys.par_chunks_mut(CHUNK));
    let first_of = |a: Option<(usize, Sick)>, b: Option<(usize, Sick)>| match (a, b) {
        (Some(a), Some(b)) => Some(if a.0 <= b.0 { a } else { b }),
        (a, None) => a,
        (None, b) => b,
    };
    if STORE_L {
        chunks
            .zip(vel_grad.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((((((x, v), f), vol), vol0), keys), l))| {
                gather_chunk::<D, N>(
                    c,
                    ChunkMut {
                        x,
                        v,
                        f,
                        vol,
                        vol0,
                        keys,
                        l: Some(l),
                    },
                    ctx,
                    &keyer,
                )
            })
            .reduce(|| None, first_of)
    } else {
        chunks
            .enumerate()
            .map(|(c, (((((x, v), f), vol), vol0), keys))| {
                gather_chunk::<D, N>(
                    c,
                    ChunkMut {
                        x,
                        v,
                        f,
                        vol,
                        vol0,
                        keys,
                        l: None,
                    },
                    ctx,
                    &keyer,
                )
            })
            .reduce(|| None, first_of)
    }
}

struct ChunkMut<'a> {
    x: &'a mut [DVec3],
    v: &'a mut [DVec3],
    f: &'a mut [DMat3],
    vol: &'a mut [f64],
    vol0: &'a [f64],
    keys: &'a mut [u64],
    l: Option<&'a mut [DMat3]>,
}

#[inline(always)]
fn gather_chunk<const D: usize, const N: usize>(
    c: usize,
    ch: ChunkMut,
    ctx: &Ctx,
    keyer: &super::slabs::Keyer,
) -> Option<(usize, Sick)> {
    let ChunkMut {
        x,
        v,
        f,
        vol,
        vol0,
        keys,
        mut l,
    } = ch;
    let s = ctx.geom.strides;
    let (acc, vel_new) = (&ctx.nodes.acc, &ctx.nodes.vel_new);
    let mut first = None;
    let rows = x
        .iter_mut()
        .zip(v.iter_mut())
        .zip(f.iter_mut())
        .zip(vol.iter_mut())
        .zip(vol0.iter().zip(keys.iter_mut()));
    for (k, ((((xp, vp), fp), volp), (vol0p, keyp))) in rows.enumerate() {
        let st = Stencil::<N>::new::<D>(*xp, ctx.geom);
        let origin = st.base[0] * s[0] + st.base[1] * s[1] + st.base[2] * s[2];
        let (mut a_p, mut v_p) = (DVec3::ZERO, DVec3::ZERO);
        let mut cols = [DVec3::ZERO; 3];
        let (wx, dwx) = (&st.w[0], &st.dw[0]);
        let (ny, nz) = Stencil::<N>::rows::<D>();
        for c in 0..nz {
            for b in 0..ny {
                let (row, wyz, gy, gz) = st.row::<D>(s, b, c);
                let start = origin + row;
                let accs: &[DVec3; N] = acc[start..start + N].try_into().expect("row of N nodes");
                let vels: &[DVec3; N] = vel_new[start..start + N]
                    .try_into()
                    .expect("row of N nodes");
                for a in 0..N {
                    let w = wx[a] * wyz;
                    let vn = vels[a];
                    a_p += w * accs[a];
                    v_p += w * vn;
                    let grad = [dwx[a] * wyz, wx[a] * gy, wx[a] * gz];
                    for (d, col) in cols.iter_mut().enumerate().take(D) {
                        *col += vn * grad[d];
                    }
                }
            }
        }
        let lv = DMat3::from_cols(cols[0], cols[1], cols[2]);
        let dt = ctx.dt;
        *vp += dt * a_p;
        *xp += dt * v_p;
        // F ← (I + Δt L) F, using that only the first D columns of L are non-zero:
        // column j of L F is Σ_{d<D} L_col_d · F_dj.
        let fo = *fp;
        let step = |c: DVec3| {
            let mut r = c;
            for (d, col) in cols.iter().enumerate().take(D) {
                r += *col * (dt * c[d]);
            }
            r
        };
        *fp = DMat3::from_cols(step(fo.x_axis), step(fo.y_axis), step(fo.z_axis));
        let j = fp.determinant();
        *volp = *vol0p * j;
        if let Some(l) = l.as_deref_mut() {
            l[k] = lv;
        }
        let xk = *xp;
        *keyp = keyer.key_of::<D, N>(xk, ctx.geom);
        let inside = (0..D).all(|d| xk[d] >= ctx.bounds[0][d] && xk[d] < ctx.bounds[1][d]);
        let healthy = xk.is_finite() & vp.is_finite() & (j > 0.0) & j.is_finite() & inside;
        if !healthy && first.is_none() {
            let why = if !(xk.is_finite() && vp.is_finite()) {
                Sick::NonFinite
            } else if !(j > 0.0 && j.is_finite()) {
                Sick::Inverted
            } else {
                Sick::LeftGrid
            };
            first = Some((c * CHUNK + k, why));
        }
    }
    first
}
