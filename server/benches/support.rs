//! What the benchmarks share: latency percentiles and signing in over HTTP.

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
