//! Text processing for the networks' inputs (paper §4.2.2) and for the string
//! search (§4.2.3): the authors' tokeniser, stemming, binary bag-of-words
//! vocabularies and the sparse per-turn input layout.
//!
//! A key design decision is that tokenisation reproduces the authors' exactly:
//! they called `nltk.word_tokenize` (NLTK 3.4.5, Punkt English model) on
//! lower-cased text, and [`words`] is a port of it (Punkt sentence splitting in
//! [`punkt`], Treebank word rules in [`treebank`]) checked against NLTK on the
//! project's fixtures and on the authors' own token lists. Only its output on
//! lower-case text is promised, which is why [`words`] lower-cases first.
//!
//! Words are reduced before they are counted ([`WordForm`]): the paper says "stemmed", and by
//! default so do we (Snowball English via `rust-stemmers`); the authors' code lemmatised
//! (WordNet noun lemmas, [`lemma`]), a protocol switch (`--words lemma`) that needs WordNet's
//! data files (Debian's `wordnet-base`).

mod layout;
pub mod lemma;
mod punkt;
mod punkt_annotation;
mod punkt_english;
mod pyclass;
mod treebank;
mod vocab;

use std::sync::LazyLock;

pub use layout::{
    LOCATION_NAMES, LOCATIONS, SPATIAL_FORMATION_NAMES, SPATIAL_FORMATIONS, STATE_TARGET_NAMES,
    STATE_TARGETS, TurnInput, TurnLayout, index_of,
};
pub use lemma::{Lemmatizer, WordNetError};
pub use vocab::{SparseVector, Vocabulary, VocabularyPreset};

/// ASCII punctuation the authors' string search strips from utterances and
/// database values: everything but `$ . / - ' _` (and `-` becomes a space).
pub const MATCH_STRIPPED: &str = "!\"#%&()*+,:;<=>?@[\\]^`{|}~";

/// Why a turn could not be vectorised.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TextError {
    #[error("{what} index {index} is out of range (expected below {len})")]
    OutOfRange { what: &'static str, index: usize, len: usize },
}

/// Lower-cases `text` and splits it into words as `nltk.word_tokenize` does:
/// Punkt sentences, then the Treebank rules on each sentence.
pub fn words(text: &str) -> Vec<String> {
    let lower = text.to_lowercase();
    punkt::sentences(&lower).into_iter().flat_map(treebank::words).collect()
}

/// [`words`] with every Treebank rule searched, none skipped: the reference the
/// tokeniser's skip is tested against (`tests/matching.rs`, every text of the
/// authors' files).
#[doc(hidden)]
pub fn words_every_rule(text: &str) -> Vec<String> {
    let lower = text.to_lowercase();
    punkt::sentences(&lower).into_iter().flat_map(treebank::words_every_rule).collect()
}

/// The authors' normalisation before the string search: lower-case, strip
/// [`MATCH_STRIPPED`], turn `-` into a space.
pub fn normalize_for_matching(text: &str) -> String {
    text.to_lowercase()
        .chars()
        .filter(|c| !MATCH_STRIPPED.contains(*c))
        .map(|c| if c == '-' { ' ' } else { c })
        .collect()
}

/// Tokens the string search works on (`SHOPKEEPER_SPEECH_STRING_SEARCH_TOKENS`
/// in the authors' files): `$350.` gives `$ 350 .`.
pub fn match_tokens(text: &str) -> Vec<String> {
    words(&normalize_for_matching(text))
}

/// Tokens of the bag-of-words models: like the authors' vectoriser, every
/// ASCII punctuation character is removed first (`e-mount` gives `emount`).
pub fn bag_tokens(text: &str) -> Vec<String> {
    let stripped: String = text.chars().filter(|c| !c.is_ascii_punctuation()).collect();
    words(&stripped)
}

/// The Snowball English stem of a lower-case word.
pub fn stem(word: &str) -> String {
    static STEMMER: LazyLock<rust_stemmers::Stemmer> =
        LazyLock::new(|| rust_stemmers::Stemmer::create(rust_stemmers::Algorithm::English));
    STEMMER.stem(word).into_owned()
}

/// The stemmed bag-of-words tokens of an utterance, in order.
pub fn stems(text: &str) -> Vec<String> {
    Reducer::Stem.tokens(text)
}

/// How words are reduced before they are counted, as a setting (`config.json`,
/// `settings.json`): Snowball stems (the paper's text, ours) or WordNet noun lemmas (the
/// authors' code).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum WordForm {
    #[default]
    Stem,
    Lemma,
}

impl WordForm {
    pub fn name(self) -> &'static str {
        match self {
            WordForm::Stem => "stem",
            WordForm::Lemma => "lemma",
        }
    }

    pub fn from_name(name: &str) -> Option<WordForm> {
        match name {
            "stem" => Some(WordForm::Stem),
            "lemma" => Some(WordForm::Lemma),
            _ => None,
        }
    }

    pub fn is_stem(&self) -> bool {
        *self == WordForm::Stem
    }

    /// The reducer of this form; lemmas read WordNet (once per process).
    pub fn reducer(self) -> Result<Reducer, WordNetError> {
        Ok(match self {
            WordForm::Stem => Reducer::Stem,
            WordForm::Lemma => Reducer::Lemma(lemma::wordnet()?),
        })
    }
}

/// A [`WordForm`] ready to use: lemmas carry the WordNet data they were read from, so a
/// reducer exists only where the data does.
#[derive(Clone, Copy, Default)]
pub enum Reducer {
    #[default]
    Stem,
    Lemma(&'static Lemmatizer),
}

impl PartialEq for Reducer {
    fn eq(&self, other: &Reducer) -> bool {
        self.form() == other.form()
    }
}

impl Eq for Reducer {}

/// The form's name only, not WordNet's 117,000 nouns.
impl std::fmt::Debug for Reducer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.form().name())
    }
}

impl Reducer {
    pub fn form(&self) -> WordForm {
        match self {
            Reducer::Stem => WordForm::Stem,
            Reducer::Lemma(_) => WordForm::Lemma,
        }
    }

    /// One lower-case word reduced.
    pub fn word(&self, word: &str) -> String {
        match self {
            Reducer::Stem => stem(word),
            Reducer::Lemma(wordnet) => wordnet.lemma(word),
        }
    }

    /// The reduced bag-of-words tokens of an utterance, in order.
    pub fn tokens(&self, text: &str) -> Vec<String> {
        bag_tokens(text).iter().map(|w| self.word(w)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(tokens: Vec<String>, expect: &[&str]) {
        assert_eq!(tokens, expect);
    }

    #[test]
    fn match_tokens_follow_the_authors() {
        check(
            match_tokens("This camera is priced at $350."),
            &["this", "camera", "is", "priced", "at", "$", "350", "."],
        );
        check(
            match_tokens("9 preset modes (e.g. beach, snow)"),
            &["9", "preset", "modes", "e.g", ".", "beach", "snow"],
        );
        check(match_tokens("E-mount, 1/2.3\"!"), &["e", "mount", "1/2.3"]);
        check(match_tokens("?!"), &[]);
        check(match_tokens("Ünïcode — ok"), &["ünïcode", "—", "ok"]);
    }

    #[test]
    fn bag_tokens_drop_all_punctuation_and_stem() {
        check(bag_tokens("It's $350, e-mount!"), &["its", "350", "emount"]);
        check(stems("The cameras are shooting"), &["the", "camera", "are", "shoot"]);
    }
}
