//! The answering side of the live shop: the trained systems of one fold, loaded once and
//! shared by every conversation, and the simulator's own shopkeeper as the ground truth.

use std::path::{Path, PathBuf};

use candle_core::Device;

use super::{
    Addressing, Answer, Conversation, ConverseError, CustomerTurn, TURN_LIMIT, TranscriptTurn,
};
use crate::evalset::ActionOutput;
use crate::shop::Database;
use crate::sim::interaction::Episode;
use crate::sim::record::Turn;
use crate::sim::voice::Voicing;
use crate::sim::{AsrModel, CustomerAction, Policy, UtteranceBank};
use crate::train::{Run, TrainError, predict_last};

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
        conversation.check_next(next.action)?;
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
