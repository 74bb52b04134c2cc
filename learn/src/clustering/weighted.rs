//! Average linkage over *distinct* utterance vectors with their multiplicities (issue 24): the
//! utterances are highly redundant (20,000 of the authors' have 6,773 distinct vectors), and
//! average linkage over all of them first merges every group of identical vectors at height 0;
//! after that, the distance between two clusters is the mean over utterance pairs, which is
//! the multiplicity-weighted mean over distinct pairs. So the tree over all utterances is the
//! height-0 merges of each group followed by weighted UPGMA over the groups — computed here
//! with Müllner's nearest-neighbour chain on the distinct matrix alone, so memory grows with
//! the square of the distinct vectors, not of the utterances. kodama (used for the unweighted
//! tree, `linkage.rs`) has no initial cluster sizes, hence this file.

use super::distances::{condensed_index, condensed_len};
use super::error::ClusteringError;
use super::linkage::Hclust;

/// One agglomeration of the chain: the two clusters (by a leaf slot each), the height.
struct Step {
    a: usize,
    b: usize,
    height: f64,
}

/// Weighted average linkage (UPGMA) of `condensed` over `sizes.len()` clusters whose initial
/// sizes are `sizes`; the matrix is overwritten. The steps in kodama's convention: sorted by
/// height (stably), the lower label first, labels below `u` the initial clusters and `u + k`
/// the cluster of step k.
pub fn weighted_average_steps(
    condensed: &mut [f32],
    sizes: &[usize],
) -> Result<Vec<(usize, usize, f64)>, ClusteringError> {
    let u = sizes.len();
    let expected = condensed_len(u);
    if condensed.len() != expected {
        return Err(ClusteringError::MatrixSize {
            observations: u,
            expected,
            found: condensed.len(),
        });
    }
    if let Some((index, &value)) =
        condensed.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        return Err(ClusteringError::BadDissimilarity { index, value: value.into() });
    }
    let d = |m: &[f32], i: usize, j: usize| {
        let (i, j) = if i < j { (i, j) } else { (j, i) };
        m[condensed_index(u, i, j)]
    };
    let mut size: Vec<f64> = sizes.iter().map(|&s| s as f64).collect();
    let mut active = vec![true; u];
    let mut steps: Vec<Step> = Vec::with_capacity(u.saturating_sub(1));
    let mut chain: Vec<usize> = Vec::new();
    let mut first_active = 0;
    while steps.len() + 1 < u {
        if chain.is_empty() {
            while !active[first_active] {
                first_active += 1;
            }
            chain.push(first_active);
        }
        // Grow the chain until its last two are each other's nearest neighbours; on ties the
        // previous link of the chain is kept, which is what makes the chain terminate.
        let (a, b, height) = loop {
            let a = chain[chain.len() - 1];
            let previous = (chain.len() >= 2).then(|| chain[chain.len() - 2]);
            let (mut best, mut min) = match previous {
                Some(p) => (p, d(condensed, a, p)),
                None => (usize::MAX, f32::INFINITY),
            };
            for (c, &on) in active.iter().enumerate() {
                if c != a && on {
                    let v = d(condensed, a, c);
                    if v < min {
                        (best, min) = (c, v);
                    }
                }
            }
            if Some(best) == previous {
                chain.truncate(chain.len() - 2);
                break (a, best, f64::from(min));
            }
            chain.push(best);
        };
        // The merged cluster lives on in the slot of the higher index.
        let (gone, keep) = if a < b { (a, b) } else { (b, a) };
        let (sg, sk) = (size[gone], size[keep]);
        for (c, &on) in active.iter().enumerate() {
            if on && c != gone && c != keep {
                let merged = (sg * f64::from(d(condensed, gone, c))
                    + sk * f64::from(d(condensed, keep, c)))
                    / (sg + sk);
                let (i, j) = if keep < c { (keep, c) } else { (c, keep) };
                condensed[condensed_index(u, i, j)] = merged as f32;
            }
        }
        active[gone] = false;
        size[keep] = sg + sk;
        steps.push(Step { a, b, height });
    }
    // Sorted by height (stably: a chain never records a merge before the merges inside it at
    // the same height), then named as kodama names them, through a union-find over the slots.
    steps.sort_by(|x, y| x.height.total_cmp(&y.height));
    let mut parent: Vec<usize> = (0..u).collect();
    let mut label: Vec<usize> = (0..u).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let mut out = Vec::with_capacity(steps.len());
    for (k, s) in steps.iter().enumerate() {
        let (ra, rb) = (find(&mut parent, s.a), find(&mut parent, s.b));
        let (la, lb) = (label[ra], label[rb]);
        parent[ra] = rb;
        label[rb] = u + k;
        out.push((la.min(lb), la.max(lb), s.height));
    }
    Ok(out)
}

