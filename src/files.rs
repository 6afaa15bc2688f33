//! Reading input files with limits: a spec, a map image, a certificate or a
//! run file is a regular file of bounded size. A FIFO, a device (e.g.
//! `/dev/zero`) or a directory is refused before it is opened, so reading
//! never blocks forever or grows without bound.

use std::io::Read;
use std::path::Path;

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
