//! Server-side state shared by the router and every server function.

use axum::extract::FromRef;
use leptos::prelude::LeptosOptions;

/// Everything a request handler or server function may need; cloned cheaply
/// (the pool is reference-counted). Server functions read it with
/// `expect_context::<AppState>()`, which `leptos_routes` provides.
#[derive(Clone, FromRef)]
pub struct AppState {
    pub leptos_options: LeptosOptions,
    pub pool: crate::store::Db,
    /// The pool label writes go through. On SQLite a pool of one connection, so concurrent
    /// writers wait in line on the pool (first come, first served) instead of in SQLite's
    /// sleeping busy handler; on PostgreSQL the same pool as `pool`.
    #[from_ref(skip)]
    pub writer: crate::store::Db,
    /// Whether session cookies carry `Secure` (on when served over HTTPS).
    pub secure_cookies: bool,
    /// Sign-in attempts per account and per address.
    #[from_ref(skip)]
    pub throttle: crate::throttle::SignInThrottle,
    /// The key that signs messages carried in redirects (`crate::notice`), random per start.
    #[from_ref(skip)]
    pub notice_key: std::sync::Arc<[u8; 32]>,
    /// The live shop's trained systems (`shopkeeper serve --models`), loaded once and shared.
    #[from_ref(skip)]
    pub shop: Option<std::sync::Arc<learn::converse::Shopkeepers>>,
}

impl AppState {
    /// State for a workbench on plain HTTP (a local address or behind a proxy that
    /// terminates TLS without `--secure-cookies`).
    pub fn new(leptos_options: LeptosOptions, pool: crate::store::Db) -> AppState {
        AppState {
            leptos_options,
            writer: pool.clone(),
            pool,
            secure_cookies: false,
            throttle: crate::throttle::SignInThrottle::default(),
            notice_key: std::sync::Arc::new(random_key()),
            shop: None,
        }
    }
}

/// 256 random bits for [`AppState::notice_key`].
fn random_key() -> [u8; 32] {
    use rand::RngCore;
    let mut key = [0_u8; 32];
    rand::rng().fill_bytes(&mut key);
    key
}
