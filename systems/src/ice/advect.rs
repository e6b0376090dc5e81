//! Step 12: advection of each fluid's mass, momentum, energy and volume (specific volume)
//! with the exchanged face velocities, then conserved → primitive and the ghost-cell BCs.
//!
//! Flux form on face-normal slabs: a face with Courant number f = u_f Δt/Δx moves the slab
//! of depth |f|Δx out of its donor cell (the upwind one). Per interior cell
//! Q^{n+1} = Q_L + Σ_d (F_{d−½} − F_{d+½}); both cells of a face use the same flux value,
//! so the update telescopes exactly (mass, momentum and thermal energy M c_v T are moved,
//! never created, by this step).
//!
//! One sweep over memory per material: the cells are cut into pieces of whole x-rows
//! (parallel), and each piece is swept row by row. A row's primitive quantities are packed
//! (one `[f64; Q]` per storage cell, ghosts included) into a ring of rows of the piece when
//! first needed, two leads ahead of the sweep (a lead is one row in 2D, one z-plane in 3D).
//! Ahead of a row's fluxes, the limited gradients (every axis; along y (z) only for a row
//! outside the piece, which its rows read only as a neighbour) of the rows one lead ahead are
//! formed from those packed rows into a ring of two leads of rows, so each row is packed
//! and its gradients formed once, from values still in cache; no full-size packed, gradient
//! or flux array exists. The x fluxes roll along the row (a cell's upper face is the next
//! cell's lower face); the y (z) fluxes of a row's upper faces stay in one row (one plane)
//! buffer, where the next row (plane) reads them as its lower faces. Where a piece starts
//! (and at the first interior row of a plane, whose lower y faces are on the boundary) the
//! lower-face fluxes are formed again, from the same packed values and gradients by the same
//! arithmetic (a ghost row's gradients are those of the interior row across a periodic face,
//! zero otherwise), so the two cells of every face see bitwise the same flux whatever the
//! cut, and results do not depend on the thread count.
//!
//! On several ranks ([`super::halo`]), a ghost across a rank face is a cell of the
//! neighbour: its Lagrangian state arrives by exchange before this pass, and what its owner
//! alone can form, its limited slope along the face normal and (one fluid) its half-step
//! density factor, arrives in [`RankFaceDonors`]; the pass uses them where one rank would
//! have formed them itself, so the fluxes through rank faces are the 1-rank fluxes.
//!
//! * First order: donor-cell values, F_M = f M_D, F_q = f M_D q_D.
//! * Second order (VanderHeyden–Kashiwa type, "compatible fluxes"): mass first, with the
//!   limited central gradient g_M of M; slab mass M_s = M_D + g_M s, s = ±(1 − |f|)/2 the
//!   slab centroid in cell widths; then each specific quantity q ∈ {u, T, v} with its limited
//!   gradient g_q: F_q = f (M_s q_D + M_D g_q s). The limiter (Barth–Jespersen form, axis by
//!   axis, equivalent to the monotonised-central limiter in 1D) keeps the face
//!   extrapolations, including the M_D/M_face weight the compatible flux puts on g_q, within
//!   the range of the cell and its two neighbours along the axis.
//!
//! One material: the donor's mass in a flux is taken at its density half-way through the
//! Lagrangian phase, M_D/(1 + ½ Σ_d f_d,D), with Σ_d f_d,D = Δt Σ_d (u_d+ − u_d−)/Δx_d the
//! donor's relative volume change over the step (the slab of gas that crosses a face is
//! the donor's gas while it expands or is compressed, not at its start-of-step density):
//! the time-centred mass flux ρ^{n+½} u_f, ρ^{n+½} = ρ^n/(1 + ½Δt ∇·u). With ρ^n, a
//! strong rarefaction moved the volume of its gas at the old density while step 8 did the
//! work of the smaller Lagrangian expansion, so its gas came out too hot: LeBlanc's
//! rarefied gas pushed the contact and the shock ahead (the shock 1.3 % of its travel at
//! 800 cells with the central face pressure of step 6 alone, 0.7 % with this). Mixtures keep
//! the donor's M (their Lagrangian volume involves every material's θ).
//!
//! Energy: M T and M v are both carried conservatively, so the internal energy
//! M e(ρ, T) = M c_v T + p∞ M v of a stiffened gas (linear in T and v) is too. A single fluid
//! with p∞ ≠ 0 fills its cell, so its state after advection is ρ = M/V, T = T(ρ, e) with
//! e = e(1/v, T) of the advected v, T (the equilibration of the next step takes ρ = M/V).

use super::bc::{StateMut, fill_state_ghosts};
use super::fields::{
    AdvectionPiece, AdvectionScratch, FaceVelocity, HealthFlag, IceConfig, LagrangianCells, Layout,
    NQ,
};
use super::halo::RankFaceDonors;
use super::split::{PerRow, par_pieces};
use crate::eos::FluidEos;
use bevy_ecs::prelude::*;
use glam::DVec3;
use mpmice_engine::components::CellFields;
use mpmice_engine::par::MIN_LEN;
use mpmice_engine::resources::{Boundaries, GridRes, SimClock};
use mpmice_engine::scene::FaceBc;

/// Number of parallel pieces the flux pass is cut into (at least [`MIN_LEN`] cells each):
/// a piece recomputes the lower y (z) face fluxes of its first row (plane) only.
const ADVECTION_PIECES: usize = 32;

/// Cells of a row whose sums the flux pass forms before converting them to primitives.
const TILE: usize = 32;

