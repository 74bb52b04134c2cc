//! `shopkeeper train` and `shopkeeper predict` on a small simulated dataset, the predictions
//! file, and their bad inputs: a fold out of range, a model directory missing a file, a model of
//! another attribute set, a database with another attribute set, no model of the fold.

use std::path::Path;

use learn::nets::System;
use learn::shop::{Attribute, Cell};
use learn::sim::Dataset;
use learn::train::{Prediction, read_predictions, write_predictions};
use serde_json::Value;
use server::cli::predict::{PredictArgs, write as predict_cli};
use server::cli::train::{TrainArgs, write as train_cli};

use super::{scratch, tiny};

#[test]
fn predictions_round_trip_through_csv() {
    let dir = scratch("csv");
    let rows = vec![
        Prediction {
            interaction_id: 7,
            database_id: "database-03".into(),
            turn: 2,
            system: System::Proposed,
            fold: 0,
            speech_class: 5,
            speech_cluster: Some(12),
            utterance: "it costs $350, \"really\".".into(),
            template: "it costs <price>, \"really\".".into(),
            location: learn::sim::Location::Camera2,
            spatial_formation: learn::sim::SpatialFormation::PresentObject,
            state_target: learn::sim::StateTarget::Camera2,
            camera: Some(1),
            attributes: vec![Attribute::Price, Attribute::Iso],
            has_information: Some(0.75),
            copied_empty: vec![Cell { camera: 1, attribute: Attribute::Effects }],
        },
        Prediction {
            interaction_id: 8,
            database_id: "database-03".into(),
            turn: 0,
            system: System::Baseline,
            fold: 0,
            speech_class: 0,
            speech_cluster: None,
            utterance: String::new(),
            template: String::new(),
            location: learn::sim::Location::ServiceCounter,
            spatial_formation: learn::sim::SpatialFormation::Waiting,
            state_target: learn::sim::StateTarget::None,
            camera: None,
            attributes: vec![],
            has_information: None,
            copied_empty: vec![],
        },
    ];
    let path = dir.join("predictions.csv");
    write_predictions(&path, &rows).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("interaction_id,database_id,turn,system,fold,speech_class,"));
    assert!(text.contains("CAMERA_2,price;ISO,0.750000,CAMERA_2:effects\n"), "{text}");
    assert_eq!(read_predictions(&path).unwrap(), rows);
    std::fs::write(&path, text.replace("CAMERA_2:effects", "CAMERA_7:effects")).unwrap();
    let err = read_predictions(&path).unwrap_err().to_string();
    assert!(err.contains("predictions.csv:2: column copied_empty"), "{err}");
}

fn train_args(data: &Path, system: &str, fold: usize, out: &Path) -> TrainArgs {
    TrainArgs {
        data: data.to_owned(),
        system: system.to_owned(),
        fold,
        epochs: Some(2),
        quick: false,
        seed: 0,
        out: out.to_owned(),
        json: true,
        linkage: "every".to_owned(),
        checkpoint_minutes: 10.0,
    }
}

fn predict_args(data: &Path, models: &Path, fold: usize, out: &Path) -> PredictArgs {
    PredictArgs {
        data: data.to_owned(),
        models: models.to_owned(),
        fold,
        out: out.to_owned(),
        json: true,
    }
}

#[track_caller]
fn fails_with(result: anyhow::Result<()>, expect: &str) {
    let err = format!("{:#}", result.unwrap_err());
    assert!(err.contains(expect), "expected {expect:?} in {err:?}");
}

