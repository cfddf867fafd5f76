//! Writing output files without ever leaving a half-written one, and
//! without ever replacing something that is not a regular file.

use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes the temporary files of one process's concurrent writes.
static NEXT: AtomicU64 = AtomicU64::new(0);

/// What names a temporary file of [`atomic`]: `.NAME.tmpPID-N`.
const TEMPORARY: &str = ".tmp";

/// Writes `bytes` to `path` through a temporary file in the same folder and a
/// rename, so a reader sees the old file or the new one, never a torn one.
/// The file and its folder are synced before the call returns. A target that
/// exists and is not a regular file (a device, a FIFO, a symlink, a folder)
/// is refused; a failed write removes its temporary file.
pub fn atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        if !meta.file_type().is_file() {
            bail!("{} exists and is not a regular file: refusing to replace it", path.display());
        }
    }
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create folder {}", dir.display()))?;
    let name = path.file_name().with_context(|| format!("{} is not a file path", path.display()))?;
    let unique = NEXT.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{}{TEMPORARY}{}-{unique}", name.to_string_lossy(), std::process::id()));
    let written = (|| -> Result<()> {
        let mut f =
            std::fs::File::create_new(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        f.write_all(bytes)
            .and_then(|_| f.sync_all())
            .with_context(|| format!("cannot write {}", tmp.display()))?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written?;
    // The rename is durable once the folder is.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Writes a figure as `STEM.svg` and `STEM.png`, each atomically.
pub fn figure(stem: &Path, figure: &eval::plots::Figure) -> Result<()> {
    atomic(&stem.with_extension("svg"), figure.svg.as_bytes())?;
    atomic(&stem.with_extension("png"), &figure.png)
}

/// Takes an exclusive lock on `path` (created if missing), held until the
/// returned file is dropped, or says that `holder` has it. The kernel
/// drops the lock of a killed process, so a kill never leaves one stale.
pub fn lock(path: &Path, holder: &str) -> Result<std::fs::File> {
    if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create folder {}", dir.display()))?;
    }
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    match f.try_lock() {
        Ok(()) => Ok(f),
        Err(std::fs::TryLockError::WouldBlock) => bail!("{} is held by {holder}", path.display()),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("cannot lock {}", path.display()))
        }
    }
}

/// Opens the folder `dir` for one writer: creates it, takes the exclusive
/// lock `dir/lock_name` ([`lock`]), then removes the temporary files that
/// writes ([`atomic`]) killed in this folder left. With the lock held no
/// other writer is at work here, so every such file is a dead one.
pub fn lock_folder(dir: &Path, lock_name: &str, holder: &str) -> Result<std::fs::File> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let lock = lock(&dir.join(lock_name), holder)?;
    let entries = std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))?;
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if name.starts_with('.') && name.contains(TEMPORARY) {
            remove_if_exists(&e.path())?;
        }
    }
    Ok(lock)
}

/// Removes `path`; one that is not there is no error.
pub fn remove_if_exists(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("cannot remove {}", path.display()))
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_locked_folder_has_no_dead_temporaries_and_one_writer() {
        let dir = std::env::temp_dir().join(format!("xtask-lock-folder-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        // What a killed `atomic` leaves, and files that only look alike.
        for name in [".checkpoint.safetensors.tmp123-0", ".lock", ".hidden", "run.tmp1-0", "episodes.csv"] {
            std::fs::write(dir.join(name), b"x").unwrap();
        }
        let held = lock_folder(&dir, ".lock", "the test").unwrap();
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into())
            .collect();
        left.sort();
        assert_eq!(left, [".hidden", ".lock", "episodes.csv", "run.tmp1-0"]);
        let second = lock_folder(&dir, ".lock", "the test").unwrap_err().to_string();
        assert!(second.contains("is held by the test"), "{second}");
        drop(held);
        assert!(lock_folder(&dir, ".lock", "the test").is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
