//! The store on both backends (issue 23): the PostgreSQL schema is SQLite's, the revision
//! rule holds when writers race, and two workbench processes on one PostgreSQL database serve
//! one evaluator whichever of them a request reaches. The tests that need PostgreSQL run when
//! `SHOPKEEPER_TEST_POSTGRES` names a server (`scripts/test.sh` starts one) and say that they
//! were skipped otherwise.

use std::collections::{BTreeMap, BTreeSet};

use http::StatusCode;

use crate::labeling::{Bench, evaluation_set, save_form};

/// One table as both backends describe it, in the same words.
#[derive(Debug, Default, PartialEq, Eq)]
struct Table {
    /// name → (type class, not null, default)
    columns: BTreeMap<String, (String, bool, Option<String>)>,
    primary_key: Vec<String>,
    unique: BTreeSet<Vec<String>>,
    /// (columns, referenced table, referenced columns, on delete)
    foreign_keys: BTreeSet<(Vec<String>, String, Vec<String>, String)>,
    checks: usize,
    indexes: BTreeSet<(String, Vec<String>)>,
}

/// A default as both write it: SQLite's `strftime(… 'now')` and PostgreSQL's
/// `shopkeeper_now()` are the same time; `''::text` is `''`.
fn default_value(text: &str) -> String {
    let text = text.trim();
    if text.contains("strftime") || text.contains("shopkeeper_now") {
        return "now".into();
    }
    text.split("::").next().unwrap().trim_matches('\'').to_owned()
}

fn type_class(declared: &str) -> String {
    match declared.to_ascii_lowercase().as_str() {
        "integer" | "bigint" => "integer",
        "text" => "text",
        "real" | "double precision" => "real",
        "blob" | "bytea" => "blob",
        other => panic!("a column type the schemas should not use: {other}"),
    }
    .into()
}

async fn sqlite_schema(pool: &sqlx::SqlitePool) -> BTreeMap<String, Table> {
    use sqlx::Row;
    let tables: Vec<(String, String)> = sqlx::query_as(
        "SELECT name, sql FROM sqlite_master WHERE type = 'table'
         AND name NOT LIKE 'sqlite_%' AND name <> '_sqlx_migrations'",
    )
    .fetch_all(pool)
    .await
    .unwrap();
    let mut schema = BTreeMap::new();
    for (name, sql) in tables {
        let mut table = Table::default();
        let columns = sqlx::query(&format!("SELECT * FROM pragma_table_info('{name}')"))
            .fetch_all(pool)
            .await
            .unwrap();
        let mut key: Vec<(i64, String)> = Vec::new();
        for c in columns {
            let column: String = c.get("name");
            let pk: i64 = c.get("pk");
            let notnull: i64 = c.get("notnull");
            let default: Option<String> = c.get("dflt_value");
            if pk > 0 {
                key.push((pk, column.clone()));
            }
            table.columns.insert(
                column,
                (
                    type_class(c.get("type")),
                    notnull == 1 || pk > 0,
                    default.as_deref().map(default_value),
                ),
            );
        }
        key.sort();
        table.primary_key = key.into_iter().map(|(_, c)| c).collect();
        let indexes = sqlx::query(&format!("SELECT * FROM pragma_index_list('{name}')"))
            .fetch_all(pool)
            .await
            .unwrap();
        for index in indexes {
            let index_name: String = index.get("name");
            let origin: String = index.get("origin");
            let unique: i64 = index.get("unique");
            let columns: Vec<String> = sqlx::query_scalar(&format!(
                "SELECT name FROM pragma_index_info('{index_name}') ORDER BY seqno"
            ))
            .fetch_all(pool)
            .await
            .unwrap();
            match origin.as_str() {
                "u" if unique == 1 => {
                    table.unique.insert(columns);
                }
                "c" => {
                    table.indexes.insert((index_name, columns));
                }
                _ => {}
            }
        }
        let keys = sqlx::query(&format!("SELECT * FROM pragma_foreign_key_list('{name}')"))
            .fetch_all(pool)
            .await
            .unwrap();
        for k in keys {
            let on_delete: String = k.get("on_delete");
            table.foreign_keys.insert((
                vec![k.get("from")],
                k.get("table"),
                vec![k.get("to")],
                on_delete.to_lowercase().replace("no action", "none"),
            ));
        }
        table.checks = sql.matches("CHECK (").count();
        schema.insert(name, table);
    }
    schema
}

