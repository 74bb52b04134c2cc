//! Punkt's annotation passes (Kiss & Strunk 2006 as NLTK 3.4.5 implements
//! them) over the few tokens around a candidate sentence end: its word
//! segmentation, the type-based first pass and the token-based second pass
//! (collocations, abbreviations, initials and ordinal numbers).

use super::punkt_english::{ABBREVIATIONS, COLLOCATIONS, LOWER_CASE_STARTERS};
use super::pyclass::{is_decimal, is_space, is_word};

/// Characters that cannot appear within a Punkt word (`_re_non_word_chars`).
pub(super) const NON_WORD: &[char] =
    &['?', '!', ')', '"', ';', '}', ']', '*', ':', '@', '\'', '(', '{', '['];
/// Characters that cannot start a Punkt word (the complement of `_re_word_start`).
const NOT_WORD_START: &[char] =
    &['(', '"', '`', '{', '[', ':', ';', '&', '#', '*', '@', ')', '}', ']', '-', ','];
/// Candidate sentence-final characters.
pub(super) const SENT_END: &[char] = &['.', '?', '!'];
/// Tokens the orthographic heuristic treats as never starting a sentence.
const PUNCTUATION: &[&str] = &[";", ":", ",", ".", "!", "?"];

/// A Punkt token with its annotations.
struct Token {
    tok: String,
    kind: String,
    period_final: bool,
    sentbreak: bool,
    abbr: bool,
    ellipsis: bool,
}

impl Token {
    fn new(tok: String) -> Token {
        let lower = tok.to_lowercase();
        let kind = if is_numeric_type(&lower) { "##number##".to_owned() } else { lower };
        let period_final = tok.ends_with('.');
        Token { tok, kind, period_final, sentbreak: false, abbr: false, ellipsis: false }
    }

    fn kind_no_period(&self) -> &str {
        match self.kind.strip_suffix('.') {
            Some(stripped) if self.kind.chars().count() > 1 => stripped,
            _ => &self.kind,
        }
    }

    fn kind_no_sentperiod(&self) -> &str {
        if self.sentbreak { self.kind_no_period() } else { &self.kind }
    }

    fn first_upper(&self) -> bool {
        self.tok.chars().next().is_some_and(char::is_uppercase)
    }

    fn first_lower(&self) -> bool {
        self.tok.chars().next().is_some_and(char::is_lowercase)
    }

    fn is_ellipsis(&self) -> bool {
        self.tok.chars().count() >= 2 && self.tok.chars().all(|c| c == '.')
    }

    /// `[^\W\d]\.$`: one letter (not a digit) and a period.
    fn is_initial(&self) -> bool {
        let mut chars = self.tok.chars();
        matches!(
            (chars.next(), chars.next(), chars.next()),
            (Some(c), Some('.'), None) if is_word(c) && !is_decimal(c)
        )
    }
}

/// `^-?[\.,]?\d[\d,\.-]*\.?$`, the pattern Punkt folds into `##number##`.
fn is_numeric_type(s: &str) -> bool {
    let mut chars = s.chars().peekable();
    if chars.peek() == Some(&'-') {
        chars.next();
    }
    if matches!(chars.peek(), Some('.' | ',')) {
        chars.next();
    }
    if !chars.next().is_some_and(is_decimal) {
        return false;
    }
    chars.all(|c| is_decimal(c) || matches!(c, ',' | '.' | '-'))
}

/// `PunktLanguageVars.word_tokenize` over every non-blank line of `text`.
fn punkt_words(text: &str) -> Vec<Token> {
    let mut out = Vec::new();
    for line in text.split('\n') {
        let chars: Vec<char> = line.chars().collect();
        let n = chars.len();
        let mut i = 0;
        while i < n {
            let c = chars[i];
            if is_space(c) {
                i += 1;
                continue;
            }
            let end = if let Some(end) = multi_char(&chars, i) {
                end
            } else if !NOT_WORD_START.contains(&c) {
                // `\S+?` up to the first position that ends a word.
                let mut j = i + 1;
                while !word_ends_at(&chars, j) {
                    j += 1;
                }
                j
            } else {
                i + 1
            };
            out.push(Token::new(chars[i..end].iter().collect()));
            i = end;
        }
    }
    out
}

