//! Step 13, grid → particles (paper Eqs. 9–10), in one fused gather per particle:
//! v_p ← v_p + Δt Σ_i S_ip a_i (FLIP), x_p ← x_p + Δt Σ_i S_ip v*_i,
//! L_p = Σ_i v*_i ⊗ ∇S_ip, F_p ← (I + Δt L_p) F_p, V_p = V_p⁰ det F_p.
//!
//! For a pointwise model ([`PointwiseStress`]) the same pass also evaluates σ_p^{n+1}
//! from F_p^{n+1} (update stress last); other models update σ in their own system after it.
//!
//! The same pass bins the moved particle for the next step's scatter and checks its health
//! (finite x and v, J > 0, inside the grid); the first offending particle (lowest index, so the
//! report is deterministic) is recorded in `RunStatus`.

use super::shape::{ShapeGeom, Stencil};
use super::{MpmScratch, MpmStencil, StressInParticleUpdate, slabs::Slabs};
use crate::pointwise_stress::{PointState, PointwiseStress};
use bevy_ecs::prelude::*;
use glam::{DMat3, DVec3};
use mpmice_engine::components::{Material, NodeFields, Particles};
use mpmice_engine::resources::{RunStatus, SimClock};
use mpmice_engine::schedule::{Part, SimBuilder, Step};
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

/// The G2P system for `D` active axes and stencil width `N`, for the materials whose model
/// updates the stress in a system of its own after this one.
pub fn advect_particles<const D: usize, const N: usize>(
    clock: Res<SimClock>,
    mut status: ResMut<RunStatus>,
    mut q: Query<
        (&Material, &mut Particles, &NodeFields, &mut MpmScratch),
        Without<StressInParticleUpdate>,
    >,
) {
    for (mat, mut p, nodes, mut scratch) in &mut q {
        advect::<D, N, _>(
            &clock,
            &mut status,
            mat,
            &mut p,
            nodes,
            &mut scratch,
            &NoStress,
        );
    }
}

/// The G2P system of the materials of a pointwise model `M`: the same update, and σ^{n+1} =
/// M(F^{n+1}, L, σ^n, Δt) in the same pass over the particles (see `PointwiseStress`).
pub fn advect_particles_with_stress<const D: usize, const N: usize, M: PointwiseStress>(
    clock: Res<SimClock>,
    mut status: ResMut<RunStatus>,
    mut q: Query<
        (&Material, &mut Particles, &NodeFields, &mut MpmScratch, &M),
        With<StressInParticleUpdate>,
    >,
) {
    for (mat, mut p, nodes, mut scratch, model) in &mut q {
        let hook = Pointwise(model);
        advect::<D, N, _>(&clock, &mut status, mat, &mut p, nodes, &mut scratch, &hook);
    }
}

/// Schedule [`advect_particles_with_stress`] for model `M` on the scene's stencil.
pub fn add_with_stress<M: PointwiseStress>(b: &mut SimBuilder) {
    let MpmStencil { dim, width } = *b.world.resource::<MpmStencil>();
    match (dim, width) {
        (1, 2) => b.add(
            Step::AdvectSolids,
            Part::Solid,
            advect_particles_with_stress::<1, 2, M>,
        ),
        (1, _) => b.add(
            Step::AdvectSolids,
            Part::Solid,
            advect_particles_with_stress::<1, 3, M>,
        ),
        (2, 2) => b.add(
            Step::AdvectSolids,
            Part::Solid,
            advect_particles_with_stress::<2, 2, M>,
        ),
        (2, _) => b.add(
            Step::AdvectSolids,
            Part::Solid,
            advect_particles_with_stress::<2, 3, M>,
        ),
        (_, 2) => b.add(
            Step::AdvectSolids,
            Part::Solid,
            advect_particles_with_stress::<3, 2, M>,
        ),
        _ => b.add(
            Step::AdvectSolids,
            Part::Solid,
            advect_particles_with_stress::<3, 3, M>,
        ),
    }
}

/// The stress evaluated inside the particle update, if any.
trait StressHook: Sync {
    /// Is there a stress to evaluate?
    const ON: bool;
    /// σ^{n+1} at one particle.
    fn stress(&self, def_grad: &DMat3, vel_grad: &DMat3, stress: &DMat3, dt: f64) -> DMat3;
}

/// No stress in the particle update (the model has its own system).
struct NoStress;

impl StressHook for NoStress {
    const ON: bool = false;
    #[inline(always)]
    fn stress(&self, _: &DMat3, _: &DMat3, s: &DMat3, _: f64) -> DMat3 {
        *s
    }
}