/// A PostgreSQL constraint: name, kind, columns, referenced table and columns, on delete.
type Constraint = (String, String, Vec<String>, Option<String>, Vec<String>, String);

async fn postgres_schema(pool: &sqlx::PgPool) -> BTreeMap<String, Table> {
    let tables: Vec<String> = sqlx::query_scalar(
        "SELECT table_name::text FROM information_schema.tables
         WHERE table_schema = 'public' AND table_name <> '_sqlx_migrations'",
    )
    .fetch_all(pool)
    .await
    .unwrap();
    let mut schema = BTreeMap::new();
    for name in tables {
        let mut table = Table::default();
        let columns: Vec<(String, String, String, Option<String>)> = sqlx::query_as(
            "SELECT column_name::text, data_type::text, is_nullable::text, column_default::text
             FROM information_schema.columns WHERE table_schema = 'public' AND table_name = $1",
        )
        .bind(&name)
        .fetch_all(pool)
        .await
        .unwrap();
        for (column, data_type, nullable, default) in columns {
            table.columns.insert(
                column,
                (type_class(&data_type), nullable == "NO", default.as_deref().map(default_value)),
            );
        }
        // Constraints with their columns in key order.
        let constraints: Vec<Constraint> = sqlx::query_as(
            "SELECT c.conname::text, c.contype::text,
                        ARRAY(SELECT a.attname::text FROM unnest(c.conkey) WITH ORDINALITY k (n, o)
                              JOIN pg_attribute a ON a.attrelid = c.conrelid AND a.attnum = k.n
                              ORDER BY k.o),
                        f.relname::text,
                        ARRAY(SELECT a.attname::text FROM unnest(c.confkey) WITH ORDINALITY k (n, o)
                              JOIN pg_attribute a ON a.attrelid = c.confrelid AND a.attnum = k.n
                              ORDER BY k.o),
                        c.confdeltype::text
                 FROM pg_constraint c JOIN pg_class t ON t.oid = c.conrelid
                 LEFT JOIN pg_class f ON f.oid = c.confrelid
                 WHERE t.relname = $1",
        )
        .bind(&name)
        .fetch_all(pool)
        .await
        .unwrap();
        for (_, kind, columns, referenced, referenced_columns, on_delete) in constraints {
            match kind.as_str() {
                "p" => table.primary_key = columns,
                "u" => {
                    table.unique.insert(columns);
                }
                "c" => table.checks += 1,
                "f" => {
                    let on_delete = match on_delete.as_str() {
                        "c" => "cascade",
                        "a" => "none",
                        other => panic!("on delete {other}"),
                    };
                    table.foreign_keys.insert((
                        columns,
                        referenced.unwrap(),
                        referenced_columns,
                        on_delete.into(),
                    ));
                }
                other => panic!("constraint kind {other}"),
            }
        }
        let indexes: Vec<(String, Vec<String>)> = sqlx::query_as(
            "SELECT i.relname::text,
                    ARRAY(SELECT a.attname::text FROM unnest(x.indkey) WITH ORDINALITY k (n, o)
                          JOIN pg_attribute a ON a.attrelid = x.indrelid AND a.attnum = k.n
                          ORDER BY k.o)
             FROM pg_index x JOIN pg_class i ON i.oid = x.indexrelid
             JOIN pg_class t ON t.oid = x.indrelid
             WHERE t.relname = $1
               AND NOT EXISTS (SELECT 1 FROM pg_constraint c WHERE c.conindid = x.indexrelid)",
        )
        .bind(&name)
        .fetch_all(pool)
        .await
        .unwrap();
        table.indexes = indexes.into_iter().collect();
        schema.insert(name, table);
    }
    schema
}

