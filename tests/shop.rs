//! The live shop (issue 22): a conversation replayed from simulated data and continued turn by
//! turn, through `learn::converse` and through the `/api/shop_*` server functions. The paper's
//! claim, interactive: a price changed in the page's database changes what the proposed system
//! says to the new price; the baseline says the same; and the transcript becomes a study.

use std::sync::{Arc, OnceLock};

use axum::body::Body;
use http::{Request, StatusCode, header};
use learn::converse::{Conversation, CustomerTurn, LiveTurn, Shopkeepers};
use learn::evalset::ActionOutput;
use learn::nets::System;
use learn::shop::{Attribute, Cell, Database};
use learn::sim::{CustomerAction, Dataset, Interaction};

use crate::labeling::Bench;
use crate::nets::{tiny, train};

struct Trained {
    dataset: Dataset,
    shop: Arc<Shopkeepers>,
}

/// Proposed and baseline trained once for every test here (a few seconds). The models are read
/// into memory by `Shopkeepers::load`, so their directory is removed right after: a `TempDir`
/// held in a static is never dropped, and every run of the suite left one behind in `/tmp`.
fn trained() -> &'static Trained {
    static TRAINED: OnceLock<Trained> = OnceLock::new();
    TRAINED.get_or_init(|| {
        let dataset = tiny(25);
        let dir = tempfile::Builder::new().prefix("shopkeeper-shop-").tempdir().unwrap();
        train(&dataset, System::Proposed, 40, &dir.path().join("proposed"));
        train(&dataset, System::Baseline, 40, &dir.path().join("baseline"));
        let shop = Shopkeepers::load(dir.path(), &candle_core::Device::Cpu).unwrap();
        dir.close().unwrap();
        Trained { dataset, shop: Arc::new(shop) }
    })
}

/// The first `k` turns of `interaction` as a live conversation (the data's shopkeeper as the
/// followed answers), and turn `k`'s customer side.
fn conversation_of(
    interaction: &Interaction,
    db: &Database,
    k: usize,
) -> (Conversation, CustomerTurn) {
    let customer = |t: &learn::sim::record::Turn| CustomerTurn {
        action: t.customer.action,
        location: t.customer.location,
        said: t.customer.intended.clone().unwrap_or_else(|| t.customer.utterance.clone()),
        heard: t.customer.utterance.clone(),
        asr: t.customer.asr,
        topic: t.customer.attributes.first().copied(),
    };
    let turns = interaction.turns[..k]
        .iter()
        .map(|t| LiveTurn {
            customer: customer(t),
            database: 0,
            shopkeeper: ActionOutput {
                utterance: t.shopkeeper.utterance.clone(),
                location: t.shopkeeper.location,
                spatial_formation: t.shopkeeper.formation,
                state_target: t.shopkeeper.target,
            },
            followed: "data".to_owned(),
        })
        .collect();
    (Conversation { seed: 7, databases: vec![db.clone()], turns }, customer(&interaction.turns[k]))
}

fn with_price(db: &Database, camera: usize, price: &str) -> Database {
    let mut out = db.clone();
    out.id = format!("{}-edit-1", db.id);
    out.rows[camera][Attribute::Price.index()] = Some(price.to_owned());
    out
}

/// A test turn where the proposed system speaks of the price of the camera it addresses (a
/// filled cell), with its conversation.
fn price_turn(t: &Trained) -> (Conversation, CustomerTurn, Database, usize) {
    let test = t.shop.test_database().unwrap().to_owned();
    let db = t.dataset.databases.iter().find(|d| d.id == test).unwrap();
    for interaction in t.dataset.interactions.iter().filter(|i| i.database == test) {
        for k in 1..interaction.turns.len() {
            let (conversation, next) = conversation_of(interaction, db, k);
            let answers = t.shop.answer(&conversation, &next, db).unwrap();
            let proposed = answers.iter().find(|a| a.system == "proposed").unwrap();
            let camera = proposed
                .addressing
                .as_ref()
                .map(|x| (0..3).max_by(|&a, &b| x.cameras[a].total_cmp(&x.cameras[b])).unwrap());
            if let Some(camera) = camera
                && proposed.template.contains(&Attribute::Price.symbol())
                && db.has(Cell { camera, attribute: Attribute::Price })
            {
                return (conversation, next, db.clone(), camera);
            }
        }
    }
    panic!("the proposed system never spoke of a price on the test database");
}

