//! Opening the workbench database: SQLite by default, created on first use,
//! migrated at start-up, WAL journal and foreign keys on.

use std::str::FromStr;
use std::time::Duration;

use sqlx::SqlitePool;
use sqlx::migrate::Migrator;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};

/// Where the workbench keeps its data unless `--database` / `DATABASE_URL` say otherwise.
pub const DEFAULT_DATABASE_URL: &str = "sqlite://data/shopkeeper.db";

/// The migrations in `server/migrations`, embedded in the binary.
pub static MIGRATOR: Migrator = sqlx::migrate!("./migrations");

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

/// A second pool on the database at `url` with a single connection, for the workbench's label
/// writes (`AppState::writer`); an in-memory database has no second view, so it gets `pool`.
pub async fn connect_writer(url: &str, pool: &SqlitePool) -> Result<SqlitePool, DbError> {
    if url.contains(":memory:") || url.contains("mode=memory") {
        return Ok(pool.clone());
    }
    let options = options(url)?;
    SqlitePoolOptions::new()
        .max_connections(1)
        .connect_with(options)
        .await
        .map_err(|source| DbError::Open { url: url.to_owned(), source })
}

/// Opens (creating if needed) and migrates the database at `url`.
///
/// Transactions that write start with `BEGIN IMMEDIATE` (`pool.begin_with`), so concurrent
/// writers queue on the busy timeout instead of failing when a read lock cannot be upgraded.
pub async fn connect(url: &str) -> Result<SqlitePool, DbError> {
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
    Ok(pool)
}