/// `_re_multi_char_punct` at `i`: `-{2,}`, `\.{2,}` or `(?:\.\s){2,}\.`.
fn multi_char(chars: &[char], i: usize) -> Option<usize> {
    let run = |c: char| chars[i..].iter().take_while(|&&x| x == c).count();
    match chars.get(i)? {
        '-' if run('-') >= 2 => Some(i + run('-')),
        '.' if run('.') >= 2 => Some(i + run('.')),
        '.' => {
            let mut reps = 0;
            let mut j = i;
            while j + 1 < chars.len() && chars[j] == '.' && is_space(chars[j + 1]) {
                reps += 1;
                j += 2;
            }
            if reps >= 2 && chars.get(j) == Some(&'.') {
                Some(j + 1)
            } else if reps >= 3 {
                Some(j - 1)
            } else {
                None
            }
        }
        _ => None,
    }
}

/// The lookahead that ends a Punkt word at `q`.
fn word_ends_at(chars: &[char], q: usize) -> bool {
    let ends_plain = |q: usize| {
        q >= chars.len()
            || is_space(chars[q])
            || NON_WORD.contains(&chars[q])
            || multi_char(chars, q).is_some()
    };
    ends_plain(q) || (chars[q] == ',' && ends_plain(q + 1))
}

/// `text_contains_sentbreak`: some token after a sentence break exists.
pub(super) fn contains_sentence_break(text: &str) -> bool {
    let mut tokens = punkt_words(text);
    for token in &mut tokens {
        first_pass(token);
    }
    for i in 0..tokens.len() {
        let (head, tail) = tokens.split_at_mut(i + 1);
        if let Some(next) = tail.first() {
            second_pass(&mut head[i], next);
        }
    }
    tokens.iter().rev().skip(1).any(|t| t.sentbreak)
}

/// `_first_pass_annotation`: decisions from the token's type alone.
fn first_pass(token: &mut Token) {
    let tok = token.tok.as_str();
    if tok.len() == 1 && SENT_END.contains(&tok.chars().next().unwrap_or(' ')) {
        token.sentbreak = true;
    } else if token.is_ellipsis() {
        token.ellipsis = true;
    } else if token.period_final && !tok.ends_with("..") {
        let stem = tok[..tok.len() - 1].to_lowercase();
        let last = stem.rsplit('-').next().unwrap_or("");
        if is_abbreviation(&stem) || is_abbreviation(last) {
            token.abbr = true;
        } else {
            token.sentbreak = true;
        }
    }
}

fn is_abbreviation(s: &str) -> bool {
    ABBREVIATIONS.binary_search(&s).is_ok()
}

/// `_ortho_heuristic(token) == False`: orthographic evidence that `token`
/// does not start a sentence. For lower-cased text the heuristic never answers
/// `True` (that needs an upper-case first letter the model has seen), so the
/// other answer is always "unknown".
fn never_starts_sentence(token: &Token) -> bool {
    PUNCTUATION.contains(&token.tok.as_str())
        || (token.first_lower() && !LOWER_CASE_STARTERS.contains(&token.kind_no_sentperiod()))
}

/// `_second_pass_annotation`: collocations, abbreviations, initials and
/// ordinal numbers, decided with the next token.
fn second_pass(token: &mut Token, next: &Token) {
    if !token.period_final {
        return;
    }
    let kind = token.kind_no_period().to_owned();
    let next_kind = next.kind_no_sentperiod();
    let is_initial = token.is_initial();
    if COLLOCATIONS.contains(&(kind.as_str(), next_kind)) {
        token.sentbreak = false;
        token.abbr = true;
        return;
    }
    // An abbreviation or ellipsis becomes a break only when the heuristic says
    // the next word starts a sentence, or when it is a capitalised frequent
    // sentence starter; neither happens in lower-cased text.
    if is_initial || kind == "##number##" {
        // The second case: an initial before a capitalised word the model
        // never saw, whose orthographic context is empty.
        if never_starts_sentence(next) || (is_initial && next.first_upper()) {
            token.sentbreak = false;
            token.abbr = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn punkt_words_split_like_the_regex() {
        let words = |s: &str| punkt_words(s).into_iter().map(|t| t.tok).collect::<Vec<_>>();
        assert_eq!(
            words("a--b ..c (d), e. . . f"),
            ["a", "--", "b", "..", "c", "(", "d", ")", ",", "e", ". . .", "f"]
        );
        assert_eq!(words("x,y z, 3.5."), ["x,y", "z", ",", "3.5."]);
    }
}
