//! CPU dispatch of the hot loops: a pass's body runs compiled for x86-64-v3 (AVX2, BMI1/2,
//! LZCNT, MOVBE, F16C, FMA) when the processor has it, and for baseline x86-64 (SSE2)
//! otherwise, so one downloadable binary uses the wider instructions of the machine it runs on.
//!
//! **The results are the same bits either way.** The v3 code does the same IEEE-754 operations
//! in the same order: Rust never contracts a·b + c into a fused multiply-add (only an explicit
//! `mul_add` is fused, and that is correctly rounded on both paths), never reassociates a sum,
//! and a vector lane rounds as a scalar does; libm calls (`powf`, `exp`, `ln`) are the same
//! functions on both paths. What changes is the instruction count: 3-operand AVX forms, 256-bit
//! lanes where LLVM vectorises, BMI address arithmetic. Instructions per unit-step, baseline →
//! v3 path (`docs/performance.md`): `bench-block` 706 → 576 (a binary built wholly for v3:
//! 584), `bench-gas` 2014 → 1580.
//!
//! How: [`wide`] calls its closure from a function with `#[target_feature(enable = …)]`. The
//! closure and the `#[inline(always)]` kernels it calls are inlined into that function, and
//! so compiled with its features; anything not inlined (a `#[inline(never)]` helper, a libm
//! call) runs as baseline code, which is correct on any x86-64. The check is a cached atomic
//! load per call: call it per chunk, piece, slab or row (per cell only where a cell's work is
//! hundreds of instructions, as in step 2's equilibration), not per element. A body chosen
//! through a function pointer is not inlined, so such a function enters the wide path itself.
//!
//! `MPMICE_CPU=baseline` in the environment (read once) forces the baseline path, for
//! comparisons and for the test that both paths give the same bits.

use std::sync::atomic::{AtomicU8, Ordering};

/// The instruction set the hot loops run with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Baseline x86-64 (SSE2), or a non-x86 target's default.
    Baseline,
    /// x86-64-v3: AVX2, BMI1/2, LZCNT, MOVBE, F16C, FMA.
    V3,
}

impl Level {
    /// Its name as `summary.json` and `mpmice bench` report it.
    pub fn name(self) -> &'static str {
        match self {
            Level::Baseline => "x86-64",
            Level::V3 => "x86-64-v3",
        }
    }
}

const UNSET: u8 = 0;
const BASELINE: u8 = 1;
const V3: u8 = 2;

static LEVEL: AtomicU8 = AtomicU8::new(UNSET);

/// The level the hot loops use: the processor's, unless `MPMICE_CPU=baseline` or
/// [`force_baseline`] says otherwise.
#[inline]
pub fn level() -> Level {
    match LEVEL.load(Ordering::Relaxed) {
        V3 => Level::V3,
        BASELINE => Level::Baseline,
        _ => detect(),
    }
}

#[cold]
fn detect() -> Level {
    let forced = std::env::var("MPMICE_CPU").is_ok_and(|v| v == "baseline");
    let level = if !forced && has_v3() {
        Level::V3
    } else {
        Level::Baseline
    };
    set(level);
    level
}

fn set(level: Level) {
    let v = match level {
        Level::Baseline => BASELINE,
        Level::V3 => V3,
    };
    LEVEL.store(v, Ordering::Relaxed);
}

/// Use the baseline path from now on (`true`), or the processor's again (`false`): for tests
/// that compare the two paths in one process.
pub fn force_baseline(on: bool) {
    if on {
        set(Level::Baseline);
    } else {
        set(if has_v3() { Level::V3 } else { Level::Baseline });
    }
}

#[cfg(target_arch = "x86_64")]
fn has_v3() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("avx")
        && std::arch::is_x86_feature_detected!("bmi1")
        && std::arch::is_x86_feature_detected!("bmi2")
        && std::arch::is_x86_feature_detected!("lzcnt")
        && std::arch::is_x86_feature_detected!("movbe")
        && std::arch::is_x86_feature_detected!("f16c")
        && std::arch::is_x86_feature_detected!("fma")
        && std::arch::is_x86_feature_detected!("popcnt")
}

#[cfg(not(target_arch = "x86_64"))]
fn has_v3() -> bool {
    false
}

/// Run `body` with the widest instruction set of [`level`] (the module doc says why the bits
/// do not depend on it).
#[inline(always)]
pub fn wide<R>(body: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if level() == Level::V3 {
        // SAFETY: `level` is V3 only if the processor reported every feature `v3` enables.
        return unsafe { v3(body) };
    }
    body()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,movbe,f16c,fma,popcnt")]
unsafe fn v3<R>(body: impl FnOnce() -> R) -> R {
    body()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A loop LLVM vectorises gives the same bits on both paths, and `force_baseline` switches
    /// the level both ways.
    #[test]
    fn both_paths_give_the_same_bits() {
        let x: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.731).sin()).collect();
        let kernel = || {
            x.iter()
                .zip(x.iter().skip(1))
                .map(|(a, b)| a * b + a / (1.0 + b * b))
                .collect::<Vec<f64>>()
        };
        force_baseline(true);
        assert_eq!(level(), Level::Baseline);
        let base = wide(kernel);
        force_baseline(false);
        let fast = wide(kernel);
        assert_eq!(level() == Level::V3, has_v3());
        let bits = |v: &[f64]| v.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&base), bits(&fast));
    }
}
