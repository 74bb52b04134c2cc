//! The reproduction's report: Table 4 on all test turns and on the paper's human-evaluation
//! subset (the judge's labels, with the paper's human figures beside), the chi-square, McNemar
//! and Wilson statistics of `learn::stats`, what each error category costs, the accuracy on
//! customer turns with ASR noise, the spread over folds and the behaviour on empty cells.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::causes::{InformationErrors, information_errors};
use super::{ReproduceError, Settings};
use crate::evalset::EvalSet;
use crate::judge::{JudgeReport, judge_report};
use crate::stats::{Subset, Verdict};
use crate::train::Prediction;

/// The paper's Table 4 (human evaluator, 456 judged turns): (system, overall, provides
/// information, other) in percent.
pub const PAPER_TABLE_4: [(&str, f64, f64, f64); 3] =
    [("proposed", 90.0, 86.0, 94.0), ("baseline", 53.0, 10.0, 94.0), ("coreqa", 37.0, 3.0, 70.0)];

/// The paper's accuracy of the proposed system on customer utterances with ASR errors (§5.6).
pub const PAPER_ASR_ACCURACY: f64 = 82.0;

/// One system's rate on one subset of one fold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FoldRate {
    pub fold: usize,
    pub system: String,
    pub subset: Subset,
    pub correct: u64,
    pub judged: u64,
    pub rate: Option<f64>,
}

/// The spread of a system's per-fold rates on one subset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub system: String,
    pub subset: Subset,
    pub folds: usize,
    pub mean: f64,
    /// Sample standard deviation (0 with one fold).
    pub sd: f64,
    pub min: f64,
    pub max: f64,
}

/// How a system behaves where the customer asks about an empty cell (the database has no
/// information; the simulated shopkeeper says NOT SURE) and where it has the information.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HasInformation {
    pub system: String,
    pub empty_judged: u64,
    pub empty_correct: u64,
    /// Incorrect outputs on empty cells judged as copied from an empty cell.
    pub empty_copied: u64,
    pub filled_judged: u64,
    pub filled_correct: u64,
    /// Prediction rows whose copy step hit an empty cell (proposed only; all test turns).
    pub copied_empty_rows: u64,
}

/// What one error category costs a system: its incorrect verdicts, their share of the errors,
/// and the percentage points of overall accuracy they take.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorCost {
    pub system: String,
    pub category: String,
    pub count: u64,
    pub share_of_errors: f64,
    pub accuracy_points: f64,
}

/// `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reproduction {
    pub data: String,
    pub settings: Settings,
    /// Folds asked for whose predictions of every system in `settings.systems` are not there
    /// yet (`--report-only`); the report covers `settings.folds` only.
    #[serde(default)]
    pub missing_folds: Vec<usize>,
    pub prediction_files: Vec<PathBuf>,
    pub all_turns: JudgeReport,
    pub human_subset: JudgeReport,
    pub error_costs: Vec<ErrorCost>,
    pub per_fold: Vec<FoldRate>,
    pub spread: Vec<Spread>,
    pub has_information: Vec<HasInformation>,
    /// The proposed system's information errors traced to their causes (`causes`).
    #[serde(default)]
    pub information_errors: Vec<InformationErrors>,
    /// Each run's training time from its `curve.csv` (`timing`).
    #[serde(default)]
    pub training: Vec<super::timing::TrainingTime>,
}

fn costs(report: &JudgeReport) -> Vec<ErrorCost> {
    let mut out = Vec::new();
    for (system, categories) in &report.error_categories {
        let errors: u64 = categories.values().sum();
        let judged = report
            .stats
            .rates
            .iter()
            .find(|r| &r.system == system && r.subset == Subset::Overall)
            .map_or(0, |r| r.judged);
        let mut rows: Vec<ErrorCost> = categories
            .iter()
            .map(|(category, &count)| ErrorCost {
                system: system.clone(),
                category: category.clone(),
                count,
                share_of_errors: count as f64 / errors.max(1) as f64,
                accuracy_points: 100.0 * count as f64 / judged.max(1) as f64,
            })
            .collect();
        rows.sort_by(|a, b| b.count.cmp(&a.count).then(a.category.cmp(&b.category)));
        out.extend(rows);
    }
    out
}

fn spread(per_fold: &[FoldRate]) -> Vec<Spread> {
    let mut groups: BTreeMap<(String, Subset), Vec<f64>> = BTreeMap::new();
    for r in per_fold {
        if let Some(rate) = r.rate {
            groups.entry((r.system.clone(), r.subset)).or_default().push(rate);
        }
    }
    groups
        .into_iter()
        .map(|((system, subset), rates)| {
            let n = rates.len() as f64;
            let mean = rates.iter().sum::<f64>() / n;
            let var = if rates.len() > 1 {
                rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)
            } else {
                0.0
            };
            Spread {
                system,
                subset,
                folds: rates.len(),
                mean,
                sd: var.sqrt(),
                min: rates.iter().copied().fold(f64::INFINITY, f64::min),
                max: rates.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            }
        })
        .collect()
}