/// The first `Q` quantities of the cells of the row from `start` on into `out`: [M, T, v,
/// k = ½|u|², u_x, u_y, u_z] (the velocity last, so that the carried quantities are a prefix
/// when velocity components along unresolved axes are not carried; k is always the full
/// ½|u|²). Returns whether a cell has a velocity component past the packed ones that is not
/// zero.
fn pack_row<const Q: usize>(lag: &LagrangianCells, start: usize, out: &mut [[f64; Q]]) -> bool {
    let cells = start..start + out.len();
    let state = lag.mass[cells.clone()]
        .iter()
        .zip(&lag.temp[cells.clone()])
        .zip(&lag.sp_vol[cells.clone()])
        .zip(&lag.vel[cells]);
    let mut any = false;
    for (p, (((&m, &t), &v), u)) in out.iter_mut().zip(state) {
        let mut q = [0.0; Q];
        q[..VEL].copy_from_slice(&[m, t, v, 0.5 * u.length_squared()]);
        let u = u.to_array();
        q[VEL..].copy_from_slice(&u[..Q - VEL]);
        for x in &u[Q - VEL..] {
            any |= *x != 0.0;
        }
        *p = q;
    }
    any
}

/// Index of u_x in the packed quantities.
const VEL: usize = 4;

/// Limited slope of a cell (increment per cell width) from its neighbours along the axis.
/// The face extrapolations q_c + g/(2a) (upper face) and q_c − g/(2b) (lower face) must stay
/// within [min, max] of the three cells; `a`, `b` are the inverse weights the compatible flux
/// puts on the slope (M_face/M_c, 1 for the mass itself), passed as `a2` = 2a and `nb2` = −2b.
/// Without division: for g > 0, φg = min(g, 2a(q_max − q_c), 2b(q_c − q_min)), and
/// symmetrically for g < 0.
#[inline(always)]
fn limited(qm: f64, qc: f64, qp: f64, a2: f64, nb2: f64) -> f64 {
    let g = 0.5 * (qp - qm);
    let (dp, dm) = (qp - qc, qm - qc);
    // q_max − q_c ≥ 0 and q_min − q_c ≤ 0
    let up = max(max(dp, dm), 0.0);
    let dn = min(min(dp, dm), 0.0);
    // branch-free: lo ≤ 0 ≤ hi, so clamping g to [lo, hi] picks the bound of its sign
    let hi = min(a2 * up, nb2 * dn);
    let lo = max(a2 * dn, nb2 * up);
    min(max(g, lo), hi)
}

/// [`limited`] with unit weights (the mass): the bounds are ±h, h = 2 min(q_max − q_c,
/// q_c − q_min) (the monotonised-central limiter).
#[inline(always)]
fn limited_unit(qm: f64, qc: f64, qp: f64) -> f64 {
    let g = 0.5 * (qp - qm);
    let (dp, dm) = (qp - qc, qm - qc);
    let h = 2.0 * min(max(max(dp, dm), 0.0), max(-min(dp, dm), 0.0));
    min(max(g, -h), h)
}

/// [`limited`] for the packed quantities at once with the weights of the cell: the same
/// branch-free arithmetic for each (LLVM vectorises it across pairs of cells of a row,
/// `minpd`/`maxpd`). The mass slope `gm` is limited on its own first, since the weights
/// depend on it, and is lane 0 of the result.
#[inline(always)]
fn limited_all<const Q: usize>(
    qm: &[f64; Q],
    qc: &[f64; Q],
    qp: &[f64; Q],
    a2: f64,
    nb2: f64,
    gm: f64,
) -> [f64; Q] {
    let mut g = [0.0; Q];
    g[0] = gm;
    for q in 1..Q {
        g[q] = limited(qm[q], qc[q], qp[q], a2, nb2);
    }
    g
}

/// Does a cell's new state pass the advection's quick test: M > 0, 0 < T < ∞, |u|² < ∞
/// (not finite if u is not, or if it overflows) and an outflow Courant number ≤ 1? With
/// T > 0, T and |u|² are finite iff max(T, |u|²) < ∞ (a NaN |u|² is the max, a NaN T fails
/// T > 0): two comparisons fewer than testing each.
#[inline(always)]
fn looks_healthy(m: f64, t: f64, u2: f64, out_c: f64) -> bool {
    (m > 0.0) & (t > 0.0) & (max(t, u2) < f64::INFINITY) & (out_c <= 1.0)
}

/// max by one comparison (a single `maxsd`; `f64::max` adds NaN handling the limiter does
/// not need: a NaN state is caught by the health check after the step either way).
#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// min by one comparison (see [`max`]).
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// A piece's ring of rows of packed quantities (the first `Q` of [M, T, v, ½|u|², u_x,
/// u_y, u_z] of every storage cell of a row, ghosts included; M at its half-step density for
/// a single material), packed from the Lagrangian state when a row is first needed: the row
/// starting at flat index r sits in slot (r / row) mod (ring rows).
struct PrimRing<'a, const Q: usize> {
    prim: &'a mut [[f64; Q]],
    /// The row each slot holds (`usize::MAX`: none).
    held: &'a mut [usize],
    row: usize,
    /// Has a packed cell a velocity component past the packed ones (along an axis the grid
    /// does not resolve) that is not zero?
    transverse: bool,
}

impl<'a, const Q: usize> PrimRing<'a, Q> {
    /// The ring of a piece's packed rows `prim` and their `held` rows, holding no row.
    fn of(prim: &'a mut [f64], held: &'a mut [usize], l: &Layout) -> Self {
        let row = l.row();
        held.fill(usize::MAX);
        let prim = &mut prim.as_chunks_mut::<Q>().0[..held.len() * row];
        Self {
            prim,
            held,
            row,
            transverse: false,
        }
    }

    /// First cell of the slot of row `r`.
    #[inline]
    fn slot(&self, r: usize) -> usize {
        (r / self.row) % self.held.len() * self.row
    }

    /// The packed quantities of the row starting at `r` (held).
    #[inline]
    fn at(&self, r: usize) -> &[[f64; Q]] {
        let s = self.slot(r);
        &self.prim[s..s + self.row]
    }

