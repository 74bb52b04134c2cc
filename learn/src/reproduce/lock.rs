//! Keeps two `shopkeeper reproduce` processes on one output folder out of each other's way.
//! A process holds an exclusive lock on each fold folder it may train or predict
//! (`folds/fold-K/.lock`) for as long as it runs: a second process asking for one of those
//! folds is refused in one line before it trains or writes anything (two trainers of one run
//! would overwrite each other's checkpoints; two systems merged into one fold's
//! `predictions.csv` at once would lose one). `settings.json` is read, merged and rewritten,
//! and a report written, under the folder's own lock (`OUT/.lock`), waited for, held for
//! moments; each process's report covers the folds it was asked for, so after runs of several
//! processes `--report-only` rebuilds the folder's whole report. `--report-only` takes only
//! the folder lock, so a report can be rebuilt while folds train.
//!
//! The lock files stay (empty, ignored by git): removing one that another process may have
//! open would let a third lock a new file beside it. On a filesystem without file locks
//! (some network or FUSE mounts) nothing is locked and `reproduce` runs as it did before locks.

use std::fs::{File, OpenOptions, TryLockError};
use std::path::{Path, PathBuf};

use super::ReproduceError;

/// The lock file of a folder.
pub const LOCK_FILE: &str = ".lock";

/// The fold folders a process holds; released when dropped (or when the process ends).
pub struct FoldLocks {
    _files: Vec<File>,
}

fn open(dir: &Path) -> Result<(File, PathBuf), ReproduceError> {
    std::fs::create_dir_all(dir)
        .map_err(|source| ReproduceError::Write { path: dir.to_owned(), source })?;
    let path = dir.join(LOCK_FILE);
    let file = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|source| ReproduceError::Write { path: path.clone(), source })?;
    Ok((file, path))
}

/// Whether `error` says that the filesystem cannot lock files at all (`ENOLCK`, or an
/// unsupported operation), rather than that locking this file failed.
fn no_locks_here(error: &std::io::Error) -> bool {
    const ENOLCK: i32 = 37;
    error.kind() == std::io::ErrorKind::Unsupported || error.raw_os_error() == Some(ENOLCK)
}

/// Locks the folder of each of `folds` under `out` (each once), or fails naming the first
/// one another process holds (the ones locked so far are released).
pub fn folds(out: &Path, folds: &[usize]) -> Result<FoldLocks, ReproduceError> {
    let mut wanted = folds.to_vec();
    wanted.sort_unstable();
    wanted.dedup();
    let mut files = Vec::with_capacity(wanted.len());
    for k in wanted {
        let dir = out.join("folds").join(format!("fold-{k}"));
        let (file, path) = open(&dir)?;
        match file.try_lock() {
            Ok(()) => files.push(file),
            Err(TryLockError::WouldBlock) => return Err(ReproduceError::InUse { path: dir }),
            Err(TryLockError::Error(source)) if no_locks_here(&source) => {}
            Err(TryLockError::Error(source)) => return Err(ReproduceError::Lock { path, source }),
        }
    }
    Ok(FoldLocks { _files: files })
}

/// Runs `f` holding the lock of the folder `dir` itself, waiting for it if another process
/// holds it (only ever for the moments of a shared file's read and rewrite, or a report).
pub fn folder<T>(
    dir: &Path,
    f: impl FnOnce() -> Result<T, ReproduceError>,
) -> Result<T, ReproduceError> {
    let (file, path) = open(dir)?;
    match file.lock() {
        Ok(()) => {}
        Err(source) if no_locks_here(&source) => {}
        Err(source) => return Err(ReproduceError::Lock { path, source }),
    }
    let result = f();
    drop(file);
    result
}
