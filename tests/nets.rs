//! The action predictors (learn::nets, learn::train) end to end: forward passes and losses
//! against the numpy reference in fixtures/nets/ and gradients against finite differences
//! (`reference`), the adaptation claim — the proposed system's speech follows the database
//! given at prediction time, the baseline's does not (`adaptation`) — COREQA's words follow a
//! changed database through its retrieve mode (`coreqa`) — and `shopkeeper train` /
//! `shopkeeper predict`, the predictions file and their bad inputs (`cli`). Training itself
//! (loss falls, accuracy reached, seeded reproducibility) is tested next to it in
//! `learn::train::pipeline`.

mod adaptation;
mod cli;
mod coreqa;
mod reference;

use std::path::{Path, PathBuf};

use candle_core::Device;
use learn::nets::System;
use learn::shop::Database;
use learn::sim::{Dataset, SimConfig, fixtures, simulate};
use learn::train::{FoldRequest, Run, TrainConfig, train_fold};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shopkeeper-nets-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Four of the project's databases, `per` interactions each.
pub(crate) fn tiny(per: usize) -> Dataset {
    let databases: Vec<Database> = fixtures::databases().unwrap().into_iter().take(4).collect();
    let bank = fixtures::utterances().unwrap();
    let config = SimConfig { interactions_per_database: per, ..SimConfig::default() };
    let interactions = simulate(&databases, &bank, &config, |_, _| {}).unwrap();
    Dataset::new(databases, interactions, config, "test", "test")
}

pub(crate) fn train(dataset: &Dataset, system: System, epochs: usize, out: &Path) -> Run {
    let config = TrainConfig { epochs, learning_rate: 3e-3, seed: 3, ..TrainConfig::default() };
    let request = FoldRequest { dataset, data_dir: None, system, fold: 0, config, hidden: 32, out };
    train_fold(&request, &Device::Cpu, &(), |_| {}).unwrap();
    Run::load(out, &Device::Cpu).unwrap()
}
