//! `shopkeeper simulate` end to end (issue 3, paper §3): the invariants of one
//! whole default run (nothing introduced or asked twice, only the transitions of
//! §3.1.2–3.1.3, information that names the right cell, ASR rates and turn counts
//! like the paper's), determinism, one clear error for bad input, and the
//! authors' databases and resources in `../shared/original` (skipped when absent).

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use clap::Parser;
use learn::shop::{Attribute, Cell, Database};
use learn::sim::{
    AsrKind, CustomerAction as C, Dataset, Interaction, Location, ShopkeeperAction as S, SimConfig,
    SpatialFormation, StateTarget, fixtures, simulate,
};
use serde_json::Value;
use server::cli::{Cli, Command};
use tempfile::TempDir;

use crate::root;

/// A fresh, empty folder for one test, removed when dropped.
fn scratch(name: &str) -> TempDir {
    let prefix = format!("shopkeeper-simulate-{name}-");
    tempfile::Builder::new().prefix(&prefix).tempdir().expect("scratch folder")
}

/// Runs `shopkeeper simulate ARGS…` and returns its output, or the error as `{err:#}` prints it.
fn shopkeeper_simulate(args: &[&str]) -> Result<String, String> {
    let argv = ["shopkeeper", "simulate"].iter().chain(args);
    let cli = Cli::try_parse_from(argv).map_err(|e| e.to_string())?;
    let Command::Simulate(args) = cli.command else { panic!("parsed as another subcommand") };
    let mut out = Vec::new();
    server::cli::simulate::write(&args, &mut out).map_err(|e| format!("{e:#}"))?;
    Ok(String::from_utf8(out).expect("utf-8 output"))
}

/// The default run (`--json`, seed 0, 200 per database), made once for all tests.
fn default_run() -> &'static (Value, Dataset) {
    static RUN: OnceLock<(Value, Dataset)> = OnceLock::new();
    RUN.get_or_init(|| {
        let scratch = scratch("default");
        let out = scratch.path().join("sim");
        let printed = shopkeeper_simulate(&["--out", out.to_str().unwrap(), "--json"]).unwrap();
        let json = serde_json::from_str(&printed).expect("one JSON object");
        let dataset = Dataset::load(&out).expect("the output folder reads back");
        (json, dataset)
    })
}

use crate::original;

#[test]
fn default_run_has_the_papers_figures() {
    let (json, dataset) = default_run();
    for key in [
        "databases",
        "cameras",
        "interactions",
        "turns",
        "turns_mean",
        "turns_sd",
        "asr_correct",
        "asr_minor",
        "asr_nonsense",
    ] {
        assert!(json.get(key).is_some(), "--json lacks {key}: {json}");
    }
    assert_eq!((json["databases"].as_u64(), json["cameras"].as_u64()), (Some(11), Some(33)));
    assert_eq!(json["interactions"], 2200);
    let f = |key: &str| json[key].as_f64().unwrap();
    assert!((f("turns_mean") - 16.4).abs() <= 1.5, "mean turns {}", f("turns_mean"));
    assert!((f("turns_sd") - 7.9).abs() <= 2.0, "sd of turns {}", f("turns_sd"));
    for (key, paper) in [("asr_correct", 0.53), ("asr_minor", 0.30), ("asr_nonsense", 0.17)] {
        assert!((f(key) - paper).abs() <= 0.03, "{key} = {} (paper {paper})", f(key));
    }
    let turns: usize = dataset.interactions.iter().map(|i| i.turns.len()).sum();
    assert_eq!(json["turns"].as_u64(), Some(turns as u64));
    assert_eq!(dataset.manifest.summary.workers, 24);
    // The ASR flag is recorded per turn and is what the rates count.
    let flagged =
        dataset.interactions.iter().flat_map(|i| &i.turns).filter(|t| t.customer.asr.is_some());
    let nonsense = flagged.clone().filter(|t| t.customer.asr == Some(AsrKind::Nonsense)).count();
    assert!((nonsense as f64 / flagged.count() as f64 - f("asr_nonsense")).abs() < 1e-9);
}

/// Cells of a camera that came up in an interaction so far.
#[derive(Default)]
struct Discussed(HashSet<Cell>);

impl Discussed {
    fn has(&self, camera: usize, attribute: Attribute) -> bool {
        self.0.contains(&Cell { camera, attribute })
    }
}

