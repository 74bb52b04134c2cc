//! Python's character classes, which the authors' tokeniser (NLTK on CPython)
//! used and which differ from Rust's at the edges: `str.isspace()` also counts
//! the information separators U+001C–U+001F, and `\d` is exactly Unicode `Nd`.

use std::sync::LazyLock;

use regex::Regex;

/// Python's `\s` and `str.split()` separators.
pub fn is_space(c: char) -> bool {
    c.is_whitespace() || ('\u{1c}'..='\u{1f}').contains(&c)
}

/// Python's `\w`: alphanumeric or underscore.
pub fn is_word(c: char) -> bool {
    c == '_' || c.is_alphanumeric()
}

/// Python's `\d` (Unicode decimal digits, general category `Nd`).
pub fn is_decimal(c: char) -> bool {
    static ND: LazyLock<Regex> = LazyLock::new(|| Regex::new(r"^\p{Nd}$").expect("valid class"));
    if c.is_ascii() {
        return c.is_ascii_digit();
    }
    let mut buf = [0; 4];
    ND.is_match(c.encode_utf8(&mut buf))
}

/// A regex class matching one Python `\s` character, for patterns.
pub const SPACE: &str = r"[\s\x1C-\x1F]";
/// A regex class matching one Python `\S` character, for patterns.
pub const NON_SPACE: &str = r"[^\s\x1C-\x1F]";

/// Python's `str.split()` with no argument.
pub fn split_whitespace(text: &str) -> impl Iterator<Item = &str> {
    text.split(is_space).filter(|piece| !piece.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_follow_python() {
        assert!(is_space('\u{1f}') && is_space('\u{a0}') && !is_space('x'));
        assert!(is_decimal('7') && is_decimal('٣') && !is_decimal('½') && !is_decimal('a'));
        assert!(is_word('_') && is_word('é') && !is_word('.'));
        assert_eq!(split_whitespace(" a\u{1c}b  c ").collect::<Vec<_>>(), ["a", "b", "c"]);
    }
}
