//! Opening the workbench database: SQLite by default (created on first use, WAL journal,
//! foreign keys on) or PostgreSQL for a `postgres://` URL; migrated at start-up either way.

use std::str::FromStr;
use std::time::Duration;

use app::store::Db;
use sqlx::migrate::Migrator;
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};

/// Where the workbench keeps its data unless `--database` / `DATABASE_URL` say otherwise.
pub const DEFAULT_DATABASE_URL: &str = "sqlite://data/shopkeeper.db";

/// The SQLite migrations in `server/migrations/sqlite`, embedded in the binary.
pub static MIGRATOR: Migrator = sqlx::migrate!("./migrations/sqlite");

/// The PostgreSQL migrations in `server/migrations/postgres`, kept equivalent to SQLite's
/// (`tests/store.rs` compares the schemas).
pub static POSTGRES_MIGRATOR: Migrator = sqlx::migrate!("./migrations/postgres");

/// Connections per process on PostgreSQL: label writes and page reads share them. Of 4, 8, 16
/// and 32 measured under the two-process benchmark (README), 8 gave the lowest p99.
pub const POSTGRES_CONNECTIONS: u32 = 8;

/// [`POSTGRES_CONNECTIONS`], or `SHOPKEEPER_POSTGRES_CONNECTIONS` when set to a number ≥ 1
/// (PostgreSQL's `max_connections` bounds the sum over every process).
fn postgres_connections() -> u32 {
    std::env::var("SHOPKEEPER_POSTGRES_CONNECTIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n >= 1)
        .unwrap_or(POSTGRES_CONNECTIONS)
}

/// Whether `url` names a PostgreSQL database (`postgres://` or `postgresql://`).
pub fn is_postgres(url: &str) -> bool {
    url.starts_with("postgres://") || url.starts_with("postgresql://")
}

#[derive(Debug, thiserror::Error)]
pub enum DbError {
    #[error("invalid database url {url:?}: {source}")]
    Url { url: String, source: sqlx::Error },
    #[error("cannot create the folder {path} for the database: {source}")]
    Folder { path: String, source: std::io::Error },
    #[error("cannot open the database {url}: {source}")]
    Open { url: String, source: sqlx::Error },
    #[error("cannot migrate the database {url}: {source}")]
    Migrate { url: String, source: sqlx::migrate::MigrateError },
}

/// WAL journal (readers never wait for the writer), no fsync per commit (WAL with
/// `synchronous = NORMAL` stays consistent after a crash, losing at most the last commits on
/// power loss), foreign keys. (A memory-mapped file was measured slower under the load
/// benchmark: the remaps as the file grows cost more than the reads they save.)
fn options(url: &str) -> Result<SqliteConnectOptions, DbError> {
    Ok(SqliteConnectOptions::from_str(url)
        .map_err(|source| DbError::Url { url: url.to_owned(), source })?
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Normal)
        .foreign_keys(true)
        .busy_timeout(Duration::from_secs(5)))
}

/// The pool label writes go through (`AppState::writer`): on SQLite a second pool on the
/// database at `url` with a single connection (an in-memory database has no second view, so
/// it gets `pool`); on PostgreSQL `pool` itself, whose row locks order concurrent writers.
pub async fn connect_writer(url: &str, pool: &Db) -> Result<Db, DbError> {
    let Db::Sqlite(_) = pool else {
        return Ok(pool.clone());
    };
    if url.contains(":memory:") || url.contains("mode=memory") {
        return Ok(pool.clone());
    }
    let options = options(url)?;
    let writer = SqlitePoolOptions::new()
        .max_connections(1)
        .connect_with(options)
        .await
        .map_err(|source| DbError::Open { url: url.to_owned(), source })?;
    Ok(Db::Sqlite(writer))
}

/// Opens (creating a SQLite file if needed) and migrates the database at `url`.
///
/// Transactions that write start with `BEGIN IMMEDIATE` on SQLite (`Db::begin`), so
/// concurrent writers queue on the busy timeout instead of failing when a read lock cannot be
/// upgraded.
pub async fn connect(url: &str) -> Result<Db, DbError> {
    if is_postgres(url) {
        return connect_postgres(url).await;
    }
    let options = options(url)?.create_if_missing(true);
    let in_memory = url.contains(":memory:") || url.contains("mode=memory");
    if !in_memory
        && let Some(parent) = options.get_filename().parent().filter(|p| !p.as_os_str().is_empty())
    {
        std::fs::create_dir_all(parent)
            .map_err(|source| DbError::Folder { path: parent.display().to_string(), source })?;
    }
    // An in-memory database exists once per connection, so it gets exactly one.
    let pool = SqlitePoolOptions::new()
        .max_connections(if in_memory { 1 } else { 8 })
        .connect_with(options)
        .await
        .map_err(|source| DbError::Open { url: url.to_owned(), source })?;
    MIGRATOR.run(&pool).await.map_err(|source| DbError::Migrate { url: url.to_owned(), source })?;
    Ok(Db::Sqlite(pool))
}

/// A PostgreSQL pool, migrated. Several workbench processes may start at once against one
/// database: sqlx's migrator holds an advisory lock while it migrates, so one applies the
/// migrations and the others find them applied.
async fn connect_postgres(url: &str) -> Result<Db, DbError> {
    let options = PgConnectOptions::from_str(url)
        .map_err(|source| DbError::Url { url: redact(url), source })?;
    let pool = PgPoolOptions::new()
        .max_connections(postgres_connections())
        .acquire_timeout(Duration::from_secs(10))
        .connect_with(options)
        .await
        .map_err(|source| DbError::Open { url: redact(url), source })?;
    POSTGRES_MIGRATOR
        .run(&pool)
        .await
        .map_err(|source| DbError::Migrate { url: redact(url), source })?;
    Ok(Db::Postgres(pool))
}

/// `url` without its password, for messages.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(scheme), Some(at)) if at > scheme => {
            let credentials = &url[scheme + 3..at];
            match credentials.split_once(':') {
                Some((user, _)) => format!("{}{user}:***{}", &url[..scheme + 3], &url[at..]),
                None => url.to_owned(),
            }
        }
        _ => url.to_owned(),
    }
}
