//! Several workbench processes behind one database (issue 23): `shopkeeper serve` started
//! PROCESSES times (the release binary, each on its own loopback port) against one store, and
//! EVALUATORS evaluators each giving LABELS labels, every submit sent to the processes in
//! turn and retried on the next one when it fails (a closed connection, a 5xx). With `kill`,
//! the first process is killed with SIGKILL once a third of the labels are acknowledged; the
//! others must carry on. The report checks the store afterwards: exactly EVALUATORS × LABELS
//! rows, no duplicate, no request that failed on every process, no acknowledged label lost.
//!
//!     cargo bench -p server --bench workbench -- processes [EVALUATORS LABELS PROCESSES]
//!         [--database sqlite|postgres|postgres://…] [kill]
//!
//! `SHOPKEEPER_LABEL_THINK_MS` (default 0) is how long each evaluator pauses before each
//! submit (± half, varied per evaluator so they do not march in step), as a person reading the
//! next output does; 0 sends the next submit as soon as the last is answered — the saturating
//! load, whose latencies measure the machine's throughput (Little's law: EVALUATORS requests
//! always in flight) more than what one evaluator waits.
//!
//! `--database postgres` starts a private PostgreSQL server (scripts/postgres.sh); a
//! `postgres://` URL names a server on which a fresh database is created; `sqlite` (the
//! default) is a WAL file shared by the processes.

use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::support::{Percentiles, Servers, label_form, percentiles, save_until_stored, sign_in};

#[derive(Serialize)]
pub struct Report {
    backend: String,
    processes: usize,
    evaluators: usize,
    labels_each: usize,
    killed: bool,
    /// Each evaluator's pause before a submit (ms, ± half); 0 = none.
    think_ms: u64,
    seconds: f64,
    label_submit: Percentiles,
    /// Submits that had to be sent again (to the next process) before they were stored.
    retries: usize,
    /// Submits no process stored.
    errors: usize,
    /// Label rows in the store at the end, and how many of them share a unit or a client id.
    rows: i64,
    duplicates: i64,
    /// Acknowledged labels missing from the store.
    lost: usize,
}

/// A private PostgreSQL server for the run (scripts/postgres.sh), stopped when dropped.
pub struct PrivatePostgres(std::path::PathBuf);

