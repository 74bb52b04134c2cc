//! Checks `analyse` against the reference values that fixtures/stats/make_fixtures.py computed
//! with scipy, statsmodels, scikit-learn and krippendorff (the library calls are in each
//! fixture's `_python` field), and the paper's reported numbers on the paper-shaped label set.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::{LabelSet, Report, Subset, analyse};

const RELATIVE: f64 = 1e-6;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/stats")
}

fn report(name: &str) -> Report {
    let set = LabelSet::load(&fixtures().join(format!("{name}.csv"))).expect("fixture parses");
    analyse(&set, None).expect("fixture analyses")
}

/// Every field of `want` must be in `got` with the same value: numbers to 1e-6 relative
/// (1e-12 absolute near zero), nulls as nulls, arrays element by element.
#[track_caller]
fn matches(got: &Value, want: &Value, at: &str) {
    match (got, want) {
        (Value::Number(g), Value::Number(w)) => {
            let (g, w) = (g.as_f64().unwrap(), w.as_f64().unwrap());
            let ok = (g - w).abs() <= RELATIVE * w.abs() || (g - w).abs() <= 1e-12;
            assert!(ok, "{at}: {g} vs reference {w}");
        }
        (Value::Array(g), Value::Array(w)) => {
            assert_eq!(g.len(), w.len(), "{at}: {} entries vs reference {}", g.len(), w.len());
            for (k, (g, w)) in g.iter().zip(w).enumerate() {
                matches(g, w, &format!("{at}[{k}]"));
            }
        }
        (Value::Object(g), Value::Object(w)) => {
            for (key, w) in w.iter().filter(|(k, _)| !k.starts_with('_') && *k != "versions") {
                let g = g.get(key).unwrap_or_else(|| panic!("{at}.{key}: missing"));
                matches(g, w, &format!("{at}.{key}"));
            }
        }
        (g, w) => assert_eq!(g, w, "{at}"),
    }
}

#[track_caller]
fn check(name: &str) {
    let path = fixtures().join(format!("{name}.expected.json"));
    let want: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let got = serde_json::to_value(report(name)).unwrap();
    matches(&got, &want, name);
}

#[test]
fn paper_shaped_labels_match_the_references() {
    check("paper");
}

#[test]
fn three_evaluators_match_the_references() {
    check("three_evaluators");
}

#[test]
fn degenerate_label_sets_match_the_references() {
    for name in [
        "all_correct",
        "one_system",
        "empty_subset",
        "perfect_agreement",
        "zero_agreement",
        "near_equal",
    ] {
        check(name);
    }
}

#[test]
fn degenerate_results_are_null_with_a_reason_never_nan() {
    // serde_json writes NaN as null, so a null without a reason would be a NaN that slipped
    // through: every row with a null statistic must say why.
    fn explained(value: &Value, at: &str) {
        match value {
            Value::Object(map) => {
                if let Some(reason) = map.get("reason") {
                    let null =
                        map.iter().find(|(k, v)| v.is_null() && *k != "warning" && *k != "reason");
                    if let Some((key, _)) = null {
                        assert!(reason.is_string(), "{at}: {key} is null without a reason");
                    }
                }
                map.values().for_each(|v| explained(v, at));
            }
            Value::Array(items) => items.iter().for_each(|v| explained(v, at)),
            _ => {}
        }
    }
    for name in [
        "all_correct",
        "one_system",
        "empty_subset",
        "perfect_agreement",
        "zero_agreement",
        "near_equal",
        "three_evaluators",
        "paper",
    ] {
        let r = report(name);
        explained(&serde_json::to_value(&r).unwrap(), name);
        assert_eq!(r.fleiss_kappa.is_none(), r.fleiss_reason.is_some(), "{name}");
        assert_eq!(r.krippendorff_alpha.is_none(), r.krippendorff_reason.is_some(), "{name}");
    }
    let all = report("all_correct");
    assert!(all.comparisons.iter().all(|c| c.chi2.is_none() && c.reason.is_some()));
    assert!(all.comparisons.iter().all(|c| c.mcnemar_exact_p == Some(1.0)));
    assert!(all.agreement[0].kappa.is_none() && all.agreement[0].reason.is_some());
    let empty = report("empty_subset");
    let other = empty.rates.iter().find(|r| r.subset == Subset::Other).unwrap();
    assert_eq!((other.judged, other.rate), (0, None));
    assert!(other.reason.is_some());
    assert!(report("one_system").comparisons.is_empty());
    let zero = report("zero_agreement");
    assert_eq!(zero.agreement[0].kappa, Some(0.0));
    assert_eq!(zero.warnings.len(), 1, "{:?}", zero.warnings);
}

