//! Domain decomposition: a Cartesian grid of ranks, each owning a block of the global
//! interior cells (cuts per axis), with its neighbours across each block face.
//!
//! A rank's local [`Grid`](crate::grid::Grid) is an ordinary grid of its block with one ghost
//! layer, which keeps the global origin and carries the block's offset, so that every position
//! is computed from global integer indices (`lower + (offset + i − ½)·Δx`), bit for bit the
//! 1-rank value. Block faces inside the domain (and the faces of a periodic axis cut into
//! more than one block) are rank faces: their ghost cells are filled by exchange, not by a
//! boundary condition.

use serde::{Deserialize, Serialize};

/// One rank's block: global interior cell indices `lo[d]..hi[d]` per axis (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Block {
    /// First owned interior cell per axis.
    pub lo: [usize; 3],
    /// One past the last owned interior cell per axis.
    pub hi: [usize; 3],
    /// Interior cells of the whole grid per axis.
    pub global: [usize; 3],
    /// Is each of the six block faces (x−, x+, y−, y+, z−, z+) a rank face?
    pub rank_face: [bool; 6],
}

impl Block {
    /// Interior cells of the block per axis.
    pub fn cells(&self) -> [usize; 3] {
        [0, 1, 2].map(|d| self.hi[d] - self.lo[d])
    }
}

/// A Cartesian grid of ranks over a grid of `global` interior cells.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Decomposition {
    /// Ranks per axis (1 on inactive axes).
    pub ranks: [usize; 3],
    /// Per axis the `ranks[d] + 1` cut positions in interior cells, from 0 to `global[d]`.
    pub cuts: [Vec<usize>; 3],
    /// Is each axis periodic (both of its faces periodic)?
    pub periodic: [bool; 3],
}

impl Decomposition {
    /// Even cuts (the first `N mod p` blocks one cell larger) of `global` cells per axis into
    /// `ranks` blocks. Errors name the axis if a block would be empty.
    pub fn uniform(
        global: [usize; 3],
        ranks: [usize; 3],
        periodic: [bool; 3],
    ) -> Result<Self, String> {
        let mut cuts: [Vec<usize>; 3] = Default::default();
        for d in 0..3 {
            let (n, p) = (global[d], ranks[d]);
            if p == 0 || p > n {
                return Err(format!(
                    "ranks along {} must be in 1..={n} (the cells along it), got {p}",
                    ["x", "y", "z"][d]
                ));
            }
            let (q, r) = (n / p, n % p);
            cuts[d] = (0..=p).map(|i| i * q + i.min(r)).collect();
        }
        Ok(Self {
            ranks,
            cuts,
            periodic,
        })
    }

    /// Cuts given per axis (each strictly increasing from 0 to the axis's cell count).
    pub fn with_cuts(
        global: [usize; 3],
        cuts: [Vec<usize>; 3],
        periodic: [bool; 3],
    ) -> Result<Self, String> {
        for d in 0..3 {
            let c = &cuts[d];
            let ok = c.len() >= 2
                && c[0] == 0
                && *c.last().unwrap() == global[d]
                && c.windows(2).all(|w| w[0] < w[1]);
            if !ok {
                return Err(format!(
                    "cuts along {} must rise strictly from 0 to {}, got {c:?}",
                    ["x", "y", "z"][d],
                    global[d]
                ));
            }
        }
        Ok(Self {
            ranks: [0, 1, 2].map(|d| cuts[d].len() - 1),
            cuts,
            periodic,
        })
    }

    /// Number of ranks.
    pub fn size(&self) -> usize {
        self.ranks.iter().product()
    }

    /// Rank-grid coordinates of `rank` (x fastest).
    pub fn coords(&self, rank: usize) -> [usize; 3] {
        let [px, py, _] = self.ranks;
        [rank % px, (rank / px) % py, rank / (px * py)]
    }

    /// The rank at rank-grid coordinates `c`.
    pub fn rank_at(&self, c: [usize; 3]) -> usize {
        let [px, py, _] = self.ranks;
        c[0] + px * (c[1] + py * c[2])
    }

