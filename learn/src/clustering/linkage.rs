//! Average-linkage agglomeration with kodama (Müllner's nearest-neighbour chain, O(n²) time, no
//! memory beyond the matrix it overwrites) and the tree in R's `hclust` representation, which is
//! what the tree-cut port reads: the order of merges and of the two sides of each merge matter.

use super::distances::condensed_len;
use super::error::ClusteringError;

/// A binary tree over `observations` objects as R's `hclust` stores it.
///
/// `merge[k]` is the k-th agglomeration (k = 0 is R's row 1): a negative entry −i is the
/// singleton observation i (1-based), a positive entry j the cluster formed at R's row j.
/// Within a row R puts a singleton before a cluster, the lower observation first when both are
/// singletons and the earlier cluster first when both are clusters. `height[k]` is the merge
/// height, non-decreasing for average linkage.
#[derive(Clone, Debug, PartialEq)]
pub struct Hclust {
    merge: Vec<[i64; 2]>,
    height: Vec<f64>,
}

impl Hclust {
    /// A tree from R's `merge` rows and `height`s, checked to be a binary tree over
    /// `merge.len() + 1` observations in which every row refers only to earlier rows.
    pub fn new(merge: Vec<[i64; 2]>, height: Vec<f64>) -> Result<Self, ClusteringError> {
        let malformed =
            |merge: usize, reason: String| ClusteringError::MalformedTree { merge, reason };
        if merge.len() != height.len() {
            return Err(malformed(
                0,
                format!("{} merges but {} heights", merge.len(), height.len()),
            ));
        }
        let n = merge.len() + 1;
        let mut object_used = vec![false; n];
        let mut step_used = vec![false; merge.len()];
        for (k, (row, h)) in merge.iter().zip(&height).enumerate() {
            if !h.is_finite() {
                return Err(malformed(k + 1, format!("height {h} is not finite")));
            }
            for &entry in row {
                let used = if entry < 0 && entry.unsigned_abs() as usize <= n {
                    &mut object_used[entry.unsigned_abs() as usize - 1]
                } else if entry > 0 && (entry as usize) <= k {
                    &mut step_used[entry as usize - 1]
                } else {
                    return Err(malformed(k + 1, format!("entry {entry} names no earlier node")));
                };
                if std::mem::replace(used, true) {
                    return Err(malformed(k + 1, format!("entry {entry} was merged before")));
                }
            }
        }
        Ok(Hclust { merge, height })
    }

    /// Number of observations (leaves).
    pub fn observations(&self) -> usize {
        self.merge.len() + 1
    }

    /// R's merge matrix rows.
    pub fn merge(&self) -> &[[i64; 2]] {
        &self.merge
    }

    /// Merge heights.
    pub fn height(&self) -> &[f64] {
        &self.height
    }
}

/// Average-linkage (UPGMA) clustering of a condensed matrix over `observations` objects; the
/// matrix is overwritten. Needs at least two observations.
///
/// kodama sorts its steps by height (stably) and names the two sides of each step with the lower
/// label first, labels below `observations` being singletons and `observations + k` the cluster
/// of step k; that maps one-to-one onto R's convention above, so on a tree without tied heights
/// the result equals R's `hclust(d, "average")` merge for merge. With ties the two may order or
/// even pair tied merges differently (kodama's chain meets them in another order than R's scan).
pub fn average_linkage<T: kodama::Float + Into<f64>>(
    condensed: &mut [T],
    observations: usize,
) -> Result<Hclust, ClusteringError> {
    let expected = condensed_len(observations);
    if observations < 2 || condensed.len() != expected {
        return Err(ClusteringError::MatrixSize { observations, expected, found: condensed.len() });
    }
    if let Some((index, &value)) = condensed
        .iter()
        .enumerate()
        .find(|(_, v)| !((**v).into() >= 0.0 && (**v).into().is_finite()))
    {
        return Err(ClusteringError::BadDissimilarity { index, value: value.into() });
    }
    let dendrogram = kodama::linkage(condensed, observations, kodama::Method::Average);
    let n = observations as i64;
    let r_entry = |label: usize| {
        let label = label as i64;
        if label < n { -(label + 1) } else { label - n + 1 }
    };
    let (merge, height) = dendrogram
        .steps()
        .iter()
        .map(|s| ([r_entry(s.cluster1), r_entry(s.cluster2)], s.dissimilarity.into()))
        .unzip();
    Hclust::new(merge, height)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_r_on_a_small_tree() {
        // R: h <- hclust(dist(c(0, 1, 3, 7, 8.5)), "average"); h$merge; h$height
        //      [,1] [,2]
        // [1,]   -1   -2
        // [2,]   -4   -5
        // [3,]   -3    1
        // [4,]    2    3      heights 1.0 1.5 2.5 6.416666666666667
        let x = [0.0f64, 1.0, 3.0, 7.0, 8.5];
        let mut d = Vec::new();
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                d.push((x[i] - x[j]).abs());
            }
        }
        let tree = average_linkage(&mut d, 5).unwrap();
        assert_eq!(tree.merge(), &[[-1, -2], [-4, -5], [-3, 1], [2, 3]]);
        let expected = [1.0, 1.5, 2.5, (7.0 + 8.5 + 6.0 + 7.5 + 4.0 + 5.5) / 6.0];
        for (h, e) in tree.height().iter().zip(expected) {
            assert!((h - e).abs() < 1e-12, "{h} vs {e}");
        }
    }

    #[test]
    fn rejects_bad_input() {
        assert!(matches!(
            average_linkage(&mut [0.0f32; 0], 1),
            Err(ClusteringError::MatrixSize { .. })
        ));
        assert!(matches!(
            average_linkage(&mut [1.0f32; 2], 3),
            Err(ClusteringError::MatrixSize { .. })
        ));
        assert!(matches!(
            average_linkage(&mut [1.0f32, f32::NAN, 2.0], 3),
            Err(ClusteringError::BadDissimilarity { index: 1, .. })
        ));
        assert!(Hclust::new(vec![[-1, -1]], vec![1.0]).is_err());
        assert!(Hclust::new(vec![[-1, 1]], vec![1.0]).is_err());
        assert!(Hclust::new(vec![[-1, -3]], vec![1.0]).is_err());
        assert!(Hclust::new(vec![[-1, -2], [1, -3]], vec![1.0]).is_err());
        assert!(Hclust::new(vec![[-1, -2], [1, -3]], vec![1.0, 2.0]).is_ok());
    }
}
