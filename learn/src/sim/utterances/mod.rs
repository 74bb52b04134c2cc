//! Utterance resources (paper §3.1.4–3.1.5): customer utterances per action and
//! asked attribute, and shopkeeper templates per action and attribute written in
//! the styles of many crowd workers. Reads the project's own CSV files or the
//! authors' human-human resources (see [`doering`]); `fixtures/README.md` documents both.

pub mod doering;
pub mod forms;
pub mod template;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::shop::Attribute;
use crate::sim::action::{CustomerAction, ShopkeeperAction};
pub use template::{Mention, Part, Rendered, Slot, Template};

/// File names of the project's own resources inside an utterance folder.
pub const CUSTOMER_FILE: &str = "customer_utterances.csv";
pub const SHOPKEEPER_FILE: &str = "shopkeeper_utterances.csv";
const CUSTOMER_HEADER: [&str; 3] = ["ACTION", "TOPIC", "UTTERANCE"];
const SHOPKEEPER_HEADER: [&str; 4] = ["WORKER", "ACTION", "TOPIC", "UTTERANCE"];

/// Why utterance resources could not be read.
#[derive(Debug, thiserror::Error)]
pub enum UtteranceError {
    #[error("{path}: cannot read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}:{line}: malformed CSV: {message}")]
    Csv { path: PathBuf, line: u64, message: String },
    #[error("{path}:{line}: {message}")]
    Invalid { path: PathBuf, line: u64, message: String },
    #[error("{path}:1: expected the header {expected}, found {found:?}")]
    Header { path: PathBuf, expected: String, found: String },
    #[error("{path}:{line}: no utterances after the header")]
    NoUtterances { path: PathBuf, line: u64 },
    #[error("{path}: no utterances for {action} (every simulated action needs some)")]
    MissingAction { path: PathBuf, action: String },
    #[error(
        "{path}: no utterance resources found (expected {CUSTOMER_FILE} and {SHOPKEEPER_FILE}, or the authors' {} and {})",
        doering::CUSTOMER_FILE,
        doering::SHOPKEEPER_FILE
    )]
    NotFound { path: PathBuf },
}

/// Which file format a resource folder uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dialect {
    /// The project's own files: strict, every row must be meaningful.
    Ours,
    /// The authors' `customer_utterance_data.csv` / `shopkeeper_utterance_templates.csv`:
    /// rows outside the simulator's actions and attributes are skipped.
    Doering2021,
}

/// Everything the simulator can say, keyed by action and topic attribute.
#[derive(Clone, Debug, Default)]
pub struct UtteranceBank {
    customer: BTreeMap<(CustomerAction, Option<Attribute>), Vec<String>>,
    shopkeeper: BTreeMap<(ShopkeeperAction, Option<Attribute>), Vec<Template>>,
    workers: Vec<String>,
}

impl UtteranceBank {
    /// Customer utterances of an action (and asked attribute).
    pub fn customer(&self, action: CustomerAction, topic: Option<Attribute>) -> &[String] {
        self.customer.get(&(action, topic)).map_or(&[], Vec::as_slice)
    }

    /// Shopkeeper templates of an action (and topic attribute).
    pub fn templates(&self, action: ShopkeeperAction, topic: Option<Attribute>) -> &[Template] {
        self.shopkeeper.get(&(action, topic)).map_or(&[], Vec::as_slice)
    }

    /// The distinct workers, in order of first appearance.
    pub fn workers(&self) -> &[String] {
        &self.workers
    }

    /// Numbers of customer utterances and shopkeeper templates.
    pub fn sizes(&self) -> (usize, usize) {
        (self.customer.values().map(Vec::len).sum(), self.shopkeeper.values().map(Vec::len).sum())
    }

    /// Reads a resource folder: the project's own files if present, else the authors'.
    pub fn load_dir(dir: &Path) -> Result<(UtteranceBank, Dialect), UtteranceError> {
        let ours = (dir.join(CUSTOMER_FILE), dir.join(SHOPKEEPER_FILE));
        let theirs = (dir.join(doering::CUSTOMER_FILE), dir.join(doering::SHOPKEEPER_FILE));
        let (paths, dialect) = if ours.0.exists() || ours.1.exists() {
            (ours, Dialect::Ours)
        } else if theirs.0.exists() || theirs.1.exists() {
            (theirs, Dialect::Doering2021)
        } else {
            return Err(UtteranceError::NotFound { path: dir.to_owned() });
        };
        let read = |path: &Path| {
            std::fs::read(path)
                .map_err(|source| UtteranceError::Io { path: path.to_owned(), source })
        };
        let bank = UtteranceBank::from_csv(
            &decode(&read(&paths.0)?, &paths.0, dialect)?,
            &paths.0,
            &decode(&read(&paths.1)?, &paths.1, dialect)?,
            &paths.1,
            dialect,
        )?;
        Ok((bank, dialect))
    }