fn has_information(set: &EvalSet, predictions: &[&Prediction]) -> Vec<HasInformation> {
    let mut rows: Vec<HasInformation> = Vec::new();
    for system in set.systems() {
        let mut row = HasInformation {
            system: system.clone(),
            empty_judged: 0,
            empty_correct: 0,
            empty_copied: 0,
            filled_judged: 0,
            filled_correct: 0,
            copied_empty_rows: predictions
                .iter()
                .filter(|p| p.system.name() == system && !p.copied_empty.is_empty())
                .count() as u64,
        };
        for item in &set.items {
            let Some(has) = item.truth.database_has_info else { continue };
            let Some(j) =
                item.outputs.iter().find(|o| o.system == system).and_then(|o| o.judgement.as_ref())
            else {
                continue;
            };
            let Some(ok) = j.verdict.judged() else { continue };
            if has {
                row.filled_judged += 1;
                row.filled_correct += u64::from(ok);
            } else {
                row.empty_judged += 1;
                row.empty_correct += u64::from(ok);
                row.empty_copied += u64::from(
                    j.verdict == Verdict::Incorrect
                        && j.category.as_deref() == Some("copied_from_empty_database_cell"),
                );
            }
        }
        rows.push(row);
    }
    rows
}

impl Reproduction {
    pub fn new(
        data: &Path,
        settings: &Settings,
        set: &EvalSet,
        human: &EvalSet,
        per_fold: &[(usize, JudgeReport)],
        files: &[(PathBuf, Vec<Prediction>)],
    ) -> Result<Reproduction, ReproduceError> {
        let all_turns = judge_report(set)?;
        let human_subset = judge_report(human)?;
        let per_fold: Vec<FoldRate> = per_fold
            .iter()
            .flat_map(|(fold, report)| {
                report.stats.rates.iter().map(move |r| FoldRate {
                    fold: *fold,
                    system: r.system.clone(),
                    subset: r.subset,
                    correct: r.correct,
                    judged: r.judged,
                    rate: r.rate,
                })
            })
            .collect();
        let predictions: Vec<&Prediction> = files.iter().flat_map(|(_, p)| p).collect();
        Ok(Reproduction {
            data: data.display().to_string(),
            settings: settings.clone(),
            missing_folds: Vec::new(),
            prediction_files: files.iter().map(|(p, _)| p.clone()).collect(),
            error_costs: costs(&all_turns),
            spread: spread(&per_fold),
            has_information: has_information(set, &predictions),
            information_errors: information_errors(set, &predictions),
            training: Vec::new(),
            all_turns,
            human_subset,
            per_fold,
        })
    }

    /// `report.md`.
    pub fn markdown(&self) -> String {
        let mut md = String::new();
        let s = &self.settings;
        let _ = writeln!(md, "# Reproduction of Table 4 (automatic judge)\n");
        let _ = writeln!(
            md,
            "Data `{}`; protocol **{}**; folds {:?}; {} epochs{} at learning rate {}{}, batch {}, \
             {} hidden units, GRU layers {}, batches {}, has-information {}, input {}, {} kept{}. Every label below is the \
             automatic judge's (`learn::judge`), not a person's; the paper's figures are its \
             human evaluator's.\n",
            self.data,
            s.protocol(),
            s.folds,
            s.train.epochs,
            s.epochs_of.iter().map(|(k, n)| format!(" ({k}: {n})")).collect::<String>(),
            s.train.learning_rate,
            s.learning_rate_of.iter().map(|(k, r)| format!(" ({k}: {r})")).collect::<String>(),
            s.train.batch_size,
            s.hidden,
            match s.train.encoding {
                crate::nets::Encoding::Concatenate => "concatenated",
                crate::nets::Encoding::Sum => "summed",
            },
            s.train.order.name(),
            s.train.has_information.name(),
            match s.train.window {
                Some(w) => format!("the last {w} turns (batches count turns)"),
                None => "the whole interaction (batches count interactions)".to_owned(),
            },
            match s.train.keep {
                crate::train::Keep::LowestValidation => "lowest-validation-loss epoch",
                crate::train::Keep::Last => "last epoch",
            },
            match s.train.seed {
                0 => String::new(),
                seed => format!(", training seed {seed}"),
            },
        );
        if !self.missing_folds.is_empty() {
            let _ = writeln!(
                md,
                "**Incomplete:** folds {:?} have no predictions yet of every system reported \
                 ({}); this report covers folds {:?} only.\n",
                self.missing_folds,
                s.systems.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
                s.folds
            );
        }
        table_4(&mut md, "All test turns of the folds", &self.all_turns);
        table_4(
            &mut md,
            "The paper's human-evaluation subset (first 3 interactions of each test database)",
            &self.human_subset,
        );
        statistics(&mut md, &self.all_turns);
        let _ = writeln!(md, "## What the errors cost (all test turns)\n");
        let _ = writeln!(md, "| system | category | errors | share of errors | accuracy points |");
        let _ = writeln!(md, "|---|---|---:|---:|---:|");
        for c in &self.error_costs {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.0} % | {:.1} |",
                c.system,
                c.category,
                c.count,
                100.0 * c.share_of_errors,
                c.accuracy_points
            );
        }
        let _ = writeln!(md, "\n## Customer turns with ASR noise\n");
        let _ = writeln!(
            md,
            "Paper (§5.6): the proposed system answered {PAPER_ASR_ACCURACY:.0} % of them correctly.\n"
        );
        let _ = writeln!(md, "| turns | system | correct | judged | rate |");
        let _ = writeln!(md, "|---|---|---:|---:|---:|");
        for (turns, report) in [("all", &self.all_turns), ("human subset", &self.human_subset)] {
            for t in &report.asr_noise {
                let rate = percent(t.rate);
                let _ = writeln!(
                    md,
                    "| {turns} | {} | {} | {} | {rate} |",
                    t.system, t.correct, t.judged
                );
            }
        }
        let _ = writeln!(md, "\n## Spread over folds\n");
        let _ = writeln!(md, "| system | subset | folds | mean | sd | min | max |");
        let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|");
        for sp in &self.spread {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.1} % | {:.1} | {:.1} % | {:.1} % |",
                sp.system,
                sp.subset.name(),
                sp.folds,
                100.0 * sp.mean,
                100.0 * sp.sd,
                100.0 * sp.min,
                100.0 * sp.max
            );
        }
        let _ = writeln!(md, "\n## Empty cells and has-information\n");
        let _ = writeln!(
            md,
            "Turns about an attribute: where the database has no information (the shopkeeper \
             should say NOT SURE) and where it has.\n"
        );
        let _ = writeln!(
            md,
            "| system | empty: correct / judged | empty: copied from empty cell | filled: correct / judged | prediction rows copying an empty cell |"
        );
        let _ = writeln!(md, "|---|---:|---:|---:|---:|");
        for h in &self.has_information {
            let _ = writeln!(
                md,
                "| {} | {} / {} | {} | {} / {} | {} |",
                h.system,
                h.empty_correct,
                h.empty_judged,
                h.empty_copied,
                h.filled_correct,
                h.filled_judged,
                h.copied_empty_rows
            );
        }
        super::causes::markdown(&mut md, &self.information_errors);
        super::timing::markdown(&mut md, &self.training);
        md
    }
}

