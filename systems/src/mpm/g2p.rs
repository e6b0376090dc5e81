//! Step 13, grid → particles (paper Eqs. 9–10), in one fused gather per particle:
//! v_p ← v_p + Δt Σ_i S_ip a_i (FLIP), x_p ← x_p + Δt Σ_i S_ip v*_i,
//! L_p = Σ_i v*_i ⊗ ∇S_ip, F_p ← (I + Δt L_p) F_p, V_p = V_p⁰ det F_p.
//!
//! **Nodes without mass carry no velocity.** With linear shape functions a particle exactly
//! on a node line (S_ip = 0 on the far side, ∇S_ip = ±1/Δx all the same) can have a stencil
//! node that no particle reached: its stored v*_i = 0 is not a velocity of the body, and
//! L_p = Σ_i v*_i ⊗ ∇S_ip picked up −v/Δx from it (a rigidly translating block got a stress
//! spike of 0.48 E at its leading edge). The velocity field is extended to such a node by the
//! particle's own interpolated velocity v̄_p = Σ_i S_ip v*_i (it has S_ip = 0, so v̄_p is
//! unchanged): L_p = Σ_i v*_i ⊗ ∇S_ip + v̄_p ⊗ Σ_{i: m_i = 0} ∇S_ip, i.e. the one-sided
//! gradient from the side that holds material. Only a linear particle with a zero weight
//! along some axis can have such a node (uGIMP has ∇S_ip = 0 wherever S_ip = 0), so the
//! check costs one comparison per axis and nothing changes for any other particle.
//!
//! For a pointwise model ([`PointwiseStress`]) the same pass also evaluates σ_p^{n+1}
//! from F_p^{n+1} (update stress last); other models update σ in their own system after it.
//!
//! On a periodic axis a particle that left through one face is moved back by the period
//! after the pass (`mpm::periodic`); the image nodes it read hold the same values.
//!
//! The same pass bins the moved particle for the next step's scatter, checks its health
//! (finite x and v, J above [`super::sanity::J_FLOOR`], inside the grid, inside its
//! material's support) and sums the solid's energy for the energy budget (see
//! [`super::sanity`]): per chunk of particles into preallocated slots, combined in chunk
//! order, so the sums are bitwise independent of the thread count. The health check keeps a
//! chunk's running extremes (the box of its positions, its smallest J, a sum that turns NaN
//! at the first non-finite value: no branch per particle); only a chunk outside the limits
//! is scanned again to name its first offending particle and why. The first offending
//! particle (lowest index, so the report is deterministic) is recorded in `RunStatus`.

use super::sanity::{self, ChunkHealth, Sick};
use super::shape::{ShapeGeom, Stencil};
use super::{MpmScratch, MpmStencil, StressInParticleUpdate, slabs::Slabs};
use crate::pointwise_stress::{PointState, PointwiseStress};
use bevy_ecs::prelude::*;
use glam::{DMat3, DVec3};
use mpmice_engine::components::{Material, NodeFields, Particles};
use mpmice_engine::resources::{RunStatus, SimClock};
use mpmice_engine::schedule::{Part, SimBuilder, Step};
use rayon::prelude::*;

/// Particles per parallel work item (and per slot of the health sums).
pub const CHUNK: usize = 1024;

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

/// The stress (and strain energy) evaluated inside the particle update, if any.
trait StressHook: Sync {
    /// Is there a stress to evaluate?
    const ON: bool;
    /// Is there a strain-energy density to sum?
    const ENERGY: bool;
    /// σ^{n+1} at one particle and ψ(F^{n+1}) per unit reference volume (J/m³; 0 unless
    /// [`Self::ENERGY`]).
    fn stress_and_energy(
        &self,
        def_grad: &DMat3,
        vel_grad: &DMat3,
        stress: &DMat3,
        dt: f64,
    ) -> (DMat3, f64);
}

/// No stress in the particle update (the model has its own system).
struct NoStress;