/// The average-linkage tree over every utterance from the distinct vectors' matrix:
/// `of_utterance[i]` is utterance i's distinct vector. Each group of identical vectors is
/// merged first at height 0 (its utterances in order), then the groups by weighted UPGMA.
pub fn average_linkage_of_groups(
    distinct: &mut [f32],
    of_utterance: &[u32],
) -> Result<Hclust, ClusteringError> {
    let n = of_utterance.len();
    let u = distinct_count(of_utterance);
    if n < 2 {
        return Err(ClusteringError::MatrixSize { observations: n, expected: 0, found: 0 });
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); u];
    for (i, &g) in of_utterance.iter().enumerate() {
        members[g as usize].push(i);
    }
    let sizes: Vec<usize> = members.iter().map(Vec::len).collect();
    let steps = weighted_average_steps(distinct, &sizes)?;
    // Labels over all utterances as kodama gives them: < n an utterance, n + k step k.
    let mut pairs: Vec<(usize, usize)> = Vec::with_capacity(n - 1);
    let mut heights: Vec<f64> = Vec::with_capacity(n - 1);
    let mut node_of_group = vec![0usize; u];
    for (g, m) in members.iter().enumerate() {
        let mut node = m[0];
        for &next in &m[1..] {
            pairs.push((node.min(next), node.max(next)));
            heights.push(0.0);
            node = n + pairs.len() - 1;
        }
        node_of_group[g] = node;
    }
    let zero = pairs.len();
    for (a, b, h) in steps {
        let map = |l: usize| if l < u { node_of_group[l] } else { n + zero + (l - u) };
        let (a, b) = (map(a), map(b));
        pairs.push((a.min(b), a.max(b)));
        heights.push(h);
    }
    let r_entry = |label: usize| {
        let label = label as i64;
        let n = n as i64;
        if label < n { -(label + 1) } else { label - n + 1 }
    };
    let merge = pairs.iter().map(|&(a, b)| [r_entry(a), r_entry(b)]).collect();
    Hclust::new(merge, heights)
}

