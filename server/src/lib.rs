//! The `shopkeeper` binary's library half: storage, the web router and the
//! subcommands, kept out of `main.rs` so integration tests can drive them.

pub mod cli;
pub mod db;
pub mod export;
pub mod migrate;
pub mod study;
pub mod upload;
pub mod web;
