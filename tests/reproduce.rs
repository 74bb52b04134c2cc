//! `shopkeeper reproduce` through the clap parser on a tiny dataset: the report files and their
//! JSON contract, the human-subset predictions the workbench imports, resuming, and one-line
//! errors for bad arguments. The orchestration's own test (resume after a cut-off fold, other
//! settings refused) is in `learn::reproduce`.

use std::path::Path;

use clap::Parser;
use learn::shop::Database;
use learn::sim::{Dataset, SimConfig, fixtures, simulate};
use serde_json::Value;
use server::cli::{Cli, Command};
use tempfile::TempDir;

/// A fresh scratch folder for one test, removed when dropped.
fn scratch(name: &str) -> TempDir {
    tempfile::Builder::new().prefix(&format!("shopkeeper-reproduce-{name}-")).tempdir().unwrap()
}

/// Four of the project's databases, four interactions each.
fn tiny(dir: &Path) {
    let databases: Vec<Database> = fixtures::databases().unwrap().into_iter().take(4).collect();
    let bank = fixtures::utterances().unwrap();
    let config = SimConfig { interactions_per_database: 4, ..SimConfig::default() };
    let interactions = simulate(&databases, &bank, &config, |_, _| {}).unwrap();
    Dataset::new(databases, interactions, config, "test", "test").write(dir).unwrap();
}

fn reproduce(args: &[&str]) -> Result<String, String> {
    let argv = ["shopkeeper", "reproduce"].iter().chain(args);
    let cli = Cli::try_parse_from(argv).map_err(|e| e.to_string())?;
    let Command::Reproduce(args) = cli.command else { panic!("parsed as another subcommand") };
    let mut out = Vec::new();
    server::cli::reproduce::write(&args, &mut out).map_err(|e| format!("{e:#}"))?;
    Ok(String::from_utf8(out).expect("utf-8 output"))
}

#[test]
fn reproduces_a_tiny_dataset_and_resumes() {
    let scratch = scratch("tiny");
    let dir = scratch.path();
    let (data, out) = (dir.join("data"), dir.join("out"));
    tiny(&data);
    let args = ["--data", data.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let run = |extra: &[&str]| reproduce(&[&args[..], extra].concat());
    let text = run(&["--folds", "1", "--epochs", "1"]).unwrap();
    assert!(text.contains("report.md") && text.contains("human subset"), "{text}");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    for part in ["all_turns", "human_subset"] {
        let rates = json[part]["rates"].as_array().unwrap();
        let systems: std::collections::BTreeSet<&str> =
            rates.iter().map(|r| r["system"].as_str().unwrap()).collect();
        assert_eq!(systems.len(), learn::nets::System::PAPER.len(), "{part}");
        for r in rates {
            assert!(r["judged"].as_u64().unwrap() > 0, "{part}: {r}");
        }
    }
    for key in ["error_costs", "per_fold", "spread", "has_information"] {
        assert!(json[key].is_array(), "report.json lacks {key}");
    }
    assert!(json["all_turns"]["asr_noise"].is_array());
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("human-evaluation subset") && md.contains("ASR noise"), "{md}");
    // The human subset is the first 3 interactions of the test database, in our format.
    let rows = learn::train::read_predictions(&out.join("human-subset-predictions.csv")).unwrap();
    assert!(rows.iter().all(|p| p.interaction_id < 3) && !rows.is_empty());

    // Resuming keeps the finished fold; --json prints the same report.
    let again: Value =
        serde_json::from_str(&run(&["--folds", "1", "--epochs", "1", "--json"]).unwrap()).unwrap();
    assert_eq!(again["all_turns"]["rates"], json["all_turns"]["rates"]);
    let err = run(&["--folds", "1", "--epochs", "2"]).unwrap_err();
    assert!(err.contains("other settings") && !err.contains('\n'), "{err}");
    // --report-only on folds that have no predictions yet names them and the folder (it said
    // "no folds requested").
    let err = run(&["--report-only", "--folds", "2,3"]).unwrap_err();
    let folder = out.display().to_string();
    assert!(err.contains(&folder) && err.contains("[2, 3]") && !err.contains('\n'), "{err}");
    // A fold another process holds is refused in one line, with nothing to resume.
    let held = learn::reproduce::lock::folds(&out, &[1]).unwrap();
    let err = run(&["--folds", "1", "--epochs", "1"]).unwrap_err();
    assert!(
        err.contains("fold-1: another `shopkeeper reproduce`") && !err.contains("resume"),
        "{err}"
    );
    drop(held);
}

