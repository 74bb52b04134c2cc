//! Dynamic Tree Cut, hybrid method: a port of `cutreeHybrid` from the R package dynamicTreeCut
//! 1.63-1 (Langfelder, Zhang & Horvath), the paper's reference [27]. R's source is the
//! specification, followed statement by statement, R's quirks included; the fixtures under
//! `fixtures/clustering/` hold R's labels for the tests.
//!
//! Stages: walk the merges below the cut height growing "basic" branches and deciding at each
//! merge of two branches whether they stay separate (size, core scatter and gap criteria,
//! [`branches`]); label the top basic branches that qualify as clusters; then the PAM stage
//! assigns the remaining objects to the nearest cluster ([`pam`]). Not ported: the external split
//! functions, the spy file and the diagnostic outputs (only `labels` is returned).

mod branches;
mod pam;
#[cfg(test)]
mod r_reference;

use super::distances::Dissimilarity;
use super::error::ClusteringError;
use super::linkage::Hclust;

/// The arguments of `cutreeHybrid`; `None` means R's `NULL` (derived from the tree).
#[derive(Clone, Debug, PartialEq)]
pub struct HybridParams {
    pub cut_height: Option<f64>,
    pub min_cluster_size: usize,
    /// 0 to 4, fractions interpolate as in R (`deepSplit`).
    pub deep_split: f64,
    pub max_core_scatter: Option<f64>,
    pub min_gap: Option<f64>,
    pub max_abs_core_scatter: Option<f64>,
    pub min_abs_gap: Option<f64>,
    pub min_split_height: Option<f64>,
    pub min_abs_split_height: Option<f64>,
    pub pam_stage: bool,
    pub pam_respects_dendro: bool,
    pub use_medoids: bool,
    /// `None`: the cut height, as R's default `maxPamDist = cutHeight`.
    pub max_pam_dist: Option<f64>,
    pub respect_small_clusters: bool,
}

impl Default for HybridParams {
    /// R's defaults: minClusterSize = 20, deepSplit = 1, PAM stage respecting the dendrogram.
    fn default() -> Self {
        HybridParams {
            cut_height: None,
            min_cluster_size: 20,
            deep_split: 1.0,
            max_core_scatter: None,
            min_gap: None,
            max_abs_core_scatter: None,
            min_abs_gap: None,
            min_split_height: None,
            min_abs_split_height: None,
            pam_stage: true,
            pam_respects_dendro: true,
            use_medoids: false,
            max_pam_dist: None,
            respect_small_clusters: true,
        }
    }
}

impl HybridParams {
    /// The authors' settings (`../shared/original/README.md`): deepSplit = 4, PAM stage on,
    /// pamRespectsDendro = FALSE; everything else R's default.
    pub fn paper() -> Self {
        HybridParams { deep_split: 4.0, pam_respects_dendro: false, ..HybridParams::default() }
    }
}

/// The absolute criteria R derives from the parameters and the tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Criteria {
    cut_height: f64,
    max_abs_core_scatter: f64,
    min_abs_gap: f64,
    min_abs_split_height: f64,
    max_pam_dist: f64,
}

/// Cluster labels for the leaves of `tree`: 0 for objects left unassigned, then 1, 2, … by
/// decreasing cluster size (R's `labels`). `distances` must be over the same objects.
pub fn cutree_hybrid(
    tree: &Hclust,
    distances: &dyn Dissimilarity,
    params: &HybridParams,
) -> Result<Vec<usize>, ClusteringError> {
    let n = tree.observations();
    if distances.observations() != n {
        return Err(ClusteringError::Parameter {
            name: "distances",
            reason: format!("{} objects for a tree over {n}", distances.observations()),
        });
    }
    if params.min_cluster_size < 1 {
        return Err(ClusteringError::Parameter {
            name: "min_cluster_size",
            reason: "must be at least 1".into(),
        });
    }
    let height = tree.height();
    let n_merge = height.len();
    let Some(max_height) = height.iter().copied().reduce(f64::max) else {
        // R stops: "The given dendrogram is suspicious: number of merges is zero."
        return Err(ClusteringError::Degenerate { reason: "the tree has no merges" });
    };
    let criteria = criteria(height, max_height, params)?;
    let below_cut = height.iter().filter(|&&h| h <= criteria.cut_height).count();
    if below_cut < params.min_cluster_size {
        return Ok(vec![0; n]);
    }
    let walk = branches::walk(tree, distances, params, &criteria)?;
    let mut stage = walk.stage(distances, params, &criteria);
    let proper_labels = stage.branch_labels.iter().copied().max().unwrap_or(0).max(0) as usize;
    if params.pam_stage && stage.colors.contains(&0) && proper_labels > 0 {
        pam::assign(&mut stage, &walk, distances, params, &criteria, proper_labels)?;
    }
    debug_assert!(n_merge + 1 == stage.colors.len());
    Ok(order_by_size(&stage.colors))
}

