//! COREQA (§5.1) across crates: its words come from the database given at prediction time,
//! so changing a value there changes what it says — the retrieve mode, learned, not built in.

use candle_core::Device;
use learn::nets::System;
use learn::shop::{Attribute, Database};
use learn::sim::{Dataset, Interaction, SimConfig, fixtures, simulate};
use learn::train::{FoldRequest, Run, TrainConfig, predict, train_fold};

use super::scratch;

/// A COREQA model trained on six of eight databases, then asked again with every price
/// replaced by one it never saw: its utterances change, and some say the new prices.
#[test]
fn coreqa_says_the_new_price_after_the_database_changes() {
    let databases: Vec<Database> = fixtures::databases().unwrap().into_iter().take(8).collect();
    let bank = fixtures::utterances().unwrap();
    let sim = SimConfig { interactions_per_database: 8, ..SimConfig::default() };
    let interactions = simulate(&databases, &bank, &sim, |_, _| {}).unwrap();
    let dataset = Dataset::new(databases, interactions, sim, "test", "test");
    let dir = scratch("coreqa");
    let out = dir.join("coreqa");
    let config = TrainConfig { epochs: 30, learning_rate: 1e-2, seed: 1, ..TrainConfig::default() };
    let request = FoldRequest {
        dataset: &dataset,
        data_dir: None,
        system: System::CoreqaRetrieve,
        fold: 0,
        config,
        hidden: 32,
        out: &out,
        checkpoint_every: None,
    };
    train_fold(&request, &Device::Cpu, &(), |_| {}).unwrap();
    let run = Run::load(&out, &Device::Cpu).unwrap();
    let asked: Vec<&Interaction> = dataset
        .interactions
        .iter()
        .filter(|i| run.config.train_databases.contains(&i.database))
        .collect();
    let mut changed = dataset.databases.clone();
    let mut prices = Vec::new();
    for (d, db) in changed.iter_mut().enumerate() {
        for (camera, row) in db.rows.iter_mut().enumerate() {
            if let Some(slot) = row[Attribute::Price.index()].as_mut() {
                *slot = format!("${}", 8001 + 10 * d + camera);
                prices.push(slot.clone());
            }
        }
    }
    let before = predict(&run, &asked, &dataset.databases, &Device::Cpu).unwrap();
    let after = predict(&run, &asked, &changed, &Device::Cpu).unwrap();
    assert_eq!(before.len(), after.len());
    let differ = before.iter().zip(&after).filter(|(b, a)| b.utterance != a.utterance).count();
    assert!(differ > 0, "no utterance changed with the database");
    let says_new = |p: &learn::train::Prediction| prices.iter().any(|v| p.utterance.contains(v));
    assert!(!before.iter().any(says_new), "the new prices were never seen");
    let said: Vec<_> = after.iter().filter(|p| says_new(p)).collect();
    assert!(!said.is_empty(), "no new price said ({differ} utterances changed)");
    for p in &said {
        assert!(p.attributes.contains(&Attribute::Price), "{:?} not from the price fact", p);
        assert_eq!((p.system, p.speech_class, p.speech_cluster), (System::CoreqaRetrieve, 0, None));
        assert!(p.template.is_empty() && p.has_information.is_none());
    }
    // The rest of the action does not read the database.
    for (b, a) in before.iter().zip(&after) {
        assert_eq!(
            (b.location, b.spatial_formation, b.state_target),
            (a.location, a.spatial_formation, a.state_target)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The authors' COREQA (`coreqa`, free-running, one vocabulary) trained through the pipeline
/// on a tiny fold: its training loss falls, and it predicts every test turn as `coreqa`
/// with a generated utterance (that its words read the facts is
/// `nets::coreqa_based::tests`' business).
#[test]
fn the_authors_coreqa_trains_and_predicts_every_turn() {
    let databases: Vec<Database> = fixtures::databases().unwrap().into_iter().take(5).collect();
    let bank = fixtures::utterances().unwrap();
    let sim = SimConfig { interactions_per_database: 6, ..SimConfig::default() };
    let interactions = simulate(&databases, &bank, &sim, |_, _| {}).unwrap();
    let dataset = Dataset::new(databases, interactions, sim, "test", "test");
    let dir = scratch("coreqa-authors");
    let out = dir.join("coreqa");
    let config = TrainConfig {
        epochs: 12,
        learning_rate: 1e-3,
        seed: 2,
        batch_size: 2,
        ..TrainConfig::default()
    };
    let request = FoldRequest {
        dataset: &dataset,
        data_dir: None,
        system: System::Coreqa,
        fold: 0,
        config,
        hidden: 16,
        out: &out,
        checkpoint_every: None,
    };
    train_fold(&request, &Device::Cpu, &(), |_| {}).unwrap();
    let curve = std::fs::read_to_string(out.join("curve.csv")).unwrap();
    let losses: Vec<f64> =
        curve.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().parse().unwrap()).collect();
    assert_eq!(losses.len(), 12);
    assert!(losses[11] < 0.95 * losses[0], "training loss {losses:?}");
    let run = Run::load(&out, &Device::Cpu).unwrap();
    assert_eq!(run.config.system, System::Coreqa);
    let value_len = run.config.coreqa.unwrap().value_len;
    assert!(value_len > 2, "value window {value_len}");
    let test_db = &run.config.test_database;
    let asked: Vec<&Interaction> =
        dataset.interactions.iter().filter(|i| &i.database == test_db).collect();
    let turns: usize = asked.iter().map(|i| i.turns.len()).sum();
    let predicted = predict(&run, &asked, &dataset.databases, &Device::Cpu).unwrap();
    assert_eq!(predicted.len(), turns);
    assert!(predicted.iter().all(|p| p.system == System::Coreqa && p.speech_cluster.is_none()));
    std::fs::remove_dir_all(&dir).unwrap();
}
