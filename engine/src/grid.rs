//! The common Eulerian grid shared by every material (paper §2.4: "the background mesh used to
//! update the MPM materials is one and the same as the mesh used in the multi-material
//! Eulerian description").
//!
//! Uniform Cartesian, 1D, 2D or 3D. Cells are ICE control volumes (cell-centred fields); MPM
//! nodes are the cell corners. Every *active* axis carries one layer of ghost ("extra") cells
//! on each side, as Uintah does; an inactive axis (the z axis of a 2D grid, y and z of a 1D
//! grid) has exactly one cell, one node and no ghosts, so a 2D scene does 2D work.
//!
//! Storage indices along an active axis of `n` interior cells:
//! * cells `0..n+2`: cell `c` spans `[lower + (c-1)·dx, lower + c·dx]`; 0 and n+1 are ghosts;
//! * nodes `0..n+3`: node `k` sits at `lower + (k-1)·dx`; interior nodes are `1..=n+1`.
//!
//! Along an inactive axis both cell and node index are 0 and the node sits at the cell centre.
//! Flat index = i + sx·(j + sy·k), x fastest.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Grid geometry: origin, spacing, interior cell counts and which axes are active.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Number of active axes (1, 2 or 3); axes `0..dim` are active.
    pub dim: usize,
    /// Lower corner of the physical domain (m).
    pub lower: DVec3,
    /// Cell size per axis (m). For an inactive axis this is the slab thickness used for
    /// volumes (plane strain: the out-of-plane thickness, 1 m by default).
    pub dx: DVec3,
    /// Interior cells per axis (1 on inactive axes).
    pub cells: [usize; 3],
    /// Global index of the first interior cell per axis: 0 for a whole grid; for one rank's
    /// block of a distributed run, where the block starts. `lower` stays the global origin, so
    /// positions come from global indices (`lower + (offset + i − ½)·Δx`) with the bits of
    /// the whole grid.
    #[serde(default)]
    pub offset: [usize; 3],
}

impl Grid {
    /// A grid over `[lower, lower + cells·dx]` on the first `dim` axes.
    pub fn new(dim: usize, lower: DVec3, dx: DVec3, cells: [usize; 3]) -> Self {
        assert!((1..=3).contains(&dim), "grid dimension must be 1, 2 or 3");
        let mut cells = cells;
        for c in cells.iter_mut().skip(dim) {
            *c = 1;
        }
        Self {
            dim,
            lower,
            dx,
            cells,
            offset: [0; 3],
        }
    }

    /// The local grid of `block` of the whole grid `whole`: its cells, with `whole`'s origin
    /// and spacing and the block's offset.
    pub fn block_of(whole: &Grid, block: &crate::dist::Block) -> Self {
        let mut g = whole.clone();
        for d in 0..whole.dim {
            g.cells[d] = block.hi[d] - block.lo[d];
            g.offset[d] = block.lo[d];
        }
        g
    }

    /// Is axis `d` active (resolved by the grid)?
    #[inline]
    pub fn active(&self, d: usize) -> bool {
        d < self.dim
    }

    /// Ghost layers on axis `d` (1 if active, else 0).
    #[inline]
    pub fn ghost(&self, d: usize) -> usize {
        usize::from(self.active(d))
    }

    /// Cell storage extent per axis (interior + ghosts).
    #[inline]
    pub fn cell_dims(&self) -> [usize; 3] {
        [0, 1, 2].map(|d| self.cells[d] + 2 * self.ghost(d))
    }

    /// Node storage extent per axis (corners of all storage cells; 1 on inactive axes).
    #[inline]
    pub fn node_dims(&self) -> [usize; 3] {
        [0, 1, 2].map(|d| if self.active(d) { self.cells[d] + 3 } else { 1 })
    }

    /// Total number of cells in storage (with ghosts).
    pub fn num_cells(&self) -> usize {
        self.cell_dims().iter().product()
    }

    /// Total number of interior cells.
    pub fn num_interior_cells(&self) -> usize {
        self.cells.iter().product()
    }

    /// Total number of nodes in storage.
    pub fn num_nodes(&self) -> usize {
        self.node_dims().iter().product()
    }

    /// Cell volume (m³; for 2D the slab thickness dx.z is used, for 1D dy·dz).
    #[inline]
    pub fn cell_volume(&self) -> f64 {
        self.dx.x * self.dx.y * self.dx.z
    }

    /// Upper corner of the physical domain.
    pub fn upper(&self) -> DVec3 {
        let mut u = self.lower;
        for d in 0..self.dim {
            u[d] += self.cells[d] as f64 * self.dx[d];
        }
        u
    }

    /// Flat cell index of storage indices (i, j, k).
    #[inline]
    pub fn cell_index(&self, i: usize, j: usize, k: usize) -> usize {
        let [sx, sy, _] = self.cell_dims();
        i + sx * (j + sy * k)
    }

    /// Storage indices of a flat cell index.
    #[inline]
    pub fn cell_ijk(&self, c: usize) -> [usize; 3] {
        let [sx, sy, _] = self.cell_dims();
        [c % sx, (c / sx) % sy, c / (sx * sy)]
    }

    /// Flat node index of storage indices (i, j, k).
    #[inline]
    pub fn node_index(&self, i: usize, j: usize, k: usize) -> usize {
        let [sx, sy, _] = self.node_dims();
        i + sx * (j + sy * k)
    }

