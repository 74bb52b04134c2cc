//! The tokeniser and the string search (issue 5, paper §4.2.3) against their
//! references: NLTK 3.4.5 and fuzzysearch 0.8.1 outputs stored in
//! `fixtures/matching` (made by its `make_fixtures.py`), the authors' own
//! results in `../shared/original` (skipped when absent), and
//! `shopkeeper match` end to end.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use learn::matching::{FuzzyMatch, Matcher, find_near_matches, value_tokens};
use learn::shop::{Attribute, Database};
use learn::text::{bag_tokens, match_tokens};
use serde_json::Value;

use crate::root;

fn fixture(name: &str) -> PathBuf {
    root().join("fixtures/matching").join(name)
}

fn jsonl(name: &str) -> Vec<Value> {
    let text = std::fs::read_to_string(fixture(name)).expect("fixture");
    text.lines().map(|l| serde_json::from_str(l).expect("json line")).collect()
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array().expect("array").iter().map(|t| t.as_str().expect("string").to_owned()).collect()
}

fn spans(v: &Value) -> Vec<FuzzyMatch> {
    let n = |x: &Value| x.as_u64().expect("number") as usize;
    let spans = v.as_array().expect("array");
    spans.iter().map(|m| FuzzyMatch { start: n(&m[0]), end: n(&m[1]), dist: n(&m[2]) }).collect()
}

use crate::original;

#[test]
fn tokeniser_matches_nltk_on_the_fixtures() {
    let cases = jsonl("tokenize.jsonl");
    assert!(cases.len() > 500);
    for case in &cases {
        let text = case["text"].as_str().unwrap();
        assert_eq!(match_tokens(text), strings(&case["match"]), "match tokens of {text:?}");
        assert_eq!(bag_tokens(text), strings(&case["bag"]), "bag tokens of {text:?}");
    }
}

#[test]
fn search_matches_fuzzysearch_on_the_fixtures() {
    let cases = jsonl("fuzzysearch.jsonl");
    assert!(cases.len() > 1000);
    let (mut ties, mut crashes) = (0, 0);
    for case in &cases {
        let pattern = strings(&case["pattern"]);
        let text = strings(&case["text"]);
        let k = case["k"].as_u64().unwrap() as usize;
        let found = find_near_matches(&pattern, &text, k);
        assert_eq!(found, spans(&case["matches"]), "{pattern:?} in {text:?}, k = {k}");
        // A tie is resolved by search order, one of fuzzysearch's own answers.
        for tie in case["ties"].as_array().unwrap() {
            let at = tie[0].as_u64().unwrap() as usize;
            assert!(spans(&tie[1]).contains(&found[at]));
            ties += 1;
        }
        crashes += usize::from(case.get("error").is_some());
    }
    assert!(ties > 50 && crashes >= 1, "the fixture covers ties and fuzzysearch's crash");
}

/// Every text field of the authors' CSV files (utterances, templates, predictions, database
/// cells), tokenised the three ways the project does — as given, for the string search, for
/// the bag of words — gives the same tokens with the Treebank rules' byte skip as with every
/// rule searched (issue 24: the skip is what makes matching ≤ 10 µs an utterance).
#[test]
fn tokeniser_skip_changes_no_token_of_the_authors_texts() {
    use learn::text::{normalize_for_matching, words, words_every_rule};
    let Some(original) = original() else { return };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&original)
        .expect("original folder")
        .chain(std::fs::read_dir(original.join("databases")).expect("databases folder"))
        .map(|entry| entry.expect("entry").path())
        .filter(|path| path.extension().is_some_and(|e| e == "csv"))
        .collect();
    files.sort();
    let (mut texts, mut fields) = (std::collections::BTreeSet::new(), 0);
    for file in &files {
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .from_path(file)
            .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        for record in reader.byte_records() {
            let record = record.unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            for field in &record {
                let text = String::from_utf8_lossy(field);
                if text.chars().any(char::is_alphabetic) {
                    fields += 1;
                    texts.insert(text.into_owned());
                }
            }
        }
    }
    // Every utterance, template and database cell (the 24,709 + 2,026 + 1,628 utterances
    // alone are 28,363 fields), 23,132 distinct texts.
    assert!(fields > 28_363 && texts.len() > 23_000, "{fields} fields, {} texts", texts.len());
    for text in &texts {
        let bag: String = text.chars().filter(|c| !c.is_ascii_punctuation()).collect();
        let search = normalize_for_matching(text);
        for form in [text.as_str(), &search, &bag] {
            assert_eq!(words(form), words_every_rule(form), "{form:?}");
        }
    }
    println!(
        "{} distinct texts ({fields} fields) of {} files tokenised alike",
        texts.len(),
        files.len()
    );
}

/// One test turn of `predictions-458.csv`.
struct Turn {
    row: usize,
    database: String,
    tokens: Vec<String>,
    indices: Vec<(usize, usize)>,
    with_symbols: String,
}

