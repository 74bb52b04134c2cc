//! Server-side state shared by the router and every server function.

use axum::extract::FromRef;
use leptos::prelude::LeptosOptions;
use sqlx::SqlitePool;

/// Everything a request handler or server function may need; cloned cheaply
/// (the pool is reference-counted). Server functions read it with
/// `expect_context::<AppState>()`, which `leptos_routes` provides.
#[derive(Clone, FromRef)]
pub struct AppState {
    pub leptos_options: LeptosOptions,
    pub pool: SqlitePool,
}
