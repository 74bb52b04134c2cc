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

/// The environment variable that moves the store tests onto PostgreSQL: the URL of a
/// throwaway server's database (`scripts/test.sh` starts a private one and sets it). Each test
/// then gets a database of its own on that server. Unset, every test uses SQLite.
pub const TEST_POSTGRES: &str = "SHOPKEEPER_TEST_POSTGRES";

/// A fresh, migrated, empty workbench database on the backend under test (see
/// [`TEST_POSTGRES`]): SQLite in memory, or a new database on the PostgreSQL server.
pub async fn fresh_db() -> app::store::Db {
    match postgres_url() {
        None => server::db::connect("sqlite::memory:").await.unwrap(),
        Some(url) => server::db::connect(&fresh_postgres(&url).await).await.unwrap(),
    }
}

/// The PostgreSQL server of this run, if the tests run on PostgreSQL.
pub fn postgres_url() -> Option<String> {
    std::env::var(TEST_POSTGRES).ok().filter(|url| !url.is_empty())
}

/// Creates a database of its own on the server at `url` and returns its URL.
pub async fn fresh_postgres(url: &str) -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let name = format!(
        "test_{}_{}_{}",
        std::process::id(),
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_micros(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    );
    let admin = sqlx::PgPool::connect(url).await.expect("the PostgreSQL test server");
    sqlx::query(&format!("CREATE DATABASE {name}")).execute(&admin).await.unwrap();
    admin.close().await;
    let (base, _) = url.rsplit_once('/').expect("a database name in the URL");
    format!("{base}/{name}")
}

/// Runs `$body` with `$pool` bound to the backend's own pool, for the tests' runtime queries
/// (written with `$1` parameters, which both backends read).
#[macro_export]
macro_rules! on_db {
    ($db:expr, |$pool:ident| $body:expr) => {
        match $db {
            app::store::Db::Sqlite($pool) => $body,
            app::store::Db::Postgres($pool) => $body,
        }
    };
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
mod store;
mod web;
