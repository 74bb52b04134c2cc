//! Evaluation sets from our own files: a simulated data folder (`interactions.csv` with its
//! ground truth, `databases/`) and one or more predictions CSVs of `shopkeeper predict`
//! (formats: fixtures/README.md). Every (interaction, turn) predicted must be predicted by the
//! same systems, so an item always shows every system's output.
//!
//! Items use the interaction's id as in the interactions file and `turn` = the file's 0-based
//! turn + 1 (EvalItem's 1-based convention, shared with the authors' format).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{ActionOutput, ContextTurn, EvalItem, EvalSet, Subset, SystemOutput, Truth};
use crate::nets::System;
use crate::sim::action::{Actor, ShopkeeperAction};
use crate::sim::{AsrKind, Dataset, Interaction, SimError, Turn};
use crate::train::{Prediction, TrainError, read_predictions};

#[derive(Debug, thiserror::Error)]
pub enum OursError {
    #[error(transparent)]
    Data(#[from] SimError),
    #[error(transparent)]
    Predictions(#[from] TrainError),
    #[error("no predictions files given")]
    NoFiles,
    #[error("{path}: no predictions")]
    Empty { path: PathBuf },
    #[error("{path}: interaction {interaction} is not in the data's interactions.csv")]
    UnknownInteraction { path: PathBuf, interaction: usize },
    #[error(
        "{path}: interaction {interaction} has no turn {turn} in the data (the predictions are of \
         another dataset)"
    )]
    UnknownTurn { path: PathBuf, interaction: usize, turn: usize },
    #[error(
        "{path}: interaction {interaction} is in database {found} here but {expected} in the data"
    )]
    WrongDatabase { path: PathBuf, interaction: usize, found: String, expected: String },
    #[error("{path}: interaction {interaction} turn {turn} has two {system} predictions")]
    Duplicate { path: PathBuf, interaction: usize, turn: usize, system: String },
    #[error(
        "interaction {interaction} turn {turn} has predictions of {found} but other turns have \
         {expected} (all predictions files must cover the same turns)"
    )]
    Mismatched { interaction: usize, turn: usize, found: String, expected: String },
}

/// Reads the data folder and the predictions files into one evaluation set.
pub fn read(data: &Path, predictions: &[PathBuf]) -> Result<EvalSet, OursError> {
    let dataset = Dataset::load(data)?;
    let mut files = Vec::with_capacity(predictions.len());
    for path in predictions {
        files.push((path.clone(), read_predictions(path)?));
    }
    build(&dataset, &files)
}

fn names(systems: &[System]) -> String {
    systems.iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")
}

/// Builds the evaluation set of `files` (each a path, for messages, and its predictions).
pub fn build(
    dataset: &Dataset,
    files: &[(PathBuf, Vec<Prediction>)],
) -> Result<EvalSet, OursError> {
    if files.is_empty() {
        return Err(OursError::NoFiles);
    }
    let interactions: BTreeMap<usize, &Interaction> =
        dataset.interactions.iter().map(|i| (i.id, i)).collect();
    let mut turns: BTreeMap<(usize, usize), Vec<&Prediction>> = BTreeMap::new();
    for (path, predictions) in files {
        if predictions.is_empty() {
            return Err(OursError::Empty { path: path.clone() });
        }
        for p in predictions {
            let Some(interaction) = interactions.get(&p.interaction_id) else {
                return Err(OursError::UnknownInteraction {
                    path: path.clone(),
                    interaction: p.interaction_id,
                });
            };
            if interaction.database != p.database_id {
                return Err(OursError::WrongDatabase {
                    path: path.clone(),
                    interaction: p.interaction_id,
                    found: p.database_id.clone(),
                    expected: interaction.database.clone(),
                });
            }
            if p.turn >= interaction.turns.len() {
                return Err(OursError::UnknownTurn {
                    path: path.clone(),
                    interaction: p.interaction_id,
                    turn: p.turn,
                });
            }
            let entry = turns.entry((p.interaction_id, p.turn)).or_default();
            if entry.iter().any(|q| q.system == p.system) {
                return Err(OursError::Duplicate {
                    path: path.clone(),
                    interaction: p.interaction_id,
                    turn: p.turn,
                    system: p.system.name().to_owned(),
                });
            }
            entry.push(p);
        }
    }
    let mut expected: Option<Vec<System>> = None;
    let mut items = Vec::with_capacity(turns.len());
    let mut database_ids: Vec<&str> = Vec::new();
    for ((id, turn), mut predictions) in turns {
        let order = |s: System| System::ALL.iter().position(|&x| x == s);
        predictions.sort_by_key(|p| order(p.system));
        let systems: Vec<System> = predictions.iter().map(|p| p.system).collect();
        match &expected {
            None => expected = Some(systems.clone()),
            Some(e) if *e != systems => {
                return Err(OursError::Mismatched {
                    interaction: id,
                    turn,
                    found: names(&systems),
                    expected: names(e),
                });
            }
            Some(_) => {}
        }
        let interaction = interactions[&id];
        if !database_ids.contains(&interaction.database.as_str()) {
            database_ids.push(&interaction.database);
        }
        items.push(item(interaction, turn, &predictions));
    }
    let databases = database_ids.iter().filter_map(|id| dataset.database(id).cloned()).collect();
    Ok(EvalSet { items, databases })
}

