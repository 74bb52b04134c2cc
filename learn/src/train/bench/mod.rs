//! The networks' benchmark (issue 6), for `shopkeeper bench --json`: seconds per training
//! epoch of the proposed network on one fold of the default simulated data, with the shape it
//! had, and milliseconds to predict one turn — one forward pass over the interaction so far,
//! as a live robot without cached GRU state would run it — as p50 / p95; and the same two
//! figures for COREQA (issue 7), whose epoch is the slowest of the three systems
//! (`coreqa.rs`).

use std::path::Path;
use std::time::Instant;

use crate::clustering::Linkage;

use candle_core::Device;
use rand::SeedableRng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::error::TrainError;
use super::examples::SequenceExample;
use super::fit::{TrainConfig, Trained, TrainingData, fit};
use super::folds::Fold;
use super::pipeline::{Shape, net_config};
use super::prepare::{Prepared, Preprocessing, prepare};
use super::weights::ClassWeights;
use crate::nets::input::Sequence;
use crate::nets::{GruCell, InputBatch, NetConfig, System, decode::decode};
use crate::sim::{Dataset, SimConfig, fixtures, simulate};

mod coreqa;
pub use coreqa::{CoreqaBatchBenchmark, CoreqaBenchmark, coreqa_batch_benchmark, coreqa_benchmark};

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

/// What the paired benchmark measured: proposed and baseline training at once on one fold, as
/// `shopkeeper reproduce --jobs 2` trains them.
#[derive(Clone, Debug, Serialize)]
pub struct PairedBenchmark {
    pub fold: usize,
    /// Epochs timed per run (after one warm-up epoch each).
    pub epochs: usize,
    /// Mean wall-clock seconds of one epoch of each run while the other trains.
    pub proposed_epoch_seconds: f64,
    pub baseline_epoch_seconds: f64,
    /// Both systems' 300 epochs on all 11 folds this way, in hours.
    pub cross_validation_hours: f64,
}

/// `turns` (interaction, turn) pairs drawn from `test` with a fixed seed, the same for every
/// system's inference timing.
pub(super) fn sample_turns<'a>(
    test: &[&'a SequenceExample],
    turns: usize,
) -> Vec<(&'a SequenceExample, usize)> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    (0..turns)
        .map_while(|_| {
            let sequence = *test.choose(&mut rng)?;
            Some((sequence, rand::Rng::random_range(&mut rng, 0..sequence.turns.len())))
        })
        .collect()
}

/// The input of one prediction: `sequence`'s turns up to `t`, as a live robot without cached
/// GRU state would run it.
pub(super) fn turn_input(
    sequence: &SequenceExample,
    t: usize,
    input_dim: usize,
    device: &Device,
) -> Result<InputBatch, TrainError> {
    let prefix: Vec<&[u32]> = sequence.turns[..=t].iter().map(|x| x.input.as_slice()).collect();
    Ok(InputBatch::new(&[Sequence { turns: &prefix, has: &sequence.has }], input_dim, device)?)
}

pub(super) fn percentiles(mut samples: Vec<f64>) -> Percentiles {
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| {
        samples.get(((samples.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(0.0)
    };
    Percentiles { p50: at(0.5), p95: at(0.95) }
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

/// Trains a speech-cluster `system` (hidden 100) on `prepared` for `config.epochs`; returns the
/// network, its shape and the mean seconds of every epoch but the first (the warm-up).
fn timed_fit(
    system: System,
    prepared: &Prepared,
    config: &TrainConfig,
    device: &Device,
) -> Result<(Trained, NetConfig, f64), TrainError> {
    timed_fit_net(system, prepared, net_config(prepared, 100), config, device)
}

/// [`timed_fit`] of a network of shape `net`.
fn timed_fit_net(
    system: System,
    prepared: &Prepared,
    net: NetConfig,
    config: &TrainConfig,
    device: &Device,
) -> Result<(Trained, NetConfig, f64), TrainError> {
    let training = prepared.training();
    let weights = ClassWeights::from_training(&training, &prepared.speech.junk());
    let data = TrainingData {
        training,
        validation: prepared.validation(),
        weights: &weights,
        coreqa: None,
    };
    let trained = fit(system, &net, config, &data, device, None, |_| {})?;
    let timed = &trained.curve[1..];
    let seconds = timed.iter().map(|r| r.seconds).sum::<f64>() / timed.len().max(1) as f64;
    Ok((trained, net, seconds))
}

/// Where the benchmarks keep fold 0's speech clustering between runs (checked row by row
/// against the data before it is reused).
pub fn speech_cluster_cache() -> std::path::PathBuf {
    std::env::temp_dir().join("shopkeeper-bench-speech-clusters.csv")
}

/// What the GRU cells' benchmark measured (`shopkeeper bench --cells`): seconds per training
/// epoch of the proposed network on one fold with each cell, in two rounds of PyTorch's then
/// TensorFlow's (a change in the machine's load shows as a difference between the rounds).
#[derive(Clone, Debug, Serialize)]
pub struct CellBenchmark {
    pub fold: usize,
    /// Epochs timed per run (after one warm-up epoch each).
    pub epochs: usize,
    pub torch_epoch_seconds: [f64; 2],
    pub tensorflow_epoch_seconds: [f64; 2],
}

/// Times `epochs` training epochs (plus one warm-up) of the proposed network on `fold` with
/// PyTorch's and TensorFlow's GRU cell (`nets::GruCell`), alternating, twice each.
pub fn cell_benchmark(
    dataset: &Dataset,
    fold: usize,
    epochs: usize,
    workers: usize,
    cache: Option<&Path>,
    device: &Device,
) -> Result<CellBenchmark, TrainError> {
    let fold = Fold::new(fold, dataset.databases.len())?;
    let index = fold.index;
    let prepared = prepare(dataset, System::Proposed, fold, cache, Preprocessing::default(), &())?;
    let config = TrainConfig { epochs: epochs + 1, workers, ..TrainConfig::default() };
    let (mut torch, mut tensorflow) = ([0.0; 2], [0.0; 2]);
    for round in 0..2 {
        for (cell, seconds) in
            [(GruCell::Torch, &mut torch[round]), (GruCell::TensorFlow, &mut tensorflow[round])]
        {
            let net = NetConfig { gru: cell, ..net_config(&prepared, 100) };
            *seconds = timed_fit_net(System::Proposed, &prepared, net, &config, device)?.2;
        }
    }
    Ok(CellBenchmark {
        fold: index,
        epochs,
        torch_epoch_seconds: torch,
        tensorflow_epoch_seconds: tensorflow,
    })
}

/// `run` on every item at once, one thread each; the results in the items' order.
pub(super) fn side_by_side<I: Sync, T: Send>(
    items: &[I],
    run: impl Fn(&I) -> Result<T, TrainError> + Sync,
) -> Result<Vec<T>, TrainError> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = items.iter().map(|item| scope.spawn(|| run(item))).collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err(TrainError::Data("a run panicked".into()))))
            .collect()
    })
}

