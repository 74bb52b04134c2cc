//! Average linkage over *distinct* utterance vectors with their multiplicities (issue 24): the
//! utterances are highly redundant (20,000 of the authors' have 6,773 distinct vectors), and
//! average linkage over all of them first merges every group of identical vectors at height 0;
//! after that, the distance between two clusters is the mean over utterance pairs, which is
//! the multiplicity-weighted mean over distinct pairs. So the tree over all utterances is the
//! height-0 merges of each group followed by weighted UPGMA over the groups — computed here
//! with Müllner's nearest-neighbour chain on the distinct matrix alone, so memory grows with
//! the square of the distinct vectors, not of the utterances. kodama (used for the unweighted
//! tree, `linkage.rs`) has no initial cluster sizes, hence this file.

use rayon::prelude::*;

use super::distances::{condensed_index, condensed_len};
use super::error::ClusteringError;
use super::linkage::Hclust;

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

/// The smallest `row[c] + dead[c]` (∞ when empty), in eight lanes so that it vectorises.
fn row_min(row: &[f32], dead: &[f32]) -> f32 {
    let mut lanes = [f32::INFINITY; 8];
    let (rows, deads) = (row.chunks_exact(8), dead.chunks_exact(8));
    let rest = rows.remainder().iter().zip(deads.remainder()).map(|(v, d)| v + d);
    for (chunk, mask) in rows.zip(deads) {
        for ((lane, &v), &d) in lanes.iter_mut().zip(chunk).zip(mask) {
            let v = v + d;
            *lane = if v < *lane { v } else { *lane };
        }
    }
    rest.chain(lanes).fold(f32::INFINITY, |m, v| if v < m { v } else { m })
}

/// The u × u matrix of `condensed` (∞ on the diagonal), filled in blocks of rows in parallel:
/// a block's lower triangle reads, for each earlier row, one contiguous run of the condensed
/// matrix, and writes columns of rows that stay in cache.
fn square(condensed: &[f32], u: usize) -> Vec<f32> {
    const BLOCK: usize = 64;
    let start = |i: usize| condensed_index(u, i, i + 1);
    let mut m = vec![0.0_f32; u * u];
    prefer_huge_pages(&mut m);
    m.par_chunks_mut(BLOCK * u).enumerate().for_each(|(b, rows)| {
        let first = b * BLOCK;
        let count = rows.len() / u;
        for i in 0..first + count {
            // Row i's pairs with the block's rows j > i: condensed[start(i) + j - i - 1].
            for r in first.max(i + 1) - first..count {
                let j = first + r;
                rows[r * u + i] = condensed[start(i) + j - i - 1];
            }
        }
        for r in 0..count {
            let i = first + r;
            rows[r * u + i] = f32::INFINITY;
            if i + 1 < u {
                let from = start(i);
                rows[r * u + i + 1..(r + 1) * u]
                    .copy_from_slice(&condensed[from..from + u - i - 1]);
            }
        }
    });
    m
}

/// Brings row `a` of the square copy up to date: each live row that changed after `a` was
/// last made current holds the distance to `a` (a column entry) that `a`'s row lacks. `log[t]`
/// is the row recomputed by merge t + 1, so the rows to read are the log since `synced[a]`,
/// each at its latest change only.
fn pull(
    m: &mut [f32],
    u: usize,
    a: usize,
    log: &[u32],
    changed: &[u32],
    synced: &mut [u32],
    dead: &[f32],
) {
    let now = log.len() as u32;
    for t in synced[a]..now {
        let c = log[t as usize] as usize;
        if changed[c] == t + 1 && dead[c] == 0.0 && c != a {
            m[a * u + c] = m[c * u + a];
        }
    }
    synced[a] = now;
}

