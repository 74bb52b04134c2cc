//! Every route of the workbench × every kind of caller, in one table: anonymous, the assigned
//! evaluator, an evaluator of no study, and a researcher. A route that is added without its
//! row fails [`the_table_covers_every_route`], so none can ship unchecked; and no request in
//! the table — nor the table's paths with the other method — may answer 5xx.

use std::collections::BTreeSet;
use std::time::Duration;

use crate::labeling::{Bench, evaluation_set};

/// Who asks.
#[derive(Clone, Copy, Debug)]
enum Caller {
    Anonymous,
    Assigned,
    Unassigned,
    Researcher,
}

const CALLERS: [Caller; 4] =
    [Caller::Anonymous, Caller::Assigned, Caller::Unassigned, Caller::Researcher];

/// One row: method, path and form body (`{s}` is the study, `{csrf}` the caller's token,
/// `{n}` a fresh number), and the expected status for each of [`CALLERS`].
struct Row {
    method: &'static str,
    path: &'static str,
    body: &'static str,
    expect: [u16; 4],
}

const fn row(
    method: &'static str,
    path: &'static str,
    body: &'static str,
    expect: [u16; 4],
) -> Row {
    Row { method, path, body, expect }
}

const SAVE: &str = "csrf={csrf}&study={s}&position=0&display=1&client_id=r-{n}&revision={n}\
                    &label=correct&comment=&duration_ms=10";

