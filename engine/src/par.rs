//! Deterministic parallel helpers. Reductions are done per fixed-size block and the block
//! results combined serially in block order, so a sum is bitwise identical for any thread
//! count.

use rayon::prelude::*;

/// Block length of deterministic reductions.
pub const REDUCE_BLOCK: usize = 4096;

/// Minimum chunk length for light per-element loops (and the smallest parallel piece of the
/// ICE passes). 512, not 2048: the cylinder's 48² grid (2500 storage cells) then splits into
/// a few pieces per pass instead of one, and its step on 2 threads went from 1.37–1.58 to
/// 1.20–1.32 ms (six alternating pairs; one thread 2.2–2.3 ms), with every scene bitwise
/// unchanged (each use is a per-element map or an order-free max) and `bench-gas`,
/// `bench-block` at n = 1024 unchanged within noise.
pub const MIN_LEN: usize = 512;

/// Σ f(i) over `0..n`, deterministic (fixed blocks, serial combination).
pub fn sum_by<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    let blocks = n.div_ceil(REDUCE_BLOCK);
    let partial: Vec<f64> = (0..blocks)
        .into_par_iter()
        .map(|b| {
            let lo = b * REDUCE_BLOCK;
            let hi = (lo + REDUCE_BLOCK).min(n);
            (lo..hi).map(&f).sum::<f64>()
        })
        .collect();
    partial.iter().sum()
}

/// max f(i) over `0..n` (exact in any order), `f64::NEG_INFINITY` for n = 0.
pub fn max_by<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    (0..n)
        .into_par_iter()
        .with_min_len(MIN_LEN)
        .map(&f)
        .reduce(|| f64::NEG_INFINITY, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sum_is_independent_of_thread_count() {
        let f = |i: usize| ((i as f64) * 0.37).sin() * 1e-3;
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| sum_by(100_003, f));
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(|| sum_by(100_003, f));
        assert_eq!(one.to_bits(), two.to_bits());
    }
}
