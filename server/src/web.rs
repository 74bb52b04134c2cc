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
use http::{HeaderValue, Method, StatusCode, header};
use leptos_axum::{AxumRouteListing, LeptosRoutes, generate_route_list};
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::set_header::SetResponseHeaderLayer;

/// The largest request body of every route but the upload: server functions take a few form
/// fields (a comment is at most 2,000 characters).
pub const MAX_FORM_BYTES: usize = 64 * 1024;

/// Builds the complete router of the workbench.
pub fn app(state: AppState) -> Router {
    let routes = route_list();
    let options = state.leptos_options.clone();
    // The upload has its own body limit; everything else the small one. Bodies over a limit
    // are answered 413 before a handler reads them.
    let upload = Router::new()
        .route("/studies/upload", post(crate::upload::upload))
        .layer(DefaultBodyLimit::max(crate::upload::MAX_UPLOAD_BYTES))
        .layer(RequestBodyLimitLayer::new(crate::upload::MAX_UPLOAD_BYTES));
    let pages = Router::new()
        .route("/healthz", get(|| async { "ok" }))
        .route("/studies/{study}/export/labels.csv", get(crate::export::labels_csv))
        .route("/studies/{study}/export/overlap.csv", get(crate::export::overlap_csv))
        .route("/studies/{study}/export/stats.json", get(crate::export::stats_json))
        .leptos_routes(&state, routes, move || shell(options.clone()))
        .fallback(leptos_axum::file_and_error_handler::<AppState, _>(shell))
        .layer(middleware::from_fn(refuse_nul_bodies))
        .layer(DefaultBodyLimit::max(MAX_FORM_BYTES))
        .layer(RequestBodyLimitLayer::new(MAX_FORM_BYTES));
    upload
        .merge(pages)
        .layer(middleware::from_fn(same_origin_posts))
        .layer(middleware::from_fn(refuse_nul_addresses))
        .layer(middleware::from_fn(plain_refusals))
        .layer(middleware::from_fn(asset_caching))
        .layer(security_header(header::X_FRAME_OPTIONS, "DENY"))
        .layer(security_header(header::X_CONTENT_TYPE_OPTIONS, "nosniff"))
        .layer(security_header(header::REFERRER_POLICY, "same-origin"))
        .layer(security_header(header::CONTENT_SECURITY_POLICY, "frame-ancestors 'none'"))
        .with_state(state)
}

/// A header every response carries unless its handler set one.
/// The app's routes, listed once per process. Listing them renders the app with resource
/// loading suppressed by a process-global flag (leptos_server's `SuppressResourceLoad`): a
/// resource that a render on another thread first polls meanwhile waits forever (leptos issue
/// #4773). Listed once, before the first router exists, no render can overlap it; building a
/// router per test (or per restart) would.
pub fn route_list() -> Vec<AxumRouteListing> {
    static ROUTES: std::sync::OnceLock<Vec<AxumRouteListing>> = std::sync::OnceLock::new();
    ROUTES.get_or_init(|| generate_route_list(App)).clone()
}

fn security_header(
    name: header::HeaderName,
    value: &'static str,
) -> SetResponseHeaderLayer<HeaderValue> {
    SetResponseHeaderLayer::if_not_present(name, HeaderValue::from_static(value))
}

/// The refusals that layers produce (an oversized body) in one plain sentence.
async fn plain_refusals(request: Request, next: Next) -> Response {
    let response = next.run(request).await;
    if response.status() == StatusCode::PAYLOAD_TOO_LARGE {
        return (StatusCode::PAYLOAD_TOO_LARGE, "the request is too large for this address")
            .into_response();
    }
    response
}

/// What a request with a NUL character gets. No field of the workbench holds one; PostgreSQL
/// cannot store one in text while SQLite can, so without this refusal the two backends would
/// answer the same request differently (a 500 on one).
const NUL_REFUSED: &str = "the request holds a NUL character, which no field accepts";

fn holds_encoded_nul(text: &[u8]) -> bool {
    text.windows(3).any(|w| w[0] == b'%' && w[1] == b'0' && w[2] == b'0')
}

/// A NUL in the path or the query string (`%00`) is refused before any handler reads it.
async fn refuse_nul_addresses(request: Request, next: Next) -> Response {
    let uri = request.uri();
    if holds_encoded_nul(uri.path().as_bytes())
        || uri.query().is_some_and(|q| holds_encoded_nul(q.as_bytes()))
    {
        return (StatusCode::BAD_REQUEST, NUL_REFUSED).into_response();
    }
    next.run(request).await
}

/// A NUL in a form or JSON body (a raw byte, `%00` or `\u0000`) is refused before any server
/// function reads it. The upload's files are not read here: an evaluation set with a NUL is
/// refused by its validation, naming the item (`learn::evalset::validate`).
async fn refuse_nul_bodies(request: Request, next: Next) -> Response {
    if request.method() == Method::GET || request.method() == Method::HEAD {
        return next.run(request).await;
    }
    let (parts, body) = request.into_parts();
    let Ok(bytes) = axum::body::to_bytes(body, MAX_FORM_BYTES).await else {
        return (StatusCode::PAYLOAD_TOO_LARGE, "the request is too large for this address")
            .into_response();
    };
    if bytes.contains(&0)
        || holds_encoded_nul(&bytes)
        || bytes.windows(6).any(|w| w.eq_ignore_ascii_case(b"\\u0000"))
    {
        return (StatusCode::BAD_REQUEST, NUL_REFUSED).into_response();
    }
    next.run(Request::from_parts(parts, axum::body::Body::from(bytes))).await
}

/// How long browsers keep the static files: a content-named asset (`app::assets`) for a year,
/// anything else under `/pkg/` only with revalidation, so a rebuilt bundle is never stale.
async fn asset_caching(request: Request, next: Next) -> Response {
    let path = request.uri().path().to_owned();
    let mut response = next.run(request).await;
    let status = response.status();
    let stored = status.is_success() || status == StatusCode::NOT_MODIFIED;
    if path.starts_with("/pkg/")
        && stored
        && !response.headers().contains_key(header::CACHE_CONTROL)
    {
        let value = if app::assets::is_content_named(&path) {
            app::assets::IMMUTABLE
        } else {
            app::assets::REVALIDATE
        };
        response.headers_mut().insert(header::CACHE_CONTROL, HeaderValue::from_static(value));
    }
    response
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