fn turns(original: &Path) -> (Vec<Turn>, HashMap<String, Database>) {
    let databases = Database::load_dir(&original.join("databases")).expect("databases");
    let databases: HashMap<String, Database> = databases
        .into_iter()
        .map(|db| (db.id.rsplit('-').next().unwrap_or("").to_owned(), db))
        .collect();
    let mut reader = csv::Reader::from_path(original.join("predictions-458.csv")).expect("csv");
    let header = reader.headers().expect("header").clone();
    let column = |name: &str| header.iter().position(|h| h == name).expect(name);
    let (db, tokens, indices, symbols) = (
        column("DATABASE_ID"),
        column("SHOPKEEPER_SPEECH_STRING_SEARCH_TOKENS"),
        column("SYMBOL_CANDIDATE_DATABASE_INDICES"),
        column("SHOPKEEPER_SPEECH_WITH_SYMBOLS"),
    );
    let mut out = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let record = record.expect("record");
        let turn = Turn {
            row,
            database: record[db].to_owned(),
            tokens: python_strings(&record[tokens]),
            indices: python_pairs(&record[indices]),
            with_symbols: record[symbols].to_owned(),
        };
        if !turn.tokens.is_empty() {
            out.push(turn);
        }
    }
    (out, databases)
}

#[test]
fn search_matches_fuzzysearch_on_the_authors_turns() {
    let Some(original) = original() else { return };
    let (turns, databases) = turns(&original);
    let mut expected: HashMap<(usize, usize, usize), Vec<FuzzyMatch>> = HashMap::new();
    for case in jsonl("fuzzysearch-458.jsonl") {
        let n = |k: &str| case[k].as_u64().unwrap() as usize;
        expected.insert((n("row"), n("camera"), n("attribute")), spans(&case["matches"]));
    }
    let mut pairs = 0;
    for turn in &turns {
        let db = &databases[&turn.database];
        for (camera, row) in db.rows.iter().enumerate() {
            for attribute in Attribute::ALL.into_iter().skip(1) {
                let value =
                    value_tokens(attribute, row[attribute.index()].as_deref().unwrap_or(""));
                if value.is_empty() || value.len() > turn.tokens.len() {
                    continue;
                }
                let k = learn::matching::max_distance(value.len());
                let found = find_near_matches(&value, &turn.tokens, k);
                let key = (turn.row, camera, attribute.index());
                let want = expected.remove(&key).unwrap_or_default();
                assert_eq!(found, want, "row {} {value:?}", turn.row);
                pairs += 1;
            }
        }
    }
    assert!(expected.is_empty(), "fixture pairs never searched: {:?}", expected.keys());
    assert!(pairs > 10_000, "{pairs} pairs");
}

#[test]
fn reproduces_the_authors_symbols_on_their_306_turns() {
    let Some(original) = original() else { return };
    let (turns, databases) = turns(&original);
    assert_eq!(turns.len(), 306);
    let mut with_matches = 0;
    for turn in &turns {
        let matcher = Matcher::new(&databases[&turn.database]);
        // The authors' tokens, and the same tokens joined by spaces and
        // tokenised again, as `shopkeeper match` would read them.
        let again = match_tokens(&turn.tokens.join(" "));
        assert_eq!(again, turn.tokens, "row {}", turn.row);
        let mentions = matcher.find(&turn.tokens);
        let indices: Vec<(usize, usize)> =
            mentions.iter().rev().map(|m| (m.cell.camera, m.cell.attribute.index())).collect();
        assert_eq!(indices, turn.indices, "row {}: {:?}", turn.row, turn.tokens);
        if !mentions.is_empty() {
            with_matches += 1;
            let symbols = learn::matching::replace_with_symbols(&turn.tokens, &mentions).join(" ");
            assert_eq!(symbols, turn.with_symbols, "row {}", turn.row);
        }
    }
    assert!(with_matches > 100, "{with_matches} turns with mentions");
}

#[test]
fn tokeniser_reproduces_the_authors_search_tokens() {
    let Some(original) = original() else { return };
    let (turns, _) = turns(&original);
    // The raw utterances, with punctuation, are in the clustering files; find
    // each turn's by its letters and digits (a few differ only in punctuation).
    let key = |s: &str| s.to_lowercase().chars().filter(char::is_ascii_alphanumeric).collect();
    let mut raw: HashMap<String, Vec<String>> = HashMap::new();
    let mut reader =
        csv::Reader::from_path(original.join("speech_clusters_no_symbols.csv")).expect("clusters");
    let column = reader.headers().unwrap().iter().position(|h| h == "Utterance").unwrap();
    for record in reader.records() {
        let utterance = record.expect("record")[column].to_owned();
        raw.entry(key(&utterance)).or_default().push(utterance);
    }
    for turn in &turns {
        let candidates = &raw[&key(&turn.tokens.concat())];
        assert!(
            candidates.iter().any(|u| match_tokens(u) == turn.tokens),
            "row {}: none of {candidates:?} gives {:?}",
            turn.row,
            turn.tokens
        );
    }
}

