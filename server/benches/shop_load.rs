//! The live shop's load generator (issue 22), shared by `benches/shop.rs` and the workbench
//! benchmark (`benches/workbench.rs` with `SHOPKEEPER_SHOP_MODELS` set runs it beside the
//! evaluators): each session plays a customer against `/api/shop_turn` — enter, walk to a
//! camera, greet, then questions — keeping the conversation as the page does, and starts a new
//! one after a few turns. Every answered turn's latency is recorded.

use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The models to serve: `SHOPKEEPER_SHOP_MODELS`, else the newest fold of `data/reproduce`
/// or of `data/full` (a full reproduction's runs).
pub fn models() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("SHOPKEEPER_SHOP_MODELS") {
        return Some(PathBuf::from(dir));
    }
    ["data/reproduce", "data/full", "../data/reproduce", "../data/full"]
        .iter()
        .find_map(|root| learn::converse::Shopkeepers::newest(std::path::Path::new(root)))
}

/// The customer's moves of one conversation (after entering): walk, greet, ask.
fn moves(camera: usize) -> Vec<serde_json::Value> {
    let walk = format!("CAMERA_{}", camera + 1);
    let ask = |topic: &str, said: &str| serde_json::json!({ "action": "C_QUESTION_ABOUT_FEATURE", "walk_to": null, "topic": topic, "said": said, "asr": false });
    vec![
        serde_json::json!({ "action": "C_ENTERS", "walk_to": null, "topic": null, "said": "", "asr": false }),
        serde_json::json!({ "action": "C_WALKS_TO_CAMERA", "walk_to": walk, "topic": null, "said": "", "asr": false }),
        serde_json::json!({ "action": "C_GREETS", "walk_to": null, "topic": null, "said": "hello there", "asr": false }),
        ask("price", "how much does this camera cost"),
        ask("weight", "how heavy is it"),
        ask("optical_zoom", "how much zoom does it have"),
        serde_json::json!({ "action": "C_THANK_YOU", "walk_to": null, "topic": null, "said": "thanks a lot", "asr": true }),
        serde_json::json!({ "action": "C_LEAVES", "walk_to": null, "topic": null, "said": "", "asr": false }),
    ]
}

/// How long a visitor reads and types between turns: `SHOPKEEPER_SHOP_THINK_MS` (default
/// 1000; 0 = no pause, the saturating load that measures throughput).
pub fn think() -> Duration {
    let ms = std::env::var("SHOPKEEPER_SHOP_THINK_MS").ok().and_then(|v| v.parse().ok());
    Duration::from_millis(ms.unwrap_or(1000))
}

/// One session: plays conversations until `duration` has passed, pausing [`think`] (± half,
/// varied per session so they do not march in step) between turns; the turn latencies (ms)
/// and the failures.
pub async fn session(
    client: reqwest::Client,
    base: String,
    cookie: String,
    database: serde_json::Value,
    index: usize,
    duration: Duration,
    start: Instant,
) -> (Vec<f64>, usize) {
    let (mut latencies, mut failures) = (Vec::new(), 0);
    let mut round = 0;
    let think = think();
    let mut turn = 0_u64;
    while start.elapsed() < duration {
        let mut conversation = serde_json::json!({
            "seed": (index * 1000 + round) as u64, "databases": [database.clone()], "turns": [],
        });
        for next in moves((index + round) % 3) {
            if !think.is_zero() {
                turn += 1;
                let spread = (index as u64 * 7919 + turn * 104_729) % 1000;
                tokio::time::sleep(think / 2 + think.mul_f64(spread as f64 / 1000.0)).await;
            }
            if start.elapsed() >= duration {
                break;
            }
            let body =
                serde_json::json!({ "conversation": conversation, "database": 0, "next": next });
            let t = Instant::now();
            let answer = client
                .post(format!("{base}/api/shop_turn"))
                .header("cookie", &cookie)
                .header("content-type", "application/json")
                .header("accept", "application/json")
                .body(body.to_string())
                .send()
                .await;
            let reply = match answer {
                Ok(r) if r.status().is_success() => r.json::<serde_json::Value>().await.ok(),
                _ => None,
            };
            let Some(reply) = reply else {
                failures += 1;
                break;
            };
            latencies.push(t.elapsed().as_secs_f64() * 1e3);
            let followed = reply["answers"]
                .as_array()
                .and_then(|a| a.iter().find(|x| x["system"] == "proposed").or(a.first()))
                .cloned()
                .unwrap_or_default();
            conversation["turns"].as_array_mut().expect("turns").push(serde_json::json!({
                "customer": reply["customer"], "database": 0,
                "shopkeeper": followed["output"], "followed": followed["system"],
            }));
        }
        round += 1;
    }
    (latencies, failures)
}

/// The first project database, as the page starts with it.
pub fn database() -> serde_json::Value {
    let db = learn::sim::fixtures::databases().expect("the project's databases").remove(0);
    serde_json::json!({ "id": db.id, "rows": db.rows })
}
