//! The cross-crate integration tests, one binary. Each module says what
//! belongs in it.

mod clustering;
mod import;
mod matching;
mod nets;
mod simulate;
mod stats;
mod web;