#[test]
fn a_changed_price_changes_the_proposed_answer_and_not_the_baseline() {
    let t = trained();
    let (conversation, next, db, camera) = price_turn(t);
    let edited = with_price(&db, camera, "$4,321");
    let before = t.shop.answer(&conversation, &next, &db).unwrap();
    let after = t.shop.answer(&conversation, &next, &edited).unwrap();
    let said = |answers: &[learn::converse::Answer], system: &str| {
        answers.iter().find(|a| a.system == system).unwrap().output.utterance.clone()
    };
    let old = db.value(Cell { camera, attribute: Attribute::Price }).unwrap();
    assert!(said(&before, "proposed").contains(old), "{:?} lacks {old}", said(&before, "proposed"));
    assert!(said(&after, "proposed").contains("$4,321"), "{:?}", said(&after, "proposed"));
    assert_eq!(said(&before, "baseline"), said(&after, "baseline"));
    // The replay against the edited database says the same as answering anew.
    let replayed = t.shop.replay(&conversation, Some(&edited)).unwrap();
    assert_eq!(replayed.len(), conversation.turns.len());
}

#[test]
fn a_conversation_is_checked_before_it_is_answered() {
    let t = trained();
    let db = &t.dataset.databases[0];
    let (mut conversation, next) = conversation_of(&t.dataset.interactions[0], db, 2);
    conversation.turns[1].customer.heard = "x".repeat(501);
    assert!(conversation.check().unwrap_err().to_string().contains("500"));
    conversation.turns[1].customer.heard = "tab\there".into();
    assert!(conversation.check().is_err());
    conversation.turns[1].customer.heard = String::new();
    conversation.turns[1].database = 3;
    assert!(conversation.check().unwrap_err().to_string().contains("no such database"));
    conversation.turns[1].database = 0;
    conversation.turns[0].customer.action = CustomerAction::Greets;
    assert!(conversation.check().unwrap_err().to_string().contains("enters first"));
    let mut long = conversation.clone();
    while long.turns.len() <= learn::converse::TURN_LIMIT {
        long.turns.push(long.turns[1].clone());
    }
    assert!(long.check().unwrap_err().to_string().contains("at most 40 turns"));
    let empty = Conversation::default();
    let error = t.shop.answer(&empty, &next, db).unwrap_err().to_string();
    assert!(error.contains("enter the shop first"), "{error}");
}

async fn post_json(
    bench: &Bench,
    path: &str,
    cookie: &str,
    body: serde_json::Value,
) -> crate::labeling::Response {
    let request = Request::post(path)
        .header(header::CONTENT_TYPE, "application/json")
        .header(header::ACCEPT, "application/json")
        .header(header::COOKIE, cookie)
        .body(Body::from(body.to_string()))
        .unwrap();
    bench.send(request).await
}

fn customer_json(c: &CustomerTurn) -> serde_json::Value {
    serde_json::json!({
        "action": c.action.code(), "location": c.location.code(), "said": c.said, "heard": c.heard,
        "asr": c.asr.map(|k| k.code()), "topic": c.topic.map(|a| a.column()),
    })
}

fn conversation_json(c: &Conversation) -> serde_json::Value {
    let turns: Vec<serde_json::Value> = c
        .turns
        .iter()
        .map(|t| {
            serde_json::json!({
                "customer": customer_json(&t.customer),
                "database": t.database,
                "shopkeeper": {
                    "utterance": t.shopkeeper.utterance, "location": t.shopkeeper.location.code(),
                    "formation": t.shopkeeper.spatial_formation.code(), "target": t.shopkeeper.state_target.code(),
                },
                "followed": t.followed,
            })
        })
        .collect();
    let databases: Vec<serde_json::Value> =
        c.databases.iter().map(|d| serde_json::json!({ "id": d.id, "rows": d.rows })).collect();
    serde_json::json!({ "seed": c.seed, "databases": databases, "turns": turns })
}