fn customer_row(turn: &Turn) -> ContextTurn {
    let c = &turn.customer;
    ContextTurn {
        actor: Actor::Customer,
        action: c.action.code().to_owned(),
        utterance: c.utterance.clone(),
        location: c.location,
        spatial_formation: c.formation,
        state_target: c.target,
        asr_noise: c.asr.map(|k| k != AsrKind::Correct),
    }
}

fn shopkeeper_row(turn: &Turn) -> ContextTurn {
    let s = &turn.shopkeeper;
    ContextTurn {
        actor: Actor::Shopkeeper,
        action: s.action.code().to_owned(),
        utterance: s.utterance.clone(),
        location: s.location,
        spatial_formation: s.formation,
        state_target: s.target,
        asr_noise: None,
    }
}

/// The item of `interaction`'s turn `index` with the given predictions (one per system).
fn item(interaction: &Interaction, index: usize, predictions: &[&Prediction]) -> EvalItem {
    let mut context = Vec::with_capacity(2 * index + 1);
    for earlier in &interaction.turns[..index] {
        context.push(customer_row(earlier));
        context.push(shopkeeper_row(earlier));
    }
    let turn = &interaction.turns[index];
    context.push(customer_row(turn));
    let s = &turn.shopkeeper;
    let attributes = if s.attributes.is_empty() {
        turn.customer.attributes.clone()
    } else {
        s.attributes.clone()
    };
    let about_attribute = !attributes.is_empty() || s.action == ShopkeeperAction::NotSure;
    let truth = Truth {
        action: s.action,
        output: ActionOutput {
            utterance: s.utterance.clone(),
            location: s.location,
            spatial_formation: s.formation,
            state_target: s.target,
        },
        camera: s.camera,
        attributes,
        database_has_info: if about_attribute {
            s.has_information.or(turn.customer.has_information)
        } else {
            None
        },
    };
    let outputs = predictions
        .iter()
        .map(|p| SystemOutput {
            system: p.system.name().to_owned(),
            output: ActionOutput {
                utterance: p.utterance.clone(),
                location: p.location,
                spatial_formation: p.spatial_formation,
                state_target: p.state_target,
            },
            judgement: None,
        })
        .collect();
    EvalItem {
        interaction_id: interaction.id.to_string(),
        turn: index as u32 + 1,
        database_id: interaction.database.clone(),
        fold: predictions.first().map(|p| p.fold as u32),
        subset: Subset::of(s.action),
        context,
        truth,
        outputs,
    }
}

