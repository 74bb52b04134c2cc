//! COREQA's output vocabulary (§5.1: 1,702 words in the paper): every token of the training
//! shopkeeper utterances, tokenised as the authors' string search tokenises them (lower case,
//! `$` and `.` kept, `$350` → `$ 350`), after two specials — the end token and the unknown
//! word. Words outside it can only be said by retrieving them from a database fact.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::text::match_tokens;

/// The end token: the last target of every utterance, and the first decoder input.
pub const END: &str = "<end>";
/// The unknown word: what a target outside the vocabulary and the facts is.
pub const UNK: &str = "<unk>";

/// The output vocabulary; index 0 is [`END`], 1 is [`UNK`]. Stored as its word list.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "Vec<String>", into = "Vec<String>")]
pub struct Words {
    words: Vec<String>,
    index: HashMap<String, u32>,
}

impl Words {
    pub const END: u32 = 0;
    pub const UNK: u32 = 1;

    /// The vocabulary of `utterances`: the specials, then every token in order of first use.
    pub fn build<'a>(utterances: impl IntoIterator<Item = &'a str>) -> Words {
        let mut words = vec![END.to_owned(), UNK.to_owned()];
        let mut index: HashMap<String, u32> =
            words.iter().enumerate().map(|(i, w)| (w.clone(), i as u32)).collect();
        for utterance in utterances {
            for token in tokens(utterance) {
                if !index.contains_key(&token) {
                    index.insert(token.clone(), words.len() as u32);
                    words.push(token);
                }
            }
        }
        Words { words, index }
    }

    /// The vocabulary with `tokens` added after its words (those it lacks, in order).
    pub fn with_tokens(mut self, tokens: impl IntoIterator<Item = String>) -> Words {
        for token in tokens {
            if !self.index.contains_key(&token) {
                self.index.insert(token.clone(), self.words.len() as u32);
                self.words.push(token);
            }
        }
        self
    }

    pub fn len(&self) -> usize {
        self.words.len()
    }

    pub fn is_empty(&self) -> bool {
        self.words.is_empty()
    }

    /// The id of a token, if it is in the vocabulary.
    pub fn id(&self, token: &str) -> Option<u32> {
        self.index.get(token).copied()
    }

    /// The id of a token, [`Words::UNK`] outside the vocabulary.
    pub fn id_or_unk(&self, token: &str) -> u32 {
        self.id(token).unwrap_or(Words::UNK)
    }

    pub fn word(&self, id: u32) -> Option<&str> {
        self.words.get(id as usize).map(String::as_str)
    }
}

impl TryFrom<Vec<String>> for Words {
    type Error = String;

    fn try_from(words: Vec<String>) -> Result<Words, String> {
        if words.len() < 2 || words[0] != END || words[1] != UNK {
            return Err(format!("the word list must start with {END:?} and {UNK:?}"));
        }
        let mut index = HashMap::with_capacity(words.len());
        for (i, w) in words.iter().enumerate() {
            if index.insert(w.clone(), i as u32).is_some() {
                return Err(format!("word {w:?} is listed twice"));
            }
        }
        Ok(Words { words, index })
    }
}

impl From<Words> for Vec<String> {
    fn from(words: Words) -> Vec<String> {
        words.words
    }
}

/// The tokens COREQA reads and says: the authors' string-search tokens.
pub fn tokens(text: &str) -> Vec<String> {
    match_tokens(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builds_round_trips_and_refuses_bad_lists() {
        let words = Words::build(["It costs $350.", "it is black"]);
        assert_eq!(words.word(0), Some(END));
        assert_eq!(words.id("$"), Some(4));
        assert_eq!(words.id("350"), Some(5));
        assert_eq!(words.id_or_unk("zorki"), Words::UNK);
        assert_eq!(words.len(), 2 + 7);
        let json = serde_json::to_string(&words).unwrap();
        assert!(json.starts_with("[\"<end>\",\"<unk>\",\"it\""), "{json}");
        assert_eq!(serde_json::from_str::<Words>(&json).unwrap(), words);
        assert!(serde_json::from_str::<Words>("[\"a\"]").is_err());
        assert!(serde_json::from_str::<Words>("[\"<end>\",\"<unk>\",\"a\",\"a\"]").is_err());
    }
}
