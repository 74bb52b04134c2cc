//! Predicting with a trained run (§4.3.3): one [`Prediction`] per (interaction, shopkeeper
//! turn, system), written by `predictions.rs`. The proposed system's
//! utterance is filled from the database given here, at prediction time — whatever the
//! database was during training. COREQA says what it generates word by word, retrieving
//! from the facts of that same database (`predict_coreqa`).

use candle_core::Device;
use serde::{Deserialize, Serialize};

use super::clusters::detokenize;
use super::coreqa::CoreqaNet;
use super::error::TrainError;
use super::run::Run;
use crate::nets::coreqa::facts::cell_of;
use crate::nets::coreqa::{CoreqaBatch, DatabaseFacts, Source};
pub use crate::nets::decode::Indices;
use crate::nets::decode::decode;
use crate::nets::input::Sequence;
use crate::nets::{InputBatch, Network, System, fill_symbols};
use crate::shop::{Attribute, Cell, Database};
use crate::sim::{Interaction, Location, SpatialFormation, StateTarget};

/// One predicted shopkeeper action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    pub interaction_id: usize,
    pub database_id: String,
    pub turn: usize,
    pub system: System,
    pub fold: usize,
    /// The speech head's class (0 = silence) and its tree-cut cluster id.
    pub speech_class: u32,
    pub speech_cluster: Option<usize>,
    /// What the shopkeeper says, after the copy step (empty for silence).
    pub utterance: String,
    /// The cluster's medoid before filling.
    pub template: String,
    pub location: Location,
    pub spatial_formation: SpatialFormation,
    pub state_target: StateTarget,
    /// Proposed only: the arg-max camera, the attributes above 0.5, the has-information
    /// scalar, and the copied cells that were empty.
    pub camera: Option<usize>,
    pub attributes: Vec<Attribute>,
    pub has_information: Option<f32>,
    pub copied_empty: Vec<Cell>,
}

/// Interactions per forward pass.
const BATCH: usize = 32;

/// Predicts every shopkeeper turn of `interactions`; each interaction's database is looked up
/// by id in `databases`.
pub fn predict(
    run: &Run,
    interactions: &[&Interaction],
    databases: &[Database],
    device: &Device,
) -> Result<Vec<Prediction>, TrainError> {
    if let Some(net) = coreqa_net(&run.network) {
        return predict_coreqa(run, net, interactions, databases, device, false);
    }
    let mut out = Vec::new();
    let input_dim = run.config.net.input_dim;
    for chunk in interactions.chunks(BATCH) {
        let inputs = chunk_inputs(run, chunk, databases)?;
        if inputs.kept.is_empty() {
            continue;
        }
        let ChunkInputs { dbs, kept, .. } = &inputs;
        let (batch, rows) = inputs.batch(input_dim, run.config.net.window, device)?;
        let decoded = decode(&run.network.forward(&batch)?)?;
        for (b, &k) in kept.iter().enumerate() {
            let (interaction, db) = (chunk[k], dbs[k].0);
            for (t, turn) in interaction.turns.iter().enumerate() {
                let d = &decoded[rows[b][t]];
                out.push(prediction(run, interaction, turn.index, d, db));
            }
        }
    }
    Ok(out)
}

/// Predicts only the last turn of `interaction` (the shopkeeper's next action in a live
/// conversation, whose earlier turns are history), with the proposed network's database
/// addressing — why it answered. `None` when the interaction has no turn.
pub fn predict_last(
    run: &Run,
    interaction: &Interaction,
    database: &Database,
    device: &Device,
) -> Result<Option<(Prediction, Option<Indices>)>, TrainError> {
    let databases = std::slice::from_ref(database);
    let chunk = [interaction];
    if let Some(net) = coreqa_net(&run.network) {
        let mut out = predict_coreqa(run, net, &chunk, databases, device, true)?;
        return Ok(out.pop().map(|p| (p, None)));
    }
    let inputs = chunk_inputs(run, &chunk, databases)?;
    if inputs.kept.is_empty() {
        return Ok(None);
    }
    let (batch, rows) = inputs.batch(run.config.net.input_dim, run.config.net.window, device)?;
    let decoded = decode(&run.network.forward(&batch)?)?;
    let (Some(&row), Some(turn)) = (rows[0].last(), interaction.turns.last()) else {
        return Ok(None);
    };
    let d = &decoded[row];
    Ok(Some((prediction(run, interaction, turn.index, d, database), d.indices.clone())))
}