/// A pointwise model's stress law.
struct Pointwise<'a, M>(&'a M);

impl<M: PointwiseStress> StressHook for Pointwise<'_, M> {
    const ON: bool = true;
    #[inline(always)]
    fn stress(&self, def_grad: &DMat3, vel_grad: &DMat3, stress: &DMat3, dt: f64) -> DMat3 {
        self.0.stress_at(PointState {
            def_grad,
            vel_grad,
            stress,
            dt,
        })
    }
}

/// Update one material's particles and report the first unhealthy one.
fn advect<const D: usize, const N: usize, H: StressHook>(
    clock: &SimClock,
    status: &mut RunStatus,
    mat: &Material,
    p: &mut Particles,
    nodes: &NodeFields,
    scratch: &mut MpmScratch,
    hook: &H,
) {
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
        dt: clock.dt,
    };
    let sick = update::<D, N, H>(p, slabs, &ctx, hook);
    slabs.keys_valid = true;
    if let Some((i, why)) = sick {
        let (x, v, j) = (p.x[i], p.v[i], p.def_grad[i].determinant());
        let what = match why {
            Sick::NonFinite => "non-finite position or velocity",
            Sick::Inverted => "J = det F ≤ 0",
            Sick::LeftGrid => "left the grid",
        };
        status.fail(
            clock,
            "13 advect solids",
            format!(
                "material `{}` particle {} (id {}): {what}: x = {x}, v = {v}, J = {j:e}",
                mat.name, i, p.id[i]
            ),
        );
    }
}

/// det F for an F that is the identity outside its D×D block (see `gather_chunk`): the D×D
/// determinant, bitwise equal to the 3×3 one whenever that is non-zero and finite.
#[inline(always)]
fn det<const D: usize>(f: &DMat3) -> f64 {
    match D {
        1 => f.x_axis.x,
        2 => f.x_axis.x * f.y_axis.y - f.y_axis.x * f.x_axis.y,
        _ => f.determinant(),
    }
}

struct Ctx<'a> {
    geom: &'a ShapeGeom,
    nodes: &'a NodeFields,
    bounds: [DVec3; 2],
    dt: f64,
}

fn update<const D: usize, const N: usize, H: StressHook>(
    p: &mut Particles,
    slabs: &mut Slabs,
    ctx: &Ctx,
    hook: &H,
) -> Option<(usize, Sick)> {
    let n_chunks = p.len().div_ceil(CHUNK);
    let store_l = p.vel_grad.len() == p.len();
    let Particles {
        x,
        v,
        def_grad,
        vol,
        vol0,
        vel_grad,
        stress,
        ..
    } = p;
    let keyer = slabs.keyer();
    let cols = Columns {
        x,
        v,
        f: def_grad,
        vol,
        vol0,
        keys: &mut slabs.keys,
    };
    let none = || rayon::iter::repeat_n((), n_chunks).map(|_| None);
    let l_chunks = vel_grad.par_chunks_mut(CHUNK).map(Some);
    let s_chunks = stress.par_chunks_mut(CHUNK).map(Some);
    match (store_l, H::ON) {
        (true, true) => cols.run::<D, N, H>(l_chunks, s_chunks, ctx, &keyer, hook),
        (true, false) => cols.run::<D, N, H>(l_chunks, none(), ctx, &keyer, hook),
        (false, true) => cols.run::<D, N, H>(none(), s_chunks, ctx, &keyer, hook),
        (false, false) => cols.run::<D, N, H>(none(), none(), ctx, &keyer, hook),
    }
}

/// The particle columns every update reads and writes.
struct Columns<'a> {
    x: &'a mut [DVec3],
    v: &'a mut [DVec3],
    f: &'a mut [DMat3],
    vol: &'a mut [f64],
    vol0: &'a [f64],
    keys: &'a mut [u64],
}

