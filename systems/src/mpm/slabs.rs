//! Race-free, deterministic parallel particle → node scatter (used by the P2G of step 1 and
//! the internal force of step 8), without atomics and without `unsafe`.
//!
//! Particles are binned every step into slabs of `h` node planes along the last active axis
//! (a stable counting sort of particle indices by the first stencil plane, done in parallel
//! over fixed chunks of [`SORT_CHUNK`] particles: each chunk sorts its own indices by slab,
//! and slab s visits the chunks' slab-s runs in chunk order, i.e. its particles in ascending
//! index). Every slab scatters into its own local buffer covering its `h` planes plus the
//! `N − 1` planes of stencil overlap, all slabs in parallel. A node plane is then the sum of
//! the (at most two) slab buffers covering it, added in slab order. A buffer holds `W` values
//! per node (4: mass and momentum, or a force; 1 + 2D (8 in 3D): mass, momentum and internal
//! force in one scatter) and lives beside the binning, which all buffers share. Neither the
//! binning nor the sums depend on the thread count, so the result is bitwise identical for
//! any number of threads. All
//! buffers are allocated at setup (the particle count only changes if particles are added).

use super::shape::{ShapeGeom, Stencil, base_index};
use glam::DVec3;
use mpmice_engine::grid::Grid;
use rayon::prelude::*;

/// Particles per chunk of the parallel binning (fixed, so the binning never depends on the
/// thread count; a slab's particles come out in ascending index whatever the chunk, so the
/// sums do not depend on it either). 4096, not 16384: `bench-block` at n = 128 has 16 384
/// particles, which were one chunk binned on one thread, about a quarter of its step.
pub const SORT_CHUNK: usize = 4096;

/// Binning of one material's particles into slabs (shared by all slab buffers of the material).
#[derive(Clone, Debug)]
pub struct Slabs {
    /// Node planes owned by one slab (4, 8 or 16: a power of two, so binning is a shift).
    pub h: usize,
    /// Number of slabs.
    pub n_slabs: usize,
    /// Nodes per plane (flat stride of the last active axis).
    pub plane_size: usize,
    /// Node planes along the last active axis.
    pub n_planes: usize,
    /// The last active axis.
    pub last_axis: usize,
    /// Stencil width N (2 linear, 3 GIMP).
    pub width: usize,
    /// In-plane offset of the last stencil node relative to the first.
    pub span: usize,
    /// Bin of every particle: its slab (first stencil plane / h) in the high 32 bits, the
    /// in-plane offset of its first stencil node in the low 32 bits.
    pub keys: Vec<u64>,
    /// Whether `keys` matches the current positions (set by the grid → particle update).
    pub keys_valid: bool,
    /// Particle indices sorted by slab within each chunk of [`SORT_CHUNK`] particles (stable:
    /// ascending index within a slab).
    pub order: Vec<u32>,
    /// Chunk c's particles of slab s are `order[c·SORT_CHUNK + start[c·(n_slabs+1) + s]
    /// .. c·SORT_CHUNK + start[c·(n_slabs+1) + s + 1]]`.
    pub start: Vec<u32>,
    /// Per chunk and slab, the in-plane range of first stencil nodes `[min, max]`.
    pub chunk_extent: Vec<[usize; 2]>,
    /// Does slab s hold particles this step?
    pub used: Vec<bool>,
    /// In-plane node range `[lo, hi)` touched by slab s in the last scatter (only this range
    /// of its buffer planes is zeroed and valid).
    pub extent: Vec<[usize; 2]>,
}

