//! The PAM stage of cutreeHybrid: objects the tree cut left unlabeled (first whole too-small
//! branches, then single objects) join the nearest cluster if it is near enough, by average
//! distance to the cluster's members or, with `use_medoids`, by distance to its medoid.
//! With `pam_respects_dendro` only clusters on the object's own composite branch are candidates.

use rayon::prelude::*;

use super::branches::{Stage, Walk};
use super::{Criteria, HybridParams};
use crate::clustering::distances::Dissimilarity;
use crate::clustering::error::ClusteringError;

/// Runs the PAM stage over `stage.colors` (labels 1..=`k` exist, some objects are 0).
pub(super) fn assign(
    stage: &mut Stage,
    walk: &Walk,
    d: &dyn Dissimilarity,
    p: &HybridParams,
    c: &Criteria,
    k: usize,
) -> Result<(), ClusteringError> {
    let colors_x = stage.colors.clone();
    let members = members_by_color(&colors_x, k);
    let smalls =
        if p.respect_small_clusters { small_clusters(&stage.small_labels) } else { vec![] };
    let context =
        Context { walk, stage_labels: &stage.branch_labels, d, p, c, colors_x: &colors_x, k };
    if p.use_medoids {
        context.by_medoids(&mut stage.colors, &members, &smalls)
    } else {
        context.by_average(&mut stage.colors, &members, &smalls)
    }
}

struct Context<'a> {
    walk: &'a Walk,
    stage_labels: &'a [i64],
    d: &'a dyn Dissimilarity,
    p: &'a HybridParams,
    c: &'a Criteria,
    /// R's `ColorsX`: the labels before the PAM stage.
    colors_x: &'a [i64],
    /// Number of clusters (colours 1..=k).
    k: usize,
}

const ZERO_LABEL: ClusteringError = ClusteringError::Degenerate {
    reason: "the nearest candidate on the branch is an unlabeled basic cluster",
};

