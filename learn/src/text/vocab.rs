//! Binary bag-of-words models (paper §4.2.2): a vocabulary of reduced words (stems, or the
//! authors' WordNet lemmas: [`super::WordForm`]) built from the training utterances only, and
//! n-hot utterance vectors kept sparse as the sorted indices of the words present.

use std::collections::{BTreeMap, HashMap};

use serde::{Deserialize, Serialize};

use super::{Reducer, WordForm, WordNetError};

/// The reduced words of one vocabulary, in index order (alphabetical), and how words are
/// reduced before they are looked up. Stored as the plain list of words for stems (every run
/// directory made before lemmas existed), as `{"form": "lemma", "words": [...]}` otherwise;
/// reading a lemma vocabulary reads WordNet, and fails where it is missing.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "VocabularyFile", into = "VocabularyFile")]
pub struct Vocabulary {
    words: Vec<String>,
    index: HashMap<String, u32>,
    reducer: Reducer,
}

/// A vocabulary as `vocabularies.json` holds it.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum VocabularyFile {
    Stems(Vec<String>),
    Reduced { form: WordForm, words: Vec<String> },
}

impl TryFrom<VocabularyFile> for Vocabulary {
    type Error = WordNetError;

    fn try_from(file: VocabularyFile) -> Result<Vocabulary, WordNetError> {
        Ok(match file {
            VocabularyFile::Stems(words) => Vocabulary::from(words),
            VocabularyFile::Reduced { form, words } => Vocabulary::new(words, form.reducer()?),
        })
    }
}

impl From<Vocabulary> for VocabularyFile {
    fn from(vocabulary: Vocabulary) -> VocabularyFile {
        match vocabulary.reducer.form() {
            WordForm::Stem => VocabularyFile::Stems(vocabulary.words),
            form => VocabularyFile::Reduced { form, words: vocabulary.words },
        }
    }
}

/// The authors' thresholds (`datapreprocessing2_dbl.py`): customer words
/// must occur twice in training, shopkeeper words once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VocabularyPreset {
    Customer,
    Shopkeeper,
}

impl VocabularyPreset {
    /// Minimum number of occurrences (tokens, not utterances) of a word.
    pub fn min_count(self) -> usize {
        match self {
            VocabularyPreset::Customer => 2,
            VocabularyPreset::Shopkeeper => 1,
        }
    }
}

/// A stem vocabulary of these words.
impl From<Vec<String>> for Vocabulary {
    fn from(words: Vec<String>) -> Vocabulary {
        Vocabulary::new(words, Reducer::Stem)
    }
}

impl From<Vocabulary> for Vec<String> {
    fn from(vocabulary: Vocabulary) -> Vec<String> {
        vocabulary.words
    }
}

impl Vocabulary {
    /// A vocabulary of `words` (sorted and deduplicated here) reduced by `reducer`.
    pub fn new(mut words: Vec<String>, reducer: Reducer) -> Vocabulary {
        words.sort();
        words.dedup();
        let index = words.iter().enumerate().map(|(i, w)| (w.clone(), i as u32)).collect();
        Vocabulary { words, index, reducer }
    }

    /// Counts the stems of `training` utterances and keeps those occurring at
    /// least `min_count` times. Nothing outside `training` can enter.
    pub fn build<'a>(training: impl IntoIterator<Item = &'a str>, min_count: usize) -> Vocabulary {
        Vocabulary::build_reduced(training, min_count, Reducer::Stem)
    }

    /// [`Vocabulary::build`] with words reduced by `reducer`.
    pub fn build_reduced<'a>(
        training: impl IntoIterator<Item = &'a str>,
        min_count: usize,
        reducer: Reducer,
    ) -> Vocabulary {
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        for utterance in training {
            for word in reducer.tokens(utterance) {
                *counts.entry(word).or_default() += 1;
            }
        }
        let words: Vec<String> =
            counts.into_iter().filter(|&(_, n)| n >= min_count).map(|(w, _)| w).collect();
        Vocabulary::new(words, reducer)
    }

    /// [`Vocabulary::build_reduced`] with a preset's threshold.
    pub fn build_preset<'a>(
        training: impl IntoIterator<Item = &'a str>,
        preset: VocabularyPreset,
        reducer: Reducer,
    ) -> Vocabulary {
        Vocabulary::build_reduced(training, preset.min_count(), reducer)
    }

    /// How this vocabulary's words are reduced.
    pub fn form(&self) -> WordForm {
        self.reducer.form()
    }

    /// Number of words, the width of the n-hot vector.
    pub fn len(&self) -> usize {
        self.words.len()
    }

    pub fn is_empty(&self) -> bool {
        self.words.is_empty()
    }

    /// The word at an index.
    pub fn word(&self, index: u32) -> Option<&str> {
        self.words.get(index as usize).map(String::as_str)
    }

    /// The index of a reduced word, if it is in the vocabulary.
    pub fn index_of(&self, word: &str) -> Option<u32> {
        self.index.get(word).copied()
    }

    /// The n-hot vector of an utterance, its words reduced as the vocabulary's were; words
    /// outside the vocabulary vanish.
    pub fn vectorize(&self, utterance: &str) -> SparseVector {
        let words = self.reducer.tokens(utterance);
        SparseVector::from_indices(words.iter().filter_map(|w| self.index_of(w)))
    }
}