/// The paper's human-evaluation subset (§5.2): the items of the first `per_database`
/// interactions (by id) of each database.
pub fn first_interactions(set: &EvalSet, per_database: usize) -> EvalSet {
    let mut kept: BTreeMap<&str, Vec<u64>> = BTreeMap::new();
    let id_of = |item: &EvalItem| item.interaction_id.parse::<u64>().unwrap_or(u64::MAX);
    for item in &set.items {
        let ids = kept.entry(&item.database_id).or_default();
        let id = id_of(item);
        if !ids.contains(&id) {
            ids.push(id);
        }
    }
    for ids in kept.values_mut() {
        ids.sort_unstable();
        ids.truncate(per_database);
    }
    let items = set
        .items
        .iter()
        .filter(|i| kept.get(i.database_id.as_str()).is_some_and(|ids| ids.contains(&id_of(i))))
        .cloned()
        .collect();
    EvalSet { items, databases: set.databases.clone() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Location, SpatialFormation, StateTarget};
    use crate::sim::{SimConfig, fixtures, simulate};

    fn dataset() -> Dataset {
        let databases: Vec<_> = fixtures::databases().unwrap().into_iter().take(3).collect();
        let bank = fixtures::utterances().unwrap();
        let config = SimConfig { interactions_per_database: 2, ..SimConfig::default() };
        let interactions = simulate(&databases, &bank, &config, |_, _| {}).unwrap();
        Dataset::new(databases, interactions, config, "test", "test")
    }

    fn prediction(interaction: &Interaction, turn: usize, system: System) -> Prediction {
        Prediction {
            interaction_id: interaction.id,
            database_id: interaction.database.clone(),
            turn,
            system,
            fold: 2,
            speech_class: 0,
            speech_cluster: None,
            utterance: String::new(),
            template: String::new(),
            location: Location::ServiceCounter,
            spatial_formation: SpatialFormation::Waiting,
            state_target: StateTarget::None,
            camera: None,
            attributes: Vec::new(),
            has_information: None,
            copied_empty: Vec::new(),
        }
    }

    /// Every turn of the first interaction, by `systems`.
    fn file(data: &Dataset, systems: &[System]) -> (PathBuf, Vec<Prediction>) {
        let first = &data.interactions[0];
        let rows = (0..first.turns.len())
            .flat_map(|t| systems.iter().map(move |&s| prediction(first, t, s)))
            .collect();
        (PathBuf::from(format!("{}.csv", systems[0])), rows)
    }

    #[test]
    fn builds_items_with_context_truth_and_every_system() {
        let data = dataset();
        let files = [file(&data, &[System::Proposed]), file(&data, &[System::Baseline])];
        let set = build(&data, &files).unwrap();
        let first = &data.interactions[0];
        assert_eq!(set.items.len(), first.turns.len());
        let item = &set.items[2];
        assert_eq!((item.interaction_id.as_str(), item.turn), ("0", 3));
        assert_eq!(item.context.len(), 5, "two earlier turns and the customer's action");
        assert_eq!(item.truth.action, first.turns[2].shopkeeper.action);
        assert_eq!(item.fold, Some(2));
        let systems: Vec<&str> = item.outputs.iter().map(|o| o.system.as_str()).collect();
        assert_eq!(systems, ["proposed", "baseline"]);
        assert_eq!(set.databases.len(), 1);
        assert_eq!(first_interactions(&set, 0).items.len(), 0);
        assert_eq!(first_interactions(&set, 3).items.len(), set.items.len());
    }

    #[test]
    fn mismatched_files_are_one_line_errors() {
        let data = dataset();
        let err =
            |files: &[(PathBuf, Vec<Prediction>)]| build(&data, files).unwrap_err().to_string();
        let mut short = file(&data, &[System::Baseline]);
        short.1.pop();
        let e = err(&[file(&data, &[System::Proposed]), short]);
        assert!(
            e.contains("has predictions of proposed but other turns have proposed, baseline"),
            "{e}"
        );
        let twice = [file(&data, &[System::Proposed]), file(&data, &[System::Proposed])];
        assert!(err(&twice).contains("two proposed predictions"), "{}", err(&twice));
        let mut stranger = file(&data, &[System::Proposed]);
        stranger.1[0].interaction_id = 999;
        assert!(err(&[stranger]).contains("interaction 999 is not in the data"));
        let mut far = file(&data, &[System::Proposed]);
        far.1[0].turn = 99;
        assert!(err(&[far]).contains("has no turn 99"));
        let mut moved = file(&data, &[System::Proposed]);
        moved.1[0].database_id = "elsewhere".to_owned();
        assert!(err(&[moved]).contains("database elsewhere here"));
        assert!(err(&[]).contains("no predictions files"));
        assert!(err(&[(PathBuf::from("e.csv"), Vec::new())]).contains("e.csv: no predictions"));
    }
}
