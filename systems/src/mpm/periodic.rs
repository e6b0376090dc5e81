//! Periodic MPM boundaries: an axis whose two faces are `periodic` closes the solid's grid on
//! itself (the particle ↔ node transfers of Eqs. 5–10 and the coupling's node ↔ cell transfers
//! then see one continuous body across the face).
//!
//! Along an active axis of n cells, storage node k sits at x = lower + (k − 1)Δx (k = 0..n+3),
//! so nodes k and k + n are one physical node: the n + 3 stored nodes form n classes k mod n.
//! Only the classes r < min(3, n) have more than one member (the ghost node 0 ≡ n, the face
//! node 1 ≡ n + 1 and the uGIMP ghost 2 ≡ n + 2), so both operations below touch six node
//! planes per periodic axis:
//!
//! * [`PeriodicNodes::fold`]: after a particle → node scatter, each class's members are summed
//!   (ascending storage index, so the bits never depend on the thread count) and the sum is
//!   written to every member. It is applied to the sums (m_i, (m v)_i, f_int,i, (m T)_i)
//!   before any division, so v_i = (m v)_i / m_i is the periodic node's velocity.
//! * [`PeriodicNodes::sync`]: after a cell → node average (node pressure of step 7, the exchange
//!   increment of step 10), every member takes the value of its class's member in 1..=n (the
//!   ghost nodes 0 and n + 2 average clamped ghost cells, the interior one the real cells).
//!
//! The particles stay in [lower, upper) on the axis: [`PeriodicNodes::wrap`] moves a particle
//! that left through one face back by the period L = nΔx after the position update of step 13
//! (its stencil there reads the image nodes, which hold the same values). A scene without
//! periodic MPM axes has an empty [`PeriodicNodes`] and pays one branch per system call.

use glam::DVec3;
use mpmice_engine::grid::Grid;
use mpmice_engine::scene::FaceBc;
use std::ops::Add;

/// One periodic axis of the node storage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicAxis {
    /// The axis.
    pub axis: usize,
    /// Interior cells n along it (the period in nodes).
    pub cells: usize,
    /// Node storage extent along it (n + 3).
    pub nodes: usize,
    /// Flat node-index stride of one step along it.
    pub stride: usize,
    /// Lower face of the domain (m).
    pub lower: f64,
    /// Upper face of the domain (m).
    pub upper: f64,
    /// Period L = nΔx (m).
    pub length: f64,
}

/// The periodic axes of a grid, as the MPM transfers need them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PeriodicNodes {
    /// The active axes whose faces are both periodic (empty: no periodic MPM axis).
    pub axes: Vec<PeriodicAxis>,
    /// Total number of stored nodes.
    pub num_nodes: usize,
}

impl PeriodicNodes {
    /// The periodic active axes of `grid` under the face BCs `faces` (the scene's validation
    /// makes sure both faces of an axis are periodic or neither is).
    pub fn new(grid: &Grid, faces: &[FaceBc; 6]) -> Self {
        let upper = grid.upper();
        let axes = (0..grid.dim)
            .filter(|&d| faces[2 * d] == FaceBc::Periodic && faces[2 * d + 1] == FaceBc::Periodic)
            .map(|d| PeriodicAxis {
                axis: d,
                cells: grid.cells[d],
                nodes: grid.node_dims()[d],
                stride: grid.node_stride(d),
                lower: grid.lower[d],
                upper: upper[d],
                length: upper[d] - grid.lower[d],
            })
            .collect();
        Self {
            axes,
            num_nodes: grid.num_nodes(),
        }
    }

