//! The authors' filtering and selection of candidate matches (paper §4.2.3,
//! "matches with non-matching numbers" and "overlapping matches"), and the
//! replacement of the chosen mentions by attribute symbols.

use super::{FuzzyMatch, Mention};
use crate::shop::Cell;

/// `contains_digit`: a character with a numeric value (Python's `isdigit`
/// rejects a few of these, such as `½`, which no product value contains).
fn contains_digit(token: &str) -> bool {
    token.chars().any(char::is_numeric)
}

/// Drops a match when a token with a digit is on one side only: every such
/// value token must occur among the matched tokens and vice versa.
fn numbers_agree(value: &[String], matched: &[String]) -> bool {
    value.iter().filter(|t| contains_digit(t)).all(|t| matched.contains(t))
        && matched.iter().filter(|t| contains_digit(t)).all(|t| value.contains(t))
}

/// Chooses the mentions among the candidates, given in search order with the
/// tokens of their value: smallest distance, then the longest matched text in
/// characters, then the earliest candidate; overlaps with a chosen mention are
/// rejected. The authors' loop takes the best remaining candidate each round,
/// which is this stable sort followed by one pass.
pub(super) fn select(
    candidates: &[(Cell, &[String], FuzzyMatch)],
    tokens: &[String],
) -> Vec<Mention> {
    let mut kept: Vec<(usize, &Cell, &FuzzyMatch)> = candidates
        .iter()
        .filter(|(_, value, m)| {
            m.end <= tokens.len() && numbers_agree(value, &tokens[m.start..m.end])
        })
        .map(|(cell, _, m)| (text_chars(&tokens[m.start..m.end]), cell, m))
        .collect();
    kept.sort_by_key(|&(chars, _, m)| (m.dist, std::cmp::Reverse(chars)));
    let mut chosen: Vec<Mention> = Vec::new();
    for (_, &cell, m) in kept {
        if chosen.iter().any(|c| m.start < c.end && c.start < m.end) {
            continue;
        }
        chosen.push(Mention {
            cell,
            start: m.start,
            end: m.end,
            distance: m.dist,
            text: tokens[m.start..m.end].join(" "),
        });
    }
    chosen.sort_by_key(|m| m.start);
    chosen
}

/// Characters of the matched tokens joined by single spaces.
fn text_chars(tokens: &[String]) -> usize {
    tokens.iter().map(|t| t.chars().count()).sum::<usize>() + tokens.len().saturating_sub(1)
}

/// The tokens with every mention replaced by its attribute symbol. Mentions
/// must not overlap (those of [`super::Matcher::find`] never do); any that do,
/// or that reach past the tokens, are left out.
pub fn replace_with_symbols(tokens: &[String], mentions: &[Mention]) -> Vec<String> {
    let mut sorted: Vec<&Mention> = mentions.iter().collect();
    sorted.sort_by_key(|m| std::cmp::Reverse(m.start));
    let mut out = tokens.to_vec();
    let mut limit = tokens.len();
    for m in sorted {
        if m.start >= m.end || m.end > limit {
            continue;
        }
        out.splice(m.start..m.end, [m.cell.attribute.symbol()]);
        limit = m.start;
    }
    out
}
