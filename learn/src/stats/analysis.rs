//! From a label set to a [`Report`]: picks the primary evaluator, groups judgements by system,
//! subset, item and evaluator, and calls the tests. The grouping rules are stated once, in
//! fixtures/stats/make_fixtures.py, whose reference values this must reproduce.

use std::collections::{BTreeMap, BTreeSet};

use super::agreement::{self, Band};
use super::contingency::{self, Paired, TwoByTwo};
use super::labels::{ADJUDICATED, LabelSet, Subset, Verdict};
use super::rates::{self, z_95};
use super::report::{AgreementRow, CochranRow, Comparison, ErrorShare, Methods, RateRow, Report};
use super::{Undefined, apa};

/// The paper's systems, in the order of its Table 4 comparisons.
pub const PAPER_SYSTEMS: [&str; 3] = ["proposed", "baseline", "coreqa"];

/// Agreement on fewer units than this draws a warning.
pub const MIN_AGREEMENT_UNITS: u64 = 30;

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AnalysisError {
    #[error("no labels to analyse")]
    NoLabels,
    #[error("--evaluator: no labels by `{name}` (evaluators: {known})")]
    UnknownEvaluator { name: String, known: String },
}

/// (item, system) → correct, for one evaluator's judged labels.
type Judgements<'a> = BTreeMap<(&'a str, &'a str), bool>;

/// Computes every statistic. `evaluator` picks the primary evaluator; by default it is the
/// one with the most label rows (ties: the first by name).
pub fn analyse(set: &LabelSet, evaluator: Option<&str>) -> Result<Report, AnalysisError> {
    let labels = set.labels();
    let mut rows_by: BTreeMap<&str, u64> = BTreeMap::new();
    for label in labels {
        *rows_by.entry(&label.evaluator).or_default() += 1;
    }
    let evaluators: Vec<String> = rows_by.keys().map(|e| e.to_string()).collect();
    let primary = match evaluator {
        Some(name) if rows_by.contains_key(name) => name,
        Some(name) => {
            return Err(AnalysisError::UnknownEvaluator {
                name: name.to_owned(),
                known: evaluators.join(", "),
            });
        }
        // max_by_key keeps the last maximum; iterate names in reverse so ties pick the first.
        None => rows_by
            .iter()
            .rev()
            .max_by_key(|(_, n)| **n)
            .map(|(e, _)| *e)
            .ok_or(AnalysisError::NoLabels)?,
    };
    let systems = order_systems(labels.iter().map(|l| l.system.as_str()));
    let subset_of: BTreeMap<&str, Subset> =
        labels.iter().map(|l| (l.item_id.as_str(), l.subset)).collect();
    let mut by_evaluator: BTreeMap<&str, Judgements> = BTreeMap::new();
    for label in labels {
        if let Some(correct) = label.verdict.judged() {
            by_evaluator
                .entry(&label.evaluator)
                .or_default()
                .insert((&label.item_id, &label.system), correct);
        }
    }
    let empty = Judgements::new();
    let mine = by_evaluator.get(primary).unwrap_or(&empty);
    let in_subset = |item: &str, subset: Subset| subset.contains(subset_of[item]);
    let z = z_95();

    let mut rates = Vec::new();
    for system in &systems {
        for subset in Subset::ALL {
            let (correct, judged) = tally(mine, system, |i| in_subset(i, subset));
            let (rate, reason) = split(rates::wilson(correct, judged, z));
            rates.push(RateRow {
                system: system.clone(),
                subset,
                correct,
                judged,
                rate: rate.map(|r| r.rate),
                wilson_low: rate.map(|r| r.low),
                wilson_high: rate.map(|r| r.high),
                reason,
            });
        }
    }

    let mut comparisons = Vec::new();
    for subset in Subset::ALL {
        for (i, a) in systems.iter().enumerate() {
            for b in &systems[i + 1..] {
                comparisons.push(compare(mine, a, b, subset, &|item| in_subset(item, subset)));
            }
        }
    }
    adjust(&mut comparisons, |c| c.p, |c, p| c.p_holm = Some(p));
    adjust(&mut comparisons, |c| c.mcnemar_exact_p, |c, p| c.mcnemar_exact_p_holm = Some(p));

    let cochran_q = Subset::ALL
        .into_iter()
        .map(|subset| {
            let items: BTreeSet<&str> =
                mine.keys().map(|(i, _)| *i).filter(|i| in_subset(i, subset)).collect();
            let rows: Vec<Vec<bool>> = items
                .into_iter()
                .filter_map(|i| {
                    systems.iter().map(|s| mine.get(&(i, s.as_str())).copied()).collect()
                })
                .collect();
            let (q, reason) = split(contingency::cochran_q(&rows));
            CochranRow {
                subset,
                q: q.map(|q| q.statistic),
                df: (systems.len() > 1).then(|| systems.len() as u64 - 1),
                p: q.map(|q| q.p),
                items: rows.len() as u64,
                apa: q.map(|q| {
                    format!(
                        "Q({}, N = {}) = {:.2}, {}",
                        q.df,
                        rows.len(),
                        q.statistic,
                        apa::p_value(q.p)
                    )
                }),
                reason,
            }
        })
        .collect();

    // Agreement is between raters: the adjudicated labels are derived from theirs.
    let raters: Vec<&String> = evaluators.iter().filter(|e| *e != ADJUDICATED).collect();
    by_evaluator.remove(ADJUDICATED);
    let mut warnings = Vec::new();
    let mut agreement = Vec::new();
    for (i, a) in raters.iter().enumerate() {
        for b in &raters[i + 1..] {
            let row = agree(
                by_evaluator.get(a.as_str()).unwrap_or(&empty),
                by_evaluator.get(b.as_str()).unwrap_or(&empty),
                a,
                b,
                z,
            );
            warnings.extend(row.warning.clone());
            agreement.push(row);
        }
    }
    let many = raters.len() > 2;
    let units = unit_counts(&by_evaluator);
    let complete: Vec<Vec<u64>> = units
        .values()
        .filter(|c| many && c.iter().sum::<u64>() == raters.len() as u64)
        .cloned()
        .collect();
    let pairable = units.values().filter(|c| many && c.iter().sum::<u64>() >= 2).count();
    let too_few = Err(Undefined("needs more than two evaluators"));
    let (fleiss_kappa, fleiss_reason) =
        split(if many { agreement::fleiss(&complete) } else { too_few });
    let counts: Vec<Vec<u64>> = units.into_values().collect();
    let (krippendorff_alpha, krippendorff_reason) =
        split(if many { agreement::krippendorff_nominal(&counts) } else { too_few });

    Ok(Report {
        primary_evaluator: primary.to_owned(),
        errors: error_shares(set, primary, &systems),
        systems,
        evaluators,
        labels: labels.len() as u64,
        cannot_judge: labels.iter().filter(|l| l.verdict == Verdict::CannotJudge).count() as u64,
        rates,
        comparisons,
        cochran_q,
        agreement,
        fleiss_kappa,
        fleiss_units: complete.len() as u64,
        fleiss_reason,
        krippendorff_alpha,
        krippendorff_units: pairable as u64,
        krippendorff_reason,
        warnings,
        methods: Methods::default(),
    })
}

