//! The HTTP surface: Leptos pages and server functions, static files, and
//! plain routes, assembled in one `app(state)` so tests can call it without
//! a socket.

use app::state::AppState;
use app::{App, shell};
use axum::Router;
use axum::extract::{DefaultBodyLimit, Request};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use http::{Method, StatusCode, header};
use leptos_axum::{LeptosRoutes, generate_route_list};

/// Builds the complete router of the workbench.
pub fn app(state: AppState) -> Router {
    let routes = generate_route_list(App);
    let options = state.leptos_options.clone();
    Router::new()
        .route("/healthz", get(|| async { "ok" }))
        .route(
            "/studies/upload",
            post(crate::upload::upload)
                .layer(DefaultBodyLimit::max(crate::upload::MAX_UPLOAD_BYTES)),
        )
        .route("/studies/{study}/export/labels.csv", get(crate::export::labels_csv))
        .route("/studies/{study}/export/overlap.csv", get(crate::export::overlap_csv))
        .route("/studies/{study}/export/stats.json", get(crate::export::stats_json))
        .leptos_routes(&state, routes, move || shell(options.clone()))
        .fallback(leptos_axum::file_and_error_handler::<AppState, _>(shell))
        .layer(middleware::from_fn(same_origin_posts))
        .with_state(state)
}

/// CSRF defence in depth (besides `SameSite=Strict` cookies and per-session tokens): a
/// state-changing request whose `Origin` names another site is refused.
async fn same_origin_posts(request: Request, next: Next) -> Response {
    if request.method() != Method::GET && request.method() != Method::HEAD {
        let origin = request.headers().get(header::ORIGIN).and_then(|v| v.to_str().ok());
        let host = request.headers().get(header::HOST).and_then(|v| v.to_str().ok());
        if let Some(origin) = origin {
            let origin_host = origin.split_once("://").map(|(_, rest)| rest).unwrap_or(origin);
            if origin == "null" || host.is_none_or(|host| host != origin_host) {
                return (StatusCode::FORBIDDEN, "cross-site request refused").into_response();
            }
        }
    }
    next.run(request).await
}
