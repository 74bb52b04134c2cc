//! `shopkeeper stats` end to end through the clap parser: the JSON contract of issue 4, the
//! paper-style text report, and one-line errors for bad input. The statistics themselves are
//! checked against scipy / statsmodels references in learn's own tests.

use std::path::{Path, PathBuf};

use clap::Parser;
use serde_json::Value;
use server::cli::{Cli, Command};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/stats").join(name)
}

/// Runs `shopkeeper stats ARGS…` and returns its output, or the error as `{err:#}` prints it.
fn stats(args: &[&str]) -> Result<String, String> {
    let argv = ["shopkeeper", "stats"].iter().chain(args);
    let cli = Cli::try_parse_from(argv).map_err(|e| e.to_string())?;
    let Command::Stats(args) = cli.command else { panic!("parsed as another subcommand") };
    let mut out = Vec::new();
    server::cli::stats::write(&args, &mut out).map_err(|e| format!("{e:#}"))?;
    Ok(String::from_utf8(out).expect("utf-8 output"))
}

#[test]
fn json_has_every_key_the_issue_names() {
    let paper = fixture("paper.csv");
    let json: Value =
        serde_json::from_str(&stats(&["--labels", paper.to_str().unwrap(), "--json"]).unwrap())
            .unwrap();
    assert_eq!(json["primary_evaluator"], "evaluator-1");
    let keys = |list: &str, names: &[&str]| {
        let rows = json[list].as_array().unwrap_or_else(|| panic!("{list} is not an array"));
        assert!(!rows.is_empty(), "{list} is empty");
        for row in rows {
            for name in names {
                assert!(row.get(name).is_some(), "{list} row lacks `{name}`: {row}");
            }
        }
    };
    keys("rates", &["system", "subset", "correct", "judged", "rate", "wilson_low", "wilson_high"]);
    keys(
        "comparisons",
        &[
            "a",
            "b",
            "subset",
            "n",
            "chi2",
            "p",
            "chi2_yates",
            "p_yates",
            "phi",
            "pairs",
            "mcnemar_exact_p",
            "mcnemar_chi2",
            "mcnemar_p",
            "p_holm",
            "apa",
        ],
    );
    keys("cochran_q", &["subset", "q", "df", "p", "items"]);
    keys("agreement", &["a", "b", "units", "kappa", "se", "ci_low", "ci_high", "band"]);
    keys("errors", &["system", "category", "count", "share"]);
    assert!(json["fleiss_kappa"].is_null() && json["krippendorff_alpha"].is_null());
    assert_eq!(json["rates"].as_array().unwrap().len(), 9);
    let first = &json["comparisons"][0];
    assert_eq!(
        (&first["a"], &first["b"], &first["subset"]),
        (&"proposed".into(), &"baseline".into(), &"overall".into())
    );
    assert_eq!(first["n"], 912);
    assert_eq!(first["apa"], "χ²(1, N = 912) = 151.84, p < .001");
    assert_eq!(json["agreement"][0]["band"], "substantial");
}

#[test]
fn three_evaluators_give_fleiss_and_krippendorff() {
    let path = fixture("three_evaluators.csv");
    let json: Value =
        serde_json::from_str(&stats(&["--labels", path.to_str().unwrap(), "--json"]).unwrap())
            .unwrap();
    assert!(json["fleiss_kappa"].as_f64().is_some_and(|k| k > 0.0 && k < 1.0), "{json}");
    assert!(json["krippendorff_alpha"].as_f64().is_some_and(|a| a > 0.0 && a < 1.0));
    assert_eq!(json["agreement"].as_array().unwrap().len(), 3);
    assert!(!json["warnings"].as_array().unwrap().is_empty(), "carol's few units warn");
}

#[test]
fn text_report_is_the_papers_table_and_test_lines() {
    let paper = fixture("paper.csv");
    let text = stats(&["--labels", paper.to_str().unwrap()]).unwrap();
    let row = |system: &str| {
        text.lines().find(|l| l.starts_with(system)).unwrap_or_else(|| panic!("{text}")).to_owned()
    };
    // Table 4, with the paper's asterisks (p < .001 against proposed).
    assert!(row("proposed").contains("90% [87, 92] 410/456"), "{text}");
    assert!(row("baseline").contains("53%*") && row("baseline").contains("10%*"), "{text}");
    assert!(row("baseline").contains("94% [91, 97] 220/233"), "{text}");
    assert!(row("coreqa").contains("37%*") && row("coreqa").contains("70%*"), "{text}");
    for line in [
        "overall, proposed vs coreqa: χ²(1, N = 909) = 271.95, p < .001",
        "other, proposed vs baseline: χ²(1, N = 466) = 0.15, p = .697",
        "evaluator-1 vs evaluator-2: κ = .67",
        "proposed: repeated_utterance 12 (26%)",
    ] {
        assert!(text.contains(line), "missing `{line}` in\n{text}");
    }
    // Choosing the second evaluator as primary analyses only their 50 labels.
    let second = stats(&["--labels", paper.to_str().unwrap(), "--evaluator", "evaluator-2"]);
    assert!(second.unwrap().contains("Primary evaluator: evaluator-2."));
}

#[test]
fn bad_input_is_one_clear_error() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "item_id,subset,system,evaluator,label\ni1,other,proposed,ann,yes\n")
        .unwrap();
    let err = stats(&["--labels", bad.to_str().unwrap()]).unwrap_err();
    assert_eq!(
        err,
        format!(
            "{}:2: unknown label `yes` (expected correct, incorrect or cannot_judge)",
            bad.display()
        )
    );
    let missing = dir.join("absent.csv");
    let err = stats(&["--labels", missing.to_str().unwrap()]).unwrap_err();
    assert!(err.starts_with(&format!("{}: cannot read labels", missing.display())), "{err}");
    let paper = fixture("paper.csv");
    let err = stats(&["--labels", paper.to_str().unwrap(), "--evaluator", "nobody"]).unwrap_err();
    assert!(err.contains("no labels by `nobody` (evaluators: evaluator-1, evaluator-2)"), "{err}");
    assert!(stats(&[]).unwrap_err().contains("--labels"));
}
