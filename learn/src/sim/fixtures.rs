//! The project's own product databases and utterance resources (`fixtures/`),
//! compiled into the crate so `shopkeeper simulate` needs no files beside it.
//! The same files are read from disk by `--databases` / `--utterances`.

use std::path::Path;

use crate::shop::Database;
use crate::sim::SimError;
use crate::sim::utterances::{self, Dialect, UtteranceBank};

/// Where the embedded files live in the repository (used in messages).
pub const DATABASES_DIR: &str = "fixtures/databases";
pub const UTTERANCES_DIR: &str = "fixtures/utterances";

/// The 11 databases of 3 cameras: (file name, CSV text).
pub const DATABASES: [(&str, &str); 11] = [
    ("database-00.csv", include_str!("../../../fixtures/databases/database-00.csv")),
    ("database-01.csv", include_str!("../../../fixtures/databases/database-01.csv")),
    ("database-02.csv", include_str!("../../../fixtures/databases/database-02.csv")),
    ("database-03.csv", include_str!("../../../fixtures/databases/database-03.csv")),
    ("database-04.csv", include_str!("../../../fixtures/databases/database-04.csv")),
    ("database-05.csv", include_str!("../../../fixtures/databases/database-05.csv")),
    ("database-06.csv", include_str!("../../../fixtures/databases/database-06.csv")),
    ("database-07.csv", include_str!("../../../fixtures/databases/database-07.csv")),
    ("database-08.csv", include_str!("../../../fixtures/databases/database-08.csv")),
    ("database-09.csv", include_str!("../../../fixtures/databases/database-09.csv")),
    ("database-10.csv", include_str!("../../../fixtures/databases/database-10.csv")),
];

const CUSTOMER: &str = include_str!("../../../fixtures/utterances/customer_utterances.csv");
const SHOPKEEPER: &str = include_str!("../../../fixtures/utterances/shopkeeper_utterances.csv");

/// The project's 11 product databases, in shop order.
pub fn databases() -> Result<Vec<Database>, SimError> {
    DATABASES
        .iter()
        .map(|(name, text)| {
            Database::from_csv_str(text, &Path::new(DATABASES_DIR).join(name))
                .map_err(SimError::from)
        })
        .collect()
}

/// The project's customer utterances and 24 workers' shopkeeper templates.
pub fn utterances() -> Result<UtteranceBank, SimError> {
    let dir = Path::new(UTTERANCES_DIR);
    let bank = UtteranceBank::from_csv(
        CUSTOMER,
        &dir.join(utterances::CUSTOMER_FILE),
        SHOPKEEPER,
        &dir.join(utterances::SHOPKEEPER_FILE),
        Dialect::Ours,
    )?;
    Ok(bank)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shop::{Attribute, Cell};

    #[test]
    fn embedded_databases_hold_33_distinct_cameras_with_some_gaps() {
        let dbs = databases().unwrap();
        assert_eq!(dbs.len(), 11);
        let mut names: Vec<&str> = dbs
            .iter()
            .flat_map(|db| {
                (0..3).map(move |c| db.value(Cell { camera: c, attribute: Attribute::CameraName }))
            })
            .map(|n| n.expect("every camera has a name"))
            .collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 33, "cameras must differ between databases");
        let empty: usize =
            dbs.iter().flat_map(|db| db.has_matrix()).flatten().filter(|h| *h == 0.0).count();
        assert!((30..=90).contains(&empty), "{empty} empty cells");
    }

    #[test]
    fn embedded_utterances_have_24_workers() {
        let bank = utterances().unwrap();
        assert_eq!(bank.workers().len(), 24);
    }
}