/// The table. Columns: anonymous, assigned evaluator, unassigned evaluator, researcher.
const ROUTES: &[Row] = &[
    // Pages.
    row("GET", "/", "", [200, 200, 200, 200]),
    row("GET", "/login", "", [200, 200, 200, 200]),
    row("GET", "/setup", "", [200, 200, 200, 200]),
    row("GET", "/people", "", [401, 403, 403, 200]),
    row("GET", "/settings", "", [401, 200, 200, 200]),
    row("GET", "/shop", "", [401, 200, 200, 200]),
    row("GET", "/studies/new", "", [401, 403, 403, 200]),
    row("GET", "/studies/{s}", "", [401, 403, 403, 200]),
    row("GET", "/studies/{s}/results", "", [401, 403, 403, 200]),
    row("GET", "/studies/{s}/items/0", "", [401, 200, 403, 200]),
    row("GET", "/studies/{s}/adjudicate/0", "", [401, 403, 403, 200]),
    row("GET", "/studies/{s}/queue", "", [401, 200, 403, 403]),
    row("GET", "/healthz", "", [200, 200, 200, 200]),
    // Exports (researchers only).
    row("GET", "/studies/{s}/export/labels.csv", "", [401, 403, 403, 200]),
    row("GET", "/studies/{s}/export/overlap.csv", "", [401, 403, 403, 200]),
    // A study with no labels yet has no statistics (issue 21 asks for the judge's instead).
    row("GET", "/studies/{s}/export/stats.json", "", [401, 403, 403, 404]),
    // The upload form without a multipart body is malformed for everyone.
    row("POST", "/studies/upload", "", [400, 400, 400, 400]),
    // Server functions.
    row("POST", "/api/me", "", [200, 200, 200, 200]),
    row("POST", "/api/needs_setup", "", [200, 200, 200, 200]),
    row("POST", "/api/status", "", [200, 200, 200, 200]),
    row("POST", "/api/upload_notice", "error=x&sig=00", [200, 200, 200, 200]),
    row("POST", "/api/login", "name=nobody&password=wrong-password", [400, 400, 400, 400]),
    row("POST", "/api/setup", "name=x{n}&password=12345678&confirm=12345678", [403, 403, 403, 403]),
    row("POST", "/api/logout", "csrf={csrf}", [401, 200, 200, 200]),
    row("POST", "/api/item", "study={s}&position=0", [401, 200, 403, 200]),
    row("POST", "/api/save_label", SAVE, [401, 200, 403, 403]),
    row(
        "POST",
        "/api/clear_label",
        "csrf={csrf}&study={s}&position=0&display=2&revision={n}",
        [401, 200, 403, 403],
    ),
    row(
        "POST",
        "/api/record_time",
        "csrf={csrf}&study={s}&position=0&duration_ms=5",
        [401, 200, 403, 403],
    ),
    row(
        "POST",
        "/api/flag_item",
        "csrf={csrf}&study={s}&position=0&flagged=true&note=look",
        [401, 200, 403, 403],
    ),
    row("POST", "/api/results", "study={s}", [401, 403, 403, 200]),
    row("POST", "/api/results_version", "study={s}", [401, 403, 403, 200]),
    row("POST", "/api/queue", "study={s}", [401, 200, 403, 403]),
    row("POST", "/api/adjudication", "study={s}&position=0", [401, 403, 403, 200]),
    row(
        "POST",
        "/api/adjudicate",
        "csrf={csrf}&study={s}&position=0&system=proposed&label=correct",
        [401, 403, 403, 200],
    ),
    row("POST", "/api/people", "", [401, 403, 403, 200]),
    row(
        "POST",
        "/api/set_account_active",
        "csrf={csrf}&user=999&active=true",
        [401, 403, 403, 404],
    ),
    row(
        "POST",
        "/api/reset_password",
        "csrf={csrf}&user=999&password=12345678",
        [401, 403, 403, 404],
    ),
    row("POST", "/api/shortcuts", "", [401, 200, 200, 200]),
    // The live shop (no models in this bench: it says how to make them). Its other server
    // functions take JSON bodies; a form body is refused before anything else.
    row("POST", "/api/open_shop", "", [401, 200, 200, 200]),
    row("POST", "/api/shop_turn", "", [400, 400, 400, 400]),
    row("POST", "/api/shop_edit", "", [400, 400, 400, 400]),
    row("POST", "/api/shop_replay", "", [400, 400, 400, 400]),
    row("POST", "/api/shop_export", "", [400, 400, 400, 400]),
    row("POST", "/api/shop_study", "", [400, 400, 400, 400]),
    row("POST", "/api/save_shortcuts", "csrf={csrf}&reset=1&keys[0]=c", [401, 200, 200, 200]),
    row(
        "POST",
        "/api/create_account",
        "csrf={csrf}&name=new{n}&password=12345678&role=evaluator",
        [401, 403, 403, 200],
    ),
    row("POST", "/api/studies", "", [401, 403, 403, 200]),
    row("POST", "/api/assignments", "", [401, 200, 200, 403]),
    row("POST", "/api/study", "study={s}", [401, 403, 403, 200]),
    row(
        "POST",
        "/api/assign",
        "csrf={csrf}&study={s}&evaluator=otto&role=second",
        [401, 403, 403, 200],
    ),
    row(
        "POST",
        "/api/set_instructions",
        "csrf={csrf}&study={s}&instructions=Be+kind",
        [401, 403, 403, 200],
    ),
    row("POST", "/api/archive_study", "csrf={csrf}&study={s}&archived=false", [401, 403, 403, 200]),
    row("POST", "/api/delete_study", "csrf={csrf}&study={s}&confirm=no", [401, 403, 403, 400]),
    row("POST", "/api/rename_study", "csrf={csrf}&study={s}&name=fixture", [401, 403, 403, 200]),
    row("POST", "/api/set_categories", "csrf={csrf}&study={s}&categories=a", [401, 403, 403, 400]),
    row("POST", "/api/unassign", "csrf={csrf}&study={s}&evaluator=otto", [401, 403, 403, 200]),
];

