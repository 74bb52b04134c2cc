//! Importing evaluation studies into the workbench database: the authors'
//! 458-turn set, and rollback when an import fails half-way.

use learn::evalset::{EvalSet, doering2021};

use crate::original;

async fn count(pool: &app::store::Db, table: &str) -> i64 {
    crate::on_db!(pool, |p| sqlx::query_scalar::<_, i64>(&format!("SELECT COUNT(*) FROM {table}"))
        .fetch_one(p)
        .await)
    .unwrap()
}

#[tokio::test]
async fn imports_the_authors_evaluation_set() {
    let Some(dir) = original() else { return };
    let set = doering2021::read(&dir.join("predictions-458.csv"), &dir.join("databases")).unwrap();
    assert_eq!(set.items.len(), 458);
    assert_eq!(set.databases.len(), 11);
    let interactions: std::collections::BTreeSet<_> =
        set.items.iter().map(|i| i.interaction_id.as_str()).collect();
    assert_eq!(interactions.len(), 33, "first 3 interactions of each of 11 test databases");
    // 196 information-providing turns plus 26 NOT SURE (paper: 223 judged per system).
    let provides = set
        .items
        .iter()
        .filter(|i| i.subset == learn::evalset::Subset::ProvidesInformation)
        .count();
    assert_eq!(provides, 222);

    let pool = crate::fresh_db().await;
    let imported = server::study::import(&pool, "paper-458", "doering2021", 7, &set).await.unwrap();
    assert_eq!((imported.items, imported.outputs), (458, 3 * 458));
    assert_eq!(imported.systems, ["proposed", "baseline", "coreqa"]);
    assert_eq!(count(&pool, "items").await, 458);

    let again = server::study::import(&pool, "paper-458", "doering2021", 7, &set).await;
    assert!(again.unwrap_err().to_string().contains("already exists"));
}

#[tokio::test]
async fn a_failed_import_writes_nothing() {
    let Some(dir) = original() else { return };
    let mut set: EvalSet =
        doering2021::read(&dir.join("predictions-458.csv"), &dir.join("databases")).unwrap();
    // The last item refers to a database the set does not hold: the import
    // fails after writing hundreds of rows, and must roll all of them back.
    set.items.last_mut().unwrap().database_id = "no-such-database".into();
    let pool = crate::fresh_db().await;
    let err = server::study::import(&pool, "broken", "doering2021", 7, &set).await.unwrap_err();
    assert!(err.to_string().contains("no-such-database"), "{err}");
    for table in ["studies", "items", "outputs"] {
        assert_eq!(count(&pool, table).await, 0, "{table} not rolled back");
    }
}

/// Runs `shopkeeper import ARGS…` against `database`; its error as `main` prints it.
fn import_cli(args: &[&str], database: &str) -> Result<(), String> {
    use clap::Parser;
    let argv =
        ["shopkeeper", "import", "--database", database].into_iter().chain(args.iter().copied());
    let cli = server::cli::Cli::try_parse_from(argv).map_err(|e| e.to_string())?;
    let server::cli::Command::Import(args) = cli.command else { panic!("not import") };
    server::cli::import::run(args).map_err(|e| format!("{e:#}"))
}

/// An evaluation-set JSON (`study.json` of `shopkeeper reproduce`, the upload form's format)
/// imports with its overlap share; a broken one names the file and line and writes nothing.
#[test]
fn evaluation_set_json_imports_and_bad_json_writes_nothing() {
    let folder = tempfile::tempdir().unwrap();
    let database = format!("sqlite://{}", folder.path().join("w.db").display());
    let study = crate::root().join("fixtures/studies/e2e.json");
    import_cli(
        &["--study", "json", "--predictions", study.to_str().unwrap(), "--overlap", "0.5"],
        &database,
    )
    .unwrap();
    let broken = folder.path().join("broken.json");
    std::fs::write(&broken, "{\n  \"items\": [\n    {]\n}").unwrap();
    let error =
        import_cli(&["--study", "broken", "--predictions", broken.to_str().unwrap()], &database)
            .unwrap_err();
    assert!(error.contains("broken.json:3: not an evaluation set"), "{error}");
    assert!(!error.contains('\n'), "one line: {error}");
    let bad_share = import_cli(
        &["--study", "x", "--predictions", study.to_str().unwrap(), "--overlap", "2"],
        &database,
    )
    .unwrap_err();
    assert!(bad_share.contains("overlap fraction 2 is not between 0 and 1"), "{bad_share}");
    tokio::runtime::Runtime::new().unwrap().block_on(async {
        let pool = server::db::connect(&database).await.unwrap();
        let studies: Vec<(String, i64)> = crate::on_db!(&pool, |p| sqlx::query_as(
            "SELECT s.name, (SELECT COUNT(*) FROM items i WHERE i.study_id = s.id AND i.overlap = 1) FROM studies s",
        )
        .fetch_all(p).await)
        .unwrap();
        assert_eq!(studies, [("json".to_owned(), 6)], "12 items × 0.5; nothing else written");
    });
}