#[tokio::test]
async fn the_postgres_schema_is_the_sqlite_schema() {
    let Some(url) = crate::postgres_url() else {
        println!("skipped: {} not set", crate::TEST_POSTGRES);
        return;
    };
    let app::store::Db::Sqlite(sqlite) = server::db::connect("sqlite::memory:").await.unwrap()
    else {
        unreachable!()
    };
    let postgres = crate::fresh_postgres(&url).await;
    let app::store::Db::Postgres(postgres) = server::db::connect(&postgres).await.unwrap() else {
        unreachable!()
    };
    let (sqlite, postgres) = (sqlite_schema(&sqlite).await, postgres_schema(&postgres).await);
    assert_eq!(
        sqlite.keys().collect::<Vec<_>>(),
        postgres.keys().collect::<Vec<_>>(),
        "the same tables"
    );
    for (name, table) in &sqlite {
        assert_eq!(table, &postgres[name], "table {name}");
    }
    // The comparison saw the schema, not two empty descriptions.
    assert!(sqlite.len() >= 13 && sqlite.contains_key("server_keys"), "{sqlite:?}");
    assert!(sqlite["labels"].checks >= 3 && sqlite["labels"].unique.len() == 2, "{sqlite:?}");
    assert_eq!(sqlite["labels"].foreign_keys.len(), 2, "{sqlite:?}");
}

/// What the store keeps for one (output, evaluator): the label's revision, or the tombstone's
/// when there is no label.
async fn kept(db: &app::store::Db, evaluator: &str) -> (bool, i64) {
    let label: Option<i64> = crate::on_db!(db, |p| {
        sqlx::query_scalar(
        "SELECT l.revision FROM labels l JOIN users u ON u.id = l.evaluator_id WHERE u.name = $1"
    )
    .bind(evaluator)
    .fetch_optional(p)
    .await
    })
    .unwrap();
    if let Some(revision) = label {
        return (true, revision);
    }
    let tombstone: Option<i64> = crate::on_db!(db, |p| sqlx::query_scalar(
        "SELECT t.revision FROM label_tombstones t JOIN users u ON u.id = t.evaluator_id
         WHERE u.name = $1"
    )
    .bind(evaluator)
    .fetch_optional(p)
    .await)
    .unwrap();
    (false, tombstone.unwrap_or(0))
}

/// Saves and clears of one label, every revision at once in a random order, through every
/// server (two processes' pools on PostgreSQL): whatever the interleaving, the store ends on
/// the newest revision and its kind (a clear leaves no label), as if they had come in order.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_revision_rule_holds_when_writers_race() {
    let first = Bench::new().await;
    let study = first.study;
    let mut servers = vec![first];
    if let app::store::Db::Postgres(pool) = &servers[0].pool {
        // A second workbench process: its own pool and state on the same database.
        let separate = sqlx::postgres::PgPoolOptions::new()
            .max_connections(8)
            .connect_with((*pool.connect_options()).clone())
            .await
            .unwrap();
        servers.push(Bench::on(app::store::Db::Postgres(separate), study, |s| s));
    }
    let servers = std::sync::Arc::new(servers);
    let (eva, csrf) = servers[0].login("eva").await;
    for round in 0..4_u64 {
        let newest = 24_i64 * (round as i64 + 1);
        let oldest = newest - 23;
        // Which revisions are clears: a seeded choice per round, the newest one included or not.
        let clears: BTreeSet<i64> =
            (oldest..=newest).filter(|r| (r * 7 + round as i64 * 3) % 5 < 2).collect();
        // A fixed permutation per round (7 and 5 are prime to 24).
        let order: Vec<i64> = (0..24).map(|k| oldest + (k * 7 + round as i64 * 5) % 24).collect();
        let tasks: Vec<_> = order
            .into_iter()
            .map(|revision| {
                let servers = servers.clone();
                let (eva, csrf) = (eva.clone(), csrf.clone());
                let clear = clears.contains(&revision);
                tokio::spawn(async move {
                    let server = &servers[revision as usize % servers.len()];
                    let answer = if clear {
                        let form = format!(
                            "csrf={csrf}&study={study}&position=0&display=1&revision={revision}"
                        );
                        server.post("/api/clear_label", Some(&eva), &form).await
                    } else {
                        let client = format!("race-{revision}");
                        let form = save_form(&csrf, study, 0, 1, &client, revision, "correct");
                        server.post("/api/save_label", Some(&eva), &form).await
                    };
                    assert_eq!(
                        answer.status,
                        StatusCode::OK,
                        "revision {revision}: {}",
                        answer.body
                    );
                })
            })
            .collect();
        for task in tasks {
            task.await.unwrap();
        }
        let expected = (!clears.contains(&newest), newest);
        assert_eq!(kept(&servers[0].pool, "eva").await, expected, "round {round}");
    }
}