impl Slabs {
    /// Buffers for `n_particles` particles on `grid` with stencil width `width`.
    pub fn new(grid: &Grid, width: usize, n_particles: usize) -> Self {
        let last_axis = grid.dim - 1;
        let n_planes = grid.node_dims()[last_axis];
        let plane_size = grid.node_stride(last_axis);
        // Slab height depends on the grid only (never on the thread count).
        let h = (n_planes / 32).clamp(4, 16).next_power_of_two().min(16);
        let bases = n_planes - width + 1;
        let n_slabs = bases.div_ceil(h);
        let span = (0..grid.dim)
            .filter(|&d| d != last_axis)
            .map(|d| (width - 1) * grid.node_stride(d))
            .sum();
        Self {
            span,
            h,
            n_slabs,
            plane_size,
            n_planes,
            last_axis,
            width,
            keys: vec![0; n_particles],
            keys_valid: false,
            order: vec![0; n_particles],
            start: vec![0; n_particles.div_ceil(SORT_CHUNK) * (n_slabs + 1)],
            chunk_extent: vec![[0, 0]; n_particles.div_ceil(SORT_CHUNK) * n_slabs],
            used: vec![false; n_slabs],
            extent: vec![[0, 0]; n_slabs],
        }
    }

    /// Entries of one slab's local buffer.
    #[inline]
    pub fn slab_len(&self) -> usize {
        (self.h + self.width - 1) * self.plane_size
    }

    /// A zeroed set of slab-local node buffers of `W` values per node (allocated at setup).
    pub fn buffer<const W: usize>(&self) -> Vec<[f64; W]> {
        vec![[0.0; W]; self.n_slabs * self.slab_len()]
    }

    /// [`Slabs::buffer`] with `w` values per node as one flat column (viewed as `[f64; w]`
    /// nodes with `as_chunks_mut`).
    pub fn flat_buffer(&self, w: usize) -> Vec<f64> {
        vec![0.0; self.n_slabs * self.slab_len() * w]
    }

    /// What computes a particle's slab (copyable, so it can be used while `keys` is borrowed).
    pub fn keyer(&self) -> Keyer {
        Keyer {
            h_shift: self.h.trailing_zeros(),
            last_axis: self.last_axis,
        }
    }

    /// Recompute every particle's slab (when the positions changed outside step 13).
    pub fn compute_keys<const D: usize, const N: usize>(&mut self, x: &[DVec3], g: &ShapeGeom) {
        if self.keys.len() != x.len() {
            self.keys.resize(x.len(), 0);
        }
        let keyer = self.keyer();
        self.keys
            .par_iter_mut()
            .zip(x.par_iter())
            .with_min_len(mpmice_engine::par::MIN_LEN)
            .for_each(|(k, x)| *k = keyer.key_of::<D, N>(*x, g));
        self.keys_valid = true;
    }

    /// Stable counting sort of the particle indices by slab, per chunk in parallel; then the
    /// per-slab occupancy and in-plane extent.
    pub fn sort(&mut self) {
        let n = self.keys.len();
        let ns = self.n_slabs;
        let n_chunks = n.div_ceil(SORT_CHUNK);
        if self.order.len() != n {
            self.order.resize(n, 0);
        }
        self.start.resize(n_chunks * (ns + 1), 0);
        self.chunk_extent.resize(n_chunks * ns, [0, 0]);
        self.keys
            .par_chunks(SORT_CHUNK)
            .zip(self.order.par_chunks_mut(SORT_CHUNK))
            .zip(self.start.par_chunks_mut(ns + 1))
            .zip(self.chunk_extent.par_chunks_mut(ns))
            .enumerate()
            .for_each(|(c, (((keys, order), start), extent))| {
                mpmice_engine::cpu::wide(
                    #[inline(always)]
                    || sort_chunk(c * SORT_CHUNK, keys, order, start, extent),
                );
            });
        for s in 0..ns {
            let (mut lo, mut hi, mut count) = (usize::MAX, 0, 0);
            for c in 0..n_chunks {
                let st = &self.start[c * (ns + 1)..(c + 1) * (ns + 1)];
                let k = st[s + 1] - st[s];
                if k > 0 {
                    let e = self.chunk_extent[c * ns + s];
                    lo = lo.min(e[0]);
                    hi = hi.max(e[1]);
                    count += k;
                }
            }
            self.used[s] = count > 0;
            self.extent[s] = if count > 0 {
                [lo, hi + self.span + 1]
            } else {
                [0, 0]
            };
        }
    }

