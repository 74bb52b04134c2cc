//! COREQA's benchmarks (issue 7), for `shopkeeper bench` and `cargo bench --bench coreqa`:
//! either network's training epoch with runs side by side as `reproduce` trains them, its
//! one-turn greedy decoding, and the steadier per-batch training pass on one thread.

use std::time::Instant;

use candle_core::Device;
use serde::Serialize;

use super::{Percentiles, percentiles, sample_turns, side_by_side, turn_input};
use crate::nets::coreqa::CoreqaBatch;
use crate::nets::{Network, SeededInit, System};
use crate::sim::Dataset;
use crate::train::batch::Batch;
use crate::train::error::TrainError;
use crate::train::fit::{TrainConfig, TrainingData, batch_loss, fit};
use crate::train::folds::Fold;
use crate::train::pipeline::{Shape, coreqa_data, net_config};
use crate::train::prepare::{Preprocessing, prepare};
use crate::train::weights::ClassWeights;

/// Refuses a system that is not a COREQA (the benchmarks here time word generation).
fn a_coreqa(system: System) -> Result<(), TrainError> {
    if system.generates() {
        Ok(())
    } else {
        Err(TrainError::Data(format!("{system} is not a COREQA")))
    }
}

/// What the COREQA benchmark measured.
#[derive(Clone, Debug, Serialize)]
pub struct CoreqaBenchmark {
    /// Which COREQA: the authors' network (`coreqa`) or the retrieve extension.
    pub system: System,
    pub fold: usize,
    pub shape: Shape,
    /// Output vocabulary, specials included.
    pub words: usize,
    /// Retrieve candidates (value tokens) per database: mean and most.
    pub mean_candidates: f64,
    pub max_candidates: usize,
    /// Epochs timed (the first included: COREQA has no warm-up epoch, an epoch is long).
    pub epochs: usize,
    /// Runs that trained side by side (on consecutive folds).
    pub runs_at_once: usize,
    /// Mean wall-clock seconds of one training epoch (training batches and validation) of
    /// the runs.
    pub epoch_seconds: f64,
    /// Greedy decoding of one turn (the interaction so far, then up to 83 words).
    pub predict_turn_ms: Percentiles,
    pub predicted_turns: usize,
    /// Mean words said per predicted turn.
    pub mean_words: f64,
}

/// Times `epochs` training epochs of `system` (a COREQA) on `fold` of `dataset` (hidden 100,
/// the paper's settings), `at_once` runs side by side — on `fold`, `fold + 1`, … — as
/// `reproduce`'s queue trains them (each with `workers` threads per batch), then `turns`
/// single-turn greedy predictions on `fold`'s test interactions.
#[allow(clippy::too_many_arguments)]
pub fn coreqa_benchmark(
    dataset: &Dataset,
    system: System,
    fold: usize,
    epochs: usize,
    turns: usize,
    workers: usize,
    at_once: usize,
    device: &Device,
) -> Result<CoreqaBenchmark, TrainError> {
    a_coreqa(system)?;
    let folds = dataset.databases.len();
    let config = TrainConfig { epochs: epochs.max(1), workers, ..TrainConfig::default() };
    let runs = (0..at_once.max(1))
        .map(|i| {
            let prepared = prepare(
                dataset,
                system,
                Fold::new((fold + i) % folds, folds)?,
                None,
                Preprocessing::default(),
                &(),
            )?;
            let weights =
                ClassWeights::from_training(&prepared.training(), &prepared.speech.junk());
            Ok((prepared, weights))
        })
        .collect::<Result<Vec<_>, TrainError>>()?;
    let net = net_config(&runs[0].0, 100);
    let trained = side_by_side(&runs, |(prepared, weights)| {
        let data = TrainingData {
            training: prepared.training(),
            validation: prepared.validation(),
            weights,
            coreqa: coreqa_data(prepared, 100),
        };
        fit(system, &net_config(prepared, 100), &config, &data, device, None, |_| {})
    })?;
    let epoch_seconds = trained.iter().flat_map(|t| t.curve.iter().map(|r| r.seconds)).sum::<f64>()
        / trained.iter().map(|t| t.curve.len()).sum::<usize>().max(1) as f64;
    let prepared = &runs[0].0;
    let Some(words) = coreqa_data(prepared, 100).map(|c| c.words) else {
        return Err(TrainError::Data("coreqa was not built".to_owned()));
    };
    let candidates: Vec<usize> = prepared.facts.iter().map(|f| f.candidates.len()).collect();
    let (mut samples, mut said) = (Vec::with_capacity(turns), 0usize);
    for (sequence, t) in sample_turns(&prepared.test(), turns) {
        let clock = Instant::now();
        let batch = turn_input(sequence, t, net.input_dim, device)?;
        let view = CoreqaBatch {
            input: &batch,
            databases: vec![&prepared.facts[sequence.database]],
            rows: vec![t],
            row_database: vec![0],
        };
        let (_, generated) = match &trained[0].network {
            Network::Coreqa(model) => model.greedy(&view, &words)?,
            Network::CoreqaBased(model) => model.greedy(&view, &words)?,
            _ => return Err(TrainError::Data("coreqa was not built".to_owned())),
        };
        said += generated[0].words.len();
        samples.push(clock.elapsed().as_secs_f64() * 1000.0);
    }
    let predicted = samples.len();
    Ok(CoreqaBenchmark {
        system,
        fold: prepared.fold.index,
        shape: Shape::of(prepared, &net, &config),
        words: words.len(),
        mean_candidates: candidates.iter().sum::<usize>() as f64 / candidates.len().max(1) as f64,
        max_candidates: candidates.iter().copied().max().unwrap_or(0),
        epochs: trained[0].curve.len(),
        runs_at_once: trained.len(),
        epoch_seconds,
        predict_turn_ms: percentiles(samples),
        predicted_turns: predicted,
        mean_words: said as f64 / predicted.max(1) as f64,
    })
}