/// The paper's systems first, in its order, then any others by name.
pub fn order_systems<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let names: BTreeSet<&str> = names.into_iter().collect();
    let known = PAPER_SYSTEMS.iter().copied().filter(|s| names.contains(s));
    let rest = names.iter().copied().filter(|s| !PAPER_SYSTEMS.contains(s));
    known.chain(rest).map(str::to_owned).collect()
}

fn tally(judgements: &Judgements, system: &str, keep: impl Fn(&str) -> bool) -> (u64, u64) {
    let mut correct = 0;
    let mut judged = 0;
    for (&(item, s), &ok) in judgements {
        if s == system && keep(item) {
            judged += 1;
            correct += u64::from(ok);
        }
    }
    (correct, judged)
}

fn compare(
    mine: &Judgements,
    a: &str,
    b: &str,
    subset: Subset,
    keep: &dyn Fn(&str) -> bool,
) -> Comparison {
    let (a_correct, a_judged) = tally(mine, a, keep);
    let (b_correct, b_judged) = tally(mine, b, keep);
    let table = TwoByTwo {
        a_correct,
        a_incorrect: a_judged - a_correct,
        b_correct,
        b_incorrect: b_judged - b_correct,
    };
    let mut paired = Paired::default();
    for (&(item, s), &x) in mine {
        if s != a || !keep(item) {
            continue;
        }
        let Some(&y) = mine.get(&(item, b)) else { continue };
        match (x, y) {
            (true, true) => paired.both_correct += 1,
            (true, false) => paired.only_a += 1,
            (false, true) => paired.only_b += 1,
            (false, false) => paired.both_incorrect += 1,
        }
    }
    let mut reasons = Vec::new();
    let (plain, r1) = split(contingency::pearson(&table, false));
    let (yates, _) = split(contingency::pearson(&table, true));
    let (phi, _) = split(contingency::phi(&table));
    let (exact, r2) = split(contingency::mcnemar_exact(&paired));
    let (corrected, r3) = split(contingency::mcnemar_corrected(&paired));
    reasons.extend(r1.map(|r| format!("chi-square: {r}")));
    reasons.extend(r2.or(r3).map(|r| format!("McNemar: {r}")));
    Comparison {
        a: a.to_owned(),
        b: b.to_owned(),
        subset,
        n: table.n(),
        a_correct,
        a_judged,
        b_correct,
        b_judged,
        chi2: plain.map(|c| c.statistic),
        p: plain.map(|c| c.p),
        chi2_yates: yates.map(|c| c.statistic),
        p_yates: yates.map(|c| c.p),
        phi,
        pairs: paired.pairs(),
        only_a_correct: paired.only_a,
        only_b_correct: paired.only_b,
        mcnemar_exact_p: exact,
        mcnemar_chi2: corrected.map(|c| c.statistic),
        mcnemar_p: corrected.map(|c| c.p),
        p_holm: None,
        mcnemar_exact_p_holm: None,
        apa: plain.map(|c| apa::chi_square(c.df, table.n(), c.statistic, c.p)),
        reason: (!reasons.is_empty()).then(|| reasons.join("; ")),
    }
}