async fn bench() -> Bench {
    let pool = crate::fresh_db().await;
    let bench = Bench::setup(pool, &evaluation_set(), "ours").await;
    let mut tx = bench.pool.begin().await.unwrap();
    app::auth::ssr::insert_user(&mut tx, "otto", app::auth::Role::Evaluator, "password-1")
        .await
        .unwrap();
    tx.commit().await.unwrap();
    // Many sign-ins in a row: a throttle that lets them through.
    let loose = || {
        app::throttle::SignInThrottle::new(
            10_000,
            Duration::from_millis(1),
            10_000,
            Duration::from_millis(1),
        )
    };
    Bench::on(bench.pool.clone(), bench.study, |state| app::state::AppState {
        throttle: loose(),
        ..state
    })
}

/// Signs in `caller` afresh (a row may end the session); cookie and CSRF token.
async fn sign_in(bench: &Bench, caller: Caller) -> Option<(String, String)> {
    let name = match caller {
        Caller::Anonymous => return None,
        Caller::Assigned => "eva",
        Caller::Unassigned => "otto",
        Caller::Researcher => "rhea",
    };
    Some(bench.login(name).await)
}

async fn send(
    bench: &Bench,
    method: &str,
    path: &str,
    body: &str,
    who: Option<&(String, String)>,
) -> crate::labeling::Response {
    let cookie = who.map(|(c, _)| c.as_str());
    match method {
        "GET" => bench.get(path, cookie).await,
        _ => bench.post(path, cookie, body).await,
    }
}

#[tokio::test]
async fn every_route_answers_every_caller_as_the_table_says() {
    let bench = bench().await;
    let mut wrong = Vec::new();
    for (n, row) in ROUTES.iter().enumerate() {
        for (caller, expected) in CALLERS.iter().zip(row.expect) {
            let who = sign_in(&bench, *caller).await;
            let csrf = who.as_ref().map_or("none", |(_, t)| t.as_str());
            let fill = |text: &str| {
                text.replace("{s}", &bench.study.to_string())
                    .replace("{csrf}", csrf)
                    .replace("{n}", &(n * 10 + *caller as usize + 1).to_string())
            };
            let (path, body) = (fill(row.path), fill(row.body));
            let response = send(&bench, row.method, &path, &body, who.as_ref()).await;
            // Sign-in and setup answer with a redirect on success; count 3xx as 200.
            let got = match response.status.as_u16() {
                300..=399 => 200,
                code => code,
            };
            if got != expected {
                wrong.push(format!(
                    "{} {path} as {caller:?}: {got}, expected {expected} ({})",
                    row.method,
                    response.body.chars().take(120).collect::<String>()
                ));
            }
            // The same path with the other method: refused, never a server error.
            let other = if row.method == "GET" { "POST" } else { "GET" };
            let flipped = send(&bench, other, &path, &body, who.as_ref()).await;
            if flipped.status.is_server_error() {
                wrong.push(format!("{other} {path} as {caller:?}: {}", flipped.status));
            }
        }
    }
    assert!(wrong.is_empty(), "{} mismatches:\n{}", wrong.len(), wrong.join("\n"));
}

/// A new page or server function without a row in [`ROUTES`] fails here.
#[tokio::test]
async fn the_table_covers_every_route() {
    let in_table: BTreeSet<String> = ROUTES
        .iter()
        .map(|r| {
            r.path
                .replace("{s}", "{study}")
                .replace("/items/0", "/items/{position}")
                .replace("/adjudicate/0", "/adjudicate/{position}")
        })
        .collect();
    // Through the server's one listing: listing again here would stall pages rendering on
    // the other test threads (see `server::web::route_list`).
    let pages = server::web::route_list();
    let mut missing: Vec<String> = pages
        .iter()
        .map(|route| route.path().to_owned())
        .filter(|path| !in_table.contains(path))
        .collect();
    missing.extend(
        leptos::server_fn::axum::server_fn_paths()
            .map(|(path, _)| path.to_owned())
            .filter(|path| !in_table.contains(path)),
    );
    assert!(missing.is_empty(), "routes without a row in tests/routes.rs: {missing:?}");
}