impl Context<'_> {
    /// R's `labelsOnBranch` for a composite branch: the colours of its basic branches (0 for
    /// those that are not clusters).
    fn labels_on_branch(&self, branch: usize) -> Vec<i64> {
        self.walk.branches[branch].basic_clusters.iter().map(|&b| self.stage_labels[b]).collect()
    }

    /// R's `unique(onBranch[InCluster])`, which must be a single value.
    fn on_branch_of(&self, objects: &[usize]) -> Result<Option<usize>, ClusteringError> {
        let first = self.walk.on_branch[objects[0]];
        if objects.iter().any(|&o| self.walk.on_branch[o] != first) {
            return Err(ClusteringError::Degenerate {
                reason: "objects of a small cluster belong to several large branches",
            });
        }
        Ok(first)
    }

    /// The candidate objects whose pre-PAM colour is in `labels` (R's `ColorsX %in% labels`).
    fn objects_with(&self, labels: &[i64]) -> Vec<usize> {
        (0..self.colors_x.len()).filter(|&o| labels.contains(&self.colors_x[o])).collect()
    }

    /// The objects with a pre-PAM label.
    fn labeled(&self) -> Vec<usize> {
        (0..self.colors_x.len()).filter(|&o| self.colors_x[o] != 0).collect()
    }

    /// R's `tapply(value, factor(ColorsX[useObjects]), mean)` then `which.min`: the colour with
    /// the least mean value (the lowest colour on a tie) and that mean.
    fn nearest_group(&self, use_objects: &[usize], value: impl Fn(usize) -> f64) -> (i64, f64) {
        let mut sums = vec![(0.0f64, 0usize); self.k + 1];
        for &o in use_objects {
            let s = &mut sums[self.colors_x[o] as usize];
            s.0 += value(o);
            s.1 += 1;
        }
        let mut best = (0, f64::INFINITY);
        for (label, &(sum, count)) in sums.iter().enumerate().filter(|(_, s)| s.1 > 0) {
            let mean = sum / count as f64;
            if mean < best.1 {
                best = (label as i64, mean);
            }
        }
        best
    }

    fn near_enough(&self, distance: f64, limit: f64) -> bool {
        distance < limit || distance < self.c.max_pam_dist
    }

    /// `useMedoids = FALSE`: average distances to the clusters' members.
    fn by_average(
        &self,
        colors: &mut [i64],
        members: &[Vec<usize>],
        smalls: &[Vec<usize>],
    ) -> Result<(), ClusteringError> {
        // R's ClusterDiam: the largest average distance of a member to the other members.
        let diam: Vec<f64> = members
            .par_iter()
            .map(|m| {
                if m.len() < 2 {
                    return 0.0;
                }
                m.iter()
                    .map(|&i| m.iter().map(|&j| self.d.distance(j, i)).sum::<f64>())
                    .map(|s| s / (m.len() - 1) as f64)
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect();
        let all_labeled = self.labeled();
        for in_cluster in smalls {
            let use_objects = if self.p.pam_respects_dendro {
                match self.on_branch_of(in_cluster)? {
                    Some(br) => self.objects_with(&self.labels_on_branch(br)),
                    None => continue,
                }
            } else {
                all_labeled.clone()
            };
            let mean_to_small = |o: usize| {
                in_cluster.iter().map(|&i| self.d.distance(i, o)).sum::<f64>()
                    / in_cluster.len() as f64
            };
            let (label, distance) = self.nearest_group(&use_objects, mean_to_small);
            if label == 0 {
                return Err(ZERO_LABEL);
            }
            let new = if self.near_enough(distance, diam[label as usize]) { label } else { -1 };
            for &i in in_cluster {
                colors[i] = new;
            }
        }
        let unlabeled: Vec<usize> = (0..colors.len()).filter(|&o| colors[o] == 0).collect();
        let assigned = unlabeled
            .par_iter()
            .map(|&obj| {
                let on_branch;
                let use_objects: &[usize] = if self.p.pam_respects_dendro {
                    match self.walk.on_branch[obj] {
                        Some(br) => {
                            on_branch = self.objects_with(&self.labels_on_branch(br));
                            &on_branch
                        }
                        None => return Ok(None),
                    }
                } else {
                    &all_labeled
                };
                let (label, distance) =
                    self.nearest_group(use_objects, |o| self.d.distance(o, obj));
                if label == 0 {
                    return Err(ZERO_LABEL);
                }
                Ok(self.near_enough(distance, diam[label as usize]).then_some((obj, label)))
            })
            .collect::<Result<Vec<_>, ClusteringError>>()?;
        for (obj, label) in assigned.into_iter().flatten() {
            colors[obj] = label;
        }
        Ok(())
    }

    /// `useMedoids = TRUE`: distances to the clusters' medoids.
    fn by_medoids(
        &self,
        colors: &mut [i64],
        members: &[Vec<usize>],
        smalls: &[Vec<usize>],
    ) -> Result<(), ClusteringError> {
        let medoid_of = |m: &[usize]| -> usize {
            let sums = m.iter().map(|&i| m.iter().map(|&j| self.d.distance(j, i)).sum::<f64>());
            let mut best = (0, f64::INFINITY);
            for (idx, s) in sums.enumerate() {
                if s < best.1 {
                    best = (idx, s);
                }
            }
            m[best.0]
        };
        // Index 0 is unused (R's vectors are 1-based over the colours).
        let mut medoids = vec![usize::MAX];
        let mut radii = vec![0.0];
        for m in &members[1..] {
            let medoid = medoid_of(m);
            medoids.push(medoid);
            radii.push(
                m.iter().map(|&j| self.d.distance(j, medoid)).fold(f64::NEG_INFINITY, f64::max),
            );
        }
        // R: distM[Medoids[labels], x] drops label 0, but which.min's position then indexes the
        // unfiltered labels; both quirks are kept.
        let nearest = |labels: &[i64], x: usize| -> Result<(i64, f64), ClusteringError> {
            let mut best: Option<(usize, f64)> = None;
            for (pos, &l) in labels.iter().filter(|&&l| l != 0).enumerate() {
                let dist = self.d.distance(medoids[l as usize], x);
                if best.is_none_or(|b| dist < b.1) {
                    best = Some((pos, dist));
                }
            }
            let (pos, dist) = best.ok_or(ZERO_LABEL)?;
            match labels[pos] {
                0 => Err(ZERO_LABEL),
                label => Ok((label, dist)),
            }
        };
        let all_labels: Vec<i64> = (1..=self.k as i64).collect();
        for in_cluster in smalls {
            let labels = if self.p.pam_respects_dendro {
                match self.on_branch_of(in_cluster)? {
                    Some(br) => self.labels_on_branch(br),
                    None => Vec::new(),
                }
            } else {
                all_labels.clone()
            };
            if labels.is_empty() {
                for &i in in_cluster {
                    colors[i] = -1;
                }
            } else if in_cluster.len() > 1 {
                let (label, dist) = nearest(&labels, medoid_of(in_cluster))?;
                let new = if self.near_enough(dist, radii[label as usize]) { label } else { -1 };
                for &i in in_cluster {
                    colors[i] = new;
                }
            }
        }
        let unlabeled: Vec<usize> = (0..colors.len()).filter(|&o| colors[o] == 0).collect();
        for obj in unlabeled {
            let labels = if self.p.pam_respects_dendro {
                match self.walk.on_branch[obj] {
                    Some(br) => self.labels_on_branch(br),
                    None => continue,
                }
            } else {
                all_labels.clone()
            };
            let (label, dist) = nearest(&labels, obj)?;
            if self.near_enough(dist, radii[label as usize]) {
                colors[obj] = label;
            }
        }
        Ok(())
    }
}

/// The members of each colour 1..=k (index 0 empty), in object order.
fn members_by_color(colors: &[i64], k: usize) -> Vec<Vec<usize>> {
    let mut members = vec![Vec::new(); k + 1];
    for (o, &c) in colors.iter().enumerate() {
        if c > 0 {
            members[c as usize].push(o);
        }
    }
    members
}

/// The objects of each small cluster, by increasing small label (R's factor levels).
fn small_clusters(small_labels: &[usize]) -> Vec<Vec<usize>> {
    let max = small_labels.iter().copied().max().unwrap_or(0);
    let mut groups = vec![Vec::new(); max + 1];
    for (o, &s) in small_labels.iter().enumerate() {
        if s > 0 {
            groups[s].push(o);
        }
    }
    groups.into_iter().filter(|g| !g.is_empty()).collect()
}
