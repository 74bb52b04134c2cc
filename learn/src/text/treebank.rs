//! Words of one sentence exactly as NLTK 3.4.5's `word_tokenize` splits them:
//! its `TreebankWordTokenizer` with the quote and final-period rules that
//! `word_tokenize` adds. This is what turns `$350` into `$ 350`, `don't` into
//! `do n't` and a sentence's last `e.g.` into `e.g .`.
//!
//! The rules are NLTK's regular expressions, in NLTK's order; the only
//! rewrites are for the `regex` crate's syntax (no look-ahead, `\z` for a
//! final `$`), each equivalent to the original.
//!
//! Speed (issue 24): most rules cannot match most sentences — the string
//! search strips quotes, brackets, `?!:;,` before tokenising — yet each regex
//! search still scans the sentence. So every rule names the bytes one of which
//! any match of it must contain (a quote, a period, the UTF-8 bytes of
//! `«`), and a rule is only searched when the sentence holds one of them
//! ([`Present`], recomputed after each rewrite). That skips searches that
//! would find nothing, never one that would find something; the test below
//! checks it on every text of the fixtures, and `tests/matching.rs` on every
//! text of the authors' files.

use std::sync::LazyLock;

use regex::Regex;

use super::pyclass::{NON_SPACE, SPACE, split_whitespace};

struct Rule {
    pattern: Regex,
    replacement: &'static str,
    /// Bytes one of which every match contains.
    needs: Present,
}

/// A set of bytes: those a text holds, or those one of which a rule's match needs.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
struct Present([u64; 4]);

impl Present {
    fn of(bytes: &[u8]) -> Present {
        let mut set = [0_u64; 4];
        for &b in bytes {
            set[usize::from(b >> 6)] |= 1 << (b & 63);
        }
        Present(set)
    }

    fn meets(self, other: Present) -> bool {
        self.0.iter().zip(other.0).any(|(a, b)| a & b != 0)
    }
}

/// A rule of `pattern` (with `SPACE`/`NONSP` for Python's classes) whose every match holds
/// one of the bytes of `needs`.
fn rule(pattern: &str, replacement: &'static str, needs: &str) -> Rule {
    let pattern = pattern.replace("SPACE", SPACE).replace("NONSP", NON_SPACE);
    Rule {
        pattern: Regex::new(&pattern).expect("valid tokeniser rule"),
        replacement,
        needs: Present::of(needs.as_bytes()),
    }
}

