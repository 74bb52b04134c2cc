//! Shopkeeper speech clustering (paper §4.2.4): utterance vectors, Euclidean distances,
//! average-linkage hierarchical clustering, Dynamic Tree Cut, junk clusters and the typical
//! utterance (medoid) of each cluster, which is what the learned shopkeeper says.
//!
//! # Pipeline and complexity (n utterances, u distinct vectors, z non-zero features each)
//!
//! 1. [`vectors`]: tokens ([`tokens`]), then binary n-hot vectors of word 1-, 2- and 3-grams
//!    (weight 1), keywords (3), numbers (3) and attribute symbols (9), the paper's weights. O(n z).
//! 2. [`distances`]: exact Euclidean distances √(‖a‖² + ‖b‖² − 2a·b), squared norms and dot
//!    products in integers, between the u distinct vectors, in parallel with rayon: O(u² z).
//! 3. [`linkage`]: kodama's average linkage (nearest-neighbour chain) on the condensed f32
//!    matrix over all n utterances, expanded from the distinct one: O(n²) time.
//! 4. [`treecut`]: a port of R dynamicTreeCut's `cutreeHybrid` with deepSplit = 4, PAM stage on,
//!    pamRespectsDendro = FALSE and R's minClusterSize = 20 ([`HybridParams::paper`]): O(core²)
//!    distance look-ups per merge of two branches (a core is about minClusterSize/2 + √size
//!    objects) and O(unassigned × assigned) for the PAM stage, O(n²) at worst.
//! 5. [`selection`]: medoids and junk flags, O(Σ_c u_c²) over the distinct vectors of each cluster.
//!
//! Memory: one condensed f32 matrix over the utterances, n(n−1)/2 × 4 bytes (0.8 GB for 20,000),
//! plus the distinct matrix while it is at most a quarter of that; with fewer duplicates the full
//! matrix is computed directly and the distinct one recomputed after linkage (kodama overwrites
//! its input). Nothing dense of n × n or of n × features is ever built.
//!
//! # Decisions where the paper is silent (and where we part from the authors' code)
//!
//! - **Tokens**: lower-cased words; `<attribute>` symbols are single tokens; punctuation is dropped
//!   (it records the typist, not the speech). Words are stemmed (Snowball English, as the
//!   learner's bag of words, `crate::text::stem`) where the authors lemmatised with WordNet
//!   (`VectorConfig::words`, `reproduce --words lemma`); on their utterances this changes the
//!   agreement with their clusters by under 0.01 ARI.
//! - **Tree cut**: the README's deepSplit = 4, pamStage = TRUE, pamRespectsDendro = FALSE and
//!   R's defaults for the rest (minClusterSize = 20, maxPamDist = cutHeight, small clusters
//!   respected). The authors' committed R script differs (cosine distances, minClusterSize 5 or
//!   70, maxPamDist = 0) and matches neither of their cluster files, so it is not followed; on
//!   their utterances its maxPamDist = 0 with respectSmallClusters = FALSE roughly halves the
//!   agreement with their clusters (ARI 0.30 against 0.53 with symbols).
//! - **Keywords**: the paper used IBM Watson's keyword extraction per utterance and pooled the
//!   keywords into one set. Offline, we take as keywords the content words: every word with a
//!   letter that is not in NLTK's English stop-word list (crate `stop-words`). On one-sentence
//!   utterances this is what a keyword extractor such as RAKE delimits (runs of non-stop words),
//!   and it is deterministic and corpus-independent. (The authors' final vectoriser in fact had
//!   the keyword block commented out and weighted numbers 9; we follow the paper: 3 and 3.)
//! - **Numbers**: tokens made of digits with inner `.` or `,` (`24.5`, `1,000` = `1000`).
//! - **Rare features**: a feature in fewer than two distinct token sequences is dropped (the
//!   authors' minCount = 2).
//! - **Junk**: a cluster is junk when its intra-cluster average, as R's `clv` computes it
//!   (Σ_{i<j} d / (m(m−1)), the statistic the authors thresholded), exceeds
//!   [`JUNK_THRESHOLD`] = 4.8. The authors' cut-off (about 4: in their files every junk cluster
//!   is above 4.02 and every kept one below 3.91) was on their vectors; ours (keywords added,
//!   numbers weighted 3) spread utterances further, so the threshold is recalibrated as the one
//!   that, measured with our vectors, marks the authors' own clusters junk exactly as they did:
//!   4.8 agrees on 144 of 144 clusters with symbols and 564 of 567 without (the benchmark prints
//!   this calibration). Label 0 (left unassigned by the tree cut) is judged by the same rule, as
//!   in the authors' pipeline.
//! - **Ties**: with duplicate utterances the tree has many equal heights; kodama and R's hclust
//!   may order (and pair) tied merges differently, so on such data our tree can differ from R's.
//!   On trees without ties the merges are R's, which the fixtures test.

pub mod comparison;
pub mod distances;
mod error;
pub mod files;
pub mod linkage;
pub mod selection;
pub mod tokens;
pub mod treecut;
pub mod vectors;
pub mod weighted;

