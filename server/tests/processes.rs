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
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_shopkeeper");
const PASSWORD: &str = "processes-password";
const EVALUATORS: usize = 6;
/// Items of `fixtures/studies/e2e-40.json` and outputs per item.
const ITEMS: usize = 40;
const OUTPUTS: usize = 3;

struct Servers(Vec<Child>);

impl Drop for Servers {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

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

async fn sign_in(client: &reqwest::Client, base: &str, name: &str) -> (String, String) {
    let response = client
        .post(format!("{base}/api/login"))
        .header("accept", "application/json")
        .form(&[("name", name), ("password", PASSWORD)])
        .send()
        .await
        .unwrap();
    let cookie = response
        .headers()
        .get_all("set-cookie")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .find(|v| v.starts_with("shopkeeper_session="))
        .map(|v| v.split(';').next().unwrap().to_owned())
        .expect("a session cookie");
    let me: serde_json::Value = client
        .post(format!("{base}/api/me"))
        .header("cookie", &cookie)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    (cookie, me["csrf"].as_str().unwrap().to_owned())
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
    let mut bases = Vec::new();
    let mut children = Vec::new();
    for _ in 0..2 {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let addr = format!("127.0.0.1:{port}");
        children.push(
            Command::new(BIN)
                .args(["serve", "--addr", &addr, "--database", &url, "--sign-in-attempts", "100"])
                .arg("--site-root")
                .arg(site.path())
                .env("RUST_LOG", "error")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
        bases.push(format!("http://{addr}"));
    }
    let mut servers = Servers(children);
    let client = reqwest::Client::builder().timeout(Duration::from_secs(30)).build().unwrap();
    for base in &bases {
        let up = Instant::now();
        while client.get(format!("{base}/healthz")).send().await.is_err() {
            assert!(up.elapsed() < Duration::from_secs(60), "{base} did not start");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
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
                    let form = [
                        ("csrf", csrf.clone()),
                        ("study", study.to_string()),
                        ("position", position.to_string()),
                        ("display", display.to_string()),
                        ("client_id", format!("kill-{e}-{unit}")),
                        ("revision", "1".to_owned()),
                        ("label", "correct".to_owned()),
                        ("comment", String::new()),
                        ("duration_ms", "2500".to_owned()),
                    ];
                    let mut stored = None;
                    for attempt in 0..4 {
                        let base = &bases[(unit + attempt) % 2];
                        let answer = client
                            .post(format!("{base}/api/save_label"))
                            .header("cookie", &cookie)
                            .header("accept", "application/json")
                            .form(&form)
                            .send()
                            .await;
                        if let Ok(r) = answer
                            && r.status().is_success()
                            && let Ok(body) = r.json::<serde_json::Value>().await
                            && let Some(revision) = body.get("Stored").and_then(|r| r.as_i64())
                        {
                            stored = Some(revision);
                            break;
                        }
                        resent += 1;
                    }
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
    servers.0[0].kill().expect("SIGKILL");
    servers.0[0].wait().unwrap();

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
