//! The weighted chain against kodama over every point and against the plain condensed chain.

use super::*;
use crate::clustering::distances::condensed_index;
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
    let groups = pairwise(&distinct);
    let ours = average_linkage_of_groups(&groups, &of).unwrap();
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
        let leaf = |e: i64| if e < 0 { (-e - 1) as usize } else { leaf_of_step[e as usize - 1] };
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
    let ours = average_linkage_of_groups(&groups, &of).unwrap();
    for (h, e) in ours.height().iter().zip(all.height()) {
        assert!((h - e).abs() < 1e-5, "{h} vs {e}");
    }
    for k in 1..=distinct.len() {
        assert_eq!(cut_members(&ours, k), cut_members(&all, k), "{k} clusters");
    }
}

/// The chain as first written (issue 24), on the condensed matrix itself: what the square
/// version must give step for step, ties included.
fn condensed_steps(condensed: &mut [f32], sizes: &[usize]) -> Vec<(usize, usize, f64)> {
    let u = sizes.len();
    let d = |m: &[f32], i: usize, j: usize| {
        let (i, j) = if i < j { (i, j) } else { (j, i) };
        m[condensed_index(u, i, j)]
    };
    let mut size: Vec<f64> = sizes.iter().map(|&s| s as f64).collect();
    let mut active = vec![true; u];
    let mut steps: Vec<Step> = Vec::new();
    let mut chain: Vec<usize> = Vec::new();
    let mut first_active = 0;
    while steps.len() + 1 < u {
        if chain.is_empty() {
            while !active[first_active] {
                first_active += 1;
            }
            chain.push(first_active);
        }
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
    named(steps, u)
}

/// The square version's merges (by slot, before naming), compacted or not, are the condensed
/// version's on matrices full of ties (distances from a handful of values) and on tie-free ones.
#[test]
fn the_square_chain_is_the_condensed_chain() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2024);
    for round in 0..60 {
        // Some past the 64-row blocks `square` fills in parallel.
        let u = if round % 5 == 0 { rng.random_range(65..=200) } else { rng.random_range(2..=40) };
        let levels = if round % 3 == 0 { 1_000_000 } else { rng.random_range(1..=4) };
        let condensed: Vec<f32> =
            (0..condensed_len(u)).map(|_| rng.random_range(0..levels) as f32 / 4.0).collect();
        let sizes: Vec<usize> = (0..u).map(|_| rng.random_range(1..=5)).collect();
        let bits = |steps: Vec<(usize, usize, f64)>| -> Vec<(usize, usize, u64)> {
            steps.into_iter().map(|(a, b, h)| (a, b, h.to_bits())).collect()
        };
        let reference = bits(condensed_steps(&mut condensed.clone(), &sizes));
        let square = weighted_average_steps(&condensed, &sizes).unwrap();
        assert_eq!(bits(square), reference, "round {round}, u = {u}, levels {levels}");
        // Compacted whenever half the width has merged away, down to two slots.
        let compacted = chain_steps(&condensed, &sizes, 2).unwrap();
        assert_eq!(bits(compacted), reference, "compacted: round {round}, u = {u}");
    }
}

#[test]
fn refuses_a_malformed_matrix() {
    assert!(weighted_average_steps(&[1.0; 2], &[1, 1, 1]).is_err());
    assert!(weighted_average_steps(&[f32::NAN], &[1, 2]).is_err());
    assert!(average_linkage_of_groups(&[], &[0]).is_err());
}