    /// Make the ring hold the packed quantities of the row starting at `r`.
    #[inline(always)]
    fn hold(&mut self, ctx: &MaterialPass, r: usize) {
        let s = self.slot(r);
        if self.held[s / self.row] == r {
            return;
        }
        self.held[s / self.row] = r;
        let out = &mut self.prim[s..s + self.row];
        self.transverse |= pack_row::<Q>(ctx.lag, r, out);
        if let Some(h) = &ctx.half_step {
            for (i, p) in out.iter_mut().enumerate() {
                p[0] *= h.density_factor(ctx.l, r + i);
            }
            if let Some(donors) = ctx.donors {
                for_rank_face_ghosts(ctx.l, donors, r, |i| {
                    out[i][0] = ctx.lag.mass[r + i] * donors.factor[r + i];
                });
            }
        }
    }
}

/// Calls `f(i)` for the cells `r + i` of the row starting at `r` that are ghost cells across a
/// rank face and donors of a flux into the block: the x ghosts of an interior row, and the
/// interior cells of a ghost row along y (z) of interior cells along the other axes.
#[inline]
fn for_rank_face_ghosts(l: &Layout, donors: &RankFaceDonors, r: usize, mut f: impl FnMut(usize)) {
    let (j, k) = l.row_jk(r);
    if l.interior_row(j, k) {
        if donors.rank_face[0] {
            f(0);
        }
        if donors.rank_face[1] {
            f(l.n[0] + 1);
        }
        return;
    }
    let (d, x) = if l.inside(1, j) { (2, k) } else { (1, j) };
    if !l.inside(3 - d, if d == 2 { j } else { k }) {
        return;
    }
    if donors.rank_face[2 * d + usize::from(x > 0)] {
        for i in l.interior_i() {
            f(i);
        }
    }
}

/// The face velocities and Δt/Δx of a single material, for the donor mass at its density
/// half-way through the Lagrangian phase (see the module doc).
struct HalfStep<'a> {
    fvel: &'a [Vec<f64>; 3],
    courant: [f64; 3],
}

impl HalfStep<'_> {
    /// 1/(1 + ½ Σ_d Δt (u_d+ − u_d−)/Δx_d) of an interior cell `c`; 1 for a ghost (its state
    /// is the boundary's, with no Lagrangian phase).
    #[inline(always)]
    fn density_factor(&self, l: &Layout, c: usize) -> f64 {
        density_factor(l, self.fvel, self.courant, c)
    }
}

/// 1/(1 + ½ Σ_d Δt (u_d+ − u_d−)/Δx_d) of an interior cell `c` (`courant` = Δt/Δx per axis);
/// 1 for a ghost (its state is the boundary's, with no Lagrangian phase).
#[inline(always)]
pub fn density_factor(l: &Layout, fvel: &[Vec<f64>; 3], courant: [f64; 3], c: usize) -> f64 {
    let i = c % l.row();
    let (j, k) = l.row_jk(c - i);
    if !(l.interior_row(j, k) && l.inside(0, i)) {
        return 1.0;
    }
    let mut change = 0.0;
    for d in 0..l.dim {
        change += courant[d] * (fvel[d][c + l.stride[d]] - fvel[d][c]);
    }
    1.0 / (1.0 + 0.5 * change)
}

/// The limited slope along axis `d` of the packed quantities of cell `c` (a cell next to a
/// rank face), as the flux pass forms it: the three cells packed from the Lagrangian state,
/// a single fluid's donor mass scaled by the half-step density factor (`factor` holds those
/// of the ghost cells across rank faces, 1 elsewhere).
pub fn packed_slope(
    l: &Layout,
    lag: &LagrangianCells,
    fvel: &[Vec<f64>; 3],
    courant: [f64; 3],
    factor: &[f64],
    single: bool,
    d: usize,
    c: usize,
) -> [f64; NQ] {
    let packed = |c: usize| {
        let mut q = [[0.0; NQ]];
        pack_row::<NQ>(lag, c, &mut q);
        if single {
            let i = c % l.row();
            let (j, k) = l.row_jk(c - i);
            q[0][0] *= if l.interior_row(j, k) && l.inside(0, i) {
                density_factor(l, fvel, courant, c)
            } else {
                factor[c]
            };
        }
        q[0]
    };
    let s = l.stride[d];
    let (qm, qc, qp) = (packed(c - s), packed(c), packed(c + s));
    cell_gradient::<NQ>(&qm, &qc, &qp, 1.0 / qc[0])
}

/// Rows from a cell to its upper neighbour along the last active axis (the distance the
/// gradients are formed ahead of the flux sweep): a z-plane in 3D, one row below.
fn lead_rows(l: &Layout) -> usize {
    if l.dim == 3 { l.dims[1] } else { 1 }
}

/// Rows in a piece's ring of gradients: the rows of two leads (the row of a cell and the one
/// of its upper neighbour along every axis), one row in 1D.
fn ring_rows(l: &Layout) -> usize {
    if l.dim == 1 { 1 } else { 2 * lead_rows(l) }
}

/// Rows in a piece's ring of packed quantities: four leads (a row is packed two leads ahead
/// of the flux sweep, for the gradients of the row one lead ahead, and read until the sweep
/// has passed it; at a piece's start the lower-face fluxes reach two leads back), one row
/// in 1D.
fn prim_ring_rows(l: &Layout) -> usize {
    if l.dim == 1 { 1 } else { 4 * lead_rows(l) }
}

/// Parallel pieces of the flux pass: at least [`MIN_LEN`] cells and 8 leads each (the
/// first lead of a piece forms its gradients and lower-face fluxes again), at most
/// [`ADVECTION_PIECES`].
pub fn piece_count(l: &Layout) -> usize {
    let rows = l.len() / l.row();
    let per_piece = MIN_LEN.max(8 * lead_rows(l) * l.row());
    (l.len() / per_piece).clamp(1, ADVECTION_PIECES).min(rows)
}

