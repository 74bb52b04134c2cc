//! The training loop (paper §5.2 with the authors' settings): seeded weights, batches of
//! interactions in a seeded shuffled order each epoch, the class-weighted loss, clipped Adam, the
//! validation loss after every epoch, and the weights of the epoch with the lowest validation
//! loss kept (model selection). Everything is a pure function of the data and the seed on the
//! CPU.

use crate::clustering::Linkage;
use std::collections::HashMap;
use std::time::Instant;

use candle_core::backprop::GradStore;
use candle_core::{Device, Result, Tensor, Var};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::batch::Batch;
use super::checkpoint::{self, Best, Checkpoints, Identity, State};
use super::coreqa::{CoreqaData, CoreqaNet, coreqa_loss};
use super::error::TrainError;
use super::examples::{CameraTarget, SequenceExample};
use super::loss::{Hits, Loss, LossTerms, loss};
use super::optim::ClippedAdam;
use super::vocabularies::VocabularySource;
use super::weights::ClassWeights;
use crate::nets::{Encoding, GruCell, HasInformation, NetConfig, Network, SeededInit, System};
use crate::text::WordForm;

/// How a network is trained.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub epochs: usize,
    /// Interactions per batch.
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Gradients are clipped element-wise to ±clip.
    pub clip: f64,
    /// Weight of the attribute-index loss (the authors' 2.5).
    pub attribute_loss_weight: f64,
    pub seed: u64,
    /// Threads a batch is split over (data parallel; gradients summed). Results are
    /// reproducible for a given number of workers.
    pub workers: usize,
    /// Which epoch's weights the run keeps (the authors keep none: they evaluate epoch 300).
    #[serde(default)]
    pub keep: Keep,
    /// The order training batches are taken in each epoch.
    #[serde(default)]
    pub order: Order,
    /// How the GRU layers' states form the input encoding (the network's shape).
    #[serde(default)]
    pub encoding: Encoding,
    /// The proposed network's has-information scalar (the network's shape).
    #[serde(default)]
    pub has_information: HasInformation,
    /// The input window in turns (`NetConfig::window`); with one, a batch of `batch_size`
    /// holds that many windows, i.e. turns (the authors' batches of 64 turns).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<usize>,
    /// How the speech clustering links (`clustering::Linkage`): over every utterance (the
    /// default, every result so far) or over the distinct vectors (data past what the full
    /// distance matrix fits in memory; issue 24).
    #[serde(default, skip_serializing_if = "Linkage::is_every")]
    pub linkage: Linkage,
    /// Which cameras a camera-index target holds (`examples::CameraTarget`).
    #[serde(default, skip_serializing_if = "CameraTarget::is_every")]
    pub camera_target: CameraTarget,
    /// Over which databases' interactions the vocabularies are counted
    /// (`vocabularies::VocabularySource`).
    #[serde(default, skip_serializing_if = "VocabularySource::is_training")]
    pub vocabularies: VocabularySource,
    /// How words are reduced for the bag-of-words vocabularies and the speech clustering
    /// (`text::WordForm`): Snowball stems or the authors' WordNet lemmas.
    #[serde(default, skip_serializing_if = "WordForm::is_stem")]
    pub words: WordForm,
    /// The GRU equations and initialisation (`nets::GruCell`, the network's shape): PyTorch's
    /// or the authors' TensorFlow 1 `GRUCell`.
    #[serde(default, skip_serializing_if = "GruCell::is_torch")]
    pub gru: GruCell,
}

/// Which epoch's weights a run keeps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Keep {
    /// The epoch with the lowest validation loss (model selection on the validation database).
    #[default]
    LowestValidation,
    /// The last epoch, whatever the validation loss: the authors' protocol, whose evaluation
    /// file is made from the epoch-300 outputs (`analysis8.py`) and whose validation database
    /// is only logged.
    Last,
}

/// The order of the training batches within an epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Order {
    /// A fresh seeded shuffle every epoch, batches of similar length (less padding).
    #[default]
    Shuffled,
    /// The data's own order every epoch (the authors' `randomizeTrainingBatches = False`).
    Fixed,
}

impl Keep {
    pub fn name(self) -> &'static str {
        match self {
            Keep::LowestValidation => "lowest_validation",
            Keep::Last => "last",
        }
    }

    pub fn from_name(name: &str) -> Option<Keep> {
        match name {
            "lowest_validation" | "best" => Some(Keep::LowestValidation),
            "last" => Some(Keep::Last),
            _ => None,
        }
    }
}

