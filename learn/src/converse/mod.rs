//! The live shop (issue 22): a person plays the customer and trained systems answer turn by
//! turn, each against the product database *as it is now* — the paper's claim (§6: the
//! proposed system keeps answering correctly when products change, without retraining) made
//! something to try. A conversation is plain data ([`Conversation`]): the database in the shop
//! and the turns so far, each the customer's action and the answer of the system the person
//! follows. [`Shopkeepers::answer`] turns it into one [`Interaction`], the same input path as
//! training and `predict` (`Vocabularies::inputs`: the customer's words through the training
//! tokeniser, unknown words dropped), and predicts only its last turn.
//!
//! Nothing here keeps state between calls, so a caller (the workbench's `/shop` page) can hold
//! the conversation wherever it likes and replay it against an edited database by answering
//! every prefix again ([`Shopkeepers::replay`]).

mod customer;
mod edit;
mod shopkeepers;
mod transcript;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

pub use customer::{
    CustomerMove, SPEECH_LIMIT, SuggestionGroup, Suggestions, hear, location_after,
};
pub use edit::{CELL_LIMIT, Catalog, DatabaseEdit, EditError, check_database};
pub use shopkeepers::{Shopkeepers, simulated};
pub use transcript::{CSV_COLUMNS, TranscriptTurn, to_csv, to_eval_set};

use crate::evalset::ActionOutput;
use crate::shop::{ATTRIBUTES, CAMERAS, Cell, Database};
use crate::sim::asr::AsrKind;
use crate::sim::record::{Step, Turn};
use crate::sim::{
    CustomerAction, Interaction, Location, ShopkeeperAction, SpatialFormation, StateTarget,
};
use crate::train::TrainError;

/// Turns one conversation may hold (simulated interactions have 16 ± 8); with
/// `app`'s 12 database versions it keeps a request under the server's 64 KiB.
pub const TURN_LIMIT: usize = 40;

/// Why the live shop could not answer.
#[derive(Debug, thiserror::Error)]
pub enum ConverseError {
    #[error("{dir}: no trained runs (expected proposed/, baseline/ or coreqa/ run directories)")]
    NoRuns { dir: PathBuf },
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error("a conversation holds at most {TURN_LIMIT} turns")]
    TooLong,
    #[error("the customer has left; start a new conversation")]
    Left,
    #[error("the customer must enter the shop first")]
    NotEntered,
    #[error("{0}")]
    Move(String),
}

/// The customer's side of one turn, as the systems receive it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CustomerTurn {
    pub action: CustomerAction,
    /// Where the customer stands after the action.
    pub location: Location,
    /// What the customer meant to say (empty for a silent action).
    pub said: String,
    /// What the systems hear: `said` after the speech recogniser (the same with ASR off).
    pub heard: String,
    /// What the recogniser did, when it was on and there was speech.
    pub asr: Option<AsrKind>,
    /// For a question: the attribute asked about, when the person said (picking a suggested
    /// question says it); the simulator's shopkeeper needs it to answer.
    #[serde(default)]
    pub topic: Option<crate::shop::Attribute>,
}

/// One turn of a conversation: the customer's action, the database in the shop then, and the
/// shopkeeper's answer that the conversation continued with (the followed system's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiveTurn {
    pub customer: CustomerTurn,
    /// Index into [`Conversation::databases`].
    pub database: usize,
    pub shopkeeper: ActionOutput,
    /// Which system's answer `shopkeeper` is.
    pub followed: String,
}

/// A conversation so far: its turns, the databases they were answered against (each edit of
/// the products is a new entry), and the seed of the simulator's random choices.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Conversation {
    pub seed: u64,
    pub databases: Vec<Database>,
    pub turns: Vec<LiveTurn>,
}

impl Conversation {
    /// Checks what a browser may have sent: bounded, every turn's database present, every
    /// database shaped and bounded like an imported one, distinct database ids.
    pub fn check(&self) -> Result<(), ConverseError> {
        if self.turns.len() > TURN_LIMIT || self.databases.len() > TURN_LIMIT + 1 {
            return Err(ConverseError::TooLong);
        }
        for (k, db) in self.databases.iter().enumerate() {
            edit::check_database(db)
                .map_err(|e| ConverseError::Move(format!("database {}: {e}", db.id)))?;
            if self.databases[..k].iter().any(|d| d.id == db.id) {
                return Err(ConverseError::Move(format!("database {} appears twice", db.id)));
            }
        }
        for (k, t) in self.turns.iter().enumerate() {
            if t.database >= self.databases.len() {
                return Err(ConverseError::Move(format!("turn {}: no such database", k + 1)));
            }
            let bounded = |text: &str| {
                text.chars().count() <= SPEECH_LIMIT && !text.chars().any(char::is_control)
            };
            if !bounded(&t.customer.said)
                || !bounded(&t.customer.heard)
                || !bounded(&t.shopkeeper.utterance)
            {
                return Err(ConverseError::Move(format!(
                    "turn {}: utterances are limited to {SPEECH_LIMIT} printable characters",
                    k + 1
                )));
            }
            let entered = t.customer.action == CustomerAction::Enters;
            if entered != (k == 0)
                || (k + 1 < self.turns.len() && t.customer.action == CustomerAction::Leaves)
            {
                return Err(ConverseError::Move(format!(
                    "turn {}: a conversation enters first, once, and ends when the customer leaves",
                    k + 1
                )));
            }
        }
        Ok(())
    }

