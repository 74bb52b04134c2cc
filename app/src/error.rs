//! The one error type of the workbench and the component that shows it.
//!
//! Server functions return `Result<T, AppError>`; internals (SQL errors, file
//! paths) are logged on the server and never reach the browser.

use leptos::prelude::*;
use leptos::server_fn::codec::JsonEncoding;
use leptos::server_fn::error::{FromServerFnError, ServerFnErrorErr};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error, Serialize, Deserialize)]
pub enum AppError {
    #[error("page not found")]
    NotFound,
    #[error("you must sign in to see this page")]
    Unauthorized,
    #[error("your account may not open this page")]
    Forbidden,
    #[error("{0}")]
    BadRequest(String),
    /// Too many attempts (sign-in throttling); the seconds to wait.
    #[error("too many sign-in attempts; try again in {0} seconds")]
    TooManyRequests(u64),

    #[error("an internal error occurred; the server log has the details")]
    Internal,
    #[error("the server could not be reached: {0}")]
    ServerFn(String),
}

impl AppError {
    /// The HTTP status the server sets when it renders this error.
    pub fn status_code(&self) -> http::StatusCode {
        use http::StatusCode;
        match self {
            AppError::NotFound => StatusCode::NOT_FOUND,
            AppError::Unauthorized => StatusCode::UNAUTHORIZED,
            AppError::Forbidden => StatusCode::FORBIDDEN,
            AppError::BadRequest(_) => StatusCode::BAD_REQUEST,
            AppError::TooManyRequests(_) => StatusCode::TOO_MANY_REQUESTS,
            AppError::Internal | AppError::ServerFn(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// Logs an internal error on the server and returns the opaque variant
    /// that is safe to send to a browser.
    #[cfg(feature = "ssr")]
    pub fn internal(context: &str, err: impl std::fmt::Display) -> Self {
        leptos::logging::error!("{context}: {err}");
        AppError::Internal
    }
}

impl FromServerFnError for AppError {
    type Encoder = JsonEncoding;

    /// A request the server cannot read (a field missing, a number that is not one) is the
    /// caller's mistake: a 400 with one plain sentence, the details only in the server log.
    /// Everything else (the network, on the browser side) stays `ServerFn`.
    fn from_server_fn_error(value: ServerFnErrorErr) -> Self {
        match value {
            ServerFnErrorErr::Args(detail) | ServerFnErrorErr::Deserialization(detail) => {
                #[cfg(feature = "ssr")]
                leptos::logging::warn!("malformed request: {detail}");
                #[cfg(not(feature = "ssr"))]
                let _ = detail;
                AppError::BadRequest(
                    "the request is malformed: a field is missing or has the wrong type".into(),
                )
            }
            other => AppError::ServerFn(other.to_string()),
        }
    }

    /// Encodes the error for the browser and, on the server, gives the response the error's
    /// HTTP status (a refused sign-in is a 400, a missing role a 403, not a generic 500).
    fn ser(&self) -> leptos::server_fn::Bytes {
        #[cfg(feature = "ssr")]
        if let Some(response) = use_context::<leptos_axum::ResponseOptions>() {
            response.set_status(self.status_code());
            if let AppError::TooManyRequests(seconds) = self {
                response
                    .insert_header(http::header::RETRY_AFTER, http::HeaderValue::from(*seconds));
            }
        }
        <Self::Encoder as leptos::server_fn::Encodes<Self>>::encode(self)
            .unwrap_or_else(|e| leptos::server_fn::Bytes::from(format!("{{\"ServerFn\":\"{e}\"}}")))
    }
}

#[cfg(feature = "ssr")]
impl From<sqlx::Error> for AppError {
    fn from(err: sqlx::Error) -> Self {
        AppError::internal("database", err)
    }
}

/// Shows an error to the user and, during server rendering, sets the
/// response's HTTP status to match it.
#[component]
pub fn ErrorTemplate(error: AppError) -> impl IntoView {
    #[cfg(feature = "ssr")]
    {
        if let Some(response) = use_context::<leptos_axum::ResponseOptions>() {
            response.set_status(error.status_code());
        }
    }
    let code = error.status_code();
    view! {
        <section class="error" role="alert">
            <h1>{format!("{} {}", code.as_u16(), code.canonical_reason().unwrap_or("error"))}</h1>
            <p>{error.to_string()}</p>
        </section>
    }
}
