//! Simulated interactions with their ground truth, and the interactions file
//! (`interactions.csv`, documented in `fixtures/README.md`): one row per action,
//! the customer's and then the shopkeeper's row of each turn. Later stages read
//! it back with [`read_interactions`], which names the file and line of any fault.

mod read;

pub use read::{load_interactions, read_interactions};

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::shop::Attribute;
use crate::sim::action::{
    Actor, CustomerAction, Location, ShopkeeperAction, SpatialFormation, StateTarget, camera_code,
};
use crate::sim::asr::AsrKind;
use crate::sim::utterances::Mention;

/// The interactions file's columns, in order.
pub const COLUMNS: [&str; 16] = [
    "interaction_id",
    "database_id",
    "turn",
    "actor",
    "action",
    "location",
    "spatial_formation",
    "state_target",
    "utterance",
    "camera",
    "attributes",
    "has_information",
    "mentions",
    "asr",
    "intended",
    "worker",
];

/// One action of one actor, with the state it leaves and its ground truth.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Step<A> {
    pub action: A,
    /// Where the actor stands after the action.
    pub location: Location,
    /// The shopkeeper's formation towards the customer after the action.
    pub formation: SpatialFormation,
    pub target: StateTarget,
    /// What was said: for the customer, what the recogniser heard; empty if silent.
    pub utterance: String,
    /// The camera of conversation after the action (0-based row).
    pub camera: Option<usize>,
    /// The attributes the action is about: asked, answered or introduced.
    pub attributes: Vec<Attribute>,
    /// For actions about an attribute: whether the database holds the value.
    pub has_information: Option<bool>,
    /// Database values copied into the utterance, with their byte ranges.
    pub mentions: Vec<Mention>,
    /// For customer speech: what the recogniser did to it.
    pub asr: Option<AsrKind>,
    /// For customer speech: the utterance as the customer meant it.
    pub intended: Option<String>,
    /// For shopkeeper speech: the (crowd) worker whose template it is.
    pub worker: Option<String>,
}

/// A customer action and the shopkeeper's response (the paper's "turn").
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Turn {
    pub index: usize,
    pub customer: Step<CustomerAction>,
    pub shopkeeper: Step<ShopkeeperAction>,
}

/// One customer's visit to the shop, from entering to leaving.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Interaction {
    pub id: usize,
    /// The product database in the shop at the time (its id, the file stem).
    pub database: String,
    pub turns: Vec<Turn>,
}

/// Why an interactions file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InteractionsError {
    #[error("{path}: cannot read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}:{line}: malformed CSV: {message}")]
    Csv { path: PathBuf, line: u64, message: String },
    #[error("{path}:1: expected the header {expected}, found {found:?}")]
    Header { path: PathBuf, expected: String, found: String },
    #[error("{path}:{line}: column {column}: {message}")]
    Field { path: PathBuf, line: u64, column: &'static str, message: String },
    #[error("{path}:{line}: {message}")]
    Sequence { path: PathBuf, line: u64, message: String },
}

fn join<T>(items: &[T], f: impl Fn(&T) -> String) -> String {
    items.iter().map(f).collect::<Vec<_>>().join(";")
}

fn step_record<A: std::fmt::Display>(
    interaction: &Interaction,
    turn: usize,
    actor: Actor,
    step: &Step<A>,
) -> [String; 16] {
    let mention = |m: &Mention| {
        format!("{}:{}@{}..{}", camera_code(m.cell.camera), m.cell.attribute, m.start, m.end)
    };
    [
        interaction.id.to_string(),
        interaction.database.clone(),
        turn.to_string(),
        actor.to_string(),
        step.action.to_string(),
        step.location.to_string(),
        step.formation.to_string(),
        step.target.to_string(),
        step.utterance.clone(),
        step.camera.map(camera_code).unwrap_or_default(),
        join(&step.attributes, |a| a.column().to_owned()),
        step.has_information.map(|h| h.to_string()).unwrap_or_default(),
        join(&step.mentions, mention),
        step.asr.map(|k| k.to_string()).unwrap_or_default(),
        step.intended.clone().unwrap_or_default(),
        step.worker.clone().unwrap_or_default(),
    ]
}

/// Writes interactions in the file format (UTF-8 CSV, `\n` line ends).
pub fn write_interactions(interactions: &[Interaction]) -> String {
    let mut writer =
        csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    let written = (|| -> csv::Result<()> {
        writer.write_record(COLUMNS)?;
        for interaction in interactions {
            for turn in &interaction.turns {
                let t = turn.index;
                writer.write_record(step_record(
                    interaction,
                    t,
                    Actor::Customer,
                    &turn.customer,
                ))?;
                writer.write_record(step_record(
                    interaction,
                    t,
                    Actor::Shopkeeper,
                    &turn.shopkeeper,
                ))?;
            }
        }
        writer.flush()?;
        Ok(())
    })();
    written.expect("writing CSV to memory cannot fail");
    String::from_utf8(writer.into_inner().expect("flushed above")).expect("UTF-8 fields")
}
