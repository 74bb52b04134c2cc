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
    server::web::app(app::state::AppState { leptos_options: options, pool })
}

async fn body_text(response: axum::response::Response) -> String {
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX).await.expect("body");
    String::from_utf8(bytes.to_vec()).expect("utf-8 body")
}

#[tokio::test]
async fn home_page_renders_status_from_the_database() {
    let response =
        test_app().await.oneshot(Request::get("/").body(Body::empty()).unwrap()).await.unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    let html = body_text(response).await;
    assert!(html.contains("Workbench status"), "{html}");
    // The schema version is the first migration's timestamp.
    assert!(html.contains("20261214000001"), "{html}");
    assert!(html.contains(r#"data-table="labels""#), "{html}");
    assert!(html.contains("/pkg/shopkeeper.js"), "hydration script missing: {html}");
}

#[tokio::test]
async fn status_server_function_answers_json() {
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
    let json: serde_json::Value = serde_json::from_str(&body_text(response).await).unwrap();
    assert_eq!(json["schema_version"], 20261214000001_i64);
    let tables: Vec<&str> =
        json["tables"].as_array().unwrap().iter().map(|t| t["table"].as_str().unwrap()).collect();
    assert_eq!(tables, ["studies", "items", "outputs", "users", "labels"]);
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

/// The item screen renders the transcript, the database and every output,
/// and — blinding — neither the page nor the server function's payload
/// names a system.
#[tokio::test]
async fn item_screen_is_blind() {
    let Some(dir) = crate::original() else { return };
    let set =
        learn::evalset::doering2021::read(&dir.join("predictions-458.csv"), &dir.join("databases"))
            .unwrap();
    let pool = server::db::connect("sqlite::memory:").await.unwrap();
    let study = server::study::import(&pool, "blind", "doering2021", 3, &set).await.unwrap();
    let options = leptos::config::LeptosOptions::builder().output_name("shopkeeper").build();
    let app = server::web::app(app::state::AppState { leptos_options: options, pool });

    let page = app
        .clone()
        .oneshot(
            Request::get(format!("/studies/{}/items/5", study.study_id))
                .body(Body::empty())
                .unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(page.status(), StatusCode::OK);
    let html = body_text(page).await;
    for needle in ["Output 1", "Output 2", "Output 3", "(no information)", "interaction so far"] {
        assert!(html.contains(needle), "{needle} missing from the item page");
    }
    let payload = app
        .oneshot(
            Request::post("/api/item")
                .header("content-type", "application/x-www-form-urlencoded")
                .body(Body::from(format!("study={}&position=5", study.study_id)))
                .unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(payload.status(), StatusCode::OK);
    let json = body_text(payload).await;
    for text in [&html, &json] {
        let lower = text.to_lowercase();
        for system in ["proposed", "baseline", "coreqa", "baseline1"] {
            assert!(!lower.contains(system), "system name {system:?} reached the browser");
        }
    }

    let missing = server::web::app(app::state::AppState {
        leptos_options: leptos::config::LeptosOptions::builder().output_name("shopkeeper").build(),
        pool: server::db::connect("sqlite::memory:").await.unwrap(),
    })
    .oneshot(Request::get("/studies/1/items/999").body(Body::empty()).unwrap())
    .await
    .unwrap();
    assert_eq!(missing.status(), StatusCode::NOT_FOUND);
}
