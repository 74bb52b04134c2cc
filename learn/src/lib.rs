//! The paper's learning system (Doering, Brščić & Kanda, THRI 2021), usable
//! and testable from the command line alone.
//!
//! A key design decision is that this crate knows nothing of the web: it never
//! depends on leptos, axum or sqlx. The workbench (`app`, `server`) calls into
//! it; it never calls out.
//!
//! Modules follow the paper's stages: [`shop`] (product databases), `sim`
//! (§3), `text`, `matching` and `clustering` (§4.2), `nets` and `train`
//! (§4.3, §5.1–5.2), `judge` and `stats` (§5.3–5.4).

pub mod clustering;
pub mod converse;
pub mod evalset;
pub mod judge;
pub mod matching;
pub mod nets;
pub mod reproduce;
pub mod shop;
pub mod sim;
pub mod stats;
pub mod text;
pub mod train;