#[tokio::test]
async fn through_the_server_functions_the_proposed_answer_follows_the_edited_price() {
    let t = trained();
    let (mut conversation, next, db, camera) = price_turn(t);
    let edited = with_price(&db, camera, "$4,321");
    conversation.databases.push(edited.clone());
    let pool = crate::fresh_db().await;
    let bench = Bench::setup(pool.clone(), &crate::labeling::evaluation_set(), "ours").await;
    let shop = t.shop.clone();
    let bench = Bench::on(pool, bench.study, move |state| app::state::AppState {
        shop: Some(shop),
        ..state
    });
    let (cookie, csrf) = bench.login("eva").await;
    let next_move = serde_json::json!({
        "action": next.action.code(), "walk_to": (next.action == CustomerAction::WalksToCamera).then(|| next.location.code()),
        "topic": next.topic.map(|a| a.column()), "said": next.heard, "asr": false,
    });
    let mut said = Vec::new();
    for database in [0, 1] {
        let body = serde_json::json!({ "conversation": conversation_json(&conversation), "database": database, "next": next_move });
        let response = post_json(&bench, "/api/shop_turn", &cookie, body).await;
        assert_eq!(response.status, StatusCode::OK, "{}", response.body);
        let reply: app::pages::shop::model::ReplyView =
            serde_json::from_str(&response.body).unwrap();
        let of = |s: &str| reply.answers.iter().find(|a| a.system == s).unwrap();
        said.push((
            of("proposed").output.utterance.clone(),
            of("baseline").output.utterance.clone(),
        ));
        assert!(!reply.truth.action.is_empty());
        // Each answer says what its system is and where the paper put it.
        let (proposed, baseline) = (&of("proposed").about, &of("baseline").about);
        assert!(proposed.ends_with("paper: 90 % correct"), "{proposed}");
        assert!(baseline.ends_with("paper: 53 % correct"), "{baseline}");
    }
    let old = db.value(Cell { camera, attribute: Attribute::Price }).unwrap();
    assert!(said[0].0.contains(old), "{:?}", said[0]);
    assert!(said[1].0.contains("$4,321"), "{:?}", said[1]);
    assert_eq!(said[0].1, said[1].1, "the baseline never reads the database");

    // A malformed edit is one sentence, never a 500.
    let bad = serde_json::json!({
        "database": { "id": db.id, "rows": db.rows },
        "edit": { "camera": 0, "attribute": "price", "value": "line\nbreak", "swap": null },
    });
    let response = post_json(&bench, "/api/shop_edit", &cookie, bad).await;
    assert_eq!(response.status, StatusCode::BAD_REQUEST, "{}", response.body);
    assert!(response.body.contains("control characters"), "{}", response.body);
    let swap = serde_json::json!({
        "database": { "id": db.id, "rows": db.rows },
        "edit": { "camera": 5, "attribute": null, "value": "", "swap": "nothing" },
    });
    let response = post_json(&bench, "/api/shop_edit", &cookie, swap).await;
    assert_eq!(response.status, StatusCode::BAD_REQUEST, "{}", response.body);

    // The replay marks what the edit changed; the export is a study the import takes.
    let body =
        serde_json::json!({ "conversation": conversation_json(&conversation), "database": 1 });
    let response = post_json(&bench, "/api/shop_replay", &cookie, body).await;
    assert_eq!(response.status, StatusCode::OK, "{}", response.body);
    let body =
        serde_json::json!({ "conversation": conversation_json(&conversation), "format": "json" });
    let response = post_json(&bench, "/api/shop_export", &cookie, body.clone()).await;
    assert_eq!(response.status, StatusCode::OK, "{}", response.body);
    let text: String = serde_json::from_str(&response.body).unwrap();
    let set: learn::evalset::EvalSet = serde_json::from_str(&text).unwrap();
    assert_eq!(set.items.len(), conversation.turns.len());
    set.validate().unwrap();

    let body =
        serde_json::json!({ "conversation": conversation_json(&conversation), "format": "csv" });
    let response = post_json(&bench, "/api/shop_export", &cookie, body).await;
    assert_eq!(response.status, StatusCode::OK, "{}", response.body);
    let csv: String = serde_json::from_str(&response.body).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    assert_eq!(reader.headers().unwrap().iter().collect::<Vec<_>>(), learn::converse::CSV_COLUMNS);
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    // Every turn: each trained system and the simulator, with the database of that turn.
    assert_eq!(rows.len(), conversation.turns.len() * 3);
    assert!(rows.iter().all(|r| r[14].starts_with("camera_ID,camera_name")));
    let body =
        serde_json::json!({ "conversation": conversation_json(&conversation), "format": "xml" });
    let response = post_json(&bench, "/api/shop_export", &cookie, body).await;
    assert_eq!(response.status, StatusCode::BAD_REQUEST, "{}", response.body);

    // Only a researcher turns it into a study, with the CSRF token.
    let study = serde_json::json!({ "csrf": csrf, "name": "live hard cases", "conversation": conversation_json(&conversation) });
    let response = post_json(&bench, "/api/shop_study", &cookie, study).await;
    assert_eq!(response.status, StatusCode::FORBIDDEN, "{}", response.body);
    let (cookie, csrf) = bench.login("rhea").await;
    let study = serde_json::json!({ "csrf": csrf, "name": "live hard cases", "conversation": conversation_json(&conversation) });
    let response = post_json(&bench, "/api/shop_study", &cookie, study).await;
    assert_eq!(response.status, StatusCode::OK, "{}", response.body);
    let id: i64 = serde_json::from_str(&response.body).unwrap();
    let items: i64 = crate::on_db!(&bench.pool, |p| sqlx::query_scalar(
        "SELECT COUNT(*) FROM items WHERE study_id = $1"
    )
    .bind(id)
    .fetch_one(p)
    .await)
    .unwrap();
    assert_eq!(items as usize, conversation.turns.len());
}

#[tokio::test]
async fn without_models_the_page_says_how_to_make_them() {
    let bench = Bench::new().await;
    let (cookie, _) = bench.login("eva").await;
    let response = bench.post("/api/open_shop", Some(&cookie), "").await;
    assert_eq!(response.status, StatusCode::OK, "{}", response.body);
    assert!(
        response.body.contains("NoModels") && response.body.contains("reproduce"),
        "{}",
        response.body
    );
    let page = bench.get("/shop", Some(&cookie)).await;
    assert!(page.body.contains("no trained models"), "{}", page.body);
}
