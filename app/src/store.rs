//! The workbench's store: one database handle over two backends, SQLite (the embedded default)
//! and PostgreSQL (several workbench processes behind one database), and the [`sql!`] macro
//! through which every query of the workbench runs.
//!
//! Each query is written once, in the SQL both backends read (`$1` parameters, `COALESCE`,
//! `CAST(.. AS BIGINT)`, `ON CONFLICT`), or as a pair where the dialects differ, and `sql!`
//! expands it twice: `sqlx::query!` against SQLite and again against PostgreSQL, both checked at
//! compile time from the committed `.sqlx/` data (the PostgreSQL text carries a trailing
//! `-- postgres` comment so the two get their own entries; `scripts/sqlx-prepare.sh` writes
//! both). The schemas give both the same Rust types: BIGINT integers, 0/1 flags, text times.
//!
//! Invariants that do not depend on the backend live in the SQL (one statement per label
//! submit, the revision rule, time on item in a trigger); SQLite's single writer connection
//! is SQLite's (`AppState::writer`); PostgreSQL uses its normal pool, row locks and the
//! label lock of its migrations.

use sqlx::{PgConnection, PgPool, Postgres, Sqlite, SqliteConnection, SqlitePool, Transaction};

/// A pool on either backend; cheap to clone.
#[derive(Clone, Debug)]
pub enum Db {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

impl Db {
    /// `"sqlite"` or `"postgres"`, for the status page and logs.
    pub fn backend(&self) -> &'static str {
        match self {
            Db::Sqlite(_) => "sqlite",
            Db::Postgres(_) => "postgres",
        }
    }

    /// A transaction that will write, one at a time: on SQLite `BEGIN IMMEDIATE` (concurrent
    /// writers queue on the busy timeout instead of failing when a read lock cannot be
    /// upgraded); on PostgreSQL the store's write lock ([`WRITE_LOCK`], a transaction-level
    /// advisory lock) taken first. These transactions read, decide and write (the first account
    /// exists only while there is none, a study's primary changes, an import checks its name),
    /// so under PostgreSQL's READ COMMITTED two of them could both decide on what neither has
    /// written yet; serialised, they behave as on SQLite. Label writes do not come here: a save
    /// is one statement and a clear uses [`Db::begin_label`].
    pub async fn begin(&self) -> Result<Tx, sqlx::Error> {
        Ok(match self {
            Db::Sqlite(pool) => Tx::Sqlite(pool.begin_with("BEGIN IMMEDIATE").await?),
            Db::Postgres(pool) => {
                let mut tx = pool.begin().await?;
                // A maintenance statement without parameters or results: nothing for `sql!`.
                sqlx::query(WRITE_LOCK).execute(&mut *tx).await?;
                Tx::Postgres(tx)
            }
        })
    }

    /// A transaction on one label (a clear): on SQLite as [`Db::begin`] (the writer is one
    /// connection anyway), on PostgreSQL without the store's write lock, so clears never wait
    /// for an import; the label's own lock orders it against that label's saves.
    pub async fn begin_label(&self) -> Result<Tx, sqlx::Error> {
        Ok(match self {
            Db::Sqlite(pool) => Tx::Sqlite(pool.begin_with("BEGIN IMMEDIATE").await?),
            Db::Postgres(pool) => Tx::Postgres(pool.begin().await?),
        })
    }

    /// Closes every connection (tests and the CLI, before the process ends).
    pub async fn close(&self) {
        match self {
            Db::Sqlite(pool) => pool.close().await,
            Db::Postgres(pool) => pool.close().await,
        }
    }
}

/// The statement that takes PostgreSQL's store-wide write lock for the rest of a transaction.
/// (Its key pair never meets a label's lock, `shopkeeper_lock_label(output, evaluator)`: no
/// account has the id 0.)
pub const WRITE_LOCK: &str = "SELECT pg_advisory_xact_lock(1954, 0)";