/// The work rows of the `pieces` pieces of the flux pass (`second`: with gradients); the
/// pass is cut into as many pieces (at most one per row; results do not depend on the cut).
pub fn piece_work(l: &Layout, second: bool, pieces: usize) -> Vec<AdvectionPiece> {
    let row = NQ * l.row();
    let ring = ring_rows(l);
    let piece = AdvectionPiece {
        grad: [0, 1, 2].map(|d| {
            if second && d < l.dim {
                vec![0.0; ring * row]
            } else {
                Vec::new()
            }
        }),
        grad_row: vec![usize::MAX; ring],
        prim: vec![0.0; prim_ring_rows(l) * row],
        prim_row: vec![usize::MAX; prim_ring_rows(l)],
        flux_y: if l.dim >= 2 {
            vec![0.0; row]
        } else {
            Vec::new()
        },
        flux_z: if l.dim == 3 {
            vec![0.0; l.dims[1] * row]
        } else {
            Vec::new()
        },
    };
    vec![piece; pieces.clamp(1, l.len() / l.row())]
}

/// Limited gradient of the packed quantities of a cell from its neighbours `qm`, `qp` along
/// one axis (`inv_mc` = 1/M_c): the mass slope first, then the others with the weights
/// M_face/M_c it gives the upper and lower faces.
#[inline(always)]
fn cell_gradient<const Q: usize>(
    qm: &[f64; Q],
    qc: &[f64; Q],
    qp: &[f64; Q],
    inv_mc: f64,
) -> [f64; Q] {
    let gm = limited_unit(qm[0], qc[0], qp[0]);
    let a = 1.0 + 0.5 * gm * inv_mc;
    let b = 1.0 - 0.5 * gm * inv_mc;
    limited_all::<Q>(qm, qc, qp, 2.0 * a, -(2.0 * b), gm)
}

/// A row of packed quantities and its neighbour rows along y and z (`m[d]` below, `p[d]`
/// above; empty for x and inactive axes).
struct Around<'a, const Q: usize> {
    c: &'a [[f64; Q]],
    m: [&'a [[f64; Q]]; 3],
    p: [&'a [[f64; Q]]; 3],
}

/// Limited gradients along `axes` of the interior cells of an interior row (`rows`: its
/// packed quantities and neighbour rows) into `out[d]` (indexed by i): in tiles, 1/M_c of
/// the tile's cells first (the divisions overlap), then the slopes along each axis with the
/// cells, their neighbours and the slopes as zipped slices (no bounds checks).
#[inline(always)]
fn row_gradients<const Q: usize>(
    l: &Layout,
    rows: &Around<Q>,
    axes: std::ops::Range<usize>,
    out: &mut [&mut [[f64; Q]]; 3],
) {
    let range = l.interior_i();
    let mut inv_m = [0.0; TILE];
    let mut t0 = range.start;
    while t0 < range.end {
        let nt = TILE.min(range.end - t0);
        let qc_tile = &rows.c[t0..t0 + nt];
        for (inv, qc) in inv_m.iter_mut().zip(qc_tile) {
            *inv = 1.0 / qc[0];
        }
        for d in axes.clone() {
            let (qm, qp) = if d == 0 {
                (&rows.c[t0 - 1..t0 - 1 + nt], &rows.c[t0 + 1..t0 + 1 + nt])
            } else {
                (&rows.m[d][t0..t0 + nt], &rows.p[d][t0..t0 + nt])
            };
            let cells = qc_tile.iter().zip(&inv_m[..nt]);
            let g = &mut out[d][t0..t0 + nt];
            for (g, ((qc, &inv_mc), (qm, qp))) in g.iter_mut().zip(cells.zip(qm.iter().zip(qp))) {
                *g = cell_gradient::<Q>(qm, qc, qp, inv_mc);
            }
        }
        t0 += nt;
    }
}

/// A piece's ring of gradient rows: the row starting at flat index r sits in slot
/// (r / row) mod (ring rows).
struct GradRing<'a, const Q: usize> {
    grad: [&'a mut [[f64; Q]]; 3],
    /// The row each slot holds (`usize::MAX`: none).
    held: &'a mut [usize],
    row: usize,
    /// The piece's cells: a row outside is only read as the y (z) neighbour of the piece's
    /// rows, so its x gradients are not formed.
    piece: std::ops::Range<usize>,
}

impl<'a, const Q: usize> GradRing<'a, Q> {
    /// The ring of the gradient rows `grad` and their `held` rows of the piece of cells
    /// `piece`, holding no row.
    fn of(
        grad: &'a mut [Vec<f64>; 3],
        held: &'a mut [usize],
        l: &Layout,
        piece: std::ops::Range<usize>,
    ) -> Self {
        let row = l.row();
        held.fill(usize::MAX);
        let cells = held.len() * row;
        let [a, b, c] = grad;
        let view = |v: &'a mut Vec<f64>| {
            let v = v.as_chunks_mut::<Q>().0;
            let n = cells.min(v.len());
            &mut v[..n]
        };
        Self {
            grad: [view(a), view(b), view(c)],
            held,
            row,
            piece,
        }
    }

    /// First cell of the slot of row `r`.
    #[inline]
    fn slot(&self, r: usize) -> usize {
        (r / self.row) % self.held.len() * self.row
    }

    /// The gradients along axis `d` of the row starting at `r` (held).
    #[inline]
    fn at(&self, d: usize, r: usize) -> &[[f64; Q]] {
        let s = self.slot(r);
        &self.grad[d][s..s + self.row]
    }

    /// Make the ring hold the gradients of the row starting at `r`, every active axis for an
    /// interior row of the piece, those along y (z) for one outside it; for a row of ghosts along y (z) of interior cells along the other axes,
    /// the gradients along y (z) the ghost cells have: those of the opposite interior row
    /// across a periodic face, zero otherwise (first-order inflow from a ghost donor).
    #[inline(always)]
    fn hold<const DIM: usize>(&mut self, ctx: &MaterialPass, prims: &mut PrimRing<Q>, r: usize) {
        let (l, bcs) = (ctx.l, ctx.bcs);
        let s = self.slot(r);
        let slot = s / self.row;
        if self.held[slot] == r {
            return;
        }
        self.held[slot] = r;
        let row = self.row;
        let [a, b, c] = &mut self.grad;
        let mut out = [a, b, c].map(|g| {
            let n = g.len().min(s + row);
            &mut g[s.min(n)..n]
        });
        let (j, k) = l.row_jk(r);
        if l.interior_row(j, k) {
            let rows = around::<Q>(ctx, prims, r, 1..DIM);
            if !self.piece.contains(&r) {
                row_gradients::<Q>(l, &rows, 1..DIM, &mut out);
                return;
            }
            row_gradients::<Q>(l, &rows, 0..DIM, &mut out);
            // the x ghosts of the row
            let n = l.n[0];
            let periodic = |upper: usize| bcs[upper] == FaceBc::Periodic;
            let gx = &mut *out[0];
            gx[0] = if periodic(0) { gx[n] } else { [0.0; Q] };
            gx[n + 1] = if periodic(1) { gx[1] } else { [0.0; Q] };
            if let Some(donors) = ctx.donors {
                for (slot, i) in [(0, 0), (1, n + 1)] {
                    if donors.rank_face[slot] {
                        gx[i] = prefix(&donors.slope[0][r + i]);
                    }
                }
            }
            return;
        }
        let (d, x) = if l.inside(1, j) { (2, k) } else { (1, j) };
        let upper = usize::from(x > 0);
        if bcs[2 * d + upper] == FaceBc::Periodic {
            let partner = if upper == 1 { 1 } else { l.n[d] };
            let across = r + partner * l.stride[d] - x * l.stride[d];
            let rows = around::<Q>(ctx, prims, across, d..d + 1);
            row_gradients::<Q>(l, &rows, d..d + 1, &mut out);
        } else if let Some(donors) = ctx.donors.filter(|dn| dn.rank_face[2 * d + upper]) {
            for i in l.interior_i() {
                out[d][i] = prefix(&donors.slope[d][r + i]);
            }
        } else {
            out[d][l.interior_i()].fill([0.0; Q]);
        }
    }
}

