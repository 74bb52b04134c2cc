//! The cross-crate integration tests, one binary. Each module says what
//! belongs in it; the helpers below are the ones every module shares.

use std::path::{Path, PathBuf};

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The paper authors' data beside the repository (`../shared/original`), or
/// `None` — after printing that the test was skipped — when it is absent.
pub fn original() -> Option<PathBuf> {
    let dir = root().join("../shared/original");
    if dir.join("predictions-458.csv").exists() && dir.join("databases").is_dir() {
        Some(dir)
    } else {
        println!("skipped: ../shared/original not found");
        None
    }
}

mod clustering;
mod fuzz;
mod hardening;
mod import;
mod judge;
mod labeling;
mod labeling_aids;
mod matching;
mod nets;
mod people;
mod reproduce;
mod results;
mod routes;
mod shop;
mod simulate;
mod stats;
mod web;
