//! Reading `interactions.csv` back into [`Interaction`]s, checking every field
//! and the row order (customer row, then shopkeeper row, turn by turn), with
//! errors that name the file, line and column at fault.

use std::path::Path;

use super::{COLUMNS, Interaction, InteractionsError, Step, Turn};
use crate::shop::{Attribute, Cell};
use crate::sim::action::{Actor, CustomerAction, parse_camera_code};
use crate::sim::asr::AsrKind;
use crate::sim::utterances::Mention;

/// Reads an interactions file.
pub fn load_interactions(path: &Path) -> Result<Vec<Interaction>, InteractionsError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| InteractionsError::Io { path: path.to_owned(), source })?;
    read_interactions(&text, path)
}

/// A row being decoded: its line and fields, for errors that name them.
struct Fields<'a> {
    path: &'a Path,
    line: u64,
    record: &'a csv::StringRecord,
}

impl Fields<'_> {
    fn get(&self, k: usize) -> &str {
        self.record.get(k).unwrap_or("")
    }

    fn fail(&self, k: usize, message: impl Into<String>) -> InteractionsError {
        InteractionsError::Field {
            path: self.path.to_owned(),
            line: self.line,
            column: COLUMNS[k],
            message: message.into(),
        }
    }

    fn parse<T: std::str::FromStr>(&self, k: usize) -> Result<T, InteractionsError>
    where
        T::Err: std::fmt::Display,
    {
        self.get(k).parse::<T>().map_err(|e| self.fail(k, format!("{e} ({:?})", self.get(k))))
    }

    fn optional(&self, k: usize) -> Option<String> {
        Some(self.get(k).to_owned()).filter(|s| !s.is_empty())
    }

    fn camera(&self, k: usize) -> Result<Option<usize>, InteractionsError> {
        match self.get(k) {
            "" => Ok(None),
            code => parse_camera_code(code).map(Some).ok_or_else(|| {
                self.fail(k, format!("expected CAMERA_1 … CAMERA_3, found {code:?}"))
            }),
        }
    }

    fn attribute(&self, k: usize, name: &str) -> Result<Attribute, InteractionsError> {
        Attribute::from_column(name)
            .ok_or_else(|| self.fail(k, format!("unknown attribute {name:?}")))
    }

    fn list(&self, k: usize) -> impl Iterator<Item = &str> {
        self.get(k).split(';').filter(|s| !s.is_empty())
    }

    fn mention(&self, k: usize, text: &str, utterance: &str) -> Result<Mention, InteractionsError> {
        let bad =
            || self.fail(k, format!("expected CAMERA_k:attribute@start..end, found {text:?}"));
        let (cell, range) = text.split_once('@').ok_or_else(bad)?;
        let (camera, attribute) = cell.split_once(':').ok_or_else(bad)?;
        let (start, end) = range.split_once("..").ok_or_else(bad)?;
        let camera = parse_camera_code(camera).ok_or_else(bad)?;
        let attribute = self.attribute(k, attribute)?;
        let (start, end): (usize, usize) =
            (start.parse().map_err(|_| bad())?, end.parse().map_err(|_| bad())?);
        if start > end || utterance.get(start..end).is_none() {
            return Err(self.fail(k, format!("range {start}..{end} is outside the utterance")));
        }
        Ok(Mention { cell: Cell { camera, attribute }, start, end })
    }

    fn step<A: std::str::FromStr>(&self) -> Result<Step<A>, InteractionsError>
    where
        A::Err: std::fmt::Display,
    {
        let utterance = self.get(8).to_owned();
        let has_information = match self.get(11) {
            "" => None,
            "true" => Some(true),
            "false" => Some(false),
            other => {
                return Err(
                    self.fail(11, format!("expected true, false or empty, found {other:?}"))
                );
            }
        };
        let asr = match self.get(13) {
            "" => None,
            _ => Some(self.parse::<AsrKind>(13)?),
        };
        Ok(Step {
            action: self.parse(4)?,
            location: self.parse(5)?,
            formation: self.parse(6)?,
            target: self.parse(7)?,
            camera: self.camera(9)?,
            attributes: self.list(10).map(|a| self.attribute(10, a)).collect::<Result<_, _>>()?,
            has_information,
            mentions: self
                .list(12)
                .map(|m| self.mention(12, m, &utterance))
                .collect::<Result<_, _>>()?,
            intended: asr.map(|_| self.get(14).to_owned()),
            asr,
            worker: self.optional(15),
            utterance,
        })
    }
}