/// An open transaction on either backend; dropped without [`Tx::commit`] it rolls back.
#[derive(Debug)]
pub enum Tx {
    Sqlite(Transaction<'static, Sqlite>),
    Postgres(Transaction<'static, Postgres>),
}

impl Tx {
    pub async fn commit(self) -> Result<(), sqlx::Error> {
        match self {
            Tx::Sqlite(tx) => tx.commit().await,
            Tx::Postgres(tx) => tx.commit().await,
        }
    }
}

/// Where one query runs: a pool or a connection (a transaction's) of either backend.
/// [`sql!`] matches on it; nothing else needs to.
pub enum Exec<'c> {
    SqlitePool(&'c SqlitePool),
    Sqlite(&'c mut SqliteConnection),
    PostgresPool(&'c PgPool),
    Postgres(&'c mut PgConnection),
}

/// What [`sql!`] accepts as its first argument: `&Db` or `&mut Tx`.
pub trait IntoExec<'c> {
    fn exec(self) -> Exec<'c>;
}

impl<'c> IntoExec<'c> for &'c Db {
    fn exec(self) -> Exec<'c> {
        match self {
            Db::Sqlite(pool) => Exec::SqlitePool(pool),
            Db::Postgres(pool) => Exec::PostgresPool(pool),
        }
    }
}

impl<'c> IntoExec<'c> for &'c mut Tx {
    fn exec(self) -> Exec<'c> {
        match self {
            Tx::Sqlite(tx) => Exec::Sqlite(tx),
            Tx::Postgres(tx) => Exec::Postgres(tx),
        }
    }
}

