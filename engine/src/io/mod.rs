//! Input/output: VTK XML writers for ParaView and checkpoint files. Every file is written
//! atomically ([`write_atomic`]): a reader (or a run killed mid-write) sees the old file or
//! the new one, never a truncated one.

pub mod checkpoint;
pub mod vtk;

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The temporary file [`write_atomic`] writes before renaming it to `path`: a hidden name in
/// the same directory (a rename is atomic only within one file system).
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Write `bytes` to `path` atomically: into [`temporary_path`], then renamed over `path`.
/// The temporary file is removed if either step fails.
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    write_atomic_with(path, |out| out.write_all(bytes.as_ref()))
}

/// Stream a file atomically: `body` writes into a buffered [`temporary_path`], which is
/// renamed over `path` only when `body` and the flush succeed (else it is removed). The VTK
/// writers stream their arrays through this without building the file in memory.
pub fn write_atomic_with(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = temporary_path(path);
    let result = (|| {
        let mut out = BufWriter::with_capacity(1 << 20, File::create(&tmp)?);
        body(&mut out)?;
        out.into_inner().map_err(|e| e.into_error())?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Can a file be written at `path`? Creates and removes its temporary file (the directory
/// must exist); the error names nothing, the caller adds the path.
pub fn check_writable(path: &Path) -> io::Result<()> {
    if path.is_dir() {
        return Err(io::Error::new(
            io::ErrorKind::IsADirectory,
            "is a directory, not a file",
        ));
    }
    let tmp = temporary_path(path);
    std::fs::write(&tmp, b"")?;
    std::fs::remove_file(&tmp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("mpmice-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.txt");
        write_atomic(&path, "one").unwrap();
        write_atomic(&path, "two").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "two");
        assert!(!temporary_path(&path).exists());
        check_writable(&path).unwrap();
        assert!(check_writable(&dir).is_err(), "a directory is not a file");
        assert!(check_writable(&dir.join("no-such-dir").join("b")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
