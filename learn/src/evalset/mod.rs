//! Evaluation sets: the moments of interactions at which a person (or the
//! automatic judge) assesses each system's proposed next shopkeeper action.
//! The workbench imports them as studies; the judge scores them.
//!
//! An item is one (interaction, shopkeeper turn): the interaction so far, the
//! product database of that interaction, the ground truth and one output per
//! system. Readers for the file formats live beside this module
//! (`doering2021` for the authors' `predictions-458.csv`).

pub mod doering2021;
pub mod ours;
pub mod overlap;
mod validate;

pub use validate::{InvalidSet, MAX_CONTEXT_TURNS, MAX_SPEECH_BYTES};

use serde::{Deserialize, Serialize};

use crate::shop::{Attribute, Database};
use crate::sim::action::{
    Actor, CustomerAction, Location, ShopkeeperAction, SpatialFormation, StateTarget,
};

/// The error categories of the paper's §5.5 and Table 5, the workbench's
/// default choice for an incorrect label.
pub const PAPER_ERROR_CATEGORIES: [&str; 7] = [
    "repeated_utterance",
    "inappropriate_greeting",
    "copied_from_empty_database_cell",
    "wrong_attribute",
    "incorrect_information",
    "word_repetition",
    "other",
];

/// The instructions a study gives its evaluators unless a researcher writes its own
/// (Markdown): the paper's criterion for a correct action (§5.3) and its error categories with
/// Table 5's examples, one per category of [`PAPER_ERROR_CATEGORIES`].
pub const PAPER_GUIDELINES: &str = include_str!("guidelines.md");

/// The paper's two subsets of Table 4 (§5.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Subset {
    /// The shopkeeper should provide product information — including saying
    /// that the database has none (NOT SURE), which is how the paper's counts
    /// (223 of 456 judged actions per system) come out of the 458 turns.
    ProvidesInformation,
    Other,
}

impl Subset {
    /// The subset of a ground-truth shopkeeper action.
    pub fn of(action: ShopkeeperAction) -> Subset {
        match action {
            ShopkeeperAction::AnswersQuestionAboutFeature
            | ShopkeeperAction::IntroducesFeature
            | ShopkeeperAction::IntroducesCamera
            | ShopkeeperAction::NotSure => Subset::ProvidesInformation,
            _ => Subset::Other,
        }
    }

    /// The code used in files (`provides_information`, `other`).
    pub fn code(self) -> &'static str {
        match self {
            Subset::ProvidesInformation => "provides_information",
            Subset::Other => "other",
        }
    }
}

/// The action of one past turn, as the transcript shows it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContextTurn {
    pub actor: Actor,
    /// The action's code (`C_GREETS`, `S_INTRODUCES_CAMERA`, …).
    pub action: String,
    /// What was said (customer speech as recognised, errors included).
    pub utterance: String,
    pub location: Location,
    /// The shopkeeper's formation at that turn.
    pub spatial_formation: SpatialFormation,
    pub state_target: StateTarget,
    /// Whether the customer utterance carries speech-recognition noise, when known.
    pub asr_noise: Option<bool>,
}

/// What a shopkeeper does next: speech plus where and how to stand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionOutput {
    pub utterance: String,
    pub location: Location,
    pub spatial_formation: SpatialFormation,
    pub state_target: StateTarget,
}

/// The simulator's ground truth for the turn being judged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    pub action: ShopkeeperAction,
    pub output: ActionOutput,
    /// Camera of conversation (row index), if any.
    pub camera: Option<usize>,
    /// Attribute(s) of conversation.
    pub attributes: Vec<Attribute>,
    /// Whether the database held the information the turn is about.
    pub database_has_info: Option<bool>,
}

/// One system's proposal for the item.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SystemOutput {
    /// `proposed`, `baseline` or `coreqa` (never shown to evaluators).
    pub system: String,
    pub output: ActionOutput,
    /// The automatic judge's verdict (`learn::judge`), when the set was judged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub judgement: Option<Judgement>,
}

/// A verdict on one system output: the label and, for an incorrect one, the error category
/// (one of [`PAPER_ERROR_CATEGORIES`]).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Judgement {
    pub verdict: crate::stats::Verdict,
    pub category: Option<String>,
    /// Which of the judge's rules decided (a short name, for reading disagreements).
    pub rule: String,
}

/// One (interaction, shopkeeper turn) to judge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalItem {
    pub interaction_id: String,
    /// Index of the shopkeeper turn within the interaction (1-based).
    pub turn: u32,
    pub database_id: String,
    pub fold: Option<u32>,
    pub subset: Subset,
    /// The interaction so far, oldest first, ending with the customer turn
    /// the shopkeeper responds to.
    pub context: Vec<ContextTurn>,
    pub truth: Truth,
    pub outputs: Vec<SystemOutput>,
}

/// Items plus the database snapshots they refer to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalSet {
    pub items: Vec<EvalItem>,
    pub databases: Vec<Database>,
}

impl EvalSet {
    /// The database snapshot an item was recorded with.
    pub fn database(&self, id: &str) -> Option<&Database> {
        self.databases.iter().find(|d| d.id == id)
    }

    /// The systems present, in first-seen order.
    pub fn systems(&self) -> Vec<String> {
        let mut systems: Vec<String> = Vec::new();
        for output in self.items.iter().flat_map(|i| &i.outputs) {
            if !systems.contains(&output.system) {
                systems.push(output.system.clone());
            }
        }
        systems
    }
}

/// A customer's past action as a transcript turn.
pub(crate) fn customer_turn(
    action: CustomerAction,
    utterance: String,
    location: Location,
    spatial_formation: SpatialFormation,
    state_target: StateTarget,
) -> ContextTurn {
    ContextTurn {
        actor: Actor::Customer,
        action: action.code().to_owned(),
        utterance,
        location,
        spatial_formation,
        state_target,
        asr_noise: None,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_paper_guidelines_define_every_error_category() {
        for category in super::PAPER_ERROR_CATEGORIES {
            let row = format!("| {} |", category.replace('_', " "));
            assert!(super::PAPER_GUIDELINES.contains(&row), "{category} has no row");
        }
    }
}