/// Runs one compile-time-checked query on whichever backend its executor (`&Db` or `&mut Tx`)
/// is, and awaits it:
///
/// ```ignore
/// sql!(db, execute, "DELETE FROM sessions WHERE token_hash = $1", hash)?;      // rows affected
/// let n: i64 = sql!(db, one, r#"SELECT COUNT(*) AS "n!" FROM users"#)?;         // a scalar
/// let names = sql!(db, all, "SELECT name, role FROM users" => |r| (r.name, r.role))?;
/// let rows = sql!(db, all as Row, "SELECT id, name FROM users")?;             // a struct
/// sql!(db, one, { sqlite: "SELECT .. strftime ..", postgres: "SELECT .. to_char .." })?;
/// sql!(db, execute, ["UPDATE t SET at = ", { sqlite: "strftime(..)", postgres: "shopkeeper_now()" },
///                    " WHERE id = $1"], id)?;                        // shared parts, one pair
/// ```
///
/// `one`, `optional` and `all` are `fetch_one`, `fetch_optional` and `fetch_all`. The text of
/// one query is a string literal, a `sqlite:`/`postgres:` pair of them, or a list of parts —
/// literals both backends share and pairs where they differ — joined per backend, so a
/// dialect difference is written once, where it is, and the rest of the query once. With the
/// cargo feature `prepare-sqlite` (or `prepare-postgres`) only that backend's half is
/// compiled, which is how `scripts/sqlx-prepare.sh` describes each half against its own
/// database.
#[macro_export]
macro_rules! sql {
    // Rows mapped through a closure-like body, evaluated once per row.
    ($exec:expr, $fetch:ident, $query:tt $(, $arg:expr)* => |$row:ident| $body:expr) => {
        $crate::sql!(@run $exec, $query, [$($arg),*], map $fetch |$row| $body)
    };
    // Rows into a named struct.
    ($exec:expr, $fetch:ident as $record:path, $query:tt $(, $arg:expr)* $(,)?) => {
        $crate::sql!(@run $exec, $query, [$($arg),*], record $fetch $record)
    };
    // A statement: the number of rows it changed.
    ($exec:expr, execute, $query:tt $(, $arg:expr)* $(,)?) => {
        $crate::sql!(@run $exec, $query, [$($arg),*], execute)
    };
    // One column: scalars.
    ($exec:expr, $fetch:ident, $query:tt $(, $arg:expr)* $(,)?) => {
        $crate::sql!(@run $exec, $query, [$($arg),*], scalar $fetch)
    };

    // One text for both backends, or one `sqlite:`/`postgres:` pair: a list of one part.
    (@run $exec:expr, $sql:literal, $args:tt, $($how:tt)+) => {
        $crate::sql!(@run $exec, [$sql], $args, $($how)+)
    };
    (@run $exec:expr, { $($pair:tt)* }, $args:tt, $($how:tt)+) => {
        $crate::sql!(@run $exec, [{ $($pair)* }], $args, $($how)+)
    };
    // The four executors, each with its backend's text joined from the parts.
    (@run $exec:expr, [$($part:tt),+ $(,)?], $args:tt, $($how:tt)+) => {
        match $crate::store::IntoExec::exec($exec) {
            #[cfg(not(feature = "prepare-postgres"))]
            $crate::store::Exec::SqlitePool(e) =>
                $crate::sql!(@join sqlite, e, [$($part),+], [""], $args, $($how)+),
            #[cfg(not(feature = "prepare-postgres"))]
            $crate::store::Exec::Sqlite(e) =>
                $crate::sql!(@join sqlite, e, [$($part),+], [""], $args, $($how)+),
            #[cfg(not(feature = "prepare-sqlite"))]
            $crate::store::Exec::PostgresPool(e) =>
                $crate::sql!(@join postgres, e, [$($part),+], [""], $args, $($how)+),
            #[cfg(not(feature = "prepare-sqlite"))]
            $crate::store::Exec::Postgres(e) =>
                $crate::sql!(@join postgres, e, [$($part),+], [""], $args, $($how)+),
            #[allow(unreachable_patterns)]
            _ => unreachable!("this build describes one backend's queries only"),
        }
    };

    // One backend's text: the parts in order, each pair giving that backend's half, as the
    // `"a" + "b"` concatenation sqlx reads; the PostgreSQL text ends with its marker.
    (@join sqlite, $e:ident, [], [$($acc:tt)*], $args:tt, $($how:tt)+) => {
        $crate::sql!(@gen $e, ($($acc)*), $args, $($how)+)
    };
    (@join postgres, $e:ident, [], [$($acc:tt)*], $args:tt, $($how:tt)+) => {
        $crate::sql!(@gen $e, ($($acc)* + "\n-- postgres"), $args, $($how)+)
    };
    (@join sqlite, $e:ident,
     [{ sqlite: $s:literal, postgres: $p:literal $(,)? } $(, $rest:tt)*],
     [$($acc:tt)*], $args:tt, $($how:tt)+) => {
        $crate::sql!(@join sqlite, $e, [$($rest),*], [$($acc)* + $s], $args, $($how)+)
    };
    (@join postgres, $e:ident,
     [{ sqlite: $s:literal, postgres: $p:literal $(,)? } $(, $rest:tt)*],
     [$($acc:tt)*], $args:tt, $($how:tt)+) => {
        $crate::sql!(@join postgres, $e, [$($rest),*], [$($acc)* + $p], $args, $($how)+)
    };
    (@join $backend:ident, $e:ident, [$shared:literal $(, $rest:tt)*], [$($acc:tt)*],
     $args:tt, $($how:tt)+) => {
        $crate::sql!(@join $backend, $e, [$($rest),*], [$($acc)* + $shared], $args, $($how)+)
    };

    // What one arm runs.
    (@gen $e:ident, ($($sql:tt)+), [$($arg:expr),*], execute) => {
        ::sqlx::query!($($sql)+ $(, $arg)*).execute($e).await.map(|done| done.rows_affected())
    };
    (@gen $e:ident, ($($sql:tt)+), [$($arg:expr),*], scalar $fetch:ident) => {
        $crate::sql!(@fetch $fetch, ::sqlx::query_scalar!($($sql)+ $(, $arg)*), $e)
    };
    (@gen $e:ident, ($($sql:tt)+), [$($arg:expr),*], record $fetch:ident $record:path) => {
        $crate::sql!(@fetch $fetch, ::sqlx::query_as!($record, $($sql)+ $(, $arg)*), $e)
    };
    (@gen $e:ident, ($($sql:tt)+), [$($arg:expr),*], map $fetch:ident |$row:ident| $body:expr) => {
        $crate::sql!(@fetch $fetch, ::sqlx::query!($($sql)+ $(, $arg)*), $e)
            .map(|rows| $crate::sql!(@map $fetch, rows, |$row| $body))
    };

    (@fetch one, $q:expr, $e:expr) => { $q.fetch_one($e).await };
    (@fetch optional, $q:expr, $e:expr) => { $q.fetch_optional($e).await };
    (@fetch all, $q:expr, $e:expr) => { $q.fetch_all($e).await };
    (@map one, $rows:expr, |$row:ident| $body:expr) => { { let $row = $rows; $body } };
    (@map optional, $rows:expr, |$row:ident| $body:expr) => { $rows.map(|$row| $body) };
    (@map all, $rows:expr, |$row:ident| $body:expr) => {
        $rows.into_iter().map(|$row| $body).collect::<Vec<_>>()
    };
}