impl Order {
    pub fn name(self) -> &'static str {
        match self {
            Order::Shuffled => "shuffled",
            Order::Fixed => "fixed",
        }
    }

    pub fn from_name(name: &str) -> Option<Order> {
        match name {
            "shuffled" => Some(Order::Shuffled),
            "fixed" => Some(Order::Fixed),
            _ => None,
        }
    }
}

impl Default for TrainConfig {
    /// The authors' settings: 300 epochs, batch 8, Adam 3e-4, clip ±1.
    fn default() -> TrainConfig {
        TrainConfig {
            epochs: 300,
            batch_size: 8,
            learning_rate: 3e-4,
            clip: 1.0,
            attribute_loss_weight: 2.5,
            seed: 0,
            workers: 2,
            keep: Keep::LowestValidation,
            order: Order::Shuffled,
            encoding: Encoding::Concatenate,
            has_information: HasInformation::Equation1,
            window: None,
            linkage: Linkage::Every,
            camera_target: CameraTarget::Every,
            vocabularies: VocabularySource::Training,
            words: WordForm::Stem,
            gru: GruCell::Torch,
        }
    }
}

impl TrainConfig {
    /// A usable model in a minute or two: 10 epochs at learning rate 1e-3. (On the default
    /// data the validation loss is lowest near epoch 5 at 1e-3, and near epoch 17 at the
    /// authors' 3e-4, to a similar value; the 300 epochs then only overfit.)
    pub fn quick() -> TrainConfig {
        TrainConfig { epochs: 10, learning_rate: 1e-3, ..TrainConfig::default() }
    }
}

/// What one epoch did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    /// 1-based.
    pub epoch: usize,
    /// Mean per-turn loss of the epoch's batches, as they were trained.
    pub train: LossTerms<f64>,
    /// Per-turn loss on the validation interactions after the epoch.
    pub validation: LossTerms<f64>,
    pub validation_hits: Hits,
    pub seconds: f64,
    /// Whether this epoch has the lowest validation loss so far (its weights are kept when
    /// the run keeps the lowest validation loss, [`Keep::LowestValidation`]).
    pub best: bool,
}

/// A trained network and how it got there.
pub struct Trained {
    /// The variables, holding the selected epoch's weights.
    pub init: SeededInit,
    pub network: Network,
    pub curve: Vec<EpochReport>,
    /// The selected epoch (1-based).
    pub best_epoch: usize,
}

/// The data of one training run.
pub struct TrainingData<'a> {
    pub training: Vec<&'a SequenceExample>,
    pub validation: Vec<&'a SequenceExample>,
    pub weights: &'a ClassWeights,
    /// COREQA's vocabulary, facts and decoder shape; `None` for the other systems.
    pub coreqa: Option<CoreqaData<'a>>,
}

/// Windows per validation batch (32 interactions hold about as many turns).
const VALIDATION_WINDOWS: usize = 512;

