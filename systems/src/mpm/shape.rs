//! MPM shape functions S_ip and their gradients ∇S_ip (paper §2.3, Eqs. 5–10 use them in
//! every particle↔node transfer): piecewise linear (tent, 2 nodes per axis) and uniform GIMP
//! (uGIMP, Bardenhagen & Kober 2004, 3 nodes per axis).
//!
//! Both are tensor products of 1D functions. The number of nodes per axis `N` and the number
//! of active axes `D` are const generics, so a 2D linear particle visits exactly 4 nodes and a
//! 1D GIMP particle exactly 3; inactive axes contribute weight 1 and gradient 0 at their only
//! node.

use glam::DVec3;
use mpmice_engine::grid::Grid;

/// A vector from its first `D` lanes `s[..D]` (the others 0): how the transfers read back a
/// node or slab sum whose inactive-axis lanes are not stored.
#[inline(always)]
pub fn lanes<const D: usize>(s: &[f64]) -> DVec3 {
    let mut v = DVec3::ZERO;
    for d in 0..D {
        v[d] = s[d];
    }
    v
}

/// Grid constants used to evaluate shape functions of one material.
#[derive(Clone, Copy, Debug)]
pub struct ShapeGeom {
    /// Domain lower corner (m).
    pub lower: DVec3,
    /// 1/Δx per axis (1/m).
    pub inv_dx: DVec3,
    /// uGIMP particle half-width in cell units, l = 1/(2·ppc) (≤ ½).
    pub half_width: DVec3,
    /// Node storage extent per axis.
    pub node_dims: [usize; 3],
    /// Flat-index strides of node storage.
    pub strides: [usize; 3],
    /// Largest first stencil node per axis, `node_dims − N` as f64, for N = 2 (`[0]`) and
    /// N = 3 (`[1]`) (see [`base_index`]).
    pub max_base: [[f64; 3]; 2],
}

impl ShapeGeom {
    /// Constants of `grid` for particles of half-width `half_width` (m).
    pub fn new(grid: &Grid, half_width: DVec3) -> Self {
        let mut inv_dx = DVec3::ZERO;
        let mut l = DVec3::ZERO;
        for d in 0..grid.dim {
            inv_dx[d] = 1.0 / grid.dx[d];
            l[d] = half_width[d] / grid.dx[d];
        }
        let node_dims = grid.node_dims();
        let max_base = [2, 3].map(|n| node_dims.map(|k| k.saturating_sub(n) as f64));
        Self {
            lower: grid.lower,
            inv_dx,
            half_width: l,
            node_dims,
            max_base,
            strides: [
                grid.node_stride(0),
                grid.node_stride(1),
                grid.node_stride(2),
            ],
        }
    }
}

/// The first `D` lanes of m·g for a matrix given by columns, using only its D×D block and the
/// first `D` components of g (in a D-dimensional grid ∇S is zero on the other axes, and the
/// other lanes of a nodal force are zero, see the `mpm` module doc); the other lanes are 0.
#[inline(always)]
pub fn mat_vec<const D: usize>(m: &[[f64; 3]; 3], g: DVec3) -> [f64; 3] {
    let mut r = [0.0; 3];
    for k in 0..D {
        r[k] = m[0][k] * g.x;
    }
    for (col, gc) in m.iter().skip(1).zip([g.y, g.z]).take(D - 1) {
        for k in 0..D {
            r[k] += col[k] * gc;
        }
    }
    r
}

/// The D×D block of σ·s as columns (the other entries are 0), for the scatters' −V_p σ_p,
/// with `shift` subtracted from the diagonal first: (σ − shift·I)·s on the block.
#[inline(always)]
pub fn scaled_block<const D: usize>(m: &glam::DMat3, shift: f64, s: f64) -> [[f64; 3]; 3] {
    let cols = m.to_cols_array_2d();
    let mut out = [[0.0; 3]; 3];
    for c in 0..D {
        for k in 0..D {
            let d = if c == k { shift } else { 0.0 };
            out[c][k] = (cols[c][k] - d) * s;
        }
    }
    out
}

/// Weights and gradients of one particle at its `N`^D stencil nodes, per axis.
#[derive(Clone, Copy, Debug)]
pub struct Stencil<const N: usize> {
    /// Storage node index of the first stencil node per axis (0 on inactive axes).
    pub base: [usize; 3],
    /// 1D weights per axis.
    pub w: [[f64; N]; 3],
    /// 1D weight derivatives per axis (1/m).
    pub dw: [[f64; N]; 3],
}

