//! The results page's "methods" paragraph (issue 21, 12): who judged what, how the overlap
//! subset was drawn, what was excluded and which tests and corrections the numbers come from,
//! written from the study and its report so it can be pasted into a paper as it stands.

use learn::stats::{ADJUDICATED, Report};

/// What the paragraph needs of the study beyond the report.
pub struct StudyFacts {
    pub items: u64,
    pub overlap: u64,
    pub overlap_fraction: f64,
    /// (evaluator, "primary" | "second"), primary first.
    pub assignments: Vec<(String, String)>,
}

fn list(names: &[String]) -> String {
    match names {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

fn percent(part: u64, whole: u64) -> String {
    if whole == 0 { "0".into() } else { format!("{:.1}", 100.0 * part as f64 / whole as f64) }
}

pub fn paragraph(report: &Report, facts: &StudyFacts) -> String {
    let mut out = Vec::new();
    let raters: Vec<&String> = report.evaluators.iter().filter(|e| *e != ADJUDICATED).collect();
    let systems = list(&report.systems);
    out.push(format!(
        "{} evaluator{} judged the next action of {} systems ({systems}) at {} items \
         (interaction turns) as correct, incorrect (with an error category) or cannot judge, \
         blind to the system: the outputs of an item were shown in an order of their own for \
         each evaluator, in one surface style.",
        raters.len(),
        if raters.len() == 1 { "" } else { "s" },
        report.systems.len(),
        facts.items,
    ));
    let primary: Vec<String> =
        facts.assignments.iter().filter(|(_, r)| r == "primary").map(|(n, _)| n.clone()).collect();
    let second: Vec<String> =
        facts.assignments.iter().filter(|(_, r)| r == "second").map(|(n, _)| n.clone()).collect();
    if !primary.is_empty() {
        out.push(format!("{} labelled every item.", list(&primary)));
    }
    if !second.is_empty() {
        out.push(format!(
            "{} labelled the overlap subset of {} items ({} % of the items, target {:.0} %), \
             drawn at random stratified by product database and subset.",
            list(&second),
            facts.overlap,
            percent(facts.overlap, facts.items),
            facts.overlap_fraction * 100.0,
        ));
    }
    let whose = if report.primary_evaluator == ADJUDICATED {
        "the adjudicated labels (a researcher's decision on units the evaluators disagreed on, \
         the primary evaluator's labels elsewhere)"
            .to_owned()
    } else {
        format!("{}'s labels", report.primary_evaluator)
    };
    out.push(format!(
        "Rates of correct actions are {whose}, with Wilson 95 % confidence intervals; of the \
         study's {} judgements by all evaluators, {} ({} %) were \"cannot judge\" and are left \
         out.",
        report.labels,
        report.cannot_judge,
        percent(report.cannot_judge, report.labels),
    ));
    if report.systems.len() > 1 {
        out.push(format!(
            "Each pair of systems was compared within each subset (overall, provides \
             information, other) by Pearson's χ² test without continuity correction, as in the \
             original study, with φ as effect size, and by McNemar's exact test on the items both \
             were judged on; p-values were Holm-adjusted over the {} comparisons. Cochran's Q \
             tested all systems together.",
            report.comparisons.len(),
        ));
    }
    for row in &report.agreement {
        match (&row.apa, row.band) {
            (Some(apa), Some(band)) => out.push(format!(
                "Agreement between {} and {} on the {} units both judged was Cohen's {apa} \
                 ({}, Landis and Koch).",
                row.a,
                row.b,
                row.units,
                band.name(),
            )),
            _ => out.push(format!(
                "Agreement between {} and {} is not defined yet ({}).",
                row.a,
                row.b,
                row.reason.clone().unwrap_or_else(|| "too few units".into())
            )),
        }
    }
    out.join(" ")
}

#[cfg(test)]
mod tests {
    use learn::stats::{Label, LabelSet, Subset, Verdict, analyse};

    use super::{StudyFacts, paragraph};

    fn label(item: usize, system: &str, evaluator: &str, verdict: Verdict) -> Label {
        Label {
            item_id: item.to_string(),
            subset: if item.is_multiple_of(2) {
                Subset::Other
            } else {
                Subset::ProvidesInformation
            },
            system: system.into(),
            evaluator: evaluator.into(),
            verdict,
            error_category: (verdict == Verdict::Incorrect).then(|| "other".into()),
        }
    }

    #[test]
    fn the_paragraph_names_the_people_the_subset_and_the_tests() {
        let mut labels = Vec::new();
        for item in 0..20_usize {
            for system in ["proposed", "baseline"] {
                let ok = !item.is_multiple_of(3) || system == "proposed";
                let verdict = if item == 5 {
                    Verdict::CannotJudge
                } else if ok {
                    Verdict::Correct
                } else {
                    Verdict::Incorrect
                };
                labels.push(label(item, system, "eva", verdict));
                if item < 6 {
                    let second = if item == 1 { Verdict::Incorrect } else { verdict };
                    labels.push(label(item, system, "sam", second));
                }
            }
        }
        let report = analyse(&LabelSet::from_labels(labels).unwrap(), Some("eva")).unwrap();
        let facts = StudyFacts {
            items: 20,
            overlap: 6,
            overlap_fraction: 0.3,
            assignments: vec![("eva".into(), "primary".into()), ("sam".into(), "second".into())],
        };
        let text = paragraph(&report, &facts);
        for part in [
            "2 evaluators judged the next action of 2 systems (proposed and baseline) at 20 items",
            "eva labelled every item.",
            "sam labelled the overlap subset of 6 items (30.0 % of the items, target 30 %)",
            "Rates of correct actions are eva's labels",
            "of the study's 52 judgements by all evaluators, 4 (7.7 %) were \"cannot judge\"",
            "Holm-adjusted over the 3 comparisons",
            "Agreement between eva and sam on the 10 units both judged was Cohen's κ = ",
        ] {
            assert!(text.contains(part), "{part:?} missing from: {text}");
        }
    }
}