/// Trains a fresh `system` network; `observe` sees every epoch as it ends. With
/// `checkpoints`, the run resumes from the checkpoint in that folder if there is one (its
/// epochs are shown to `observe` first) and writes one there after an epoch once `every` has
/// passed since the last (`checkpoint.rs`); the results are those of a run never stopped.
pub fn fit(
    system: System,
    net: &NetConfig,
    config: &TrainConfig,
    data: &TrainingData<'_>,
    device: &Device,
    checkpoints: Option<&Checkpoints<'_>>,
    mut observe: impl FnMut(&EpochReport),
) -> std::result::Result<Trained, TrainError> {
    if data.training.is_empty() {
        return Err(TrainError::Data("no training interactions".into()));
    }
    if config.batch_size == 0 {
        return Err(TrainError::Data("the batch size must be at least 1".into()));
    }
    let init = SeededInit::new(config.seed);
    let coreqa = data.coreqa.as_ref();
    let network = Network::build(system, net, coreqa.map(|c| &c.config), init.var_builder(device))?;
    let vars = init.varmap().all_vars();
    let mut optimizer = ClippedAdam::new(vars.clone(), config.learning_rate, config.clip)?;
    // With an input window every counted turn is its own example (`SequenceExample::windows`).
    let windowed: Option<(Vec<SequenceExample>, Vec<SequenceExample>)> = net.window.map(|w| {
        let windows = |of: &[&SequenceExample]| of.iter().flat_map(|s| s.windows(w)).collect();
        (windows(&data.training), windows(&data.validation))
    });
    let (training, validation): (Vec<&SequenceExample>, Vec<&SequenceExample>) = match &windowed {
        Some((t, v)) => (t.iter().collect(), v.iter().collect()),
        None => (data.training.clone(), data.validation.clone()),
    };
    let validation_size = if net.window.is_some() { VALIDATION_WINDOWS } else { 32 };
    let validation =
        batches_with(&validation, validation_size, data.weights, coreqa, net.input_dim, device)?;
    let mut order: Vec<usize> = (0..training.len()).collect();
    let mut curve = Vec::with_capacity(config.epochs);
    let mut best: Best = None;
    let total_turns: usize = training.iter().map(|s| s.counted()).sum();
    let identity =
        Identity::of(system, net, config, [training.len(), total_turns, validation.len()]);
    let mut first = 1;
    if let Some(c) = checkpoints
        && let Some(resumed) =
            checkpoint::load(c.dir, &identity, config.epochs, &init, &mut optimizer, device)?
    {
        (order, best, curve, first) =
            (resumed.order, resumed.best, resumed.curve, resumed.epoch + 1);
        curve.iter().for_each(&mut observe);
    }
    let mut saved = Instant::now();
    for epoch in first..=config.epochs {
        let clock = Instant::now();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(epoch as u64);
        let chunks = match config.order {
            Order::Shuffled => {
                order.shuffle(&mut rng);
                bucketed(&order, &training, config.batch_size, &mut rng)
            }
            Order::Fixed => order.chunks(config.batch_size).map(<[usize]>::to_vec).collect(),
        };
        let mut train = LossTerms::default();
        for chunk in chunks {
            let sequences: Vec<&SequenceExample> = chunk.iter().map(|&i| training[i]).collect();
            let (grads, terms, turns) =
                gradients(&network, &vars, &sequences, data, config, net, device)?;
            optimizer.step(&grads)?;
            train.add_scaled(&terms, turns as f64 / total_turns as f64);
        }
        let (validation_loss, validation_hits) =
            evaluate(&network, &validation, config.attribute_loss_weight)?;
        let score = validation_loss.total();
        let improved = best.as_ref().is_none_or(|(b, _, _)| score < *b) || validation.is_empty();
        if improved {
            // The last epoch's weights are the network's own: no copy needed to keep them.
            let weights = match config.keep {
                Keep::LowestValidation => snapshot(&init)?,
                Keep::Last => HashMap::new(),
            };
            best = Some((score, epoch, weights));
        }
        let report = EpochReport {
            epoch,
            train,
            validation: validation_loss,
            validation_hits,
            seconds: clock.elapsed().as_secs_f64(),
            best: improved,
        };
        curve.push(report);
        if let Some(c) = checkpoints
            && epoch < config.epochs
            && saved.elapsed() >= c.every
        {
            let state = State {
                epoch,
                init: &init,
                optimizer: &optimizer,
                order: &order,
                best: &best,
                curve: &curve,
            };
            checkpoint::save(c.dir, &identity, &state)?;
            saved = Instant::now();
        }
        observe(curve.last().expect("this epoch's report"));
    }
    let best_epoch = match (config.keep, best) {
        (Keep::Last, _) => config.epochs,
        (Keep::LowestValidation, Some((_, epoch, weights))) => {
            restore(&init, &weights)?;
            epoch
        }
        (Keep::LowestValidation, None) => 0,
    };
    Ok(Trained { init, network, curve, best_epoch })
}

/// The summed gradients of one batch, its loss terms and its real turns. The batch's
/// interactions are dealt round-robin to `config.workers` threads, each of which runs the
/// forward and backward pass of its shard.
fn gradients(
    network: &Network,
    vars: &[Var],
    sequences: &[&SequenceExample],
    data: &TrainingData<'_>,
    config: &TrainConfig,
    net: &NetConfig,
    device: &Device,
) -> Result<(GradStore, LossTerms<f64>, usize)> {
    let turns: usize = sequences.iter().map(|s| s.counted()).sum();
    let workers = config.workers.clamp(1, sequences.len().max(1));
    let shards: Vec<Vec<&SequenceExample>> = (0..workers)
        .map(|w| sequences.iter().skip(w).step_by(workers).copied().collect())
        .collect();
    let run = |shard: &[&SequenceExample]| -> Result<(GradStore, LossTerms<f64>)> {
        let batch =
            Batch::build(shard, turns, data.weights, data.coreqa.as_ref(), net.input_dim, device)?;
        let l = batch_loss(network, &batch, config.attribute_loss_weight)?.0;
        Ok((l.total.backward()?, l.values()?))
    };
    let mut results = if workers == 1 {
        vec![run(&shards[0])]
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = shards.iter().map(|shard| scope.spawn(|| run(shard))).collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(candle_core::Error::Msg("a worker panicked".into()))
                    })
                })
                .collect::<Vec<_>>()
        })
    }
    .into_iter();
    let (mut grads, mut terms) = results.next().expect("at least one shard")?;
    for result in results {
        let (other, other_terms) = result?;
        terms.add_scaled(&other_terms, 1.0);
        for var in vars {
            let Some(g) = other.get(var.as_tensor()) else { continue };
            let sum = match grads.get(var.as_tensor()) {
                Some(mine) => (mine + g)?,
                None => g.clone(),
            };
            grads.insert(var.as_tensor(), sum);
        }
    }
    Ok((grads, terms, turns))
}