/// `train` the three systems for two epochs and `predict` the fold; then the bad inputs.
#[test]
fn train_and_predict_a_fold_and_refuse_bad_input() {
    let dir = scratch("cli");
    let data = dir.join("data");
    tiny(6).write(&data).unwrap();
    let models = dir.join("models");
    for system in ["proposed", "baseline", "coreqa", "coreqa-retrieve"] {
        let out = models.join(format!("{system}-fold-1"));
        let mut printed = Vec::new();
        train_cli(&train_args(&data, system, 1, &out), &mut printed).unwrap();
        let config: Value = serde_json::from_slice(&printed).unwrap();
        assert_eq!(config["system"], system);
        assert_eq!(config["fold"]["index"], 1);
        assert_eq!(config["epochs_run"], 2);
        let curve = std::fs::read_to_string(out.join("curve.csv")).unwrap();
        assert_eq!(curve.lines().count(), 3, "{curve}");
        assert!(curve.starts_with("epoch,seconds,train_loss,"));
    }
    // The clustering is kept beside the data for the next run; a damaged one is redone.
    assert!(data.join("speech_clusters_symbols.csv").is_file());
    let cache = data.join("speech_clusters_no_symbols.csv");
    let kept = std::fs::read_to_string(&cache).unwrap();
    std::fs::write(&cache, "cluster_id,is_medoid\n\"unclosed").unwrap();
    let again = models.join("baseline-fold-1");
    train_cli(&train_args(&data, "baseline", 1, &again), &mut Vec::new()).unwrap();
    assert_eq!(std::fs::read_to_string(&cache).unwrap(), kept);
    // Linkage over the distinct vectors: its own cache, recorded in the run's config.
    let distinct = dir.join("distinct-run");
    let args =
        TrainArgs { linkage: "distinct".to_owned(), ..train_args(&data, "baseline", 1, &distinct) };
    let mut printed = Vec::new();
    train_cli(&args, &mut printed).unwrap();
    let config: Value = serde_json::from_slice(&printed).unwrap();
    assert_eq!(config["train"]["linkage"], "distinct");
    assert!(data.join("speech_clusters_no_symbols_distinct.csv").is_file());
    assert_eq!(std::fs::read_to_string(&cache).unwrap(), kept);

    let csv = dir.join("predictions.csv");
    let mut printed = Vec::new();
    predict_cli(&predict_args(&data, &models, 1, &csv), &mut printed).unwrap();
    let summary: Value = serde_json::from_slice(&printed).unwrap();
    let rows = read_predictions(&csv).unwrap();
    let dataset = Dataset::load(&data).unwrap();
    // Fold 1 of 4 databases tests on database 0 (1 + 4 − 1 mod 4).
    let test_db = &dataset.databases[0].id;
    let turns: usize =
        dataset.interactions.iter().filter(|i| &i.database == test_db).map(|i| i.turns.len()).sum();
    assert_eq!(summary["rows"]["proposed"], turns);
    assert_eq!(summary["rows"]["baseline"], turns);
    assert_eq!(summary["rows"]["coreqa"], turns);
    assert_eq!(summary["rows"]["coreqa-retrieve"], turns);
    assert_eq!(rows.len(), 4 * turns);
    // The COREQAs' rows: generated text, no cluster or template.
    for system in [System::Coreqa, System::CoreqaRetrieve] {
        let coreqa: Vec<&Prediction> = rows.iter().filter(|p| p.system == system).collect();
        assert_eq!(coreqa.len(), turns);
        assert!(coreqa.iter().all(|p| p.speech_cluster.is_none() && p.template.is_empty()));
        let vocabularies = models.join(format!("{system}-fold-1/vocabularies.json"));
        let vocabularies = std::fs::read_to_string(vocabularies).unwrap();
        assert!(vocabularies.contains("\"words\": [\n    \"<end>\",\n    \"<unk>\""));
        // The authors' one vocabulary holds the attribute and camera tokens and <go>.
        let authors = system == System::Coreqa;
        assert_eq!(vocabularies.contains("\"optical_zoom\""), authors);
        assert_eq!(vocabularies.contains("\"<go>\""), authors);
    }
    assert!(rows.iter().all(|p| &p.database_id == test_db && p.fold == 1));

    // Bad input: a fold outside 0–3, a model directory missing a file, a database with
    // another attribute set, no model of the fold.
    let bad = dir.join("bad.csv");
    fails_with(
        train_cli(&train_args(&data, "proposed", 4, &dir.join("x")), &mut Vec::new()),
        "fold 4 is outside 0–3 (the data has 4 databases)",
    );
    fails_with(
        predict_cli(&predict_args(&data, &models, 7, &bad), &mut Vec::new()),
        "fold 7 is outside 0–3",
    );
    fails_with(
        predict_cli(&predict_args(&data, &models, 2, &bad), &mut Vec::new()),
        "no model directory of fold 2",
    );
    std::fs::remove_file(models.join("baseline-fold-1/vocabularies.json")).unwrap();
    fails_with(
        predict_cli(&predict_args(&data, &models, 1, &bad), &mut Vec::new()),
        "baseline-fold-1: missing vocabularies.json",
    );
    let run = models.join("proposed-fold-1");
    let config_text = std::fs::read_to_string(run.join("config.json")).unwrap();
    std::fs::write(
        run.join("config.json"),
        config_text.replacen("\"long_exposure\"", "\"shutter\"", 1),
    )
    .unwrap();
    fails_with(
        predict_cli(&predict_args(&data, &run, 1, &bad), &mut Vec::new()),
        "the model was trained with the attribute columns camera_ID,",
    );
    std::fs::write(run.join("config.json"), config_text).unwrap();
    let db_path = data.join("databases").join(format!("{test_db}.csv"));
    let db_text = std::fs::read_to_string(&db_path).unwrap();
    std::fs::write(&db_path, db_text.replacen("long_exposure", "shutter_speed", 1)).unwrap();
    fails_with(
        predict_cli(
            &predict_args(&data, &models.join("proposed-fold-1"), 1, &bad),
            &mut Vec::new(),
        ),
        "unknown attribute column \"shutter_speed\"",
    );
    assert!(!bad.exists(), "no predictions file after an error");
}