    /// Where the customer stands now (the door before entering).
    pub fn customer_location(&self) -> Location {
        self.turns.last().map_or(Location::Door, |t| t.customer.location)
    }

    /// Whether the customer may do `action` next: enter first and only once, nothing after
    /// leaving. The one place these rules live; the move and the answer both ask it.
    pub fn check_next(&self, action: CustomerAction) -> Result<(), ConverseError> {
        if self.over() {
            return Err(ConverseError::Left);
        }
        match (self.turns.is_empty(), action == CustomerAction::Enters) {
            (true, false) => Err(ConverseError::NotEntered),
            (false, true) => Err(ConverseError::Move("the customer is already in the shop".into())),
            _ => Ok(()),
        }
    }

    /// Whether the customer has left (the conversation is over).
    pub fn over(&self) -> bool {
        self.turns.last().is_some_and(|t| t.customer.action == CustomerAction::Leaves)
    }

    /// The interaction the systems read: the turns so far and `next`, whose shopkeeper side is
    /// what is to be predicted (its fields are never read as input).
    pub fn interaction(&self, next: &CustomerTurn, database: &Database) -> Interaction {
        let mut turns = Vec::with_capacity(self.turns.len() + 1);
        // The shopkeeper's formation and target as the customer acts: the previous answer's
        // (the simulator's customer steps carry the shopkeeper's state the same way).
        let mut stance = (SpatialFormation::None, StateTarget::None);
        for (index, t) in self.turns.iter().enumerate() {
            turns.push(Turn {
                index,
                customer: customer_step(&t.customer, stance),
                shopkeeper: shopkeeper_step(&t.shopkeeper),
            });
            stance = (t.shopkeeper.spatial_formation, t.shopkeeper.state_target);
        }
        let pending = ActionOutput {
            utterance: String::new(),
            location: Location::ServiceCounter,
            spatial_formation: SpatialFormation::None,
            state_target: StateTarget::None,
        };
        turns.push(Turn {
            index: self.turns.len(),
            customer: customer_step(next, stance),
            shopkeeper: shopkeeper_step(&pending),
        });
        Interaction { id: 0, database: database.id.clone(), turns }
    }
}

fn customer_step(
    c: &CustomerTurn,
    (formation, target): (SpatialFormation, StateTarget),
) -> Step<CustomerAction> {
    Step {
        action: c.action,
        location: c.location,
        formation,
        target,
        utterance: c.heard.clone(),
        camera: c.location.as_camera(),
        attributes: Vec::new(),
        has_information: None,
        mentions: Vec::new(),
        asr: c.asr,
        intended: (!c.said.is_empty()).then(|| c.said.clone()),
        worker: None,
    }
}

fn shopkeeper_step(s: &ActionOutput) -> Step<ShopkeeperAction> {
    Step {
        // The action is ground truth, which a live conversation has not; inputs never read it.
        action: ShopkeeperAction::None,
        location: s.location,
        formation: s.spatial_formation,
        target: s.state_target,
        utterance: s.utterance.clone(),
        camera: None,
        attributes: Vec::new(),
        has_information: None,
        mentions: Vec::new(),
        asr: None,
        intended: None,
        worker: None,
    }
}

/// The proposed network's database addressing for one answer: why it said what it said.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Addressing {
    /// The camera index (sigmoid per camera row); the arg-max is the row copied from.
    pub cameras: [f32; CAMERAS],
    /// The attribute index (sigmoid per attribute column).
    pub attributes: [f32; ATTRIBUTES],
    /// The has-information scalar (Eq. 1).
    pub has_information: f32,
}

/// One system's answer to the customer's turn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    pub system: String,
    pub output: ActionOutput,
    /// Proposed and baseline: the speech cluster's typical utterance before filling, and the
    /// cluster (tree-cut id) it came from; empty for COREQA and silence.
    pub template: String,
    pub speech_cluster: Option<usize>,
    /// Proposed only.
    pub addressing: Option<Addressing>,
    /// Cells the copy step read that are empty in this database.
    pub copied_empty: Vec<Cell>,
}

/// The name under which the simulator's own shopkeeper answers: the ground truth.
pub const SIMULATOR: &str = "simulator";
