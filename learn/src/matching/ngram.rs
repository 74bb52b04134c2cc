//! fuzzysearch's n-gram search (`find_near_matches_levenshtein_ngrams` with
//! its pure-Python expansions), which it picks when the pattern holds at
//! least three items per allowed edit. The paper's limit of 19/30 edits per
//! token never gets there, but the port covers every limit.

use super::fuzzy::{FuzzyMatch, exact};

/// Raw matches in the order fuzzysearch yields them.
pub(super) fn search<T: PartialEq>(pattern: &[T], text: &[T], k: usize, raw: &mut Vec<FuzzyMatch>) {
    let n = pattern.len();
    let m = text.len();
    let ngram_len = n / (k + 1);
    let mut ngram_start = 0;
    while ngram_start + ngram_len <= n {
        let ngram_end = ngram_start + ngram_len;
        let before_reversed: Vec<&T> = pattern[..ngram_start].iter().rev().collect();
        let after: Vec<&T> = pattern[ngram_end..].iter().collect();
        let start_index = ngram_start.saturating_sub(k);
        let end_index = (m as isize).min(m as isize - n as isize + (ngram_end + k) as isize);
        let mut hits = Vec::new();
        exact(&pattern[ngram_start..ngram_end], text, start_index, end_index, |i| hits.push(i));
        for index in hits {
            let right_text: Vec<&T> = slice(text, index + ngram_len, index + n + k - ngram_start);
            let Some((dist_right, right_size)) = expand(&after, &right_text, k) else {
                continue;
            };
            let left_from =
                (index as isize - ngram_start as isize - (k - dist_right) as isize).max(0);
            let mut left_text: Vec<&T> = slice(text, left_from as usize, index);
            left_text.reverse();
            let Some((dist_left, left_size)) = expand(&before_reversed, &left_text, k - dist_right)
            else {
                continue;
            };
            raw.push(FuzzyMatch::new(
                index - left_size,
                index + ngram_len + right_size,
                dist_left + dist_right,
            ));
        }
        ngram_start += ngram_len;
    }
}

/// Python's `text[from:to]` for non-negative bounds.
fn slice<T>(text: &[T], from: usize, to: usize) -> Vec<&T> {
    let to = to.min(text.len());
    if from >= to { Vec::new() } else { text[from..to].iter().collect() }
}

/// `_expand`: the best (distance, length) of a match of `pattern` at the start
/// of `text`, or `None` above `k`.
fn expand<T: PartialEq>(pattern: &[&T], text: &[&T], k: usize) -> Option<(usize, usize)> {
    if pattern.len() > (k * 2).max(10) {
        expand_long(pattern, text, k)
    } else {
        expand_short(pattern, text, k)
    }
}

fn expand_short<T: PartialEq>(pattern: &[&T], text: &[&T], k: usize) -> Option<(usize, usize)> {
    let n = pattern.len();
    if n == 0 {
        return Some((0, 0));
    }
    let mut scores: Vec<usize> = (1..=n).collect();
    let mut min_score = n;
    let mut min_score_idx: isize = -1;
    for (seq_index, item) in text.iter().enumerate() {
        let mut a = seq_index;
        let mut c = a + 1;
        for (p, score) in pattern.iter().zip(scores.iter_mut()) {
            let b = *score;
            c = (a + usize::from(p != item)).min(b + 1).min(c + 1);
            *score = c;
            a = b;
        }
        if c <= min_score {
            min_score = c;
            min_score_idx = seq_index as isize;
        } else if scores.iter().min().is_some_and(|&s| s >= min_score) {
            break;
        }
    }
    (min_score <= k).then_some((min_score, (min_score_idx + 1) as usize))
}

fn expand_long<T: PartialEq>(pattern: &[&T], text: &[&T], k: usize) -> Option<(usize, usize)> {
    let n = pattern.len();
    if n == 0 {
        return Some((0, 0));
    }
    let mut scores: Vec<usize> = (1..=n).collect();
    let mut min_score = n;
    let mut min_score_idx: isize = -1;
    let mut max_good_score = k;
    let mut new_range_start: Option<usize> = Some(0);
    let mut new_range_end: isize = n as isize - 1;
    for (seq_index, item) in text.iter().enumerate() {
        let range_start = new_range_start.unwrap_or(0);
        let range_end = n.min((new_range_end + 1).max(0) as usize);
        let mut a = seq_index;
        let mut c = a + 1;
        if c <= max_good_score {
            new_range_start = Some(0);
            new_range_end = 0;
        } else {
            new_range_start = None;
            new_range_end = -1;
        }
        for subseq_index in range_start..range_end {
            let b = scores[subseq_index];
            c = (a + usize::from(pattern[subseq_index] != *item)).min(b + 1).min(c + 1);
            scores[subseq_index] = c;
            a = b;
            if c <= max_good_score {
                if new_range_start.is_none() {
                    new_range_start = Some(subseq_index);
                }
                new_range_end =
                    new_range_end.max((subseq_index + 1 + (max_good_score - c)) as isize);
            }
        }
        if new_range_start.is_none() {
            break;
        }
        if range_end == n && c <= min_score {
            min_score = c;
            min_score_idx = seq_index as isize;
            if min_score < max_good_score {
                max_good_score = min_score;
            }
        }
    }
    (min_score <= k).then_some((min_score, (min_score_idx + 1) as usize))
}
