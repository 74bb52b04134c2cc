//! Tests of what the statistics refuse or choose before any maths: malformed labels CSVs
//! (each a typed error naming the file and line), in-memory label validation, and the choice
//! of the primary evaluator.

use std::path::Path;

use super::{AnalysisError, Label, LabelSet, Subset, Verdict, analyse};

const HEADER: &str = "item_id,subset,system,evaluator,label,error_category";

fn parse(rows: &[&str]) -> Result<LabelSet, String> {
    let text = std::iter::once(HEADER).chain(rows.iter().copied()).collect::<Vec<_>>().join("\n");
    LabelSet::from_csv_str(&text, Path::new("labels.csv")).map_err(|e| e.to_string())
}

#[track_caller]
fn check(rows: &[&str], expect: &str) {
    match parse(rows) {
        Ok(set) => panic!("expected `{expect}`, parsed {} labels", set.len()),
        Err(message) => assert_eq!(message, expect),
    }
}

#[test]
fn malformed_csv_names_the_line() {
    check(
        &["i1,other,proposed,ann,maybe,"],
        "labels.csv:2: unknown label `maybe` (expected correct, incorrect or cannot_judge)",
    );
    check(
        &["i1,other,proposed,ann,correct,", "i2,overall,proposed,ann,correct,"],
        "labels.csv:3: unknown subset `overall` (expected provides_information or other)",
    );
    check(
        &[
            "i1,other,proposed,ann,correct,",
            "i2,other,baseline,ann,correct,",
            "i1,other,proposed,ann,incorrect,",
        ],
        "labels.csv:4: duplicate label for item `i1`, system `proposed`, evaluator `ann` \
         (first at labels.csv:2)",
    );
    check(
        &["i1,other,proposed,ann,correct,", "i1,provides_information,baseline,ann,correct,"],
        "labels.csv:3: item `i1` is in subset `provides_information` here but `other` at \
         labels.csv:2",
    );
    check(&["i1,other,,ann,correct,"], "labels.csv:2: empty `system`");
    check(&["i1,other,proposed,ann"], "labels.csv:2: malformed CSV: expected 6 fields, found 4");
}

#[test]
fn missing_required_column_is_named() {
    for column in ["item_id", "subset", "system", "evaluator", "label"] {
        let header: Vec<&str> = HEADER.split(',').filter(|c| *c != column).collect();
        let text = format!("{}\n", header.join(","));
        let err = LabelSet::from_csv_str(&text, Path::new("x.csv")).unwrap_err().to_string();
        assert_eq!(err, format!("x.csv:1: missing required column `{column}`"));
    }
}

#[test]
fn export_columns_are_optional_and_whitespace_is_trimmed() {
    let text = "\u{feff}label , item_id,evaluator,system,subset\n correct ,i1,ann,proposed,other\n\
                cannot_judge,i2,ann,proposed,provides_information\n";
    let set = LabelSet::from_csv_str(text, Path::new("x.csv")).unwrap();
    let labels = set.labels();
    assert_eq!(labels.len(), 2);
    assert_eq!((labels[0].verdict, labels[0].subset), (Verdict::Correct, Subset::Other));
    assert_eq!(labels[1].verdict, Verdict::CannotJudge);
    assert_eq!(labels[0].error_category, None);
}

fn label(item: &str, system: &str, evaluator: &str, verdict: Verdict) -> Label {
    Label {
        item_id: item.to_owned(),
        subset: Subset::Other,
        system: system.to_owned(),
        evaluator: evaluator.to_owned(),
        verdict,
        error_category: None,
    }
}

#[test]
fn in_memory_labels_are_validated_by_position() {
    let twice = vec![
        label("i1", "proposed", "ann", Verdict::Correct),
        label("i1", "proposed", "ann", Verdict::Incorrect),
    ];
    let err = LabelSet::from_labels(twice).unwrap_err().to_string();
    assert!(err.starts_with("label 2: duplicate label for item `i1`"), "{err}");
}

#[test]
fn primary_evaluator_has_the_most_labels_ties_by_name() {
    use Verdict::*;
    let set = LabelSet::from_labels(vec![
        label("i1", "proposed", "bea", Correct),
        label("i2", "proposed", "bea", CannotJudge),
        label("i1", "proposed", "ann", Incorrect),
        label("i2", "proposed", "ann", Correct),
        label("i1", "proposed", "cid", Correct),
    ])
    .unwrap();
    assert_eq!(analyse(&set, None).unwrap().primary_evaluator, "ann");
    let bea = analyse(&set, Some("bea")).unwrap();
    assert_eq!(bea.primary_evaluator, "bea");
    // bea's cannot_judge is excluded: one judged label, correct.
    assert_eq!((bea.rates[0].correct, bea.rates[0].judged), (1, 1));
    assert_eq!(
        analyse(&set, Some("dan")).unwrap_err(),
        AnalysisError::UnknownEvaluator { name: "dan".into(), known: "ann, bea, cid".into() }
    );
    assert_eq!(analyse(&LabelSet::default(), None).unwrap_err(), AnalysisError::NoLabels);
}

#[test]
fn systems_follow_the_papers_order_then_names() {
    let names = ["zeta", "coreqa", "alpha", "proposed", "baseline"];
    assert_eq!(
        super::analysis::order_systems(names),
        ["proposed", "baseline", "coreqa", "alpha", "zeta"]
    );
}

#[test]
fn adjudicated_labels_are_reported_but_never_rated_for_agreement() {
    use Verdict::*;
    let set = LabelSet::from_labels(vec![
        label("i1", "proposed", "ann", Correct),
        label("i2", "proposed", "ann", Incorrect),
        label("i1", "proposed", "bea", Incorrect),
        label("i2", "proposed", "bea", Incorrect),
        label("i1", "proposed", super::ADJUDICATED, Correct),
        label("i2", "proposed", super::ADJUDICATED, Incorrect),
    ])
    .unwrap();
    let report = analyse(&set, Some(super::ADJUDICATED)).unwrap();
    assert_eq!((report.rates[0].correct, report.rates[0].judged), (1, 2));
    // Listed among the evaluators (to be chosen), but one pair of raters only: no Fleiss.
    assert_eq!(report.evaluators, ["adjudicated", "ann", "bea"]);
    let pairs: Vec<(&str, &str)> =
        report.agreement.iter().map(|r| (r.a.as_str(), r.b.as_str())).collect();
    assert_eq!(pairs, [("ann", "bea")]);
    assert_eq!(report.fleiss_kappa, None);
}
