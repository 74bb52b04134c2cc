//! Copying a whole workbench from one store to another (`shopkeeper migrate-store`), typically
//! from the embedded SQLite file to PostgreSQL when a study outgrows one server: accounts,
//! studies, items, outputs, labels, visits, tombstones, adjudications, flags and the shared
//! keys; sessions are dropped (everyone signs in again).
//!
//! The copy is one transaction on the target: every table is read from the source in key
//! order, written, read back inside the transaction and compared (row count and SHA-256 of the
//! rows' values) before the commit; any difference rolls everything back. The tables' columns
//! come from the source's own description, so a column added by a later migration is copied
//! without a change here (the schemas are kept equal, `tests/store.rs`).

use std::fmt::Write as _;

use app::store::{Db, Tx};
use sha2::{Digest, Sha256};
use sqlx::Row;

/// The tables copied, parents before children. `sessions` is left out on purpose.
pub const TABLES: [&str; 12] = [
    "users",
    "studies",
    "transcripts",
    "items",
    "outputs",
    "assignments",
    "labels",
    "item_visits",
    "label_tombstones",
    "adjudications",
    "item_flags",
    "server_keys",
];

/// Tables whose `id` the target numbers itself from an identity (PostgreSQL) after the copy.
const NUMBERED: [&str; 6] = ["users", "studies", "transcripts", "items", "outputs", "labels"];

#[derive(Debug, thiserror::Error)]
pub enum MigrateError {
    #[error("{0}")]
    Db(#[from] crate::db::DbError),
    #[error("{table}: {source}")]
    Sql { table: String, source: sqlx::Error },
    #[error(
        "the target already holds a workbench ({0}); migrate-store copies into an empty database"
    )]
    NotEmpty(String),
    #[error("the source and the target are the same database")]
    SameDatabase,
    #[error("{table}: the copy differs from the source ({detail}); nothing was written")]
    Mismatch { table: String, detail: String },
}

/// One table's copy: rows and the checksum both sides agreed on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Copied {
    pub table: String,
    pub rows: usize,
    pub sha256: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Integer,
    Real,
    Text,
    Blob,
}

#[derive(Debug, Clone, PartialEq)]
enum Value {
    Integer(Option<i64>),
    Real(Option<f64>),
    Text(Option<String>),
    Blob(Option<Vec<u8>>),
}

impl Value {
    /// A canonical encoding for the checksum: kind, presence, length-prefixed bytes.
    fn digest(&self, hash: &mut Sha256) {
        let (tag, bytes): (u8, Option<Vec<u8>>) = match self {
            Value::Integer(v) => (1, v.map(|v| v.to_le_bytes().to_vec())),
            Value::Real(v) => (2, v.map(|v| v.to_bits().to_le_bytes().to_vec())),
            Value::Text(v) => (3, v.as_ref().map(|v| v.as_bytes().to_vec())),
            Value::Blob(v) => (4, v.clone()),
        };
        hash.update([tag, u8::from(bytes.is_some())]);
        if let Some(bytes) = bytes {
            hash.update((bytes.len() as u64).to_le_bytes());
            hash.update(&bytes);
        }
    }
}

/// Copies the workbench at `from` into the empty workbench database at `to` (both migrated
/// first), returning what was copied per table.
pub async fn migrate_store(from: &str, to: &str) -> Result<Vec<Copied>, MigrateError> {
    if from == to {
        return Err(MigrateError::SameDatabase);
    }
    let source = crate::db::connect(from).await?;
    let target = crate::db::connect(to).await?;
    let result = copy(&source, &target).await;
    source.close().await;
    target.close().await;
    result
}

