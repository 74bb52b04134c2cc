//! The labeling workbench through `server::web::app` without a socket: accounts and sessions,
//! roles on every route, the overlap subset of second evaluators, idempotent label submits,
//! CSRF refusals and blinding (no system name or output id in anything an evaluator receives).

use axum::body::Body;
use http::{Request, StatusCode, header};
use learn::evalset::{ActionOutput, ContextTurn, EvalItem, EvalSet, Subset, SystemOutput, Truth};
use learn::shop::Database;
use learn::sim::action::{Actor, Location, ShopkeeperAction, SpatialFormation, StateTarget};
use tower::ServiceExt;

const SYSTEMS: [&str; 3] = ["proposed", "baseline", "coreqa"];

fn action(utterance: &str) -> ActionOutput {
    ActionOutput {
        utterance: utterance.to_owned(),
        location: Location::Camera1,
        spatial_formation: SpatialFormation::PresentObject,
        state_target: StateTarget::Camera1,
    }
}

/// 40 items over two databases, three outputs each (texts name no system).
pub(crate) fn evaluation_set() -> EvalSet {
    let root = crate::root().join("fixtures/databases");
    let databases = ["database-00.csv", "database-01.csv"]
        .map(|f| Database::load(&root.join(f)).expect("fixture database"))
        .to_vec();
    let items = (0..40)
        .map(|i| {
            let database = &databases[i % 2];
            EvalItem {
                interaction_id: format!("{}-trial{}", database.id, i / 2),
                turn: 2,
                database_id: database.id.clone(),
                fold: Some((i % 2) as u32),
                subset: if i % 3 == 0 { Subset::Other } else { Subset::ProvidesInformation },
                context: vec![ContextTurn {
                    actor: Actor::Customer,
                    action: "C_QUESTION_ABOUT_FEATURE".into(),
                    utterance: "how much is this one".into(),
                    location: Location::Camera1,
                    spatial_formation: SpatialFormation::FaceToFace,
                    state_target: StateTarget::None,
                    asr_noise: Some(false),
                }],
                truth: Truth {
                    action: ShopkeeperAction::AnswersQuestionAboutFeature,
                    output: action("it costs 500 dollars"),
                    camera: Some(0),
                    attributes: Vec::new(),
                    database_has_info: Some(true),
                },
                outputs: SYSTEMS
                    .iter()
                    .enumerate()
                    .map(|(k, system)| SystemOutput {
                        system: (*system).to_owned(),
                        output: action(&format!("answer number {k} for item {i}")),
                        judgement: None,
                    })
                    .collect(),
            }
        })
        .collect();
    EvalSet { items, databases }
}

/// How long a test waits for one response (a debug build under a loaded CI takes < 1 s).
pub(crate) const RESPONSE_LIMIT: std::time::Duration = std::time::Duration::from_secs(60);

/// A workbench with one study, a researcher, a primary and a second evaluator.
pub(crate) struct Bench {
    pub app: axum::Router,
    pub pool: app::store::Db,
    pub study: i64,
}

pub(crate) struct Response {
    pub status: StatusCode,
    pub body: String,
    pub cookie: Option<String>,
    pub headers: http::HeaderMap,
}

impl Bench {
    pub async fn new() -> Bench {
        Bench::with(&evaluation_set(), "ours").await
    }

    pub async fn with(set: &EvalSet, format: &str) -> Bench {
        Bench::setup(crate::fresh_db().await, set, format).await
    }

    /// Imports `set` into `pool` and creates the three accounts and their assignments.
    pub async fn setup(pool: app::store::Db, set: &EvalSet, format: &str) -> Bench {
        let study =
            server::study::import(&pool, "fixture", format, 11, set).await.unwrap().study_id;
        let mut tx = pool.begin().await.unwrap();
        for (name, role) in [
            ("rhea", app::auth::Role::Researcher),
            ("eva", app::auth::Role::Evaluator),
            ("sam", app::auth::Role::Evaluator),
        ] {
            app::auth::ssr::insert_user(&mut tx, name, role, "password-1").await.unwrap();
        }
        tx.commit().await.unwrap();
        app::pages::study::assign_evaluator(&pool, study, "eva", "primary").await.unwrap();
        app::pages::study::assign_evaluator(&pool, study, "sam", "second").await.unwrap();
        Bench::on(pool, study, |state| state)
    }

