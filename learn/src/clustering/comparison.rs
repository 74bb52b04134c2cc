//! The adjusted Rand index (Hubert & Arabie 1985), to compare our speech clusters with the
//! authors'. Written here because the crates that have it pull in whole ML frameworks; computed
//! like scikit-learn's `adjusted_rand_score` (pair confusion matrix, exact integers).

use std::collections::HashMap;
use std::hash::Hash;

use super::error::ClusteringError;

/// The adjusted Rand index of two labelings of the same objects: 1 for identical partitions,
/// about 0 for independent ones. Like scikit-learn, 1.0 when no pair is split differently.
pub fn adjusted_rand_index<A: Eq + Hash, B: Eq + Hash>(
    a: &[A],
    b: &[B],
) -> Result<f64, ClusteringError> {
    if a.len() != b.len() {
        return Err(ClusteringError::Parameter {
            name: "labels",
            reason: format!("{} labels against {}", a.len(), b.len()),
        });
    }
    let mut cells: HashMap<(&A, &B), i128> = HashMap::new();
    let mut rows: HashMap<&A, i128> = HashMap::new();
    let mut cols: HashMap<&B, i128> = HashMap::new();
    for (x, y) in a.iter().zip(b) {
        *cells.entry((x, y)).or_default() += 1;
        *rows.entry(x).or_default() += 1;
        *cols.entry(y).or_default() += 1;
    }
    let n = a.len() as i128;
    let squares = |counts: &mut dyn Iterator<Item = &i128>| counts.map(|c| c * c).sum::<i128>();
    let sum_cells = squares(&mut cells.values());
    let sum_rows = squares(&mut rows.values());
    let sum_cols = squares(&mut cols.values());
    // Ordered pairs: together in both, only in a, only in b, in neither.
    let both = sum_cells - n;
    let only_a = sum_rows - sum_cells;
    let only_b = sum_cols - sum_cells;
    let neither = n * n - only_a - only_b - sum_cells;
    if only_a == 0 && only_b == 0 {
        return Ok(1.0);
    }
    let numerator = 2.0 * ((both * neither) as f64 - (only_a * only_b) as f64);
    let denominator =
        ((both + only_b) * (only_b + neither) + (both + only_a) * (only_a + neither)) as f64;
    Ok(numerator / denominator)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(a: &[u32], b: &[u32], expected: f64) {
        let got = adjusted_rand_index(a, b).unwrap();
        assert!((got - expected).abs() < 1e-12, "{got} vs {expected}");
    }

    #[test]
    fn agrees_with_scikit_learn() {
        // from sklearn.metrics import adjusted_rand_score  (scikit-learn 1.9.1)
        // adjusted_rand_score(a, b) for each pair below.
        check(&[0, 0, 1, 1], &[0, 0, 1, 1], 1.0);
        check(&[0, 0, 1, 1], &[1, 1, 0, 0], 1.0);
        check(&[0, 0, 1, 2], &[0, 0, 1, 1], 0.5714285714285714);
        check(&[0, 0, 0, 0], &[0, 1, 2, 3], 0.0);
        check(&[0, 1, 2, 3], &[0, 1, 2, 3], 1.0);
        check(&[0, 0, 0, 0], &[0, 0, 0, 0], 1.0);
        check(&[0, 0, 1, 1, 2, 2], &[0, 0, 2, 2, 1, 1], 1.0);
        check(
            &[0, 0, 0, 1, 1, 1, 2, 2, 2, 2],
            &[0, 0, 1, 1, 1, 2, 2, 2, 0, 0],
            0.09090909090909091,
        );
        check(
            &[1, 1, 1, 2, 2, 3, 3, 3, 3, 4, 4, 4, 5],
            &[1, 1, 2, 2, 2, 3, 3, 3, 1, 4, 4, 5, 5],
            0.4098360655737705,
        );
        check(&[0, 1], &[0, 0], 0.0);
        check(&[5], &[7], 1.0);
        check(&[], &[], 1.0);
        assert!(adjusted_rand_index(&[1, 2], &[1]).is_err());
    }
}