/// Two workbench processes on one PostgreSQL database: one evaluator signs in on one, and
/// every later request goes alternately to each; the session, its CSRF token and the labels
/// hold whichever process answers, and each sees what the other wrote.
#[tokio::test]
async fn two_processes_serve_one_evaluator_alternately() {
    let Some(url) = crate::postgres_url() else {
        println!("skipped: {} not set", crate::TEST_POSTGRES);
        return;
    };
    let database = crate::fresh_postgres(&url).await;
    let a = Bench::setup(server::db::connect(&database).await.unwrap(), &evaluation_set(), "ours")
        .await;
    let b = Bench::on(server::db::connect(&database).await.unwrap(), a.study, |s| s);
    let servers = [&a, &b];
    let (eva, csrf) = a.login("eva").await;
    let me = b.post("/api/me", Some(&eva), "").await;
    assert!(me.body.contains("\"eva\""), "the session reaches the other process: {}", me.body);
    let items = evaluation_set().items.len() as i64;
    for position in 0..items {
        for display in 1..=3 {
            let server = servers[(position as usize * 3 + display) % 2];
            let client = format!("alt-{position}-{display}");
            let form = save_form(&csrf, a.study, position, display, &client, 1, "correct");
            let answer = server.post("/api/save_label", Some(&eva), &form).await;
            assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
            // The same submit again, on the other process: recognised, not doubled.
            let other = servers[(position as usize * 3 + display + 1) % 2];
            let again = other.post("/api/save_label", Some(&eva), &form).await;
            assert_eq!(again.status, StatusCode::OK, "{}", again.body);
        }
    }
    assert_eq!(a.labels().await.len() as i64, items * 3);
    assert_eq!(b.labels().await.len() as i64, items * 3);
    // Signing out on one process ends the session on both.
    let out = b.post("/api/logout", Some(&eva), &format!("csrf={csrf}")).await;
    assert!(out.status.is_success() || out.status.is_redirection(), "{}", out.body);
    let me = a.post("/api/me", Some(&eva), "").await;
    assert!(!me.body.contains("\"eva\""), "signed out everywhere: {}", me.body);
}

/// Row counts per copied table, on either backend.
async fn counts(db: &app::store::Db) -> BTreeMap<&'static str, i64> {
    let mut counts = BTreeMap::new();
    for table in server::migrate::TABLES.into_iter().chain(["sessions"]) {
        let n: i64 =
            crate::on_db!(db, |p| sqlx::query_scalar(&format!("SELECT COUNT(*) FROM {table}"))
                .fetch_one(p)
                .await)
            .unwrap();
        counts.insert(table, n);
    }
    counts
}