    /// Parses a customer and a shopkeeper file; the paths name them in errors.
    pub fn from_csv(
        customer_text: &str,
        customer_path: &Path,
        shopkeeper_text: &str,
        shopkeeper_path: &Path,
        dialect: Dialect,
    ) -> Result<UtteranceBank, UtteranceError> {
        let mut bank = UtteranceBank::default();
        let customer_header: &[&str] = match dialect {
            Dialect::Ours => &CUSTOMER_HEADER,
            Dialect::Doering2021 => &doering::CUSTOMER_HEADER,
        };
        for row in rows(customer_text, customer_path, customer_header)? {
            let Some((action, topic, text)) = customer_row(&row, customer_path, dialect)? else {
                continue;
            };
            bank.customer.entry((action, topic)).or_default().push(text);
        }
        let shopkeeper_header: &[&str] = match dialect {
            Dialect::Ours => &SHOPKEEPER_HEADER,
            Dialect::Doering2021 => &doering::SHOPKEEPER_HEADER,
        };
        for row in rows(shopkeeper_text, shopkeeper_path, shopkeeper_header)? {
            let Some((action, topic, template)) = shopkeeper_row(&row, shopkeeper_path, dialect)?
            else {
                continue;
            };
            if !bank.workers.contains(&template.worker) {
                bank.workers.push(template.worker.clone());
            }
            bank.shopkeeper.entry((action, topic)).or_default().push(template);
        }
        bank.check_coverage(customer_path, shopkeeper_path)?;
        Ok(bank)
    }

    /// Every action the simulator generates must have something to say.
    fn check_coverage(&self, customer: &Path, shopkeeper: &Path) -> Result<(), UtteranceError> {
        let missing = |path: &Path, action: &str| UtteranceError::MissingAction {
            path: path.to_owned(),
            action: action.to_owned(),
        };
        for action in CustomerAction::ALL.iter().filter(|a| a.speaks()) {
            let found = self.customer.keys().any(|(a, _)| a == action);
            if !found {
                return Err(missing(customer, action.code()));
            }
        }
        for action in ShopkeeperAction::ALL.iter().filter(|a| a.speaks()) {
            let found = self.shopkeeper.keys().any(|(a, _)| a == action);
            if !found {
                return Err(missing(shopkeeper, action.code()));
            }
        }
        Ok(())
    }
}

/// One data row: its line and trimmed fields.
struct Row {
    line: u64,
    fields: Vec<String>,
}

impl Row {
    fn field(&self, k: usize) -> &str {
        self.fields.get(k).map_or("", String::as_str)
    }

    fn invalid(&self, path: &Path, message: String) -> UtteranceError {
        UtteranceError::Invalid { path: path.to_owned(), line: self.line, message }
    }
}

/// Our files must be UTF-8; the authors' contain stray bytes and are read lossily.
fn decode(bytes: &[u8], path: &Path, dialect: Dialect) -> Result<String, UtteranceError> {
    match (std::str::from_utf8(bytes), dialect) {
        (Ok(text), _) => Ok(text.to_owned()),
        (Err(_), Dialect::Doering2021) => Ok(String::from_utf8_lossy(bytes).into_owned()),
        (Err(e), Dialect::Ours) => {
            let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
            Err(UtteranceError::Invalid {
                path: path.to_owned(),
                line: line as u64,
                message: "not valid UTF-8".to_owned(),
            })
        }
    }
}

fn rows(text: &str, path: &Path, header: &[&str]) -> Result<Vec<Row>, UtteranceError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.trim_start_matches('\u{feff}').as_bytes());
    let csv_error = |e: csv::Error| UtteranceError::Csv {
        path: path.to_owned(),
        line: e.position().map_or(1, |p| p.line()),
        message: e.to_string(),
    };
    let mut records = reader.records();
    let expected = header.join(",");
    let found = match records.next() {
        None => String::new(),
        Some(record) => {
            record.map_err(csv_error)?.iter().map(str::trim).collect::<Vec<_>>().join(",")
        }
    };
    if found != expected {
        return Err(UtteranceError::Header { path: path.to_owned(), expected, found });
    }
    let mut out = Vec::new();
    for record in records {
        let record = record.map_err(csv_error)?;
        let line = record.position().map_or(0, |p| p.line());
        if record.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        if record.len() != header.len() {
            return Err(UtteranceError::Invalid {
                path: path.to_owned(),
                line,
                message: format!("expected {} fields, found {}", header.len(), record.len()),
            });
        }
        out.push(Row { line, fields: record.iter().map(|f| f.trim().to_owned()).collect() });
    }
    if out.is_empty() {
        let line = text.lines().count().max(1) as u64 + 1;
        return Err(UtteranceError::NoUtterances { path: path.to_owned(), line });
    }
    Ok(out)
}

