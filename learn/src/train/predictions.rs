//! The predictions file (`fixtures/README.md`, "Predictions"): one CSV row per (interaction,
//! shopkeeper turn, system), what `reproduce`, `predict` and `import --format ours` exchange.

use std::path::Path;

use super::error::TrainError;
use super::predict::Prediction;
use crate::shop::{Attribute, Cell};
use crate::sim::action::{camera_code, parse_camera_code};

/// The columns of a predictions file.
pub const COLUMNS: [&str; 16] = [
    "interaction_id",
    "database_id",
    "turn",
    "system",
    "fold",
    "speech_class",
    "speech_cluster",
    "utterance",
    "template",
    "location",
    "spatial_formation",
    "state_target",
    "camera",
    "attributes",
    "has_information",
    "copied_empty",
];

fn cell_code(cell: &Cell) -> String {
    format!("{}:{}", camera_code(cell.camera), cell.attribute)
}

/// Writes predictions as CSV.
pub fn write_predictions(path: &Path, predictions: &[Prediction]) -> Result<(), TrainError> {
    let fail = |e: csv::Error| TrainError::Write {
        path: path.to_owned(),
        source: std::io::Error::other(e.to_string()),
    };
    let mut writer = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_path(path)
        .map_err(fail)?;
    writer.write_record(COLUMNS).map_err(fail)?;
    for p in predictions {
        let join = |items: Vec<String>| items.join(";");
        writer
            .write_record([
                p.interaction_id.to_string(),
                p.database_id.clone(),
                p.turn.to_string(),
                p.system.to_string(),
                p.fold.to_string(),
                p.speech_class.to_string(),
                p.speech_cluster.map(|c| c.to_string()).unwrap_or_default(),
                p.utterance.clone(),
                p.template.clone(),
                p.location.to_string(),
                p.spatial_formation.to_string(),
                p.state_target.to_string(),
                p.camera.map(camera_code).unwrap_or_default(),
                join(p.attributes.iter().map(|a| a.column().to_owned()).collect()),
                p.has_information.map(|h| format!("{h:.6}")).unwrap_or_default(),
                join(p.copied_empty.iter().map(cell_code).collect()),
            ])
            .map_err(fail)?;
    }
    writer.flush().map_err(|source| TrainError::Write { path: path.to_owned(), source })
}

/// Reads a predictions file written by [`write_predictions`].
pub fn read_predictions(path: &Path) -> Result<Vec<Prediction>, TrainError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| TrainError::Read { path: path.to_owned(), source })?;
    let mut reader = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let format =
        |line: u64, message: String| TrainError::Format { path: path.to_owned(), line, message };
    let header = reader.headers().map_err(|e| format(1, e.to_string()))?.clone();
    if header.iter().ne(COLUMNS) {
        return Err(format(1, format!("expected the header {}", COLUMNS.join(","))));
    }
    let mut out = Vec::new();
    for (k, record) in reader.records().enumerate() {
        let line = k as u64 + 2;
        let r = record.map_err(|e| format(line, e.to_string()))?;
        let get = |i: usize| r.get(i).unwrap_or("");
        let bad = |i: usize, what: &str| {
            format(line, format!("column {}: {what} {:?}", COLUMNS[i], get(i)))
        };
        let num = |i: usize| get(i).parse::<usize>().map_err(|_| bad(i, "not a number:"));
        let opt = |i: usize| -> Result<Option<usize>, TrainError> {
            if get(i).is_empty() { Ok(None) } else { num(i).map(Some) }
        };
        let attribute = |i: usize, a: &str| {
            Attribute::from_column(a).ok_or_else(|| bad(i, "unknown attribute in"))
        };
        let cell = |s: &str| -> Result<Cell, TrainError> {
            let (camera, attribute_name) =
                s.split_once(':').ok_or_else(|| bad(15, "bad cell in"))?;
            Ok(Cell {
                camera: parse_camera_code(camera).ok_or_else(|| bad(15, "bad camera in"))?,
                attribute: attribute(15, attribute_name)?,
            })
        };
        let list = |i: usize| get(i).split(';').filter(|s| !s.is_empty()).collect::<Vec<_>>();
        out.push(Prediction {
            interaction_id: num(0)?,
            database_id: get(1).to_owned(),
            turn: num(2)?,
            system: get(3).parse().map_err(|e: String| format(line, e))?,
            fold: num(4)?,
            speech_class: num(5)? as u32,
            speech_cluster: opt(6)?,
            utterance: get(7).to_owned(),
            template: get(8).to_owned(),
            location: get(9).parse().map_err(|_| bad(9, "unknown location"))?,
            spatial_formation: get(10).parse().map_err(|_| bad(10, "unknown formation"))?,
            state_target: get(11).parse().map_err(|_| bad(11, "unknown target"))?,
            camera: match get(12) {
                "" => None,
                code => Some(parse_camera_code(code).ok_or_else(|| bad(12, "unknown camera"))?),
            },
            attributes: list(13).into_iter().map(|a| attribute(13, a)).collect::<Result<_, _>>()?,
            has_information: match get(14) {
                "" => None,
                h => Some(h.parse().map_err(|_| bad(14, "not a number:"))?),
            },
            copied_empty: list(15).into_iter().map(cell).collect::<Result<_, _>>()?,
        });
    }
    Ok(out)
}
