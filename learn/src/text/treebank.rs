//! Words of one sentence exactly as NLTK 3.4.5's `word_tokenize` splits them:
//! its `TreebankWordTokenizer` with the quote and final-period rules that
//! `word_tokenize` adds. This is what turns `$350` into `$ 350`, `don't` into
//! `do n't` and a sentence's last `e.g.` into `e.g .`.
//!
//! The rules are NLTK's regular expressions, in NLTK's order; the only
//! rewrites are for the `regex` crate's syntax (no look-ahead, `\z` for a
//! final `$`), each equivalent to the original.

use std::sync::LazyLock;

use regex::Regex;

use super::pyclass::{NON_SPACE, SPACE, split_whitespace};

struct Rule {
    pattern: Regex,
    replacement: &'static str,
}

fn rule(pattern: &str, replacement: &'static str) -> Rule {
    let pattern = pattern.replace("SPACE", SPACE).replace("NONSP", NON_SPACE);
    Rule { pattern: Regex::new(&pattern).expect("valid tokeniser rule"), replacement }
}

/// Rules applied to the bare sentence, before padding it with spaces.
static BEFORE_PADDING: LazyLock<Vec<Rule>> = LazyLock::new(|| {
    vec![
        // STARTING_QUOTES, with word_tokenize's improved open quotes first.
        rule(r"([«“‘„]|`+)", " ${1} "),
        rule(r#"^""#, "``"),
        rule(r"(``)", " ${1} "),
        rule(r#"([ (\[{<])("|'{2})"#, "${1} `` "),
        // `(?i)(\')(?!re|ve|ll|m|t|s|d)(\w)\b`: a quote before a one-letter
        // word; the look-ahead can only reject the letters m, t, s and d.
        rule(r"'([\w&&[^mtsdMTSDſ]])\b", "' ${1}"),
        // PUNCTUATION, with word_tokenize's improved final period first.
        rule(r#"([^.])(\.)([\])}>"'»”’ ]*)SPACE*\z"#, "${1} ${2} ${3} "),
        rule(r"([:,])([^\d])", " ${1} ${2}"),
        rule(r"([:,])(\n?)\z", " ${1} ${2}"),
        rule(r"\.\.\.", " ... "),
        rule(r"[;@#$%&]", " ${0} "),
        rule(r#"([^.])(\.)([\])}>"']*)SPACE*\z"#, "${1} ${2}${3} "),
        rule(r"[?!]", " ${0} "),
        rule(r"([^'])' ", "${1} ' "),
        // PARENS_BRACKETS and DOUBLE_DASHES.
        rule(r"[\]\[(){}<>]", " ${0} "),
        rule(r"--", " -- "),
    ]
});

/// Rules applied after padding: ENDING_QUOTES and the contractions.
static AFTER_PADDING: LazyLock<Vec<Rule>> = LazyLock::new(|| {
    vec![
        rule(r"([»”’])", " ${1} "),
        rule(r#"""#, " '' "),
        rule(r"(NONSP)('')", "${1} ${2} "),
        rule(r"([^' ])('[sS]|'[mM]|'[dD]|') ", "${1} ${2} "),
        rule(r"([^' ])('ll|'LL|'re|'RE|'ve|'VE|n't|N'T) ", "${1} ${2} "),
        rule(r"(?i)\b(can)(not)\b", " ${1} ${2} "),
        rule(r"(?i)\b(d)('ye)\b", " ${1} ${2} "),
        rule(r"(?i)\b(gim)(me)\b", " ${1} ${2} "),
        rule(r"(?i)\b(gon)(na)\b", " ${1} ${2} "),
        rule(r"(?i)\b(got)(ta)\b", " ${1} ${2} "),
        rule(r"(?i)\b(lem)(me)\b", " ${1} ${2} "),
        rule(r"(?i)\b(mor)('n)\b", " ${1} ${2} "),
        rule(r"(?i)\b(wan)(na)SPACE", " ${1} ${2} "),
        rule(r"(?i) ('t)(is)\b", " ${1} ${2} "),
        rule(r"(?i) ('t)(was)\b", " ${1} ${2} "),
    ]
});

fn apply(rules: &[Rule], mut text: String) -> String {
    for rule in rules {
        if let std::borrow::Cow::Owned(changed) = rule.pattern.replace_all(&text, rule.replacement)
        {
            text = changed;
        }
    }
    text
}

/// The Treebank words of one sentence.
pub fn words(sentence: &str) -> Vec<String> {
    let text = apply(&BEFORE_PADDING, sentence.to_owned());
    let text = apply(&AFTER_PADDING, format!(" {text} "));
    split_whitespace(&text).map(str::to_owned).collect()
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
}