type CustomerEntry = (CustomerAction, Option<Attribute>, String);

fn customer_row(
    row: &Row,
    path: &Path,
    dialect: Dialect,
) -> Result<Option<CustomerEntry>, UtteranceError> {
    let (code, topic, text) = (row.field(0), row.field(1), row.field(2));
    if dialect == Dialect::Doering2021 {
        return Ok(doering::customer(code, topic, text));
    }
    let action: CustomerAction = code.parse().map_err(|e| row.invalid(path, format!("{e}")))?;
    if !action.speaks() {
        return Err(row.invalid(path, format!("{action} is a movement and takes no utterance")));
    }
    let topic = match (action, topic) {
        (CustomerAction::QuestionAboutFeature, "") => {
            return Err(row.invalid(path, format!("{action} needs a TOPIC attribute")));
        }
        (CustomerAction::QuestionAboutFeature, name) => Some(askable(row, path, name)?),
        (_, "") => None,
        (_, name) => {
            return Err(row.invalid(path, format!("{action} takes no TOPIC, found {name:?}")));
        }
    };
    if text.is_empty() {
        return Err(row.invalid(path, "empty UTTERANCE".to_owned()));
    }
    Ok(Some((action, topic, text.to_owned())))
}

fn askable(row: &Row, path: &Path, name: &str) -> Result<Attribute, UtteranceError> {
    match Attribute::from_column(name) {
        Some(Attribute::CameraId) => {
            Err(row.invalid(path, "camera_ID is the shop's row label, not a topic".to_owned()))
        }
        Some(attribute) => Ok(attribute),
        None => Err(row.invalid(path, format!("unknown attribute {name:?} in TOPIC"))),
    }
}

type ShopkeeperEntry = (ShopkeeperAction, Option<Attribute>, Template);

