//! The cross-validation folds of §5.2, the authors' rotation: with n databases (11 in the
//! paper) fold i trains on databases i … i+n−3, validates on i+n−2 and tests on i+n−1, all
//! mod n — for n = 11, train i … i+8, validate i+9, test i+10.

use serde::{Deserialize, Serialize};

/// Why a fold cannot be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FoldError {
    #[error("fold {fold} is outside 0–{} (the data has {databases} databases)", databases.saturating_sub(1))]
    OutOfRange { fold: usize, databases: usize },
    #[error("cross-validation needs at least 3 databases, the data has {0}")]
    TooFewDatabases(usize),
}

/// Which databases (positions in the dataset's order) a fold uses for what.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fold {
    pub index: usize,
    pub train: Vec<usize>,
    pub validation: usize,
    pub test: usize,
}

impl Fold {
    /// Fold `index` of `databases` databases.
    pub fn new(index: usize, databases: usize) -> Result<Fold, FoldError> {
        if databases < 3 {
            return Err(FoldError::TooFewDatabases(databases));
        }
        if index >= databases {
            return Err(FoldError::OutOfRange { fold: index, databases });
        }
        let at = |k: usize| (index + k) % databases;
        Ok(Fold {
            index,
            train: (0..databases - 2).map(at).collect(),
            validation: at(databases - 2),
            test: at(databases - 1),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_authors_rotation() {
        let f = Fold::new(0, 11).unwrap();
        assert_eq!((f.train, f.validation, f.test), ((0..9).collect(), 9, 10));
        let f = Fold::new(5, 11).unwrap();
        assert_eq!((f.train, f.validation, f.test), (vec![5, 6, 7, 8, 9, 10, 0, 1, 2], 3, 4));
        // Every database is tested exactly once over the folds.
        let mut tested: Vec<usize> = (0..11).map(|k| Fold::new(k, 11).unwrap().test).collect();
        tested.sort_unstable();
        assert_eq!(tested, (0..11).collect::<Vec<_>>());
    }

    #[test]
    fn bad_folds_are_named() {
        assert_eq!(
            Fold::new(11, 11).unwrap_err().to_string(),
            "fold 11 is outside 0–10 (the data has 11 databases)"
        );
        assert!(matches!(Fold::new(0, 2), Err(FoldError::TooFewDatabases(2))));
    }
}
