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
mod transcript;

use std::path::{Path, PathBuf};

use candle_core::Device;
use serde::{Deserialize, Serialize};

pub use customer::{
    CustomerMove, SPEECH_LIMIT, SuggestionGroup, Suggestions, hear, location_after,
};
pub use edit::{CELL_LIMIT, Catalog, DatabaseEdit, EditError, check_database};
pub use transcript::{CSV_COLUMNS, TranscriptTurn, to_csv, to_eval_set};

use crate::evalset::ActionOutput;
use crate::shop::{ATTRIBUTES, CAMERAS, Cell, Database};
use crate::sim::asr::AsrKind;
use crate::sim::interaction::Episode;
use crate::sim::record::{Step, Turn};
use crate::sim::voice::Voicing;
use crate::sim::{
    AsrModel, CustomerAction, Interaction, Location, Policy, ShopkeeperAction, SpatialFormation,
    StateTarget, UtteranceBank,
};
use crate::train::{Run, TrainError, predict_last};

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

/// The simulator's shopkeeper's answer to `next` after `conversation` — the ground truth a
/// simulated interaction would carry: the customer's turns replayed through the simulator's
/// memory and if-then rules (`Episode::respond`), its random choices seeded by `seed`. Its own
/// earlier answers, not the followed system's, are what its memory holds.
pub fn simulated(
    conversation: &Conversation,
    next: &CustomerTurn,
    database: &Database,
    bank: &UtteranceBank,
    seed: u64,
) -> Turn {
    use rand::SeedableRng;
    let voicing = Voicing::new(database, bank);
    let policy = Policy::default();
    let rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut episode = Episode::new(database, bank, &voicing, &policy, &AsrModel::PERFECT, rng);
    let mut last = None;
    for (index, c) in conversation.turns.iter().map(|t| &t.customer).chain([next]).enumerate() {
        let walk_to = (c.action == CustomerAction::WalksToCamera).then_some(c.location);
        let speech = (c.heard.clone(), c.asr, (!c.said.is_empty()).then(|| c.said.clone()));
        last = Some(episode.respond(index, c.action, walk_to, c.topic, speech));
    }
    last.expect("at least the next turn")
}

/// The trained systems of one fold, loaded once and shared by every conversation.
pub struct Shopkeepers {
    /// The fold directory the runs came from.
    pub dir: PathBuf,
    pub fold: usize,
    runs: Vec<Run>,
    device: Device,
    /// The simulator's utterances: suggestions for the customer and the simulator's answers.
    pub bank: UtteranceBank,
}

impl Shopkeepers {
    /// Loads every run directory (`proposed/`, `baseline/`, `coreqa/`, …) inside `dir`, or
    /// `dir` itself when it is one run.
    pub fn load(dir: &Path, device: &Device) -> Result<Shopkeepers, ConverseError> {
        let is_run = |d: &Path| d.join(crate::train::error::RUN_FILES[0]).is_file();
        let mut dirs: Vec<PathBuf> = if is_run(dir) {
            vec![dir.to_owned()]
        } else {
            let entries = std::fs::read_dir(dir)
                .map_err(|source| TrainError::Read { path: dir.to_owned(), source })?;
            entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|d| is_run(d)).collect()
        };
        dirs.sort();
        let mut runs = Vec::with_capacity(dirs.len());
        for d in &dirs {
            runs.push(Run::load(d, device)?);
        }
        // In the paper's order: proposed, baseline, COREQA.
        runs.sort_by_key(|r| crate::nets::System::ALL.iter().position(|&s| s == r.config.system));
        let Some(first) = runs.first() else {
            return Err(ConverseError::NoRuns { dir: dir.to_owned() });
        };
        let fold = first.config.fold.index;
        let bank = crate::sim::fixtures::utterances()
            .map_err(|e| TrainError::Data(format!("the project's utterances: {e}")))?;
        Ok(Shopkeepers { dir: dir.to_owned(), fold, runs, device: device.clone(), bank })
    }

    /// The newest fold directory with runs under a `reproduce` output folder (`OUT/folds/
    /// fold-K/`), or `None`.
    pub fn newest(reproduce_out: &Path) -> Option<PathBuf> {
        let folds = std::fs::read_dir(reproduce_out.join("folds")).ok()?;
        folds
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|d| {
                crate::nets::System::ALL
                    .iter()
                    .any(|s| d.join(s.name()).join(crate::train::error::RUN_FILES[1]).is_file())
            })
            .max_by_key(|d| std::fs::metadata(d).and_then(|m| m.modified()).ok())
    }

    /// The systems, in the order answers come.
    pub fn systems(&self) -> Vec<String> {
        self.runs.iter().map(|r| r.config.system.name().to_owned()).collect()
    }

    /// The fold's test database (id): products no run was trained on.
    pub fn test_database(&self) -> Option<&str> {
        self.runs.first().map(|r| r.config.test_database.as_str())
    }

    /// The databases the runs were trained on (ids), for saying which products are new.
    pub fn trained_on(&self) -> &[String] {
        self.runs.first().map_or(&[], |r| &r.config.train_databases)
    }

    /// Every system's answer to the customer's `next` turn after `conversation`, against
    /// `database`.
    pub fn answer(
        &self,
        conversation: &Conversation,
        next: &CustomerTurn,
        database: &Database,
    ) -> Result<Vec<Answer>, ConverseError> {
        if conversation.turns.len() >= TURN_LIMIT {
            return Err(ConverseError::TooLong);
        }
        if conversation.over() {
            return Err(ConverseError::Left);
        }
        if conversation.turns.is_empty() && next.action != CustomerAction::Enters {
            return Err(ConverseError::NotEntered);
        }
        let interaction = conversation.interaction(next, database);
        let mut answers = Vec::with_capacity(self.runs.len());
        for run in &self.runs {
            let Some((p, indices)) = predict_last(run, &interaction, database, &self.device)?
            else {
                continue;
            };
            answers.push(Answer {
                system: run.config.system.name().to_owned(),
                output: ActionOutput {
                    utterance: p.utterance,
                    location: p.location,
                    spatial_formation: p.spatial_formation,
                    state_target: p.state_target,
                },
                template: p.template,
                speech_cluster: p.speech_cluster,
                addressing: indices.map(|i| Addressing {
                    cameras: i.cameras,
                    attributes: i.attributes,
                    has_information: i.has_information,
                }),
                copied_empty: p.copied_empty,
            });
        }
        Ok(answers)
    }

    /// Every turn of `conversation` answered again, with the customer's turns and the followed
    /// answers as history (what the person saw): against `database` when given (the replay
    /// after an edit: only the products differ from the original answers), else against the
    /// database each turn had (the transcript as it happened; answers are deterministic).
    pub fn replay(
        &self,
        conversation: &Conversation,
        database: Option<&Database>,
    ) -> Result<Vec<TranscriptTurn>, ConverseError> {
        let mut out = Vec::with_capacity(conversation.turns.len());
        for (k, turn) in conversation.turns.iter().enumerate() {
            let before = Conversation {
                seed: conversation.seed,
                databases: Vec::new(),
                turns: conversation.turns[..k].to_vec(),
            };
            let db = database.unwrap_or(&conversation.databases[turn.database]);
            let answers = self.answer(&before, &turn.customer, db)?;
            let truth =
                simulated(&before, &turn.customer, db, &self.bank, conversation.seed).shopkeeper;
            out.push(TranscriptTurn {
                customer: turn.customer.clone(),
                database: turn.database,
                answers,
                truth,
                followed: turn.followed.clone(),
            });
        }
        Ok(out)
    }
}