fn distinct_count(of_utterance: &[u32]) -> usize {
    of_utterance.iter().map(|&g| g as usize + 1).max().unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clustering::linkage::average_linkage;

    /// Points on a line with duplicates: the tree over groups equals kodama's over all points.
    #[test]
    fn equals_average_linkage_over_every_point() {
        let points = [0.0f32, 1.0, 0.0, 3.0, 7.0, 1.0, 8.5, 0.0, 3.0];
        let mut distinct: Vec<f32> = Vec::new();
        let mut of: Vec<u32> = Vec::new();
        for p in points {
            match distinct.iter().position(|&q| q == p) {
                Some(g) => of.push(g as u32),
                None => {
                    distinct.push(p);
                    of.push(distinct.len() as u32 - 1);
                }
            }
        }
        let pairwise = |xs: &[f32]| {
            let mut d = Vec::new();
            for i in 0..xs.len() {
                for j in i + 1..xs.len() {
                    d.push((xs[i] - xs[j]).abs());
                }
            }
            d
        };
        let mut full = pairwise(&points);
        let all = average_linkage(&mut full, points.len()).unwrap();
        let mut groups = pairwise(&distinct);
        let ours = average_linkage_of_groups(&mut groups, &of).unwrap();
        // The same heights, and after the height-0 merges the same clusters at each height.
        for (h, e) in ours.height().iter().zip(all.height()) {
            assert!((h - e).abs() < 1e-6, "{h} vs {e}");
        }
        let cut = |t: &Hclust, k: usize| cut_members(t, k);
        for k in 1..=distinct.len() {
            assert_eq!(cut(&ours, k), cut(&all, k), "{k} clusters");
        }
    }

    /// The k clusters left when the last k − 1 merges are undone, each sorted, in order.
    fn cut_members(t: &Hclust, k: usize) -> Vec<Vec<usize>> {
        let n = t.observations();
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(parent: &mut [usize], mut x: usize) -> usize {
            while parent[x] != x {
                x = parent[x];
            }
            x
        }
        let mut leaf_of_step = vec![0; n - 1];
        for (s, row) in t.merge().iter().enumerate().take(n - k) {
            let leaf =
                |e: i64| if e < 0 { (-e - 1) as usize } else { leaf_of_step[e as usize - 1] };
            let (x, y) = (leaf(row[0]), leaf(row[1]));
            let (rx, ry) = (find(&mut parent, x), find(&mut parent, y));
            parent[rx] = ry;
            leaf_of_step[s] = x;
        }
        let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
        for i in 0..n {
            let r = find(&mut parent, i);
            groups.entry(r).or_default().push(i);
        }
        let mut out: Vec<Vec<usize>> = groups.into_values().collect();
        out.sort();
        out
    }

    /// 120 random points in 4-D (no tied distances), each 1–4 times: the same heights and the
    /// same partition at every number of clusters as kodama over all 300-odd points.
    #[test]
    fn equals_average_linkage_over_every_point_without_ties() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(24);
        let distinct: Vec<[f64; 4]> =
            (0..120).map(|_| std::array::from_fn(|_| rng.random::<f64>())).collect();
        let mut of: Vec<u32> = Vec::new();
        for g in 0..distinct.len() {
            for _ in 0..rng.random_range(1..=4) {
                of.push(g as u32);
            }
        }
        // Interleave the copies so groups are not contiguous.
        for i in (1..of.len()).rev() {
            of.swap(i, rng.random_range(0..=i));
        }
        let dist = |a: &[f64; 4], b: &[f64; 4]| {
            a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt() as f32
        };
        let mut full = Vec::new();
        for i in 0..of.len() {
            for j in i + 1..of.len() {
                full.push(dist(&distinct[of[i] as usize], &distinct[of[j] as usize]));
            }
        }
        let mut groups = Vec::new();
        for i in 0..distinct.len() {
            for j in i + 1..distinct.len() {
                groups.push(dist(&distinct[i], &distinct[j]));
            }
        }
        let all = average_linkage(&mut full, of.len()).unwrap();
        let ours = average_linkage_of_groups(&mut groups, &of).unwrap();
        for (h, e) in ours.height().iter().zip(all.height()) {
            assert!((h - e).abs() < 1e-5, "{h} vs {e}");
        }
        for k in 1..=distinct.len() {
            assert_eq!(cut_members(&ours, k), cut_members(&all, k), "{k} clusters");
        }
    }

    #[test]
    fn refuses_a_malformed_matrix() {
        assert!(weighted_average_steps(&mut [1.0; 2], &[1, 1, 1]).is_err());
        assert!(weighted_average_steps(&mut [f32::NAN], &[1, 2]).is_err());
        assert!(average_linkage_of_groups(&mut [], &[0]).is_err());
    }
}