    /// Scatter every particle into the slab buffers `local` (from [`Slabs::buffer`]), all
    /// slabs in parallel: `add(prep(p), S_ip, ∇S_ip, node)` adds particle p's contribution to
    /// the `W` values of each of its stencil nodes. `prep` computes a particle's per-particle
    /// factor once; `add` touches only the values it needs (the others stay zero).
    pub fn scatter<const D: usize, const N: usize, const W: usize, P>(
        &self,
        local: &mut [[f64; W]],
        g: &ShapeGeom,
        x: &[DVec3],
        prep: impl Fn(usize) -> P + Sync,
        add: impl Fn(&P, f64, DVec3, &mut [f64; W]) + Sync,
    ) {
        let slab_len = self.slab_len();
        debug_assert_eq!(self.last_axis, D - 1);
        let (h, last, ps) = (self.h, D - 1, self.plane_size);
        let used = &self.used;
        let bins = Bins {
            order: &self.order,
            start: &self.start,
            n_slabs: self.n_slabs,
        };
        let strides = g.strides;
        local
            .par_chunks_mut(slab_len)
            .zip(self.extent.par_iter())
            .enumerate()
            .for_each(|(s, (buf, &[lo, hi]))| {
                if !used[s] {
                    return;
                }
                mpmice_engine::cpu::wide(
                    #[inline(always)]
                    || {
                        // Only the in-plane range the slab's particles reach is zeroed and summed.
                        for plane in buf.chunks_mut(ps) {
                            plane[lo..hi].iter_mut().for_each(|e| *e = [0.0; W]);
                        }
                        let first_plane = s * h;
                        for run in bins.runs(s) {
                            for &p in run {
                                let p = p as usize;
                                let st = Stencil::<N>::new::<D>(x[p], g);
                                let mut base = st.base;
                                base[last] -= first_plane;
                                let origin = base[0] * strides[0]
                                    + base[1] * strides[1]
                                    + base[2] * strides[2];
                                let pre = prep(p);
                                let (wx, dwx) = (&st.w[0], &st.dw[0]);
                                let (ny, nz) = Stencil::<N>::rows::<D>();
                                for c in 0..nz {
                                    for b in 0..ny {
                                        let (row, wyz, gy, gz) = st.row::<D>(strides, b, c);
                                        let start = origin + row;
                                        let cells: &mut [[f64; W]; N] = (&mut buf
                                            [start..start + N])
                                            .try_into()
                                            .expect("stencil row of N nodes");
                                        for (a, e) in cells.iter_mut().enumerate() {
                                            let grad =
                                                DVec3::new(dwx[a] * wyz, wx[a] * gy, wx[a] * gz);
                                            add(&pre, wx[a] * wyz, grad, e);
                                        }
                                    }
                                }
                            }
                        }
                    },
                )
            });
    }

    /// The particles of slab `s` in ascending index (valid after [`Slabs::sort`]).
    pub fn slab_particles(&self, s: usize) -> impl Iterator<Item = usize> + '_ {
        Bins {
            order: &self.order,
            start: &self.start,
            n_slabs: self.n_slabs,
        }
        .runs(s)
        .flatten()
        .map(|&p| p as usize)
    }

    /// The planes of the slab buffers `local` that cover node plane `k`, lower slab first (at
    /// most two).
    #[inline]
    pub fn sources<'a, const W: usize>(
        &self,
        local: &'a [[f64; W]],
        k: usize,
    ) -> PlaneSources<'a, W> {
        let mut out = PlaneSources {
            src: [None, None],
            range: None,
        };
        let lo = (k / self.h).saturating_sub(1);
        let hi = (k / self.h).min(self.n_slabs - 1);
        let slab_len = self.slab_len();
        let mut n = 0;
        for s in lo..=hi {
            if s * self.h > k || k - s * self.h >= self.h + self.width - 1 || !self.used[s] {
                continue;
            }
            let off = s * slab_len + (k - s * self.h) * self.plane_size;
            let e = self.extent[s];
            out.src[n] = Some((&local[off..off + self.plane_size], e));
            out.range = Some(match out.range {
                None => e,
                Some([a, b]) => [a.min(e[0]), b.max(e[1])],
            });
            n += 1;
        }
        out
    }
}

/// Read access to the binning: chunk c's particles of slab s are one run of `order`.
#[derive(Clone, Copy)]
struct Bins<'a> {
    order: &'a [u32],
    start: &'a [u32],
    n_slabs: usize,
}

