//! What the tree cut's clusters are used for (§4.2.4): each cluster's typical utterance (the
//! medoid) and whether the cluster is junk (too spread out to stand for one utterance; the
//! learner gives its turns loss weight 0).

use std::collections::HashMap;

use rayon::prelude::*;

use super::distances::UtteranceDistances;

/// One speech cluster.
#[derive(Clone, Debug, PartialEq)]
pub struct ClusterSummary {
    /// The tree-cut label; 0 holds the utterances the tree cut left unassigned.
    pub id: usize,
    pub size: usize,
    /// Index of the medoid utterance: least average distance to the other members, the first
    /// such utterance on a tie (the authors' `TypicaSpeechFinder`).
    pub medoid: usize,
    /// Σ_{i<j} d(i, j) / (m(m − 1)) over the m members, 0 for one member: the intra-cluster
    /// average as R's `clv::cls.scatt.diss.mx` reports it (half the mean pairwise distance),
    /// which is the number the authors' junk threshold applies to.
    pub intra_average: f64,
    /// Whether `intra_average` exceeds the junk threshold.
    pub junk: bool,
}

/// Summaries of the clusters in `labels` (one label per utterance of `distances`), ordered by id.
///
/// Work is O(Σ_c u_c²) distance look-ups, u_c being the number of distinct vectors in cluster
/// c: duplicates are counted with their multiplicity instead of one by one.
pub fn summarize(
    labels: &[usize],
    distances: &UtteranceDistances,
    junk_threshold: f64,
) -> Vec<ClusterSummary> {
    let mut members: HashMap<usize, Vec<usize>> = HashMap::new();
    for (i, &label) in labels.iter().enumerate() {
        members.entry(label).or_default().push(i);
    }
    let mut ids: Vec<usize> = members.keys().copied().collect();
    ids.sort_unstable();
    ids.par_iter()
        .map(|&id| {
            let utterances = &members[&id];
            // Distinct vectors of the cluster with their multiplicity and first utterance.
            let mut groups: Vec<(u32, usize, usize)> = Vec::new();
            let mut group_of: HashMap<u32, usize> = HashMap::new();
            for &i in utterances {
                let v = distances.of_utterance()[i];
                let g = *group_of.entry(v).or_insert_with(|| {
                    groups.push((v, 0, i));
                    groups.len() - 1
                });
                groups[g].1 += 1;
            }
            let row_sums: Vec<f64> = groups
                .iter()
                .map(|&(a, _, _)| {
                    groups
                        .iter()
                        .map(|&(b, count, _)| {
                            count as f64 * distances.between_distinct(a as usize, b as usize)
                        })
                        .sum()
                })
                .collect();
            let mut medoid = (usize::MAX, f64::INFINITY);
            for (&(_, _, first), &sum) in groups.iter().zip(&row_sums) {
                if sum < medoid.1 {
                    medoid = (first, sum);
                }
            }
            let m = utterances.len();
            let pair_sum: f64 = groups
                .iter()
                .zip(&row_sums)
                .map(|(&(_, count, _), &s)| count as f64 * s)
                .sum::<f64>()
                / 2.0;
            let intra_average = if m < 2 { 0.0 } else { pair_sum / (m * (m - 1)) as f64 };
            ClusterSummary {
                id,
                size: m,
                medoid: medoid.0,
                intra_average,
                junk: intra_average > junk_threshold,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::distances::UtteranceDistances;
    use super::super::vectors::{VectorConfig, vectorize};
    use super::*;

    #[test]
    fn medoid_and_intra_average() {
        // The authors' cluster of 2,108 "good afternoon" utterances in small: 4 × A, 1 × B.
        let utterances = [
            "good afternoon",
            "good afternoon",
            "good afternoon how are you",
            "good afternoon",
            "good afternoon",
            "hello",
        ];
        let config = VectorConfig { min_count: 1, ..VectorConfig::default() };
        let v = vectorize(&utterances, &config);
        let d = UtteranceDistances::compute(&v, &|_| {}).unwrap();
        let labels = [1, 1, 1, 1, 1, 2];
        let summary = summarize(&labels, &d, 0.5);
        assert_eq!(summary.len(), 2);
        let a_b = {
            let (a, b) = (v.of_utterance()[0] as usize, v.of_utterance()[2] as usize);
            d.between_distinct(a, b)
        };
        // Four A–B pairs among 5 members: Σ_{i<j} = 4·d(A, B), divided by 5·4.
        assert!((summary[0].intra_average - 4.0 * a_b / 20.0).abs() < 1e-9);
        assert_eq!(summary[0].medoid, 0);
        assert_eq!(summary[0].size, 5);
        assert!(summary[0].junk == (4.0 * a_b / 20.0 > 0.5));
        assert_eq!(
            summary[1],
            ClusterSummary { id: 2, size: 1, medoid: 5, intra_average: 0.0, junk: false }
        );
    }
}