fn percent(rate: Option<f64>) -> String {
    rate.map_or("–".to_owned(), |r| format!("{:.0} %", 100.0 * r))
}

fn table_4(md: &mut String, title: &str, report: &JudgeReport) {
    let _ = writeln!(md, "## {title}\n");
    let _ = writeln!(
        md,
        "{} items. Correct / judged (rate, Wilson 95 % interval); paper's human evaluator in \
         brackets.\n",
        report.items
    );
    let _ = writeln!(md, "| system | overall | provides information | other |");
    let _ = writeln!(md, "|---|---:|---:|---:|");
    for system in &report.stats.systems {
        let paper = PAPER_TABLE_4.iter().find(|p| p.0 == system);
        let mut row = format!("| {system} |");
        for (k, subset) in Subset::ALL.into_iter().enumerate() {
            let cell = report
                .stats
                .rates
                .iter()
                .find(|r| &r.system == system && r.subset == subset)
                .map_or("–".to_owned(), |r| match (r.rate, r.wilson_low, r.wilson_high) {
                    (Some(rate), Some(lo), Some(hi)) => format!(
                        "{}/{} ({:.0} %, {:.0}–{:.0})",
                        r.correct,
                        r.judged,
                        100.0 * rate,
                        100.0 * lo,
                        100.0 * hi
                    ),
                    _ => format!("{}/{}", r.correct, r.judged),
                });
            let paper = paper.map(|p| [p.1, p.2, p.3][k]);
            let paper = paper.map_or(String::new(), |p| format!(" [{p:.0} %]"));
            let _ = write!(row, " {cell}{paper} |");
        }
        let _ = writeln!(md, "{row}");
    }
    let _ = writeln!(md);
}

fn statistics(md: &mut String, report: &JudgeReport) {
    let _ = writeln!(md, "## Tests on the judge's labels (all test turns)\n");
    let _ = writeln!(
        md,
        "Pearson chi-square without continuity correction as in the paper; McNemar's exact test \
         on the paired items; Holm-adjusted p over all comparisons.\n"
    );
    let _ = writeln!(
        md,
        "| comparison | subset | chi-square (paper's test) | McNemar exact p | Holm p |"
    );
    let _ = writeln!(md, "|---|---|---|---:|---:|");
    for c in &report.stats.comparisons {
        let p = |x: Option<f64>| x.map_or("–".to_owned(), crate::stats::apa::p_value);
        let _ = writeln!(
            md,
            "| {} vs {} | {} | {} | {} | {} |",
            c.a,
            c.b,
            c.subset.name(),
            c.apa.clone().unwrap_or_else(|| c.reason.clone().unwrap_or_default()),
            p(c.mcnemar_exact_p),
            p(c.p_holm)
        );
    }
    for q in &report.stats.cochran_q {
        if let Some(apa) = &q.apa {
            let _ = writeln!(md, "\nCochran's Q ({}): {apa}", q.subset.name());
        }
    }
    let _ = writeln!(md);
}