impl<'a> Bins<'a> {
    /// Slab `s`'s particles as runs: the chunks' slab-s runs in chunk order (so the
    /// particles come in ascending index).
    #[inline]
    fn runs(self, s: usize) -> impl Iterator<Item = &'a [u32]> {
        let ns = self.n_slabs;
        let (order, start) = (self.order, self.start);
        (0..order.len().div_ceil(SORT_CHUNK)).map(move |c| {
            let st = &start[c * (ns + 1) + s..c * (ns + 1) + s + 2];
            &order[c * SORT_CHUNK + st[0] as usize..c * SORT_CHUNK + st[1] as usize]
        })
    }
}

/// Counting sort of one chunk's particle indices (global index `first + k`) by slab into
/// `order`; `start[s]..start[s+1]` is slab s's run, `extent[s]` its in-plane range.
#[inline(always)]
fn sort_chunk(
    first: usize,
    keys: &[u64],
    order: &mut [u32],
    start: &mut [u32],
    extent: &mut [[usize; 2]],
) {
    start.fill(0);
    extent.fill([usize::MAX, 0]);
    // Consecutive particles are mostly in the same slab: a run of one slab is counted in
    // registers and written once (no load-store chain through `start`/`extent` per particle).
    const NONE: usize = usize::MAX;
    let flush = |start: &mut [u32], extent: &mut [[usize; 2]], s: usize, n: u32, lo, hi| {
        start[s + 1] += n;
        let e = &mut extent[s];
        e[0] = e[0].min(lo);
        e[1] = e[1].max(hi);
    };
    let (mut run, mut n, mut lo, mut hi) = (NONE, 0, NONE, 0);
    for &k in keys {
        let (s, o) = ((k >> 32) as usize, (k & 0xffff_ffff) as usize);
        if s != run {
            if run != NONE {
                flush(start, extent, run, n, lo, hi);
            }
            (run, n, lo, hi) = (s, 0, NONE, 0);
        }
        n += 1;
        lo = lo.min(o);
        hi = hi.max(o);
    }
    if run != NONE {
        flush(start, extent, run, n, lo, hi);
    }
    for s in 1..start.len() {
        start[s] += start[s - 1];
    }
    // `start[s]` is used as the insertion cursor (kept in a register along a run), then
    // restored.
    let (mut run, mut cursor) = (NONE, 0);
    for (k, &key) in keys.iter().enumerate() {
        let s = (key >> 32) as usize;
        if s != run {
            if run != NONE {
                start[run] = cursor;
            }
            run = s;
            cursor = start[s];
        }
        order[cursor as usize] = (first + k) as u32;
        cursor += 1;
    }
    if run != NONE {
        start[run] = cursor;
    }
    for s in (1..start.len()).rev() {
        start[s] = start[s - 1];
    }
    start[0] = 0;
}

/// One slab's buffer plane and the in-plane range `[lo, hi)` it is valid on.
type SourcePlane<'a, const W: usize> = (&'a [[f64; W]], [usize; 2]);

/// The (up to two) slab-buffer planes contributing to one node plane, with the in-plane range
/// each of them is valid on.
pub struct PlaneSources<'a, const W: usize> {
    src: [Option<SourcePlane<'a, W>>; 2],
    /// Union of the valid ranges (`None`: no particle reaches the plane).
    pub range: Option<[usize; 2]>,
}