impl Drop for PrivatePostgres {
    fn drop(&mut self) {
        let _ = Command::new(script()).arg("stop").arg(&self.0).status();
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn script() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/postgres.sh")
}

/// The store's URL for `database` (see the module header) and what keeps it alive.
pub async fn store(database: &str, folder: &std::path::Path) -> (String, Option<PrivatePostgres>) {
    if database == "sqlite" {
        return (format!("sqlite://{}", folder.join("workbench.db").display()), None);
    }
    let (server, keep) = if database == "postgres" {
        let dir = folder.join("postgres");
        let out =
            Command::new(script()).arg("start").arg(&dir).output().expect("scripts/postgres.sh");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        (String::from_utf8(out.stdout).unwrap().trim().to_owned(), Some(PrivatePostgres(dir)))
    } else {
        (database.to_owned(), None)
    };
    let name = format!("bench_{}", std::process::id());
    let admin = sqlx::PgPool::connect(&server).await.expect("the PostgreSQL server");
    sqlx::query(&format!("CREATE DATABASE {name}")).execute(&admin).await.expect("a database");
    admin.close().await;
    let (base, _) = server.rsplit_once('/').expect("a database name in the URL");
    (format!("{base}/{name}"), keep)
}

pub async fn run(
    evaluators: usize,
    labels_each: usize,
    processes: usize,
    database: &str,
    kill: bool,
) -> Report {
    let folder = tempfile::tempdir().expect("scratch folder");
    let (url, _postgres) = store(database, folder.path()).await;
    let pool = server::db::connect(&url).await.expect("the store");
    let items = labels_each.div_ceil(3);
    let set = crate::study_of(items);
    let mut studies = Vec::new();
    for e in 0..evaluators {
        let study = server::study::import(&pool, &format!("processes {e}"), "ours", e as i64, &set)
            .await
            .expect("import")
            .study_id;
        let name = format!("evaluator{e}");
        crate::add_user(&pool, &name, app::auth::Role::Evaluator).await;
        app::pages::study::assign_evaluator(&pool, study, &name, "primary").await.expect("assign");
        studies.push((name, study));
    }
    pool.close().await;

    let mut servers = Servers::start(processes, &url, folder.path()).await;
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(evaluators)
        .timeout(Duration::from_secs(30))
        .build()
        .expect("client");
    let bases = servers.bases.clone();
    let mut sessions = Vec::new();
    for (e, (name, study)) in studies.iter().enumerate() {
        let (cookie, csrf) = sign_in(&client, &bases[e % processes], name).await;
        sessions.push((cookie, csrf, *study));
    }

    let think = std::env::var("SHOPKEEPER_LABEL_THINK_MS")
        .ok()
        .map(|v| v.parse::<u64>().expect("SHOPKEEPER_LABEL_THINK_MS: milliseconds"))
        .unwrap_or(0);
    let acknowledged = Arc::new(AtomicUsize::new(0));
    let bases = Arc::new(bases);
    let start = Instant::now();
    let tasks: Vec<_> = sessions
        .into_iter()
        .enumerate()
        .map(|(e, (cookie, csrf, study))| {
            let (client, bases, acknowledged) =
                (client.clone(), bases.clone(), acknowledged.clone());
            tokio::spawn(async move {
                let (mut submits, mut acks, mut retries, mut errors) =
                    (Vec::new(), Vec::new(), 0, 0);
                for unit in 0..labels_each {
                    if think > 0 {
                        let spread = (e as u64 * 7919 + unit as u64 * 104_729) % 1000;
                        let ms = think / 2 + think * spread / 1000;
                        tokio::time::sleep(Duration::from_millis(ms)).await;
                    }
                    let (position, display) = (unit / 3, unit % 3 + 1);
                    let client_id = format!("processes-{e}-{unit}");
                    let form = label_form(&csrf, study, position, display, client_id, 3000);
                    let t = Instant::now();
                    let (stored, resent) =
                        save_until_stored(&client, &bases, e + unit, &cookie, &form).await;
                    retries += resent;
                    if stored.is_some() {
                        submits.push(t.elapsed().as_secs_f64() * 1e3);
                        acks.push((position as i64, display as i64));
                        acknowledged.fetch_add(1, Ordering::Relaxed);
                    } else {
                        errors += 1;
                    }
                }
                (submits, acks, retries, errors, study)
            })
        })
        .collect();
    let total = evaluators * labels_each;
    if kill {
        while acknowledged.load(Ordering::Relaxed) < total / 3 {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        servers.children[0].kill().expect("SIGKILL the first process");
    }
    let (mut submits, mut retries, mut errors, mut lost) = (Vec::new(), 0, 0, 0);
    let check = server::db::connect(&url).await.expect("a reading connection");
    for task in tasks {
        let (s, acks, r, f, study) = task.await.expect("evaluator task");
        submits.extend(s);
        retries += r;
        errors += f;
        let kept: std::collections::HashSet<(i64, i64)> = app::sql!(
            &check,
            all,
            "SELECT i.position, l.display_position FROM labels l
             JOIN outputs o ON o.id = l.output_id JOIN items i ON i.id = o.item_id
             WHERE i.study_id = $1",
            study
            => |r| (r.position, r.display_position)
        )
        .expect("stored labels")
        .into_iter()
        .collect();
        lost += acks.iter().filter(|key| !kept.contains(key)).count();
    }
    let seconds = start.elapsed().as_secs_f64();
    let rows = app::sql!(&check, one, r#"SELECT COUNT(*) AS "n!: i64" FROM labels"#).expect("rows");
    let duplicates = app::sql!(
        &check,
        one,
        r#"SELECT CAST(COUNT(*) - (SELECT COUNT(*) FROM (SELECT DISTINCT output_id, evaluator_id
                                                    FROM labels) units)
                   + COUNT(*) - COUNT(DISTINCT client_id) AS BIGINT) AS "n!: i64"
           FROM labels"#
    )
    .expect("duplicates");
    check.close().await;
    drop(servers);
    Report {
        backend: if url.starts_with("sqlite") { "sqlite".into() } else { "postgres".into() },
        processes,
        evaluators,
        labels_each,
        killed: kill,
        think_ms: think,
        seconds,
        label_submit: percentiles(submits),
        retries,
        errors,
        rows,
        duplicates,
        lost,
    }
}