/// Parses an interactions file; `path` names it in errors.
pub fn read_interactions(text: &str, path: &Path) -> Result<Vec<Interaction>, InteractionsError> {
    let mut reader = csv::ReaderBuilder::new().has_headers(false).from_reader(text.as_bytes());
    let csv_error = |e: csv::Error| InteractionsError::Csv {
        path: path.to_owned(),
        line: e.position().map_or(1, |p| p.line()),
        message: e.to_string(),
    };
    let mut records = reader.records();
    let expected = COLUMNS.join(",");
    let found = match records.next() {
        None => String::new(),
        Some(r) => r.map_err(csv_error)?.iter().collect::<Vec<_>>().join(","),
    };
    if found != expected {
        return Err(InteractionsError::Header { path: path.to_owned(), expected, found });
    }
    let mut interactions: Vec<Interaction> = Vec::new();
    let mut pending: Option<(u64, Step<CustomerAction>)> = None;
    for record in records {
        let record = record.map_err(csv_error)?;
        let line = record.position().map_or(0, |p| p.line());
        let sequence =
            |message: String| InteractionsError::Sequence { path: path.to_owned(), line, message };
        if record.len() != COLUMNS.len() {
            return Err(sequence(format!(
                "expected {} fields, found {}",
                COLUMNS.len(),
                record.len()
            )));
        }
        let fields = Fields { path, line, record: &record };
        let id: usize = fields.parse(0)?;
        let turn: usize = fields.parse(2)?;
        let actor: Actor = fields.parse(3)?;
        match (actor, pending.take()) {
            (Actor::Customer, None) => {
                let new = interactions.last().is_none_or(|last| last.id != id);
                let expected_turn =
                    if new { 0 } else { interactions.last().map_or(0, |i| i.turns.len()) };
                if new && interactions.last().is_some_and(|last| last.id > id) {
                    return Err(sequence(format!("interaction {id} comes after a later one")));
                }
                if turn != expected_turn {
                    return Err(sequence(format!(
                        "expected turn {expected_turn} of interaction {id}, found {turn}"
                    )));
                }
                if new {
                    interactions.push(Interaction {
                        id,
                        database: fields.get(1).to_owned(),
                        turns: Vec::new(),
                    });
                }
                let current = interactions.last().expect("pushed above");
                if current.database != fields.get(1) {
                    return Err(fields.fail(1, format!("interaction {id} changes database")));
                }
                pending = Some((line, fields.step()?));
            }
            (Actor::Shopkeeper, Some((_, customer))) => {
                let current = interactions.last_mut().expect("a customer row came first");
                if current.id != id
                    || current.turns.len() != turn
                    || current.database != fields.get(1)
                {
                    return Err(sequence(
                        "a shopkeeper row must follow the customer row of its turn".to_owned(),
                    ));
                }
                current.turns.push(Turn { index: turn, customer, shopkeeper: fields.step()? });
            }
            (Actor::Customer, Some((first, _))) => {
                return Err(sequence(format!(
                    "the customer row on line {first} has no shopkeeper row"
                )));
            }
            (Actor::Shopkeeper, None) => {
                return Err(sequence("a turn must start with the customer's row".to_owned()));
            }
        }
    }
    if let Some((line, _)) = pending {
        return Err(InteractionsError::Sequence {
            path: path.to_owned(),
            line,
            message: "the last customer row has no shopkeeper row".to_owned(),
        });
    }
    Ok(interactions)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::record::write_interactions;
    use crate::sim::{SimConfig, fixtures, simulate};

    fn small() -> Vec<Interaction> {
        let dbs = fixtures::databases().unwrap();
        let bank = fixtures::utterances().unwrap();
        let config = SimConfig { interactions_per_database: 2, ..SimConfig::default() };
        simulate(&dbs[..2], &bank, &config, |_, _| {}).unwrap()
    }

    #[test]
    fn round_trips_simulated_interactions() {
        let interactions = small();
        let text = write_interactions(&interactions);
        assert!(text.starts_with("interaction_id,database_id,turn,actor,action,"));
        let back = read_interactions(&text, Path::new("i.csv")).unwrap();
        assert_eq!(back, interactions);
    }

    /// Replaces field `column` of data row `row` (0-based, after the header).
    fn with_field(text: &str, row: usize, column: usize, value: &str) -> String {
        let mut reader = csv::ReaderBuilder::new().has_headers(false).from_reader(text.as_bytes());
        let mut records: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
        let mut fields: Vec<String> = records[row + 1].iter().map(str::to_owned).collect();
        fields[column] = value.to_owned();
        records[row + 1] = csv::StringRecord::from(fields);
        let mut writer = csv::Writer::from_writer(Vec::new());
        for r in &records {
            writer.write_record(r).unwrap();
        }
        String::from_utf8(writer.into_inner().unwrap()).unwrap()
    }

    #[track_caller]
    fn check_error(text: &str, expect: &str) {
        let err = read_interactions(text, Path::new("i.csv")).unwrap_err().to_string();
        assert!(err.contains(expect), "expected {expect:?} in {err:?}");
    }

    #[test]
    fn faults_name_file_line_and_column() {
        let text = write_interactions(&small());
        check_error("", "i.csv:1: expected the header interaction_id,");
        check_error(
            &with_field(&text, 0, 4, "C_DANCES"),
            "i.csv:2: column action: unknown customer action \"C_DANCES\"",
        );
        check_error(
            &with_field(&text, 3, 5, "ROOF"),
            "i.csv:5: column location: unknown location \"ROOF\"",
        );
        check_error(
            &with_field(&text, 2, 2, "7"),
            "i.csv:4: expected turn 1 of interaction 0, found 7",
        );
        check_error(
            &with_field(&text, 1, 3, "customer"),
            "i.csv:3: the customer row on line 2 has no shopkeeper row",
        );
        check_error(
            &with_field(&text, 0, 3, "shopkeeper"),
            "i.csv:2: a turn must start with the customer's row",
        );
        check_error(
            &with_field(&text, 5, 12, "CAMERA_1:price@0..999"),
            "i.csv:7: column mentions: range 0..999 is outside",
        );
        check_error(
            &with_field(&text, 5, 10, "shutter"),
            "i.csv:7: column attributes: unknown attribute \"shutter\"",
        );
        check_error(
            &with_field(&text, 5, 9, "CAMERA_9"),
            "i.csv:7: column camera: expected CAMERA_1",
        );
        let cut: String = text.lines().take(4).map(|l| format!("{l}\n")).collect();
        check_error(&cut, "i.csv:4: the last customer row has no shopkeeper row");
    }
}
