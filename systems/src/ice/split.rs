//! Race-free parallel loops over several cell arrays at once, without allocation.
//!
//! A step that updates one field of every material per cell (equilibration, exchange) must
//! hand each rayon task the *same* sub-range of N separate `Vec`s. [`Split`] cuts a bundle of
//! mutable slices (tuples, per-material arrays) at one index; [`par_rows`] recursively halves
//! the bundle at whole x-rows with `rayon::join` and calls the body once per piece with the
//! flat index of its first cell. Every cell is written by exactly one task, and nothing is
//! reduced, so results do not depend on the thread count.

use super::MAX_MATERIALS;

/// Three empty per-axis arrays: the face velocities of a material slot that is not filled.
pub static EMPTY3: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];

/// A bundle of mutable slices that can be cut at one flat index.
pub trait Split: Sized + Send {
    /// Cut at `mid`: the first part holds indices `..mid`.
    fn split_at(self, mid: usize) -> (Self, Self);
}

impl<T: Send> Split for &mut [T] {
    #[inline]
    fn split_at(self, mid: usize) -> (Self, Self) {
        if self.is_empty() {
            (self, &mut [])
        } else {
            self.split_at_mut(mid)
        }
    }
}

impl<T: Split> Split for Option<T> {
    #[inline]
    fn split_at(self, mid: usize) -> (Self, Self) {
        match self {
            Some(s) => {
                let (a, b) = s.split_at(mid);
                (Some(a), Some(b))
            }
            None => (None, None),
        }
    }
}

macro_rules! tuple_split {
    ($($t:ident $i:tt),+) => {
        #[allow(non_snake_case)]
        impl<$($t: Split),+> Split for ($($t,)+) {
            #[inline]
            fn split_at(self, mid: usize) -> (Self, Self) {
                $(let $t = self.$i.split_at(mid);)+
                (($($t.0,)+), ($($t.1,)+))
            }
        }
    };
}
tuple_split!(A 0);
tuple_split!(A 0, B 1);
tuple_split!(A 0, B 1, C 2);
tuple_split!(A 0, B 1, C 2, D 3);
tuple_split!(A 0, B 1, C 2, D 3, E 4);
tuple_split!(A 0, B 1, C 2, D 3, E 4, F 5);
tuple_split!(A 0, B 1, C 2, D 3, E 4, F 5, G 6);

/// One value per x-row of a bundle cut at flat cell indices (`row` cells per row).
pub struct PerRow<'a, T> {
    /// The values, one per row.
    pub rows: &'a mut [T],
    /// Cells per row.
    pub row: usize,
}

impl<T: Send> Split for PerRow<'_, T> {
    #[inline]
    fn split_at(self, mid: usize) -> (Self, Self) {
        let row = self.row;
        let (a, b) = Split::split_at(self.rows, mid / row);
        (PerRow { rows: a, row }, PerRow { rows: b, row })
    }
}

/// One bundle per material (slot = material index; `None` past the last material).
pub struct PerMat<T>(pub [Option<T>; MAX_MATERIALS]);

impl<T> PerMat<T> {
    /// Empty.
    pub fn new() -> Self {
        Self(std::array::from_fn(|_| None))
    }
    /// Bundle of material `m`.
    #[inline]
    pub fn get(&mut self, m: usize) -> &mut T {
        self.0[m].as_mut().expect("material slot")
    }
}

impl<T> Default for PerMat<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Split> Split for PerMat<T> {
    fn split_at(self, mid: usize) -> (Self, Self) {
        let mut a = PerMat::new();
        let mut b = PerMat::new();
        for (m, s) in self.0.into_iter().enumerate() {
            let (x, y) = s.split_at(mid);
            a.0[m] = x;
            b.0[m] = y;
        }
        (a, b)
    }
}

/// Query items placed by material index (a stack array: no allocation per step).
pub fn by_index<'a, T>(
    items: impl Iterator<Item = (&'a mpmice_engine::components::Material, T)>,
) -> [Option<T>; MAX_MATERIALS] {
    let mut out: [Option<T>; MAX_MATERIALS] = std::array::from_fn(|_| None);
    for (mat, t) in items {
        out[mat.index] = Some(t);
    }
    out
}