#[test]
fn bad_arguments_are_one_line_errors() {
    let scratch = scratch("bad");
    let dir = scratch.path();
    let data = dir.join("data");
    tiny(&data);
    let out = dir.join("out");
    let base = ["--data", data.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let cases: [(&[&str], &str); 11] = [
        (&["--folds", "9", "--epochs", "1"], "fold 9 is outside 0–3"),
        (&["--epochs", "0"], "--epochs must be at least 1"),
        (&["--folds", "x"], "invalid value"),
        (&["--jobs", "0"], "invalid value '0' for '--jobs <N>'"),
        (&["--window", "0"], "unknown --window \"0\" (expected whole or 1 to 1000 turns)"),
        (&["--window", "ten"], "unknown --window \"ten\""),
        (&["--batch-size", "0"], "invalid value '0' for '--batch-size <N>'"),
        (&["--vocabularies", "test"], "unknown --vocabularies \"test\" (expected training or all)"),
        (&["--seed", "x"], "invalid value 'x' for '--seed <N>'"),
        (&["--words", "lemmas"], "unknown --words \"lemmas\" (expected stem or lemma)"),
        (&["--gru", "keras"], "unknown --gru \"keras\" (expected torch or tensorflow)"),
    ];
    for (extra, expect) in cases {
        let err = reproduce(&[&base[..], extra].concat()).unwrap_err();
        assert!(err.contains(expect), "{extra:?}: {err}");
    }
    // Nothing was trained or written for the refused runs.
    assert!(!out.join("folds").exists());
}

/// `--protocol authors` reads the last 10 turns in batches of 64 turns; `--window whole` and
/// `--batch-size` switch that departure back off on their own.
#[test]
fn the_authors_protocol_has_the_input_window() {
    let parse = |extra: &[&str]| {
        let argv = ["shopkeeper", "reproduce", "--data", "d", "--out", "o"].iter().chain(extra);
        let cli = Cli::try_parse_from(argv).unwrap();
        let Command::Reproduce(args) = cli.command else { panic!("parsed as another subcommand") };
        server::cli::reproduce::settings(&args).unwrap()
    };
    let authors = parse(&["--protocol", "authors"]);
    assert_eq!((authors.train.window, authors.train.batch_size), (Some(10), 64));
    assert_eq!(authors.protocol(), "authors");
    let whole = parse(&["--protocol", "authors", "--window", "whole", "--batch-size", "8"]);
    assert_eq!((whole.train.window, whole.train.batch_size), (None, 8));
    assert!(!whole.protocol().contains("window"), "{}", whole.protocol());
    let window = parse(&["--window", "10", "--batch-size", "64"]);
    assert_eq!(window.protocol(), "ours + window=10 (batches of 64 turns)");
    let training = parse(&["--protocol", "authors", "--vocabularies", "training"]);
    assert!(training.protocol().starts_with("ours + "), "{}", training.protocol());
    assert!(!training.protocol().contains("vocabularies"), "{}", training.protocol());
    assert_eq!(parse(&["--vocabularies", "all"]).protocol(), "ours + vocabularies=all");
    assert_eq!(authors.train.words, learn::text::WordForm::Lemma);
    let stems = parse(&["--protocol", "authors", "--words", "stem"]);
    assert!(!stems.protocol().contains("words"), "{}", stems.protocol());
    assert_eq!(parse(&["--words", "lemma"]).protocol(), "ours + words=lemma");
    assert_eq!(authors.train.gru, learn::nets::GruCell::TensorFlow);
    let torch = parse(&["--protocol", "authors", "--gru", "torch"]);
    assert!(!torch.protocol().contains("gru"), "{}", torch.protocol());
    assert_eq!(parse(&["--gru", "tensorflow"]).protocol(), "ours + gru=tensorflow");
    // Another seed is the same protocol retrained; it is recorded with the settings.
    let seeded = parse(&["--seed", "3"]);
    assert_eq!((seeded.train.seed, seeded.protocol()), (3, "ours".to_owned()));
    // `--quick` on the command line is the library's quick settings (the protocol applied
    // after them once took the authors' COREQA's rate back from 1e-3 to 1e-4 unseen).
    let quick = parse(&["--quick"]);
    assert_eq!(quick, learn::reproduce::Settings::quick());
    for system in learn::nets::System::ALL {
        let config = quick.train_config(system);
        let rate = if system == learn::nets::System::Coreqa { 1e-4 } else { 1e-3 };
        assert_eq!((config.epochs, config.learning_rate), (6, rate), "{system}");
    }
}

/// `shopkeeper bench` times the COREQA it is told to — the authors' network or the retrieve
/// extension (the default) — and refuses a system that is not a COREQA in one line.
#[test]
fn the_benchmark_names_its_coreqa() {
    let parse = |extra: &[&str]| {
        let argv = ["shopkeeper", "bench"].iter().chain(extra);
        Cli::try_parse_from(argv).map_err(|e| e.to_string())
    };
    let system = |extra: &[&str]| {
        let Command::Bench(args) = parse(extra).unwrap().command else {
            panic!("parsed as another subcommand")
        };
        args.coreqa_system
    };
    assert_eq!(system(&[]), learn::nets::System::CoreqaRetrieve);
    assert_eq!(system(&["--coreqa-system", "coreqa"]), learn::nets::System::Coreqa);
    let err = parse(&["--coreqa-system", "proposed"]).unwrap_err();
    assert!(err.contains("`proposed` is not a COREQA"), "{err}");
    assert_eq!(err.trim().lines().next().map(|l| l.contains("proposed")), Some(true), "{err}");
}

/// The COREQA benchmark times the system it is given — the authors' network trains an epoch
/// and decodes on a tiny dataset — and refuses one that is not a COREQA.
#[test]
fn the_coreqa_benchmark_times_either_coreqa() {
    use learn::nets::System;
    use learn::train::bench::coreqa_benchmark;
    let scratch = scratch("bench");
    tiny(scratch.path());
    let dataset = Dataset::load(scratch.path()).unwrap();
    let device = learn::nets::default_device();
    let report = coreqa_benchmark(&dataset, System::Coreqa, 0, 1, 3, 1, 1, &device).unwrap();
    assert_eq!((report.system, report.epochs, report.runs_at_once), (System::Coreqa, 1, 1));
    assert!(report.epoch_seconds > 0.0 && report.predicted_turns > 0, "{report:?}");
    let err = coreqa_benchmark(&dataset, System::Proposed, 0, 1, 3, 1, 1, &device).unwrap_err();
    assert!(err.to_string().contains("proposed is not a COREQA"), "{err}");
}
