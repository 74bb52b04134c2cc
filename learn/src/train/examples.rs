//! Training examples in the networks' terms (paper §4.2.5): for every turn, the set indices of
//! its input vector and the target action — speech class, location, spatial formation, state
//! target and, for the proposed system, the camera and attribute indices of the database
//! contents its utterance mentions.

use serde::{Deserialize, Serialize};

use crate::shop::{ATTRIBUTES, CAMERAS};

/// The shopkeeper action a turn should produce.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActionTarget {
    /// Speech class: 0 = silence, then the speech clusters (see `train::clusters`).
    pub speech: u32,
    pub location: u32,
    pub formation: u32,
    pub target: u32,
    /// Cameras whose contents the utterance mentions (all false when it mentions none).
    pub cameras: [bool; CAMERAS],
    /// Attributes the utterance mentions.
    pub attributes: [bool; ATTRIBUTES],
}

/// One turn: what the network reads and what it should output.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TurnExample {
    /// Set indices of the turn's input vector (`text::TurnLayout`), ascending.
    pub input: Vec<u32>,
    pub target: ActionTarget,
}

/// One interaction's turns, with the database it took place in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SequenceExample {
    /// The interaction's id in its dataset.
    pub interaction: usize,
    /// `H` of the interaction's database (`Database::has_matrix`).
    pub has: Vec<[f32; ATTRIBUTES]>,
    pub turns: Vec<TurnExample>,
    /// The position of the interaction's database in its dataset.
    #[serde(default)]
    pub database: usize,
    /// COREQA: each turn's shopkeeper utterance as tokens (`coreqa::words::tokens`); empty
    /// for the other systems.
    #[serde(default)]
    pub words: Vec<Vec<String>>,
}

impl SequenceExample {
    /// The inputs as slices, for `nets::input::Sequence`.
    pub fn input_slices(&self) -> Vec<&[u32]> {
        self.turns.iter().map(|t| t.input.as_slice()).collect()
    }
}