/// The copy between two open stores (see the module header).
pub async fn copy(source: &Db, target: &Db) -> Result<Vec<Copied>, MigrateError> {
    let mut tx = target.begin().await.map_err(|e| sql("begin", e))?;
    let mut held = Vec::new();
    // The shared keys a server start writes do not make a workbench; the source's replace them.
    for table in TABLES.into_iter().filter(|t| *t != "server_keys") {
        let rows = count(&mut tx, table).await?;
        if rows > 0 {
            held.push(format!("{rows} {table}"));
        }
    }
    if !held.is_empty() {
        return Err(MigrateError::NotEmpty(held.join(", ")));
    }
    let mut copied = Vec::new();
    let mut selects = Vec::new();
    for table in TABLES {
        let columns = columns(source, table).await?;
        let select = select_sql(table, &columns, order_by(table));
        let rows = read_pool(source, &select, &columns).await.map_err(|e| sql(table, e))?;
        let insert = insert_sql(table, &columns);
        for row in &rows {
            insert_row(&mut tx, &insert, row).await.map_err(|e| sql(table, e))?;
        }
        copied.push(Copied { table: table.into(), rows: rows.len(), sha256: checksum(&rows) });
        selects.push((select, columns));
    }
    // Read everything back once all is written (the labels' trigger writes visits, for one).
    for (done, (select, columns)) in copied.iter().zip(&selects) {
        let back = read_tx(&mut tx, select, columns).await.map_err(|e| sql(&done.table, e))?;
        let read = checksum(&back);
        if back.len() != done.rows || read != done.sha256 {
            return Err(MigrateError::Mismatch {
                table: done.table.clone(),
                detail: format!(
                    "{} rows sha256 {} read back as {} rows sha256 {read}",
                    done.rows,
                    done.sha256,
                    back.len()
                ),
            });
        }
    }
    if let Tx::Postgres(conn) = &mut tx {
        // Ids were copied as they were; new rows number on from the largest.
        for table in NUMBERED {
            sqlx::query(&format!(
                "SELECT setval(pg_get_serial_sequence('{table}', 'id'), \
                 COALESCE((SELECT MAX(id) FROM {table}), 0) + 1, false)"
            ))
            .execute(&mut **conn)
            .await
            .map_err(|e| sql(table, e))?;
        }
    }
    tx.commit().await.map_err(|e| sql("commit", e))?;
    if let Db::Postgres(pool) = target {
        // The planner's statistics for the copied rows (autovacuum would take a while).
        sqlx::query("ANALYZE").execute(pool).await.map_err(|e| sql("analyze", e))?;
    }
    Ok(copied)
}

fn sql(table: &str, source: sqlx::Error) -> MigrateError {
    MigrateError::Sql { table: table.into(), source }
}

/// The key order rows are read in, the same on both sides.
fn order_by(table: &str) -> &'static str {
    match table {
        "assignments" => "study_id, user_id",
        "item_visits" | "item_flags" => "item_id, evaluator_id",
        "label_tombstones" => "output_id, evaluator_id",
        "adjudications" => "output_id",
        "server_keys" => "name",
        _ => "id",
    }
}

fn select_sql(table: &str, columns: &[(String, Kind)], order: &str) -> String {
    let names: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
    format!("SELECT {} FROM {table} ORDER BY {order}", names.join(", "))
}

/// The insert of one row; a visit overwrites the one the labels' time-on-item trigger wrote
/// while the labels were copied, so it ends exactly as in the source, and a shared key the
/// target's first start wrote gives way to the source's.
fn insert_sql(table: &str, columns: &[(String, Kind)]) -> String {
    let names: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
    let values: Vec<String> = (1..=names.len()).map(|i| format!("${i}")).collect();
    let mut insert =
        format!("INSERT INTO {table} ({}) VALUES ({})", names.join(", "), values.join(", "));
    if table == "item_visits" {
        let update: Vec<String> = names
            .iter()
            .filter(|n| !matches!(**n, "item_id" | "evaluator_id"))
            .map(|n| format!("{n} = excluded.{n}"))
            .collect();
        let _ = write!(
            insert,
            " ON CONFLICT (item_id, evaluator_id) DO UPDATE SET {}",
            update.join(", ")
        );
    }
    if table == "server_keys" {
        insert.push_str(" ON CONFLICT (name) DO UPDATE SET value = excluded.value");
    }
    insert
}

