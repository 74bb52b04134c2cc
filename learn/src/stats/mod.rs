//! The statistics of the human evaluation (paper §5.3–5.4): Table 4's rates and chi-square
//! tests, paired tests, inter-rater agreement and error breakdowns, computed from a labels CSV
//! or the workbench's stored labels. Every number the workbench and the reproduction report
//! show comes from here.
//!
//! A key design decision is that each statistic reproduces one named scipy / statsmodels /
//! scikit-learn / krippendorff function exactly (fixtures/stats/ holds their reference values
//! and the script that computed them), and that a statistic that is undefined on its input is
//! `None` with a reason rather than NaN. The maths is pure; only [`LabelSet::load`] reads files.

pub mod agreement;
pub mod analysis;
pub mod apa;
pub mod contingency;
pub mod formula;
pub mod labels;
pub mod rates;
pub mod report;
pub mod table;

#[cfg(test)]
mod malformed;
#[cfg(test)]
mod reference;

pub use analysis::{AnalysisError, analyse};
pub use labels::{ADJUDICATED, Label, LabelSet, LabelsError, Subset, Verdict};
pub use report::Report;
pub use table::render;

/// Why a statistic has no value on the given input (e.g. "no discordant pairs").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Undefined(pub &'static str);

impl std::fmt::Display for Undefined {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}