fn shopkeeper_row(
    row: &Row,
    path: &Path,
    dialect: Dialect,
) -> Result<Option<ShopkeeperEntry>, UtteranceError> {
    if dialect == Dialect::Doering2021 {
        return Ok(doering::shopkeeper(row.field(0), row.field(1), row.field(3)));
    }
    let (worker, code, topic, text) = (row.field(0), row.field(1), row.field(2), row.field(3));
    if worker.is_empty() {
        return Err(row.invalid(path, "empty WORKER".to_owned()));
    }
    let action: ShopkeeperAction = code.parse().map_err(|e| row.invalid(path, format!("{e}")))?;
    if !action.speaks() {
        return Err(row.invalid(path, format!("{action} is a movement and takes no utterance")));
    }
    use ShopkeeperAction as S;
    let topic = match (action, topic) {
        (S::AnswersQuestionAboutFeature | S::IntroducesFeature, "") => {
            return Err(row.invalid(path, format!("{action} needs a TOPIC attribute")));
        }
        (S::AnswersQuestionAboutFeature | S::IntroducesFeature | S::NotSure, name)
            if !name.is_empty() =>
        {
            Some(askable(row, path, name)?)
        }
        (_, "") => None,
        (_, name) => {
            return Err(row.invalid(path, format!("{action} takes no TOPIC, found {name:?}")));
        }
    };
    if action == S::IntroducesFeature && topic == Some(Attribute::CameraName) {
        return Err(row.invalid(path, "introducing camera_name is S_INTRODUCES_CAMERA".to_owned()));
    }
    if text.is_empty() {
        return Err(row.invalid(path, "empty UTTERANCE".to_owned()));
    }
    let template = Template::parse(worker, text, topic).map_err(|m| row.invalid(path, m))?;
    let has = |a: Attribute| template.attributes().any(|t| t == a);
    let problem = match action {
        S::AnswersQuestionAboutFeature | S::IntroducesFeature => {
            let topic = topic.expect("checked above");
            (!has(topic)).then(|| format!("the template never mentions its TOPIC {{{topic}}}"))
        }
        S::IntroducesCamera => (!has(Attribute::CameraName))
            .then(|| "an introduction must mention {camera_name}".to_owned()),
        S::NotSure => topic
            .filter(|&t| has(t))
            .map(|t| format!("a NOT SURE answer cannot copy its own TOPIC {{{t}}}")),
        _ => template.has_slots().then(|| format!("{action} copies no database values")),
    };
    match problem {
        Some(message) => Err(row.invalid(path, message)),
        None => Ok(Some((action, topic, template))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUSTOMER: &str = "ACTION,TOPIC,UTTERANCE\nC_GREETS,,hi\nC_LOOKING_FOR_A_CAMERA,,I need a camera\nC_QUESTION_ABOUT_FEATURE,price,how much is it\nC_SILENT_OR_BACKCHANNEL,,okay\nC_THANK_YOU,,thanks\n";
    const SHOPKEEPER: &str = "WORKER,ACTION,TOPIC,UTTERANCE\nW1,S_GREETS,,Hello!\nW1,S_LET_ME_KNOW_IF_YOU_NEED_HELP,,Call me.\nW1,S_INTRODUCES_CAMERA,,This is the {camera_name}.\nW1,S_INTRODUCES_FEATURE,price,It is {price}.\nW1,S_ANSWERS_QUESTION_ABOUT_FEATURE,price,It costs {price:dollars}.\nW2,S_NOT_SURE,,Sorry I don't know.\n";

    fn load(customer: &str, shopkeeper: &str) -> Result<UtteranceBank, UtteranceError> {
        UtteranceBank::from_csv(
            customer,
            Path::new("c.csv"),
            shopkeeper,
            Path::new("s.csv"),
            Dialect::Ours,
        )
    }

    #[test]
    fn reads_our_format() {
        let bank = load(CUSTOMER, SHOPKEEPER).unwrap();
        let q = bank.customer(CustomerAction::QuestionAboutFeature, Some(Attribute::Price));
        assert_eq!(q, ["how much is it"]);
        assert_eq!(bank.workers(), ["W1", "W2"]);
        assert_eq!(bank.sizes(), (5, 6));
        let t = &bank
            .templates(ShopkeeperAction::AnswersQuestionAboutFeature, Some(Attribute::Price))[0];
        assert_eq!(t.attributes().collect::<Vec<_>>(), [Attribute::Price]);
    }

    #[track_caller]
    fn check_error(customer: &str, shopkeeper: &str, expect: &str) {
        let err = load(customer, shopkeeper).unwrap_err().to_string();
        assert!(err.contains(expect), "expected {expect:?} in {err:?}");
    }

    #[test]
    fn bad_rows_name_file_and_line() {
        check_error("", SHOPKEEPER, "c.csv:1: expected the header ACTION,TOPIC,UTTERANCE");
        check_error("ACTION,TOPIC,UTTERANCE\n", SHOPKEEPER, "c.csv:2: no utterances");
        let unknown = CUSTOMER.replace("price,how", "shutter,how");
        check_error(&unknown, SHOPKEEPER, "c.csv:4: unknown attribute \"shutter\"");
        let empty = CUSTOMER.replace("I need a camera", "");
        check_error(&empty, SHOPKEEPER, "c.csv:3: empty UTTERANCE");
        let movement = format!("{CUSTOMER}C_ENTERS,,hello\n");
        check_error(&movement, SHOPKEEPER, "c.csv:7: C_ENTERS is a movement");
        let action = SHOPKEEPER.replace("S_GREETS", "S_DANCES");
        check_error(CUSTOMER, &action, "s.csv:2: unknown shopkeeper action \"S_DANCES\"");
        let slot = SHOPKEEPER.replace("{price:dollars}", "{weight}");
        check_error(CUSTOMER, &slot, "s.csv:6: the template never mentions its TOPIC {price}");
        let form = SHOPKEEPER.replace("{price:dollars}", "{price:euros}");
        check_error(CUSTOMER, &form, "s.csv:6: unknown form \"euros\"");
        let shape = SHOPKEEPER.replace("W2,S_NOT_SURE,,", "W2,S_NOT_SURE,");
        check_error(CUSTOMER, &shape, "s.csv:7: expected 4 fields, found 3");
        let missing = SHOPKEEPER.replace("W2,S_NOT_SURE,,Sorry I don't know.\n", "");
        check_error(CUSTOMER, &missing, "s.csv: no utterances for S_NOT_SURE");
    }
}