/// R's derivation of cutHeight, the scatter and gap limits and maxPamDist.
fn criteria(
    height: &[f64],
    max_height: f64,
    p: &HybridParams,
) -> Result<Criteria, ClusteringError> {
    let n_merge = height.len();
    // R: refMerge = round(nMerge * 0.05), at least 1; R's round() breaks ties to even.
    let ref_merge = ((n_merge as f64 * 0.05).round_ties_even() as usize).max(1);
    let ref_height = height[ref_merge - 1];
    let cut_height = match p.cut_height {
        None => 0.99 * (max_height - ref_height) + ref_height,
        Some(c) if c > max_height => max_height,
        Some(c) => c,
    };
    const DEF_MCS: [f64; 5] = [0.64, 0.73, 0.82, 0.91, 0.95];
    if !(0.0..=4.0).contains(&p.deep_split) {
        return Err(ClusteringError::Parameter {
            name: "deep_split",
            reason: format!("{} is outside 0 to 4", p.deep_split),
        });
    }
    let interpolate = |data: [f64; 5], index: f64| -> f64 {
        let i = index.round_ties_even();
        if i < 1.0 {
            return data[0];
        }
        if i >= data.len() as f64 {
            return data[data.len() - 1];
        }
        let r = index - i;
        let i = i as usize;
        data[i - 1] * (1.0 - r) + data[i] * r
    };
    let deep = p.deep_split + 1.0;
    let max_core_scatter = p.max_core_scatter.unwrap_or_else(|| interpolate(DEF_MCS, deep));
    let min_gap =
        p.min_gap.unwrap_or_else(|| interpolate(DEF_MCS.map(|m| (1.0 - m) * 3.0 / 4.0), deep));
    let range = cut_height - ref_height;
    Ok(Criteria {
        cut_height,
        max_abs_core_scatter: p
            .max_abs_core_scatter
            .unwrap_or(ref_height + max_core_scatter * range),
        min_abs_gap: p.min_abs_gap.unwrap_or(min_gap * range),
        min_abs_split_height: p
            .min_abs_split_height
            .unwrap_or(ref_height + p.min_split_height.unwrap_or(0.0) * range),
        max_pam_dist: p.max_pam_dist.unwrap_or(cut_height),
    })
}

/// R's final relabelling: unassigned (≤ 0) becomes 0, clusters are renumbered 1, 2, … by
/// decreasing size, ties keeping the order of their colours.
fn order_by_size(colors: &[i64]) -> Vec<usize> {
    let max = colors.iter().copied().max().unwrap_or(0).max(0) as usize;
    let mut sizes = vec![0usize; max + 1];
    for &c in colors {
        sizes[c.max(0) as usize] += 1;
    }
    let mut order: Vec<usize> = (1..=max).filter(|&c| sizes[c] > 0).collect();
    order.sort_by_key(|&c| std::cmp::Reverse(sizes[c])); // stable: ties stay in colour order
    let mut label = vec![0usize; max + 1];
    for (rank, &c) in order.iter().enumerate() {
        label[c] = rank + 1;
    }
    colors.iter().map(|&c| label[c.max(0) as usize]).collect()
}

/// Mean over a core's members of their average distance to the other core members (R's
/// `mean(colSums(distM[Core, Core]) / (coresize - 1))`).
fn core_scatter(core: &[usize], distances: &dyn Dissimilarity) -> f64 {
    let k = core.len();
    let mut total = 0.0;
    for &i in core {
        let column: f64 = core.iter().map(|&j| distances.distance(j, i)).sum();
        total += column / (k - 1) as f64;
    }
    total / k as f64
}

/// R's `.CoreSize`: the number of a branch's first singletons that form its core.
fn core_size(branch_size: usize, min_cluster_size: usize) -> usize {
    let base = min_cluster_size as f64 / 2.0 + 1.0;
    if base < branch_size as f64 {
        (base + (branch_size as f64 - base).sqrt()) as usize
    } else {
        branch_size
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r_helpers() {
        // R: sapply(c(2, 11, 12, 30, 200), dynamicTreeCut:::.CoreSize, 20) == c(2, 11, 12, 15, 24)
        let sizes: Vec<usize> = [2, 11, 12, 30, 200].iter().map(|&s| core_size(s, 20)).collect();
        assert_eq!(sizes, [2, 11, 12, 15, 24]);
        assert_eq!(order_by_size(&[2, 1, 0, 2, -1, 3, 3]), [1, 3, 0, 1, 0, 2, 2]);
        assert_eq!(order_by_size(&[1, 2, 2]), [2, 1, 1]);
    }

    #[test]
    fn criteria_follow_r() {
        // 40 merges: refMerge = round(2) = 2; 50 merges: round(2.5) = 2 (ties to even).
        let height: Vec<f64> = (1..=50).map(f64::from).collect();
        let c = criteria(&height, 50.0, &HybridParams::paper()).unwrap();
        assert_eq!(c.cut_height, 0.99 * (50.0 - 2.0) + 2.0);
        assert!((c.max_abs_core_scatter - (2.0 + 0.95 * (c.cut_height - 2.0))).abs() < 1e-12);
        assert!((c.min_abs_gap - 0.0375 * (c.cut_height - 2.0)).abs() < 1e-12);
        assert_eq!(c.max_pam_dist, c.cut_height);
        let given =
            HybridParams { cut_height: Some(80.0), deep_split: 2.5, ..HybridParams::default() };
        let c = criteria(&height, 50.0, &given).unwrap();
        assert_eq!(c.cut_height, 50.0);
        // deepSplit 2.5 → index 3.5 → round to 4, r = −0.5: R extrapolates 0.91·1.5 − 0.95·0.5.
        let mcs = 0.91 * 1.5 + 0.95 * -0.5;
        assert!((c.max_abs_core_scatter - (2.0 + mcs * 48.0)).abs() < 1e-9);
        let bad = HybridParams { deep_split: 5.0, ..HybridParams::default() };
        assert!(criteria(&height, 50.0, &bad).is_err());
    }
}
