//! Race-free, deterministic parallel particle → node scatter (used by the P2G of step 1 and
//! the internal force of step 8), without atomics and without `unsafe`.
//!
//! Particles are binned every step into slabs of `h` node planes along the last active axis
//! (a stable counting sort of particle indices by the first stencil plane). Every slab
//! scatters into its own local buffer covering its `h` planes plus the `N − 1` planes of
//! stencil overlap, all slabs in parallel. A node plane is then the sum of the (at most two)
//! slab buffers covering it, added in slab order. Neither the binning nor the sums depend on
//! the thread count, so the result is bitwise identical for any number of threads. All
//! buffers are allocated at setup (the particle count only changes if particles are added).

use super::shape::{ShapeGeom, Stencil, base_index};
use glam::DVec3;
use mpmice_engine::grid::Grid;
use rayon::prelude::*;

/// Binning of one material's particles and the slab-local scatter buffers.
#[derive(Clone, Debug)]
pub struct Slabs {
    /// Node planes owned by one slab (≥ 4).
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
    /// Slab of every particle (its first stencil plane / h).
    pub keys: Vec<u32>,
    /// Whether `keys` matches the current positions (set by the grid → particle update).
    pub keys_valid: bool,
    /// Particle indices sorted by slab (stable: ascending index within a slab).
    pub order: Vec<u32>,
    /// `order[start[s]..start[s+1]]` are the particles of slab s.
    pub start: Vec<u32>,
    /// Slab-local node buffers, `n_slabs × (h + N − 1) × plane_size` entries of 4 values.
    pub local: Vec<[f64; 4]>,
    /// Does slab s hold particles this step?
    pub used: Vec<bool>,
}

impl Slabs {
    /// Buffers for `n_particles` particles on `grid` with stencil width `width`.
    pub fn new(grid: &Grid, width: usize, n_particles: usize) -> Self {
        let last_axis = grid.dim - 1;
        let n_planes = grid.node_dims()[last_axis];
        let plane_size = grid.node_stride(last_axis);
        // Slab height depends on the grid only (never on the thread count).
        let h = (n_planes / 32).clamp(4, 16);
        let bases = n_planes - width + 1;
        let n_slabs = bases.div_ceil(h);
        let local_len = n_slabs * (h + width - 1) * plane_size;
        Self {
            h,
            n_slabs,
            plane_size,
            n_planes,
            last_axis,
            width,
            keys: vec![0; n_particles],
            keys_valid: false,
            order: vec![0; n_particles],
            start: vec![0; n_slabs + 1],
            local: vec![[0.0; 4]; local_len],
            used: vec![false; n_slabs],
        }
    }

    /// Entries of one slab's local buffer.
    #[inline]
    pub fn slab_len(&self) -> usize {
        (self.h + self.width - 1) * self.plane_size
    }

    /// What computes a particle's slab (copyable, so it can be used while `keys` is borrowed).
    pub fn keyer(&self) -> Keyer {
        Keyer {
            h: self.h,
            n_planes: self.n_planes,
            last_axis: self.last_axis,
        }
    }

    /// Recompute every particle's slab (when the positions changed outside step 13).
    pub fn compute_keys<const N: usize>(&mut self, x: &[DVec3], g: &ShapeGeom) {
        if self.keys.len() != x.len() {
            self.keys.resize(x.len(), 0);
        }
        let keyer = self.keyer();
        self.keys
            .par_iter_mut()
            .zip(x.par_iter())
            .with_min_len(mpmice_engine::par::MIN_LEN)
            .for_each(|(k, x)| *k = keyer.key_of::<N>(*x, g));
        self.keys_valid = true;
    }