/// The first `Q` of the packed quantities' slopes.
#[inline(always)]
fn prefix<const Q: usize>(g: &[f64; NQ]) -> [f64; Q] {
    std::array::from_fn(|q| g[q])
}

/// The packed row starting at `r` and its neighbour rows along `axes` (y, z), held.
fn around<'p, const Q: usize>(
    ctx: &MaterialPass,
    prims: &'p mut PrimRing<Q>,
    r: usize,
    axes: std::ops::Range<usize>,
) -> Around<'p, Q> {
    let s = ctx.l.stride;
    prims.hold(ctx, r);
    for d in axes.clone() {
        prims.hold(ctx, r - s[d]);
        prims.hold(ctx, r + s[d]);
    }
    let prims = &*prims;
    let nb = |up: bool| {
        [0, 1, 2].map(|d| {
            if axes.contains(&d) {
                prims.at(if up { r + s[d] } else { r - s[d] })
            } else {
                &[][..]
            }
        })
    };
    Around {
        c: prims.at(r),
        m: nb(false),
        p: nb(true),
    }
}

/// The gradient of cell `i` of a row of gradients; `zero` at first order (which keeps none).
#[inline(always)]
fn grad_at<'a, const Q: usize, const SECOND: bool>(
    g: &'a [[f64; Q]],
    i: usize,
    zero: &'a [f64; Q],
) -> &'a [f64; Q] {
    if SECOND { &g[i] } else { zero }
}

/// The `n` cells of a row from `from` on (a row with none stays empty).
#[inline(always)]
fn tile_of<const Q: usize>(a: &[[f64; Q]], from: usize, n: usize) -> &[[f64; Q]] {
    if a.is_empty() { a } else { &a[from..from + n] }
}

/// Fluxes (mass, then mass-weighted q for q = 1..Q) through a face with Courant number `f`
/// between the cells with packed quantities `q_lo` (lower side) and `q_hi`, with limited
/// gradients `g_lo`, `g_hi` along the face normal. `SECOND`: second order (first order
/// reads no gradient).
#[inline(always)]
fn face_flux<const Q: usize, const SECOND: bool>(
    f: f64,
    q_lo: &[f64; Q],
    q_hi: &[f64; Q],
    g_lo: &[f64; Q],
    g_hi: &[f64; Q],
) -> [f64; Q] {
    let (q, g, s) = if f >= 0.0 {
        (q_lo, g_lo, 0.5 * (1.0 - f))
    } else {
        (q_hi, g_hi, -0.5 * (1.0 + f))
    };
    let g = if SECOND { g } else { &[0.0; Q] };
    let md = q[0];
    let ms = md + g[0] * s;
    let mut out = [0.0; Q];
    // F_q = f (M_s q_D + M_D g_q s) with the two weights formed once per face
    let (w_q, w_g) = (f * ms, f * md * s);
    out[0] = w_q;
    for k in 1..Q {
        out[k] = w_q * q[k] + w_g * g[k];
    }
    out
}

/// What step 12 reads and writes of each fluid (the rank-face donors on several ranks only).
type FluidAdvectionItem = (
    &'static FluidEos,
    &'static FaceVelocity,
    &'static LagrangianCells,
    &'static mut CellFields,
    &'static mut AdvectionScratch,
    Option<&'static RankFaceDonors>,
);

