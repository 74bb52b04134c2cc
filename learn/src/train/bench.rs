//! The networks' benchmark (issue 6), for `shopkeeper bench --json`: seconds per training
//! epoch of the proposed network on one fold of the default simulated data, with the shape it
//! had, and milliseconds to predict one turn — one forward pass over the interaction so far,
//! as a live robot without cached GRU state would run it — as p50 / p95.

use std::path::Path;
use std::time::Instant;

use candle_core::Device;
use rand::SeedableRng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::error::TrainError;
use super::fit::{TrainConfig, TrainingData, fit};
use super::folds::Fold;
use super::pipeline::{Shape, net_config};
use super::prepare::prepare;
use super::weights::ClassWeights;
use crate::nets::input::Sequence;
use crate::nets::{InputBatch, System, decode::decode};
use crate::sim::{Dataset, SimConfig, fixtures, simulate};

/// What the benchmark measured.
#[derive(Clone, Debug, Serialize)]
pub struct NetBenchmark {
    pub system: System,
    pub fold: usize,
    pub shape: Shape,
    /// Epochs timed (after one warm-up epoch, which is not counted).
    pub epochs: usize,
    /// Mean wall-clock seconds of one training epoch (training batches and validation).
    pub train_epoch_seconds: f64,
    pub predict_turn_ms: Percentiles,
    /// Turns timed for `predict_turn_ms`.
    pub predicted_turns: usize,
    /// Seconds spent preparing the fold (string search, clustering, vectors).
    pub prepare_seconds: f64,
    pub threads: usize,
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p95: f64,
}

/// The default simulated dataset: the project's databases and utterances, `SimConfig::default()`.
pub fn default_dataset() -> Result<Dataset, TrainError> {
    let databases = fixtures::databases()?;
    let bank = fixtures::utterances()?;
    let config = SimConfig::default();
    let interactions = simulate(&databases, &bank, &config, |_, _| {})?;
    Ok(Dataset::new(
        databases,
        interactions,
        config,
        fixtures::DATABASES_DIR,
        fixtures::UTTERANCES_DIR,
    ))
}

/// Times `epochs` training epochs (plus one warm-up) of the proposed network on `fold` of
/// `dataset`, then `turns` single-turn predictions on the fold's test interactions.
/// `workers`: threads per batch; `cache`: a clusters file to reuse (see `prepare`).
pub fn benchmark(
    dataset: &Dataset,
    fold: usize,
    epochs: usize,
    turns: usize,
    workers: usize,
    cache: Option<&Path>,
    device: &Device,
) -> Result<NetBenchmark, TrainError> {
    let system = System::Proposed;
    let clock = Instant::now();
    let fold = Fold::new(fold, dataset.databases.len())?;
    let prepared = prepare(dataset, system, fold, cache, &())?;
    let prepare_seconds = clock.elapsed().as_secs_f64();
    let net = net_config(&prepared, 100);
    let config = TrainConfig { epochs: epochs + 1, workers, ..TrainConfig::default() };
    let training = prepared.training();
    let weights = ClassWeights::from_training(&training, &prepared.speech.junk());
    let data = TrainingData { training, validation: prepared.validation(), weights: &weights };
    let trained = fit(system, &net, &config, &data, device, |_| {})?;
    let timed = &trained.curve[1..];
    let train_epoch_seconds =
        timed.iter().map(|r| r.seconds).sum::<f64>() / timed.len().max(1) as f64;

    let test = prepared.test();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut samples = Vec::with_capacity(turns);
    for _ in 0..turns {
        let Some(sequence) = test.choose(&mut rng) else { break };
        let t = rand::Rng::random_range(&mut rng, 0..sequence.turns.len());
        let prefix: Vec<&[u32]> = sequence.turns[..=t].iter().map(|x| x.input.as_slice()).collect();
        let clock = Instant::now();
        let batch = InputBatch::new(
            &[Sequence { turns: &prefix, has: &sequence.has }],
            net.input_dim,
            device,
        )?;
        let decoded = decode(&trained.network.forward(&batch)?)?;
        std::hint::black_box(&decoded[t]);
        samples.push(clock.elapsed().as_secs_f64() * 1000.0);
    }
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| {
        samples.get(((samples.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(0.0)
    };
    Ok(NetBenchmark {
        system,
        fold: prepared.fold.index,
        shape: Shape::of(&prepared, &net, &config),
        epochs: timed.len(),
        train_epoch_seconds,
        predict_turn_ms: Percentiles { p50: at(0.5), p95: at(0.95) },
        predicted_turns: samples.len(),
        prepare_seconds,
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
    })
}
