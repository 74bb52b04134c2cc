//! A port of `fuzzysearch.find_near_matches(subsequence, sequence,
//! max_l_dist=k)` (fuzzysearch 0.8.1, the package the authors used), over any
//! sequence of comparable items: the same search algorithm it picks for the
//! parameters, the same candidate matches, the same consolidation.
//!
//! fuzzysearch's searches are not "every substring within distance k": each
//! yields the matches its candidate bookkeeping happens to reach, sometimes
//! with a distance above the true Levenshtein distance, so the port follows
//! each algorithm step for step. Consolidation then keeps, for every group of
//! overlapping matches, the one with the smallest distance and then the
//! greatest length. Where several tie, fuzzysearch takes whichever its hash
//! set yields first, which changes from run to run with Python's hash seed;
//! this port takes the one its search found first, a choice fuzzysearch can
//! make, and otherwise never differs from it.

use serde::Serialize;

use super::ngram;

/// One approximate occurrence: `text[start..end]` is within `dist` edits of
/// the pattern (as fuzzysearch counts them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub struct FuzzyMatch {
    pub start: usize,
    pub end: usize,
    pub dist: usize,
}

impl FuzzyMatch {
    pub(super) fn new(start: usize, end: usize, dist: usize) -> FuzzyMatch {
        FuzzyMatch { start, end, dist }
    }
}

/// `find_near_matches(pattern, text, max_l_dist=max_l_dist)` with only the
/// Levenshtein limit given. An empty pattern has no matches (fuzzysearch
/// raises an error for it).
pub fn find_near_matches<T: PartialEq>(
    pattern: &[T],
    text: &[T],
    max_l_dist: usize,
) -> Vec<FuzzyMatch> {
    let mut out = Vec::new();
    let mut scratch = Scratch::default();
    find_near_matches_into(pattern, text, max_l_dist, &mut scratch, &mut out);
    out
}

/// Reusable buffers of the linear search, so a caller looping over many pairs
/// allocates nothing per pair.
#[derive(Default)]
pub struct Scratch {
    raw: Vec<FuzzyMatch>,
    candidates: Vec<Candidate>,
    next: Vec<Candidate>,
}

/// [`find_near_matches`] writing into `out` (cleared first).
pub fn find_near_matches_into<T: PartialEq>(
    pattern: &[T],
    text: &[T],
    max_l_dist: usize,
    scratch: &mut Scratch,
    out: &mut Vec<FuzzyMatch>,
) {
    out.clear();
    if pattern.is_empty() {
        return;
    }
    if max_l_dist == 0 {
        // ExactSearch: every occurrence, not consolidated.
        let found = |i| out.push(FuzzyMatch::new(i, i + pattern.len(), 0));
        exact(pattern, text, 0, text.len() as isize, found);
        return;
    }
    scratch.raw.clear();
    if max_l_dist >= pattern.len() {
        // Every empty slice is a match; none overlaps another.
        out.extend((0..=text.len()).map(|i| FuzzyMatch::new(i, i, pattern.len())));
        return;
    }
    if pattern.len() / (max_l_dist + 1) >= 3 {
        ngram::search(pattern, text, max_l_dist, &mut scratch.raw);
    } else {
        linear(pattern, text, max_l_dist, scratch);
    }
    consolidate(&mut scratch.raw, out);
}

/// `search_exact` on a list: starts of `pattern` in `text[start..end]`, found
/// with `list.index(first, start, end - (len - 1))` as fuzzysearch does.
pub(super) fn exact<T: PartialEq>(
    pattern: &[T],
    text: &[T],
    start: usize,
    end: isize,
    mut found: impl FnMut(usize),
) {
    let len = text.len() as isize;
    let start = start.min(text.len());
    let end = end.clamp(start as isize, len);
    // Python normalises a negative stop index from the end of the list.
    let mut stop = end - (pattern.len() as isize - 1);
    if stop < 0 {
        stop = (stop + len).max(0);
    }
    let stop = stop as usize;
    let mut from = start;
    while from < stop {
        let Some(offset) = text[from..stop].iter().position(|t| *t == pattern[0]) else {
            return;
        };
        let first = from + offset;
        from = first + 1;
        // Past the end Python would raise; no match can lie there.
        if pattern[1..].iter().enumerate().all(|(j, p)| text.get(first + 1 + j) == Some(p)) {
            found(first);
        }
    }
}

#[derive(Clone, Copy)]
struct Candidate {
    start: usize,
    subseq_index: usize,
    dist: usize,
}