/// Interactions per pool when batching by length.
const POOL_BATCHES: usize = 16;

/// The batches of one epoch: the shuffled `order` cut into pools of 16 batches, each pool
/// sorted by interaction length and cut into batches, the batches shuffled. Batches then hold
/// interactions of similar length, so little of a batch is padding, while which interactions
/// share a batch still changes every epoch.
fn bucketed(
    order: &[usize],
    sequences: &[&SequenceExample],
    batch_size: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<usize>> {
    let mut batches = Vec::with_capacity(order.len().div_ceil(batch_size));
    for pool in order.chunks(batch_size * POOL_BATCHES) {
        let mut pool = pool.to_vec();
        pool.sort_by_key(|&i| sequences[i].turns.len());
        batches.extend(pool.chunks(batch_size).map(<[usize]>::to_vec));
    }
    batches.shuffle(rng);
    batches
}

/// Batches of `size` sequences in the given order.
pub fn batches(
    sequences: &[&SequenceExample],
    size: usize,
    weights: &ClassWeights,
    input_dim: usize,
    device: &Device,
) -> Result<Vec<Batch>> {
    batches_with(sequences, size, weights, None, input_dim, device)
}

/// [`batches`] with COREQA's part when `coreqa` is given.
pub fn batches_with(
    sequences: &[&SequenceExample],
    size: usize,
    weights: &ClassWeights,
    coreqa: Option<&CoreqaData<'_>>,
    input_dim: usize,
    device: &Device,
) -> Result<Vec<Batch>> {
    sequences
        .chunks(size.max(1))
        .map(|c| {
            let turns = c.iter().map(|s| s.counted()).sum();
            Batch::build(c, turns, weights, coreqa, input_dim, device)
        })
        .collect()
}

/// The loss of `network` on `batch`, with the hits when the system computes them on the way
/// (COREQA).
pub fn batch_loss(
    network: &Network,
    batch: &Batch,
    attribute_loss_weight: f64,
) -> Result<(Loss, Option<Hits>)> {
    match network {
        Network::Coreqa(net) => {
            let (l, hits) = coreqa_loss(CoreqaNet::Retrieve(net), batch)?;
            Ok((l, Some(hits)))
        }
        Network::CoreqaBased(net) => {
            let (l, hits) = coreqa_loss(CoreqaNet::Authors(net), batch)?;
            Ok((l, Some(hits)))
        }
        _ => Ok((
            loss(&network.forward(&batch.input)?, &batch.targets, attribute_loss_weight)?,
            None,
        )),
    }
}

/// Per-turn loss and hits of `network` on `batches`.
pub fn evaluate(
    network: &Network,
    batches: &[Batch],
    attribute_loss_weight: f64,
) -> Result<(LossTerms<f64>, Hits)> {
    let turns: usize = batches.iter().map(|b| b.targets.real).sum();
    let mut terms = LossTerms::default();
    let mut hits = Hits::default();
    for batch in batches {
        let (l, batch_hits) = match network {
            Network::Coreqa(_) | Network::CoreqaBased(_) => {
                batch_loss(network, batch, attribute_loss_weight)?
            }
            _ => {
                let outputs = network.forward(&batch.input)?;
                let l = loss(&outputs, &batch.targets, attribute_loss_weight)?;
                (l, Some(Hits::of(&outputs, &batch.targets)?))
            }
        };
        terms.add_scaled(&l.values()?, batch.targets.real as f64 / turns.max(1) as f64);
        if let Some(h) = batch_hits {
            hits.add(&h);
        }
    }
    Ok((terms, hits))
}

/// A copy of every variable's current value.
fn snapshot(init: &SeededInit) -> Result<HashMap<String, Tensor>> {
    let data = init.varmap().data().lock().expect("the var map lock is never poisoned");
    data.iter().map(|(name, var)| Ok((name.clone(), var.as_tensor().copy()?))).collect()
}

fn restore(init: &SeededInit, weights: &HashMap<String, Tensor>) -> Result<()> {
    let mut varmap = init.varmap().clone();
    varmap.set(weights.iter())
}