    /// A workbench over an existing database (as after a restart), its state adjusted by `f`.
    pub fn on(
        pool: app::store::Db,
        study: i64,
        f: impl FnOnce(app::state::AppState) -> app::state::AppState,
    ) -> Bench {
        let options = leptos::config::LeptosOptions::builder().output_name("shopkeeper").build();
        let app = server::web::app(f(app::state::AppState::new(options, pool.clone())));
        Bench { app, pool, study }
    }

    pub async fn send(&self, request: Request<Body>) -> Response {
        // A response that never comes fails its test by name instead of stalling the run.
        let what = format!("{} {}", request.method(), request.uri());
        match tokio::time::timeout(RESPONSE_LIMIT, self.send_now(request)).await {
            Ok(response) => response,
            Err(_) => panic!("{what} had no complete response within {RESPONSE_LIMIT:?}"),
        }
    }

    async fn send_now(&self, request: Request<Body>) -> Response {
        let response = self.app.clone().oneshot(request).await.unwrap();
        let status = response.status();
        let headers = response.headers().clone();
        let cookie = response
            .headers()
            .get_all(header::SET_COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .find(|v| {
                v.starts_with("shopkeeper_session=") && !v.starts_with("shopkeeper_session=;")
            })
            .map(|v| v.split(';').next().unwrap().to_owned());
        let bytes = axum::body::to_bytes(response.into_body(), usize::MAX).await.unwrap();
        Response { status, body: String::from_utf8(bytes.to_vec()).unwrap(), cookie, headers }
    }

    pub async fn post(&self, path: &str, cookie: Option<&str>, form: &str) -> Response {
        let mut request = Request::post(path)
            .header(header::CONTENT_TYPE, "application/x-www-form-urlencoded")
            .header(header::ACCEPT, "application/json");
        if let Some(cookie) = cookie {
            request = request.header(header::COOKIE, cookie);
        }
        self.send(request.body(Body::from(form.to_owned())).unwrap()).await
    }

    pub async fn get(&self, path: &str, cookie: Option<&str>) -> Response {
        let mut request = Request::get(path);
        if let Some(cookie) = cookie {
            request = request.header(header::COOKIE, cookie);
        }
        self.send(request.body(Body::empty()).unwrap()).await
    }

    /// Signs in; returns the session cookie and the CSRF token.
    pub async fn login(&self, name: &str) -> (String, String) {
        let response =
            self.post("/api/login", None, &format!("name={name}&password=password-1")).await;
        assert!(
            response.status.is_success() || response.status.is_redirection(),
            "{}",
            response.body
        );
        let cookie = response.cookie.expect("session cookie");
        let me = self.post("/api/me", Some(&cookie), "").await;
        let json: serde_json::Value = serde_json::from_str(&me.body).unwrap();
        (cookie, json["csrf"].as_str().unwrap().to_owned())
    }

    pub async fn overlap_positions(&self) -> Vec<i64> {
        crate::on_db!(&self.pool, |p| sqlx::query_scalar(
            "SELECT position FROM items WHERE study_id = $1 AND overlap = 1 ORDER BY position",
        )
        .bind(self.study)
        .fetch_all(p)
        .await)
        .unwrap()
    }

    pub async fn labels(&self) -> Vec<(String, String, i64)> {
        crate::on_db!(&self.pool, |p| sqlx::query_as(
            "SELECT client_id, label, revision FROM labels ORDER BY id"
        )
        .fetch_all(p)
        .await)
        .unwrap()
    }
}

pub(crate) fn save_form(
    csrf: &str,
    study: i64,
    position: i64,
    display: usize,
    client: &str,
    revision: i64,
    label: &str,
) -> String {
    format!(
        "csrf={csrf}&study={study}&position={position}&display={display}&client_id={client}\
         &revision={revision}&label={label}&comment=&duration_ms=1500"
    )
}

#[tokio::test]
async fn import_marks_a_stratified_eleven_percent_overlap() {
    let bench = Bench::new().await;
    let overlap = bench.overlap_positions().await;
    assert_eq!(overlap.len(), 4, "round(40 × 0.11)");
    let again =
        server::study::import(&bench.pool, "again", "ours", 11, &evaluation_set()).await.unwrap();
    let positions: Vec<i64> = crate::on_db!(&bench.pool, |p| sqlx::query_scalar(
        "SELECT position FROM items WHERE study_id = $1 AND overlap = 1 ORDER BY position",
    )
    .bind(again.study_id)
    .fetch_all(p)
    .await)
    .unwrap();
    assert_eq!(positions, overlap, "same seed, same overlap subset");
}

#[tokio::test]
async fn sign_in_requires_the_right_password() {
    let bench = Bench::new().await;
    let wrong = bench.post("/api/login", None, "name=eva&password=nope").await;
    assert_eq!(wrong.status, StatusCode::BAD_REQUEST);
    assert!(wrong.body.contains("unknown name or wrong password"), "{}", wrong.body);
    assert!(wrong.cookie.is_none());
    let (cookie, csrf) = bench.login("eva").await;
    assert_eq!(csrf.len(), 64);
    let me = bench.post("/api/me", Some(&cookie), "").await;
    assert!(me.body.contains(r#""role":"evaluator""#), "{}", me.body);
    let out = bench.post("/api/logout", Some(&cookie), &format!("csrf={csrf}")).await;
    assert!(out.status.is_success() || out.status.is_redirection(), "{}", out.body);
    assert_eq!(bench.post("/api/me", Some(&cookie), "").await.body, "null", "session ended");
}

#[tokio::test]
async fn every_route_checks_the_role() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let item = format!("study={}&position=0", bench.study);
    #[track_caller]
    fn check(response: &Response, status: StatusCode, what: &str) {
        assert_eq!(response.status, status, "{what}: {}", response.body);
    }
    check(
        &bench.post("/api/item", None, &item).await,
        StatusCode::UNAUTHORIZED,
        "item without sign-in",
    );
    check(
        &bench.post("/api/studies", Some(&eva), "").await,
        StatusCode::FORBIDDEN,
        "study list as evaluator",
    );
    check(
        &bench.post("/api/people", Some(&eva), "").await,
        StatusCode::FORBIDDEN,
        "people as evaluator",
    );
    check(
        &bench.post("/api/study", Some(&eva), &format!("study={}", bench.study)).await,
        StatusCode::FORBIDDEN,
        "study management as evaluator",
    );
    check(
        &bench
            .post(
                "/api/create_account",
                Some(&eva),
                &format!("csrf={csrf}&name=x&password=12345678&role=researcher"),
            )
            .await,
        StatusCode::FORBIDDEN,
        "creating accounts as evaluator",
    );
    check(
        &bench.post("/api/item", Some(&eva), &item).await,
        StatusCode::OK,
        "item as its evaluator",
    );
    let page = bench.get("/people", Some(&eva)).await;
    assert!(page.body.contains("may not open this page"), "{}", page.body);
    let (rhea, rhea_csrf) = bench.login("rhea").await;
    check(
        &bench.post("/api/studies", Some(&rhea), "").await,
        StatusCode::OK,
        "study list as researcher",
    );
    let save = save_form(&rhea_csrf, bench.study, 0, 1, "r-1", 1, "correct");
    check(
        &bench.post("/api/save_label", Some(&rhea), &save).await,
        StatusCode::FORBIDDEN,
        "researchers do not label",
    );
}

#[tokio::test]
async fn second_evaluators_see_only_the_overlap_subset() {
    let bench = Bench::new().await;
    let overlap = bench.overlap_positions().await;
    let (sam, _) = bench.login("sam").await;
    for position in 0..40 {
        let response = bench
            .post("/api/item", Some(&sam), &format!("study={}&position={position}", bench.study))
            .await;
        let expected =
            if overlap.contains(&position) { StatusCode::OK } else { StatusCode::NOT_FOUND };
        assert_eq!(response.status, expected, "position {position}");
    }
    let first = bench
        .post("/api/item", Some(&sam), &format!("study={}&position={}", bench.study, overlap[0]))
        .await;
    let json: serde_json::Value = serde_json::from_str(&first.body).unwrap();
    assert_eq!(json["queue_length"], 4);
    assert_eq!(json["next"], overlap[1]);
}

#[tokio::test]
async fn label_submits_are_idempotent_and_ordered() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    let save = |client: &str, revision: i64, label: &str| {
        save_form(&csrf, study, 3, 2, client, revision, label)
    };
    let first = bench.post("/api/save_label", Some(&eva), &save("c-1", 1, "correct")).await;
    assert_eq!((first.status, first.body.as_str()), (StatusCode::OK, r#"{"Stored":1}"#));
    // The same submit again (a retry after a lost answer) changes nothing.
    let retry = bench.post("/api/save_label", Some(&eva), &save("c-1", 1, "correct")).await;
    assert_eq!(retry.body, r#"{"Stored":1}"#);
    assert_eq!(bench.labels().await, [("c-1".to_owned(), "correct".to_owned(), 1)]);
    // A newer change replaces it; an older one arriving late does not.
    bench.post("/api/save_label", Some(&eva), &save("c-3", 3, "incorrect")).await;
    let late = bench.post("/api/save_label", Some(&eva), &save("c-2", 2, "cannot_judge")).await;
    let kept = r#"{"Conflict":{"label":"incorrect","category":null,"comment":"","revision":3}}"#;
    assert_eq!(late.body, kept, "the server answers what it keeps");
    assert_eq!(bench.labels().await, [("c-3".to_owned(), "incorrect".to_owned(), 3)]);
    // Undo back to unlabelled.
    let clear = format!("csrf={csrf}&study={study}&position=3&display=2&revision=4");
    assert_eq!(bench.post("/api/clear_label", Some(&eva), &clear).await.status, StatusCode::OK);
    assert!(bench.labels().await.is_empty());
}

#[tokio::test]
async fn time_on_item_follows_label_writes_and_only_grows() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    let visit = || async {
        crate::on_db!(&bench.pool, |p| sqlx::query_scalar::<_, i64>(
            "SELECT v.duration_ms FROM item_visits v JOIN items i ON i.id = v.item_id
             WHERE i.study_id = $1 AND i.position = 3",
        )
        .bind(study)
        .fetch_optional(p)
        .await)
        .unwrap()
    };
    assert_eq!(visit().await, None);
    // A label write carries its time into the item's visit (save_form sends 1500 ms).
    bench
        .post("/api/save_label", Some(&eva), &save_form(&csrf, study, 3, 1, "t-1", 1, "correct"))
        .await;
    assert_eq!(visit().await, Some(1500));
    let time = |ms: i64| format!("csrf={csrf}&study={study}&position=3&duration_ms={ms}");
    bench.post("/api/record_time", Some(&eva), &time(9000)).await;
    assert_eq!(visit().await, Some(9000));
    // A late report or a label saved with less time never lowers it.
    bench.post("/api/record_time", Some(&eva), &time(100)).await;
    bench
        .post("/api/save_label", Some(&eva), &save_form(&csrf, study, 3, 2, "t-2", 1, "correct"))
        .await;
    assert_eq!(visit().await, Some(9000));
    // A client id already used for another output is refused, and nothing changes.
    let reused = bench
        .post("/api/save_label", Some(&eva), &save_form(&csrf, study, 3, 3, "t-1", 1, "correct"))
        .await;
    assert_eq!(reused.status, StatusCode::BAD_REQUEST, "{}", reused.body);
    assert!(reused.body.contains("belongs to another label"), "{}", reused.body);
    assert_eq!(bench.labels().await.len(), 2);
}

#[tokio::test]
async fn bad_label_submits_are_refused_with_one_line() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    #[track_caller]
    fn check(response: &Response, message: &str) {
        assert_eq!(response.status, StatusCode::BAD_REQUEST, "{}", response.body);
        assert!(response.body.contains(message), "expected {message:?} in {}", response.body);
        assert!(!response.body.contains('\n'), "one line: {}", response.body);
    }
    let form = |csrf: &str, display: usize, label: &str| {
        save_form(csrf, study, 0, display, "x-1", 1, label)
    };
    check(
        &bench.post("/api/save_label", Some(&eva), &form("forged", 1, "correct")).await,
        "reload the page",
    );
    check(
        &bench.post("/api/save_label", Some(&eva), &form(&csrf, 4, "correct")).await,
        "no output 4",
    );
    check(
        &bench.post("/api/save_label", Some(&eva), &form(&csrf, 1, "great")).await,
        "unknown label",
    );
    let category = format!("{}&error_category=x", form(&csrf, 1, "incorrect"))
        .replace("error_category", "category");
    check(&bench.post("/api/save_label", Some(&eva), &category).await, "not an error category");
    assert!(bench.labels().await.is_empty(), "nothing written");
    // A cross-site form post is refused before it reaches the application.
    let request = Request::post("/api/save_label")
        .header(header::CONTENT_TYPE, "application/x-www-form-urlencoded")
        .header(header::COOKIE, &eva)
        .header(header::HOST, "127.0.0.1:3000")
        .header(header::ORIGIN, "https://evil.example")
        .body(Body::from(form(&csrf, 1, "correct")))
        .unwrap();
    assert_eq!(bench.send(request).await.status, StatusCode::FORBIDDEN);
}

/// Everything an evaluator's browser receives while labeling — pages and server-function
/// payloads — names no system and carries no output id.
#[tokio::test]
async fn evaluators_never_receive_system_identity() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    let output_ids: Vec<i64> =
        crate::on_db!(&bench.pool, |p| sqlx::query_scalar("SELECT id FROM outputs")
            .fetch_all(p)
            .await)
        .unwrap();
    let mut received = Vec::new();
    for position in [0_i64, 1, 7] {
        received
            .push(bench.get(&format!("/studies/{study}/items/{position}"), Some(&eva)).await.body);
        received.push(
            bench
                .post("/api/item", Some(&eva), &format!("study={study}&position={position}"))
                .await
                .body,
        );
        received.push(
            bench
                .post(
                    "/api/save_label",
                    Some(&eva),
                    &save_form(&csrf, study, position, 1, &format!("b-{position}"), 1, "correct"),
                )
                .await
                .body,
        );
    }
    received.push(bench.get("/", Some(&eva)).await.body);
    received.push(bench.post("/api/assignments", Some(&eva), "").await.body);
    assert!(received[0].contains("Output 3"), "{}", received[0]);
    for body in &received {
        let lower = body.to_lowercase();
        for system in SYSTEMS {
            assert!(!lower.contains(system), "{system:?} reached an evaluator: {body}");
        }
        let json: Option<serde_json::Value> = serde_json::from_str(body).ok();
        if let Some(json) = json {
            assert!(!json.to_string().contains("output_id"), "{json}");
        }
    }
    // The display order differs between evaluators for the same item, so position says nothing.
    let orders: Vec<i64> = crate::on_db!(&bench.pool, |p| sqlx::query_scalar(
        "SELECT display_position FROM labels ORDER BY id"
    )
    .fetch_all(p)
    .await)
    .unwrap();
    assert_eq!(orders.len(), 3);
    assert!(output_ids.len() == 120);
}

/// The same guarantee on the authors' 458 turns (their texts, their three systems).
#[tokio::test]
async fn the_authors_items_are_blind_too() {
    let Some(dir) = crate::original() else { return };
    let set =
        learn::evalset::doering2021::read(&dir.join("predictions-458.csv"), &dir.join("databases"))
            .unwrap();
    let bench = Bench::with(&set, "doering2021").await;
    let (eva, _) = bench.login("eva").await;
    let page = bench.get(&format!("/studies/{}/items/5", bench.study), Some(&eva)).await;
    assert_eq!(page.status, StatusCode::OK);
    for needle in ["Output 1", "Output 2", "Output 3", "(no information)", "interaction so far"] {
        assert!(page.body.contains(needle), "{needle} missing from the item page");
    }
    let payload =
        bench.post("/api/item", Some(&eva), &format!("study={}&position=5", bench.study)).await;
    for text in [&page.body, &payload.body] {
        let lower = text.to_lowercase();
        for system in ["proposed", "baseline", "coreqa", "baseline1"] {
            assert!(!lower.contains(system), "system name {system:?} reached the browser");
        }
    }
    let missing = bench.get(&format!("/studies/{}/items/999", bench.study), Some(&eva)).await;
    assert_eq!(missing.status, StatusCode::NOT_FOUND);
}

/// The browser tests' study (`fixtures/studies/e2e.json`, from `make_e2e.py`) is a valid
/// evaluation set over the fixture databases.
#[test]
fn the_browser_test_study_parses() {
    let text = std::fs::read_to_string(crate::root().join("fixtures/studies/e2e.json")).unwrap();
    let set: EvalSet = serde_json::from_str(&text).expect("e2e.json is an evaluation set");
    assert_eq!((set.items.len(), set.databases.len()), (12, 2));
    assert!(
        set.items.iter().all(|i| i.outputs.len() == 3 && set.database(&i.database_id).is_some())
    );
}

/// Issue 20, 5: "incorrect" without an error category is not a finished label — the item is
/// not counted as done and "continue" still resumes at it — until the category is chosen.
#[tokio::test]
async fn an_incorrect_label_without_a_category_is_not_done() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    let save = |display: usize, revision: i64, label: &str| {
        save_form(&csrf, study, 0, display, &format!("eva-0-{display}-{revision}"), revision, label)
    };
    for (display, label) in [(1, "correct"), (2, "cannot_judge"), (3, "incorrect")] {
        let saved = bench.post("/api/save_label", Some(&eva), &save(display, 1, label)).await;
        assert_eq!(saved.status, StatusCode::OK, "{}", saved.body);
    }
    let done = |body: &str| -> (i64, i64) {
        let item: serde_json::Value = serde_json::from_str(body).unwrap();
        (item["queue_done"].as_i64().unwrap(), item["queue_index"].as_i64().unwrap())
    };
    let item = bench.post("/api/item", Some(&eva), &format!("study={study}&position=1")).await;
    assert_eq!(done(&item.body).0, 0, "the incorrect label has no category");
    let eva_id: i64 = crate::on_db!(&bench.pool, |p| sqlx::query_scalar(
        "SELECT id FROM users WHERE name = 'eva'"
    )
    .fetch_one(p)
    .await)
    .unwrap();
    let primary = app::pages::item::Access::Primary;
    let resume =
        app::pages::item::resume_position(&bench.pool, study, primary, eva_id).await.unwrap();
    assert_eq!(resume, Some(0), "continue resumes at the unfinished item");
    let with_category = save(3, 2, "incorrect") + "&category=incorrect_information";
    let saved = bench.post("/api/save_label", Some(&eva), &with_category).await;
    assert_eq!(saved.status, StatusCode::OK, "{}", saved.body);
    let item = bench.post("/api/item", Some(&eva), &format!("study={study}&position=1")).await;
    assert_eq!(done(&item.body).0, 1);
}