#[test]
fn nothing_is_introduced_or_asked_twice() {
    let (_, dataset) = default_run();
    for interaction in &dataset.interactions {
        let mut seen = Discussed::default();
        for turn in &interaction.turns {
            let (c, s) = (&turn.customer, &turn.shopkeeper);
            let here = c.location.as_camera();
            if c.action == C::QuestionAboutFeature {
                let (camera, asked) = (here.unwrap(), c.attributes[0]);
                assert!(
                    !seen.has(camera, asked),
                    "asked twice: {asked} in interaction {}",
                    interaction.id
                );
                seen.0.insert(Cell { camera, attribute: asked });
            }
            match s.action {
                S::IntroducesCamera => assert!(
                    !seen.has(here.unwrap(), Attribute::CameraName),
                    "camera reintroduced in interaction {}",
                    interaction.id
                ),
                S::IntroducesFeature => {
                    for &a in &s.attributes {
                        assert!(
                            !seen.has(here.unwrap(), a),
                            "{a} reintroduced in interaction {}",
                            interaction.id
                        );
                    }
                }
                S::AnswersQuestionAboutFeature | S::NotSure => {
                    assert_eq!(s.attributes[..1], c.attributes[..])
                }
                _ => {}
            }
            if let Some(camera) = here {
                for &attribute in &s.attributes {
                    seen.0.insert(Cell { camera, attribute });
                }
            }
            seen.0.extend(s.mentions.iter().map(|m| m.cell));
        }
    }
}

/// The customer actions that may follow a turn (§3.1.2, Table 1), written out
/// independently of the simulator's own table.
fn customer_may_follow(customer: C, shopkeeper: S, next: C) -> bool {
    match (customer, shopkeeper) {
        (C::Enters, S::None) => next == C::WalksToCamera,
        (C::WalksToCamera, S::None) => next == C::ExaminesCamera,
        (C::ExaminesCamera, S::None) => matches!(next, C::Greets | C::WalksToCamera),
        (C::ExaminesCamera | C::Greets, S::Greets) => {
            matches!(next, C::LookingForACamera | C::QuestionAboutFeature | C::SilentOrBackchannel)
        }
        (_, S::LetMeKnowIfYouNeedHelp) => matches!(next, C::WalksToCamera | C::Leaves),
        (
            _,
            S::IntroducesCamera
            | S::AnswersQuestionAboutFeature
            | S::IntroducesFeature
            | S::NotSure,
        ) => {
            matches!(next, C::QuestionAboutFeature | C::SilentOrBackchannel | C::ThankYou)
        }
        _ => false,
    }
}

fn shopkeeper_may_answer(customer: C, response: S) -> bool {
    match customer {
        C::Enters | C::WalksToCamera => response == S::None,
        C::ExaminesCamera => matches!(response, S::None | S::Greets),
        C::Greets => response == S::Greets,
        C::QuestionAboutFeature => matches!(response, S::AnswersQuestionAboutFeature | S::NotSure),
        C::LookingForACamera | C::SilentOrBackchannel => {
            matches!(
                response,
                S::IntroducesCamera | S::IntroducesFeature | S::LetMeKnowIfYouNeedHelp
            )
        }
        C::ThankYou => response == S::LetMeKnowIfYouNeedHelp,
        C::Leaves => response == S::ReturnsToCounter,
    }
}