/// A binary vector stored as its sorted, distinct set indices.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct SparseVector {
    indices: Vec<u32>,
}

impl SparseVector {
    /// The vector with ones at `indices` (any order, repeats allowed).
    pub fn from_indices(indices: impl IntoIterator<Item = u32>) -> SparseVector {
        let mut indices: Vec<u32> = indices.into_iter().collect();
        indices.sort_unstable();
        indices.dedup();
        SparseVector { indices }
    }

    /// The set indices, ascending.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// Number of ones.
    pub fn count(&self) -> usize {
        self.indices.len()
    }

    pub fn contains(&self, index: u32) -> bool {
        self.indices.binary_search(&index).is_ok()
    }

    /// The dense 0/1 form, for checks and small exports only.
    pub fn to_dense(&self, len: usize) -> Vec<f32> {
        let mut dense = vec![0.0; len];
        for &i in &self.indices {
            if let Some(x) = dense.get_mut(i as usize) {
                *x = 1.0;
            }
        }
        dense
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vocabulary_comes_from_training_only() {
        let training = ["This camera costs $350.", "The cameras shoot video", "this one"];
        let vocab = Vocabulary::build(training, 1);
        assert_eq!(vocab.len(), 8);
        assert_eq!(vocab.word(0), Some("350"));
        let v = vocab.vectorize("These cameras cost a lot; this one!");
        let words: Vec<&str> = v.indices().iter().filter_map(|&i| vocab.word(i)).collect();
        assert_eq!(words, ["camera", "cost", "one", "this"]);
        assert!(vocab.vectorize("").indices().is_empty());
        assert!(vocab.vectorize("zoom zoom").indices().is_empty());
    }

    #[test]
    fn thresholds_count_tokens() {
        let customer = Vocabulary::build_preset(
            ["zoom zoom", "price"],
            VocabularyPreset::Customer,
            Reducer::Stem,
        );
        assert_eq!(Vec::<String>::from(customer.clone()), ["zoom"]);
        let json = serde_json::to_string(&customer).unwrap();
        assert_eq!(json, r#"["zoom"]"#);
        let back: Vocabulary = serde_json::from_str(&json).unwrap();
        assert_eq!(back.index_of("zoom"), Some(0));
    }

    #[test]
    fn lemma_vocabularies_reduce_as_the_authors_and_say_so_in_their_file() {
        let lemmas = super::super::WordForm::Lemma.reducer().unwrap_or_else(|e| panic!("{e}"));
        let training = ["The cameras has lenses", "it does zoom", "batteries"];
        let vocab = Vocabulary::build_reduced(training, 1, lemmas);
        let words: Vec<String> = vocab.clone().into();
        assert_eq!(words, ["battery", "camera", "doe", "ha", "it", "lens", "the", "zoom"]);
        let stems = Vocabulary::build(training, 1);
        assert_eq!(
            Vec::<String>::from(stems),
            ["batteri", "camera", "doe", "has", "it", "lens", "the", "zoom"]
        );
        // Looked up as built: "lenses" finds "lens", "battery" itself too.
        let v = vocab.vectorize("Lenses and battery");
        assert_eq!(v.indices(), [0, 5]);
        let json = serde_json::to_string(&vocab).unwrap();
        assert_eq!(
            json,
            r#"{"form":"lemma","words":["battery","camera","doe","ha","it","lens","the","zoom"]}"#
        );
        let back: Vocabulary = serde_json::from_str(&json).unwrap();
        assert_eq!(
            (back.form(), back.vectorize("lenses")),
            (WordForm::Lemma, vocab.vectorize("lens"))
        );
        assert_eq!(back, vocab);
    }

    #[test]
    fn sparse_vectors_are_sets() {
        let v = SparseVector::from_indices([5, 1, 5, 3]);
        assert_eq!(v.indices(), [1, 3, 5]);
        assert!(v.contains(3) && !v.contains(2));
        assert_eq!(v.to_dense(6), [0.0, 1.0, 0.0, 1.0, 0.0, 1.0]);
        assert_eq!(v.to_dense(2), [0.0, 1.0]);
    }
}