fn checksum(rows: &[Vec<Value>]) -> String {
    let mut hash = Sha256::new();
    for row in rows {
        for value in row {
            value.digest(&mut hash);
        }
    }
    hash.finalize().iter().fold(String::with_capacity(64), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

fn kind(declared: &str) -> Option<Kind> {
    match declared.to_ascii_lowercase().as_str() {
        "integer" | "bigint" => Some(Kind::Integer),
        "real" | "double precision" => Some(Kind::Real),
        "text" => Some(Kind::Text),
        "blob" | "bytea" => Some(Kind::Blob),
        _ => None,
    }
}

/// The table's columns and their kinds, as the source describes them.
async fn columns(db: &Db, table: &str) -> Result<Vec<(String, Kind)>, MigrateError> {
    let described: Vec<(String, String)> = match db {
        Db::Sqlite(pool) => {
            sqlx::query_as("SELECT name, type FROM pragma_table_info($1) ORDER BY cid")
                .bind(table)
                .fetch_all(pool)
                .await
        }
        Db::Postgres(pool) => {
            sqlx::query_as(
                "SELECT column_name::text, data_type::text FROM information_schema.columns
                 WHERE table_schema = current_schema() AND table_name = $1
                 ORDER BY ordinal_position",
            )
            .bind(table)
            .fetch_all(pool)
            .await
        }
    }
    .map_err(|e| sql(table, e))?;
    described
        .into_iter()
        .map(|(name, declared)| match kind(&declared) {
            Some(kind) => Ok((name, kind)),
            None => Err(MigrateError::Mismatch {
                table: table.into(),
                detail: format!("column {name} has the type {declared}, which no schema uses"),
            }),
        })
        .collect()
}

async fn count(tx: &mut Tx, table: &str) -> Result<i64, MigrateError> {
    let query = format!("SELECT COUNT(*) FROM {table}");
    match tx {
        Tx::Sqlite(conn) => sqlx::query_scalar(&query).fetch_one(&mut **conn).await,
        Tx::Postgres(conn) => sqlx::query_scalar(&query).fetch_one(&mut **conn).await,
    }
    .map_err(|e| sql(table, e))
}

/// Decodes one row by the columns' kinds.
fn decode<R: Row>(row: &R, columns: &[(String, Kind)]) -> Result<Vec<Value>, sqlx::Error>
where
    usize: sqlx::ColumnIndex<R>,
    for<'r> Option<i64>: sqlx::Decode<'r, R::Database> + sqlx::Type<R::Database>,
    for<'r> Option<f64>: sqlx::Decode<'r, R::Database> + sqlx::Type<R::Database>,
    for<'r> Option<String>: sqlx::Decode<'r, R::Database> + sqlx::Type<R::Database>,
    for<'r> Option<Vec<u8>>: sqlx::Decode<'r, R::Database> + sqlx::Type<R::Database>,
{
    columns
        .iter()
        .enumerate()
        .map(|(i, (_, kind))| {
            Ok(match kind {
                Kind::Integer => Value::Integer(row.try_get(i)?),
                Kind::Real => Value::Real(row.try_get(i)?),
                Kind::Text => Value::Text(row.try_get(i)?),
                Kind::Blob => Value::Blob(row.try_get(i)?),
            })
        })
        .collect()
}

async fn read_pool(
    db: &Db,
    query: &str,
    columns: &[(String, Kind)],
) -> Result<Vec<Vec<Value>>, sqlx::Error> {
    match db {
        Db::Sqlite(pool) => {
            sqlx::query(query).fetch_all(pool).await?.iter().map(|r| decode(r, columns)).collect()
        }
        Db::Postgres(pool) => {
            sqlx::query(query).fetch_all(pool).await?.iter().map(|r| decode(r, columns)).collect()
        }
    }
}

async fn read_tx(
    tx: &mut Tx,
    query: &str,
    columns: &[(String, Kind)],
) -> Result<Vec<Vec<Value>>, sqlx::Error> {
    match tx {
        Tx::Sqlite(conn) => sqlx::query(query)
            .fetch_all(&mut **conn)
            .await?
            .iter()
            .map(|r| decode(r, columns))
            .collect(),
        Tx::Postgres(conn) => sqlx::query(query)
            .fetch_all(&mut **conn)
            .await?
            .iter()
            .map(|r| decode(r, columns))
            .collect(),
    }
}

/// Binds `row`'s values in order to `insert` and runs it in the target's transaction.
async fn insert_row(tx: &mut Tx, insert: &str, row: &[Value]) -> Result<(), sqlx::Error> {
    macro_rules! bind_all {
        ($query:expr) => {{
            let mut query = $query;
            for value in row {
                query = match value {
                    Value::Integer(v) => query.bind(*v),
                    Value::Real(v) => query.bind(*v),
                    Value::Text(v) => query.bind(v.clone()),
                    Value::Blob(v) => query.bind(v.clone()),
                };
            }
            query
        }};
    }
    match tx {
        Tx::Sqlite(conn) => {
            bind_all!(sqlx::query(insert)).execute(&mut **conn).await?;
        }
        Tx::Postgres(conn) => {
            bind_all!(sqlx::query(insert)).execute(&mut **conn).await?;
        }
    }
    Ok(())
}