use std::time::{Duration, Instant};

pub use comparison::adjusted_rand_index;
pub use distances::{Condensed, Dissimilarity, UtteranceDistances};
pub use error::ClusteringError;
pub use linkage::{Hclust, average_linkage};
pub use selection::ClusterSummary;
pub use treecut::{HybridParams, cutree_hybrid};
pub use vectors::{FeatureWeights, UtteranceVectors, VectorConfig, vectorize};

/// The default junk threshold on the `clv` intra-cluster average (see the module notes).
pub const JUNK_THRESHOLD: f64 = 4.8;

/// Over what the average linkage runs (issue 24). Both give the tree of average linkage over
/// all utterances; they differ only where merge heights tie (the authors' utterances: ARI
/// 0.995 between the two clusterings), because each meets tied merges in its own order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Linkage {
    /// kodama over the condensed matrix of every utterance (memory grows with the square of
    /// the utterances): the clustering every result so far was made with.
    #[default]
    Every,
    /// The distinct vectors with their multiplicities (`weighted.rs`; memory grows with the
    /// square of the distinct vectors): for data past what the full matrix fits.
    Distinct,
}

impl Linkage {
    pub fn is_every(&self) -> bool {
        *self == Linkage::Every
    }

    pub fn name(self) -> &'static str {
        match self {
            Linkage::Every => "every",
            Linkage::Distinct => "distinct",
        }
    }

    pub fn from_name(name: &str) -> Option<Linkage> {
        match name {
            "every" => Some(Linkage::Every),
            "distinct" => Some(Linkage::Distinct),
            _ => None,
        }
    }
}

/// Everything that shapes the clustering.
#[derive(Clone, Debug, PartialEq)]
pub struct ClusteringConfig {
    pub vectors: VectorConfig,
    pub tree_cut: HybridParams,
    /// Clusters whose `clv` intra-cluster average exceeds this are junk.
    pub junk_threshold: f64,
    pub linkage: Linkage,
}

impl Default for ClusteringConfig {
    /// The paper's clustering with attribute symbols.
    fn default() -> Self {
        ClusteringConfig {
            vectors: VectorConfig::default(),
            tree_cut: HybridParams::paper(),
            junk_threshold: JUNK_THRESHOLD,
            linkage: Linkage::Every,
        }
    }
}

impl ClusteringConfig {
    /// The baseline's clustering (§5.1): the same, without the attribute-symbol vector.
    pub fn without_symbols() -> Self {
        let mut config = ClusteringConfig::default();
        config.vectors.weights.symbol = 0;
        config
    }
}

/// The stages, in order, as reported to a [`Progress`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Vectors,
    Distances,
    Linkage,
    TreeCut,
    Summaries,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Vectors => "vectorising utterances",
            Stage::Distances => "computing distances",
            Stage::Linkage => "average linkage",
            Stage::TreeCut => "dynamic tree cut",
            Stage::Summaries => "medoids and junk clusters",
        }
    }
}

/// Receives progress from [`cluster_utterances`]; every method has an empty default. Called from
/// worker threads, hence `Sync`.
pub trait Progress: Sync {
    /// A stage begins; `work` is its number of units (distance pairs), 0 if not counted.
    fn stage(&self, _stage: Stage, _work: u64) {}
    /// Units of the current stage finished so far.
    fn advance(&self, _done: u64) {}
}

/// No progress reporting.
impl Progress for () {}

/// Wall-clock time of each stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimings {
    pub vectors: Duration,
    pub distances: Duration,
    pub linkage: Duration,
    pub tree_cut: Duration,
    pub summaries: Duration,
}

/// The speech clusters of a list of utterances.
#[derive(Clone, Debug)]
pub struct Clustering {
    /// Tree-cut label of each utterance (0 = left unassigned).
    pub labels: Vec<usize>,
    /// One summary per label present, ordered by id.
    pub clusters: Vec<ClusterSummary>,
    /// Distinct utterance vectors.
    pub distinct_vectors: usize,
    /// Features per group: n-grams, keywords, numbers, symbols.
    pub features: [usize; 4],
    pub timings: StageTimings,
}

impl Clustering {
    /// The summary of cluster `id`.
    pub fn cluster(&self, id: usize) -> Option<&ClusterSummary> {
        self.clusters.binary_search_by_key(&id, |c| c.id).ok().map(|i| &self.clusters[i])
    }

    /// Whether utterance `i` is its cluster's medoid.
    pub fn is_medoid(&self, i: usize) -> bool {
        self.cluster(self.labels[i]).is_some_and(|c| c.medoid == i)
    }

    /// Whether utterance `i` is in a junk cluster.
    pub fn is_junk(&self, i: usize) -> bool {
        self.cluster(self.labels[i]).is_some_and(|c| c.junk)
    }

    /// Number of junk clusters.
    pub fn junk_clusters(&self) -> usize {
        self.clusters.iter().filter(|c| c.junk).count()
    }
}