/// Holm-adjusts the p-values `get` returns over the comparisons that have one.
fn adjust(
    rows: &mut [Comparison],
    get: fn(&Comparison) -> Option<f64>,
    set: fn(&mut Comparison, f64),
) {
    let defined: Vec<usize> = (0..rows.len()).filter(|&i| get(&rows[i]).is_some()).collect();
    let p: Vec<f64> = defined.iter().filter_map(|&i| get(&rows[i])).collect();
    for (&i, adjusted) in defined.iter().zip(contingency::holm(&p)) {
        set(&mut rows[i], adjusted);
    }
}

fn agree(x: &Judgements, y: &Judgements, a: &str, b: &str, z: f64) -> AgreementRow {
    // Rows: a's category, columns: b's; category 0 = correct, 1 = incorrect.
    let mut table = vec![vec![0u64; 2]; 2];
    let mut units = 0;
    for (unit, &p) in x {
        if let Some(&q) = y.get(unit) {
            table[usize::from(!p)][usize::from(!q)] += 1;
            units += 1;
        }
    }
    let (kappa, reason) = split(agreement::cohen(&table, z));
    let warning = (units < MIN_AGREEMENT_UNITS).then(|| {
        format!(
            "agreement between {a} and {b} rests on {units} units (fewer than \
                 {MIN_AGREEMENT_UNITS}); treat kappa as unreliable"
        )
    });
    AgreementRow {
        a: a.to_owned(),
        b: b.to_owned(),
        units,
        kappa: kappa.map(|k| k.kappa),
        se: kappa.map(|k| k.se),
        ci_low: kappa.map(|k| k.ci_low),
        ci_high: kappa.map(|k| k.ci_high),
        band: kappa.map(|k| Band::of(k.kappa)),
        apa: kappa.map(|k| apa::kappa(k.kappa)),
        warning,
        reason,
    }
}

/// (item, system) → [correct, incorrect] judgements over all evaluators.
fn unit_counts<'a>(
    by_evaluator: &BTreeMap<&str, Judgements<'a>>,
) -> BTreeMap<(&'a str, &'a str), Vec<u64>> {
    let mut units: BTreeMap<(&str, &str), Vec<u64>> = BTreeMap::new();
    for judgements in by_evaluator.values() {
        for (&unit, &ok) in judgements {
            units.entry(unit).or_insert_with(|| vec![0, 0])[usize::from(!ok)] += 1;
        }
    }
    units
}

fn error_shares(set: &LabelSet, primary: &str, systems: &[String]) -> Vec<ErrorShare> {
    let mut shares = Vec::new();
    for system in systems {
        let mut tally: BTreeMap<&str, u64> = BTreeMap::new();
        for label in set.labels().iter().filter(|l| {
            l.evaluator == primary && &l.system == system && l.verdict == Verdict::Incorrect
        }) {
            *tally
                .entry(label.error_category.as_deref().unwrap_or("uncategorised"))
                .or_default() += 1;
        }
        let total: u64 = tally.values().sum();
        let mut rows: Vec<(&str, u64)> = tally.into_iter().collect();
        rows.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(y.0)));
        shares.extend(rows.into_iter().map(|(category, count)| ErrorShare {
            system: system.clone(),
            category: category.to_owned(),
            count,
            share: count as f64 / total as f64,
        }));
    }
    shares
}

/// A statistic's value, or `None` with the reason it is undefined.
fn split<T>(result: Result<T, Undefined>) -> (Option<T>, Option<String>) {
    match result {
        Ok(value) => (Some(value), None),
        Err(Undefined(reason)) => (None, Some(reason.to_owned())),
    }
}
