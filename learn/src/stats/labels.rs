//! The labels CSV (DESIGN.md, "Labels CSV"): one row per human judgement of one system's
//! predicted action. Parsed and validated here, so the statistics only ever see a well-formed
//! [`LabelSet`]: known subsets and labels, one label per (item, system, evaluator).

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The columns a labels CSV must have; the export's other columns are optional and ignored.
pub const REQUIRED_COLUMNS: [&str; 5] = ["item_id", "subset", "system", "evaluator", "label"];

/// The evaluator name of a study's adjudicated labels: a researcher's decision on units the
/// evaluators disagreed on, over the primary evaluator's labels elsewhere. Derived from the
/// raters, so it is reported like an evaluator but never counted as a rater in agreement.
pub const ADJUDICATED: &str = "adjudicated";

/// The paper's action subsets (§5.3): `Overall` is their union and never appears in a label.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Subset {
    Overall,
    ProvidesInformation,
    Other,
}

impl Subset {
    /// The order of Table 4's columns.
    pub const ALL: [Subset; 3] = [Subset::Overall, Subset::ProvidesInformation, Subset::Other];

    pub fn name(self) -> &'static str {
        match self {
            Subset::Overall => "overall",
            Subset::ProvidesInformation => "provides_information",
            Subset::Other => "other",
        }
    }

    /// The subset a label row may name (`overall` is not one).
    pub fn from_label(name: &str) -> Option<Subset> {
        match name {
            "provides_information" => Some(Subset::ProvidesInformation),
            "other" => Some(Subset::Other),
            _ => None,
        }
    }

    /// Whether an item of subset `item` counts towards this subset.
    pub fn contains(self, item: Subset) -> bool {
        self == Subset::Overall || self == item
    }
}

/// An evaluator's judgement of one predicted action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Correct,
    Incorrect,
    /// Excluded from every statistic (the paper excluded 0.5 % of instances).
    CannotJudge,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Correct => "correct",
            Verdict::Incorrect => "incorrect",
            Verdict::CannotJudge => "cannot_judge",
        }
    }

    pub fn from_name(name: &str) -> Option<Verdict> {
        match name {
            "correct" => Some(Verdict::Correct),
            "incorrect" => Some(Verdict::Incorrect),
            "cannot_judge" => Some(Verdict::CannotJudge),
            _ => None,
        }
    }

    /// `Some(true)` for correct, `Some(false)` for incorrect, `None` when not judged.
    pub fn judged(self) -> Option<bool> {
        match self {
            Verdict::Correct => Some(true),
            Verdict::Incorrect => Some(false),
            Verdict::CannotJudge => None,
        }
    }
}

/// One label: `evaluator`'s verdict on `system`'s output for `item_id`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Label {
    pub item_id: String,
    pub subset: Subset,
    pub system: String,
    pub evaluator: String,
    pub verdict: Verdict,
    /// The evaluator's error category for an incorrect label (`None` when left empty).
    pub error_category: Option<String>,
}

/// Where a label came from: a line of a CSV file, or a position in an in-memory list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origin {
    pub path: Option<PathBuf>,
    pub line: u64,
}

impl Origin {
    /// Another line of the same source.
    pub fn sibling(&self, line: u64) -> Origin {
        Origin { path: self.path.clone(), line }
    }
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.path {
            Some(path) => write!(f, "{}:{}", path.display(), self.line),
            None => write!(f, "label {}", self.line),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LabelsError {
    #[error("{path}: cannot read labels: {source}", path = path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{at}: malformed CSV: {message}")]
    Csv { at: Origin, message: String },
    #[error("{at}: missing required column `{column}`")]
    MissingColumn { at: Origin, column: &'static str },
    #[error("{at}: empty `{column}`")]
    EmptyField { at: Origin, column: &'static str },
    #[error("{at}: unknown label `{value}` (expected correct, incorrect or cannot_judge)")]
    UnknownLabel { at: Origin, value: String },
    #[error("{at}: unknown subset `{value}` (expected provides_information or other)")]
    UnknownSubset { at: Origin, value: String },
    #[error(
        "{at}: duplicate label for item `{item_id}`, system `{system}`, evaluator `{evaluator}` \
         (first at {first})",
        first = at.sibling(*first_line)
    )]
    Duplicate { at: Origin, first_line: u64, item_id: String, system: String, evaluator: String },
    #[error(
        "{at}: item `{item_id}` is in subset `{subset}` here but `{earlier}` at {first}",
        first = at.sibling(*first_line)
    )]
    SubsetConflict {
        at: Origin,
        first_line: u64,
        item_id: String,
        subset: &'static str,
        earlier: &'static str,
    },
}