/// A Python `repr` of a list of strings, as pandas wrote it.
fn python_strings(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut chars = text.trim().trim_start_matches('[').trim_end_matches(']').chars().peekable();
    while let Some(c) = chars.next() {
        if c != '\'' && c != '"' {
            continue;
        }
        let mut s = String::new();
        while let Some(d) = chars.next() {
            match d {
                '\\' => match chars.next() {
                    Some('n') => s.push('\n'),
                    Some('t') => s.push('\t'),
                    Some(e) => s.push(e),
                    None => break,
                },
                d if d == c => break,
                d => s.push(d),
            }
        }
        out.push(s);
    }
    out
}

/// A Python `repr` of a list of integer pairs: `[(0, 7), (0, 1)]`.
fn python_pairs(text: &str) -> Vec<(usize, usize)> {
    let numbers: Vec<usize> = text
        .split(|c: char| !c.is_ascii_digit())
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().expect("index"))
        .collect();
    numbers.chunks(2).map(|p| (p[0], p[1])).collect()
}

// ------------------------------------------------------------ shopkeeper match

/// Runs the subcommand into memory; an error comes back as its one-line message.
fn run_match(database: &Path, utterances: &Path, json: bool) -> Result<String, String> {
    let args = server::cli::matching::MatchArgs {
        database: database.to_owned(),
        utterances: utterances.to_owned(),
        json,
    };
    let mut out = Vec::new();
    server::cli::matching::run_to(&args, &mut out).map_err(|e| format!("{e:#}"))?;
    Ok(String::from_utf8(out).expect("utf-8 output"))
}

#[test]
fn cli_output_matches_the_authors_procedure_on_our_data() {
    let out = run_match(&fixture("database.csv"), &fixture("utterances.txt"), true).unwrap();
    let got: Vec<Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let want = jsonl("expected.jsonl");
    assert_eq!(got.len(), want.len());
    for (got, want) in got.iter().zip(&want) {
        assert_eq!(got, want);
    }
    let text = run_match(&fixture("database.csv"), &fixture("utterances.txt"), false).unwrap();
    assert_eq!(text.lines().count(), want.len());
    assert!(text.lines().next().unwrap().contains("<camera_name>"), "{text}");
}

#[test]
fn cli_reproduces_the_authors_turns_from_joined_tokens() {
    let Some(original) = original() else { return };
    let (turns, _) = turns(&original);
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let mut checked = 0;
    let mut ids: Vec<&str> = turns.iter().map(|t| t.database.as_str()).collect();
    ids.sort_unstable();
    ids.dedup();
    for id in ids {
        let mine: Vec<&Turn> = turns.iter().filter(|t| t.database == id).collect();
        let lines: Vec<String> = mine.iter().map(|t| t.tokens.join(" ")).collect();
        let utterances = dir.join(format!("{id}.txt"));
        std::fs::write(&utterances, lines.join("\n") + "\n").unwrap();
        let database = original.join(format!("databases/handmade_database_0-{id}.csv"));
        let out = run_match(&database, &utterances, true).unwrap();
        let records: Vec<Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(records.len(), mine.len());
        for (record, turn) in records.iter().zip(&mine) {
            let matches = record["matches"].as_array().unwrap();
            let indices: Vec<(usize, usize)> = matches
                .iter()
                .rev()
                .map(|m| {
                    let camera = m["camera"].as_str().unwrap();
                    let camera = camera.trim_start_matches("CAMERA_").parse::<usize>().unwrap() - 1;
                    let attribute = Attribute::from_column(m["attribute"].as_str().unwrap());
                    (camera, attribute.unwrap().index())
                })
                .collect();
            assert_eq!(indices, turn.indices, "row {}", turn.row);
            if !matches.is_empty() {
                assert_eq!(record["with_symbols"], turn.with_symbols.as_str(), "row {}", turn.row);
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 306);
}

#[test]
fn cli_handles_bad_input_with_a_clear_error() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let missing = run_match(&dir.join("none.csv"), &fixture("utterances.txt"), true).unwrap_err();
    assert!(missing.contains("none.csv"), "{missing}");
    let utterances = dir.join("bad.txt");
    std::fs::write(&utterances, b"fine line\n\xff\xfe broken\n").unwrap();
    let err = run_match(&fixture("database.csv"), &utterances, true).unwrap_err();
    assert!(err.contains("bad.txt:2"), "{err}");
    // Empty, punctuation-only, non-ASCII and CRLF lines are records like any other.
    std::fs::write(&utterances, "\r\n?!\r\nÇa coûte $449\r\n").unwrap();
    let out = run_match(&fixture("database.csv"), &utterances, true).unwrap();
    let records: Vec<Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(records.len(), 3);
    assert_eq!(records[0]["tokens"], serde_json::json!([]));
    assert_eq!(records[2]["with_symbols"], "ça coûte <price>");
}
