//! Accounts as a researcher manages them (issue 21, 5): deactivating ends an account's
//! sessions and sign-ins but keeps its labels; a new password ends its other sessions; a
//! create answers who was made.

use http::StatusCode;

use crate::labeling::{Bench, save_form};

async fn user_id(bench: &Bench, name: &str) -> i64 {
    crate::on_db!(&bench.pool, |p| sqlx::query_scalar("SELECT id FROM users WHERE name = $1")
        .bind(name)
        .fetch_one(p)
        .await)
    .unwrap()
}

#[tokio::test]
async fn a_deactivated_account_is_signed_out_and_kept_out_with_its_labels_kept() {
    let bench = Bench::new().await;
    let (rhea, rhea_csrf) = bench.login("rhea").await;
    let (eva, eva_csrf) = bench.login("eva").await;
    let form = save_form(&eva_csrf, bench.study, 0, 1, "before-deactivation", 1, "correct");
    assert_eq!(bench.post("/api/save_label", Some(&eva), &form).await.status, StatusCode::OK);
    let id = user_id(&bench, "eva").await;

    let off = format!("csrf={rhea_csrf}&user={id}&active=false");
    let answer = bench.post("/api/set_account_active", Some(&rhea), &off).await;
    assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
    // The session in use is gone at once, and a sign-in with the right password says why.
    assert_eq!(bench.post("/api/me", Some(&eva), "").await.body, "null");
    let form = save_form(&eva_csrf, bench.study, 0, 2, "after-deactivation", 1, "correct");
    assert_eq!(
        bench.post("/api/save_label", Some(&eva), &form).await.status,
        StatusCode::UNAUTHORIZED
    );
    let login = bench.post("/api/login", None, "name=eva&password=password-1").await;
    assert!(login.body.contains("this account is deactivated"), "{}", login.body);
    let wrong = bench.post("/api/login", None, "name=eva&password=wrong-password").await;
    assert!(wrong.body.contains("unknown name or wrong password"), "{}", wrong.body);
    // The labels stay, in the results and on the People page.
    let labels: i64 = crate::on_db!(&bench.pool, |p| {
        sqlx::query_scalar(
        "SELECT COUNT(*) FROM labels l JOIN users u ON u.id = l.evaluator_id WHERE u.name = 'eva'",
    )
    .fetch_one(p).await
    })
    .unwrap();
    assert_eq!(labels, 1);
    let people = bench.post("/api/people", Some(&rhea), "").await;
    let people: serde_json::Value = serde_json::from_str(&people.body).unwrap();
    let row = people.as_array().unwrap().iter().find(|p| p["name"] == "eva").unwrap().clone();
    assert_eq!((row["active"].as_bool(), row["labels"].as_i64()), (Some(false), Some(1)));

    let me = user_id(&bench, "rhea").await;
    let own = bench
        .post(
            "/api/set_account_active",
            Some(&rhea),
            &format!("csrf={rhea_csrf}&user={me}&active=false"),
        )
        .await;
    assert_eq!(own.status, StatusCode::BAD_REQUEST);
    assert!(own.body.contains("your own account"), "{}", own.body);

    let on = format!("csrf={rhea_csrf}&user={id}&active=true");
    assert_eq!(
        bench.post("/api/set_account_active", Some(&rhea), &on).await.status,
        StatusCode::OK
    );
    bench.login("eva").await;
}

#[tokio::test]
async fn a_new_password_ends_the_other_sessions_and_the_old_password() {
    let bench = Bench::new().await;
    let (rhea, rhea_csrf) = bench.login("rhea").await;
    let (eva, _) = bench.login("eva").await;
    let id = user_id(&bench, "eva").await;
    let short = format!("csrf={rhea_csrf}&user={id}&password=short");
    let refused = bench.post("/api/reset_password", Some(&rhea), &short).await;
    assert_eq!(refused.status, StatusCode::BAD_REQUEST);
    assert!(refused.body.contains("at least 8 characters"), "{}", refused.body);

    let reset = format!("csrf={rhea_csrf}&user={id}&password=a-new-password-2");
    let answer = bench.post("/api/reset_password", Some(&rhea), &reset).await;
    assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
    assert!(answer.body.contains("New password set for eva"), "{}", answer.body);
    assert_eq!(bench.post("/api/me", Some(&eva), "").await.body, "null", "signed out");
    let old = bench.post("/api/login", None, "name=eva&password=password-1").await;
    assert!(old.body.contains("unknown name or wrong password"), "{}", old.body);
    let new = bench.post("/api/login", None, "name=eva&password=a-new-password-2").await;
    assert!(new.cookie.is_some(), "{}", new.body);

    // A researcher's own reset keeps the session they are using.
    let me = user_id(&bench, "rhea").await;
    let own = format!("csrf={rhea_csrf}&user={me}&password=rhea-new-password");
    assert_eq!(bench.post("/api/reset_password", Some(&rhea), &own).await.status, StatusCode::OK);
    assert_ne!(bench.post("/api/me", Some(&rhea), "").await.body, "null");
    let (sam, sam_csrf) = bench.login("sam").await;
    let by_evaluator = format!("csrf={sam_csrf}&user={id}&password=taken-over-1");
    assert_eq!(
        bench.post("/api/reset_password", Some(&sam), &by_evaluator).await.status,
        StatusCode::FORBIDDEN
    );
}

#[tokio::test]
async fn creating_an_account_answers_who_was_made() {
    let bench = Bench::new().await;
    let (rhea, csrf) = bench.login("rhea").await;
    let form = format!("csrf={csrf}&name=+nora+&password=password-9&role=evaluator");
    let answer = bench.post("/api/create_account", Some(&rhea), &form).await;
    assert_eq!(answer.status, StatusCode::OK, "{}", answer.body);
    assert!(answer.body.contains("Created evaluator nora."), "{}", answer.body);
}

/// `shopkeeper user deactivate / reactivate` do what the People page does, by name; an
/// unknown name is one line that names it.
#[test]
fn the_command_line_deactivates_and_reactivates_by_name() {
    use clap::Parser;
    use server::cli::{Cli, Command};
    let folder = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", folder.path().join("people.db").display());
    let run = |args: &[&str]| {
        let database = ["--database", url.as_str()];
        let argv = ["shopkeeper", "user"].iter().chain(args).chain(database.iter());
        let Command::User(args) = Cli::try_parse_from(argv).unwrap().command else { panic!() };
        server::cli::user::run(args).map_err(|e| format!("{e:#}"))
    };
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let pool = runtime.block_on(server::db::connect(&url)).unwrap();
    runtime.block_on(async {
        let mut tx = pool.begin().await.unwrap();
        app::auth::ssr::insert_user(&mut tx, "eva", app::auth::Role::Evaluator, "password-1")
            .await
            .unwrap();
        tx.commit().await.unwrap();
    });
    let active = || {
        runtime
            .block_on(async {
                crate::on_db!(&pool, |p| sqlx::query_scalar::<_, bool>(
                    "SELECT deactivated_at IS NULL FROM users WHERE name = 'eva'",
                )
                .fetch_one(p)
                .await)
            })
            .unwrap()
    };
    run(&["deactivate", "--name", "eva"]).unwrap();
    assert!(!active());
    run(&["reactivate", "--name", "eva"]).unwrap();
    assert!(active());
    let unknown = run(&["deactivate", "--name", "nobody"]).unwrap_err();
    assert_eq!(unknown, "--name \"nobody\": no account with that name");
}
