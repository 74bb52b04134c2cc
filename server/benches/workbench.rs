//! The workbench's load benchmark (issue 9): evaluators labeling at the same time against a real
//! server on a loopback socket, with the study in an on-disk SQLite database (WAL), as in
//! production. Each evaluator loops: render an item page on the server (SSR, what a reload or
//! first visit costs), then submit a label for each of its three outputs. Prints JSON with
//! p50 / p95 / p99 of both, the requests served, and the integrity check: every label the
//! server acknowledged as stored (`{"Stored": revision}`) must be in the database afterwards at
//! that revision or a newer one (`acknowledged`, `stored`, `lost`, `conflicts`).
//!
//!     cargo bench -p server --bench workbench      (`-- EVALUATORS SECONDS`, default 20 20)
//!
//! `-- processes …` runs several `shopkeeper serve` processes on one store, optionally killing
//! one mid-labeling (issue 23; see `processes.rs`).
//!
//! `-- results [REQUESTS]` measures the researcher's side instead (issue 21, 9): the same
//! 458-item study labelled in full by three evaluators (one primary, two second evaluators
//! of an overlap subset that is every item: 4,122 labels), then the results page's data
//! (`/api/results`, each evaluator in turn and the default), the server-rendered results page
//! and the researcher's home page (κ so far), each REQUESTS times (default 40), one at a time.
//!
//! `-- EVALUATORS SECONDS SESSIONS shop` runs the live shop (issue 22) beside them: SESSIONS
//! customers (default 20) playing conversations against `/api/shop_turn` with the models of
//! `SHOPKEEPER_SHOP_MODELS` (a fold folder; default the newest of `data/reproduce` or
//! `data/full`), reported under `shop`; `-- 0 SECONDS SESSIONS shop-only` without evaluators.
//! Each customer pauses `SHOPKEEPER_SHOP_THINK_MS` (default 1000, ± half) between turns as a
//! person reading and typing does; 0 measures the saturating throughput instead.
//!
//! `--database sqlite|postgres|postgres://…` picks the store of every mode (default a SQLite file;
//! `postgres` starts a private server with scripts/postgres.sh; see `processes.rs`).
//!
//! Client and server share this machine's cores, so the figures include the load generator's
//! own cost; they are an upper bound on what a remote client would see.

use std::time::{Duration, Instant};

use learn::evalset::{ActionOutput, ContextTurn, EvalItem, EvalSet, Subset, SystemOutput, Truth};
use learn::shop::Database;
use learn::sim::action::{Actor, Location, ShopkeeperAction, SpatialFormation, StateTarget};
use serde::Serialize;

mod processes;
mod shop_load;
mod support;

use support::{PASSWORD, Percentiles, percentiles, sign_in};

/// The allocator the `shopkeeper` binary runs with.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Serialize)]
struct Report {
    backend: &'static str,
    evaluators: usize,
    seconds: f64,
    items: usize,
    item_page: Percentiles,
    label_submit: Percentiles,
    failures: usize,
    /// Distinct (evaluator, item, output) labels the server acknowledged as stored.
    acknowledged: usize,
    /// Label rows in the database at the end.
    stored: usize,
    /// Acknowledged labels missing from the database or stored at an older revision.
    lost: usize,
    /// Submits answered `Conflict` (none expected: each evaluator writes alone).
    conflicts: usize,
    /// With `shop`: the live shop's sessions playing beside the evaluators.
    #[serde(skip_serializing_if = "Option::is_none")]
    shop: Option<ShopReport>,
}

#[derive(Serialize)]
struct ShopReport {
    sessions: usize,
    think_ms: u128,
    models: String,
    systems: Vec<String>,
    /// One customer turn answered by every system (`/api/shop_turn`).
    turn: Percentiles,
    failures: usize,
}

/// A study shaped like the paper's: 458 items with 16-turn contexts and three outputs each.
fn study() -> EvalSet {
    study_of(458)
}

