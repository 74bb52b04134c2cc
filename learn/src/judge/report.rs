//! The judge's verdicts as statistics: Table 4 with its tests (`learn::stats` over the judge's
//! labels), the error categories per system, the rules that decided, and accuracy on customer
//! turns with speech-recognition noise (§5.6). The JSON of `shopkeeper judge --json`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{EVALUATOR, labels};
use crate::evalset::EvalSet;
use crate::stats::{AnalysisError, LabelSet, LabelsError, Report, Verdict, analyse};

/// Correct / judged on some slice of the items.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tally {
    pub system: String,
    pub correct: u64,
    pub judged: u64,
    pub rate: Option<f64>,
}

/// Everything the judge reports about one evaluation set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JudgeReport {
    pub items: usize,
    /// Table 4 and its tests on the judge's labels (`rates`, `comparisons`, `cochran_q`,
    /// `errors` …, as `shopkeeper stats --json`).
    #[serde(flatten)]
    pub stats: Report,
    /// Incorrect verdicts per system and error category.
    pub error_categories: BTreeMap<String, BTreeMap<String, u64>>,
    /// Verdicts per system, rule and label (for reading disagreements).
    pub rules: BTreeMap<String, BTreeMap<String, u64>>,
    /// Items whose customer utterance carries recognition errors (empty when unknown).
    pub asr_noise: Vec<Tally>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("the evaluation set has not been judged")]
    NotJudged,
    #[error(transparent)]
    Labels(#[from] LabelsError),
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
}

/// The report of a judged set (see [`super::judge_set`]).
pub fn judge_report(set: &EvalSet) -> Result<JudgeReport, ReportError> {
    let labels = labels(set);
    if labels.is_empty() {
        return Err(ReportError::NotJudged);
    }
    let stats = analyse(&LabelSet::from_labels(labels)?, Some(EVALUATOR))?;
    let mut error_categories: BTreeMap<String, BTreeMap<String, u64>> = BTreeMap::new();
    let mut rules: BTreeMap<String, BTreeMap<String, u64>> = BTreeMap::new();
    let mut asr: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    for item in &set.items {
        let noisy = item.context.last().and_then(|t| t.asr_noise) == Some(true);
        for output in &item.outputs {
            let Some(j) = &output.judgement else { continue };
            let system = output.system.clone();
            *rules
                .entry(system.clone())
                .or_default()
                .entry(format!("{}:{}", j.rule, j.verdict.name()))
                .or_default() += 1;
            if j.verdict == Verdict::Incorrect {
                let category = j.category.clone().unwrap_or_else(|| "uncategorised".to_owned());
                *error_categories
                    .entry(system.clone())
                    .or_default()
                    .entry(category)
                    .or_default() += 1;
            }
            if let (true, Some(ok)) = (noisy, j.verdict.judged()) {
                let tally = asr.entry(system).or_default();
                tally.0 += u64::from(ok);
                tally.1 += 1;
            }
        }
    }
    let mut asr_noise: Vec<Tally> = stats
        .systems
        .iter()
        .filter_map(|s| asr.get(s).map(|&(c, n)| (s, c, n)))
        .map(|(s, correct, judged)| Tally {
            system: s.clone(),
            correct,
            judged,
            rate: (judged > 0).then(|| correct as f64 / judged as f64),
        })
        .collect();
    asr_noise.dedup();
    Ok(JudgeReport { items: set.items.len(), stats, error_categories, rules, asr_noise })
}

impl JudgeReport {
    /// A plain-text summary: Table 4, the tests and the error categories as `shopkeeper stats`
    /// prints them, then the ASR-noise accuracy.
    pub fn text(&self) -> String {
        let mut out = crate::stats::render(&self.stats);
        if !self.asr_noise.is_empty() {
            out.push_str("\nCustomer turns with speech-recognition errors\n");
            for t in &self.asr_noise {
                let rate = t.rate.map_or("-".to_owned(), |r| format!("{:.0} %", 100.0 * r));
                out.push_str(&format!(
                    "  {}: {}/{} correct ({rate})\n",
                    t.system, t.correct, t.judged
                ));
            }
        }
        out
    }
}
