//! Sentence boundaries exactly as NLTK 3.4.5's `sent_tokenize` (Punkt, English
//! model) draws them in lower-cased text: the authors tokenised with
//! `nltk.word_tokenize`, which splits sentences first, and only a sentence's
//! last period becomes its own token. So "silver. it" and "e.g. beach" split
//! (`e.g` is no abbreviation of the English model) while "102400. you" and
//! "mr. smith" do not.
//!
//! This is a port of `PunktSentenceTokenizer.span_tokenize` (period contexts,
//! the two annotation passes, boundary realignment). The English model enters
//! through [`super::punkt_english`]; its orthographic statistics matter only
//! for the cases listed there, because every input here is lower-cased first.

use super::punkt_annotation::{NON_WORD, SENT_END, contains_sentence_break};
use super::pyclass::is_space;

/// Closing punctuation that realignment moves into the previous sentence.
const CLOSERS: &[char] = &['"', '\'', ')', ']', '}'];

/// Splits `text` into sentences (char ranges are kept as `&str` slices).
pub fn sentences(text: &str) -> Vec<&str> {
    let chars: Vec<char> = text.chars().collect();
    // Byte offset of every char index, plus the end.
    let mut bytes: Vec<usize> = text.char_indices().map(|(b, _)| b).collect();
    bytes.push(text.len());
    realign(&chars, &slices(&chars))
        .into_iter()
        .map(|(start, end)| &text[bytes[start]..bytes[end]])
        .collect()
}

/// One period context: `\S*[.?!]` and the lookahead after it.
struct PeriodContext {
    start: usize,
    end: usize,
    /// End of the `after_tok` lookahead group.
    after_end: usize,
    /// Start of `next_tok` when the lookahead was whitespace and a token.
    next_start: Option<usize>,
}

/// `_slices_from_text`: char ranges of the sentences before realignment.
fn slices(chars: &[char]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut last_break = 0;
    for context in period_contexts(chars) {
        let text: String = chars[context.start..context.after_end].iter().collect();
        if contains_sentence_break(&text) {
            out.push((last_break, context.end));
            last_break = context.next_start.unwrap_or(context.end);
        }
    }
    let mut stripped = chars.len();
    while stripped > 0 && is_space(chars[stripped - 1]) {
        stripped -= 1;
    }
    out.push((last_break, stripped));
    out
}

/// `_realign_boundaries`: moves closing quotes and brackets that follow a
/// sentence's final period back into that sentence; drops empty sentences.
fn realign(chars: &[char], slices: &[(usize, usize)]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut shift = 0;
    for (i, &(start1, stop1)) in slices.iter().enumerate() {
        let start1 = start1 + shift;
        let nonempty = start1 < stop1;
        let Some(&(start2, stop2)) = slices.get(i + 1) else {
            if nonempty {
                out.push((start1, stop1));
            }
            continue;
        };
        match boundary_realignment(chars.get(start2..stop2).unwrap_or(&[])) {
            Some((matched, consumed)) => {
                out.push((start1, start2 + matched));
                shift = consumed;
            }
            None => {
                shift = 0;
                if nonempty {
                    out.push((start1, stop1));
                }
            }
        }
    }
    out
}

/// `re_boundary_realignment.match`: `["')\]}]+?(?:\s+|(?=--)|$)` at the start
/// of `text`. Returns (length of the match with trailing space stripped, length).
fn boundary_realignment(text: &[char]) -> Option<(usize, usize)> {
    let mut m = 0;
    while m < text.len() && CLOSERS.contains(&text[m]) {
        m += 1;
        if m < text.len() && is_space(text[m]) {
            let mut end = m;
            while end < text.len() && is_space(text[end]) {
                end += 1;
            }
            return Some((m, end));
        }
        if text[m..].starts_with(&['-', '-']) || m == text.len() || text[m] == '\n' {
            return Some((m, m));
        }
    }
    None
}

/// Every non-overlapping match of `_period_context_fmt`, left to right.
fn period_contexts(chars: &[char]) -> Vec<PeriodContext> {
    let n = chars.len();
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < n {
        if is_space(chars[pos]) {
            pos += 1;
            continue;
        }
        let mut run_end = pos;
        while run_end < n && !is_space(chars[run_end]) {
            run_end += 1;
        }
        // `\S*` is greedy: the last sentence-final character of the run whose
        // lookahead holds ends the match.
        let found = (pos..run_end).rev().find_map(|p| {
            if !SENT_END.contains(&chars[p]) {
                return None;
            }
            lookahead(chars, p + 1).map(|(after_end, next_start)| PeriodContext {
                start: pos,
                end: p + 1,
                after_end,
                next_start,
            })
        });
        match found {
            Some(context) => {
                pos = context.end;
                out.push(context);
            }
            // A later start inside the same run has fewer candidates: skip it.
            None => pos = run_end,
        }
    }
    out
}

/// The `after_tok` lookahead at `q`: a non-word character, or whitespace and a
/// token. Returns the end of `after_tok` and the start of `next_tok`.
fn lookahead(chars: &[char], q: usize) -> Option<(usize, Option<usize>)> {
    let c = *chars.get(q)?;
    if NON_WORD.contains(&c) {
        return Some((q + 1, None));
    }
    if !is_space(c) {
        return None;
    }
    let mut w = q;
    while w < chars.len() && is_space(chars[w]) {
        w += 1;
    }
    if w == chars.len() {
        return None;
    }
    let mut end = w;
    while end < chars.len() && !is_space(chars[end]) {
        end += 1;
    }
    Some((end, Some(w)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(text: &str, expect: &[&str]) {
        assert_eq!(sentences(text), expect, "{text:?}");
    }

    #[test]
    fn splits_where_nltk_does() {
        check("", &[]);
        check("   ", &[]);
        check(
            "it comes in black or silver. it features 17 modes",
            &["it comes in black or silver.", "it features 17 modes"],
        );
        // A number or an abbreviation before a lower-case word is no break.
        check("up to 102400. you can use it", &["up to 102400. you can use it"]);
        check("mr. smith is here. ok", &["mr. smith is here.", "ok"]);
        // `e.g` is not in the English model: it ends a sentence.
        check("modes e.g. beach", &["modes e.g.", "beach"]);
        check("price is $350.", &["price is $350."]);
        check("it is 5. 6 is more", &["it is 5.", "6 is more"]);
        check("he said 'yes.' then left", &["he said 'yes.'", "then left"]);
    }
}