/// A validated set of labels: every (item, system, evaluator) at most once, every item in one
/// subset.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LabelSet {
    labels: Vec<Label>,
}

impl LabelSet {
    /// Validates labels built in memory (the workbench's stored labels); errors name the
    /// label's 1-based position.
    pub fn from_labels(labels: Vec<Label>) -> Result<LabelSet, LabelsError> {
        let origins: Vec<Origin> =
            (1..=labels.len() as u64).map(|line| Origin { path: None, line }).collect();
        validate(&labels, &origins)?;
        Ok(LabelSet { labels })
    }

    /// Reads a labels CSV file.
    pub fn load(path: &Path) -> Result<LabelSet, LabelsError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| LabelsError::Io { path: path.to_owned(), source })?;
        LabelSet::from_csv_str(&text, path)
    }

    /// Parses a labels CSV; `path` only names the source in errors.
    pub fn from_csv_str(text: &str, path: &Path) -> Result<LabelSet, LabelsError> {
        let at = |line: u64| Origin { path: Some(path.to_owned()), line };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut reader =
            csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
        let csv_error = |e: csv::Error| LabelsError::Csv {
            at: at(e.position().map_or(1, |p| p.line())),
            message: match e.kind() {
                csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
                    format!("expected {expected_len} fields, found {len}")
                }
                _ => e.to_string(),
            },
        };
        let headers = reader.headers().map_err(csv_error)?.clone();
        let column = |name: &'static str| headers.iter().position(|h| h == name);
        let mut required = [0; REQUIRED_COLUMNS.len()];
        for (slot, name) in required.iter_mut().zip(REQUIRED_COLUMNS) {
            *slot = column(name).ok_or(LabelsError::MissingColumn { at: at(1), column: name })?;
        }
        let [item_col, subset_col, system_col, evaluator_col, label_col] = required;
        let category_col = column("error_category");

        let mut labels = Vec::new();
        let mut origins = Vec::new();
        for record in reader.records() {
            let record = record.map_err(csv_error)?;
            let origin = at(record.position().map_or(0, |p| p.line()));
            let field = |index: usize, name: &'static str| -> Result<String, LabelsError> {
                match record.get(index).map(super::formula::restore) {
                    Some(value) if !value.is_empty() => Ok(value.to_owned()),
                    _ => Err(LabelsError::EmptyField { at: origin.clone(), column: name }),
                }
            };
            let subset_name = field(subset_col, "subset")?;
            let subset = Subset::from_label(&subset_name).ok_or_else(|| {
                LabelsError::UnknownSubset { at: origin.clone(), value: subset_name.clone() }
            })?;
            let label_name = field(label_col, "label")?;
            let verdict = Verdict::from_name(&label_name).ok_or_else(|| {
                LabelsError::UnknownLabel { at: origin.clone(), value: label_name.clone() }
            })?;
            labels.push(Label {
                item_id: field(item_col, "item_id")?,
                subset,
                system: field(system_col, "system")?,
                evaluator: field(evaluator_col, "evaluator")?,
                verdict,
                error_category: category_col
                    .and_then(|c| record.get(c))
                    .map(super::formula::restore)
                    .filter(|c| !c.is_empty())
                    .map(str::to_owned),
            });
            origins.push(origin);
        }
        validate(&labels, &origins)?;
        Ok(LabelSet { labels })
    }

    pub fn labels(&self) -> &[Label] {
        &self.labels
    }

    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    pub fn len(&self) -> usize {
        self.labels.len()
    }
}

fn validate(labels: &[Label], origins: &[Origin]) -> Result<(), LabelsError> {
    let mut seen: HashMap<(&str, &str, &str), usize> = HashMap::new();
    let mut subsets: HashMap<&str, (Subset, usize)> = HashMap::new();
    for (index, label) in labels.iter().enumerate() {
        let key = (label.item_id.as_str(), label.system.as_str(), label.evaluator.as_str());
        if let Some(&first) = seen.get(&key) {
            return Err(LabelsError::Duplicate {
                at: origins[index].clone(),
                first_line: origins[first].line,
                item_id: label.item_id.clone(),
                system: label.system.clone(),
                evaluator: label.evaluator.clone(),
            });
        }
        seen.insert(key, index);
        let (earlier, first) = *subsets.entry(&label.item_id).or_insert((label.subset, index));
        if earlier != label.subset {
            return Err(LabelsError::SubsetConflict {
                at: origins[index].clone(),
                first_line: origins[first].line,
                item_id: label.item_id.clone(),
                subset: label.subset.name(),
                earlier: earlier.name(),
            });
        }
    }
    Ok(())
}