/// uGIMP 1D weight and derivative d S/d r (per cell) at r = (x_p − x_i)/Δx, half-width l.
#[inline(always)]
fn gimp(r: f64, l: f64) -> (f64, f64) {
    let a = r.abs();
    // Past the first branch |r| ≥ l > 0 (r is not 0 or NaN), so −sign(r) is a copysign (two
    // bit operations; `signum` also tests for NaN).
    let minus_sign = 1.0f64.copysign(-r);
    if a < l {
        (1.0 - (r * r + l * l) / (2.0 * l), -r / l)
    } else if a < 1.0 - l {
        (1.0 - a, minus_sign)
    } else if a < 1.0 + l {
        let t = 1.0 + l - a;
        (t * t / (4.0 * l), minus_sign * t / (2.0 * l))
    } else {
        (0.0, 0.0)
    }
}

/// Index of the first stencil node along one axis for node coordinate ξ (node k sits at ξ = k),
/// clamped to `[0, max]` (`max` = node_dims − N, from [`ShapeGeom::max_base`]).
#[inline(always)]
pub fn base_index<const N: usize>(xi: f64, max: f64) -> usize {
    // Linear: ⌊ξ⌋; GIMP: round(ξ) − 1 = ⌊ξ − ½⌋. For t ≥ 0 the truncating cast is the floor
    // (no libm call on baseline x86-64). A particle outside the grid (t < 0, NaN, or too large,
    // reported by the health check) is clamped, never indexed out of bounds: the clamp is done
    // on the float (maxsd/minsd, NaN → 0), the same index the integer clamp of the saturating
    // cast gave for every t.
    let t = if N == 2 { xi } else { xi - 0.5 };
    let t = if t > 0.0 { t } else { 0.0 };
    let t = if t < max { t } else { max };
    // SAFETY: t is finite and in [0, max], max = node_dims − N < 2^53, so it fits an i64 (and
    // the truncation is exact). The checked `as` cast would test the range and NaN again: 8
    // more instructions (measured), and this runs per axis three times per particle-step (the
    // P2G stencil, the G2P stencil and the slab key).
    let b = unsafe { t.to_int_unchecked::<i64>() };
    b as usize
}

impl<const N: usize> Stencil<N> {
    /// The stencil of a particle at `x` in a `D`-dimensional grid.
    #[inline(always)]
    pub fn new<const D: usize>(x: DVec3, g: &ShapeGeom) -> Self {
        let mut s = Stencil {
            base: [0; 3],
            w: [[0.0; N]; 3],
            dw: [[0.0; N]; 3],
        };
        for d in 0..D {
            let xi = (x[d] - g.lower[d]) * g.inv_dx[d] + 1.0;
            let b = base_index::<N>(xi, g.max_base[N - 2][d]);
            s.base[d] = b;
            let h = g.inv_dx[d];
            // (b as i64: the signed conversion is one instruction, the unsigned one ten)
            let bf = b as i64 as f64;
            if N == 2 {
                let f = xi - bf;
                s.w[d][0] = 1.0 - f;
                s.w[d][1] = f;
                s.dw[d][0] = -h;
                s.dw[d][1] = h;
            } else {
                let l = g.half_width[d];
                for o in 0..N {
                    let (w, dw) = gimp(xi - (bf + o as f64), l);
                    s.w[d][o] = w;
                    s.dw[d][o] = dw * h;
                }
            }
        }
        s
    }

    /// Number of stencil rows (runs of `N` nodes contiguous along x) per y and z.
    pub const fn rows<const D: usize>() -> (usize, usize) {
        (if D >= 2 { N } else { 1 }, if D >= 3 { N } else { 1 })
    }

    /// Stencil row (b, c): flat offset of its first node from the base node, w_y·w_z, and the
    /// ∂_y and ∂_z factors dw_y·w_z, w_y·dw_z. Node a of the row has S = `w_x[a]·w_yz` and
    /// ∇S = `(dw_x[a]·w_yz, w_x[a]·g_y, w_x[a]·g_z)`. Callers slice a row once (one bounds
    /// check per row instead of one per node).
    #[inline(always)]
    pub fn row<const D: usize>(
        &self,
        strides: [usize; 3],
        b: usize,
        c: usize,
    ) -> (usize, f64, f64, f64) {
        let (wz, dwz) = if D >= 3 {
            (self.w[2][c], self.dw[2][c])
        } else {
            (1.0, 0.0)
        };
        let (wy, dwy) = if D >= 2 {
            (self.w[1][b], self.dw[1][b])
        } else {
            (1.0, 0.0)
        };
        (
            b * strides[1] + c * strides[2],
            wy * wz,
            if D >= 2 { dwy * wz } else { 0.0 },
            if D >= 3 { wy * dwz } else { 0.0 },
        )
    }

