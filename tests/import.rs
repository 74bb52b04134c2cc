//! Importing evaluation studies into the workbench database: the authors'
//! 458-turn set, and rollback when an import fails half-way.

use learn::evalset::{EvalSet, doering2021};

use crate::original;

async fn count(pool: &sqlx::SqlitePool, table: &str) -> i64 {
    sqlx::query_scalar::<_, i64>(&format!("SELECT COUNT(*) FROM {table}"))
        .fetch_one(pool)
        .await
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

    let pool = server::db::connect("sqlite::memory:").await.unwrap();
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
    let pool = server::db::connect("sqlite::memory:").await.unwrap();
    let err = server::study::import(&pool, "broken", "doering2021", 7, &set).await.unwrap_err();
    assert!(err.to_string().contains("no-such-database"), "{err}");
    for table in ["studies", "items", "outputs"] {
        assert_eq!(count(&pool, table).await, 0, "{table} not rolled back");
    }
}
