//! Two `shopkeeper serve` processes on one PostgreSQL database, driven as a deployment drives
//! them (issue 23): studies and accounts made with the command line, evaluators labeling
//! through both processes at once, and the first process killed with SIGKILL mid-labeling.
//! The other keeps serving; every label either process acknowledged is in the store, and each
//! submit that met the dead process was resent to the living one without doubling.
//!
//! It lives in the server package, not the one integration-test binary (`tests/`), because it
//! runs the `shopkeeper` binary itself (`CARGO_BIN_EXE_shopkeeper`). It needs a PostgreSQL
//! server: `SHOPKEEPER_TEST_POSTGRES=postgres://…` (scripts/test.sh starts a private one);
//! without it the test says it was skipped.

use std::io::Write;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

// Starting the processes, signing in and the submit that goes to the next process on failure
// are the load benchmark's own (`benches/support.rs`); the percentiles are not used here.
#[allow(dead_code)]
#[path = "../benches/support.rs"]
mod support;

use support::{PASSWORD, Servers, label_form, save_until_stored, sign_in};

const BIN: &str = env!("CARGO_BIN_EXE_shopkeeper");
const EVALUATORS: usize = 6;
/// Items of `fixtures/studies/e2e-40.json` and outputs per item.
const ITEMS: usize = 40;
const OUTPUTS: usize = 3;

fn shopkeeper(args: &[&str], stdin: Option<&str>) {
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("shopkeeper");
    if let Some(text) = stdin {
        child.stdin.take().unwrap().write_all(text.as_bytes()).unwrap();
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "shopkeeper {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

async fn fresh_database(server: &str) -> String {
    let name = format!("processes_{}", std::process::id());
    let admin = sqlx::PgPool::connect(server).await.expect("the PostgreSQL test server");
    sqlx::query(&format!("CREATE DATABASE {name}")).execute(&admin).await.unwrap();
    admin.close().await;
    format!("{}/{name}", server.rsplit_once('/').expect("a database in the URL").0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn killing_one_of_two_processes_loses_no_acknowledged_label() {
    let Ok(server) = std::env::var("SHOPKEEPER_TEST_POSTGRES") else {
        println!("skipped: SHOPKEEPER_TEST_POSTGRES not set");
        return;
    };
    let url = fresh_database(&server).await;
    let study = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/studies/e2e-40.json");
    for e in 0..EVALUATORS {
        let (name, study_name) = (format!("eval{e}"), format!("study {e}"));
        shopkeeper(
            &["import", "--study", &study_name, "--predictions", study, "--database", &url],
            None,
        );
        shopkeeper(
            &["user", "add", "--name", &name, "--role", "evaluator", "--database", &url],
            Some(PASSWORD),
        );
        shopkeeper(
            &["user", "assign", "--study", &study_name, "--name", &name, "--database", &url],
            None,
        );
    }
    let site = tempfile::tempdir().unwrap();
    let mut servers = Servers::start(2, &url, site.path()).await;
    let bases = servers.bases.clone();
    let client = reqwest::Client::builder().timeout(Duration::from_secs(30)).build().unwrap();
    let mut sessions = Vec::new();
    for e in 0..EVALUATORS {
        // Signed in on either process: the session is the store's.
        sessions.push(sign_in(&client, &bases[e % 2], &format!("eval{e}")).await);
    }
    let studies: Vec<i64> = {
        let pool = sqlx::PgPool::connect(&url).await.unwrap();
        let ids = sqlx::query_scalar("SELECT id FROM studies ORDER BY name").fetch_all(&pool).await;
        pool.close().await;
        ids.unwrap()
    };
    let acknowledged = Arc::new(AtomicUsize::new(0));
    let bases = Arc::new(bases);
    let tasks: Vec<_> = sessions
        .into_iter()
        .zip(studies)
        .enumerate()
        .map(|(e, ((cookie, csrf), study))| {
            let (client, bases, acknowledged) =
                (client.clone(), bases.clone(), acknowledged.clone());
            tokio::spawn(async move {
                let (mut acks, mut failed, mut resent) = (Vec::new(), 0, 0);
                for unit in 0..ITEMS * OUTPUTS {
                    let (position, display) = (unit / OUTPUTS, unit % OUTPUTS + 1);
                    let client_id = format!("kill-{e}-{unit}");
                    let form = label_form(&csrf, study, position, display, client_id, 2500);
                    let (stored, again) =
                        save_until_stored(&client, &bases, unit, &cookie, &form).await;
                    resent += again;
                    match stored {
                        Some(_) => {
                            acks.push((position as i64, display as i64));
                            acknowledged.fetch_add(1, Ordering::Relaxed);
                        }
                        None => failed += 1,
                    }
                }
                (study, acks, failed, resent)
            })
        })
        .collect();
    let total = EVALUATORS * ITEMS * OUTPUTS;
    let waiting = Instant::now();
    while acknowledged.load(Ordering::Relaxed) < total / 3 {
        assert!(waiting.elapsed() < Duration::from_secs(120), "labeling stalled");
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    servers.children[0].kill().expect("SIGKILL");
    servers.children[0].wait().unwrap();

    let pool = sqlx::PgPool::connect(&url).await.unwrap();
    let mut resent_total = 0;
    for task in tasks {
        let (study, acks, failed, resent) = task.await.unwrap();
        assert_eq!(failed, 0, "every submit was stored by one process or the other");
        resent_total += resent;
        let kept: std::collections::HashSet<(i64, i64)> = sqlx::query_as(
            "SELECT i.position, l.display_position FROM labels l
             JOIN outputs o ON o.id = l.output_id JOIN items i ON i.id = o.item_id
             WHERE i.study_id = $1",
        )
        .bind(study)
        .fetch_all(&pool)
        .await
        .unwrap()
        .into_iter()
        .collect();
        assert_eq!(acks.len(), ITEMS * OUTPUTS);
        assert!(acks.iter().all(|a| kept.contains(a)), "an acknowledged label was lost");
    }
    let (rows, units, clients): (i64, i64, i64) = sqlx::query_as(
        "SELECT COUNT(*), (SELECT COUNT(*) FROM (SELECT DISTINCT output_id, evaluator_id FROM labels) u),
                COUNT(DISTINCT client_id) FROM labels",
    )
    .fetch_one(&pool)
    .await
    .unwrap();
    assert_eq!((rows, units, clients), (total as i64, total as i64, total as i64), "no duplicates");
    // The survivor still serves.
    let alive = client.get(format!("{}/healthz", bases[1])).send().await.unwrap();
    assert!(alive.status().is_success());
    println!("{total} labels, {resent_total} submits resent after the kill");
    pool.close().await;
}