/// Times `epochs` training epochs (plus one warm-up) of the proposed and the baseline network
/// training at once on `fold` of `dataset`, each with `workers` threads per batch.
pub fn paired_benchmark(
    dataset: &Dataset,
    fold: usize,
    epochs: usize,
    workers: usize,
    device: &Device,
) -> Result<PairedBenchmark, TrainError> {
    let fold = Fold::new(fold, dataset.databases.len())?;
    let config = TrainConfig { epochs: epochs + 1, workers, ..TrainConfig::default() };
    let mut prepared = Vec::new();
    for system in System::CLUSTERING {
        prepared.push((
            system,
            prepare(dataset, system, fold.clone(), None, Preprocessing::default(), &())?,
        ));
    }
    let seconds = side_by_side(&prepared, |(system, prepared)| {
        Ok(timed_fit(*system, prepared, &config, device)?.2)
    })?;
    let (proposed, baseline) = (seconds[0], seconds[1]);
    let paper = TrainConfig::default().epochs as f64;
    Ok(PairedBenchmark {
        fold: fold.index,
        epochs,
        proposed_epoch_seconds: proposed,
        baseline_epoch_seconds: baseline,
        cross_validation_hours: 11.0 * paper * proposed.max(baseline) / 3600.0,
    })
}

/// One training epoch of the proposed network on fold 0 of `dataset`, its clusters built with
/// `linkage` (`shopkeeper bench --scale`, issue 24): the seconds to prepare the fold (matching,
/// clustering, vectorising) and the seconds of one epoch after a warm-up epoch.
pub fn epoch_at_scale(
    dataset: &Dataset,
    linkage: Linkage,
    workers: usize,
    device: &Device,
) -> Result<(f64, f64), TrainError> {
    let clock = Instant::now();
    let fold = Fold::new(0, dataset.databases.len())?;
    let prepared = prepare(
        dataset,
        System::Proposed,
        fold,
        None,
        Preprocessing { linkage, ..Preprocessing::default() },
        &(),
    )?;
    let prepare_seconds = clock.elapsed().as_secs_f64();
    let config = TrainConfig { epochs: 2, workers, ..TrainConfig::default() };
    let (_, _, epoch_seconds) = timed_fit(System::Proposed, &prepared, &config, device)?;
    Ok((prepare_seconds, epoch_seconds))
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
    let prepared = prepare(dataset, system, fold, cache, Preprocessing::default(), &())?;
    let prepare_seconds = clock.elapsed().as_secs_f64();
    let config = TrainConfig { epochs: epochs + 1, workers, ..TrainConfig::default() };
    let (trained, net, train_epoch_seconds) = timed_fit(system, &prepared, &config, device)?;

    let mut samples = Vec::with_capacity(turns);
    for (sequence, t) in sample_turns(&prepared.test(), turns) {
        let clock = Instant::now();
        let batch = turn_input(sequence, t, net.input_dim, device)?;
        let decoded = decode(&trained.network.forward(&batch)?)?;
        std::hint::black_box(&decoded[t]);
        samples.push(clock.elapsed().as_secs_f64() * 1000.0);
    }
    let predicted_turns = samples.len();
    Ok(NetBenchmark {
        system,
        fold: prepared.fold.index,
        shape: Shape::of(&prepared, &net, &config),
        epochs,
        train_epoch_seconds,
        predict_turn_ms: percentiles(samples),
        predicted_turns,
        prepare_seconds,
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
    })
}