impl StressHook for NoStress {
    const ON: bool = false;
    const ENERGY: bool = false;
    #[inline(always)]
    fn stress_and_energy(&self, _: &DMat3, _: &DMat3, s: &DMat3, _: f64) -> (DMat3, f64) {
        (*s, 0.0)
    }
}

/// A pointwise model's stress law.
struct Pointwise<'a, M>(&'a M);

impl<M: PointwiseStress> StressHook for Pointwise<'_, M> {
    const ON: bool = true;
    const ENERGY: bool = M::HAS_STRAIN_ENERGY;
    #[inline(always)]
    fn stress_and_energy(
        &self,
        def_grad: &DMat3,
        vel_grad: &DMat3,
        stress: &DMat3,
        dt: f64,
    ) -> (DMat3, f64) {
        let s = PointState {
            def_grad,
            vel_grad,
            stress,
            dt,
        };
        if M::HAS_STRAIN_ENERGY {
            self.0.stress_and_energy_at(s)
        } else {
            (self.0.stress_at(s), 0.0)
        }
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
    let MpmScratch {
        slabs,
        health,
        periodic,
        ..
    } = scratch;
    if slabs.keys.len() != p.len() {
        slabs.keys.resize(p.len(), 0);
    }
    let n_chunks = p.len().div_ceil(CHUNK);
    if health.chunks.len() != n_chunks {
        health.chunks.resize(n_chunks, ChunkHealth::default());
    }
    let ctx = Ctx {
        geom: &geom,
        nodes,
        bounds,
        dt: clock.dt,
    };
    update::<D, N, H>(p, slabs, &mut health.chunks, &ctx, hook);
    if !periodic.is_empty() {
        wrap_periodic::<D, N>(&mut p.x, slabs, periodic, &geom);
    }
    slabs.keys_valid = true;
    health.strain_summed = H::ENERGY;
    if let Some((i, why)) = health.combine() {
        status.fail(
            clock,
            "13 advect solids",
            sanity::particle_report(mat, p, i, &why),
        );
    }
}