impl<const W: usize> PlaneSources<'_, W> {
    /// `f(i, at(i))` for every in-plane node i of `range`, ascending. The range is cut at the
    /// sources' range ends, so each piece is one tight loop over slices (no per-node range
    /// tests or bounds checks).
    #[inline(always)]
    pub fn for_each_node(&self, mut f: impl FnMut(usize, [f64; W])) {
        let add = |x: &[f64; W], y: &[f64; W]| std::array::from_fn(|k| x[k] + y[k]);
        match self.src {
            [Some((a, [a0, a1])), Some((b, [b0, b1]))] => {
                let mut cuts = [a0, a1, b0, b1];
                cuts.sort_unstable();
                for w in cuts.windows(2) {
                    let (p, q) = (w[0], w[1]);
                    if p >= q {
                        continue;
                    }
                    match (a0 <= p && p < a1, b0 <= p && p < b1) {
                        (true, true) => {
                            for (k, (x, y)) in a[p..q].iter().zip(&b[p..q]).enumerate() {
                                f(p + k, add(x, y));
                            }
                        }
                        (true, false) => {
                            for (k, x) in a[p..q].iter().enumerate() {
                                f(p + k, *x);
                            }
                        }
                        (false, true) => {
                            for (k, y) in b[p..q].iter().enumerate() {
                                f(p + k, *y);
                            }
                        }
                        (false, false) => {
                            for i in p..q {
                                f(i, [0.0; W]);
                            }
                        }
                    }
                }
            }
            [Some((a, [a0, a1])), None] | [None, Some((a, [a0, a1]))] => {
                for (k, x) in a[a0..a1].iter().enumerate() {
                    f(a0 + k, *x);
                }
            }
            [None, None] => {}
        }
    }
}

/// Computes the slab of a particle position.
#[derive(Clone, Copy, Debug)]
pub struct Keyer {
    /// log2 of the slab height.
    h_shift: u32,
    last_axis: usize,
}

impl Keyer {
    /// Bin of a particle at `x`: slab in the high 32 bits, in-plane offset of its first
    /// stencil node in the low 32 bits. The last active axis is `D − 1` ([`Slabs::new`]).
    #[inline(always)]
    pub fn key_of<const D: usize, const N: usize>(&self, x: DVec3, g: &ShapeGeom) -> u64 {
        debug_assert_eq!(self.last_axis, D - 1);
        let mut offset = 0;
        for d in 0..D - 1 {
            offset += self.base::<N>(x, g, d) * g.strides[d];
        }
        let slab = self.base::<N>(x, g, D - 1) >> self.h_shift;
        ((slab as u64) << 32) | offset as u64
    }

    /// First stencil node of a particle at `x` along axis `d`.
    #[inline(always)]
    fn base<const N: usize>(&self, x: DVec3, g: &ShapeGeom, d: usize) -> usize {
        let xi = (x[d] - g.lower[d]) * g.inv_dx[d] + 1.0;
        base_index::<N>(xi, g.max_base[N - 2][d])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parallel chunked binning equals a stable sort by slab, across several chunks.
    #[test]
    fn chunked_binning_is_a_stable_sort_by_slab() {
        let grid = Grid::new(2, DVec3::ZERO, DVec3::new(1.0, 1.0, 0.0), [64, 64, 1]);
        let n = 2 * SORT_CHUNK + 1234;
        let mut slabs = Slabs::new(&grid, 2, n);
        let mut r: u64 = 0x9e37_79b9_7f4a_7c15;
        for k in slabs.keys.iter_mut() {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            // Leave the last slab empty.
            let s = (r >> 40) % (slabs.n_slabs as u64 - 1);
            let o = (r & 0xffff) % (slabs.plane_size as u64 - 1);
            *k = (s << 32) | o;
        }
        slabs.sort();
        let mut seen = 0;
        for s in 0..slabs.n_slabs {
            let got: Vec<usize> = slabs.slab_particles(s).collect();
            let want: Vec<usize> = (0..n)
                .filter(|&p| (slabs.keys[p] >> 32) as usize == s)
                .collect();
            assert_eq!(got, want, "slab {s}");
            assert_eq!(slabs.used[s], !want.is_empty(), "slab {s} used");
            if let (Some(lo), Some(hi)) = (
                want.iter()
                    .map(|&p| (slabs.keys[p] & 0xffff_ffff) as usize)
                    .min(),
                want.iter()
                    .map(|&p| (slabs.keys[p] & 0xffff_ffff) as usize)
                    .max(),
            ) {
                assert_eq!(
                    slabs.extent[s],
                    [lo, hi + slabs.span + 1],
                    "slab {s} extent"
                );
            }
            seen += got.len();
        }
        assert!(!slabs.used[slabs.n_slabs - 1]);
        assert_eq!(seen, n);
    }
}
