//! The tree-cut stage of cutreeHybrid: the walk up the merges below the cut height that grows
//! basic branches and decides which merges keep two branches apart, then the choice of the top
//! basic branches that are clusters. Variable names follow R's (`branch.isBasic` → `is_basic`).

use super::{Criteria, HybridParams, core_scatter, core_size};
use crate::clustering::distances::Dissimilarity;
use crate::clustering::error::ClusteringError;
use crate::clustering::linkage::Hclust;

/// One branch of R's `branch.*` vectors.
#[derive(Clone, Debug)]
pub(super) struct Branch {
    pub is_basic: bool,
    is_top_basic: bool,
    fail_size: bool,
    attach_height: Option<f64>,
    size: usize,
    /// Objects of a basic branch in the order they joined it (R's `branch.singletons`).
    pub singletons: Vec<usize>,
    /// Basic branches inside a composite branch (R's `branch.basicClusters`).
    pub basic_clusters: Vec<usize>,
}

impl Branch {
    fn basic(singletons: Vec<usize>) -> Self {
        Branch {
            is_basic: true,
            is_top_basic: true,
            fail_size: false,
            attach_height: None,
            size: singletons.len(),
            singletons,
            basic_clusters: Vec::new(),
        }
    }
}

/// The result of the walk.
pub(super) struct Walk {
    pub branches: Vec<Branch>,
    /// The composite branch an object joined directly (R's `onBranch`, `None` for 0).
    pub on_branch: Vec<Option<usize>>,
}

/// Labels after the tree-cut stage.
pub(super) struct Stage {
    /// R's `Colors`: 0 unlabeled, k ≥ 1 the k-th cluster branch, −1 rejected by the PAM stage.
    pub colors: Vec<i64>,
    /// R's `SmallLabels`: the (1-based) branch of a too-small branch an object belongs to, or 0.
    pub small_labels: Vec<usize>,
    /// R's `branchLabels`: the colour of each branch, 0 if it is not a cluster.
    pub branch_labels: Vec<i64>,
}

fn malformed(merge: usize, reason: &str) -> ClusteringError {
    ClusteringError::MalformedTree { merge: merge + 1, reason: reason.to_string() }
}

