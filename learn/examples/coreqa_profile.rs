//! Temporary: times COREQA epochs on N training interactions of fold 0.
use std::time::Instant;
use learn::nets::default_device;
use learn::nets::System;
use learn::train::bench::default_dataset;
use learn::train::fit::{TrainConfig, TrainingData, fit};
use learn::train::folds::Fold;
use learn::train::pipeline::{coreqa_data, net_config};
use learn::train::prepare::prepare;
use learn::train::weights::ClassWeights;

fn main() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    }
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let n = args.first().copied().unwrap_or(100);
    let epochs = args.get(1).copied().unwrap_or(1);
    let workers = args.get(2).copied().unwrap_or(2);
    let clock = Instant::now();
    let dataset = default_dataset().unwrap();
    let fold = Fold::new(0, dataset.databases.len()).unwrap();
    let prepared = prepare(&dataset, System::Coreqa, fold, None, &()).unwrap();
    eprintln!("prepared in {:.1}s", clock.elapsed().as_secs_f64());
    let net = net_config(&prepared, 100);
    let config = TrainConfig { epochs, workers, ..TrainConfig::default() };
    let all = prepared.training();
    let total = all.len();
    let turns: usize = all.iter().map(|s| s.turns.len()).sum();
    let training: Vec<_> = all.into_iter().step_by(total / n).take(n).collect();
    let validation: Vec<_> = if n >= total { prepared.validation() } else { prepared.validation().into_iter().step_by(20).take(n / 10).collect() };
    let weights = ClassWeights::from_training(&training, &prepared.speech.junk());
    let coreqa = coreqa_data(&prepared, 100);
    eprintln!("fold 0: {total} training interactions, {turns} turns; using {n}, {} validation", validation.len());
    let data = TrainingData { training, validation, weights: &weights, coreqa };
    let trained = fit(System::Coreqa, &net, &config, &data, &default_device(), |r| {
        eprintln!("epoch {} {:.2}s train {:?}", r.epoch, r.seconds, r.train.total());
    }).unwrap();
    let _ = trained;
    eprintln!("encode context prep dinput recur scores loss hits build backward\n{:.2?}", learn::nets::coreqa::model::PROF.lock().unwrap());
}
#[allow(dead_code)]
fn _p() {}
