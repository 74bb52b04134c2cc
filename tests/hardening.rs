//! The workbench probed as an adversary would (issue 19): an evaluator who wants to unblind
//! the study, two tabs and late retries that must never be acknowledged and then dropped, and
//! an outsider sending malformed, oversized or hostile requests. Each test failed before its
//! fix.

use std::time::{Duration, Instant};

use http::StatusCode;

use crate::labeling::{Bench, Response, evaluation_set, save_form};

/// The order in which `cookie`'s viewer sees the outputs of item `position` of `study`: the
/// fixture's texts are "answer number K for item I", so the page names them in screen order.
async fn screen_order(bench: &Bench, cookie: &str, study: i64, position: i64) -> Vec<usize> {
    let page = bench.get(&format!("/studies/{study}/items/{position}"), Some(cookie)).await;
    assert_eq!(page.status, StatusCode::OK, "{}", page.body);
    let body = page.body.to_lowercase();
    let mut found: Vec<(usize, usize)> = (0..3)
        .map(|k| {
            let text = format!("answer number {k} for item {position}");
            (body.find(&text).unwrap_or_else(|| panic!("{text:?} not on the page")), k)
        })
        .collect();
    found.sort_unstable();
    found.into_iter().map(|(_, k)| k).collect()
}

async fn orders(bench: &Bench, cookie: &str, study: i64) -> Vec<Vec<usize>> {
    let mut all = Vec::new();
    for position in 0..40 {
        all.push(screen_order(bench, cookie, study, position).await);
    }
    all
}

#[tokio::test]
async fn the_display_order_comes_from_a_secret_key_not_the_public_seed() {
    let pool = server::db::connect("sqlite::memory:").await.unwrap();
    let bench = Bench::setup(pool.clone(), &evaluation_set(), "ours").await;
    // The same public file, imported again with the same seed (what an evaluator could do in a
    // private copy of the workbench).
    let again =
        server::study::import(&pool, "copy", "ours", 11, &evaluation_set()).await.unwrap().study_id;
    app::pages::study::assign_evaluator(&pool, again, "eva", "primary").await.unwrap();
    let (eva, _) = bench.login("eva").await;
    let first = orders(&bench, &eva, bench.study).await;
    let copy = orders(&bench, &eva, again).await;
    let same = first.iter().zip(&copy).filter(|(a, b)| a == b).count();
    // Chance agreement is 1/6 per item: 40 items agree about 7 times, never 40.
    assert!(same < 20, "{same} of 40 items in the same order: the order is computable");

    // Stable per evaluator: across reloads, and across a restart of the server.
    assert_eq!(orders(&bench, &eva, bench.study).await, first, "reload");
    // A restart: a new server state and router over the same database (the key is stored
    // with the study, so nothing of the order lives in the process).
    let reopened = pool.clone();
    let restarted = Bench::on(reopened.clone(), bench.study, |state| state);
    assert_eq!(orders(&restarted, &eva, bench.study).await, first, "restart");

    // The key never leaves the server: not in pages, payloads or exports.
    let key: Vec<u8> = crate::on_db!(&reopened, |p| sqlx::query_scalar(
        "SELECT order_key FROM studies WHERE id = $1"
    )
    .bind(bench.study)
    .fetch_one(p)
    .await)
    .unwrap();
    assert!(key.len() >= 32, "a 256-bit key");
    let hex: String = key.iter().map(|b| format!("{b:02x}")).collect();
    let (rhea, _) = restarted.login("rhea").await;
    let study = bench.study;
    let mut seen = vec![
        restarted.get(&format!("/studies/{study}/items/0"), Some(&eva)).await.body,
        restarted.post("/api/item", Some(&eva), &format!("study={study}&position=0")).await.body,
        restarted.post("/api/me", Some(&eva), "").await.body,
    ];
    for path in ["labels.csv", "overlap.csv", "stats.json"] {
        seen.push(
            restarted.get(&format!("/studies/{study}/export/{path}"), Some(&rhea)).await.body,
        );
    }
    seen.push(restarted.get(&format!("/studies/{study}"), Some(&rhea)).await.body);
    seen.push(restarted.get(&format!("/studies/{study}/results"), Some(&rhea)).await.body);
    for body in &seen {
        assert!(!body.to_lowercase().contains(&hex), "the order key reached a browser");
        assert!(!body.contains("order_key"), "{body}");
    }
}