impl Columns<'_> {
    /// All chunks in parallel, with the optional L_p and σ_p columns (`None` chunks: not
    /// written); the first unhealthy particle (lowest index) is returned.
    fn run<'m, const D: usize, const N: usize, H: StressHook>(
        self,
        l: impl IndexedParallelIterator<Item = Option<&'m mut [DMat3]>>,
        stress: impl IndexedParallelIterator<Item = Option<&'m mut [DMat3]>>,
        ctx: &Ctx,
        keyer: &super::slabs::Keyer,
        hook: &H,
    ) -> Option<(usize, Sick)> {
        let first_of = |a: Option<(usize, Sick)>, b: Option<(usize, Sick)>| match (a, b) {
            (Some(a), Some(b)) => Some(if a.0 <= b.0 { a } else { b }),
            (a, None) => a,
            (None, b) => b,
        };
        self.x
            .par_chunks_mut(CHUNK)
            .zip(self.v.par_chunks_mut(CHUNK))
            .zip(self.f.par_chunks_mut(CHUNK))
            .zip(self.vol.par_chunks_mut(CHUNK))
            .zip(self.vol0.par_chunks(CHUNK))
            .zip(self.keys.par_chunks_mut(CHUNK))
            .zip(l)
            .zip(stress)
            .enumerate()
            .map(|(c, (((((((x, v), f), vol), vol0), keys), l), stress))| {
                let cols = Columns {
                    x,
                    v,
                    f,
                    vol,
                    vol0,
                    keys,
                };
                let ch = ChunkMut { cols, l, stress };
                gather_chunk::<D, N, H>(c, ch, ctx, keyer, hook)
            })
            .reduce(|| None, first_of)
    }
}

/// One chunk of the particle columns, with its optional L_p and σ_p rows.
struct ChunkMut<'a> {
    cols: Columns<'a>,
    l: Option<&'a mut [DMat3]>,
    stress: Option<&'a mut [DMat3]>,
}

#[inline(always)]
fn gather_chunk<const D: usize, const N: usize, H: StressHook>(
    c: usize,
    ch: ChunkMut,
    ctx: &Ctx,
    keyer: &super::slabs::Keyer,
    hook: &H,
) -> Option<(usize, Sick)> {
    let ChunkMut {
        cols:
            Columns {
                x,
                v,
                f,
                vol,
                vol0,
                keys,
            },
        mut l,
        mut stress,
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
        // Only the first D lanes are summed: on inactive axes the nodal a, v* and ∇S are zero
        // (see the module doc), so those lanes of a_p, v_p and L would stay zero.
        let (mut a_p, mut v_p) = ([0.0; 3], [0.0; 3]);
        let mut cols = [[0.0; 3]; 3];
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
                    let (an, vn) = (accs[a].to_array(), vels[a].to_array());
                    let grad = [dwx[a] * wyz, wx[a] * gy, wx[a] * gz];
                    for r in 0..D {
                        a_p[r] += w * an[r];
                        v_p[r] += w * vn[r];
                    }
                    for (col, g) in cols.iter_mut().zip(grad).take(D) {
                        for r in 0..D {
                            col[r] += vn[r] * g;
                        }
                    }
                }
            }
        }
        let lv = DMat3::from_cols_array_2d(&cols);
        let dt = ctx.dt;
        for r in 0..D {
            vp[r] += dt * a_p[r];
            xp[r] += dt * v_p[r];
        }
        // F ← (I + Δt L) F, using that only the D×D block of L is non-zero: column j of L F
        // is Σ_{d<D} L_col_d · F_dj. The columns j ≥ D of F are e_j and stay so (F⁰ = I, and
        // their first D entries, the only ones L F reads, are zero), and so do the rows ≥ D of
        // the first D columns, so only the D×D block changes.
        let step = |c: &mut DVec3| {
            let f = *c;
            for (d, col) in cols.iter().enumerate().take(D) {
                let k = dt * f[d];
                for r in 0..D {
                    c[r] += col[r] * k;
                }
            }
        };
        step(&mut fp.x_axis);
        if D >= 2 {
            step(&mut fp.y_axis);
        }
        if D >= 3 {
            step(&mut fp.z_axis);
        }
        let j = det::<D>(fp);
        *volp = *vol0p * j;
        if let Some(l) = l.as_deref_mut() {
            l[k] = lv;
        }
        if H::ON
            && let Some(s) = stress.as_deref_mut()
        {
            s[k] = hook.stress(&*fp, &lv, &s[k], dt);
        }
        let xk = *xp;
        *keyp = keyer.key_of::<D, N>(xk, ctx.geom);
        let inside = (0..D).all(|d| xk[d] >= ctx.bounds[0][d] && xk[d] < ctx.bounds[1][d]);
        // The inactive lanes of x_p and v_p never change (finite at setup).
        let finite = (0..D).all(|d| xk[d].is_finite() & vp[d].is_finite());
        let healthy = finite & (j > 0.0) & j.is_finite() & inside;
        if !healthy && first.is_none() {
            let why = if !finite {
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
