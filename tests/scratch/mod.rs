//! A scratch directory for the tests that run the `mpmice` binary: created empty under the
//! system's temporary directory, removed when the test passes, kept when it fails (its
//! files are the evidence).
#![allow(dead_code)]

use std::ops::Deref;
use std::path::{Path, PathBuf};

/// An empty directory `<tmp>/mpmice-<prefix>-<pid>-<name>`, removed on drop unless the
/// thread is panicking.
pub struct ScratchDir(PathBuf);

impl ScratchDir {
    pub fn new(prefix: &str, name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("mpmice-{prefix}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        ScratchDir(d)
    }
}

impl Deref for ScratchDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