/// R's loop `for (merge in 1:nMerge) if (dendro$height[merge] <= cutHeight) { … }`.
pub(super) fn walk(
    tree: &Hclust,
    distances: &dyn Dissimilarity,
    p: &HybridParams,
    c: &Criteria,
) -> Result<Walk, ClusteringError> {
    let mcs = p.min_cluster_size;
    let mut branches: Vec<Branch> = Vec::new();
    let mut on_branch = vec![None; tree.observations()];
    let mut branch_of_merge: Vec<Option<usize>> = vec![None; tree.merge().len()];
    let scatter = |b: &Branch| -> f64 {
        if b.is_basic {
            core_scatter(&b.singletons[..core_size(b.singletons.len(), mcs)], distances)
        } else {
            0.0
        }
    };
    for (m, (&[a, b], &height)) in tree.merge().iter().zip(tree.height()).enumerate() {
        // R: `if (dendro$height[merge] <= cutHeight)`; heights are finite (`Hclust::new`).
        if height > c.cut_height {
            continue;
        }
        let branch_of = |entry: i64| branch_of_merge[entry as usize - 1];
        if a < 0 && b < 0 {
            // Two singletons start a new basic branch.
            branches.push(Branch::basic(vec![(-a - 1) as usize, (-b - 1) as usize]));
            branch_of_merge[m] = Some(branches.len() - 1);
        } else if (a < 0) != (b < 0) {
            // A singleton joins a branch.
            let clust = branch_of(a.max(b))
                .ok_or_else(|| malformed(m, "a previous merge has no associated cluster"))?;
            let gene = (-a.min(b) - 1) as usize;
            let branch = &mut branches[clust];
            if branch.is_basic {
                branch.singletons.push(gene);
            } else {
                on_branch[gene] = Some(clust);
            }
            branch.size += 1;
            branch_of_merge[m] = Some(clust);
        } else {
            // Two branches meet.
            let (c1, c2) = match (branch_of(a), branch_of(b)) {
                (Some(x), Some(y)) => (x, y),
                _ => return Err(malformed(m, "a previous merge has no associated cluster")),
            };
            // R: rank(sizes, ties.method = "first"): the first column is "small" on a tie.
            let (mut small, mut large) =
                if branches[c1].size <= branches[c2].size { (c1, c2) } else { (c2, c1) };
            let sm_ave = scatter(&branches[small]);
            let lg_ave = scatter(&branches[large]);
            let fails = |br: &Branch, ave: f64| {
                br.is_basic
                    && (br.size < mcs
                        || ave > c.max_abs_core_scatter
                        || height - ave < c.min_abs_gap
                        || height < c.min_abs_split_height)
            };
            let fail_size =
                |ave: f64| !(ave > c.max_abs_core_scatter || height - ave < c.min_abs_gap);
            let do_merge = if fails(&branches[small], sm_ave) {
                Some(fail_size(sm_ave))
            } else if fails(&branches[large], lg_ave) {
                std::mem::swap(&mut small, &mut large);
                Some(fail_size(lg_ave))
            } else {
                None
            };
            if let Some(smaller_fail_size) = do_merge {
                // The small basic branch dissolves into the large one.
                let moved = std::mem::take(&mut branches[small].singletons);
                {
                    let s = &mut branches[small];
                    s.fail_size = smaller_fail_size;
                    s.attach_height = Some(height);
                    s.is_top_basic = false;
                }
                if branches[large].is_basic {
                    branches[large].singletons.extend_from_slice(&moved);
                } else {
                    if !branches[small].is_basic {
                        return Err(malformed(m, "merging two composite clusters"));
                    }
                    for &s in &moved {
                        on_branch[s] = Some(large);
                    }
                }
                branches[small].singletons = moved;
                branches[large].size += branches[small].size;
                branch_of_merge[m] = Some(large);
            } else {
                if branches[large].is_basic && !branches[small].is_basic {
                    std::mem::swap(&mut small, &mut large);
                }
                let members = |i: usize| -> Vec<usize> {
                    if branches[i].is_basic { vec![i] } else { branches[i].basic_clusters.clone() }
                };
                if branches[large].is_basic || (p.pam_stage && p.pam_respects_dendro) {
                    // A new composite branch holds both.
                    let mut basic_clusters = members(small);
                    basic_clusters.extend(members(large));
                    let size = branches[small].size + branches[large].size;
                    branches[small].attach_height = Some(height);
                    branches[large].attach_height = Some(height);
                    branches.push(Branch {
                        is_basic: false,
                        is_top_basic: false,
                        fail_size: false,
                        attach_height: None,
                        size,
                        singletons: Vec::new(),
                        basic_clusters,
                    });
                    branch_of_merge[m] = Some(branches.len() - 1);
                } else {
                    // The large composite branch takes in the small one's basic branches.
                    let add = members(small);
                    let small_size = branches[small].size;
                    let l = &mut branches[large];
                    l.basic_clusters.extend(add);
                    l.size += small_size;
                    branches[small].attach_height = Some(height);
                    branch_of_merge[m] = Some(large);
                }
            }
        }
    }
    Ok(Walk { branches, on_branch })
}

impl Walk {
    /// R's "marking clusters" and "Tree Cut stage labels" loops.
    pub(super) fn stage(
        &self,
        distances: &dyn Dissimilarity,
        p: &HybridParams,
        c: &Criteria,
    ) -> Stage {
        let n = self.on_branch.len();
        let mcs = p.min_cluster_size;
        let mut small_labels = vec![0usize; n];
        let mut is_cluster = vec![false; self.branches.len()];
        for (k, b) in self.branches.iter().enumerate() {
            let attach = b.attach_height.unwrap_or(c.cut_height);
            if b.is_top_basic {
                let core = &b.singletons[..core_size(b.singletons.len(), mcs)];
                let scatter = core_scatter(core, distances);
                is_cluster[k] = b.size >= mcs
                    && scatter < c.max_abs_core_scatter
                    && attach - scatter > c.min_abs_gap;
            }
            if b.fail_size {
                for &s in &b.singletons {
                    small_labels[s] = k + 1;
                }
            }
        }
        if !p.respect_small_clusters {
            small_labels.fill(0);
        }
        let mut colors = vec![0i64; n];
        let mut branch_labels = vec![0i64; self.branches.len()];
        let mut color = 0;
        for (k, b) in self.branches.iter().enumerate().filter(|&(k, _)| is_cluster[k]) {
            color += 1;
            for &s in &b.singletons {
                colors[s] = color;
                small_labels[s] = 0;
            }
            branch_labels[k] = color;
        }
        Stage { colors, small_labels, branch_labels }
    }
}
