//! Utterance vectors for speech clustering (§4.2.4): binary n-hot n-grams (n = 1, 2, 3), keywords,
//! numbers and attribute symbols, each group scaled by its weight (paper: 1, 3, 3, 9), kept as
//! sorted feature lists over the distinct vectors so that distances are exact integer arithmetic.

use std::collections::{HashMap, HashSet};
use std::sync::LazyLock;

use super::tokens::{Token, tokenize};
use crate::shop::ATTRIBUTES;
use crate::text::Reducer;

/// The weight of each feature group; a weight of 0 leaves the group out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureWeights {
    pub ngram: u32,
    pub keyword: u32,
    pub number: u32,
    pub symbol: u32,
}

impl Default for FeatureWeights {
    /// The paper's weights: n-grams 1, keywords 3, numbers 3, attribute symbols 9.
    fn default() -> Self {
        FeatureWeights { ngram: 1, keyword: 3, number: 3, symbol: 9 }
    }
}

/// How utterances become vectors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VectorConfig {
    pub weights: FeatureWeights,
    /// A feature is kept only if at least this many distinct token sequences contain it (the
    /// authors' minCount = 2): a feature of one utterance alone cannot make two utterances alike,
    /// it only pushes that one away from all others.
    pub min_count: usize,
    /// Replace words (not numbers) by their reduced form, as the learner's bag of words does:
    /// Snowball stems by default, the authors' WordNet lemmas under `--words lemma`
    /// ([`crate::text::Reducer`]); `None` keeps the words as they are.
    pub words: Option<Reducer>,
}

impl Default for VectorConfig {
    fn default() -> Self {
        VectorConfig {
            weights: FeatureWeights::default(),
            min_count: 2,
            words: Some(Reducer::Stem),
        }
    }
}

/// The vectors of a list of utterances, stored once per distinct vector.
#[derive(Clone, Debug)]
pub struct UtteranceVectors {
    /// Sorted feature ids of each distinct vector.
    pub(super) vectors: Vec<Vec<u32>>,
    /// Squared norm of each distinct vector.
    pub(super) norms: Vec<u32>,
    /// The distinct vector of each utterance.
    pub(super) of_utterance: Vec<u32>,
    /// Squared weight of each feature.
    pub(super) weight_sq: Vec<u32>,
    /// Features per group, in the order n-grams, keywords, numbers, symbols.
    pub group_sizes: [usize; 4],
}

impl UtteranceVectors {
    /// Number of utterances.
    pub fn len(&self) -> usize {
        self.of_utterance.len()
    }

    /// Whether there are no utterances.
    pub fn is_empty(&self) -> bool {
        self.of_utterance.is_empty()
    }

    /// Number of distinct vectors (identical utterances share one).
    pub fn distinct(&self) -> usize {
        self.vectors.len()
    }

    /// Number of features over all groups.
    pub fn features(&self) -> usize {
        self.weight_sq.len()
    }

    /// The distinct vector id of each utterance.
    pub fn of_utterance(&self) -> &[u32] {
        &self.of_utterance
    }

    /// Squared Euclidean distance between two distinct vectors (exact).
    pub fn squared_distance(&self, a: usize, b: usize) -> u32 {
        let (mut i, mut j, mut dot) = (0, 0, 0);
        let (va, vb) = (&self.vectors[a], &self.vectors[b]);
        while i < va.len() && j < vb.len() {
            match va[i].cmp(&vb[j]) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    dot += self.weight_sq[va[i] as usize];
                    i += 1;
                    j += 1;
                }
            }
        }
        self.norms[a] + self.norms[b] - 2 * dot
    }
}

/// NLTK's English stop words (via the `stop-words` crate) and their forms under `reducer`: the
/// tokens that are never keywords.
fn stop_words_reduced(reducer: Reducer) -> HashSet<String> {
    let words = stop_words::get("en");
    words.iter().map(|w| w.to_string()).chain(words.iter().map(|w| reducer.word(w))).collect()
}

/// [`stop_words_reduced`] with stems, built once.
static STOP_WORDS: LazyLock<HashSet<String>> = LazyLock::new(|| stop_words_reduced(Reducer::Stem));

/// The stop words and their forms under `words`: stems unless words are lemmatised.
fn stop_words(words: Option<Reducer>) -> std::borrow::Cow<'static, HashSet<String>> {
    match words {
        Some(reducer @ Reducer::Lemma(_)) => std::borrow::Cow::Owned(stop_words_reduced(reducer)),
        Some(Reducer::Stem) | None => std::borrow::Cow::Borrowed(&STOP_WORDS),
    }
}

/// Feature key before ids are assigned: which group, and the interned token ids it spans.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Key {
    Ngram([u32; 3]),
    Keyword(u32),
    Number(u32),
    Symbol(u32),
}

