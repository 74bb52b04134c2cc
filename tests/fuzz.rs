//! Property-based fuzzing (proptest, on stable Rust; `cargo fuzz` needs nightly, which this
//! project's machines do not have) of every reader of outside input: the authors'
//! predictions-458 CSV, our predictions CSV, the evaluation-set JSON (with its validation),
//! the labels CSV of `shopkeeper stats`, and the matcher over arbitrary utterances. Each must
//! answer any input with a value or a one-line error naming where — never a panic.
//!
//! CI runs `FUZZ_CASES` cases (default 64) per target; a longer session is
//! `FUZZ_CASES=20000 cargo test -p shopkeeper-tests fuzz -- --nocapture` (README, Development).
//! Inputs are mutations of real files (a line dropped, a field changed, bytes spliced in) as
//! well as arbitrary text, so the readers get past their headers.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

fn cases() -> u32 {
    std::env::var("FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)
}

/// Real text mutated: a byte range replaced by arbitrary bytes, a line removed or doubled.
fn mutated(seed: String) -> impl Strategy<Value = String> {
    let len = seed.len().max(1);
    let seed_a = seed.clone();
    let splice = (0..len, 0..64_usize, proptest::collection::vec(any::<u8>(), 0..32)).prop_map(
        move |(at, cut, bytes)| {
            let mut b = seed_a.clone().into_bytes();
            let at = at.min(b.len());
            let end = (at + cut).min(b.len());
            b.splice(at..end, bytes);
            String::from_utf8_lossy(&b).into_owned()
        },
    );
    let seed_b = seed.clone();
    let lines = (0..seed.lines().count().max(1), any::<bool>()).prop_map(move |(k, double)| {
        let mut lines: Vec<&str> = seed_b.lines().collect();
        if k < lines.len() {
            if double {
                let line = lines[k];
                lines.insert(k, line);
            } else {
                lines.remove(k);
            }
        }
        lines.join("\n")
    });
    prop_oneof![splice, lines, ".{0,400}"]
}

fn run(name: &str, strategy: impl Strategy<Value = String>, check: impl Fn(&str)) {
    let mut runner =
        TestRunner::new(Config { cases: cases(), failure_persistence: None, ..Config::default() });
    runner
        .run(&strategy, |text| {
            check(&text);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
}

#[track_caller]
fn one_line(what: &str, error: &dyn std::fmt::Display) {
    let text = error.to_string();
    assert!(!text.is_empty() && !text.contains('\n'), "{what}: not one line: {text:?}");
}

#[test]
fn the_authors_predictions_reader_never_panics() {
    let Some(dir) = crate::original() else { return };
    let real = std::fs::read_to_string(dir.join("predictions-458.csv")).unwrap();
    // The header and the first 20 rows: enough to reach every column's parser.
    let seed: String = real.lines().take(21).collect::<Vec<_>>().join("\n");
    let databases = dir.join("databases");
    run("predictions-458", mutated(seed), |text| {
        if let Err(e) = learn::evalset::doering2021::parse(text, Path::new("p.csv"), &databases) {
            one_line("predictions-458", &e);
        }
    });
}

#[test]
fn the_evaluation_set_json_reader_never_panics() {
    let seed = std::fs::read_to_string(crate::root().join("fixtures/studies/e2e.json")).unwrap();
    run("study json", mutated(seed), |text| {
        match serde_json::from_str::<learn::evalset::EvalSet>(text) {
            Ok(set) => {
                if let Err(e) = set.validate() {
                    one_line("study json", &e);
                }
            }
            Err(e) => one_line("study json", &e),
        }
    });
}

#[test]
fn the_labels_reader_never_panics() {
    let seed = "item_id,interaction_id,turn,database_id,fold,subset,system,display_position,\
                evaluator,label,error_category,comment,created_at,updated_at,duration_ms\n\
                1,db-0-t1,2,db-0,0,provides_information,proposed,1,eva,correct,,'=x,a,b,10\n\
                1,db-0-t1,2,db-0,0,provides_information,baseline,2,eva,incorrect,wrong_attribute,,a,b,9\n\
                2,db-0-t1,3,db-0,0,other,proposed,3,sam,cannot_judge,,\"a, b\",a,b,1\n"
        .to_owned();
    run("labels csv", mutated(seed), |text| {
        if let Err(e) = learn::stats::LabelSet::from_csv_str(text, Path::new("labels.csv")) {
            one_line("labels csv", &e);
        }
    });
}

#[test]
fn our_predictions_reader_never_panics() {
    let folder = tempfile::tempdir().unwrap();
    let path = folder.path().join("predictions.csv");
    let header = learn::train::predict::COLUMNS.join(",");
    let seed = format!("{header}\n{}\n", vec!["1"; learn::train::predict::COLUMNS.len()].join(","));
    run("our predictions csv", mutated(seed), |text| {
        std::fs::write(&path, text).unwrap();
        if let Err(e) = learn::train::read_predictions(&path) {
            one_line("our predictions csv", &e);
        }
    });
}

#[test]
fn the_matcher_never_panics() {
    let root = crate::root().join("fixtures/databases");
    let database = learn::shop::Database::load(&root.join("database-00.csv")).unwrap();
    let matcher = learn::matching::Matcher::new(&database);
    let seed = "the price is $ 1,200 and it has 24 megapixels , iso 100 to 25600 .".to_owned();
    run("matcher", mutated(seed), |text| {
        let matched = matcher.match_utterance(text);
        assert!(matched.with_symbols.len() <= matched.tokens.len(), "{text:?}");
    });
}