/// What the COREQA batch benchmark measured: the forward and backward pass of training (no
/// optimiser step) on one thread, over the same `batches` batches of a fold, `repeats` times.
/// The fastest and the median repeat are steadier on a shared machine than one epoch's time,
/// so this is the figure to compare two builds by.
#[derive(Clone, Debug, Serialize)]
pub struct CoreqaBatchBenchmark {
    pub fold: usize,
    pub batches: usize,
    pub repeats: usize,
    /// Milliseconds per batch in the fastest repeat and in the median one, wall clock.
    pub min_batch_ms: f64,
    pub median_batch_ms: f64,
    /// The same in the thread's CPU time, which leaves out the time other tenants of a
    /// virtual machine held the core.
    pub min_batch_cpu_ms: f64,
    pub median_batch_cpu_ms: f64,
}

/// Times `system`'s (a COREQA's) training passes over the first `batches` batches of `fold`'s
/// training interactions (in their order), `repeats` times, with freshly initialised weights.
pub fn coreqa_batch_benchmark(
    dataset: &Dataset,
    system: System,
    fold: usize,
    batches: usize,
    repeats: usize,
    device: &Device,
) -> Result<CoreqaBatchBenchmark, TrainError> {
    a_coreqa(system)?;
    let fold = Fold::new(fold, dataset.databases.len())?;
    let prepared = prepare(dataset, system, fold, None, Preprocessing::default(), &())?;
    let net = net_config(&prepared, 100);
    let config = TrainConfig::default();
    let training = prepared.training();
    let weights = ClassWeights::from_training(&training, &prepared.speech.junk());
    let Some(coreqa) = coreqa_data(&prepared, 100) else {
        return Err(TrainError::Data("coreqa was not built".to_owned()));
    };
    let init = SeededInit::new(config.seed);
    let network = Network::build(system, &net, Some(&coreqa.config), init.var_builder(device))?;
    let built = training
        .chunks(config.batch_size)
        .take(batches.max(1))
        .map(|chunk| {
            let turns = chunk.iter().map(|s| s.turns.len()).sum();
            Batch::build(chunk, turns, &weights, Some(&coreqa), net.input_dim, device)
        })
        .collect::<candle_core::Result<Vec<_>>>()?;
    let (mut wall, mut cpu) = (Vec::new(), Vec::new());
    let per_batch = |seconds: f64| seconds * 1000.0 / built.len() as f64;
    for _ in 0..repeats.max(1) {
        let (clock, thread) = (Instant::now(), cpu_time::ThreadTime::now());
        for batch in &built {
            let (loss, _) = batch_loss(&network, batch, config.attribute_loss_weight)?;
            loss.total.backward()?;
        }
        wall.push(per_batch(clock.elapsed().as_secs_f64()));
        cpu.push(per_batch(thread.elapsed().as_secs_f64()));
    }
    wall.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    Ok(CoreqaBatchBenchmark {
        fold: prepared.fold.index,
        batches: built.len(),
        repeats: wall.len(),
        min_batch_ms: wall[0],
        median_batch_ms: wall[wall.len() / 2],
        min_batch_cpu_ms: cpu[0],
        median_batch_cpu_ms: cpu[cpu.len() / 2],
    })
}
