//! Peak resident memory of the process, as Linux reports it (`VmHWM` in `/proc/self/status`),
//! and its reset (`clear_refs` 5), so a study can give each run its own peak and a run's
//! summary its peak.

/// Peak resident memory of this process since the last [`reset_peak_memory`] (bytes), from
/// Linux's `VmHWM`; `None` where the kernel does not say.
pub fn peak_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Reset the peak-memory mark to the current resident size (Linux `clear_refs` 5), so that
/// each run of a study reports its own peak. False where that is not possible: the peak is
/// then the process's so far, and the table says so.
pub fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_memory_sees_an_allocation_after_a_reset() {
        let linux = cfg!(target_os = "linux");
        let resettable = reset_peak_memory();
        assert!(
            resettable || !linux,
            "Linux lets a process reset its own peak-memory mark"
        );
        let Some(before) = peak_memory() else {
            assert!(!linux, "Linux reports VmHWM");
            return;
        };
        let big = vec![1u8; 256 << 20];
        std::hint::black_box(&big);
        let after = peak_memory().unwrap();
        assert!(after >= before + (200 << 20), "{before} → {after}");
    }
}