/// The peak bytes of the distance matrices for `n` utterances with `u` distinct vectors: the
/// condensed f32 matrix over all utterances, plus the distinct one while it is kept through the
/// linkage (see [`cluster_utterances`]); vectors, tree and labels are O(n) beside them.
pub fn memory_needed(n: usize, u: usize) -> u64 {
    let kept = if u.saturating_mul(2) <= n { condensed_bytes(u) } else { 0 };
    condensed_bytes(n) + kept
}

/// The same with [`Linkage::Distinct`]: the distinct matrix and the linkage's square copy of
/// it (u² f32, [`weighted::weighted_average_steps`]).
pub fn memory_needed_distinct(u: usize) -> u64 {
    condensed_bytes(u) + (u as u64) * (u as u64) * 4
}

fn condensed_bytes(m: usize) -> u64 {
    (m as u64) * (m.saturating_sub(1) as u64) / 2 * 4
}

/// The memory this machine has available now (Linux `MemAvailable`), or `None` elsewhere.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Clusters `utterances` (any text; empty ones are zero vectors) as the paper did, refusing
/// before any distance matrix is allocated a problem that would not fit in the memory
/// available now ([`available_memory`]).
pub fn cluster_utterances(
    utterances: &[&str],
    config: &ClusteringConfig,
    progress: &dyn Progress,
) -> Result<Clustering, ClusteringError> {
    cluster_utterances_within(utterances, config, progress, available_memory())
}

/// [`cluster_utterances`] with the memory there is to use given (`None`: no check).
pub fn cluster_utterances_within(
    utterances: &[&str],
    config: &ClusteringConfig,
    progress: &dyn Progress,
    memory: Option<u64>,
) -> Result<Clustering, ClusteringError> {
    let mut timings = StageTimings::default();
    let mut clock = Instant::now();
    let mut lap = move || {
        let elapsed = clock.elapsed();
        clock = Instant::now();
        elapsed
    };
    progress.stage(Stage::Vectors, 0);
    let vectors = vectorize(utterances, &config.vectors);
    timings.vectors = lap();
    let n = vectors.len();
    let (u, features) = (vectors.distinct(), vectors.group_sizes);
    let distinct_only = config.linkage == Linkage::Distinct;
    let needed = if distinct_only { memory_needed_distinct(u) } else { memory_needed(n, u) };
    if let Some(available) = memory
        && needed > available
    {
        const GIB: f64 = (1u64 << 30) as f64;
        return Err(ClusteringError::Memory {
            utterances: n,
            distinct: u,
            needed_gib: needed as f64 / GIB,
            available_gib: available as f64 / GIB,
            distinct_gib: (!distinct_only).then(|| memory_needed_distinct(u) as f64 / GIB),
        });
    }
    let advance = |done: u64| progress.advance(done);

    let (labels, distances) = if n < 2 {
        // No merge to cut: R's cutreeHybrid stops; a lone utterance is left unassigned, as R
        // leaves every object when there are fewer merges than the minimum cluster size.
        progress.stage(Stage::Distances, 0);
        let distances = UtteranceDistances::compute(&vectors, &advance)?;
        timings.distances = lap();
        (vec![0; n], distances)
    } else {
        let (tree, distances) = if distinct_only {
            // Only the distinct vectors' matrix is ever built: the linkage runs on a square copy
            // of it with each vector's multiplicity, the tree cut reads it through the utterances' map.
            progress.stage(Stage::Distances, distances::condensed_len(u) as u64);
            let distances = UtteranceDistances::compute(&vectors, &advance)?;
            timings.distances = lap();
            progress.stage(Stage::Linkage, 0);
            let tree = weighted::average_linkage_of_groups(
                distances.distinct_values(),
                distances.of_utterance(),
            )?;
            timings.linkage = lap();
            (tree, distances)
        } else {
            // Keep the distinct matrix through linkage only while it is small next to the full one.
            let keep_distinct = u.saturating_mul(2) <= n;
            let full_pairs = distances::condensed_len(n) as u64;
            progress.stage(Stage::Distances, full_pairs);
            let (mut full, kept) = if keep_distinct {
                let d = UtteranceDistances::compute(&vectors, &|_| {})?;
                (d.expand(&advance)?, Some(d))
            } else {
                let rows = vectors.of_utterance().to_vec();
                (distances::pairwise(&vectors, &rows, &advance)?.into_values(), None)
            };
            timings.distances = lap();
            progress.stage(Stage::Linkage, 0);
            let tree = average_linkage(&mut full, n)?;
            drop(full);
            timings.linkage = lap();
            let distances = match kept {
                Some(d) => d,
                None => {
                    progress.stage(Stage::Distances, distances::condensed_len(u) as u64);
                    UtteranceDistances::compute(&vectors, &advance)?
                }
            };
            timings.distances += lap();
            (tree, distances)
        };
        progress.stage(Stage::TreeCut, 0);
        let labels = cutree_hybrid(&tree, &distances, &config.tree_cut)?;
        timings.tree_cut = lap();
        (labels, distances)
    };
    progress.stage(Stage::Summaries, 0);
    let clusters = selection::summarize(&labels, &distances, config.junk_threshold);
    timings.summaries = lap();
    Ok(Clustering { labels, clusters, distinct_vectors: u, features, timings })
}
