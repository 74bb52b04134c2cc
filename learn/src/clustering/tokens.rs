//! How speech clustering reads an utterance: lower-cased words, numbers kept whole, attribute
//! symbols (`<price>`) as single tokens and punctuation dropped. Self-contained so the clustering
//! needs nothing from the learning-input tokeniser (`learn::text`), whose rules serve another end.

use crate::shop::Attribute;

/// One token of an utterance.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Token {
    /// A lower-cased word or number, e.g. `it's`, `aps-c`, `24.5`.
    Word(String),
    /// An attribute symbol (§4.2.3) such as `<price>`, matched case-insensitively.
    Symbol(Attribute),
}

impl Token {
    /// The number this token spells with thousands separators removed (`1,000` → `1000`), if
    /// it is one: digits with inner `.` or `,` only, starting and ending with a digit.
    pub fn number(&self) -> Option<String> {
        let Token::Word(w) = self else { return None };
        let bytes = w.as_bytes();
        let digit_ends = bytes.first().is_some_and(u8::is_ascii_digit)
            && bytes.last().is_some_and(u8::is_ascii_digit);
        let only_number_chars =
            bytes.iter().all(|b| b.is_ascii_digit() || *b == b'.' || *b == b',');
        (digit_ends && only_number_chars).then(|| w.replace(',', ""))
    }

    /// Whether this token is a word with at least one letter (the candidates for keywords).
    pub fn has_letter(&self) -> bool {
        matches!(self, Token::Word(w) if w.chars().any(char::is_alphabetic))
    }
}

/// Splits an utterance into tokens.
///
/// Rules: an attribute symbol `<name>` (any case) is one token; a word is a run of letters and
/// digits that may contain `'`, `-`, `/` or `.` between two letters or digits (`it's`, `aps-c`,
/// `1/4000`, `e.g`) and `,` between two digits (`1,000`); the typographic apostrophe counts as
/// `'`; everything else (spaces, punctuation, `$`) separates tokens and is dropped, because in
/// these transcripts punctuation records the typist rather than what the shopkeeper said.
pub fn tokenize(utterance: &str) -> Vec<Token> {
    let chars: Vec<char> = utterance
        .chars()
        .map(|c| if c == '\u{2019}' || c == '\u{2018}' { '\'' } else { c })
        .collect();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c == '<'
            && let Some((attribute, end)) = symbol_at(&chars, i)
        {
            tokens.push(Token::Symbol(attribute));
            i = end;
        } else if c.is_alphanumeric() {
            let start = i;
            i += 1;
            while i < chars.len() {
                let here = chars[i];
                let inner = |allowed: fn(char) -> bool| {
                    allowed(chars[i - 1]) && chars.get(i + 1).copied().is_some_and(allowed)
                };
                let keep = here.is_alphanumeric()
                    || (matches!(here, '\'' | '-' | '/' | '.') && inner(char::is_alphanumeric))
                    || (here == ',' && inner(|c| c.is_ascii_digit()));
                if !keep {
                    break;
                }
                i += 1;
            }
            let word: String = chars[start..i].iter().flat_map(|c| c.to_lowercase()).collect();
            tokens.push(Token::Word(word));
        } else {
            i += 1;
        }
    }
    tokens
}

/// The attribute symbol starting at `chars[start] == '<'` and the index just past its `>`.
fn symbol_at(chars: &[char], start: usize) -> Option<(Attribute, usize)> {
    const LONGEST: usize = 20;
    let close = chars[start + 1..].iter().take(LONGEST).position(|&c| c == '>')? + start + 1;
    let name: String = chars[start + 1..close].iter().collect();
    let attribute = Attribute::ALL.into_iter().find(|a| a.column().eq_ignore_ascii_case(&name))?;
    Some((attribute, close + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(utterance: &str) -> Vec<String> {
        tokenize(utterance)
            .into_iter()
            .map(|t| match t {
                Token::Word(w) => w,
                Token::Symbol(a) => a.symbol(),
            })
            .collect()
    }

    #[test]
    fn splits_words_numbers_and_symbols() {
        assert_eq!(
            words("It's priced at $1,350.50, <PRICE>!"),
            ["it's", "priced", "at", "1,350.50", "<price>"]
        );
        assert_eq!(
            words("an APS-C sensor, 1/4000 s. e.g. this"),
            ["an", "aps-c", "sensor", "1/4000", "s", "e.g", "this"]
        );
        assert_eq!(words("<iso>up to <ISO>."), ["<ISO>", "up", "to", "<ISO>"]);
        assert_eq!(words("a <nonsense> tag"), ["a", "nonsense", "tag"]);
        assert_eq!(words("it\u{2019}s, black,white"), ["it's", "black", "white"]);
        assert_eq!(words("Ünïcödé — ok"), ["ünïcödé", "ok"]);
        assert!(words("  ... ?! $ ").is_empty());
        assert!(words("").is_empty());
        assert_eq!(words("<"), Vec::<String>::new());
        assert_eq!(words("<price"), ["price"]);
    }

    #[test]
    fn recognises_numbers() {
        let number = |w: &str| Token::Word(w.to_string()).number();
        assert_eq!(number("350"), Some("350".to_string()));
        assert_eq!(number("1,000"), Some("1000".to_string()));
        assert_eq!(number("24.5"), Some("24.5".to_string()));
        assert_eq!(number("4k"), None);
        assert_eq!(number("1/4000"), None);
        assert_eq!(Token::Symbol(Attribute::Price).number(), None);
    }
}