#[test]
fn only_valid_transitions_places_and_formations_occur() {
    let (_, dataset) = default_run();
    for interaction in &dataset.interactions {
        let id = interaction.id;
        let turns = &interaction.turns;
        assert_eq!(turns[0].customer.action, C::Enters, "interaction {id}");
        assert_eq!(turns.last().unwrap().customer.action, C::Leaves, "interaction {id}");
        let mut state = (SpatialFormation::Waiting, StateTarget::None);
        let mut customer_at = Location::Door;
        for (k, turn) in turns.iter().enumerate() {
            let (c, s) = (&turn.customer, &turn.shopkeeper);
            assert_eq!(turn.index, k);
            if k > 0 {
                let before = &turns[k - 1];
                assert!(
                    customer_may_follow(before.customer.action, before.shopkeeper.action, c.action),
                    "interaction {id} turn {k}: {} after {} / {}",
                    c.action,
                    before.customer.action,
                    before.shopkeeper.action
                );
            }
            assert!(
                shopkeeper_may_answer(c.action, s.action),
                "interaction {id} turn {k}: {} to {}",
                s.action,
                c.action
            );
            // The customer moves only by entering, walking and leaving.
            match c.action {
                C::Enters | C::Leaves => assert_eq!(c.location, Location::Door),
                C::WalksToCamera => {
                    assert!(c.location.as_camera().is_some() && c.location != customer_at)
                }
                _ => assert_eq!(c.location, customer_at, "interaction {id} turn {k}"),
            }
            customer_at = c.location;
            // The formation persists until the shopkeeper changes it.
            assert_eq!((c.formation, c.target), state, "interaction {id} turn {k}");
            let camera = c.location.as_camera();
            let expected = match s.action {
                S::None => (s.location, state.0, state.1),
                S::Greets => (c.location, SpatialFormation::FaceToFace, StateTarget::None),
                S::LetMeKnowIfYouNeedHelp | S::ReturnsToCounter => {
                    (Location::ServiceCounter, SpatialFormation::Waiting, StateTarget::None)
                }
                _ => (
                    c.location,
                    SpatialFormation::PresentObject,
                    StateTarget::camera(camera.unwrap()).unwrap(),
                ),
            };
            assert_eq!(
                (s.location, s.formation, s.target),
                expected,
                "interaction {id} turn {k}: {}",
                s.action
            );
            if s.action == S::None {
                assert_eq!(
                    (s.location, s.formation),
                    (Location::ServiceCounter, SpatialFormation::Waiting)
                );
            }
            state = (s.formation, s.target);
        }
    }
}

/// Numbers as written ("1/2.3", "24.1", "18").
fn numbers(text: &str) -> Vec<&str> {
    text.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '/'))
        .map(|t| t.trim_matches(|c| c == '.' || c == '/'))
        .filter(|t| t.starts_with(|c: char| c.is_ascii_digit()))
        .collect()
}

/// Whether a mention renders a value: every number outside the "(e.g. …)"
/// examples appears in it, or, for values without numbers, at least half of
/// the value's content words.
fn names_value(value: &str, span: &str) -> bool {
    let outside = value.split(" (e.g.").next().unwrap_or(value);
    let wanted = numbers(outside);
    if !wanted.is_empty() {
        let found = numbers(span);
        return wanted.iter().all(|n| found.contains(n));
    }
    let stop = ["or", "and", "with", "the", "a", "an", "of", "to", "up", "in"];
    let lower = outside.to_lowercase();
    let words: Vec<&str> = lower
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty() && !stop.contains(w))
        .collect();
    let span = span.to_lowercase();
    let hits = words.iter().filter(|w| span.contains(*w)).count();
    !words.is_empty() && 2 * hits >= words.len()
}

#[test]
fn names_value_accepts_loose_mentions_and_rejects_other_values() {
    let modes = "9 scene modes (e.g. portrait, food, and sports)";
    assert!(names_value(modes, "9 scene modes including portrait, food, and sports"));
    assert!(names_value(modes, "9 scene modes"));
    assert!(!names_value(modes, "12 scene modes"));
    assert!(names_value("$350", "350 dollars"));
    assert!(!names_value("$350", "$355"));
    assert!(names_value("black or silver", "silver and black"));
    assert!(!names_value("black or silver", "red"));
    assert!(names_value("100 to 6400 ISO", "ISO 100-6400"));
    assert!(!names_value("100 to 6400 ISO", "ISO 100 to 3200"));
}

fn check_information(dataset: &Dataset, interaction: &Interaction) {
    let db = dataset.database(&interaction.database).expect("its database is in the output");
    for turn in &interaction.turns {
        let (c, s) = (&turn.customer, &turn.shopkeeper);
        let camera = c.location.as_camera();
        if c.action == C::QuestionAboutFeature {
            let asked = Cell { camera: camera.unwrap(), attribute: c.attributes[0] };
            assert_eq!(c.has_information, Some(db.has(asked)));
            let expected = if db.has(asked) { S::AnswersQuestionAboutFeature } else { S::NotSure };
            assert_eq!(s.action, expected, "interaction {} turn {}", interaction.id, turn.index);
        }
        for m in &s.mentions {
            let value = db.value(m.cell).expect("a mention copies a non-empty cell");
            let span = &s.utterance[m.start..m.end];
            assert_eq!(Some(m.cell.camera), camera, "a mention of another camera: {span:?}");
            assert!(
                names_value(value, span),
                "{span:?} does not name {value:?} in {:?}",
                s.utterance
            );
        }
        let mentioned = |a: Attribute| s.mentions.iter().any(|m| m.cell.attribute == a);
        match s.action {
            action if action.provides_information() => {
                assert_eq!(s.has_information, Some(true));
                assert_eq!(s.camera, camera);
                let topic = s.attributes[0];
                assert!(
                    mentioned(topic),
                    "{action} about {topic} never names it: {:?}",
                    s.utterance
                );
                if action == S::IntroducesCamera {
                    assert_eq!(topic, Attribute::CameraName);
                }
            }
            S::NotSure => {
                assert_eq!(s.has_information, Some(false));
                assert!(
                    !mentioned(s.attributes[0]),
                    "NOT SURE copies its own topic: {:?}",
                    s.utterance
                );
            }
            _ => assert!(s.mentions.is_empty() && s.has_information.is_none()),
        }
    }
}

