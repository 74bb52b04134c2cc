//! From `learn::stats::Report` (and the extra breakdowns of `data.rs`) to the results page's
//! display model: formatting and arrangement only, no statistics.

use learn::stats::{Report, Subset, agreement, apa, rates};

use super::data::{self, StoredLabel};
use super::{
    AgreementView, DecompositionView, DisagreementView, ErrorView, JudgeView, RateView,
    ResultsView, TestView,
};
use crate::error::AppError;

pub async fn results(
    pool: &crate::store::Db,
    study: i64,
    evaluator: Option<String>,
) -> Result<ResultsView, AppError> {
    let name = crate::sql!(pool, optional, "SELECT name FROM studies WHERE id = $1", study)?
        .ok_or(AppError::NotFound)?;
    let version = data::labels_version(pool, study).await?;
    let labels = data::stored_labels(pool, study).await?;
    let mut evaluators: Vec<String> = labels.iter().map(|l| l.evaluator.clone()).collect();
    evaluators.sort();
    evaluators.dedup();
    if let Some(e) = &evaluator
        && !evaluators.contains(e)
    {
        return Err(AppError::BadRequest(format!("{e:?} has no labels in this study")));
    }
    let evaluator = match evaluator {
        Some(asked) => Some(asked),
        None => data::default_evaluator(&labels, data::primary_evaluator(pool, study).await?),
    };
    let report = data::report(&labels, evaluator.as_deref())?;
    let (actions, confusion) = data::action_confusion(pool, study).await?;
    let actions: Vec<super::ActionView> = confusion
        .into_iter()
        .map(|(system, counts)| super::ActionView {
            system,
            actions: actions.clone(),
            acts: data::ACTS.iter().map(|a| (*a).to_owned()).collect(),
            counts,
        })
        .collect();
    let judge_table: Vec<RateView> = data::judge_rates(pool, study)
        .await?
        .into_iter()
        .map(|(system, subset, correct, judged)| rate_view(system, subset.name(), correct, judged))
        .collect();
    let Some(report) = report else {
        let next = format!(
            "No labels yet. Next: on the study page (/studies/{study}) assign a primary evaluator \
             (every item) and, for agreement, a second evaluator (the overlap subset); they label \
             from their home page, and these results fill in as they do."
        );
        return Ok(ResultsView {
            version,
            study_id: study,
            study: name,
            evaluator: None,
            coverage: None,
            evaluators,
            labels: 0,
            cannot_judge: 0,
            rates: Vec::new(),
            tests: Vec::new(),
            cochran: Vec::new(),
            decomposition: Vec::new(),
            agreement: Vec::new(),
            many_raters: Vec::new(),
            disagreements: Vec::new(),
            errors: Vec::new(),
            judge: Vec::new(),
            asr: Vec::new(),
            actions,
            judge_table,
            as_text: Vec::new(),
            warnings: vec![next],
            methods: Vec::new(),
        });
    };
    let primary = report.primary_evaluator.clone();
    let coverage = data::coverage(pool, study, &labels, &primary).await?;
    let rates = rates_of(&report);
    let tests = tests_of(&report);
    let as_text = vec![
        text_copy("table4-markdown", "Table 4, Markdown", super::copy::table4_markdown(&rates)),
        text_copy("table4-latex", "Table 4, LaTeX (booktabs)", super::copy::table4_latex(&rates)),
        text_copy("tests-markdown", "Tests, Markdown", super::copy::tests_markdown(&tests)),
        text_copy("tests-latex", "Tests, LaTeX (booktabs)", super::copy::tests_latex(&tests)),
        text_copy(
            "methods",
            "Methods paragraph",
            super::methods::paragraph(&report, &data::study_facts(pool, study).await?),
        ),
    ];
    Ok(ResultsView {
        version,
        study_id: study,
        study: name,
        evaluator: Some(primary.clone()),
        coverage: Some(coverage),
        evaluators,
        labels: report.labels,
        cannot_judge: report.cannot_judge,
        rates,
        tests,
        as_text,
        cochran: report
            .cochran_q
            .iter()
            .map(|c| {
                let subset = c.subset.name().replace('_', " ");
                match &c.apa {
                    Some(apa) => format!("Cochran's Q ({subset}, {} items): {apa}", c.items),
                    None => {
                        format!("Cochran's Q ({subset}): {}", c.reason.clone().unwrap_or_default())
                    }
                }
            })
            .collect(),
        decomposition: decomposition_of(&report),
        agreement: agreement_of(&report),
        many_raters: many_raters(&report),
        disagreements: data::disagreements(&labels)
            .into_iter()
            .map(|d| DisagreementView {
                position: d.position,
                unit: format!("{} turn {} · {}", d.interaction_id, d.turn, d.system),
                labels: d
                    .labels
                    .iter()
                    .map(|(e, l)| format!("{e}: {}", l.replace('_', " ")))
                    .collect::<Vec<_>>()
                    .join(", "),
                adjudicated: d.adjudicated.map(|l| format!("adjudicated: {}", l.replace('_', " "))),
            })
            .collect(),
        errors: report
            .errors
            .iter()
            .map(|e| ErrorView {
                system: e.system.clone(),
                category: e.category.clone(),
                count: e.count,
                share: e.share,
            })
            .collect(),
        judge: judge_of(&labels, &primary),
        asr: data::asr_accuracy(&labels, &primary)
            .into_iter()
            .map(|(system, (correct, judged))| rate_view(system, "asr_noise", correct, judged))
            .collect(),
        actions,
        judge_table,
        warnings: report.warnings.clone(),
        methods: methods_of(&report),
    })
}