/// Move the particles that left through a periodic face back by the period, and re-bin them
/// (the health check has already seen the position before the wrap, within half a cell of the
/// face).
fn wrap_periodic<const D: usize, const N: usize>(
    x: &mut [DVec3],
    slabs: &mut Slabs,
    periodic: &super::periodic::PeriodicNodes,
    geom: &ShapeGeom,
) {
    let keyer = slabs.keyer();
    x.par_iter_mut()
        .zip(slabs.keys.par_iter_mut())
        .with_min_len(mpmice_engine::par::MIN_LEN)
        .for_each(|(xp, key)| {
            if periodic.wrap(xp) {
                *key = keyer.key_of::<D, N>(*xp, geom);
            }
        });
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

/// F as the models see it: its D×D block, and outside it the identity that F keeps there (see
/// `gather_chunk`) as constants, so a law's arithmetic on the inactive entries folds away
/// (bitwise the same σ and ψ as from the stored F).
#[inline(always)]
fn active_block<const D: usize>(f: &DMat3) -> DMat3 {
    let (a, b) = (f.x_axis, f.y_axis);
    match D {
        1 => DMat3::from_cols(DVec3::new(a.x, 0.0, 0.0), DVec3::Y, DVec3::Z),
        2 => DMat3::from_cols(
            DVec3::new(a.x, a.y, 0.0),
            DVec3::new(b.x, b.y, 0.0),
            DVec3::Z,
        ),
        _ => *f,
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
    health: &mut [ChunkHealth],
    ctx: &Ctx,
    hook: &H,
) {
    let n_chunks = p.len().div_ceil(CHUNK);
    let store_l = p.vel_grad.len() == p.len();
    let Particles {
        x,
        v,
        mass,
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
        m: mass,
        f: def_grad,
        vol,
        vol0,
        keys: &mut slabs.keys,
    };
    let none = || rayon::iter::repeat_n((), n_chunks).map(|_| None);
    let l_chunks = vel_grad.par_chunks_mut(CHUNK).map(Some);
    let s_chunks = stress.par_chunks_mut(CHUNK).map(Some);
    match (store_l, H::ON) {
        (true, true) => cols.run::<D, N, H>(l_chunks, s_chunks, health, ctx, &keyer, hook),
        (true, false) => cols.run::<D, N, H>(l_chunks, none(), health, ctx, &keyer, hook),
        (false, true) => cols.run::<D, N, H>(none(), s_chunks, health, ctx, &keyer, hook),
        (false, false) => cols.run::<D, N, H>(none(), none(), health, ctx, &keyer, hook),
    }
}

/// The particle columns every update reads and writes.
struct Columns<'a> {
    x: &'a mut [DVec3],
    v: &'a mut [DVec3],
    m: &'a [f64],
    f: &'a mut [DMat3],
    vol: &'a mut [f64],
    vol0: &'a [f64],
    keys: &'a mut [u64],
}

impl Columns<'_> {
    /// All chunks in parallel, with the optional L_p and σ_p columns (`None` chunks: not
    /// written); each chunk writes its health sums into its slot of `health`.
    fn run<'m, const D: usize, const N: usize, H: StressHook>(
        self,
        l: impl IndexedParallelIterator<Item = Option<&'m mut [DMat3]>>,
        stress: impl IndexedParallelIterator<Item = Option<&'m mut [DMat3]>>,
        health: &mut [ChunkHealth],
        ctx: &Ctx,
        keyer: &super::slabs::Keyer,
        hook: &H,
    ) {
        self.x
            .par_chunks_mut(CHUNK)
            .zip(self.v.par_chunks_mut(CHUNK))
            .zip(self.m.par_chunks(CHUNK))
            .zip(self.f.par_chunks_mut(CHUNK))
            .zip(self.vol.par_chunks_mut(CHUNK))
            .zip(self.vol0.par_chunks(CHUNK))
            .zip(self.keys.par_chunks_mut(CHUNK))
            .zip(l)
            .zip(stress)
            .zip(health.par_iter_mut())
            .enumerate()
            .for_each(
                |(c, (((((((((x, v), m), f), vol), vol0), keys), l), stress), out))| {
                    let cols = Columns {
                        x,
                        v,
                        m,
                        f,
                        vol,
                        vol0,
                        keys,
                    };
                    let ch = ChunkMut { cols, l, stress };
                    *out = mpmice_engine::cpu::wide(
                        #[inline(always)]
                        || gather_chunk::<D, N, H>(c, ch, ctx, keyer, hook),
                    );
                },
            );
    }
}

/// One chunk of the particle columns, with its optional L_p and σ_p rows.
struct ChunkMut<'a> {
    cols: Columns<'a>,
    l: Option<&'a mut [DMat3]>,
    stress: Option<&'a mut [DMat3]>,
}

/// Σ ∇S_ip over the stencil nodes that hold no mass (only a linear particle with a zero
/// weight can have them, see the module doc), on the first `D` lanes.
#[inline(never)]
fn massless_node_gradient<const D: usize, const N: usize>(
    st: Stencil<N>,
    origin: usize,
    strides: [usize; 3],
    mass: &[f64],
) -> [f64; 3] {
    let mut g = [0.0; 3];
    st.for_each::<D>(strides, |off, _, grad| {
        if mass[origin + off] == 0.0 {
            for (gd, d) in g.iter_mut().zip(grad.to_array()).take(D) {
                *gd += d;
            }
        }
    });
    g
}

/// Σ_i m_i over the nodes around a linear particle that sits on a node line: its stencil
/// and, along each axis where it is on a node, the node plane on its other side. Its own
/// stencil then reaches only the far side, which its neighbours (on the next node lines, at
/// one particle per cell) do not touch, so the support check would see it alone.
#[inline(never)]
fn on_node_support<const D: usize, const N: usize>(
    base: &[usize; 3],
    w: &[[f64; N]; 3],
    strides: [usize; 3],
    mass: &[f64],
) -> f64 {
    let mut lo = [0; 3];
    let mut hi = [0; 3];
    for d in 0..D {
        let back = usize::from(w[d][1] == 0.0 && base[d] > 0);
        lo[d] = base[d] - back;
        hi[d] = base[d] + N - 1;
    }
    let mut sum = 0.0;
    for k in lo[2]..=hi[2] {
        for j in lo[1]..=hi[1] {
            for i in lo[0]..=hi[0] {
                sum += mass[i * strides[0] + j * strides[1] + k * strides[2]];
            }
        }
    }
    sum
}

