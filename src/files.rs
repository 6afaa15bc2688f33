//! Reading input files with limits: a spec, a map image, a certificate or a
//! run file is a regular file of bounded size. A FIFO, a device (e.g.
//! `/dev/zero`) or a directory is refused before it is opened, so reading
//! never blocks forever or grows without bound.
//!
//! Writing outputs: each is checked before any work ([`check_outputs`]: a
//! symlink, device, FIFO or folder at the destination is refused) and
//! written atomically ([`write_atomic`]: a temporary file beside it, then a
//! rename), by the CLI and the Python bindings alike.

use std::io::Read;
use std::path::{Path, PathBuf};

/// Largest spec file read (16 MiB; shipped specs are a few KiB).
pub const MAX_SPEC_BYTES: u64 = 16 << 20;
/// Largest occupancy-map image read (256 MiB: a 16,000 x 16,000 PGM).
pub const MAX_MAP_BYTES: u64 = 256 << 20;
/// Largest certificate read (256 MiB; shipped certificates are under 100 KiB).
pub const MAX_CERT_BYTES: u64 = 256 << 20;
/// Largest `run.json` read (1 MiB; a run file is under 10 KiB).
pub const MAX_RUN_BYTES: u64 = 1 << 20;

/// Reads a regular file of at most `max` bytes.
pub fn read_bounded(path: &Path, max: u64) -> std::io::Result<Vec<u8>> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file (a directory, FIFO or device is not read)",
        ));
    }
    let too_big = || {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than the limit of {max} bytes"),
        )
    };
    if meta.len() > max {
        return Err(too_big());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // the file may grow after the size check: read at most one byte past the limit
    std::fs::File::open(path)?
        .take(max + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(too_big());
    }
    Ok(bytes)
}

/// Temporary files being written, removed by the signal handler.
static TEMPS: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Removes the temporary files being written: a signal handler's work
/// (the CLI's; the library installs none).
pub fn remove_temps() {
    if let Ok(t) = TEMPS.lock() {
        for p in t.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// A temporary file beside its destination, removed when dropped unless
/// renamed into place.
pub struct Temp(PathBuf);

impl Temp {
    /// Registers the temporary path and creates it at once, so it is
    /// cleaned up from the first moment it could exist.
    pub fn beside(path: &Path) -> Temp {
        let tmp = temp_beside(path);
        if let Ok(mut t) = TEMPS.lock() {
            t.push(tmp.clone());
        }
        let _ = std::fs::File::create(&tmp);
        Temp(tmp)
    }
    /// Where to write.
    pub fn path(&self) -> &Path {
        &self.0
    }
    /// Renames it into place.
    pub fn persist(self, path: &Path) -> std::io::Result<()> {
        std::fs::rename(&self.0, path)
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
        if let Ok(mut t) = TEMPS.lock() {
            t.retain(|p| *p != self.0);
        }
    }
}

/// Checks the output paths of a subcommand before any work: none is `-`
/// unless stdout is allowed for it, no two are the same file, each one's
/// folder exists, and nothing but a regular file is replaced (a symlink, a
/// device or a folder at the destination is refused).
pub fn check_outputs(outputs: &[(&str, &Path)]) -> Result<(), String> {
    let mut seen: Vec<(PathBuf, &str)> = Vec::new();
    for (flag, path) in outputs {
        if path.as_os_str() == "-" {
            return Err(format!(
                "{flag} -: this output is a file (only --json writes to stdout with `-`)"
            ));
        }
        let name = path
            .file_name()
            .ok_or_else(|| format!("{flag} {}: not a file name", path.display()))?;
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let dir = std::fs::canonicalize(dir)
            .ok()
            .filter(|d| d.is_dir())
            .ok_or_else(|| {
                format!(
                    "{flag} {}: folder {} does not exist",
                    path.display(),
                    dir.display()
                )
            })?;
        if let Ok(m) = std::fs::symlink_metadata(path)
            && !m.file_type().is_file()
        {
            return Err(format!(
                "{flag} {}: exists and is not a regular file (a symlink, device or folder is not replaced)",
                path.display()
            ));
        }
        let full = dir.join(name);
        if let Some((_, other)) = seen.iter().find(|(p, _)| *p == full) {
            return Err(format!(
                "{flag} and {other} name the same file {}",
                path.display()
            ));
        }
        seen.push((full, flag));
    }
    Ok(())
}

/// A temporary path beside `path` with the same extension.
fn temp_beside(path: &Path) -> PathBuf {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{name}.tmp{}.{ext}", std::process::id()))
}

/// Writes a file atomically: a temp file beside it, then a rename; the
/// temp file is removed on every exit path (errors, signals).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = Temp::beside(path);
    std::fs::write(&tmp.0, bytes)?;
    tmp.persist(path)
}

/// An exclusive lock on a run directory, held while this value lives (the
/// OS drops it when the process ends, however it ends).
#[derive(Debug)]
pub struct DirLock {
    _file: std::fs::File,
}

/// Takes the lock of `dir` (creating `dir` and its `.lock` file), or says
/// that another process holds it: two trainings writing one run directory
/// would interleave their logs and checkpoints.
pub fn lock_dir(dir: &Path) -> Result<DirLock, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let p = dir.join(".lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&p)
        .map_err(|e| format!("{}: {e}", p.display()))?;
    match file.try_lock() {
        Ok(()) => Ok(DirLock { _file: file }),
        Err(std::fs::TryLockError::WouldBlock) => Err(format!(
            "{} is in use by another topocert process (it holds {}); wait for it to end, or use another folder",
            dir.display(),
            p.display()
        )),
        Err(std::fs::TryLockError::Error(e)) => Err(format!("cannot lock {}: {e}", p.display())),
    }
}

/// A document as pretty JSON with a final newline, through
/// `serde_json::Value`, so that its keys come out sorted as in every JSON
/// document of the CLI.
pub fn sorted_json(doc: &impl serde::Serialize) -> String {
    let v = serde_json::to_value(doc).unwrap_or_default();
    format!("{}\n", serde_json::to_string_pretty(&v).unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_large_files_are_refused() {
        let e = read_bounded(Path::new("/dev/zero"), 1 << 20).expect_err("device");
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let dir = tempfile::tempdir().expect("tempdir");
        let e = read_bounded(dir.path(), 1 << 20).expect_err("dir");
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let f = dir.path().join("f");
        std::fs::write(&f, vec![b'a'; 101]).expect("write");
        assert_eq!(read_bounded(&f, 101).expect("fits").len(), 101);
        let e = read_bounded(&f, 100).expect_err("too big");
        assert!(e.to_string().contains("limit of 100 bytes"), "{e}");
    }
}