/// §5.3–5.4: the numbers the paper reports, from the label set with its counts.
#[test]
fn reproduces_the_papers_reported_statistics() {
    let r = report("paper");
    assert_eq!(r.primary_evaluator, "evaluator-1");
    let apa = |a: &str, b: &str, subset: Subset| {
        let c = r.comparisons.iter().find(|c| c.a == a && c.b == b && c.subset == subset);
        c.and_then(|c| c.apa.clone()).unwrap()
    };
    use Subset::*;
    for (b, subset, want) in [
        ("baseline", Overall, "χ²(1, N = 912) = 151.84, p < .001"),
        ("coreqa", Overall, "χ²(1, N = 909) = 271.95, p < .001"),
        ("baseline", ProvidesInformation, "χ²(1, N = 446) = 259.62, p < .001"),
        ("coreqa", ProvidesInformation, "χ²(1, N = 446) = 310.55, p < .001"),
        ("coreqa", Other, "χ²(1, N = 463) = 42.08, p < .001"),
        // The paper prints 0.152 to three decimals; APA's two give 0.15.
        ("baseline", Other, "χ²(1, N = 466) = 0.15, p = .697"),
    ] {
        assert_eq!(apa("proposed", b, subset), want);
    }
    let percent = |system: &str, subset: Subset| {
        let rate = r.rates.iter().find(|x| x.system == system && x.subset == subset).unwrap();
        (rate.rate.unwrap() * 100.0).round() as u32
    };
    let table: Vec<u32> = ["coreqa", "baseline", "proposed"]
        .into_iter()
        .flat_map(|s| Subset::ALL.map(|subset| percent(s, subset)))
        .collect();
    assert_eq!(table, [37, 3, 70, 53, 10, 94, 90, 86, 94]);
    let other = r.comparisons.iter().find(|c| c.b == "baseline" && c.subset == Other).unwrap();
    assert_eq!(format!("{:.3}", other.chi2.unwrap()), "0.152");
    assert_eq!(r.agreement[0].apa.as_deref(), Some("κ = .67"));
    assert_eq!(format!("{:.3}", r.agreement[0].kappa.unwrap()), "0.671");
    assert_eq!(r.agreement[0].units, 50);
    let proposed: Vec<(&str, u32)> = r
        .errors
        .iter()
        .filter(|e| e.system == "proposed")
        .map(|e| (e.category.as_str(), (e.share * 100.0).round() as u32))
        .collect();
    for shown in [
        ("repeated_utterance", 26),
        ("inappropriate_greeting", 22),
        ("copied_empty_cell", 15),
        ("wrong_attribute", 13),
    ] {
        assert!(proposed.contains(&shown), "{proposed:?}");
    }
    let text = super::render(&r);
    for line in ["proposed", "baseline", "coreqa"] {
        assert!(text.lines().any(|l| l.starts_with(line)), "{text}");
    }
    assert!(text.contains("53%* [48, 58] 242/456"), "{text}");
    assert!(text.contains("94% [91, 97] 220/233"), "{text}");
    assert!(text.contains("overall, proposed vs baseline: χ²(1, N = 912) = 151.84, p < .001"));
    assert!(text.contains("κ = .67, SE = .12, 95 % CI [.43, .91], substantial (50 units)"));
}