/// The network as a COREQA, if it is one.
fn coreqa_net(network: &Network) -> Option<CoreqaNet<'_>> {
    match network {
        Network::Coreqa(net) => Some(CoreqaNet::Retrieve(net)),
        Network::CoreqaBased(net) => Some(CoreqaNet::Authors(net)),
        _ => None,
    }
}

/// Interactions per COREQA decoding batch (its per-row candidate tensors are the widest).
const COREQA_BATCH: usize = 8;

/// COREQA's predictions (of every turn, or with `last_only` of each interaction's last):
/// greedy decoding with the facts of each interaction's database as
/// given now. The row's `utterance` is the generated words, detokenised; `speech_class` is 0,
/// `speech_cluster` and `template` are empty; `camera` and `attributes` name the cells its
/// retrieved words came from (the first one's camera), `has_information` is empty.
fn predict_coreqa(
    run: &Run,
    net: CoreqaNet<'_>,
    interactions: &[&Interaction],
    databases: &[Database],
    device: &Device,
    last_only: bool,
) -> Result<Vec<Prediction>, TrainError> {
    // Which of an interaction's turns are decoded: every one, or the last.
    let first = |turns: usize| if last_only { turns.saturating_sub(1) } else { 0 };
    let words = run.vocabularies.words.as_ref().ok_or_else(|| TrainError::Incompatible {
        path: run.dir.join("vocabularies.json"),
        message: "a coreqa run needs its output vocabulary (\"words\")".to_owned(),
    })?;
    let input_dim = run.config.net.input_dim;
    let mut out = Vec::new();
    for chunk in interactions.chunks(COREQA_BATCH) {
        let inputs = chunk_inputs(run, chunk, databases)?;
        if inputs.kept.is_empty() {
            continue;
        }
        let ChunkInputs { dbs, kept, .. } = &inputs;
        let (batch, rows_of) = inputs.batch(input_dim, run.config.net.window, device)?;
        // The distinct databases of the chunk, as facts.
        let mut ids: Vec<&str> = Vec::new();
        let mut facts: Vec<DatabaseFacts> = Vec::new();
        let (mut rows, mut row_database) = (Vec::new(), Vec::new());
        for (b, &k) in kept.iter().enumerate() {
            let db = dbs[k].0;
            let slot = match ids.iter().position(|&id| id == db.id) {
                Some(slot) => slot,
                None => {
                    ids.push(&db.id);
                    facts.push(DatabaseFacts::new(db));
                    ids.len() - 1
                }
            };
            let mine = &rows_of[b];
            for &row in &mine[first(mine.len())..] {
                rows.push(row);
                row_database.push(slot);
            }
        }
        let view =
            CoreqaBatch { input: &batch, databases: facts.iter().collect(), rows, row_database };
        let (heads, generated) = match net {
            CoreqaNet::Retrieve(net) => net.greedy(&view, words)?,
            CoreqaNet::Authors(net) => net.greedy(&view, words)?,
        };
        let argmax = |t: &candle_core::Tensor| -> Result<Vec<usize>, TrainError> {
            let v = t.argmax(candle_core::D::Minus1)?.to_vec1::<u32>()?;
            Ok(v.into_iter().map(|i| i as usize).collect())
        };
        let (location, formation, target) =
            (argmax(&heads.location)?, argmax(&heads.formation)?, argmax(&heads.target)?);
        let mut g = generated.iter();
        for (b, &k) in kept.iter().enumerate() {
            let interaction = chunk[k];
            let skip = first(interaction.turns.len());
            for (t, turn) in interaction.turns.iter().enumerate().skip(skip) {
                let row = rows_of[b][t];
                let said = g.next().expect("one generation per decoded row");
                let cells: Vec<Cell> = said
                    .sources
                    .iter()
                    .filter_map(|s| match s {
                        Source::Fact { fact, .. } => Some(cell_of(*fact)),
                        Source::Vocabulary => None,
                    })
                    .collect();
                let mut attributes: Vec<Attribute> = Vec::new();
                for c in &cells {
                    if !attributes.contains(&c.attribute) {
                        attributes.push(c.attribute);
                    }
                }
                out.push(Prediction {
                    interaction_id: interaction.id,
                    database_id: interaction.database.clone(),
                    turn: turn.index,
                    system: run.config.system,
                    fold: run.config.fold.index,
                    speech_class: 0,
                    speech_cluster: None,
                    utterance: detokenize(&said.words),
                    template: String::new(),
                    location: Location::ALL[location[row]],
                    spatial_formation: SpatialFormation::ALL[formation[row]],
                    state_target: StateTarget::ALL[target[row]],
                    camera: cells.first().map(|c| c.camera),
                    attributes,
                    has_information: None,
                    copied_empty: Vec::new(),
                });
            }
        }
    }
    Ok(out)
}