/// `find_near_matches_levenshtein_linear_programming`, yields in its order.
fn linear<T: PartialEq>(pattern: &[T], text: &[T], k: usize, scratch: &mut Scratch) {
    let n = pattern.len();
    let Scratch { raw, candidates, next } = scratch;
    candidates.clear();
    let heads = &pattern[..(k + 1).min(n)];
    for (index, item) in text.iter().enumerate() {
        next.clear();
        if let Some(first) = heads.iter().position(|p| p == item) {
            if first + 1 == n {
                raw.push(FuzzyMatch::new(index, index + 1, first));
            } else {
                next.push(Candidate { start: index, subseq_index: first + 1, dist: first });
            }
        }
        for &cand in candidates.iter() {
            if pattern[cand.subseq_index] == *item {
                if cand.subseq_index + 1 == n {
                    raw.push(FuzzyMatch::new(cand.start, index + 1, cand.dist));
                } else {
                    next.push(Candidate { subseq_index: cand.subseq_index + 1, ..cand });
                }
                continue;
            }
            if cand.dist == k {
                continue;
            }
            // Skip a text item.
            next.push(Candidate { dist: cand.dist + 1, ..cand });
            // Skip both a text item and a pattern item.
            if index + 1 < text.len() && cand.subseq_index + 1 < n {
                next.push(Candidate {
                    dist: cand.dist + 1,
                    subseq_index: cand.subseq_index + 1,
                    ..cand
                });
            }
            // Skip pattern items up to the next one equal to this text item.
            for skipped in 1..=(k - cand.dist) {
                let at = cand.subseq_index + skipped;
                if at == n {
                    raw.push(FuzzyMatch::new(cand.start, index + 1, cand.dist + skipped));
                    break;
                }
                if pattern[at] == *item {
                    if at + 1 == n {
                        raw.push(FuzzyMatch::new(cand.start, index + 1, cand.dist + skipped));
                    } else {
                        next.push(Candidate {
                            start: cand.start,
                            subseq_index: at + 1,
                            dist: cand.dist + skipped,
                        });
                    }
                    break;
                }
            }
        }
        std::mem::swap(candidates, next);
    }
    for cand in candidates.iter() {
        let dist = cand.dist + n - cand.subseq_index;
        if dist <= k {
            raw.push(FuzzyMatch::new(cand.start, text.len(), dist));
        }
    }
}

/// `consolidate_overlapping_matches`: the best match of every group of
/// overlapping matches, sorted. `raw` is in the order the search yielded it.
fn consolidate(raw: &mut [FuzzyMatch], out: &mut Vec<FuzzyMatch>) {
    // Groups are the connected components of "shares a position", which a
    // sweep in start order finds; a stable sort keeps the yield order within
    // equal starts, and the first-yielded of tied best matches is found by
    // comparing yield positions, kept in `order`.
    let mut order: Vec<usize> = (0..raw.len()).collect();
    order.sort_by_key(|&i| raw[i].start);
    let mut i = 0;
    while i < order.len() {
        let mut group_end = raw[order[i]].end;
        let mut best = order[i];
        let mut j = i + 1;
        while j < order.len() && raw[order[j]].start < group_end {
            let m = order[j];
            group_end = group_end.max(raw[m].end);
            if better(&raw[m], m, &raw[best], best) {
                best = m;
            }
            j += 1;
        }
        out.push(raw[best]);
        i = j;
    }
    out.sort();
}

/// Smaller distance, then longer, then found first.
fn better(a: &FuzzyMatch, a_at: usize, b: &FuzzyMatch, b_at: usize) -> bool {
    let key = |m: &FuzzyMatch, at: usize| (m.dist, std::cmp::Reverse(m.end - m.start), at);
    key(a, a_at) < key(b, b_at)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn find(pattern: &str, text: &str, k: usize) -> Vec<(usize, usize, usize)> {
        let p: Vec<char> = pattern.chars().collect();
        let t: Vec<char> = text.chars().collect();
        find_near_matches(&p, &t, k).into_iter().map(|m| (m.start, m.end, m.dist)).collect()
    }

    #[test]
    fn follows_fuzzysearch() {
        // Reference: fuzzysearch 0.8.1 on lists of one-letter strings.
        assert_eq!(find("PATTERN", "---PATERN---", 1), [(3, 9, 1)]);
        assert_eq!(find("ab", "xabyab", 0), [(1, 3, 0), (4, 6, 0)]);
        assert_eq!(find("ab", "xaby", 2), [(0, 0, 2), (1, 1, 2), (2, 2, 2), (3, 3, 2), (4, 4, 2)]);
        assert_eq!(find("ab", "", 1), []);
        assert_eq!(find("", "abc", 1), []);
        assert_eq!(find("abcdefg", "axyzw", 0), []);
    }
}