fn text_copy(id: &str, title: &str, text: String) -> super::TextCopy {
    super::TextCopy { id: id.to_owned(), title: title.to_owned(), text }
}

/// A rate with its Wilson 95 % interval.
fn rate_view(system: String, subset: &str, correct: u64, judged: u64) -> RateView {
    let rate = rates::wilson(correct, judged, rates::z_95()).ok();
    RateView {
        system,
        subset: subset.to_owned(),
        correct,
        judged,
        rate: rate.as_ref().map(|r| r.rate),
        low: rate.as_ref().map(|r| r.low),
        high: rate.as_ref().map(|r| r.high),
    }
}

fn rates_of(report: &Report) -> Vec<RateView> {
    report
        .rates
        .iter()
        .map(|r| RateView {
            system: r.system.clone(),
            subset: r.subset.name().to_owned(),
            correct: r.correct,
            judged: r.judged,
            rate: r.rate,
            low: r.wilson_low,
            high: r.wilson_high,
        })
        .collect()
}

fn tests_of(report: &Report) -> Vec<TestView> {
    report
        .comparisons
        .iter()
        .map(|c| TestView {
            what: format!("{} vs {} · {}", c.a, c.b, c.subset.name().replace('_', " ")),
            apa: c.apa.clone().or_else(|| c.reason.clone()).unwrap_or_default(),
            p_holm: c.p_holm.map(apa::p_value).unwrap_or_else(|| "–".into()),
            mcnemar: match c.mcnemar_exact_p {
                Some(p) => format!(
                    "{} pairs, {} vs {} discordant, exact {}",
                    c.pairs,
                    c.only_a_correct,
                    c.only_b_correct,
                    apa::p_value(p)
                ),
                None => "–".into(),
            },
            phi: c.phi.map(|p| apa::bounded(p, 2)).unwrap_or_else(|| "–".into()),
        })
        .collect()
}

/// Equation (2): overall = share(information) × rate(information) + share(other) × rate(other),
/// with shares of each system's judged actions.
fn decomposition_of(report: &Report) -> Vec<DecompositionView> {
    let row = |system: &str, subset: Subset| {
        report.rates.iter().find(|r| r.system == system && r.subset == subset)
    };
    report
        .systems
        .iter()
        .filter_map(|system| {
            let overall = row(system, Subset::Overall)?;
            let info = row(system, Subset::ProvidesInformation)?;
            let other = row(system, Subset::Other)?;
            let judged = overall.judged as f64;
            (overall.judged > 0).then(|| DecompositionView {
                system: system.clone(),
                share_information: info.judged as f64 / judged,
                rate_information: info.rate.unwrap_or(0.0),
                share_other: other.judged as f64 / judged,
                rate_other: other.rate.unwrap_or(0.0),
                overall: overall.rate.unwrap_or(0.0),
            })
        })
        .collect()
}

fn agreement_of(report: &Report) -> Vec<AgreementView> {
    report
        .agreement
        .iter()
        .map(|a| AgreementView {
            pair: format!("{} – {}", a.a, a.b),
            units: a.units,
            kappa: a.apa.clone().unwrap_or_else(|| "–".into()),
            interval: match (a.ci_low, a.ci_high) {
                (Some(l), Some(h)) => format!("{l:.2} – {h:.2}"),
                _ => "–".into(),
            },
            band: a.band.map(|b| format!("{b:?}")).unwrap_or_else(|| "–".into()),
            note: a.warning.clone().or_else(|| a.reason.clone()).unwrap_or_default(),
        })
        .collect()
}

fn many_raters(report: &Report) -> Vec<String> {
    let line = |name: &str, value: Option<f64>, units: u64, reason: &Option<String>| match value {
        Some(v) => format!("{name}: {v:.3} on {units} units"),
        None => format!("{name}: {}", reason.clone().unwrap_or_else(|| "not defined".into())),
    };
    vec![
        line("Fleiss' κ", report.fleiss_kappa, report.fleiss_units, &report.fleiss_reason),
        line(
            "Krippendorff's α (nominal)",
            report.krippendorff_alpha,
            report.krippendorff_units,
            &report.krippendorff_reason,
        ),
    ]
}

fn judge_of(labels: &[StoredLabel], evaluator: &str) -> Vec<JudgeView> {
    data::judge_confusion(labels, evaluator)
        .into_iter()
        .map(|(system, counts)| {
            let table: Vec<Vec<u64>> = counts.iter().map(|r| r.to_vec()).collect();
            let kappa = match agreement::cohen(&table, rates::z_95()) {
                Ok(k) => format!(
                    "judge–human κ = {:.2} (95 % CI {:.2} – {:.2}), agreement on {} of {}",
                    k.kappa,
                    k.ci_low,
                    k.ci_high,
                    counts[0][0] + counts[1][1],
                    counts.iter().flatten().sum::<u64>()
                ),
                Err(why) => format!("κ not defined: {why}"),
            };
            JudgeView { system, counts, kappa }
        })
        .collect()
}

fn methods_of(report: &Report) -> Vec<(String, String)> {
    let m = &report.methods;
    [
        ("rates", &m.rates),
        ("chi-square", &m.chi2),
        ("chi-square (Yates)", &m.chi2_yates),
        ("φ", &m.phi),
        ("McNemar", &m.mcnemar),
        ("Holm", &m.p_holm),
        ("Cochran's Q", &m.cochran_q),
        ("Cohen's κ", &m.kappa),
        ("Fleiss' κ", &m.fleiss_kappa),
        ("Krippendorff's α", &m.krippendorff_alpha),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v.clone()))
    .collect()
}