/// Rules applied to the bare sentence, before padding it with spaces.
static BEFORE_PADDING: LazyLock<Vec<Rule>> = LazyLock::new(|| {
    vec![
        // STARTING_QUOTES, with word_tokenize's improved open quotes first.
        rule(r"([«“‘„]|`+)", " ${1} ", "«“‘„`"),
        rule(r#"^""#, "``", "\""),
        rule(r"(``)", " ${1} ", "`"),
        rule(r#"([ (\[{<])("|'{2})"#, "${1} `` ", "\"'"),
        // `(?i)(\')(?!re|ve|ll|m|t|s|d)(\w)\b`: a quote before a one-letter
        // word; the look-ahead can only reject the letters m, t, s and d.
        rule(r"'([\w&&[^mtsdMTSDſ]])\b", "' ${1}", "'"),
        // PUNCTUATION, with word_tokenize's improved final period first.
        rule(r#"([^.])(\.)([\])}>"'»”’ ]*)SPACE*\z"#, "${1} ${2} ${3} ", "."),
        rule(r"([:,])([^\d])", " ${1} ${2}", ":,"),
        rule(r"([:,])(\n?)\z", " ${1} ${2}", ":,"),
        rule(r"\.\.\.", " ... ", "."),
        rule(r"[;@#$%&]", " ${0} ", ";@#$%&"),
        rule(r#"([^.])(\.)([\])}>"']*)SPACE*\z"#, "${1} ${2}${3} ", "."),
        rule(r"[?!]", " ${0} ", "?!"),
        rule(r"([^'])' ", "${1} ' ", "'"),
        // PARENS_BRACKETS and DOUBLE_DASHES.
        rule(r"[\]\[(){}<>]", " ${0} ", "[](){}<>"),
        rule(r"--", " -- ", "-"),
    ]
});

/// Rules applied after padding: ENDING_QUOTES and the contractions.
static AFTER_PADDING: LazyLock<Vec<Rule>> = LazyLock::new(|| {
    vec![
        rule(r"([»”’])", " ${1} ", "»”’"),
        rule(r#"""#, " '' ", "\""),
        rule(r"(NONSP)('')", "${1} ${2} ", "'"),
        rule(r"([^' ])('[sS]|'[mM]|'[dD]|') ", "${1} ${2} ", "'"),
        rule(r"([^' ])('ll|'LL|'re|'RE|'ve|'VE|n't|N'T) ", "${1} ${2} ", "'"),
        rule(r"(?i)\b(can)(not)\b", " ${1} ${2} ", "nN"),
        rule(r"(?i)\b(d)('ye)\b", " ${1} ${2} ", "'"),
        rule(r"(?i)\b(gim)(me)\b", " ${1} ${2} ", "mM"),
        rule(r"(?i)\b(gon)(na)\b", " ${1} ${2} ", "nN"),
        rule(r"(?i)\b(got)(ta)\b", " ${1} ${2} ", "tT"),
        rule(r"(?i)\b(lem)(me)\b", " ${1} ${2} ", "mM"),
        rule(r"(?i)\b(mor)('n)\b", " ${1} ${2} ", "'"),
        rule(r"(?i)\b(wan)(na)SPACE", " ${1} ${2} ", "nN"),
        rule(r"(?i) ('t)(is)\b", " ${1} ${2} ", "'"),
        rule(r"(?i) ('t)(was)\b", " ${1} ${2} ", "'"),
    ]
});

/// The rules in order on `text`; with `skip`, a rule is searched only when the text holds a
/// byte it needs, and with a capture-free search first (`replace_all` with `${n}` sets up
/// capture groups before searching). Without it, every rule is searched: the reference the
/// skip must never change.
fn apply(rules: &[Rule], mut text: String, skip: bool) -> String {
    let mut present = Present::of(text.as_bytes());
    for rule in rules {
        if skip && (!present.meets(rule.needs) || !rule.pattern.is_match(&text)) {
            continue;
        }
        if let std::borrow::Cow::Owned(changed) = rule.pattern.replace_all(&text, rule.replacement)
        {
            text = changed;
            present = Present::of(text.as_bytes());
        }
    }
    text
}

fn words_with(sentence: &str, skip: bool) -> Vec<String> {
    let text = apply(&BEFORE_PADDING, sentence.to_owned(), skip);
    let text = apply(&AFTER_PADDING, format!(" {text} "), skip);
    split_whitespace(&text).map(str::to_owned).collect()
}

/// The Treebank words of one sentence.
pub fn words(sentence: &str) -> Vec<String> {
    words_with(sentence, true)
}

/// [`words`] searching every rule, skipping none: the reference of the skip.
pub fn words_every_rule(sentence: &str) -> Vec<String> {
    words_with(sentence, false)
}

/// Whether every match of every rule, on `sentence` and on each text the rules before it
/// rewrote it to, holds one of the bytes the rule names.
#[cfg(test)]
fn needs_hold(sentence: &str) -> bool {
    let holds = |rules: &[Rule], mut text: String| {
        for rule in rules {
            for m in rule.pattern.find_iter(&text) {
                if !Present::of(m.as_str().as_bytes()).meets(rule.needs) {
                    return None;
                }
            }
            text = rule.pattern.replace_all(&text, rule.replacement).into_owned();
        }
        Some(text)
    };
    holds(&BEFORE_PADDING, sentence.to_owned())
        .and_then(|text| holds(&AFTER_PADDING, format!(" {text} ")))
        .is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(sentence: &str, expect: &[&str]) {
        assert_eq!(words(sentence), expect, "{sentence:?}");
    }

    #[test]
    fn splits_like_nltk() {
        check("", &[]);
        check("it costs $350.", &["it", "costs", "$", "350", "."]);
        check("i don't think it's 5x", &["i", "do", "n't", "think", "it", "'s", "5x"]);
        check(
            "you'll love it, we're sure",
            &["you", "'ll", "love", "it", ",", "we", "'re", "sure"],
        );
        check("modes e.g.", &["modes", "e.g", "."]);
        check("e.g. this", &["e.g.", "this"]);
        check("i cannot wait... gonna go", &["i", "can", "not", "wait", "...", "gon", "na", "go"]);
        check("'a 'tis \"quoted\"", &["'", "a", "'t", "is", "``", "quoted", "''"]);
        check("1/2.3 inch (cmos)", &["1/2.3", "inch", "(", "cmos", ")"]);
    }

    /// Sentences that make every rule match at least once.
    const EVERY_RULE: &[&str] = &[
        "«a» “b” ‘c’ „d ``e'' \"f\" (\"g\" 'h 'x y, z: 1,000 a... b; c@d #e $5 %f &g.",
        "what? no! (a) [b] {c} <d> e--f 'tis 'twas d'ye mor'n it's i'm he'd they'll we're i've",
        "don't cannot gimme gonna gotta lemme wanna go a' b: c,",
        "\"quoted\" and ''doubled'' ends with e.g.",
    ];

    #[test]
    fn every_match_holds_a_needed_byte() {
        for sentence in EVERY_RULE {
            assert!(needs_hold(sentence), "{sentence:?}");
            assert_eq!(words(sentence), words_every_rule(sentence), "{sentence:?}");
        }
        let fixture = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../fixtures/matching/tokenize.jsonl");
        let text = std::fs::read_to_string(fixture).expect("tokeniser fixture");
        let mut texts = 0;
        for line in text.lines() {
            let case: serde_json::Value = serde_json::from_str(line).expect("json line");
            let sentence = case["text"].as_str().expect("text").to_lowercase();
            assert!(needs_hold(&sentence), "{sentence:?}");
            assert_eq!(words(&sentence), words_every_rule(&sentence), "{sentence:?}");
            texts += 1;
        }
        assert!(texts > 500);
    }

    proptest::proptest! {
        #[test]
        fn skipping_changes_nothing(sentence in "[ a-z'\".,:;?!()\\[\\]{}<>`$%&@#«»“”‘’„-]{0,40}") {
            proptest::prop_assert!(needs_hold(&sentence));
            proptest::prop_assert_eq!(words(&sentence), words_every_rule(&sentence));
        }
    }
}