/// `migrate-store` copies a labelled SQLite workbench to PostgreSQL: every table's rows (the
/// sessions dropped), the same labels.csv from both, accounts that sign in on the copy, new
/// rows numbered after the copied ones; a second copy into the now full target, and a copy
/// from a file that is not there, are refused with one line and write nothing.
#[tokio::test]
async fn migrate_store_copies_a_workbench_to_postgres() {
    let Some(url) = crate::postgres_url() else {
        println!("skipped: {} not set", crate::TEST_POSTGRES);
        return;
    };
    let folder = tempfile::tempdir().unwrap();
    let from = format!("sqlite://{}", folder.path().join("workbench.db").display());
    let sqlite = server::db::connect(&from).await.unwrap();
    let bench = Bench::setup(sqlite.clone(), &evaluation_set(), "ours").await;
    let study = bench.study;
    let (eva, csrf) = bench.login("eva").await;
    for (position, display, label) in
        [(0, 1, "correct"), (0, 2, "incorrect"), (1, 1, "cannot_judge")]
    {
        let mut form = save_form(
            &csrf,
            study,
            position,
            display,
            &format!("m-{position}-{display}"),
            1,
            label,
        );
        if label == "incorrect" {
            form.push_str("&category=wrong_attribute");
        }
        assert_eq!(bench.post("/api/save_label", Some(&eva), &form).await.status, StatusCode::OK);
    }
    let clear = format!("csrf={csrf}&study={study}&position=1&display=1&revision=2");
    assert_eq!(bench.post("/api/clear_label", Some(&eva), &clear).await.status, StatusCode::OK);
    let flag = format!("csrf={csrf}&study={study}&position=2&flagged=true&note=odd");
    assert_eq!(bench.post("/api/flag_item", Some(&eva), &flag).await.status, StatusCode::OK);
    let (rhea, _) = bench.login("rhea").await;
    let csv_path = format!("/studies/{study}/export/labels.csv");
    let exported = bench.get(&csv_path, Some(&rhea)).await;
    assert_eq!(exported.status, StatusCode::OK);
    let before = counts(&sqlite).await;
    assert!(before["sessions"] > 0 && before["label_tombstones"] == 1, "{before:?}");
    sqlite.close().await;

    let to = crate::fresh_postgres(&url).await;
    let copied = server::migrate::migrate_store(&from, &to).await.unwrap();
    assert_eq!(copied.len(), server::migrate::TABLES.len());
    let postgres = server::db::connect(&to).await.unwrap();
    let after = counts(&postgres).await;
    for (table, rows) in &before {
        let expected = if *table == "sessions" { 0 } else { *rows };
        assert_eq!(after[table], expected, "{table}");
    }
    let copy = Bench::on(postgres.clone(), study, |s| s);
    let (rhea, _) = copy.login("rhea").await;
    let again = copy.get(&csv_path, Some(&rhea)).await;
    assert_eq!(again.status, StatusCode::OK);
    assert_eq!(again.body, exported.body, "the same labels.csv from the copy");
    // New rows number on from the copied ones.
    let mut tx = postgres.begin().await.unwrap();
    let id =
        app::auth::ssr::insert_user(&mut tx, "newcomer", app::auth::Role::Evaluator, "password-1")
            .await
            .unwrap();
    tx.commit().await.unwrap();
    assert_eq!(id, before["users"] + 1);

    let refused = server::migrate::migrate_store(&from, &to).await.unwrap_err().to_string();
    assert!(refused.contains("already holds a workbench"), "{refused}");
    assert_eq!(counts(&postgres).await["labels"], after["labels"], "nothing written");
    let missing = format!("sqlite://{}", folder.path().join("missing.db").display());
    let cli = server::cli::migrate_store::run(server::cli::migrate_store::MigrateStoreArgs {
        from: missing,
        to: crate::fresh_postgres(&url).await,
    })
    .unwrap_err();
    let line = format!("{cli:#}");
    assert!(line.contains("missing.db: no such SQLite file") && !line.contains('\n'), "{line}");
}