/// The paper-shaped study with `count` items.
fn study_of(count: usize) -> EvalSet {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/databases");
    let databases: Vec<Database> = (0..11)
        .map(|i| {
            Database::load(&root.join(format!("database-{i:02}.csv"))).expect("fixture database")
        })
        .collect();
    let stance = |utterance: String| ActionOutput {
        utterance,
        location: Location::Camera2,
        spatial_formation: SpatialFormation::PresentObject,
        state_target: StateTarget::Camera2,
    };
    let items = (0..count)
        .map(|i| {
            let database = &databases[i % 11];
            let context = (0..16)
                .map(|t| ContextTurn {
                    actor: if t % 2 == 0 { Actor::Customer } else { Actor::Shopkeeper },
                    action: "C_QUESTION_ABOUT_FEATURE".into(),
                    utterance: format!(
                        "turn {t} of item {i}: how heavy is this camera, and its zoom?"
                    ),
                    location: Location::Camera2,
                    spatial_formation: SpatialFormation::FaceToFace,
                    state_target: StateTarget::None,
                    asr_noise: Some(t % 3 == 0),
                })
                .collect();
            EvalItem {
                interaction_id: format!("{}-trial{}", database.id, i / 11),
                turn: 16,
                database_id: database.id.clone(),
                fold: Some((i % 11) as u32),
                subset: if i % 2 == 0 { Subset::ProvidesInformation } else { Subset::Other },
                context,
                truth: Truth {
                    action: ShopkeeperAction::AnswersQuestionAboutFeature,
                    output: stance("It weighs 475 grams.".into()),
                    camera: Some(1),
                    attributes: Vec::new(),
                    database_has_info: Some(true),
                },
                outputs: ["proposed", "baseline", "coreqa"]
                    .iter()
                    .map(|s| SystemOutput {
                        system: (*s).to_owned(),
                        output: stance(format!("It weighs {} grams.", 400 + i)),
                        judgement: None,
                    })
                    .collect(),
            }
        })
        .collect();
    EvalSet { items, databases }
}

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    // `--database sqlite|postgres|postgres://…`: the store of every mode (processes.rs).
    let words: Vec<String> = std::env::args().collect();
    let database = words
        .iter()
        .position(|a| a == "--database")
        .and_then(|i| words.get(i + 1).cloned())
        .unwrap_or_else(|| "sqlite".into());
    if std::env::args().any(|a| a == "processes") {
        let kill = words.iter().any(|a| a == "kill");
        let (evaluators, labels, processes) = (
            args.first().copied().unwrap_or(50) as usize,
            args.get(1).copied().unwrap_or(200) as usize,
            args.get(2).copied().unwrap_or(2) as usize,
        );
        let runtime =
            tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("runtime");
        let report =
            runtime.block_on(processes::run(evaluators, labels, processes, &database, kill));
        println!("{}", serde_json::to_string_pretty(&report).expect("serialisable"));
        return;
    }
    if std::env::args().any(|a| a == "results") {
        let requests = args.first().copied().unwrap_or(40) as usize;
        let runtime =
            tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("runtime");
        let report = runtime.block_on(results(requests, &database));
        println!("{}", serde_json::to_string_pretty(&report).expect("serialisable"));
        return;
    }
    // `shop`: the live shop under load beside the evaluators; `shop-only`: without them.
    let shop_only = std::env::args().any(|a| a == "shop-only");
    let shop = shop_only || std::env::args().any(|a| a == "shop");
    let evaluators = if shop_only { 0 } else { args.first().copied().unwrap_or(20) as usize };
    let seconds = args.get(1).copied().unwrap_or(20);
    let shop_sessions = if shop { args.get(2).copied().unwrap_or(20) as usize } else { 0 };
    let runtime =
        tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("runtime");
    let report =
        runtime.block_on(run(evaluators, Duration::from_secs(seconds), shop_sessions, &database));
    println!("{}", serde_json::to_string_pretty(&report).expect("serialisable"));
}

