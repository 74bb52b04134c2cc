//! The statistics report as data: the JSON of `shopkeeper stats --json` and what the
//! workbench's results page renders. A statistic that cannot be computed is `None` (JSON null)
//! with its row's `reason` saying why; no NaN or infinity ever reaches these structs.

use serde::{Deserialize, Serialize};

use super::agreement::Band;
use super::labels::Subset;

/// Everything `analyse` computes from one label set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The evaluator whose labels the rates and system comparisons use.
    pub primary_evaluator: String,
    /// Systems in report order: proposed, baseline, coreqa, then the rest by name.
    pub systems: Vec<String>,
    /// Evaluators by name.
    pub evaluators: Vec<String>,
    /// Label rows read, and how many of them were `cannot_judge` (excluded everywhere).
    pub labels: u64,
    pub cannot_judge: u64,
    pub rates: Vec<RateRow>,
    pub comparisons: Vec<Comparison>,
    pub cochran_q: Vec<CochranRow>,
    pub agreement: Vec<AgreementRow>,
    /// Fleiss' kappa over the units every evaluator judged (more than two evaluators only).
    pub fleiss_kappa: Option<f64>,
    pub fleiss_units: u64,
    pub fleiss_reason: Option<String>,
    /// Krippendorff's alpha (nominal) over all units (more than two evaluators only);
    /// `krippendorff_units` counts the units with two or more judgements.
    pub krippendorff_alpha: Option<f64>,
    pub krippendorff_units: u64,
    pub krippendorff_reason: Option<String>,
    pub errors: Vec<ErrorShare>,
    /// Caveats a reader must see (small agreement samples).
    pub warnings: Vec<String>,
    /// Which test each field is, in words and as the reference library call.
    pub methods: Methods,
}

/// One system's correctness on one subset (a cell of Table 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateRow {
    pub system: String,
    pub subset: Subset,
    pub correct: u64,
    pub judged: u64,
    pub rate: Option<f64>,
    pub wilson_low: Option<f64>,
    pub wilson_high: Option<f64>,
    pub reason: Option<String>,
}

/// System `a` against system `b` on one subset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub subset: Subset,
    /// Pooled judgements of both systems (the paper's N).
    pub n: u64,
    pub a_correct: u64,
    pub a_judged: u64,
    pub b_correct: u64,
    pub b_judged: u64,
    /// Pearson chi-square without continuity correction (the paper's test) and its p.
    pub chi2: Option<f64>,
    pub p: Option<f64>,
    pub chi2_yates: Option<f64>,
    pub p_yates: Option<f64>,
    /// Signed φ: positive when `a` has the higher rate.
    pub phi: Option<f64>,
    /// Items both systems have judged, and the discordant ones among them.
    pub pairs: u64,
    pub only_a_correct: u64,
    pub only_b_correct: u64,
    pub mcnemar_exact_p: Option<f64>,
    pub mcnemar_chi2: Option<f64>,
    pub mcnemar_p: Option<f64>,
    /// Holm-adjusted `p` over every comparison in the report with a defined `p`.
    pub p_holm: Option<f64>,
    /// Holm-adjusted `mcnemar_exact_p` over every comparison with one.
    pub mcnemar_exact_p_holm: Option<f64>,
    /// `χ²(1, N = 912) = 151.84, p < .001` for the uncorrected test.
    pub apa: Option<String>,
    pub reason: Option<String>,
}

/// Cochran's Q across all systems on one subset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CochranRow {
    pub subset: Subset,
    pub q: Option<f64>,
    pub df: Option<u64>,
    pub p: Option<f64>,
    /// Items judged for every system.
    pub items: u64,
    pub apa: Option<String>,
    pub reason: Option<String>,
}

/// Cohen's kappa between two evaluators on the (item, system) units both judged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgreementRow {
    pub a: String,
    pub b: String,
    pub units: u64,
    pub kappa: Option<f64>,
    pub se: Option<f64>,
    pub ci_low: Option<f64>,
    pub ci_high: Option<f64>,
    pub band: Option<Band>,
    /// `κ = .67`.
    pub apa: Option<String>,
    pub warning: Option<String>,
    pub reason: Option<String>,
}

/// How many of a system's incorrect labels carry an error category, and their share.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorShare {
    pub system: String,
    /// The evaluator's category, or `uncategorised` when left empty.
    pub category: String,
    pub count: u64,
    pub share: f64,
}

/// The name of each statistic's test, for readers and for the methods section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Methods {
    pub rates: String,
    pub chi2: String,
    pub chi2_yates: String,
    pub phi: String,
    pub mcnemar: String,
    pub p_holm: String,
    pub cochran_q: String,
    pub kappa: String,
    pub fleiss_kappa: String,
    pub krippendorff_alpha: String,
}

impl Default for Methods {
    fn default() -> Methods {
        let s = str::to_owned;
        Methods {
            rates: s("correct / judged of the primary evaluator; Wilson score 95 % interval \
                      (statsmodels proportion_confint, method=\"wilson\")"),
            chi2: s("Pearson chi-square on the 2x2 system x correct table of pooled judgements, \
                     without continuity correction, as in the paper (scipy chi2_contingency, \
                     correction=False)"),
            chi2_yates: s("the same with Yates' continuity correction (scipy chi2_contingency, \
                           correction=True)"),
            phi: s("phi = sign(ad - bc) * sqrt(chi2 / n), uncorrected chi2; positive when a has \
                    the higher rate"),
            mcnemar: s("McNemar's test on the items both systems judged: exact two-sided \
                        binomial p, and the continuity-corrected chi-square (|b - c| - 1)^2 / \
                        (b + c) (statsmodels mcnemar)"),
            p_holm: s("Holm step-down adjustment over every comparison in the report \
                       (statsmodels multipletests, method=\"holm\")"),
            cochran_q: s("Cochran's Q across all systems on the items judged for every system \
                          (statsmodels cochrans_q)"),
            kappa: s("Cohen's kappa on the (item, system) units both evaluators judged \
                      (sklearn cohen_kappa_score); SE: asymptotic standard error of Fleiss, \
                      Cohen & Everitt (1969), not assuming kappa = 0 (statsmodels cohens_kappa \
                      std_kappa); 95 % CI kappa +/- 1.96 SE; Landis & Koch (1977) band"),
            fleiss_kappa: s("Fleiss' kappa on the units every evaluator judged (statsmodels \
                             fleiss_kappa, method=\"fleiss\")"),
            krippendorff_alpha: s("Krippendorff's alpha, nominal, on all units with missing \
                                   judgements allowed (krippendorff.alpha)"),
        }
    }
}
