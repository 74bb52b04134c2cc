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

use std::path::Path;

use candle_core::Device;
use learn::nets::System;
use learn::shop::Database;
use learn::sim::{Dataset, SimConfig, fixtures, simulate};
use learn::train::{FoldRequest, Run, TrainConfig, train_fold};
use tempfile::TempDir;

/// A fresh scratch folder for one test, removed when dropped; it derefs to its path so the
/// submodules use it like one.
pub(crate) struct Scratch(TempDir);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

fn scratch(name: &str) -> Scratch {
    let prefix = format!("shopkeeper-nets-{name}-");
    Scratch(tempfile::Builder::new().prefix(&prefix).tempdir().unwrap())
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
    let request = FoldRequest {
        dataset,
        data_dir: None,
        system,
        fold: 0,
        config,
        hidden: 32,
        out,
        checkpoint_every: None,
    };
    train_fold(&request, &Device::Cpu, &(), |_| {}).unwrap();
    Run::load(out, &Device::Cpu).unwrap()
}