#[test]
fn every_information_utterance_names_the_right_cell() {
    let (_, dataset) = default_run();
    let mut informing = 0;
    for interaction in &dataset.interactions {
        check_information(dataset, interaction);
        informing +=
            interaction.turns.iter().filter(|t| t.shopkeeper.action.provides_information()).count();
    }
    assert!(informing > 10_000, "{informing} information turns");
}

/// Every file under a folder, by relative path, with its bytes.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push((
                    path.strip_prefix(dir).unwrap().to_owned(),
                    std::fs::read(&path).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn the_same_seed_gives_the_same_bytes_and_another_seed_other_data() {
    let scratch = scratch("seeds");
    let root_dir = scratch.path();
    let run = |name: &str, seed: &str| {
        let out = root_dir.join(name);
        shopkeeper_simulate(&[
            "--out",
            out.to_str().unwrap(),
            "--seed",
            seed,
            "--interactions-per-db",
            "10",
        ])
        .unwrap();
        out
    };
    let (a, b, c) = (run("a", "5"), run("b", "5"), run("c", "6"));
    assert_eq!(files(&a), files(&b));
    let interactions = |dir: &Path| std::fs::read(dir.join("interactions.csv")).unwrap();
    assert_ne!(interactions(&a), interactions(&c));
    // What was written is what the library simulates.
    let databases = fixtures::databases().unwrap();
    let bank = fixtures::utterances().unwrap();
    let config = SimConfig { seed: 5, interactions_per_database: 10, ..SimConfig::default() };
    let expected = simulate(&databases, &bank, &config, |_, _| {}).unwrap();
    assert_eq!(Dataset::load(&a).unwrap().interactions, expected);
    // The fixture files on disk are the built-in ones.
    let dbs = root().join("fixtures/databases");
    let utterances = root().join("fixtures/utterances");
    let d = root_dir.join("d");
    let argv = ["--out", d.to_str().unwrap(), "--seed", "5", "--interactions-per-db", "10"];
    let from_disk = [
        argv.as_slice(),
        &["--databases", dbs.to_str().unwrap(), "--utterances", utterances.to_str().unwrap()],
    ]
    .concat();
    shopkeeper_simulate(&from_disk).unwrap();
    assert_eq!(interactions(&a), interactions(&d));
}

/// Copies our fixtures into a scratch folder so a test can spoil one file.
fn inputs(name: &str) -> (TempDir, PathBuf, PathBuf) {
    let dir = scratch(name);
    let (dbs, utterances) = (dir.path().join("dbs"), dir.path().join("utterances"));
    for (from, to) in [
        (root().join("fixtures/databases"), &dbs),
        (root().join("fixtures/utterances"), &utterances),
    ] {
        std::fs::create_dir_all(to).unwrap();
        for entry in std::fs::read_dir(from).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "csv") {
                std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
            }
        }
    }
    (dir, dbs, utterances)
}

#[track_caller]
fn check_bad_input(name: &str, spoil: impl Fn(&Path, &Path), expect: &str) {
    let (scratch, dbs, utterances) = inputs(name);
    let dir = scratch.path();
    spoil(&dbs, &utterances);
    let out = dir.join("out");
    let argv = [
        "--out",
        out.to_str().unwrap(),
        "--databases",
        dbs.to_str().unwrap(),
        "--utterances",
        utterances.to_str().unwrap(),
        "--interactions-per-db",
        "2",
    ];
    let err = shopkeeper_simulate(&argv).unwrap_err();
    assert!(err.contains(expect), "expected {expect:?} in {err:?}");
    assert_eq!(err.lines().count(), 1, "one line: {err:?}");
    let mut left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["dbs", "utterances"], "no output or partial folder is left");
}

fn edit(path: &Path, f: impl Fn(&str) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    std::fs::write(path, f(&text)).unwrap();
}

