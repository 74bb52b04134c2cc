//! What the benchmarks share — latency percentiles, signing in over HTTP, and several
//! `shopkeeper serve` processes on one store with the label submit that goes to the next one
//! when a process fails. `server/tests/processes.rs` includes this file too.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;

pub const PASSWORD: &str = "load-test-password";

#[derive(Serialize)]
pub struct Percentiles {
    pub requests: usize,
    pub p50_ms: f64,
    pub p95_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

pub fn percentiles(mut samples: Vec<f64>) -> Percentiles {
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| {
        if samples.is_empty() {
            return 0.0;
        }
        samples[((samples.len() as f64 * q).ceil() as usize).clamp(1, samples.len()) - 1]
    };
    Percentiles {
        requests: samples.len(),
        p50_ms: at(0.50),
        p95_ms: at(0.95),
        p99_ms: at(0.99),
        max_ms: samples.last().copied().unwrap_or(0.0),
    }
}

pub async fn sign_in(client: &reqwest::Client, base: &str, name: &str) -> (String, String) {
    let response = client
        .post(format!("{base}/api/login"))
        .header("accept", "application/json")
        .form(&[("name", name), ("password", PASSWORD)])
        .send()
        .await
        .expect("login");
    let cookie = response
        .headers()
        .get_all("set-cookie")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .find(|v| v.starts_with("shopkeeper_session="))
        .map(|v| v.split(';').next().unwrap_or_default().to_owned())
        .expect("session cookie");
    let me: serde_json::Value = client
        .post(format!("{base}/api/me"))
        .header("cookie", &cookie)
        .send()
        .await
        .expect("me")
        .json()
        .await
        .expect("viewer json");
    (cookie, me["csrf"].as_str().unwrap_or_default().to_owned())
}

/// `shopkeeper serve` processes on one store, each on its own loopback port; killed when
/// dropped.
pub struct Servers {
    pub children: Vec<Child>,
    /// Each process's `http://127.0.0.1:PORT`.
    pub bases: Vec<String>,
}

impl Servers {
    /// Starts `count` processes of this package's binary on the store at `url` and waits until
    /// each answers `/healthz`.
    pub async fn start(count: usize, url: &str, site_root: &std::path::Path) -> Servers {
        let mut servers = Servers { children: Vec::new(), bases: Vec::new() };
        for _ in 0..count {
            let port = std::net::TcpListener::bind("127.0.0.1:0")
                .and_then(|l| l.local_addr())
                .expect("a free port")
                .port();
            let addr = format!("127.0.0.1:{port}");
            let child = Command::new(env!("CARGO_BIN_EXE_shopkeeper"))
                .args(["serve", "--addr", &addr, "--database", url, "--sign-in-attempts", "1000"])
                .arg("--site-root")
                .arg(site_root)
                .env("RUST_LOG", "error")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("shopkeeper serve");
            servers.children.push(child);
            servers.bases.push(format!("http://{addr}"));
        }
        let client = reqwest::Client::new();
        for base in &servers.bases {
            let up = Instant::now();
            while client.get(format!("{base}/healthz")).send().await.is_err() {
                assert!(up.elapsed() < Duration::from_secs(60), "{base} did not start");
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
        servers
    }
}

impl Drop for Servers {
    fn drop(&mut self) {
        for child in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The form of a "correct" label at revision 1 for (position, display).
pub fn label_form(
    csrf: &str,
    study: i64,
    position: usize,
    display: usize,
    client_id: String,
    duration_ms: u32,
) -> [(&'static str, String); 9] {
    [
        ("csrf", csrf.to_owned()),
        ("study", study.to_string()),
        ("position", position.to_string()),
        ("display", display.to_string()),
        ("client_id", client_id),
        ("revision", "1".to_owned()),
        ("label", "correct".to_owned()),
        ("comment", String::new()),
        ("duration_ms", duration_ms.to_string()),
    ]
}

/// Submits `form` to the processes in turn, starting at `bases[first % n]`, until one answers
/// `Stored` (at most twice round them all, 20 ms apart): the stored revision, if any, and how
/// many times it was sent again. A resent submit is the same client id and revision, which the
/// store recognises instead of doubling.
pub async fn save_until_stored(
    client: &reqwest::Client,
    bases: &[String],
    first: usize,
    cookie: &str,
    form: &[(&'static str, String)],
) -> (Option<i64>, usize) {
    let mut resent = 0;
    for attempt in 0..2 * bases.len() {
        let base = &bases[(first + attempt) % bases.len()];
        let answer = client
            .post(format!("{base}/api/save_label"))
            .header("cookie", cookie)
            .header("accept", "application/json")
            .form(form)
            .send()
            .await;
        let body = match answer {
            Ok(r) if r.status().is_success() => r.json::<serde_json::Value>().await.ok(),
            _ => None,
        };
        if let Some(revision) = body.as_ref().and_then(|b| b.get("Stored")?.as_i64()) {
            return (Some(revision), resent);
        }
        resent += 1;
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    (None, resent)
}