    /// The neighbour of `rank` across its face on axis `d` (`upper` side), wrapping around a
    /// periodic axis; `None` on a physical face. A periodic axis with one rank has no
    /// neighbour: its periodic boundary copies within the block, as on one rank.
    pub fn neighbor(&self, rank: usize, d: usize, upper: bool) -> Option<usize> {
        let mut c = self.coords(rank);
        let p = self.ranks[d];
        if p == 1 {
            return None;
        }
        if upper {
            if c[d] + 1 == p {
                if !self.periodic[d] {
                    return None;
                }
                c[d] = 0;
            } else {
                c[d] += 1;
            }
        } else if c[d] == 0 {
            if !self.periodic[d] {
                return None;
            }
            c[d] = p - 1;
        } else {
            c[d] -= 1;
        }
        Some(self.rank_at(c))
    }

    /// The block of `rank`.
    pub fn block(&self, rank: usize) -> Block {
        let c = self.coords(rank);
        let mut rank_face = [false; 6];
        for d in 0..3 {
            for upper in [false, true] {
                rank_face[2 * d + usize::from(upper)] = self.neighbor(rank, d, upper).is_some();
            }
        }
        Block {
            lo: [0, 1, 2].map(|d| self.cuts[d][c[d]]),
            hi: [0, 1, 2].map(|d| self.cuts[d][c[d] + 1]),
            global: [0, 1, 2].map(|d| *self.cuts[d].last().unwrap()),
            rank_face,
        }
    }
}

/// A balanced rank grid for `n` ranks over the active axes of a grid of `global` cells (as
/// `MPI_Dims_create` would: factors as equal as possible), preferring to cut the axes with the
/// most cells, and never an axis in `keep` (e.g. the gravity axis of a hydrostatic column).
pub fn balanced_ranks(n: usize, global: [usize; 3], dim: usize, keep: [bool; 3]) -> [usize; 3] {
    let mut ranks = [1usize; 3];
    // prime factors, largest first
    let mut factors = Vec::new();
    let mut m = n;
    let mut f = 2;
    while m > 1 {
        while m.is_multiple_of(f) {
            factors.push(f);
            m /= f;
        }
        f += 1;
    }
    factors.reverse();
    for f in factors {
        // the axis with the most cells per rank that can take the factor
        let best = (0..dim)
            .filter(|&d| !keep[d] && global[d] >= ranks[d] * f)
            .max_by(|&a, &b| {
                let (ca, cb) = (global[a] / ranks[a], global[b] / ranks[b]);
                ca.cmp(&cb).then(b.cmp(&a))
            });
        match best {
            Some(d) => ranks[d] *= f,
            None => ranks[0] *= f, // reported by `Decomposition::uniform`
        }
    }
    ranks
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uneven_cuts_cover_the_grid_and_neighbours_wrap_only_on_periodic_axes() {
        let d = Decomposition::uniform([10, 7, 1], [3, 2, 1], [true, false, false]).unwrap();
        assert_eq!(d.cuts[0], vec![0, 4, 7, 10]);
        assert_eq!(d.cuts[1], vec![0, 4, 7]);
        assert_eq!(d.size(), 6);
        // rank 0 is at (0, 0): x wraps to rank 2, y has no lower neighbour
        assert_eq!(d.neighbor(0, 0, false), Some(2));
        assert_eq!(d.neighbor(0, 1, false), None);
        assert_eq!(d.neighbor(0, 1, true), Some(3));
        let b = d.block(4);
        assert_eq!((b.lo, b.hi), ([4, 4, 0], [7, 7, 1]));
        assert_eq!(b.rank_face, [true, true, true, false, false, false]);
        assert!(Decomposition::uniform([3, 1, 1], [4, 1, 1], [false; 3]).is_err());
        assert_eq!(balanced_ranks(4, [64, 64, 1], 2, [false; 3]), [2, 2, 1]);
        assert_eq!(
            balanced_ranks(2, [64, 64, 1], 2, [false, true, false]),
            [2, 1, 1]
        );
        assert_eq!(balanced_ranks(3, [100, 1, 1], 1, [false; 3]), [3, 1, 1]);
    }
}
