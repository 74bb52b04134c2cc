//! `shopkeeper judge` and `shopkeeper import --format ours` through the clap parser: the JSON
//! contract (rates per system and subset, error categories), the authors' 458 turns, our own
//! format (a data folder and predictions CSVs) and one-line errors for bad input. The rules
//! themselves are tested one by one in `learn::judge`.

use std::path::{Path, PathBuf};

use clap::Parser;
use learn::nets::System;
use learn::shop::Database;
use learn::sim::{Dataset, SimConfig, fixtures, simulate};
use learn::train::{Prediction, write_predictions};
use serde_json::Value;
use server::cli::{Cli, Command};
use tempfile::TempDir;

use crate::original;

/// A fresh scratch folder for one test, removed when dropped.
fn scratch(name: &str) -> TempDir {
    tempfile::Builder::new().prefix(&format!("shopkeeper-judge-{name}-")).tempdir().unwrap()
}

/// Runs `shopkeeper judge ARGS…`; its output, or the error as `main` prints it.
fn judge(args: &[&str]) -> Result<String, String> {
    let argv = ["shopkeeper", "judge"].iter().chain(args);
    let cli = Cli::try_parse_from(argv).map_err(|e| e.to_string())?;
    let Command::Judge(args) = cli.command else { panic!("parsed as another subcommand") };
    let mut out = Vec::new();
    server::cli::judge::write(&args, &mut out).map_err(|e| format!("{e:#}"))?;
    Ok(String::from_utf8(out).expect("utf-8 output"))
}