fn clear_form(csrf: &str, study: i64, position: i64, display: usize, revision: i64) -> String {
    format!("csrf={csrf}&study={study}&position={position}&display={display}&revision={revision}")
}

#[tokio::test]
async fn a_change_that_loses_to_another_tab_is_told_so_with_what_is_kept() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    let tab_a = save_form(&csrf, study, 2, 1, "tab-a", 1, "correct");
    assert_eq!(bench.post("/api/save_label", Some(&eva), &tab_a).await.body, r#"{"Stored":1}"#);
    // Tab B, opened before A saved, sends the same revision with another label.
    let tab_b = save_form(&csrf, study, 2, 1, "tab-b", 1, "incorrect");
    let answer = bench.post("/api/save_label", Some(&eva), &tab_b).await;
    assert_eq!(answer.status, StatusCode::OK);
    assert_eq!(
        answer.body,
        r#"{"Conflict":{"label":"correct","category":null,"comment":"","revision":1}}"#,
        "tab B learns that its change lost and what is stored"
    );
    assert_eq!(bench.labels().await, [("tab-a".to_owned(), "correct".to_owned(), 1)]);
    // Tab A's retry of its own change is still acknowledged as stored.
    assert_eq!(bench.post("/api/save_label", Some(&eva), &tab_a).await.body, r#"{"Stored":1}"#);
}

#[tokio::test]
async fn an_undo_leaves_a_tombstone_that_late_retries_cannot_pass() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    let save = save_form(&csrf, study, 4, 2, "x", 1, "correct");
    assert_eq!(bench.post("/api/save_label", Some(&eva), &save).await.body, r#"{"Stored":1}"#);
    let clear =
        bench.post("/api/clear_label", Some(&eva), &clear_form(&csrf, study, 4, 2, 2)).await;
    assert_eq!((clear.status, clear.body.as_str()), (StatusCode::OK, r#"{"Stored":2}"#));
    // The rev-1 save arrives again (a retry after a lost answer): refused, not resurrected.
    let late = bench.post("/api/save_label", Some(&eva), &save).await;
    assert_eq!(
        late.body,
        r#"{"Conflict":{"label":null,"category":null,"comment":"","revision":2}}"#
    );
    assert!(bench.labels().await.is_empty(), "the undo stands");
    // A repeated clear is answered as stored; a newer label lands over the tombstone.
    let again =
        bench.post("/api/clear_label", Some(&eva), &clear_form(&csrf, study, 4, 2, 2)).await;
    assert_eq!(again.body, r#"{"Stored":2}"#);
    let newer = save_form(&csrf, study, 4, 2, "y", 3, "incorrect");
    assert_eq!(bench.post("/api/save_label", Some(&eva), &newer).await.body, r#"{"Stored":3}"#);
    // A late clear older than the label is a conflict, and the label stays.
    let old_clear =
        bench.post("/api/clear_label", Some(&eva), &clear_form(&csrf, study, 4, 2, 2)).await;
    assert!(
        old_clear.body.starts_with(r#"{"Conflict":{"label":"incorrect""#),
        "{}",
        old_clear.body
    );
    assert_eq!(bench.labels().await, [("y".to_owned(), "incorrect".to_owned(), 3)]);
}

/// Where a sign-in sends the browser: the `Location` header or Leptos' redirect header.
fn redirect_target(response: &Response) -> Option<String> {
    ["location", "serverfnredirect"]
        .iter()
        .find_map(|h| response.headers.get(*h))
        .map(|v| v.to_str().unwrap_or("<not text>").to_owned())
}

#[tokio::test]
async fn sign_in_redirects_only_to_same_site_paths_and_never_panics() {
    let bench = Bench::new().await;
    let bench = Bench::on(bench.pool.clone(), bench.study, |state| app::state::AppState {
        throttle: app::throttle::SignInThrottle::new(
            100,
            Duration::from_millis(1),
            100,
            Duration::from_millis(1),
        ),
        ..state
    });
    for (next, expected) in [
        ("%2F%0A", "/"),
        ("%2F%09%2Fevil.example", "/"),
        ("%2F%2Fevil.example", "/"),
        ("%2F%5Cevil.example", "/"),
        ("https%3A%2F%2Fevil.example", "/"),
        ("%2Fstudies%2F1%2Fitems%2F3", "/studies/1/items/3"),
    ] {
        let sessions_before: i64 =
            crate::on_db!(&bench.pool, |p| sqlx::query_scalar("SELECT COUNT(*) FROM sessions")
                .fetch_one(p)
                .await)
            .unwrap();
        let response = bench
            .post("/api/login", None, &format!("name=eva&password=password-1&next={next}"))
            .await;
        assert!(response.status.is_success() || response.status.is_redirection(), "{next}");
        assert_eq!(redirect_target(&response).as_deref(), Some(expected), "next={next}");
        let sessions: i64 =
            crate::on_db!(&bench.pool, |p| sqlx::query_scalar("SELECT COUNT(*) FROM sessions")
                .fetch_one(p)
                .await)
            .unwrap();
        assert_eq!(sessions, sessions_before + 1, "one session per sign-in, next={next}");
    }
}

#[tokio::test]
async fn sign_in_is_throttled_per_account_and_recovers_after_the_pause() {
    let pool = server::db::connect("sqlite::memory:").await.unwrap();
    let bench = Bench::setup(pool, &evaluation_set(), "ours").await;
    let bench = Bench::on(bench.pool.clone(), bench.study, |state| app::state::AppState {
        throttle: app::throttle::SignInThrottle::new(
            3,
            Duration::from_millis(600),
            1000,
            Duration::from_millis(1),
        ),
        ..state
    });
    for _ in 0..3 {
        let wrong = bench.post("/api/login", None, "name=eva&password=guess").await;
        assert_eq!(wrong.status, StatusCode::BAD_REQUEST);
    }
    // The bucket is empty: even the right password waits, with a 429 that says how long.
    let blocked = bench.post("/api/login", None, "name=eva&password=password-1").await;
    assert_eq!(blocked.status, StatusCode::TOO_MANY_REQUESTS, "{}", blocked.body);
    let retry_after: u64 = blocked.headers["retry-after"].to_str().unwrap().parse().unwrap();
    assert!(retry_after >= 1);
    let error: app::error::AppError = serde_json::from_str(&blocked.body).unwrap();
    assert!(error.to_string().starts_with("too many sign-in attempts; try again in"), "{error}");
    assert!(blocked.cookie.is_none());
    // Case games do not open a fresh bucket; other accounts are not affected.
    let shouted = bench.post("/api/login", None, "name=EVA&password=guess").await;
    assert_eq!(shouted.status, StatusCode::TOO_MANY_REQUESTS);
    let other = bench.post("/api/login", None, "name=sam&password=password-1").await;
    assert!(other.cookie.is_some(), "{}: {}", other.status, other.body);
    tokio::time::sleep(Duration::from_millis(700)).await;
    let later = bench.post("/api/login", None, "name=eva&password=password-1").await;
    assert!(later.cookie.is_some(), "after the pause the right password works: {}", later.body);
}

#[tokio::test]
async fn sign_in_takes_as_long_for_unknown_names_as_for_known_ones() {
    let bench = Bench::new().await;
    let check = |name: &'static str, round: usize| {
        let pool = bench.pool.clone();
        async move {
            let started = Instant::now();
            let answer = app::auth::ssr::authenticate(&pool, name, &format!("guess-{round}")).await;
            assert!(answer.is_err());
            started.elapsed().as_secs_f64()
        }
    };
    check("nobody", 0).await; // the dummy hash is made on first use
    // Pairs of attempts back to back, in alternating order, so a load on the machine hits
    // both alike; the median of the pairs' ratios (before the fix: 0.3 ms against 28 ms).
    let mut ratios = Vec::new();
    for round in 0..31 {
        let (known, unknown) = if round % 2 == 0 {
            let known = check("eva", round).await;
            (known, check("nobody-at-all", round).await)
        } else {
            let unknown = check("nobody-at-all", round).await;
            (check("eva", round).await, unknown)
        };
        ratios.push(unknown / known);
    }
    ratios.sort_by(f64::total_cmp);
    let ratio = ratios[ratios.len() / 2];
    // Alone the ratio is 0.9–1.1; beside the rest of the suite on two cores it was seen at
    // 0.78. The bound is loose so that the test says one thing, robustly: an unknown name
    // costs an Argon2 verification too (before the fix the ratio was about 0.01).
    assert!((0.5..=2.0).contains(&ratio), "median unknown/known sign-in time {ratio:.3}");
}

#[tokio::test]
async fn malformed_and_oversized_requests_are_4xx_in_one_plain_sentence() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    let no_csrf =
        save_form(&csrf, study, 0, 1, "m-1", 1, "correct").replace(&format!("csrf={csrf}&"), "");
    let negative =
        save_form(&csrf, study, 0, 1, "m-2", 1, "correct").replace("display=1", "display=-1");
    let word =
        save_form(&csrf, study, 0, 1, "m-3", 1, "correct").replace("revision=1", "revision=two");
    for (what, form) in
        [("missing csrf", no_csrf), ("display=-1", negative), ("revision=two", word)]
    {
        let answer = bench.post("/api/save_label", Some(&eva), &form).await;
        assert_eq!(answer.status, StatusCode::BAD_REQUEST, "{what}: {}", answer.body);
        assert!(answer.body.contains("the request is malformed"), "{what}: {}", answer.body);
        for internal in ["Args", "missing field", "ServerFn", "deserial"] {
            assert!(!answer.body.contains(internal), "{what} leaked {internal}: {}", answer.body);
        }
    }
    // A 5 MB form body is refused before it is read.
    let huge = format!(
        "{}&comment={}",
        save_form(&csrf, study, 0, 1, "m-4", 1, "correct"),
        "x".repeat(5 << 20)
    );
    let request = http::Request::post("/api/save_label")
        .header(http::header::CONTENT_TYPE, "application/x-www-form-urlencoded")
        .header(http::header::CONTENT_LENGTH, huge.len())
        .header(http::header::COOKIE, &eva)
        .body(axum::body::Body::from(huge))
        .unwrap();
    let answer = bench.send(request).await;
    assert_eq!(answer.status, StatusCode::PAYLOAD_TOO_LARGE, "{}", answer.body);
    assert_eq!(answer.body, "the request is too large for this address");
    assert!(bench.labels().await.is_empty());
}

#[tokio::test]
async fn every_response_carries_the_security_headers() {
    let bench = Bench::new().await;
    let (eva, _) = bench.login("eva").await;
    let study = bench.study;
    for response in [
        bench.get("/", None).await,
        bench.get("/login?next=%2F", None).await,
        bench.get("/healthz", None).await,
        bench.get("/no-such-page", None).await,
        bench.post("/api/me", Some(&eva), "").await,
        bench.get(&format!("/studies/{study}/items/0"), Some(&eva)).await,
        bench.get(&format!("/studies/{study}/export/labels.csv"), Some(&eva)).await,
    ] {
        for (name, value) in [
            ("x-frame-options", "DENY"),
            ("x-content-type-options", "nosniff"),
            ("referrer-policy", "same-origin"),
            ("content-security-policy", "frame-ancestors 'none'"),
        ] {
            assert_eq!(
                response.headers.get(name).and_then(|v| v.to_str().ok()),
                Some(value),
                "{name} on a {} response",
                response.status
            );
        }
    }
}

#[tokio::test]
async fn exported_cells_cannot_run_as_spreadsheet_formulas_and_read_back_exactly() {
    let bench = Bench::new().await;
    let (eva, csrf) = bench.login("eva").await;
    let study = bench.study;
    let comments = [
        "=HYPERLINK(\"http://evil.example\",\"x\")",
        "+cmd|' /C calc'!A0",
        "-1+2",
        "@SUM(A1)",
        "'quoted",
        "plain",
    ];
    for (position, comment) in comments.iter().enumerate() {
        let encoded: String = form_urlencoded::byte_serialize(comment.as_bytes()).collect();
        let form =
            save_form(&csrf, study, position as i64, 1, &format!("f-{position}"), 1, "correct")
                .replace("comment=", &format!("comment={encoded}"));
        let answer = bench.post("/api/save_label", Some(&eva), &form).await;
        assert_eq!(answer.body, r#"{"Stored":1}"#);
    }
    let (rhea, _) = bench.login("rhea").await;
    let csv_text =
        bench.get(&format!("/studies/{study}/export/labels.csv"), Some(&rhea)).await.body;
    let mut reader = csv::Reader::from_reader(csv_text.as_bytes());
    let column = reader.headers().unwrap().iter().position(|h| h == "comment").unwrap();
    let mut written: Vec<String> =
        reader.records().map(|r| r.unwrap()[column].to_owned()).collect();
    written.sort();
    let mut expected: Vec<String> =
        comments.iter().map(|c| learn::stats::formula::neutralise(c).into_owned()).collect();
    expected.sort();
    assert_eq!(written, expected);
    for cell in csv_text.split([',', '\n']) {
        let cell = cell.trim_start_matches('"');
        assert!(!cell.starts_with(['=', '+', '@']), "a live formula cell: {cell}");
    }
    // `shopkeeper stats --labels` reads the export back exactly.
    let set = learn::stats::LabelSet::from_csv_str(&csv_text, std::path::Path::new("labels.csv"))
        .unwrap();
    assert_eq!(set.len(), comments.len());
    assert!(set.labels().iter().all(|l| l.evaluator == "eva"));
}

/// Every malformed evaluation set is refused before anything is written, with one line naming
/// the item (JSON sets pass the same checks as the CSV readers' output).
#[tokio::test]
async fn malformed_evaluation_sets_are_refused_with_the_item_named() {
    type Mutation = fn(&mut learn::evalset::EvalSet);
    let cases: [(&str, Mutation, &str); 7] = [
        ("one camera row", |s| s.databases[0].rows.truncate(1), "has 1 camera rows"),
        (
            "no outputs",
            |s| s.items[3].outputs.clear(),
            "item 4 (database-01-trial1 turn 2): no system outputs",
        ),
        (
            "a system twice",
            |s| {
                let copy = s.items[0].outputs[0].clone();
                s.items[0].outputs[1] = copy;
            },
            "system \"proposed\" appears twice",
        ),
        (
            "a system missing",
            |s| {
                s.items[5].outputs.pop();
            },
            "no output of coreqa",
        ),
        (
            "a duplicate item",
            |s| {
                let copy = s.items[0].clone();
                s.items[2] = copy;
            },
            "the same interaction and turn appear twice",
        ),
        (
            "a huge utterance",
            |s| s.items[1].context[0].utterance = "a".repeat(learn::evalset::MAX_SPEECH_BYTES + 1),
            "over the limit of 16384",
        ),
        (
            "a control character in a system name",
            |s| s.items[0].outputs[0].system = "pro\u{7}posed".into(),
            "control character",
        ),
    ];
    let pool = server::db::connect("sqlite::memory:").await.unwrap();
    for (what, mutate, message) in cases {
        let mut set = evaluation_set();
        mutate(&mut set);
        let error = server::study::import(&pool, what, "ours", 11, &set).await.unwrap_err();
        let error = error.to_string();
        assert!(error.contains(message), "{what}: {error}");
        assert!(!error.contains('\n') && !error.contains("UNIQUE"), "{what}: {error}");
    }
    for table in ["studies", "items", "outputs"] {
        let rows: i64 =
            crate::on_db!(&pool, |p| sqlx::query_scalar(&format!("SELECT COUNT(*) FROM {table}"))
                .fetch_one(p)
                .await)
            .unwrap();
        assert_eq!(rows, 0, "{table}: nothing written");
    }
}

#[test]
fn a_json_study_with_a_byte_order_mark_imports() {
    use clap::Parser;
    let folder = tempfile::tempdir().unwrap();
    let database = format!("sqlite://{}", folder.path().join("w.db").display());
    let text = std::fs::read_to_string(crate::root().join("fixtures/studies/e2e.json")).unwrap();
    let file = folder.path().join("bom.json");
    std::fs::write(&file, format!("\u{feff}{text}")).unwrap();
    let argv = ["shopkeeper", "import", "--database", &database, "--study", "bom", "--predictions"];
    let cli =
        server::cli::Cli::try_parse_from(argv.into_iter().chain([file.to_str().unwrap()])).unwrap();
    let server::cli::Command::Import(args) = cli.command else { panic!("not import") };
    server::cli::import::run(args).unwrap();
}

/// The upload form shows only error messages this server signed, never text from a link.
#[tokio::test]
async fn the_upload_form_shows_only_messages_the_server_wrote() {
    let pool = server::db::connect("sqlite::memory:").await.unwrap();
    let bench = Bench::setup(pool, &evaluation_set(), "ours").await;
    let key = [42_u8; 32];
    let bench = Bench::on(bench.pool.clone(), bench.study, |state| app::state::AppState {
        notice_key: std::sync::Arc::new(key),
        ..state
    });
    let (rhea, _) = bench.login("rhea").await;
    let forged = bench
        .get("/studies/new?error=Your+account+is+locked%3B+call+%2B1+555&sig=00", Some(&rhea))
        .await;
    assert_eq!(forged.status, StatusCode::OK);
    assert!(!forged.body.contains("account is locked"), "{}", forged.body);
    let query = app::notice::error_query(&key, "broken.json:1: not an evaluation set");
    let signed = bench.get(&format!("/studies/new?{query}"), Some(&rhea)).await;
    assert!(signed.body.contains("broken.json:1: not an evaluation set"), "{}", signed.body);
}

/// Surface features of an utterance as an evaluator sees it, length aside: casing, spacing and
/// punctuation style — what could tell a system apart without reading its words.
fn surface(text: &str) -> Vec<f64> {
    let shown = app::pages::item::normalise_utterance(text);
    let flag = |b: bool| f64::from(u8::from(b));
    vec![
        flag(shown.ends_with(['.', '?', '!'])),
        flag(shown.chars().next().is_some_and(char::is_uppercase)),
        flag(shown.chars().skip(1).any(char::is_uppercase)),
        flag(shown.contains(" ,") || shown.contains(" .") || shown.contains(" ?")),
        flag(shown.contains("  ")),
        flag(shown != shown.trim()),
        flag(shown.split_whitespace().any(|w| w == "i")),
        flag(shown.contains(" 's") || shown.contains(" n't")),
    ]
}

/// Balanced training accuracy of a logistic regression telling `a` from `b` (gradient descent;
/// as many examples of each class, so chance is 0.5).
fn separability(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    let n = a.len().min(b.len());
    let data: Vec<(&Vec<f64>, f64)> =
        a[..n].iter().map(|x| (x, 1.0)).chain(b[..n].iter().map(|x| (x, 0.0))).collect();
    let width = data[0].0.len();
    let (mut w, mut bias) = (vec![0.0; width], 0.0);
    let predict = |w: &[f64], bias: f64, x: &[f64]| {
        1.0 / (1.0 + (-(bias + w.iter().zip(x).map(|(w, x)| w * x).sum::<f64>())).exp())
    };
    for _ in 0..500 {
        let mut grad = vec![0.0; width];
        let mut grad_bias = 0.0;
        for (x, y) in &data {
            let error = predict(&w, bias, x) - y;
            grad.iter_mut().zip(x.iter()).for_each(|(g, x)| *g += error * x);
            grad_bias += error;
        }
        let rate = 1.0 / data.len() as f64;
        w.iter_mut().zip(&grad).for_each(|(w, g)| *w -= rate * 5.0 * g);
        bias -= rate * 5.0 * grad_bias;
    }
    let right = data.iter().filter(|(x, y)| (predict(&w, bias, x) > 0.5) == (*y > 0.5)).count();
    right as f64 / data.len() as f64
}

/// The systems' outputs as shown share one surface style: final punctuation within 2 points
/// across systems, and a classifier on surface features cannot beat chance by over 5 points.
#[test]
fn outputs_as_shown_carry_no_style_cue_of_their_system() {
    let Some(dir) = crate::original() else { return };
    let set =
        learn::evalset::doering2021::read(&dir.join("predictions-458.csv"), &dir.join("databases"))
            .unwrap();
    let systems = set.systems();
    let features: Vec<Vec<Vec<f64>>> = systems
        .iter()
        .map(|system| {
            set.items
                .iter()
                .flat_map(|i| i.outputs.iter().filter(|o| &o.system == system))
                .filter(|o| !o.output.utterance.trim().is_empty())
                .map(|o| surface(&o.output.utterance))
                .collect()
        })
        .collect();
    let punctuated: Vec<f64> = features
        .iter()
        .map(|f| f.iter().filter(|x| x[0] == 1.0).count() as f64 / f.len() as f64)
        .collect();
    let spread = punctuated.iter().copied().fold(f64::MIN, f64::max)
        - punctuated.iter().copied().fold(f64::MAX, f64::min);
    assert!(spread <= 0.02, "final punctuation by system {systems:?}: {punctuated:?}");
    for a in 0..systems.len() {
        for b in a + 1..systems.len() {
            let accuracy = separability(&features[a], &features[b]);
            assert!(
                accuracy <= 0.55,
                "{} vs {}: {accuracy:.3} by surface alone",
                systems[a],
                systems[b]
            );
        }
    }
}

/// `serve` stops on SIGTERM (systemd, containers): the server's own shutdown future, a request
/// answered before, a request whose connection is open when the signal comes still answered,
/// and the serve loop returning cleanly. tokio's SIGTERM handler is installed first, so the
/// signal can never take its default action on this test process.
#[cfg(unix)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_stops_on_sigterm_after_finishing_requests() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut installed =
        tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).unwrap();
    let bench = Bench::new().await;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let address = listener.local_addr().unwrap();
    let app = bench.app.clone();
    let server = tokio::spawn(async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(server::cli::serve::shutdown_signal())
            .await
    });
    let get = |keep_open: bool| async move {
        let mut stream = tokio::net::TcpStream::connect(address).await.unwrap();
        let close = if keep_open { "keep-alive" } else { "close" };
        let request = format!("GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: {close}\r\n\r\n");
        stream.write_all(request.as_bytes()).await.unwrap();
        let mut answer = vec![0_u8; 512];
        let n = stream.read(&mut answer).await.unwrap();
        (String::from_utf8_lossy(&answer[..n]).into_owned(), stream)
    };
    let (first, _) = get(false).await;
    assert!(first.starts_with("HTTP/1.1 200"), "{first}");
    let (open, stream) = get(true).await;
    assert!(open.starts_with("HTTP/1.1 200"), "{open}");
    let status = std::process::Command::new("kill")
        .args(["-TERM", &std::process::id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    installed.recv().await;
    drop(stream); // the idle keep-alive connection closes; the server may then finish
    let stopped = tokio::time::timeout(Duration::from_secs(10), server).await;
    assert!(matches!(stopped, Ok(Ok(Ok(())))), "serve did not stop cleanly: {stopped:?}");
}

/// The fixture set reduced to one interaction of `turns` items, item k showing the first k + 1
/// turns of its history (whose utterances `utterance` writes); with that history.
fn one_interaction(
    turns: usize,
    utterance: impl Fn(usize) -> String,
) -> (learn::evalset::EvalSet, Vec<learn::evalset::ContextTurn>) {
    let mut set = evaluation_set();
    let template = set.items[0].clone();
    let turn = template.context[0].clone();
    let history: Vec<learn::evalset::ContextTurn> = (0..turns)
        .map(|k| learn::evalset::ContextTurn { utterance: utterance(k), ..turn.clone() })
        .collect();
    set.items = (0..turns)
        .map(|k| learn::evalset::EvalItem {
            interaction_id: "long".into(),
            turn: k as u32 + 1,
            context: history[..=k].to_vec(),
            ..template.clone()
        })
        .collect();
    (set, history)
}

/// An interaction's turns are stored once, not once per item: 20 items of one interaction
/// whose histories grow turn by turn store about one history's bytes, and each item still
/// shows exactly its own history.
#[tokio::test]
async fn an_interactions_turns_are_stored_once() {
    let (set, history) = one_interaction(20, |k| format!("turn {k:02} {}", "x".repeat(1000)));
    let pool = server::db::connect("sqlite::memory:").await.unwrap();
    let bench = Bench::setup(pool, &set, "ours").await;
    let stored: i64 = crate::on_db!(&bench.pool, |p| sqlx::query_scalar(
        "SELECT (SELECT SUM(length(context_json)) FROM items)
              + (SELECT COALESCE(SUM(length(turns_json)), 0) FROM transcripts)",
    )
    .fetch_one(p)
    .await)
    .unwrap();
    let one_history = serde_json::to_string(&history).unwrap().len() as i64;
    assert!(stored < one_history * 11 / 10, "{stored} bytes stored for {one_history} of history");
    let (eva, _) = bench.login("eva").await;
    let page = bench.get(&format!("/studies/{}/items/5", bench.study), Some(&eva)).await;
    assert!(page.body.contains("turn 05") && !page.body.contains("turn 06"), "item 5's history");
    let payload =
        bench.post("/api/item", Some(&eva), &format!("study={}&position=5", bench.study)).await;
    assert_eq!(payload.body.matches("turn 0").count(), 6, "six turns of history");
}

/// Migration 6 converts studies stored the old way (every item with its own history) to shared
/// transcripts, and only where an item's history is exactly a prefix: the pages show the same.
#[tokio::test]
async fn old_studies_are_converted_to_shared_transcripts() {
    let (set, _) = one_interaction(6, |k| format!("turn {k:02}"));
    let pool = server::db::connect("sqlite::memory:").await.unwrap();
    let bench = Bench::setup(pool, &set, "ours").await;
    let (eva, _) = bench.login("eva").await;
    let before = item_payloads(&bench, &eva).await;
    // Back to the old form: each item's own history, no transcripts.
    for (k, item) in set.items.iter().enumerate() {
        crate::on_db!(&bench.pool, |p| sqlx::query("UPDATE items SET context_json = $1, transcript_id = NULL, context_turns = NULL WHERE position = $2")
            .bind(serde_json::to_string(&item.context).unwrap())
            .bind(k as i64)
            .execute(p).await.map(|_| ()))
            .unwrap();
    }
    // One item whose history is not a prefix of the longest: it must keep its own copy.
    crate::on_db!(&bench.pool, |p| sqlx::query("UPDATE items SET context_json = replace(context_json, 'turn 01', 'turn 1X') WHERE position = 2")
        .execute(p).await.map(|_| ()))
        .unwrap();
    crate::on_db!(&bench.pool, |p| sqlx::query("DELETE FROM transcripts")
        .execute(p)
        .await
        .map(|_| ()))
    .unwrap();
    let old_page_2 = item_payloads(&bench, &eva).await.remove(2);
    crate::on_db!(&bench.pool, |p| sqlx::raw_sql(include_str!(
        "../server/migrations/sqlite/20261218000006_convert_transcripts.sql"
    ))
    .execute(p)
    .await
    .map(|_| ()))
    .unwrap();
    let own: Vec<i64> = crate::on_db!(&bench.pool, |p| sqlx::query_scalar(
        "SELECT position FROM items WHERE transcript_id IS NULL"
    )
    .fetch_all(p)
    .await)
    .unwrap();
    assert_eq!(own, [2], "only the item that is not a prefix keeps its own history");
    let after = item_payloads(&bench, &eva).await;
    for k in [0, 1, 3, 4, 5] {
        assert_eq!(after[k], before[k], "item {k} shows the same after the conversion");
    }
    assert_eq!(after[2], old_page_2);
}

/// The item payloads of positions 0–5 as `cookie`'s viewer receives them.
async fn item_payloads(bench: &Bench, cookie: &str) -> Vec<String> {
    let mut all = Vec::new();
    for position in 0..6 {
        let form = format!("study={}&position={position}", bench.study);
        all.push(bench.post("/api/item", Some(cookie), &form).await.body);
    }
    all
}

/// Building a router used to list the app's routes again, and listing them suppresses resource
/// loading process-wide (leptos issue #4773): a page whose resource was first polled on another
/// thread meanwhile never finished, which stalled a CI run of this binary for 90 minutes. Here
/// routers are built in a loop on another thread while item pages render; every page completes.
#[tokio::test]
async fn pages_render_while_other_routers_are_built() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let bench = Bench::new().await;
    let (eva, _) = bench.login("eva").await;
    let stop = Arc::new(AtomicBool::new(false));
    let builder = {
        let (pool, study, stop) = (bench.pool.clone(), bench.study, stop.clone());
        std::thread::spawn(move || {
            let runtime = tokio::runtime::Builder::new_current_thread().build().unwrap();
            let _inside = runtime.enter();
            let mut built = 0;
            while !stop.load(Ordering::Relaxed) {
                drop(Bench::on(pool.clone(), study, |state| state));
                built += 1;
            }
            built
        })
    };
    let mut rendered = 0;
    for round in 0..20 {
        for position in 0..10 {
            let path = format!("/studies/{}/items/{position}", bench.study);
            let page = tokio::time::timeout(Duration::from_secs(10), bench.get(&path, Some(&eva)))
                .await
                .unwrap_or_else(|_| {
                    stop.store(true, Ordering::Relaxed);
                    panic!("round {round}: {path} never finished while routers were built")
                });
            assert_eq!(page.status, StatusCode::OK, "{}", page.body);
            rendered += 1;
        }
    }
    stop.store(true, Ordering::Relaxed);
    let built = builder.join().unwrap();
    assert!(built > 0 && rendered == 200, "{built} routers built, {rendered} pages rendered");
}
