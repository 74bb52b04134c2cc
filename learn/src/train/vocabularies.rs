//! The bag-of-words vocabularies (paper §4.2.2) and COREQA's output vocabulary, and over which
//! interactions they are counted: the fold's training databases (ours: nothing of the
//! validation or test databases reaches the inputs) or every database of the dataset, as the
//! authors' preprocessing did (`datapreprocessing2_dbl.py` fits its customer and shopkeeper
//! `UtteranceVectorizer`s and COREQA's `db_and_output_vocab.csv` on the interactions of all 11
//! databases before any fold is drawn). A word seen only in the held-out databases then has an
//! input of its own whose weights no training example moves, and a COREQA can say a word only
//! the test database's shopkeeper said.

use serde::{Deserialize, Serialize};

use super::error::TrainError;
use crate::nets::coreqa::{DatabaseFacts, Words};
use crate::shop::{Attribute, CAMERAS};
use crate::sim::Interaction;
use crate::text::{Reducer, SparseVector, TurnInput, TurnLayout, Vocabulary, VocabularyPreset};

/// Over which interactions the vocabularies are counted (a protocol switch,
/// `reproduce::protocol`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VocabularySource {
    /// The fold's training databases (ours).
    #[default]
    Training,
    /// Every database of the dataset, held-out ones included (the authors').
    All,
}

impl VocabularySource {
    pub fn name(self) -> &'static str {
        match self {
            VocabularySource::Training => "training",
            VocabularySource::All => "all",
        }
    }

    pub fn from_name(name: &str) -> Option<VocabularySource> {
        match name {
            "training" => Some(VocabularySource::Training),
            "all" => Some(VocabularySource::All),
            _ => None,
        }
    }

    pub fn is_training(&self) -> bool {
        *self == VocabularySource::Training
    }
}

/// The two bag-of-words models (§4.2.2).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Vocabularies {
    pub customer: Vocabulary,
    pub shopkeeper: Vocabulary,
    /// COREQA's output vocabulary; absent for the other systems.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub words: Option<Words>,
}

impl Vocabularies {
    /// Vocabularies of the given (training) interactions, with the authors' thresholds, their
    /// words reduced by `reducer`.
    pub fn build(training: &[&Interaction], reducer: Reducer) -> Vocabularies {
        let turns = || training.iter().flat_map(|i| &i.turns);
        Vocabularies {
            customer: Vocabulary::build_preset(
                turns().map(|t| t.customer.utterance.as_str()),
                VocabularyPreset::Customer,
                reducer,
            ),
            shopkeeper: Vocabulary::build_preset(
                turns().map(|t| t.shopkeeper.utterance.as_str()),
                VocabularyPreset::Shopkeeper,
                reducer,
            ),
            words: None,
        }
    }

    /// [`Vocabularies::build`] plus COREQA's output vocabulary of the same interactions (its
    /// words as said, never reduced).
    pub fn build_with_words(training: &[&Interaction], reducer: Reducer) -> Vocabularies {
        let words = Words::build(
            training.iter().flat_map(|i| &i.turns).map(|t| t.shopkeeper.utterance.as_str()),
        );
        Vocabularies { words: Some(words), ..Vocabularies::build(training, reducer) }
    }

    /// [`Vocabularies::build`] plus the authors' COREQA's one vocabulary
    /// (`datapreprocessing2_dbl.py`): the training shopkeeper utterances' tokens, then every
    /// value token of `facts` (all of the dataset's databases: a word must be in the vocabulary
    /// to be copied), the attribute and camera tokens, and `<go>`.
    pub fn build_with_authors_words(
        training: &[&Interaction],
        facts: &[DatabaseFacts],
        reducer: Reducer,
    ) -> Vocabularies {
        use crate::nets::coreqa_based::facts::{attribute_token, camera_token};
        let mut built = Vocabularies::build_with_words(training, reducer);
        let words = built.words.take().expect("build_with_words builds words");
        let values = facts.iter().flat_map(|f| f.values.iter().flatten().cloned());
        let names = Attribute::ALL
            .iter()
            .map(|&a| attribute_token(a))
            .chain((0..CAMERAS).map(camera_token));
        let go = std::iter::once(crate::nets::coreqa_based::GO.to_owned());
        built.words = Some(words.with_tokens(values.chain(names).chain(go)));
        built
    }

    pub fn layout(&self) -> TurnLayout {
        TurnLayout::new(&self.customer, &self.shopkeeper)
    }

    /// The set indices of every turn's input vector.
    pub fn inputs(&self, interaction: &Interaction) -> Result<Vec<Vec<u32>>, TrainError> {
        let layout = self.layout();
        let empty = SparseVector::default();
        let mut previous: Option<(SparseVector, usize)> = None;
        let mut out = Vec::with_capacity(interaction.turns.len());
        for turn in &interaction.turns {
            let customer = self.customer.vectorize(&turn.customer.utterance);
            let (speech, location) = match &previous {
                Some((speech, location)) => (speech, *location),
                None => (&empty, 0),
            };
            let input = TurnInput {
                previous_shopkeeper_speech: speech,
                previous_shopkeeper_location: location,
                spatial_formation: turn.customer.formation.index(),
                state_target: turn.customer.target.index(),
                customer_speech: &customer,
                customer_location: turn.customer.location.index(),
            };
            let encoded = layout.encode(&input).map_err(|e| {
                TrainError::Data(format!(
                    "interaction {}, turn {}: {e}",
                    interaction.id, turn.index
                ))
            })?;
            let mut indices = encoded.indices().to_vec();
            if previous.is_none() {
                // s₋₁ is all zeros: drop the placeholder location bit (the block after the
                // shopkeeper words).
                let placeholder = self.shopkeeper.len() as u32;
                indices.retain(|&i| i != placeholder);
            }
            out.push(indices);
            previous = Some((
                self.shopkeeper.vectorize(&turn.shopkeeper.utterance),
                turn.shopkeeper.location.index(),
            ));
        }
        Ok(out)
    }
}
