//! Average linkage over *distinct* utterance vectors with their multiplicities (issue 24): the
//! utterances are highly redundant (20,000 of the authors' have 6,773 distinct vectors), and
//! average linkage over all of them first merges every group of identical vectors at height 0;
//! after that, the distance between two clusters is the mean over utterance pairs, which is
//! the multiplicity-weighted mean over distinct pairs. So the tree over all utterances is the
//! height-0 merges of each group followed by weighted UPGMA over the groups — computed here
//! with Müllner's nearest-neighbour chain on the distinct matrix alone, so memory grows with
//! the square of the distinct vectors, not of the utterances. kodama (used for the unweighted
//! tree, `linkage.rs`) has no initial cluster sizes, hence this file.

use super::distances::condensed_len;
use super::error::ClusteringError;
use super::linkage::Hclust;
use square::Square;

mod square;

/// One agglomeration of the chain: the two clusters (by a leaf slot each), the height.
struct Step {
    a: usize,
    b: usize,
    height: f64,
}

/// Checks `condensed` holds `u`'s pairs, each finite and non-negative.
fn check_matrix(condensed: &[f32], u: usize) -> Result<(), ClusteringError> {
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
    Ok(())
}

/// The smallest `row[c] + dead[c]` and the lowest `c` holding it, in one pass of eight lanes
/// so that it vectorises (each lane keeps its first minimum; the lanes then give the lowest
/// index among their equal minima). `(∞, row.len())` when every entry is ∞.
fn nearest(row: &[f32], dead: &[f32]) -> (f32, usize) {
    let mut best = [f32::INFINITY; 8];
    let mut at = [u32::MAX; 8];
    let (rows, deads) = (row.chunks_exact(8), dead.chunks_exact(8));
    let tail = rows.len() * 8;
    let (rest, rest_dead) = (rows.remainder(), deads.remainder());
    let mut base = [0_u32, 1, 2, 3, 4, 5, 6, 7];
    for (chunk, mask) in rows.zip(deads) {
        for l in 0..8 {
            let v = chunk[l] + mask[l];
            let better = v < best[l];
            best[l] = if better { v } else { best[l] };
            at[l] = if better { base[l] } else { at[l] };
        }
        for b in &mut base {
            *b += 8;
        }
    }
    let mut min = (f32::INFINITY, row.len());
    for (&v, &i) in best.iter().zip(&at) {
        if v < min.0 || (v == min.0 && (i as usize) < min.1) {
            min = (v, i as usize);
        }
    }
    for (k, (&v, &d)) in rest.iter().zip(rest_dead).enumerate() {
        if v + d < min.0 {
            min = (v + d, tail + k);
        }
    }
    min
}

/// Weighted average linkage (UPGMA) of `condensed` over `sizes.len()` clusters whose initial
/// sizes are `sizes`. The steps in kodama's convention: sorted by height (stably), the lower
/// label first, labels below `u` the initial clusters and `u + k` the cluster of step k.
///
/// Müllner's nearest-neighbour chain on a square copy of the matrix ([`Square`]: ∞ on the
/// diagonal, a mask that is ∞ at merged-away slots, kept symmetric lazily and compacted as
/// clusters merge): each nearest-neighbour search is one contiguous, vectorised pass over a
/// row plus that mask, and each update one pass over two rows — instead of a strided walk
/// through the condensed matrix per search. The chain, its tie rule and the arithmetic are
/// those of the plain condensed version (kept in the tests, which check both give the same
/// steps).
pub fn weighted_average_steps(
    condensed: &[f32],
    sizes: &[usize],
) -> Result<Vec<(usize, usize, f64)>, ClusteringError> {
    chain_steps(condensed, sizes, square::COMPACT_FROM)
}

/// [`weighted_average_steps`], compacting the square copy only while it is at least
/// `compact_from` wide (the tests compact small matrices too).
fn chain_steps(
    condensed: &[f32],
    sizes: &[usize],
    compact_from: usize,
) -> Result<Vec<(usize, usize, f64)>, ClusteringError> {
    let u = sizes.len();
    check_matrix(condensed, u)?;
    let mut m = Square::new(condensed, sizes);
    let mut steps: Vec<Step> = Vec::with_capacity(u.saturating_sub(1));
    let mut chain: Vec<usize> = Vec::new();
    while steps.len() + 1 < u {
        if chain.is_empty() {
            chain.push(m.first_live());
        }
        // Grow the chain until its last two are each other's nearest neighbours; on ties the
        // previous link of the chain is kept (which is what makes the chain terminate), and
        // otherwise the lowest slot at the minimum (the compaction keeps the slots' order).
        let (a, b, height) = loop {
            let a = chain[chain.len() - 1];
            let (row, dead) = m.current_row(a);
            let (min, best) = nearest(row, dead);
            let previous = (chain.len() >= 2).then(|| chain[chain.len() - 2]);
            if let Some(p) = previous.filter(|&p| row[p] <= min) {
                chain.truncate(chain.len() - 2);
                break (a, p, f64::from(min));
            }
            chain.push(best);
        };
        let (slot_a, slot_b) = (m.slot(a), m.slot(b));
        m.merge(a, b);
        steps.push(Step { a: slot_a, b: slot_b, height });
        m.compact(&mut chain, compact_from);
    }
    Ok(named(steps, u))
}

/// The chain's steps sorted by height (stably: a chain never records a merge before the merges
/// inside it at the same height), then named as kodama names them, through a union-find over
/// the slots.
fn named(mut steps: Vec<Step>, u: usize) -> Vec<(usize, usize, f64)> {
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
    out
}

/// The average-linkage tree over every utterance from the distinct vectors' matrix:
/// `of_utterance[i]` is utterance i's distinct vector. Each group of identical vectors is
/// merged first at height 0 (its utterances in order), then the groups by weighted UPGMA.
pub fn average_linkage_of_groups(
    distinct: &[f32],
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
mod tests;
