//! The workbench's HTTP surface driven through `server::web::app` without a
//! socket: pages render on the server, server functions answer, and the
//! database is migrated on start.

use axum::body::Body;
use http::{Request, StatusCode};
use tower::ServiceExt;

async fn test_app() -> axum::Router {
    let pool = server::db::connect("sqlite::memory:").await.expect("in-memory database");
    let options = leptos::config::LeptosOptions::builder()
        .output_name("shopkeeper")
        .site_root("target/site")
        .build();
    server::web::app(app::state::AppState::new(options, pool))
}

async fn body_text(response: axum::response::Response) -> String {
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX).await.expect("body");
    String::from_utf8(bytes.to_vec()).expect("utf-8 body")
}

/// The version of the newest migration embedded in the server.
fn newest_migration() -> i64 {
    if crate::postgres_url().is_some() {
        return server::db::POSTGRES_MIGRATOR.iter().map(|m| m.version).max().expect("migrations");
    }
    let newest = server::db::MIGRATOR.iter().map(|m| m.version).max().expect("migrations");
    assert!(newest >= 20261214000003, "the time-on-item trigger migration is embedded");
    newest
}

#[tokio::test]
async fn home_page_shows_anonymous_visitors_no_database_counts() {
    let response =
        test_app().await.oneshot(Request::get("/").body(Body::empty()).unwrap()).await.unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    let html = body_text(response).await;
    assert!(html.contains("<h1>Shopkeeper workbench</h1>"), "{html}");
    assert!(!html.contains(r#"data-table="labels""#), "row counts reached a visitor: {html}");
    assert!(!html.contains(&newest_migration().to_string()), "{html}");
    assert!(html.contains("/pkg/shopkeeper.js"), "hydration script missing: {html}");
}

#[tokio::test]
async fn status_server_function_answers_visitors_nothing() {
    let response = test_app()
        .await
        .oneshot(
            Request::post("/api/status")
                .header("content-type", "application/x-www-form-urlencoded")
                .body(Body::empty())
                .unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    assert_eq!(body_text(response).await, "null");
}

/// The researcher's status panel: schema version and row counts.
#[tokio::test]
async fn status_server_function_answers_researchers_json() {
    let bench = crate::labeling::Bench::new().await;
    let (rhea, _) = bench.login("rhea").await;
    let response = bench.post("/api/status", Some(&rhea), "").await;
    assert_eq!(response.status, StatusCode::OK);
    let json: serde_json::Value = serde_json::from_str(&response.body).unwrap();
    let backend = if crate::postgres_url().is_some() { "postgres" } else { "sqlite" };
    assert_eq!(json["backend"], backend);
    assert_eq!(json["schema_version"], newest_migration());
    let tables: Vec<&str> =
        json["tables"].as_array().unwrap().iter().map(|t| t["table"].as_str().unwrap()).collect();
    assert_eq!(tables, ["studies", "items", "outputs", "users", "labels"]);
    let (eva, _) = bench.login("eva").await;
    assert_eq!(bench.post("/api/status", Some(&eva), "").await.body, "null");
    let home = bench.get("/", Some(&eva)).await;
    assert!(!home.body.contains(r#"data-table="labels""#), "{}", home.body);
}

#[tokio::test]
async fn unknown_page_is_a_404_page() {
    let response = test_app()
        .await
        .oneshot(Request::get("/no-such-page").body(Body::empty()).unwrap())
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::NOT_FOUND);
    assert!(body_text(response).await.contains("page not found"));
}

/// Issue 21, 13: every page says in its `<title>` what it is (tabs and history of a day's
/// work are told apart); the labeling page names the study and the queue place, never a
/// system.
#[tokio::test]
async fn every_page_has_its_own_title() {
    let bench = crate::labeling::Bench::new().await;
    let (rhea, _) = bench.login("rhea").await;
    let (eva, _) = bench.login("eva").await;
    let study = bench.study;
    let cases: [(&str, Option<&str>, &str); 8] = [
        ("/login", None, "Sign in · Shopkeeper workbench"),
        ("/settings", Some(&eva), "Your settings · Shopkeeper workbench"),
        ("/", Some(&rhea), "Shopkeeper workbench"),
        ("/people", Some(&rhea), "People · Shopkeeper workbench"),
        ("/studies/new", Some(&rhea), "New study · Shopkeeper workbench"),
        (&format!("/studies/{study}"), Some(&rhea), "fixture · Shopkeeper workbench"),
        (
            &format!("/studies/{study}/results"),
            Some(&rhea),
            "Results · fixture · Shopkeeper workbench",
        ),
        (
            &format!("/studies/{study}/items/0"),
            Some(&eva),
            "Item 1 · fixture · Shopkeeper workbench",
        ),
    ];
    for (path, cookie, title) in cases {
        let page = bench.get(path, cookie).await;
        assert_eq!(page.status, http::StatusCode::OK, "{path}");
        let got = page.body.split("<title>").nth(1).and_then(|t| t.split("</title>").next());
        assert_eq!(got, Some(title), "{path}");
    }
}

/// Issue 21, 5: once an account exists `/setup` says so instead of offering a form that can
/// only fail.
#[tokio::test]
async fn setup_answers_already_set_up_once_an_account_exists() {
    let bench = crate::labeling::Bench::new().await;
    let page = bench.get("/setup", None).await;
    assert_eq!(page.status, StatusCode::OK);
    assert!(page.body.contains("id=\"already-set-up\""), "{}", page.body);
    assert!(!page.body.contains("id=\"setup-form\""));
    let fresh = test_app().await;
    let response =
        fresh.oneshot(Request::get("/setup").body(Body::empty()).unwrap()).await.unwrap();
    let body = body_text(response).await;
    assert!(body.contains("id=\"setup-form\"") && !body.contains("already-set-up"), "{body}");
}

/// A site as `scripts/build.sh` writes it: content-named assets, each with a `.gz` copy, and
/// `hash.txt` naming them.
fn hashed_site() -> (tempfile::TempDir, app::assets::Hashes) {
    let dir = tempfile::tempdir().expect("temp dir");
    let pkg = dir.path().join("pkg");
    std::fs::create_dir(&pkg).unwrap();
    let hashes = app::assets::Hashes {
        js: "0123456789abcdef".into(),
        wasm: "1123456789abcdef".into(),
        css: "2123456789abcdef".into(),
    };
    for (ext, hash) in [("js", &hashes.js), ("wasm", &hashes.wasm), ("css", &hashes.css)] {
        let plain = format!("{ext} body ").repeat(200);
        std::fs::write(pkg.join(format!("shopkeeper.{hash}.{ext}")), &plain).unwrap();
        // ServeDir sends the `.gz` copy as it is: its bytes need not be real gzip here.
        let gz = format!("gzip of {ext}");
        std::fs::write(pkg.join(format!("shopkeeper.{hash}.{ext}.gz")), gz).unwrap();
    }
    std::fs::write(pkg.join("notes.txt"), "not content-named").unwrap();
    let text = format!("js: {}\nwasm: {}\ncss: {}\n", hashes.js, hashes.wasm, hashes.css);
    std::fs::write(dir.path().join("hash.txt"), text).unwrap();
    (dir, hashes)
}

#[tokio::test]
async fn content_named_assets_are_compressed_and_cached_for_good_and_the_pages_name_them() {
    let (site, hashes) = hashed_site();
    let pool = server::db::connect("sqlite::memory:").await.expect("in-memory database");
    let options = leptos::config::LeptosOptions::builder()
        .output_name("shopkeeper")
        .site_root(site.path().display().to_string())
        .hash_files(true)
        .hash_file(site.path().join("hash.txt").display().to_string().into())
        .build();
    let app = server::web::app(app::state::AppState::new(options, pool));
    let get = |path: String| {
        Request::get(path).header("accept-encoding", "gzip, br").body(Body::empty()).unwrap()
    };

    let html = body_text(app.clone().oneshot(get("/".into())).await.unwrap()).await;
    for name in [
        format!("/pkg/shopkeeper.{}.js", hashes.js),
        format!("/pkg/shopkeeper.{}.wasm", hashes.wasm),
        format!("/pkg/shopkeeper.{}.css", hashes.css),
    ] {
        assert!(html.contains(&name), "the page does not name {name}: {html}");
    }

    let wasm = app.clone().oneshot(get(format!("/pkg/shopkeeper.{}.wasm", hashes.wasm))).await;
    let wasm = wasm.unwrap();
    assert_eq!(wasm.status(), StatusCode::OK);
    assert_eq!(wasm.headers()["content-encoding"], "gzip");
    assert_eq!(wasm.headers()["content-type"], "application/wasm");
    assert_eq!(wasm.headers()["cache-control"], app::assets::IMMUTABLE);

    let other = app.clone().oneshot(get("/pkg/notes.txt".into())).await.unwrap();
    assert_eq!(other.status(), StatusCode::OK);
    assert_eq!(other.headers()["cache-control"], app::assets::REVALIDATE);

    let missing = app.oneshot(get("/pkg/shopkeeper.3123456789abcdef.js".into())).await.unwrap();
    assert_eq!(missing.status(), StatusCode::NOT_FOUND);
    assert!(missing.headers().get("cache-control").is_none(), "a 404 must not be cached");
}