/// One chunk's inputs: each interaction's encoded turns and its database with `H`, and which
/// interactions have any turn at all (the others are skipped).
struct ChunkInputs<'d> {
    inputs: Vec<Vec<Vec<u32>>>,
    dbs: Vec<(&'d Database, Vec<[f32; crate::shop::ATTRIBUTES]>)>,
    kept: Vec<usize>,
}

impl ChunkInputs<'_> {
    /// The kept interactions as one padded network input — one sequence per interaction, or
    /// with an input `window` one per turn (its last `window` turns, front-padded with empty
    /// turns, as in training: `SequenceExample::windows`) — and, for each kept interaction's
    /// turn, the input row whose output is that turn's.
    fn batch(
        &self,
        input_dim: usize,
        window: Option<usize>,
        device: &Device,
    ) -> Result<(InputBatch, Vec<Vec<usize>>), TrainError> {
        let mut slices: Vec<(usize, Vec<&[u32]>)> = Vec::new();
        let mut ends: Vec<Vec<(usize, usize)>> = Vec::with_capacity(self.kept.len());
        for &k in &self.kept {
            let turns: Vec<&[u32]> = self.inputs[k].iter().map(Vec::as_slice).collect();
            match window {
                None => {
                    ends.push((0..turns.len()).map(|t| (slices.len(), t)).collect());
                    slices.push((k, turns));
                }
                Some(w) => {
                    let w = w.max(1);
                    let mut mine = Vec::with_capacity(turns.len());
                    for t in 0..turns.len() {
                        let start = (t + 1).saturating_sub(w);
                        let mut window: Vec<&[u32]> = vec![&[]; w - (t + 1 - start)];
                        window.extend_from_slice(&turns[start..=t]);
                        mine.push((slices.len(), w - 1));
                        slices.push((k, window));
                    }
                    ends.push(mine);
                }
            }
        }
        let sequences: Vec<Sequence<'_>> =
            slices.iter().map(|(k, turns)| Sequence { turns, has: &self.dbs[*k].1 }).collect();
        let batch = InputBatch::new(&sequences, input_dim, device)?;
        let steps = batch.steps;
        let rows = ends.into_iter().map(|e| e.into_iter().map(|(b, t)| b * steps + t).collect());
        Ok((batch, rows.collect()))
    }
}

fn chunk_inputs<'d>(
    run: &Run,
    chunk: &[&Interaction],
    databases: &'d [Database],
) -> Result<ChunkInputs<'d>, TrainError> {
    let mut inputs = Vec::with_capacity(chunk.len());
    let mut dbs = Vec::with_capacity(chunk.len());
    for interaction in chunk {
        let db = databases.iter().find(|db| db.id == interaction.database).ok_or_else(|| {
            TrainError::UnknownDatabase {
                interaction: interaction.id,
                database: interaction.database.clone(),
            }
        })?;
        inputs.push(run.vocabularies.inputs(interaction)?);
        dbs.push((db, db.has_matrix()));
    }
    let kept = (0..chunk.len()).filter(|&k| !inputs[k].is_empty()).collect();
    Ok(ChunkInputs { inputs, dbs, kept })
}

fn prediction(
    run: &Run,
    interaction: &Interaction,
    turn: usize,
    d: &crate::nets::Decoded,
    db: &Database,
) -> Prediction {
    let class = run.speech.classes.get(d.speech);
    let template = class.map(|c| c.medoid.clone()).unwrap_or_default();
    let (utterance, copied_empty) = match &d.indices {
        Some(indices) => {
            let filled = fill_symbols(&template, indices.camera(), db);
            (filled.text, filled.copied_empty)
        }
        None => (template.clone(), Vec::new()),
    };
    Prediction {
        interaction_id: interaction.id,
        database_id: interaction.database.clone(),
        turn,
        system: run.config.system,
        fold: run.config.fold.index,
        speech_class: d.speech as u32,
        speech_cluster: class.and_then(|c| c.cluster),
        utterance,
        template,
        location: Location::ALL[d.location],
        spatial_formation: SpatialFormation::ALL[d.formation],
        state_target: StateTarget::ALL[d.target],
        camera: d.indices.as_ref().map(|i| i.camera()),
        attributes: d.indices.as_ref().map(|i| i.selected_attributes()).unwrap_or_default(),
        has_information: d.indices.as_ref().map(|i| i.has_information),
        copied_empty,
    }
}

pub use super::predictions::{COLUMNS, read_predictions, write_predictions};
