//! The workbench's user interface: Leptos pages, components and the server
//! functions they call, compiled twice — with `ssr` into the server, with
//! `hydrate` into the browser's wasm bundle.
//!
//! A key design decision is that everything server-only (sqlx, tokio, axum,
//! `learn`) is an optional dependency behind `ssr`, so the wasm bundle never
//! contains database, model or runtime code.

// Leptos views are deeply nested types; the results page exceeds the default depth when
// the hydrate build lays out its async views.
#![recursion_limit = "256"]

pub mod app;
pub mod assets;
pub mod auth;
pub mod charts;
pub mod client;
pub mod error;
#[cfg(feature = "ssr")]
pub mod import;
#[cfg(feature = "ssr")]
pub mod markdown;
#[cfg(feature = "ssr")]
pub mod notice;
pub mod pages;
#[cfg(feature = "ssr")]
pub mod state;
#[cfg(feature = "ssr")]
pub mod store;
#[cfg(feature = "ssr")]
pub mod throttle;
pub mod when;

pub use app::{App, shell};
pub use error::AppError;

/// Browser entry point: attaches the reactive system to the server-rendered
/// HTML instead of rendering it anew.
#[cfg(feature = "hydrate")]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn hydrate() {
    console_error_panic_hook::set_once();
    leptos::mount::hydrate_body(App);
}