async fn run(
    evaluators: usize,
    duration: Duration,
    shop_sessions: usize,
    database: &str,
) -> Report {
    let folder = tempfile::tempdir().expect("scratch folder");
    let (url, _postgres) = processes::store(database, folder.path()).await;
    let pool = server::db::connect(&url).await.expect("database");
    let set = study();
    // One study per evaluator, each with that evaluator as its primary: everyone labels every item.
    let mut studies = Vec::new();
    for e in 0..evaluators {
        let study = server::study::import(&pool, &format!("load {e}"), "ours", e as i64, &set)
            .await
            .expect("import");
        let name = format!("evaluator{e}");
        add_user(&pool, &name, app::auth::Role::Evaluator).await;
        app::pages::study::assign_evaluator(&pool, study.study_id, &name, "primary")
            .await
            .expect("assignment");
        studies.push((name, study.study_id));
    }
    for k in 0..shop_sessions {
        let name = format!("customer{k}");
        add_user(&pool, &name, app::auth::Role::Evaluator).await;
    }
    let models = (shop_sessions > 0).then(|| {
        let dir = shop_load::models().expect(
            "no models for the live shop: set SHOPKEEPER_SHOP_MODELS=DIR (a fold folder of `shopkeeper reproduce`)",
        );
        let shop = learn::converse::Shopkeepers::load(&dir, &learn::nets::default_device())
            .expect("the live shop's models");
        std::sync::Arc::new(shop)
    });
    let options = leptos::config::LeptosOptions::builder().output_name("shopkeeper").build();
    let writer = server::db::connect_writer(&url, &pool).await.expect("writer");
    let app = server::web::app(app::state::AppState {
        writer,
        shop: models.clone(),
        ..app::state::AppState::new(options, pool)
    });
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("port");
    let base = format!("http://{}", listener.local_addr().expect("address"));
    tokio::spawn(async move { axum::serve(listener, app).await.expect("server") });

    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(evaluators + shop_sessions)
        .build()
        .expect("client");
    let mut sessions = Vec::new();
    for (name, study) in &studies {
        let (cookie, csrf) = sign_in(&client, &base, name).await;
        sessions.push((cookie, csrf, *study));
    }
    let mut customers = Vec::new();
    for k in 0..shop_sessions {
        customers.push(sign_in(&client, &base, &format!("customer{k}")).await.0);
    }
    let start = Instant::now();
    let database = shop_load::database();
    let shoppers: Vec<_> = customers
        .into_iter()
        .enumerate()
        .map(|(k, cookie)| {
            let session = shop_load::session(
                client.clone(),
                base.clone(),
                cookie,
                database.clone(),
                k,
                duration,
                start,
            );
            tokio::spawn(session)
        })
        .collect();
    let tasks: Vec<_> = sessions
        .into_iter()
        .enumerate()
        .map(|(e, (cookie, csrf, study))| {
            let (client, base) = (client.clone(), base.clone());
            tokio::spawn(async move {
                let (mut pages, mut submits, mut failures) = (Vec::new(), Vec::new(), 0_usize);
                let mut acknowledged = std::collections::HashMap::new();
                let mut conflicts = 0_usize;
                let mut position = (e * 7) % 458;
                let mut revision = 1;
                while start.elapsed() < duration {
                    let t = Instant::now();
                    let page = client
                        .get(format!("{base}/studies/{study}/items/{position}"))
                        .header("cookie", &cookie)
                        .send()
                        .await;
                    let ok = match page {
                        Ok(r) => r.status().is_success() && r.bytes().await.is_ok(),
                        Err(_) => false,
                    };
                    if ok {
                        pages.push(t.elapsed().as_secs_f64() * 1e3);
                    } else {
                        failures += 1;
                    }
                    for display in 1..=3 {
                        let t = Instant::now();
                        let form = [
                            ("csrf", csrf.clone()),
                            ("study", study.to_string()),
                            ("position", position.to_string()),
                            ("display", display.to_string()),
                            ("client_id", format!("load-{e}-{position}-{display}-{revision}")),
                            ("revision", revision.to_string()),
                            (
                                "label",
                                if display == 2 { "incorrect" } else { "correct" }.to_owned(),
                            ),
                            ("comment", String::new()),
                            ("duration_ms", "4200".to_owned()),
                        ];
                        let saved = client
                            .post(format!("{base}/api/save_label"))
                            .header("cookie", &cookie)
                            .header("accept", "application/json")
                            .form(&form)
                            .send()
                            .await;
                        let answer = match saved {
                            Ok(r) if r.status().is_success() => {
                                r.json::<serde_json::Value>().await.ok()
                            }
                            _ => None,
                        };
                        match answer.as_ref().and_then(|a| a.get("Stored")?.as_i64()) {
                            Some(stored) => {
                                submits.push(t.elapsed().as_secs_f64() * 1e3);
                                acknowledged.insert((position as i64, display as i64), stored);
                            }
                            None if answer
                                .as_ref()
                                .is_some_and(|a| a.get("Conflict").is_some()) =>
                            {
                                conflicts += 1;
                            }
                            None => failures += 1,
                        }
                    }
                    position = (position + 1) % 458;
                    if position == (e * 7) % 458 {
                        revision += 1;
                    }
                }
                (pages, submits, failures, study, acknowledged, conflicts)
            })
        })
        .collect();
    let (mut pages, mut submits, mut failures) = (Vec::new(), Vec::new(), 0);
    let (mut acknowledged, mut lost, mut conflicts) = (0, 0, 0);
    let check = server::db::connect(&url).await.expect("a reading connection");
    for task in tasks {
        let (p, s, f, study, acks, c) = task.await.expect("evaluator task");
        pages.extend(p);
        submits.extend(s);
        failures += f;
        conflicts += c;
        acknowledged += acks.len();
        let rows: Vec<(i64, i64, i64)> = app::sql!(
            &check,
            all,
            "SELECT i.position, l.display_position, l.revision FROM labels l
             JOIN outputs o ON o.id = l.output_id JOIN items i ON i.id = o.item_id
             WHERE i.study_id = $1",
            study
            => |r| (r.position, r.display_position, r.revision)
        )
        .expect("stored labels");
        let kept: std::collections::HashMap<(i64, i64), i64> =
            rows.into_iter().map(|(p, d, r)| ((p, d), r)).collect();
        lost += acks.iter().filter(|(key, rev)| kept.get(key).is_none_or(|k| k < rev)).count();
    }
    let (mut turns, mut shop_failures) = (Vec::new(), 0);
    for task in shoppers {
        let (t, f) = task.await.expect("shop session");
        turns.extend(t);
        shop_failures += f;
    }
    let shop = models.map(|m| ShopReport {
        sessions: shop_sessions,
        think_ms: shop_load::think().as_millis(),
        models: m.dir.display().to_string(),
        systems: m.systems(),
        turn: percentiles(turns),
        failures: shop_failures,
    });
    let stored: i64 =
        app::sql!(&check, one, r#"SELECT COUNT(*) AS "n!: i64" FROM labels"#).expect("label count");
    Report {
        backend: if url.starts_with("sqlite") { "sqlite" } else { "postgres" },
        evaluators,
        seconds: start.elapsed().as_secs_f64(),
        items: set.items.len(),
        item_page: percentiles(pages),
        label_submit: percentiles(submits),
        failures,
        acknowledged,
        stored: stored as usize,
        lost,
        conflicts,
        shop,
    }
}

#[derive(Serialize)]
struct ResultsReport {
    items: usize,
    evaluators: usize,
    labels: i64,
    /// `/api/results` per evaluator selection (the default, then each evaluator), one at a time.
    results_data: Percentiles,
    results_data_by_selection: Vec<(String, Percentiles)>,
    results_page: Percentiles,
    researcher_home: Percentiles,
}

/// The researcher's side under a fully labelled study: see the module header.
async fn results(requests: usize, database: &str) -> ResultsReport {
    let folder = tempfile::tempdir().expect("scratch folder");
    let (url, _postgres) = processes::store(database, folder.path()).await;
    let pool = server::db::connect(&url).await.expect("database");
    let set = study();
    let study = server::study::import_with(&pool, "results", "ours", 7, 1.0, &set)
        .await
        .expect("import")
        .study_id;
    let names = ["eva", "sam", "kim"];
    add_user(&pool, "rhea", app::auth::Role::Researcher).await;
    for (i, name) in names.iter().enumerate() {
        add_user(&pool, name, app::auth::Role::Evaluator).await;
        let role = if i == 0 { "primary" } else { "second" };
        app::pages::study::assign_evaluator(&pool, study, name, role).await.expect("assignment");
    }
    let options = leptos::config::LeptosOptions::builder().output_name("shopkeeper").build();
    let writer = server::db::connect_writer(&url, &pool).await.expect("writer");
    let app = server::web::app(app::state::AppState {
        writer,
        ..app::state::AppState::new(options, pool.clone())
    });
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("port");
    let base = format!("http://{}", listener.local_addr().expect("address"));
    tokio::spawn(async move { axum::serve(listener, app).await.expect("server") });
    let client = reqwest::Client::new();

    // Every evaluator labels every output: mostly correct, some incorrect with a category,
    // a few cannot-judge, and the evaluators disagree now and then.
    let categories = learn::evalset::PAPER_ERROR_CATEGORIES;
    for (e, name) in names.iter().enumerate() {
        let (cookie, csrf) = sign_in(&client, &base, name).await;
        for position in 0..set.items.len() {
            for display in 1..=3_usize {
                let draw = (position * 31 + display * 17 + e * (position % 5)) % 20;
                let (label, category) = match draw {
                    0..=12 => ("correct", ""),
                    13..=18 => ("incorrect", categories[draw % categories.len()]),
                    _ => ("cannot_judge", ""),
                };
                let mut form = vec![
                    ("csrf", csrf.clone()),
                    ("study", study.to_string()),
                    ("position", position.to_string()),
                    ("display", display.to_string()),
                    ("client_id", format!("results-{e}-{position}-{display}")),
                    ("revision", "1".to_owned()),
                    ("label", label.to_owned()),
                    ("comment", String::new()),
                    ("duration_ms", "4200".to_owned()),
                ];
                if !category.is_empty() {
                    form.push(("category", category.to_owned()));
                }
                let answer = client
                    .post(format!("{base}/api/save_label"))
                    .header("cookie", &cookie)
                    .header("accept", "application/json")
                    .form(&form)
                    .send()
                    .await
                    .expect("label");
                assert!(answer.status().is_success(), "label refused: {}", answer.status());
            }
        }
    }
    let labels: i64 =
        app::sql!(&pool, one, r#"SELECT COUNT(*) AS "n!: i64" FROM labels"#).expect("count");

    let (cookie, _) = sign_in(&client, &base, "rhea").await;
    let timed = |request: reqwest::RequestBuilder| async move {
        let t = Instant::now();
        let response = request.send().await.expect("request");
        assert!(response.status().is_success(), "answered {}", response.status());
        response.bytes().await.expect("body");
        t.elapsed().as_secs_f64() * 1e3
    };
    let selections: Vec<String> =
        std::iter::once(String::new()).chain(names.iter().map(|n| (*n).to_owned())).collect();
    let mut by_selection: Vec<(String, Vec<f64>)> =
        selections.iter().map(|s| (s.clone(), Vec::new())).collect();
    let (mut page, mut home) = (Vec::new(), Vec::new());
    for _ in 0..requests {
        for (selection, samples) in &mut by_selection {
            let form = [("study", study.to_string()), ("evaluator", selection.clone())];
            let request = client
                .post(format!("{base}/api/results"))
                .header("cookie", &cookie)
                .header("accept", "application/json")
                .form(&form);
            samples.push(timed(request).await);
        }
        let request =
            client.get(format!("{base}/studies/{study}/results")).header("cookie", &cookie);
        page.push(timed(request).await);
        home.push(timed(client.get(format!("{base}/")).header("cookie", &cookie)).await);
    }
    let all: Vec<f64> = by_selection.iter().flat_map(|(_, s)| s.iter().copied()).collect();
    ResultsReport {
        items: set.items.len(),
        evaluators: names.len(),
        labels,
        results_data: percentiles(all),
        results_data_by_selection: by_selection
            .into_iter()
            .map(|(s, samples)| {
                (if s.is_empty() { "default".to_owned() } else { s }, percentiles(samples))
            })
            .collect(),
        results_page: percentiles(page),
        researcher_home: percentiles(home),
    }
}

/// Creates an account with the benchmark's password.
async fn add_user(pool: &app::store::Db, name: &str, role: app::auth::Role) {
    let mut tx = pool.begin().await.expect("transaction");
    app::auth::ssr::insert_user(&mut tx, name, role, PASSWORD).await.expect("account");
    tx.commit().await.expect("commit");
}