    /// Visit the stencil nodes: `f(flat offset from the base node, S_ip, ∇S_ip)`. Offsets use
    /// `strides`, so the same visit serves the global node arrays and a slab's local buffer.
    #[inline(always)]
    pub fn for_each<const D: usize>(
        &self,
        strides: [usize; 3],
        mut f: impl FnMut(usize, f64, DVec3),
    ) {
        let nz = if D >= 3 { N } else { 1 };
        let ny = if D >= 2 { N } else { 1 };
        for c in 0..nz {
            let (wz, dwz) = if D >= 3 {
                (self.w[2][c], self.dw[2][c])
            } else {
                (1.0, 0.0)
            };
            for b in 0..ny {
                let (wy, dwy) = if D >= 2 {
                    (self.w[1][b], self.dw[1][b])
                } else {
                    (1.0, 0.0)
                };
                let wyz = wy * wz;
                let row = b * strides[1] + c * strides[2];
                for a in 0..N {
                    let (wx, dwx) = (self.w[0][a], self.dw[0][a]);
                    let grad = DVec3::new(
                        dwx * wyz,
                        if D >= 2 { wx * dwy * wz } else { 0.0 },
                        if D >= 3 { wx * wy * dwz } else { 0.0 },
                    );
                    f(row + a * strides[0], wx * wyz, grad);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geom(dim: usize, ppc: f64) -> ShapeGeom {
        let g = Grid::new(dim, DVec3::ZERO, DVec3::splat(0.1), [10, 10, 10]);
        ShapeGeom::new(&g, DVec3::splat(0.05 / ppc))
    }

    fn check<const D: usize, const N: usize>(g: &ShapeGeom) {
        for k in 0..200 {
            let t = k as f64 * 0.004_987;
            let x = DVec3::new(0.013 + 0.98 * t, 0.95 - 0.9 * t, 0.21 + 0.3 * t);
            let s = Stencil::<N>::new::<D>(x, g);
            let (mut sum_w, mut sum_g, mut count) = (0.0, DVec3::ZERO, 0);
            s.for_each::<D>(g.strides, |_, w, grad| {
                sum_w += w;
                sum_g += grad;
                count += 1;
            });
            assert_eq!(count, N.pow(D as u32));
            assert!((sum_w - 1.0).abs() < 1e-14, "partition of unity {sum_w}");
            assert!(sum_g.length() < 1e-12, "gradients sum to zero {sum_g}");
            // Linear completeness: Σ S_ip x_i = x_p on active axes.
            for d in 0..D {
                let xs: f64 = (0..N)
                    .map(|o| s.w[d][o] * ((s.base[d] + o) as f64 - 1.0) * 0.1)
                    .sum();
                assert!((xs - x[d]).abs() < 1e-14, "axis {d}: {xs} vs {}", x[d]);
            }
        }
    }

    #[test]
    fn shape_functions_are_partitions_of_unity_and_linearly_complete() {
        check::<1, 2>(&geom(1, 2.0));
        check::<2, 2>(&geom(2, 2.0));
        check::<3, 2>(&geom(3, 2.0));
        check::<1, 3>(&geom(1, 2.0));
        check::<2, 3>(&geom(2, 3.0));
        check::<3, 3>(&geom(3, 2.0));
    }

    #[test]
    fn gimp_derivative_matches_finite_differences() {
        for l in [0.25, 1.0 / 6.0, 0.5] {
            for k in 0..400 {
                let r = -1.6 + k as f64 * 0.008 + 1e-4;
                let h = 1e-7;
                let fd = (gimp(r + h, l).0 - gimp(r - h, l).0) / (2.0 * h);
                assert!(
                    (fd - gimp(r, l).1).abs() < 1e-6,
                    "l={l} r={r}: {fd} vs {}",
                    gimp(r, l).1
                );
            }
        }
    }
}