#[inline(always)]
fn gather_chunk<const D: usize, const N: usize, H: StressHook>(
    c: usize,
    ch: ChunkMut,
    ctx: &Ctx,
    keyer: &super::slabs::Keyer,
    hook: &H,
) -> ChunkHealth {
    let ChunkMut {
        cols:
            Columns {
                x,
                v,
                m,
                f,
                vol,
                vol0,
                keys,
            },
        mut l,
        mut stress,
    } = ch;
    let s = ctx.geom.strides;
    // The three node columns cut to one length, so a stencil row is bounds-checked once.
    let n_nodes = ctx.nodes.mass.len();
    let node_mass = &ctx.nodes.mass[..n_nodes];
    let acc = &ctx.nodes.acc[..n_nodes];
    let vel_new = &ctx.nodes.vel_new[..n_nodes];
    let mut out = ChunkHealth::default();
    // The chunk's running extremes; only a chunk with a sick particle is scanned again to
    // name the first one (no per-particle branch).
    let mut extent = ChunkExtent::<D>::new();
    let rows = x
        .iter_mut()
        .zip(v.iter_mut())
        .zip(m.iter().zip(f.iter_mut()))
        .zip(vol.iter_mut())
        .zip(vol0.iter().zip(keys.iter_mut()));
    for (k, ((((xp, vp), (mp, fp)), volp), (vol0p, keyp))) in rows.enumerate() {
        let st = Stencil::<N>::new::<D>(*xp, ctx.geom);
        let origin = st.base[0] * s[0] + st.base[1] * s[1] + st.base[2] * s[2];
        // Only the first D lanes are summed: on inactive axes the nodal a, v* and ∇S are zero
        // (see the module doc), so those lanes of a_p, v_p and L would stay zero.
        let (mut a_p, mut v_p) = ([0.0; 3], [0.0; 3]);
        let mut cols = [[0.0; 3]; 3];
        // Σ_i m_i over the stencil: the mass around the particle (its support, `sanity`).
        let mut seen = 0.0;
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
                let ms: &[f64; N] = node_mass[start..start + N]
                    .try_into()
                    .expect("row of N nodes");
                for a in 0..N {
                    let w = wx[a] * wyz;
                    let (an, vn) = (accs[a].to_array(), vels[a].to_array());
                    let grad = [dwx[a] * wyz, wx[a] * gy, wx[a] * gz];
                    seen += ms[a];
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
        if N == 2 && (0..D).any(|d| st.w[d][1] == 0.0) {
            // L += v̄_p ⊗ Σ_{m_i = 0} ∇S_ip (module doc): column d of L is ∂v/∂x_d.
            let g = massless_node_gradient::<D, N>(st, origin, s, node_mass);
            for (col, gd) in cols.iter_mut().zip(g).take(D) {
                for r in 0..D {
                    col[r] += v_p[r] * gd;
                }
            }
            seen = on_node_support::<D, N>(&st.base, &st.w, s, node_mass);
        }
        let lv = DMat3::from_cols_array_2d(&cols);
        let dt = ctx.dt;
        let mut dx = [0.0; 3];
        for r in 0..D {
            dx[r] = dt * v_p[r];
            vp[r] += dt * a_p[r];
            xp[r] += dx[r];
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
        // ψ per unit reference volume, from the same evaluation as σ^{n+1}
        let mut psi = 0.0;
        if H::ON
            && let Some(s) = stress.as_deref_mut()
        {
            (s[k], psi) = hook.stress_and_energy(&active_block::<D>(fp), &lv, &s[k], dt);
        }
        let xk = *xp;
        *keyp = keyer.key_of::<D, N>(xk, ctx.geom);
        let index = c * CHUNK + k;
        // The support: the particle's share of its stencil nodes' mass, m_p / Σ_i m_i (it gave
        // them Σ_i S_ip m_p = m_p).
        out.support(index, *mp, seen);
        let strain = if H::ENERGY { *vol0p * psi } else { 0.0 };
        out.energy::<D>(*mp, vp, strain, &dx);
        out.volume_ratio(j);
        extent.add(&xk, vp, j);
    }
    if !extent.healthy(out.min_j, &ctx.bounds) {
        out.sick = first_sick::<D>(c * CHUNK, x, v, f, &ctx.bounds);
    }
    out
}

/// The health check of a chunk as running extremes, a few min/max and multiply-adds per
/// particle instead of a flag: the box its moved positions span, and z = Σ_p (J_p·0 +
/// Σ_d (x_d·0 + v_d·0)), which stays ±0 while every value is finite and is NaN once one is
/// ±∞ or NaN (y·0 is NaN exactly then). With the chunk's smallest J it decides what
/// [`is_healthy`] of every particle would: the chunk passes iff each of its particles does.
struct ChunkExtent<const D: usize> {
    lo: [f64; 3],
    hi: [f64; 3],
    non_finite: f64,
}

impl<const D: usize> ChunkExtent<D> {
    fn new() -> Self {
        Self {
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
            non_finite: 0.0,
        }
    }

    #[inline(always)]
    fn add(&mut self, x: &DVec3, v: &DVec3, j: f64) {
        let mut z = j * 0.0;
        for d in 0..D {
            z += x[d] * 0.0 + v[d] * 0.0;
            // (a NaN keeps the old extreme; z records it)
            self.lo[d] = if x[d] < self.lo[d] { x[d] } else { self.lo[d] };
            self.hi[d] = if x[d] > self.hi[d] { x[d] } else { self.hi[d] };
        }
        self.non_finite += z;
    }

    /// Every particle finite, J ≥ [`sanity::J_FLOOR`] (`min_j`: the chunk's smallest, NaN
    /// ignored) and inside the grid?
    fn healthy(&self, min_j: f64, bounds: &[DVec3; 2]) -> bool {
        let mut ok = (self.non_finite == 0.0) & (min_j >= sanity::J_FLOOR);
        let [lower, upper] = bounds;
        for (d, (lo, hi)) in self.lo.iter().zip(&self.hi).enumerate().take(D) {
            ok &= (*lo >= lower[d]) & (*hi < upper[d]);
        }
        ok
    }
}

/// Does a particle at `x` with velocity `v` and volume ratio `j` pass the health check
/// (finite, J ≥ [`sanity::J_FLOOR`], inside the grid)? Every check is evaluated (no branch).
#[inline(always)]
fn is_healthy<const D: usize>(x: &DVec3, v: &DVec3, j: f64, bounds: &[DVec3; 2]) -> bool {
    let mut ok = (j >= sanity::J_FLOOR) & j.is_finite();
    for d in 0..D {
        // The inactive lanes of x_p and v_p never change (finite at setup).
        ok &= x[d].is_finite() & v[d].is_finite();
        ok &= (x[d] >= bounds[0][d]) & (x[d] < bounds[1][d]);
    }
    ok
}

/// Why a particle fails [`is_healthy`], the first of: non-finite, inverted, outside the grid,
/// below the volume floor.
fn diagnosis<const D: usize>(x: &DVec3, v: &DVec3, j: f64, bounds: &[DVec3; 2]) -> Option<Sick> {
    if is_healthy::<D>(x, v, j, bounds) {
        return None;
    }
    let finite = (0..D).all(|d| x[d].is_finite() && v[d].is_finite());
    let inside = (0..D).all(|d| x[d] >= bounds[0][d] && x[d] < bounds[1][d]);
    Some(if !finite {
        Sick::NonFinite
    } else if !(j > 0.0 && j.is_finite()) {
        Sick::Inverted
    } else if !inside {
        Sick::LeftGrid
    } else {
        Sick::Compressed
    })
}

/// The first unhealthy particle of a chunk (global index `first` + k) after its update.
#[cold]
#[inline(never)]
fn first_sick<const D: usize>(
    first: usize,
    x: &[DVec3],
    v: &[DVec3],
    f: &[DMat3],
    bounds: &[DVec3; 2],
) -> Option<(usize, Sick)> {
    (0..x.len()).find_map(|k| {
        diagnosis::<D>(&x[k], &v[k], det::<D>(&f[k]), bounds).map(|why| (first + k, why))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chunk rescan names the lowest-index sick particle and why, whatever the order of
    /// the kinds of sickness in the chunk, and agrees with the per-particle flag.
    #[test]
    fn rescan_names_the_first_sick_particle_of_the_chunk() {
        let bounds = [DVec3::splat(-0.05), DVec3::new(1.05, 1.05, 0.0)];
        let n = 700;
        let mut x = vec![DVec3::new(0.5, 0.5, 0.0); n];
        let mut v = vec![DVec3::ZERO; n];
        let mut f = vec![DMat3::IDENTITY; n];
        let first = 3 * CHUNK;
        let sick = |x: &[DVec3], v: &[DVec3], f: &[DMat3]| first_sick::<2>(first, x, v, f, &bounds);
        // the per-particle flag and the chunk's extremes agree
        let flagged = |x: &[DVec3], v: &[DVec3], f: &[DMat3]| {
            let any = (0..n).any(|k| !is_healthy::<2>(&x[k], &v[k], det::<2>(&f[k]), &bounds));
            let mut extent = ChunkExtent::<2>::new();
            let mut min_j = f64::INFINITY;
            for k in 0..n {
                let j = det::<2>(&f[k]);
                min_j = min_j.min(j);
                extent.add(&x[k], &v[k], j);
            }
            assert_eq!(any, !extent.healthy(min_j, &bounds));
            any
        };
        assert_eq!(sick(&x, &v, &f), None);
        assert!(!flagged(&x, &v, &f));
        // sick particles at 650 (left the grid), 400 (compressed), 520 (non-finite v), 610
        // (inverted): each time the lowest index is named with its own diagnosis
        x[650].y = 1.06;
        assert_eq!(sick(&x, &v, &f), Some((first + 650, Sick::LeftGrid)));
        assert!(flagged(&x, &v, &f));
        f[400].x_axis.x = 0.005;
        assert_eq!(sick(&x, &v, &f), Some((first + 400, Sick::Compressed)));
        v[520].x = f64::NAN;
        f[610].x_axis.x = -1.0;
        assert_eq!(sick(&x, &v, &f), Some((first + 400, Sick::Compressed)));
        f[400] = DMat3::IDENTITY;
        assert_eq!(sick(&x, &v, &f), Some((first + 520, Sick::NonFinite)));
        assert!(flagged(&x, &v, &f));
        v[520].x = 0.0;
        assert_eq!(sick(&x, &v, &f), Some((first + 610, Sick::Inverted)));
        assert!(flagged(&x, &v, &f));
        // a particle on the upper bound is outside, on the lower one inside
        f[610] = DMat3::IDENTITY;
        x[650].y = 0.5;
        x[3].x = -0.05;
        assert_eq!(sick(&x, &v, &f), None);
        assert!(!flagged(&x, &v, &f));
        x[3].x = 1.05;
        assert_eq!(sick(&x, &v, &f), Some((first + 3, Sick::LeftGrid)));
        assert!(flagged(&x, &v, &f));
        // an infinite velocity, and a J of +∞, are non-finite: the chunk sum turns NaN
        x[3].x = 0.5;
        v[7].y = f64::INFINITY;
        assert_eq!(sick(&x, &v, &f), Some((first + 7, Sick::NonFinite)));
        assert!(flagged(&x, &v, &f));
        v[7].y = 0.0;
        f[9].x_axis.x = f64::INFINITY;
        assert!(flagged(&x, &v, &f));
    }
}