    /// Storage indices of a flat node index.
    #[inline]
    pub fn node_ijk(&self, n: usize) -> [usize; 3] {
        let [sx, sy, _] = self.node_dims();
        [n % sx, (n / sx) % sy, n / (sx * sy)]
    }

    /// Flat-index stride of one step along axis `d` in cell storage.
    #[inline]
    pub fn cell_stride(&self, d: usize) -> usize {
        let [sx, sy, _] = self.cell_dims();
        [1, sx, sx * sy][d]
    }

    /// Flat-index stride of one step along axis `d` in node storage.
    #[inline]
    pub fn node_stride(&self, d: usize) -> usize {
        let [sx, sy, _] = self.node_dims();
        [1, sx, sx * sy][d]
    }

    /// Position of the centre of storage cell (i, j, k).
    #[inline]
    pub fn cell_center(&self, ijk: [usize; 3]) -> DVec3 {
        let mut p = DVec3::ZERO;
        for d in 0..3 {
            p[d] = if self.active(d) {
                self.lower[d] + ((ijk[d] + self.offset[d]) as f64 - 0.5) * self.dx[d]
            } else {
                self.lower[d] + 0.5 * self.dx[d]
            };
        }
        p
    }

    /// Position of storage node (i, j, k).
    #[inline]
    pub fn node_position(&self, ijk: [usize; 3]) -> DVec3 {
        let mut p = DVec3::ZERO;
        for d in 0..3 {
            p[d] = if self.active(d) {
                self.lower[d] + ((ijk[d] + self.offset[d]) as f64 - 1.0) * self.dx[d]
            } else {
                self.lower[d] + 0.5 * self.dx[d]
            };
        }
        p
    }

    /// Is storage cell (i, j, k) an interior (non-ghost) cell?
    #[inline]
    pub fn is_interior_cell(&self, ijk: [usize; 3]) -> bool {
        (0..self.dim).all(|d| ijk[d] >= 1 && ijk[d] <= self.cells[d])
    }

    /// Storage index along axis `d` of the cell containing coordinate `x` (may be a ghost).
    #[inline]
    pub fn cell_of(&self, x: f64, d: usize) -> isize {
        if !self.active(d) {
            return 0;
        }
        ((x - self.lower[d]) / self.dx[d]).floor() as isize + 1 - self.offset[d] as isize
    }

    /// Is point `p` inside the physical domain (closed on the lower, open on the upper side)?
    pub fn contains(&self, p: DVec3) -> bool {
        let u = self.upper();
        (0..self.dim).all(|d| p[d] >= self.lower[d] && p[d] < u[d])
    }

    /// Iterator over the flat indices of all interior cells, x fastest.
    pub fn interior_cells(&self) -> impl Iterator<Item = usize> + '_ {
        let g = [0, 1, 2].map(|d| self.ghost(d));
        let c = self.cells;
        (0..c[2]).flat_map(move |k| {
            (0..c[1]).flat_map(move |j| {
                (0..c[0]).map(move |i| self.cell_index(i + g[0], j + g[1], k + g[2]))
            })
        })
    }
}

/// Which side of an axis a domain face is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    /// The face at the lower end of the axis.
    Lower,
    /// The face at the upper end of the axis.
    Upper,
}

/// One of the six domain faces, `(axis, side)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Face {
    /// Axis normal to the face (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// Lower or upper end.
    pub side: Side,
}

impl Face {
    /// All six faces in the order x−, x+, y−, y+, z−, z+.
    pub const ALL: [Face; 6] = [
        Face {
            axis: 0,
            side: Side::Lower,
        },
        Face {
            axis: 0,
            side: Side::Upper,
        },
        Face {
            axis: 1,
            side: Side::Lower,
        },
        Face {
            axis: 1,
            side: Side::Upper,
        },
        Face {
            axis: 2,
            side: Side::Lower,
        },
        Face {
            axis: 2,
            side: Side::Upper,
        },
    ];

    /// Index into a `[_; 6]` per-face array.
    #[inline]
    pub fn slot(self) -> usize {
        2 * self.axis + usize::from(self.side == Side::Upper)
    }

    /// Name used in scene files: `x_lower`, `x_upper`, ...
    pub fn name(self) -> &'static str {
        [
            "x_lower", "x_upper", "y_lower", "y_upper", "z_lower", "z_upper",
        ][self.slot()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_d_grid_has_no_z_ghosts_and_node_positions_are_corners() {
        let g = Grid::new(2, DVec3::ZERO, DVec3::new(0.1, 0.1, 1.0), [10, 5, 7]);
        assert_eq!(g.cells, [10, 5, 1]);
        assert_eq!(g.cell_dims(), [12, 7, 1]);
        assert_eq!(g.node_dims(), [13, 8, 1]);
        let p = g.node_position([1, 1, 0]);
        assert!((p - DVec3::new(0.0, 0.0, 0.5)).length() < 1e-15);
        let c = g.cell_center([1, 1, 0]);
        assert!((c - DVec3::new(0.05, 0.05, 0.5)).length() < 1e-15);
        assert_eq!(g.cell_of(0.05, 0), 1);
        assert_eq!(g.cell_of(-0.01, 0), 0);
        assert_eq!(g.interior_cells().count(), 50);
        for c in g.interior_cells() {
            assert!(g.is_interior_cell(g.cell_ijk(c)));
        }
    }
}