/// Asks Linux to back `buffer` — a fresh allocation, before its first write — with
/// transparent huge pages where this machine leaves them to `madvise`: the square copy is
/// hundreds of megabytes, and faulting it in 4 KiB pages was a third of the linkage's time.
#[cfg(target_os = "linux")]
fn prefer_huge_pages(buffer: &mut [f32]) {
    const HUGE: usize = 2 << 20;
    let start = buffer.as_mut_ptr() as usize;
    let end = start + std::mem::size_of_val(buffer);
    let aligned = start.next_multiple_of(HUGE);
    let length = end.saturating_sub(aligned) / HUGE * HUGE;
    if length > 0 {
        // SAFETY: [aligned, aligned + length) lies inside `buffer`, which is borrowed mutably
        // here; MADV_HUGEPAGE changes only how the kernel backs those pages, not their contents,
        // and a refusal (an error return) leaves them as they were.
        unsafe {
            libc::madvise(aligned as *mut libc::c_void, length, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn prefer_huge_pages(_: &mut [f32]) {}

/// Weighted average linkage (UPGMA) of `condensed` over `sizes.len()` clusters whose initial
/// sizes are `sizes`. The steps in kodama's convention: sorted by height (stably), the lower
/// label first, labels below `u` the initial clusters and `u + k` the cluster of step k.
///
/// Müllner's nearest-neighbour chain on a square copy of the matrix (u² f32, twice the
/// condensed bytes; ∞ on the diagonal) and a row that is ∞ at merged-away slots: each
/// nearest-neighbour search is one contiguous, vectorised pass over a row plus that mask, and
/// each update one pass over two rows — instead of a strided walk through the condensed
/// matrix per search. The copy is kept symmetric lazily ([`pull`]): a row reads the column
/// entries it lacks only when it is next read whole; and it asks for huge pages. The chain, its tie
/// rule and the arithmetic are those of the plain condensed version (kept in the tests, which
/// check both give the same steps).
pub fn weighted_average_steps(
    condensed: &[f32],
    sizes: &[usize],
) -> Result<Vec<(usize, usize, f64)>, ClusteringError> {
    let u = sizes.len();
    check_matrix(condensed, u)?;
    let mut m = square(condensed, u);
    let mut size: Vec<f64> = sizes.iter().map(|&s| s as f64).collect();
    // 0 for a live slot, ∞ for one merged away: added to a row, it hides the dead ones.
    let mut dead = vec![0.0_f32; u];
    // The copy is kept symmetric lazily: entry (a, c) of row a is current when row a was
    // recomputed or brought up to date after row c last changed. `changed[c]`: the merge
    // count when row c was last recomputed (0: never); `synced[a]`: when row a was last made
    // current. A row is brought up to date (`pull`) only when it is read whole — searched or
    // merged — from the rows that changed since, one read each, instead of every merge writing
    // its new distances into every live row's column.
    let mut changed = vec![0_u32; u];
    let mut synced = vec![0_u32; u];
    let mut log: Vec<u32> = Vec::with_capacity(u);
    let mut steps: Vec<Step> = Vec::with_capacity(u.saturating_sub(1));
    let mut chain: Vec<usize> = Vec::new();
    let mut first_active = 0;
    while steps.len() + 1 < u {
        if chain.is_empty() {
            while dead[first_active] != 0.0 {
                first_active += 1;
            }
            chain.push(first_active);
        }
        // Grow the chain until its last two are each other's nearest neighbours; on ties the
        // previous link of the chain is kept (which is what makes the chain terminate), and
        // otherwise the lowest slot at the minimum.
        let (a, b, height) = loop {
            let a = chain[chain.len() - 1];
            pull(&mut m, u, a, &log, &changed, &mut synced, &dead);
            let row = &m[a * u..(a + 1) * u];
            let min = row_min(row, &dead);
            let previous = (chain.len() >= 2).then(|| chain[chain.len() - 2]);
            if let Some(p) = previous.filter(|&p| row[p] <= min) {
                chain.truncate(chain.len() - 2);
                break (a, p, f64::from(min));
            }
            let best = row.iter().zip(&dead).position(|(&v, &d)| v + d == min).unwrap_or(a);
            chain.push(best);
        };
        // The merged cluster lives on in the slot of the higher index: its row is the
        // size-weighted mean of the two rows (∞ stays ∞ on the diagonal; dead slots' entries
        // are hidden by the mask), mirrored into the live rows' columns.
        let (gone, keep) = if a < b { (a, b) } else { (b, a) };
        let (sg, sk) = (size[gone], size[keep]);
        pull(&mut m, u, gone, &log, &changed, &mut synced, &dead);
        pull(&mut m, u, keep, &log, &changed, &mut synced, &dead);
        let (low, high) = m.split_at_mut(keep * u);
        let (gone_row, keep_row) = (&low[gone * u..(gone + 1) * u], &mut high[..u]);
        for (k, &g) in keep_row.iter_mut().zip(gone_row) {
            *k = ((sg * f64::from(g) + sk * f64::from(*k)) / (sg + sk)) as f32;
        }
        keep_row[keep] = f32::INFINITY;
        log.push(keep as u32);
        let now = log.len() as u32;
        (changed[keep], synced[keep]) = (now, now);
        dead[gone] = f32::INFINITY;
        size[keep] = sg + sk;
        steps.push(Step { a, b, height });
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
