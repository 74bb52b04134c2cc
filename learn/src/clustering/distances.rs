//! Condensed dissimilarity matrices (the upper triangle, n(n−1)/2 values, as kodama and R's
//! `dist` store them) and the parallel computation of utterance distances from sparse vectors.

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use super::error::ClusteringError;
use super::vectors::UtteranceVectors;

/// Read access to the dissimilarities between `observations()` objects, 0 on the diagonal.
pub trait Dissimilarity: Sync {
    fn observations(&self) -> usize;
    fn distance(&self, i: usize, j: usize) -> f64;
}

/// The position of pair (i, j), i < j, in a condensed matrix over `n` observations.
#[inline]
pub fn condensed_index(n: usize, i: usize, j: usize) -> usize {
    debug_assert!(i < j && j < n);
    i * (2 * n - i - 1) / 2 + (j - i - 1)
}

/// Number of values of a condensed matrix over `n` observations.
pub fn condensed_len(n: usize) -> usize {
    n * n.saturating_sub(1) / 2
}

/// A condensed dissimilarity matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Condensed<T> {
    observations: usize,
    values: Vec<T>,
}

impl<T: Copy + Into<f64>> Condensed<T> {
    /// Wraps `values` (row-major upper triangle), checking the length and that every value is a
    /// finite non-negative number.
    pub fn new(observations: usize, values: Vec<T>) -> Result<Self, ClusteringError> {
        let expected = condensed_len(observations);
        if values.len() != expected {
            return Err(ClusteringError::MatrixSize {
                observations,
                expected,
                found: values.len(),
            });
        }
        if let Some((index, value)) = values
            .iter()
            .map(|&v| v.into())
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && *v >= 0.0))
        {
            return Err(ClusteringError::BadDissimilarity { index, value });
        }
        Ok(Condensed { observations, values })
    }

    /// The value for pair (i, j) in either order; 0 when i == j.
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        match i.cmp(&j) {
            std::cmp::Ordering::Equal => 0.0,
            std::cmp::Ordering::Less => {
                self.values[condensed_index(self.observations, i, j)].into()
            }
            std::cmp::Ordering::Greater => {
                self.values[condensed_index(self.observations, j, i)].into()
            }
        }
    }

    pub fn observations(&self) -> usize {
        self.observations
    }

    pub fn values(&self) -> &[T] {
        &self.values
    }

    /// The values, e.g. for kodama, which overwrites them.
    pub fn into_values(self) -> Vec<T> {
        self.values
    }
}

impl<T: Copy + Into<f64> + Sync + Send> Dissimilarity for Condensed<T> {
    fn observations(&self) -> usize {
        self.observations
    }
    fn distance(&self, i: usize, j: usize) -> f64 {
        self.get(i, j)
    }
}

/// Distances between utterances, stored once per pair of distinct vectors.
#[derive(Clone, Debug)]
pub struct UtteranceDistances {
    of_utterance: Vec<u32>,
    distinct: Condensed<f32>,
}

