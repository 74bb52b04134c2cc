//! Keeps two `shopkeeper reproduce` processes on one output folder out of each other's way.
//! A process holds an exclusive lock on each fold folder it may train or predict
//! (`folds/fold-K/.lock`) for as long as it runs: a second process asking for one of those
//! folds stops at once with a one-line error, before it touches a checkpoint, a run or a
//! fold's `predictions.csv` (two trainers of one run would overwrite each other's checkpoints;
//! two systems merged into one fold's predictions at once would lose one). What every fold
//! shares — `settings.json` and the reports — is read and rewritten under the folder's own
//! lock (`OUT/.lock`), waited for, held for moments. `--report-only` takes only that one, so a
//! report can be rebuilt while folds train. The lock files stay (empty, ignored by git):
//! removing one another process may have open would let a third lock a new file beside it.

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

/// Locks the folder of each of `folds` under `out`, or fails naming the first one another
/// process holds (the ones locked so far are released).
pub fn folds(out: &Path, folds: &[usize]) -> Result<FoldLocks, ReproduceError> {
    let mut files = Vec::with_capacity(folds.len());
    for &k in folds {
        let (file, path) = open(&out.join("folds").join(format!("fold-{k}")))?;
        match file.try_lock() {
            Ok(()) => files.push(file),
            Err(TryLockError::WouldBlock) => return Err(ReproduceError::InUse { path }),
            Err(TryLockError::Error(source)) => return Err(ReproduceError::Write { path, source }),
        }
    }
    Ok(FoldLocks { _files: files })
}

/// Runs `f` holding the lock of the folder `dir` itself, waiting for it if another process
/// holds it (only ever for the moments of a shared file's read and rewrite).
pub fn folder<T>(
    dir: &Path,
    f: impl FnOnce() -> Result<T, ReproduceError>,
) -> Result<T, ReproduceError> {
    let (file, path) = open(dir)?;
    file.lock().map_err(|source| ReproduceError::Write { path, source })?;
    let result = f();
    drop(file);
    result
}