    /// Is there no periodic axis?
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.axes.is_empty()
    }

    /// Calls `f(members)` for every multi-member class of every periodic axis, axis by axis.
    fn for_each_class(&self, mut f: impl FnMut(&[usize])) {
        for a in &self.axes {
            self.for_each_axis_class(a, &mut f);
        }
    }

    /// Sum each class of images and write the sum to all its members (a scatter's node sums).
    pub fn fold<T: Copy + Add<Output = T>>(&self, data: &mut [T]) {
        debug_assert_eq!(data.len(), self.num_nodes);
        self.for_each_class(|m| {
            let mut sum = data[m[0]];
            for &k in &m[1..] {
                sum = sum + data[k];
            }
            for &k in m {
                data[k] = sum;
            }
        });
    }

    /// Give every member of a class the value of its member inside 1..=n (a node field
    /// averaged from cells).
    pub fn sync<T: Copy>(&self, data: &mut [T]) {
        debug_assert_eq!(data.len(), self.num_nodes);
        for a in &self.axes {
            let (n, s) = (a.cells, a.stride);
            self.for_each_axis_class(a, |m| {
                // members are base + (r + j n)·s; the one with storage index in 1..=n
                let r = (m[0] % (s * a.nodes)) / s;
                let canonical = if r == 0 { n } else { r };
                let src = m[0] + (canonical - r) * s;
                let v = data[src];
                for &k in m {
                    data[k] = v;
                }
            });
        }
    }

    /// Calls `f(members)` for every multi-member class of axis `a`: `members` are the flat
    /// indices base + (r + j n)·stride of the class, ascending.
    fn for_each_axis_class(&self, a: &PeriodicAxis, mut f: impl FnMut(&[usize])) {
        let mut members = [0usize; 8];
        let (n, nd, s) = (a.cells, a.nodes, a.stride);
        let outer = self.num_nodes / (s * nd);
        for o in 0..outer {
            for i in 0..s {
                let base = o * s * nd + i;
                for r in 0..n.min(3) {
                    let mut count = 0;
                    let mut k = r;
                    while k < nd {
                        members[count] = base + k * s;
                        count += 1;
                        k += n;
                    }
                    f(&members[..count]);
                }
            }
        }
    }

    /// Move `x` back into [lower, upper) along every periodic axis (by ± the period); returns
    /// whether it moved.
    #[inline]
    pub fn wrap(&self, x: &mut DVec3) -> bool {
        let mut moved = false;
        for a in &self.axes {
            let d = a.axis;
            if x[d] >= a.upper {
                x[d] -= a.length;
                // x − L can round to just below the lower face
                x[d] = x[d].max(a.lower);
                moved = true;
            } else if x[d] < a.lower {
                x[d] += a.length;
                // x + L can round up to the upper face, which is the lower one
                if x[d] >= a.upper {
                    x[d] = a.lower;
                }
                moved = true;
            }
        }
        moved
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn periodic_x(cells: usize) -> (Grid, PeriodicNodes) {
        let g = Grid::new(2, DVec3::ZERO, DVec3::new(0.1, 0.1, 1.0), [cells, 4, 1]);
        let mut faces = [
            FaceBc::Symmetry,
            FaceBc::Symmetry,
            FaceBc::Symmetry,
            FaceBc::Symmetry,
            FaceBc::Symmetry,
            FaceBc::Symmetry,
        ];
        faces[0] = FaceBc::Periodic;
        faces[1] = FaceBc::Periodic;
        let p = PeriodicNodes::new(&g, &faces);
        (g, p)
    }

    /// Folding sums every class k mod n of a row, for periods shorter than the stencil too.
    #[test]
    fn fold_sums_each_class_of_images() {
        for cells in [1, 2, 3, 5] {
            let (g, p) = periodic_x(cells);
            let dims = g.node_dims();
            let mut data: Vec<f64> = (0..g.num_nodes()).map(|k| (k * k % 17) as f64).collect();
            let orig = data.clone();
            p.fold(&mut data);
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let want: f64 = (0..dims[0])
                        .filter(|&k| k % cells == i % cells && (i % cells < 3 || k == i))
                        .map(|k| orig[g.node_index(k, j, 0)])
                        .sum();
                    assert_eq!(data[g.node_index(i, j, 0)], want, "n={cells} i={i} j={j}");
                }
            }
        }
    }

    /// Sync copies the interior member (storage index 1..=n) to its images.
    #[test]
    fn sync_copies_the_interior_member() {
        let (g, p) = periodic_x(5);
        let mut data: Vec<f64> = (0..g.num_nodes()).map(|k| k as f64).collect();
        p.sync(&mut data);
        for j in 0..g.node_dims()[1] {
            let at = |i| data[g.node_index(i, j, 0)];
            assert_eq!(at(0), (g.node_index(5, j, 0)) as f64);
            assert_eq!(at(6), (g.node_index(1, j, 0)) as f64);
            assert_eq!(at(7), (g.node_index(2, j, 0)) as f64);
            assert_eq!(at(3), (g.node_index(3, j, 0)) as f64);
        }
    }

    #[test]
    fn wrap_keeps_positions_in_the_period() {
        let (_, p) = periodic_x(5);
        let mut x = DVec3::new(0.52, 0.1, 0.0);
        assert!(p.wrap(&mut x));
        assert!((x.x - 0.02).abs() < 1e-15);
        let mut x = DVec3::new(-0.01, 0.1, 0.0);
        assert!(p.wrap(&mut x));
        assert!((x.x - 0.49).abs() < 1e-15);
        let mut x = DVec3::new(0.25, 0.1, 0.0);
        assert!(!p.wrap(&mut x));
        let mut x = DVec3::new(-1e-18, 0.1, 0.0);
        p.wrap(&mut x);
        assert!(x.x >= 0.0 && x.x < 0.5, "{}", x.x);
    }
}