/// Issue 20, 11: the transcript says what each side did in words ("asks about a feature",
/// "walks to camera 1"), not in the simulator's codes.
#[tokio::test]
async fn the_transcript_names_actions_in_words() {
    let bench = Bench::new().await;
    let (eva, _) = bench.login("eva").await;
    let item =
        bench.post("/api/item", Some(&eva), &format!("study={}&position=0", bench.study)).await;
    let item: serde_json::Value = serde_json::from_str(&item.body).unwrap();
    let actions: Vec<&str> = item["transcript"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["action"].as_str().unwrap())
        .chain([item["truth"]["action"].as_str().unwrap()])
        .collect();
    assert!(actions.iter().all(|a| !a.contains("C_") && !a.contains("S_")), "{actions:?}");
    assert!(actions.contains(&"asks about a feature"), "{actions:?}");
}

/// Issue 21, 4: a researcher changes the primary (the one before becomes a second evaluator,
/// labels stay theirs) and takes an evaluator off a study (they lose it; their labels stay in
/// the results).
#[tokio::test]
async fn assignments_change_and_labels_stay_with_their_evaluator() {
    let bench = Bench::new().await;
    let study = bench.study;
    let mut tx = bench.pool.begin().await.unwrap();
    app::auth::ssr::insert_user(&mut tx, "zoe", app::auth::Role::Evaluator, "password-1")
        .await
        .unwrap();
    tx.commit().await.unwrap();
    let (eva, csrf) = bench.login("eva").await;
    let form = save_form(&csrf, study, 0, 1, "eva-0-1", 1, "correct");
    assert_eq!(bench.post("/api/save_label", Some(&eva), &form).await.status, StatusCode::OK);
    let (rhea, rhea_csrf) = bench.login("rhea").await;
    let assign = format!("csrf={rhea_csrf}&study={study}&evaluator=zoe&role=primary");
    let answer = bench.post("/api/assign", Some(&rhea), &assign).await;
    assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
    let roles: Vec<(String, String)> = crate::on_db!(&bench.pool, |p| sqlx::query_as(
        "SELECT u.name, a.role FROM assignments a JOIN users u ON u.id = a.user_id
         WHERE a.study_id = $1 ORDER BY u.name",
    )
    .bind(study)
    .fetch_all(p)
    .await)
    .unwrap();
    let roles: Vec<(&str, &str)> = roles.iter().map(|(n, r)| (n.as_str(), r.as_str())).collect();
    assert_eq!(roles, [("eva", "second"), ("sam", "second"), ("zoe", "primary")]);
    let unassign = format!("csrf={rhea_csrf}&study={study}&evaluator=eva");
    let answer = bench.post("/api/unassign", Some(&rhea), &unassign).await;
    assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
    let item = bench.post("/api/item", Some(&eva), &format!("study={study}&position=0")).await;
    assert_eq!(item.status, StatusCode::FORBIDDEN, "{}", item.body);
    let export = bench.get(&format!("/studies/{study}/export/labels.csv"), Some(&rhea)).await;
    assert!(export.body.lines().skip(1).any(|l| l.contains(",eva,")), "{}", export.body);
    let again = bench.post("/api/unassign", Some(&rhea), &unassign).await;
    assert_eq!(again.status, StatusCode::BAD_REQUEST);
    assert!(again.body.contains("is not assigned"), "{}", again.body);
}