#[test]
fn bad_input_is_one_clear_error_and_leaves_no_folder() {
    let line = |text: &str, k: usize, new: &str| {
        let mut lines: Vec<&str> = text.lines().collect();
        lines[k - 1] = new;
        lines.join("\n") + "\n"
    };
    check_bad_input(
        "shape",
        |dbs, _| edit(&dbs.join("database-03.csv"), |t| line(t, 3, "CAMERA_2,Nikon,too,few")),
        "database-03.csv:3: expected 15 fields, found 4",
    );
    check_bad_input(
        "malformed",
        |dbs, _| edit(&dbs.join("database-00.csv"), |t| line(t, 1, "camera_ID;camera_name;price")),
        "database-00.csv:1: unknown attribute column \"camera_ID;camera_name;price\"",
    );
    check_bad_input(
        "column",
        |dbs, _| {
            edit(&dbs.join("database-07.csv"), |t| t.replacen("long_exposure", "shutter_speed", 1))
        },
        "database-07.csv:1: unknown attribute column \"shutter_speed\"",
    );
    check_bad_input(
        "topic",
        |_, u| edit(&u.join("customer_utterances.csv"), |t| t.replacen(",price,", ",cost,", 1)),
        "customer_utterances.csv:",
    );
    check_bad_input(
        "slot",
        |_, u| {
            edit(&u.join("shopkeeper_utterances.csv"), |t| t.replacen("{price}", "{pricetag}", 1))
        },
        "unknown attribute \"pricetag\"",
    );
    check_bad_input(
        "empty",
        |_, u| std::fs::write(u.join("customer_utterances.csv"), "").unwrap(),
        "customer_utterances.csv:1: expected the header ACTION,TOPIC,UTTERANCE",
    );
    check_bad_input(
        "header-only",
        |_, u| {
            std::fs::write(u.join("shopkeeper_utterances.csv"), "WORKER,ACTION,TOPIC,UTTERANCE\n")
                .unwrap()
        },
        "shopkeeper_utterances.csv:2: no utterances after the header",
    );
    let err = shopkeeper_simulate(&["--out", "x", "--interactions-per-db", "0"]).unwrap_err();
    assert!(err.contains("at least one interaction"), "{err}");
    assert!(!Path::new("x").exists());
}

#[test]
fn reads_all_of_the_authors_databases() {
    let Some(original) = original() else { return };
    let databases = Database::load_dir(&original.join("databases")).unwrap();
    assert_eq!(databases.len(), 11);
    for (k, db) in databases.iter().enumerate() {
        assert_eq!(db.id, format!("handmade_database_0-{k:02}"));
        assert_eq!(db.rows.len(), 3);
        assert_eq!(db.camera_id(0), "CAMERA_1");
    }
    let scratch = scratch("their-databases");
    let out = scratch.path().join("sim");
    let dbs = original.join("databases");
    let printed = shopkeeper_simulate(&[
        "--out",
        out.to_str().unwrap(),
        "--databases",
        dbs.to_str().unwrap(),
        "--interactions-per-db",
        "20",
        "--json",
    ])
    .unwrap();
    let json: Value = serde_json::from_str(&printed).unwrap();
    assert_eq!(json["interactions"], 220);
    let dataset = Dataset::load(&out).unwrap();
    for interaction in &dataset.interactions {
        check_information(&dataset, interaction);
    }
}

#[test]
fn the_authors_resources_can_voice_the_simulation() {
    let Some(original) = original() else { return };
    let scratch = scratch("their-utterances");
    let out = scratch.path().join("sim");
    let dbs = original.join("databases");
    let argv = [
        "--out",
        out.to_str().unwrap(),
        "--databases",
        dbs.to_str().unwrap(),
        "--utterances",
        original.to_str().unwrap(),
        "--asr",
        "off",
        "--interactions-per-db",
        "20",
    ];
    let table = shopkeeper_simulate(&argv).unwrap();
    assert!(table.contains("turns per interaction"), "{table}");
    let dataset = Dataset::load(&out).unwrap();
    let steps = || dataset.interactions.iter().flat_map(|i| &i.turns);
    let workers: HashSet<&str> = steps().filter_map(|t| t.shopkeeper.worker.as_deref()).collect();
    assert_eq!(workers, HashSet::from(["doering2021"]));
    assert!(steps().all(|t| t.customer.asr.is_none_or(|k| k == AsrKind::Correct)));
    for interaction in &dataset.interactions {
        check_information(&dataset, interaction);
    }
}