impl UtteranceDistances {
    /// The distances of `vectors`, computed in parallel.
    pub fn compute(
        vectors: &UtteranceVectors,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Self, ClusteringError> {
        let rows: Vec<u32> = (0..vectors.distinct() as u32).collect();
        Ok(UtteranceDistances {
            of_utterance: vectors.of_utterance().to_vec(),
            distinct: pairwise(vectors, &rows, progress)?,
        })
    }

    /// The full condensed matrix over utterances (what kodama needs), filled from these.
    pub fn expand(&self, progress: &(dyn Fn(u64) + Sync)) -> Result<Vec<f32>, ClusteringError> {
        let n = self.of_utterance.len();
        let mut out = allocate(n)?;
        let distinct = self.distinct.observations();
        let done = AtomicU64::new(0);
        // Rows grouped by their distinct vector: each group reads its distinct row once (a
        // strided walk down a column of the distinct matrix) and then only gathers from it.
        let mut groups: Vec<Vec<(usize, &mut [f32])>> = (0..distinct).map(|_| Vec::new()).collect();
        for (i, row) in split_rows(&mut out, n) {
            groups[self.of_utterance[i] as usize].push((i, row));
        }
        groups.into_par_iter().enumerate().filter(|(_, g)| !g.is_empty()).for_each_init(
            || vec![0f32; distinct],
            |row_buffer, (a, rows)| {
                for (b, slot) in row_buffer.iter_mut().enumerate() {
                    *slot = self.distinct.get(a, b) as f32;
                }
                for (i, row) in rows {
                    for (slot, &b) in row.iter_mut().zip(&self.of_utterance[i + 1..]) {
                        *slot = row_buffer[b as usize];
                    }
                    tick(&done, row.len() as u64, progress);
                }
            },
        );
        Ok(out)
    }

    /// Number of distinct vectors whose pairwise distances are stored.
    pub fn distinct(&self) -> usize {
        self.distinct.observations()
    }

    /// The distinct vector of each utterance.
    pub fn of_utterance(&self) -> &[u32] {
        &self.of_utterance
    }

    /// The distinct vectors' condensed matrix.
    pub fn distinct_values(&self) -> &[f32] {
        self.distinct.values()
    }

    /// Distance between two distinct vectors.
    pub fn between_distinct(&self, a: usize, b: usize) -> f64 {
        self.distinct.get(a, b)
    }
}

impl Dissimilarity for UtteranceDistances {
    fn observations(&self) -> usize {
        self.of_utterance.len()
    }
    fn distance(&self, i: usize, j: usize) -> f64 {
        self.distinct.get(self.of_utterance[i] as usize, self.of_utterance[j] as usize)
    }
}

/// The condensed matrix of the vectors `rows[0], rows[1], …` (ids into `vectors`' distinct
/// vectors; a repeated id gives distance 0), computed as ‖a‖² + ‖b‖² − 2a·b in integers with
/// the dot product read off a per-thread dense copy of row a: O(nnz(b)) per pair.
pub(super) fn pairwise(
    vectors: &UtteranceVectors,
    rows: &[u32],
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Condensed<f32>, ClusteringError> {
    let n = rows.len();
    let mut out = allocate(n)?;
    let done = AtomicU64::new(0);
    let features = vectors.features();
    split_rows(&mut out, n).into_par_iter().for_each_init(
        || vec![0u32; features],
        |mark, (i, row)| {
            let a = rows[i] as usize;
            let va = &vectors.vectors[a];
            for &f in va {
                mark[f as usize] = vectors.weight_sq[f as usize];
            }
            let norm_a = vectors.norms[a];
            for (slot, &b) in row.iter_mut().zip(&rows[i + 1..]) {
                let b = b as usize;
                *slot = if a == b {
                    0.0
                } else {
                    let dot: u32 = vectors.vectors[b].iter().map(|&f| mark[f as usize]).sum();
                    ((norm_a + vectors.norms[b] - 2 * dot) as f32).sqrt()
                };
            }
            for &f in va {
                mark[f as usize] = 0;
            }
            tick(&done, row.len() as u64, progress);
        },
    );
    Condensed::new(n, out)
}

/// A zeroed condensed matrix for `n` observations, or an error if it cannot be allocated.
fn allocate(n: usize) -> Result<Vec<f32>, ClusteringError> {
    let too_many = || ClusteringError::TooMany {
        utterances: n,
        bytes: (n as u128) * (n.saturating_sub(1) as u128) / 2 * 4,
    };
    let len = n.checked_mul(n.saturating_sub(1)).ok_or_else(too_many)? / 2;
    let mut values = Vec::new();
    values.try_reserve_exact(len).map_err(|_| too_many())?;
    values.resize(len, 0f32);
    Ok(values)
}

/// The rows of a condensed matrix as disjoint mutable slices: row i holds pairs (i, i+1..n).
fn split_rows(values: &mut [f32], n: usize) -> Vec<(usize, &mut [f32])> {
    let mut rows = Vec::with_capacity(n);
    let mut rest = values;
    for i in 0..n.saturating_sub(1) {
        let (row, tail) = rest.split_at_mut(n - i - 1);
        rows.push((i, row));
        rest = tail;
    }
    rows
}

/// Reports finished pairs to the progress callback about every million pairs.
fn tick(done: &AtomicU64, pairs: u64, progress: &(dyn Fn(u64) + Sync)) {
    const STEP: u64 = 1 << 20;
    let before = done.fetch_add(pairs, Ordering::Relaxed);
    if before / STEP != (before + pairs) / STEP {
        progress(before + pairs);
    }
}

#[cfg(test)]
mod tests {
    use super::super::vectors::{VectorConfig, vectorize};
    use super::*;

    #[test]
    fn condensed_layout_matches_r_dist() {
        // R: as.vector(dist(matrix(c(0, 1, 3, 6), ncol = 1))) == c(1, 3, 6, 2, 5, 3)
        let m = Condensed::new(4, vec![1.0f64, 3.0, 6.0, 2.0, 5.0, 3.0]).unwrap();
        assert_eq!(m.get(0, 3), 6.0);
        assert_eq!(m.get(3, 1), 5.0);
        assert_eq!(m.get(2, 2), 0.0);
        assert!(matches!(
            Condensed::new(4, vec![1.0f64; 5]),
            Err(ClusteringError::MatrixSize { expected: 6, found: 5, .. })
        ));
        assert!(matches!(
            Condensed::new(2, vec![f64::NAN]),
            Err(ClusteringError::BadDissimilarity { index: 0, .. })
        ));
        assert!(
            Condensed::<f32>::new(0, vec![]).is_ok() && Condensed::<f32>::new(1, vec![]).is_ok()
        );
    }

    #[test]
    fn parallel_distances_equal_the_direct_formula() {
        let utterances = [
            "it weighs <weight>",
            "it weighs 300 grams",
            "it weighs <weight>",
            "the price is <price>",
            "it is priced at <price>",
            "",
            "it weighs 300 grams",
        ];
        let config = VectorConfig { min_count: 1, ..VectorConfig::default() };
        let v = vectorize(&utterances, &config);
        let d = UtteranceDistances::compute(&v, &|_| {}).unwrap();
        let full = d.expand(&|_| {}).unwrap();
        let n = utterances.len();
        let full = Condensed::new(n, full).unwrap();
        for i in 0..n {
            for j in 0..n {
                let (a, b) = (v.of_utterance()[i] as usize, v.of_utterance()[j] as usize);
                let direct = (v.squared_distance(a, b) as f64).sqrt();
                assert!((full.get(i, j) - direct).abs() < 1e-6, "pair {i} {j}");
                assert_eq!(full.get(i, j), d.distance(i, j));
            }
        }
        assert_eq!(d.distance(0, 2), 0.0);
        assert_eq!(full.get(0, 1), 108f32.sqrt() as f64);
    }
}