/// Step 12 for every fluid material.
pub fn advect_fluids(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    clock: Res<SimClock>,
    bcs: Res<Boundaries>,
    flag: Res<HealthFlag>,
    mut q: Query<FluidAdvectionItem>,
) {
    let flag = &*flag;
    let l = Layout::new(&grid.0);
    let dt = clock.dt;
    let courant = [0, 1, 2].map(|d| dt / l.dx[d]);
    for (eos, fv, lag, mut cf, mut scratch, donors) in q.iter_mut() {
        let inv_cv = 1.0 / eos.cv();
        let second = cfg.order == 2;
        let scratch = &mut *scratch;
        if scratch.pieces.is_empty() || (second && scratch.pieces[0].grad[0].is_empty()) {
            // work rows of a scratch not made by the scene set-up (allocated once)
            scratch.pieces = piece_work(&l, second, piece_count(&l));
        }
        // 4 + D quantities: velocity components along unresolved axes that are zero in every
        // cell (the usual 1D/2D case) are neither packed nor advected and stay exactly zero;
        // if one is not zero anywhere (detected while packing), the pass is made again with
        // all 7 carried (its health check on its own flag, raised only if it stands)
        let (first_flag, transverse) = (HealthFlag::default(), HealthFlag::default());
        let planned = if l.dim < 3 { VEL + l.dim } else { NQ };
        let mut ctx = MaterialPass {
            l: &l,
            bcs: &bcs.0,
            courant,
            inv_cv,
            density_energy: (cfg.n_mat == 1 && eos.p_inf() != 0.0).then_some((eos, l.vol)),
            flag: if planned < NQ { &first_flag } else { flag },
            transverse: &transverse,
            fvel: &fv.vel,
            lag,
            half_step: (cfg.n_mat == 1).then_some(HalfStep {
                fvel: &fv.vel,
                courant,
            }),
            donors,
        };
        let cells = &mut *cf;
        advect_carried(&ctx, planned, second, scratch, cells);
        if planned < NQ && transverse.take() {
            ctx.flag = flag;
            advect_carried(&ctx, NQ, second, scratch, cells);
        } else if first_flag.take() {
            flag.raise();
        }
        fill_state_ghosts(&l, &bcs.0, eos, cfg.gravity, StateMut::of(&mut cf));
        // the tick the writes above gave the cell fields (this system's run)
        scratch.speed_tick = Some(cf.last_changed());
    }
}

/// Step 12, first: the ghost cells of the Lagrangian state every fluid's donor-cell fluxes
/// read, from the boundary conditions (before [`advect_fluids`]; rank faces are filled by
/// exchange after this).
pub fn lagrangian_ghosts(
    cfg: Res<IceConfig>,
    grid: Res<GridRes>,
    bcs: Res<Boundaries>,
    mut q: Query<(&FluidEos, &mut LagrangianCells, &CellFields)>,
) {
    let l = Layout::new(&grid.0);
    for (eos, mut lag, cf) in q.iter_mut() {
        let LagrangianCells {
            mass,
            vel,
            temp,
            sp_vol,
        } = &mut *lag;
        fill_state_ghosts(
            &l,
            &bcs.0,
            eos,
            cfg.gravity,
            StateMut {
                mass,
                vel,
                temp,
                sp_vol,
                vol_frac: &cf.vol_frac,
            },
        );
    }
}

/// Step 12 for one material carrying the first `carried` quantities (`second`: second
/// order).
fn advect_carried(
    ctx: &MaterialPass,
    carried: usize,
    second: bool,
    scratch: &mut AdvectionScratch,
    cells: &mut CellFields,
) {
    match (carried, ctx.l.dim, second) {
        (5, _, true) => advect_material::<5, 1, true>(ctx, scratch, cells),
        (6, _, true) => advect_material::<6, 2, true>(ctx, scratch, cells),
        (_, 1, true) => advect_material::<NQ, 1, true>(ctx, scratch, cells),
        (_, 2, true) => advect_material::<NQ, 2, true>(ctx, scratch, cells),
        (_, _, true) => advect_material::<NQ, 3, true>(ctx, scratch, cells),
        (5, _, false) => advect_material::<5, 1, false>(ctx, scratch, cells),
        (6, _, false) => advect_material::<6, 2, false>(ctx, scratch, cells),
        (_, 1, false) => advect_material::<NQ, 1, false>(ctx, scratch, cells),
        (_, 2, false) => advect_material::<NQ, 2, false>(ctx, scratch, cells),
        (_, _, false) => advect_material::<NQ, 3, false>(ctx, scratch, cells),
    }
}

/// What the advection of one material reads.
struct MaterialPass<'a> {
    l: &'a Layout,
    bcs: &'a [FaceBc; 6],
    /// Δt/Δx per axis.
    courant: [f64; 3],
    inv_cv: f64,
    /// A single fluid whose internal energy depends on density (e = e(ρ, T), p∞ ≠ 0), with
    /// the cell volume: its state after advection is (ρ = M/V, T(ρ, e)) (see
    /// [`advect_fluids`]); `None` keeps T as advected.
    density_energy: Option<(&'a FluidEos, f64)>,
    flag: &'a HealthFlag,
    /// Raised if a packed cell has a velocity component not carried that is not zero.
    transverse: &'a HealthFlag,
    /// Face velocities per axis.
    fvel: &'a [Vec<f64>; 3],
    /// The Lagrangian state the quantities are packed from.
    lag: &'a LagrangianCells,
    /// A single material's half-step donor density (see the module doc).
    half_step: Option<HalfStep<'a>>,
    /// What the owners of the ghost cells across rank faces sent of them (several ranks).
    donors: Option<&'a RankFaceDonors>,
}

/// Step 12 for one material carrying the first `Q` packed quantities (the others are
/// velocity components along unresolved axes, zero in every cell: no flux moves them, and
/// they are set to zero), on a `DIM`-dimensional grid.
fn advect_material<const Q: usize, const DIM: usize, const SECOND: bool>(
    ctx: &MaterialPass,
    scratch: &mut AdvectionScratch,
    cf: &mut CellFields,
) {
    let l = ctx.l;
    let AdvectionScratch {
        pieces, row_speed, ..
    } = scratch;
    let CellFields {
        mass,
        vel,
        temp,
        sp_vol,
        sound_speed,
        ..
    } = cf;
    let sound_speed = &sound_speed[..];
    par_pieces(
        (
            &mut mass[..],
            &mut vel[..],
            &mut temp[..],
            &mut sp_vol[..],
            PerRow {
                rows: &mut row_speed[..],
                row: l.row(),
            },
        ),
        l.len(),
        l.row(),
        pieces,
        #[inline(always)]
        |off, (mo, uo, to, vo, speeds), piece: &mut AdvectionPiece| {
            let out = PieceOut {
                mass: mo,
                vel: uo,
                temp: to,
                sp_vol: vo,
                speeds: speeds.rows,
            };
            advect_piece::<Q, DIM, SECOND>(ctx, sound_speed, off, out, piece);
        },
    );
}