/// Run `body(first_index, piece)` over pieces of `len` cells cut at multiples of `row`
/// cells, in parallel; a piece is at least `min_len` cells unless it is the whole range.
/// Each piece runs through [`mpmice_engine::cpu::wide`]: pass `body` as an
/// `#[inline(always)]` closure so that it is compiled into the wide path.
pub fn par_rows<S, F>(bundle: S, len: usize, row: usize, min_len: usize, body: F)
where
    S: Split,
    F: Fn(usize, S) + Sync,
{
    rec(bundle, 0, len, row.max(1), min_len.max(1), &body);
}

fn rec<S, F>(bundle: S, offset: usize, len: usize, row: usize, min_len: usize, body: &F)
where
    S: Split,
    F: Fn(usize, S) + Sync,
{
    let rows = len / row;
    if len < 2 * min_len || rows < 2 {
        mpmice_engine::cpu::wide(
            #[inline(always)]
            || body(offset, bundle),
        );
        return;
    }
    let mid = (rows / 2) * row;
    let (a, b) = bundle.split_at(mid);
    rayon::join(
        || rec(a, offset, mid, row, min_len, body),
        || rec(b, offset + mid, len - mid, row, min_len, body),
    );
}

/// Run `body(first_index, piece, work)` over `work.len()` pieces of whole rows, in parallel,
/// each with its own work item: of the R = `len`/`row` rows, piece p holds rows
/// [p R/P, (p + 1) R/P) (P = `work.len()` ≤ R, so no piece is empty). Each piece runs
/// through [`mpmice_engine::cpu::wide`], as in [`par_rows`].
pub fn par_pieces<S, W, F>(bundle: S, len: usize, row: usize, work: &mut [W], body: F)
where
    S: Split,
    W: Send,
    F: Fn(usize, S, &mut W) + Sync,
{
    let row = row.max(1);
    let cut = Pieces {
        rows: len / row,
        count: work.len(),
        row,
    };
    rec_pieces(bundle, 0, work, &cut, &body);
}

/// Where the pieces of [`par_pieces`] start.
struct Pieces {
    rows: usize,
    count: usize,
    row: usize,
}

impl Pieces {
    /// First flat index of piece `p`.
    fn start(&self, p: usize) -> usize {
        p * self.rows / self.count * self.row
    }
}

fn rec_pieces<S, W, F>(bundle: S, first: usize, work: &mut [W], cut: &Pieces, body: &F)
where
    S: Split,
    W: Send,
    F: Fn(usize, S, &mut W) + Sync,
{
    match work.len() {
        0 => {}
        1 => mpmice_engine::cpu::wide(
            #[inline(always)]
            || body(cut.start(first), bundle, &mut work[0]),
        ),
        n => {
            let half = n / 2;
            let mid = cut.start(first + half) - cut.start(first);
            let (a, b) = bundle.split_at(mid);
            let (wa, wb) = work.split_at_mut(half);
            rayon::join(
                || rec_pieces(a, first, wa, cut, body),
                || rec_pieces(b, first + half, wb, cut, body),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_index_written_once_per_material() {
        let mut a = vec![0usize; 1000];
        let mut b = vec![0usize; 1000];
        let mut pm: PerMat<&mut [usize]> = PerMat::new();
        pm.0[0] = Some(&mut a);
        pm.0[1] = Some(&mut b);
        par_rows(pm, 1000, 10, 50, |off, mut p: PerMat<&mut [usize]>| {
            for m in 0..2 {
                for (k, x) in p.get(m).iter_mut().enumerate() {
                    *x += off + k + m;
                }
            }
        });
        assert!(a.iter().enumerate().all(|(i, x)| *x == i));
        assert!(b.iter().enumerate().all(|(i, x)| *x == i + 1));
    }

    #[test]
    fn pieces_cover_every_row_once_in_order() {
        let (row, rows) = (3, 11);
        let mut a = vec![usize::MAX; row * rows];
        let mut work = vec![Vec::new(); 4];
        par_pieces(
            &mut a[..],
            row * rows,
            row,
            &mut work,
            #[inline(always)]
            |off, p: &mut [usize], w| {
                w.push(off);
                for (k, x) in p.iter_mut().enumerate() {
                    *x = off + k;
                }
            },
        );
        assert!(a.iter().enumerate().all(|(i, x)| *x == i));
        // piece p starts at row p·11/4: rows 0, 2, 5, 8
        assert_eq!(work, [[0], [6], [15], [24]]);
    }
}