const NONE: u32 = u32::MAX;

/// Builds the vectors of `utterances` with vocabularies taken from these utterances.
pub fn vectorize(utterances: &[&str], config: &VectorConfig) -> UtteranceVectors {
    // Intern tokens: symbols take ids 0..ATTRIBUTES, words follow.
    let mut ids: HashMap<Token, u32> = HashMap::new();
    let mut words: Vec<Token> = Vec::new();
    let mut intern = |t: Token| -> u32 {
        if let Token::Symbol(a) = t {
            return a.index() as u32;
        }
        let next = (ATTRIBUTES + words.len()) as u32;
        *ids.entry(t.clone()).or_insert_with(|| {
            words.push(t);
            next
        })
    };
    let mut sequences: Vec<Vec<u32>> = Vec::new();
    let mut of_sequence: HashMap<Vec<u32>, u32> = HashMap::new();
    let mut raw_seen: HashMap<&str, u32> = HashMap::new();
    let mut utterance_sequence = Vec::with_capacity(utterances.len());
    for &u in utterances {
        let id = match raw_seen.get(u) {
            Some(&id) => id,
            None => {
                let seq: Vec<u32> = tokenize(u)
                    .into_iter()
                    .map(|t| match config.words {
                        Some(reducer) if t.number().is_none() => match t {
                            Token::Word(w) => Token::Word(reducer.word(&w)),
                            symbol => symbol,
                        },
                        _ => t,
                    })
                    .map(&mut intern)
                    .collect();
                let next = sequences.len() as u32;
                let id = *of_sequence.entry(seq.clone()).or_insert_with(|| {
                    sequences.push(seq);
                    next
                });
                raw_seen.insert(u, id);
                id
            }
        };
        utterance_sequence.push(id);
    }
    let token = |id: u32| -> Option<&Token> { words.get((id as usize).checked_sub(ATTRIBUTES)?) };
    let stop = stop_words(config.words);
    let keyword = |id: u32| {
        token(id).is_some_and(|t| {
            t.has_letter() && !matches!(t, Token::Word(w) if stop.contains(w.as_str()))
        })
    };
    let mut number_ids: HashMap<String, u32> = HashMap::new();
    let number_of: Vec<Option<u32>> = (0..(ATTRIBUTES + words.len()) as u32)
        .map(|id| {
            let n = token(id)?.number()?;
            let next = number_ids.len() as u32;
            Some(*number_ids.entry(n).or_insert(next))
        })
        .collect();

    // Feature keys of each distinct sequence, then document frequencies over sequences.
    let w = config.weights;
    let keys_of = |seq: &[u32]| -> Vec<Key> {
        let mut keys = Vec::new();
        if w.ngram > 0 {
            for n in 1..=3 {
                for gram in seq.windows(n) {
                    let mut k = [NONE; 3];
                    k[..n].copy_from_slice(gram);
                    keys.push(Key::Ngram(k));
                }
            }
        }
        for &t in seq {
            if w.keyword > 0 && keyword(t) {
                keys.push(Key::Keyword(t));
            }
            if w.number > 0
                && let Some(n) = number_of[t as usize]
            {
                keys.push(Key::Number(n));
            }
            if w.symbol > 0 && (t as usize) < ATTRIBUTES {
                keys.push(Key::Symbol(t));
            }
        }
        keys.sort_unstable();
        keys.dedup();
        keys
    };
    let sequence_keys: Vec<Vec<Key>> = sequences.iter().map(|s| keys_of(s)).collect();
    let mut frequency: HashMap<Key, usize> = HashMap::new();
    for keys in &sequence_keys {
        for &k in keys {
            *frequency.entry(k).or_default() += 1;
        }
    }
    let mut kept: Vec<Key> =
        frequency.into_iter().filter(|&(_, f)| f >= config.min_count).map(|(k, _)| k).collect();
    kept.sort_unstable();
    let mut group_sizes = [0; 4];
    let weight_sq: Vec<u32> = kept
        .iter()
        .map(|k| {
            let (group, weight) = match k {
                Key::Ngram(_) => (0, w.ngram),
                Key::Keyword(_) => (1, w.keyword),
                Key::Number(_) => (2, w.number),
                Key::Symbol(_) => (3, w.symbol),
            };
            group_sizes[group] += 1;
            weight * weight
        })
        .collect();
    let feature: HashMap<Key, u32> = kept.iter().enumerate().map(|(i, &k)| (k, i as u32)).collect();

    // Distinct vectors (sequences can coincide once rare features are gone).
    let mut vectors: Vec<Vec<u32>> = Vec::new();
    let mut of_vector: HashMap<Vec<u32>, u32> = HashMap::new();
    let vector_of_sequence: Vec<u32> = sequence_keys
        .iter()
        .map(|keys| {
            let mut v: Vec<u32> = keys.iter().filter_map(|k| feature.get(k).copied()).collect();
            v.sort_unstable();
            let next = vectors.len() as u32;
            *of_vector.entry(v.clone()).or_insert_with(|| {
                vectors.push(v);
                next
            })
        })
        .collect();
    let norms = vectors.iter().map(|v| v.iter().map(|&f| weight_sq[f as usize]).sum()).collect();
    UtteranceVectors {
        vectors,
        norms,
        of_utterance: utterance_sequence.iter().map(|&s| vector_of_sequence[s as usize]).collect(),
        weight_sq,
        group_sizes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(utterances: &[&str], config: VectorConfig, pairs: &[(usize, usize, u32)]) {
        let v = vectorize(utterances, &config);
        for &(a, b, expected) in pairs {
            let (da, db) = (v.of_utterance[a] as usize, v.of_utterance[b] as usize);
            assert_eq!(v.squared_distance(da, db), expected, "utterances {a} and {b}");
        }
    }

    #[test]
    fn squared_distances_follow_the_weights() {
        let no_min = VectorConfig { min_count: 1, words: None, ..VectorConfig::default() };
        // "it weighs <weight>" vs "it weighs 300 grams": n-grams {<weight>, weighs <weight>,
        // it weighs <weight>} vs {300, grams, weighs 300, 300 grams, it weighs 300,
        // weighs 300 grams}: 9 n-grams; keyword grams ×3 → 9; number 300 ×3 → 9; symbol ×9 → 81.
        check(&["it weighs <weight>", "it weighs 300 grams"], no_min, &[(0, 1, 9 + 9 + 9 + 81)]);
        // Identical after tokenisation: distance 0 and one distinct vector.
        check(&["It's black.", "it's black"], no_min, &[(0, 1, 0)]);
        let v = vectorize(&["It's black.", "it's black", "it's red"], &no_min);
        assert_eq!(v.distinct(), 2);
        assert_eq!(v.group_sizes, [5, 2, 0, 0]); // it's, black, red, it's black, it's red
        // With the authors' min count, features of one sequence alone vanish.
        let v = vectorize(&["it is red", "it is blue", "it is red"], &VectorConfig::default());
        assert_eq!(v.group_sizes, [3, 0, 0, 0]); // it, is, it is
        assert_eq!(v.distinct(), 1);
        // Stemming joins inflections; "does" stems to a stop word's stem, not a keyword.
        let stemmed = VectorConfig { min_count: 1, ..VectorConfig::default() };
        check(&["it has modes", "it has mode"], stemmed, &[(0, 1, 0)]);
        let v = vectorize(&["does it", "it does"], &stemmed);
        assert_eq!(v.group_sizes[1], 0);
        // The authors' WordNet lemmas: "has" becomes "ha" (NLTK's noun lemma), and "does"
        // "doe", still a stop word's form.
        let wordnet = crate::text::WordForm::Lemma.reducer().unwrap_or_else(|e| panic!("{e}"));
        let lemmas = VectorConfig { min_count: 1, words: Some(wordnet), ..VectorConfig::default() };
        check(&["it has modes", "it ha mode"], lemmas, &[(0, 1, 0)]);
        let v = vectorize(&["it has", "it ha"], &stemmed);
        assert_ne!(v.squared_distance(v.of_utterance[0] as usize, v.of_utterance[1] as usize), 0);
        assert_eq!(vectorize(&["does it", "it does"], &lemmas).group_sizes[1], 0);
    }

    #[test]
    fn groups_can_be_left_out() {
        let only_symbols = VectorConfig {
            weights: FeatureWeights { ngram: 0, keyword: 0, number: 0, symbol: 9 },
            min_count: 1,
            words: Some(Reducer::Stem),
        };
        check(&["it is <price>", "only <price> and <color>"], only_symbols, &[(0, 1, 81)]);
        let no_symbols = VectorConfig {
            weights: FeatureWeights { symbol: 0, ..FeatureWeights::default() },
            min_count: 1,
            words: Some(Reducer::Stem),
        };
        // n-grams "<price>" vs "<color>": 2 unigrams differ.
        check(&["<price>", "<color>"], no_symbols, &[(0, 1, 2)]);
    }

    #[test]
    fn empty_and_odd_input() {
        let v = vectorize(&[], &VectorConfig::default());
        assert!(v.is_empty() && v.distinct() == 0);
        let v = vectorize(
            &["", "?!", "日本語 です", ""],
            &VectorConfig { min_count: 1, ..Default::default() },
        );
        assert_eq!(v.len(), 4);
        assert_eq!(v.of_utterance[0], v.of_utterance[1]);
        assert_eq!(
            v.squared_distance(v.of_utterance[0] as usize, v.of_utterance[2] as usize),
            v.norms[v.of_utterance[2] as usize]
        );
    }
}