/// The new primitive state of the cells of one piece, and its rows' largest c + |u_d|.
struct PieceOut<'a> {
    mass: &'a mut [f64],
    vel: &'a mut [DVec3],
    temp: &'a mut [f64],
    sp_vol: &'a mut [f64],
    speeds: &'a mut [[f64; 3]],
}

/// The flux sweep over the rows of one piece (first cell `off`), row by row: the gradients
/// of the rows one lead ahead, the lower-face fluxes where the piece starts, then per tile of
/// the row the cells' sums and their conversion to primitives.
#[inline(always)]
fn advect_piece<const Q: usize, const DIM: usize, const SECOND: bool>(
    ctx: &MaterialPass,
    sound_speed: &[f64],
    off: usize,
    out: PieceOut,
    piece: &mut AdvectionPiece,
) {
    let MaterialPass {
        l,
        courant,
        inv_cv,
        density_energy,
        flag,
        fvel,
        lag,
        ..
    } = *ctx;
    // the cell's own M (the packed one may be its half-step value)
    let own_mass = &lag.mass[..];
    let PieceOut {
        mass: mo,
        vel: uo,
        temp: to,
        sp_vol: vo,
        speeds,
    } = out;
    let row = l.row();
    let stride = l.stride;
    let zero = [0.0; Q];
    let AdvectionPiece {
        grad,
        grad_row,
        prim,
        prim_row,
        flux_y,
        flux_z,
    } = piece;
    let mut prims = PrimRing::<Q>::of(prim, prim_row, l);
    let flux_y = &mut flux_y.as_chunks_mut::<Q>().0[..if DIM >= 2 { row } else { 0 }];
    let flux_z = &mut flux_z.as_chunks_mut::<Q>().0[..if DIM == 3 { l.dims[1] * row } else { 0 }];
    let mut ring = GradRing::<Q>::of(grad, grad_row, l, off..off + mo.len());
    // Σ of the cell and its fluxes, and the outflow Courant number, per tile cell
    let mut sums = [[0.0; Q]; TILE];
    let mut outflow = [0.0; TILE];
    let range = l.interior_i();
    l.rows(
        off,
        mo.len(),
        #[inline(always)]
        |start, j, k| {
            if !l.interior_row(j, k) {
                return;
            }
            // the lower-face fluxes along y (z) of this row were stored by the previous row
            // (plane) if that one is interior and in this piece
            let jk = [j, k];
            let reuse =
                [1, 2].map(|d| d < DIM && start >= off + stride[d] && l.inside(d, jk[d - 1] - 1));
            if SECOND {
                ring.hold::<DIM>(ctx, &mut prims, start);
            }
            let fz_row = if DIM == 3 {
                j * row..(j + 1) * row
            } else {
                0..0
            };
            for d in 1..DIM {
                if reuse[d - 1] {
                    continue;
                }
                let s = stride[d];
                if SECOND {
                    ring.hold::<DIM>(ctx, &mut prims, start - s);
                }
                let buf = if d == 1 {
                    &mut flux_y[..]
                } else {
                    &mut flux_z[fz_row.clone()]
                };
                prims.hold(ctx, start - s);
                prims.hold(ctx, start);
                let (pm, pc) = (prims.at(start - s), prims.at(start));
                let (gm, gc) = if SECOND {
                    (ring.at(d, start - s), ring.at(d, start))
                } else {
                    (&[][..], &[][..])
                };
                for i in range.clone() {
                    let f = fvel[d][start + i] * courant[d];
                    buf[i] = face_flux::<Q, SECOND>(
                        f,
                        &pm[i],
                        &pc[i],
                        grad_at::<Q, SECOND>(gm, i, &zero),
                        grad_at::<Q, SECOND>(gc, i, &zero),
                    );
                }
            }
            if SECOND {
                for d in 1..DIM {
                    ring.hold::<DIM>(ctx, &mut prims, start + stride[d]);
                }
            }
            prims.hold(ctx, start);
            for d in 1..DIM {
                prims.hold(ctx, start + stride[d]);
            }
            let pc = prims.at(start);
            let up = [0, 1, 2].map(|d| {
                if d > 0 && d < DIM {
                    prims.at(start + stride[d])
                } else {
                    pc
                }
            });
            let none: &[[f64; Q]] = &[];
            let gc = [0, 1, 2].map(|d| {
                if SECOND && d < DIM {
                    ring.at(d, start)
                } else {
                    none
                }
            });
            let gp = [0, 1, 2].map(|d| {
                if SECOND && d > 0 && d < DIM {
                    ring.at(d, start + stride[d])
                } else {
                    none
                }
            });
            let [buf_y, buf_z] = [&mut flux_y[..], &mut flux_z[fz_row]];
            // the row's largest c + |u_d| per axis (NaN skipped, as by the time step)
            let mut w = [0.0f64; 3];
            // x fluxes: the upper face of one cell is the lower face of the next
            let first = range.start;
            // Courant number of the lower x face
            let mut cx_lo = fvel[0][start + first] * courant[0];
            let mut f_x_lo = {
                let (gl, gh) = (
                    grad_at::<Q, SECOND>(gc[0], first - 1, &zero),
                    grad_at::<Q, SECOND>(gc[0], first, &zero),
                );
                face_flux::<Q, SECOND>(cx_lo, &pc[first - 1], &pc[first], gl, gh)
            };
            // tiles of the row: the fluxes and sums of a tile first, then the conversions to
            // primitives, whose divisions then overlap
            let mut t0 = range.start;
            while t0 < range.end {
                let n = TILE.min(range.end - t0);
                let base = start + t0;
                // the tile's cells, neighbours, gradients, face velocities and stored fluxes as
                // slices of the tile's length (no bounds checks in the loop)
                let cut = |a, from| tile_of::<Q>(a, from, n);
                let (q_t, q_right) = (&pc[t0..t0 + n], &pc[t0 + 1..t0 + 1 + n]);
                let (gx_t, gx_right) = (cut(gc[0], t0), cut(gc[0], t0 + 1));
                let own_t = &own_mass[base..base + n];
                let fx_hi = &fvel[0][base + 1..base + 1 + n];
                let up_t = [1, 2].map(|d| if d < DIM { cut(up[d], t0) } else { none });
                let g_t = [1, 2].map(|d| cut(gc[d], t0));
                let gp_t = [1, 2].map(|d| cut(gp[d], t0));
                let f_lo_t = [1, 2].map(|d| {
                    if d < DIM {
                        &fvel[d][base..base + n]
                    } else {
                        &[][..]
                    }
                });
                let f_hi_t = [1, 2].map(|d| {
                    if d < DIM {
                        &fvel[d][base + stride[d]..base + stride[d] + n]
                    } else {
                        &[][..]
                    }
                });
                let bufs = [
                    if DIM >= 2 {
                        &mut buf_y[t0..t0 + n]
                    } else {
                        &mut [][..]
                    },
                    if DIM == 3 {
                        &mut buf_z[t0..t0 + n]
                    } else {
                        &mut [][..]
                    },
                ];
                for ti in 0..n {
                    let qc = &q_t[ti];
                    // the cell's own M (the packed one may be its half-step value)
                    let m_c = own_t[ti];
                    let mut acc = [0.0; Q];
                    acc[0] = m_c;
                    for q in 1..Q {
                        acc[q] = m_c * qc[q];
                    }
                    let cx_hi = fx_hi[ti] * courant[0];
                    let f_x_hi = {
                        let (gl, gh) = (
                            grad_at::<Q, SECOND>(gx_t, ti, &zero),
                            grad_at::<Q, SECOND>(gx_right, ti, &zero),
                        );
                        face_flux::<Q, SECOND>(cx_hi, qc, &q_right[ti], gl, gh)
                    };
                    // outflow Courant number of the cell (the health check's CFL test)
                    let mut out_c = max(cx_hi, 0.0) - min(cx_lo, 0.0);
                    cx_lo = cx_hi;
                    for q in 0..Q {
                        acc[q] += f_x_lo[q] - f_x_hi[q];
                    }
                    f_x_lo = f_x_hi;
                    for d in 1..DIM {
                        let e = d - 1;
                        let (c_lo, c_hi) = (f_lo_t[e][ti] * courant[d], f_hi_t[e][ti] * courant[d]);
                        out_c += max(c_hi, 0.0) - min(c_lo, 0.0);
                        let f_lo = bufs[e][ti];
                        let f_hi = {
                            let (gl, gh) = (
                                grad_at::<Q, SECOND>(g_t[e], ti, &zero),
                                grad_at::<Q, SECOND>(gp_t[e], ti, &zero),
                            );
                            face_flux::<Q, SECOND>(c_hi, qc, &up_t[e][ti], gl, gh)
                        };
                        bufs[e][ti] = f_hi;
                        for q in 0..Q {
                            acc[q] += f_lo[q] - f_hi[q];
                        }
                    }
                    (sums[ti], outflow[ti]) = (acc, out_c);
                }
                let mut ok_all = true;
                let r0 = base - off;
                let tile = sums[..n].iter().zip(&outflow[..n]);
                let outs = mo[r0..r0 + n]
                    .iter_mut()
                    .zip(&mut uo[r0..r0 + n])
                    .zip(&mut to[r0..r0 + n])
                    .zip(&mut vo[r0..r0 + n])
                    .zip(&sound_speed[base..base + n]);
                for ((acc, &out_c), ((((mo, uo), to), vo), &cs)) in tile.zip(outs) {
                    let m = acc[0];
                    let inv = 1.0 / m;
                    // components not carried are set to exactly zero
                    let mut mom = [0.0; 3];
                    mom[..Q - VEL].copy_from_slice(&acc[VEL..Q]);
                    let u = DVec3::from_array(mom) * inv;
                    let u2 = u.length_squared();
                    // Kinetic energy the momentum remap dissipates, returned as heat:
                    // ΔK = (advected M·½|u|²) − ½ M_new |u_new|² (≥ 0 for donor cell).
                    let dissipated = acc[3] - 0.5 * m * u2;
                    let mut t = (acc[1] + dissipated * inv_cv) * inv;
                    let mut v = acc[2] * inv;
                    if let Some((eos, vol)) = density_energy {
                        // e = e(1/v, T) is what M T and M v carried; the cell's one fluid fills
                        // it: ρ = M/V, T = T(ρ, e)
                        let e = eos.internal_energy(1.0 / v, t);
                        v = vol * inv;
                        t = eos.temperature(m / vol, e);
                    }
                    (*mo, *uo, *to, *vo) = (m, u, t, v);
                    for d in 0..3 {
                        let x = cs + u[d].abs();
                        if x > w[d] {
                            w[d] = x;
                        }
                    }
                    // the health check scans only if something looks wrong
                    ok_all &= looks_healthy(m, t, u2, out_c);
                }
                if !ok_all {
                    flag.raise();
                }
                t0 += n;
            }
            speeds[(start - off) / row] = w;
        },
    );
    if prims.transverse {
        ctx.transverse.raise();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quick health test is the plain one, M > 0, T > 0, T < ∞, |u|² < ∞ and outflow
    /// Courant number ≤ 1, for zeros, negatives, infinities and NaNs in every argument.
    #[test]
    fn quick_health_test_is_the_plain_one() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            2.0,
            1e308,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let mut failed = 0;
        for &m in &values {
            for &t in &values {
                for &u2 in &values {
                    for &out_c in &values {
                        let plain = m > 0.0
                            && t > 0.0
                            && t < f64::INFINITY
                            && u2 < f64::INFINITY
                            && out_c <= 1.0;
                        assert_eq!(
                            looks_healthy(m, t, u2, out_c),
                            plain,
                            "{m} {t} {u2} {out_c}"
                        );
                        failed += usize::from(!plain);
                    }
                }
            }
        }
        assert!(failed > 0 && failed < values.len().pow(4));
    }
}