    /// Stable counting sort of the particle indices by slab.
    pub fn sort(&mut self) {
        let n = self.keys.len();
        if self.order.len() != n {
            self.order.resize(n, 0);
        }
        self.start.iter_mut().for_each(|c| *c = 0);
        for &k in &self.keys {
            self.start[k as usize + 1] += 1;
        }
        for s in 0..self.n_slabs {
            self.start[s + 1] += self.start[s];
            self.used[s] = self.start[s + 1] > self.start[s];
        }
        // `start[s]` is used as the insertion cursor, then restored.
        for (p, &k) in self.keys.iter().enumerate() {
            let c = &mut self.start[k as usize];
            self.order[*c as usize] = p as u32;
            *c += 1;
        }
        for s in (1..=self.n_slabs).rev() {
            self.start[s] = self.start[s - 1];
        }
        self.start[0] = 0;
    }

    /// Scatter `value(prep(p), S_ip, ∇S_ip)` of every particle into the slab buffers, all
    /// slabs in parallel. `prep` computes a particle's per-particle factor once.
    pub fn scatter<const D: usize, const N: usize, P>(
        &mut self,
        g: &ShapeGeom,
        x: &[DVec3],
        prep: impl Fn(usize) -> P + Sync,
        value: impl Fn(&P, f64, DVec3) -> [f64; 4] + Sync,
    ) {
        let slab_len = self.slab_len();
        let (h, last) = (self.h, self.last_axis);
        let (order, start, used) = (&self.order, &self.start, &self.used);
        let strides = g.strides;
        self.local
            .par_chunks_mut(slab_len)
            .enumerate()
            .for_each(|(s, buf)| {
                if !used[s] {
                    return;
                }
                buf.iter_mut().for_each(|e| *e = [0.0; 4]);
                let first_plane = s * h;
                for &p in &order[start[s] as usize..start[s + 1] as usize] {
                    let p = p as usize;
                    let st = Stencil::<N>::new::<D>(x[p], g);
                    let mut base = st.base;
                    base[last] -= first_plane;
                    let origin = base[0] * strides[0] + base[1] * strides[1] + base[2] * strides[2];
                    let pre = prep(p);
                    st.for_each::<D>(strides, |off, w, grad| {
                        let v = value(&pre, w, grad);
                        let e = &mut buf[origin + off];
                        e[0] += v[0];
                        e[1] += v[1];
                        e[2] += v[2];
                        e[3] += v[3];
                    });
                }
            });
    }

    /// The slab-buffer planes that cover node plane `k`, lower slab first (at most two).
    #[inline]
    pub fn sources(&self, k: usize) -> [Option<&[[f64; 4]]>; 2] {
        let mut out = [None, None];
        let lo = (k / self.h).saturating_sub(1);
        let hi = (k / self.h).min(self.n_slabs - 1);
        let slab_len = self.slab_len();
        let mut n = 0;
        for s in lo..=hi {
            if s * self.h > k || k - s * self.h >= self.h + self.width - 1 || !self.used[s] {
                continue;
            }
            let off = s * slab_len + (k - s * self.h) * self.plane_size;
            out[n] = Some(&self.local[off..off + self.plane_size]);
            n += 1;
        }
        out
    }
}

/// Computes the slab of a particle position.
#[derive(Clone, Copy, Debug)]
pub struct Keyer {
    h: usize,
    n_planes: usize,
    last_axis: usize,
}

impl Keyer {
    /// Slab of a particle at `x` (its first stencil plane along the last axis, divided by h).
    #[inline(always)]
    pub fn key_of<const N: usize>(&self, x: DVec3, g: &ShapeGeom) -> u32 {
        let d = self.last_axis;
        let xi = (x[d] - g.lower[d]) * g.inv_dx[d] + 1.0;
        (base_index::<N>(xi, self.n_planes) / self.h) as u32
    }
}

/// Sum of the (up to two) source planes at node `i` of a plane, in slab order.
#[inline(always)]
pub fn summed(src: &[Option<&[[f64; 4]]>; 2], i: usize) -> [f64; 4] {
    match src {
        [Some(a), Some(b)] => {
            let (a, b) = (a[i], b[i]);
            [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
        }
        [Some(a), None] => a[i],
        _ => [0.0; 4],
    }
}