/// A NUL character is refused alike on both backends, before any query (PostgreSQL cannot store
/// one in text, SQLite can): in a form field, a sign-in name, a query string or JSON, a 400 with
/// one sentence; in an evaluation set or a study name, the import's one-line error. Nothing is
/// written.
#[tokio::test]
async fn a_nul_character_is_refused_alike_on_both_backends() {
    let bench = Bench::new().await;
    let study = bench.study;
    let (eva, csrf) = bench.login("eva").await;
    let mut comment = save_form(&csrf, study, 0, 1, "nul-1", 1, "correct");
    comment = comment.replace("&comment=", "&comment=a%00b");
    let note = format!("csrf={csrf}&study={study}&position=1&flagged=true&note=x%00");
    for (path, form) in [
        ("/api/save_label", comment),
        ("/api/flag_item", note),
        ("/api/login", "name=ev%00a&password=password-1".to_owned()),
        ("/api/save_label", format!("csrf={csrf}&study={study}&client_id=\\u0000")),
    ] {
        let answer = bench.post(path, Some(&eva), &form).await;
        assert_eq!(answer.status, StatusCode::BAD_REQUEST, "{path} {form}: {}", answer.body);
        assert!(answer.body.contains("NUL"), "{}", answer.body);
    }
    let page = bench.get(&format!("/studies/{study}/results?evaluator=%00"), Some(&eva)).await;
    assert_eq!(page.status, StatusCode::BAD_REQUEST);
    assert!(bench.labels().await.is_empty(), "nothing stored");

    let mut set = evaluation_set();
    set.items[3].outputs[1].output.utterance.push('\0');
    let refused = server::study::import(&bench.pool, "with nul", "ours", 1, &set).await;
    let message = refused.unwrap_err().to_string();
    assert!(message.contains("item 4") && message.contains("NUL"), "{message}");
    let named = server::study::import(&bench.pool, "a\0b", "ours", 1, &evaluation_set()).await;
    assert!(named.unwrap_err().to_string().contains("control characters"));
    let studies: i64 =
        crate::on_db!(&bench.pool, |p| sqlx::query_scalar("SELECT COUNT(*) FROM studies")
            .fetch_one(p)
            .await)
        .unwrap();
    assert_eq!(studies, 1, "no study written");
}

/// The first researcher exists once however many set-up requests race for it (through two
/// processes' pools on PostgreSQL): a transaction that reads, decides and writes is serialised
/// on both backends (`Db::begin`), so only one sees the store without accounts.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn racing_first_setups_make_one_researcher() {
    let db = crate::fresh_db().await;
    let mut servers = vec![Bench::on(db.clone(), 0, |s| s)];
    if let app::store::Db::Postgres(pool) = &db {
        let separate = sqlx::postgres::PgPoolOptions::new()
            .max_connections(4)
            .connect_with((*pool.connect_options()).clone())
            .await
            .unwrap();
        servers.push(Bench::on(app::store::Db::Postgres(separate), 0, |s| s));
    }
    let servers = std::sync::Arc::new(servers);
    let tasks: Vec<_> = (0..6)
        .map(|k| {
            let servers = servers.clone();
            tokio::spawn(async move {
                let form = format!("name=first{k}&password=password-1&confirm=password-1");
                servers[k % servers.len()].post("/api/setup", None, &form).await.status
            })
        })
        .collect();
    let mut created = 0;
    for task in tasks {
        let status = task.await.unwrap();
        if status.is_success() || status.is_redirection() {
            created += 1;
        } else {
            assert_eq!(status, StatusCode::FORBIDDEN);
        }
    }
    let users: i64 =
        crate::on_db!(&db, |p| sqlx::query_scalar("SELECT COUNT(*) FROM users").fetch_one(p).await)
            .unwrap();
    assert_eq!((created, users), (1, 1), "one first researcher");
}