/// The rate of `system` on `subset` in a judge JSON.
fn rate(json: &Value, system: &str, subset: &str) -> (u64, u64, f64) {
    let row = json["rates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["system"] == system && r["subset"] == subset)
        .unwrap_or_else(|| panic!("no rate for {system} {subset}"));
    (
        row["correct"].as_u64().unwrap(),
        row["judged"].as_u64().unwrap(),
        row["rate"].as_f64().unwrap(),
    )
}

/// A data folder of four databases, three interactions each, and a predictions CSV of its first
/// database's turns: `proposed` says what the simulated shopkeeper said, `baseline` stays silent.
fn ours(dir: &Path) -> (PathBuf, PathBuf) {
    let databases: Vec<Database> = fixtures::databases().unwrap().into_iter().take(4).collect();
    let bank = fixtures::utterances().unwrap();
    let config = SimConfig { interactions_per_database: 3, ..SimConfig::default() };
    truth_as_predictions(dir, databases, &bank, config)
}

/// A data folder simulated from `databases` and `bank` under `dir`, and a predictions file in
/// which system proposed says and does what the simulated shopkeeper did in the first
/// database's interactions (baseline: silent there).
fn truth_as_predictions(
    dir: &Path,
    databases: Vec<Database>,
    bank: &learn::sim::UtteranceBank,
    config: SimConfig,
) -> (PathBuf, PathBuf) {
    let interactions = simulate(&databases, bank, &config, |_, _| {}).unwrap();
    let data = Dataset::new(databases, interactions, config, "test", "test");
    let data_dir = dir.join("data");
    data.write(&data_dir).unwrap();
    let mut rows = Vec::new();
    for interaction in data.interactions.iter().filter(|i| i.database == data.databases[0].id) {
        for (t, turn) in interaction.turns.iter().enumerate() {
            let s = &turn.shopkeeper;
            for (system, utterance) in
                [(System::Proposed, s.utterance.clone()), (System::Baseline, String::new())]
            {
                rows.push(Prediction {
                    interaction_id: interaction.id,
                    database_id: interaction.database.clone(),
                    turn: t,
                    system,
                    fold: 3,
                    speech_class: 0,
                    speech_cluster: None,
                    utterance,
                    template: String::new(),
                    location: s.location,
                    spatial_formation: s.formation,
                    state_target: s.target,
                    camera: None,
                    attributes: Vec::new(),
                    has_information: None,
                    copied_empty: Vec::new(),
                });
            }
        }
    }
    let predictions = dir.join("predictions.csv");
    write_predictions(&predictions, &rows).unwrap();
    (data_dir, predictions)
}

#[test]
fn judges_the_authors_458_turns_in_the_papers_order() {
    let Some(dir) = original() else { return };
    let file = dir.join("predictions-458.csv");
    let json: Value = serde_json::from_str(
        &judge(&["--data", file.to_str().unwrap(), "--format", "doering2021", "--json"]).unwrap(),
    )
    .unwrap();
    assert_eq!(json["items"], 458);
    assert_eq!(json["rates"].as_array().unwrap().len(), 9);
    let overall: Vec<f64> =
        ["proposed", "baseline", "coreqa"].iter().map(|s| rate(&json, s, "overall").2).collect();
    assert!(overall[0] > overall[1] && overall[1] > overall[2], "{overall:?}");
    // Proposed far ahead on providing information; baseline level on the other actions.
    let (_, judged, proposed) = rate(&json, "proposed", "provides_information");
    assert_eq!(judged, 222);
    assert!(proposed > 0.7 && rate(&json, "baseline", "provides_information").2 < 0.2);
    let other = rate(&json, "proposed", "other").2 - rate(&json, "baseline", "other").2;
    assert!(other.abs() < 0.05, "{other}");
    for system in ["proposed", "baseline", "coreqa"] {
        assert!(json["error_categories"][system].is_object(), "{system}");
    }
    assert!(json["error_categories"]["coreqa"]["word_repetition"].as_u64().unwrap() > 50);
    assert!(json["error_categories"]["baseline"]["incorrect_information"].as_u64().unwrap() > 100);
    // The format is detected from the file, and the text report is Table 4.
    let text = judge(&["--data", file.to_str().unwrap()]).unwrap();
    assert!(text.contains("458 items") && text.contains("provides_information"), "{text}");
}

/// `shopkeeper judge --data DATA --predictions PREDICTIONS --json`, parsed.
fn judge_json(data: &Path, predictions: &Path) -> Value {
    let args = [
        "--data",
        data.to_str().unwrap(),
        "--predictions",
        predictions.to_str().unwrap(),
        "--json",
    ];
    serde_json::from_str(&judge(&args).unwrap()).unwrap()
}

#[test]
fn judges_our_data_and_predictions() {
    let scratch = scratch("ours");
    let dir = scratch.path();
    let (data, predictions) = ours(dir);
    let json = judge_json(&data, &predictions);
    // The simulated shopkeeper's own actions are nearly all correct (second greetings, the
    // simulator's artefact the paper describes, are not); silence never provides information.
    let (_, judged, oracle) = rate(&json, "proposed", "overall");
    assert!(judged > 20 && oracle > 0.9, "{oracle} of {judged}");
    assert_eq!(rate(&json, "baseline", "provides_information").0, 0);
    assert!(json["asr_noise"].is_array());
}

/// On a simulation from the authors' own databases and utterances, the simulated
/// shopkeeper's actions are judged correct: their NOT SURE ("I'm not really sure about
/// that.") was judged *other* until the judge read "not … sure" (93 % of information turns).
#[test]
fn judges_the_simulated_truth_on_the_authors_resources() {
    let Some(original) = original() else { return };
    let scratch = scratch("authors-truth");
    let databases = Database::load_dir(&original.join("databases")).unwrap();
    let bank = learn::sim::UtteranceBank::load_dir(&original).unwrap().0;
    let config = SimConfig {
        interactions_per_database: 20,
        asr: learn::sim::AsrModel::PERFECT,
        ..SimConfig::default()
    };
    let (data, predictions) = truth_as_predictions(scratch.path(), databases, &bank, config);
    let json = judge_json(&data, &predictions);
    let (correct, judged, rate) = rate(&json, "proposed", "provides_information");
    assert!(judged > 100 && rate > 0.99, "{correct} of {judged} information turns");
}

#[test]
fn bad_input_is_a_one_line_error() {
    let scratch = scratch("bad");
    let dir = scratch.path();
    let (data, predictions) = ours(dir);
    let (data, predictions) = (data.to_str().unwrap(), predictions.to_str().unwrap());
    let stranger = dir.join("stranger.csv");
    let text = std::fs::read_to_string(predictions).unwrap();
    std::fs::write(&stranger, text.replacen("\n0,", "\n999,", 1)).unwrap();
    let broken = dir.join("broken.csv");
    std::fs::write(&broken, "interaction_id,turn\n1,2\n").unwrap();
    let cases: [(&[&str], &str); 6] = [
        (&["--data", "/no/such/place"], "no such file or folder"),
        (&["--data", predictions, "--format", "ours"], "not a data folder"),
        (&["--data", data], "needs --predictions"),
        (&["--data", data, "--format", "doering2021"], "not a file"),
        (
            &["--data", data, "--predictions", stranger.to_str().unwrap()],
            "interaction 999 is not in",
        ),
        (&["--data", data, "--predictions", broken.to_str().unwrap()], "broken.csv"),
    ];
    for (args, expect) in cases {
        let err = judge(args).unwrap_err();
        assert!(err.contains(expect), "{args:?}: {err}");
        assert!(!err.trim().contains('\n'), "{args:?}: not one line: {err}");
    }
}

#[test]
fn imports_our_predictions_as_a_study() {
    let scratch = scratch("import");
    let dir = scratch.path();
    let (data, predictions) = ours(dir);
    let url = format!("sqlite://{}?mode=rwc", dir.join("workbench.db").display());
    let import = |extra: &[&str]| {
        let mut argv = vec!["shopkeeper", "import", "--study", "first", "--database", &url];
        argv.extend(["--predictions", predictions.to_str().unwrap()]);
        argv.extend(extra);
        let Command::Import(args) = Cli::try_parse_from(argv).unwrap().command else {
            panic!("parsed as another subcommand")
        };
        server::cli::import::run(args).map_err(|e| format!("{e:#}"))
    };
    let err = import(&["--format", "ours"]).unwrap_err();
    assert!(err.contains("needs --data DIR"), "{err}");
    // The format is recognised from the header.
    import(&["--data", data.to_str().unwrap(), "--judge"]).unwrap();
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let (format, items, systems) = runtime.block_on(async {
        let pool = server::db::connect(&url).await.unwrap();
        let format: String =
            crate::on_db!(&pool, |p| sqlx::query_scalar("SELECT source_format FROM studies")
                .fetch_one(p)
                .await)
            .unwrap();
        let items: i64 = crate::on_db!(&pool, |p| sqlx::query_scalar("SELECT COUNT(*) FROM items")
            .fetch_one(p)
            .await)
        .unwrap();
        let systems: i64 = crate::on_db!(&pool, |p| sqlx::query_scalar(
            "SELECT COUNT(DISTINCT system) FROM outputs"
        )
        .fetch_one(p)
        .await)
        .unwrap();
        let judged: i64 = crate::on_db!(&pool, |p| sqlx::query_scalar(
            "SELECT COUNT(*) FROM outputs WHERE judge_label IS NOT NULL"
        )
        .fetch_one(p)
        .await)
        .unwrap();
        assert!(judged > 0, "the judge's verdicts are stored");
        (format, items, systems)
    });
    assert_eq!((format.as_str(), systems), ("ours", 2));
    assert!(items > 20, "{items}");
}
