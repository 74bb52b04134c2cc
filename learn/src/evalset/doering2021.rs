//! Reader for the authors' evaluation set, `predictions-458.csv` (the 458
//! test turns of the paper's human evaluation with the outputs of all three
//! systems; format described in `../shared/original/README.md`).
//!
//! Each row is one turn: the customer action and the shopkeeper's true
//! response, plus each system's prediction of that response. An interaction
//! is (DATABASE_ID, TRIAL), its turns ordered by TURN_COUNT; the transcript
//! of an item is every earlier row of the same interaction followed by the
//! row's own customer action. Database snapshots are read from
//! `handmade_database_0-NN.csv` in a folder given by the caller.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use super::{
    ActionOutput, ContextTurn, EvalItem, EvalSet, Subset, SystemOutput, Truth, customer_turn,
};
use crate::shop::{Attribute, Database, DatabaseError};
use crate::sim::action::{
    Actor, CustomerAction, Location, ShopkeeperAction, SpatialFormation, StateTarget,
};

/// The three systems of the file, as (column prefix, system name).
pub const SYSTEMS: [(&str, &str); 3] =
    [("PROPOSED", "proposed"), ("BASELINE1", "baseline"), ("COREQA", "coreqa")];

#[derive(Debug, thiserror::Error)]
pub enum Doering2021Error {
    #[error("{path}: cannot read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}:{line}: malformed CSV: {message}")]
    Csv { path: PathBuf, line: u64, message: String },
    #[error("{path}:1: missing column {column} (is this a doering2021 predictions file?)")]
    MissingColumn { path: PathBuf, column: String },
    #[error("{path}:{line}: column {column}: {value:?} is not a valid {expected}")]
    BadValue { path: PathBuf, line: u64, column: String, value: String, expected: &'static str },
    #[error("{path}:{line}: interaction {interaction} has turn {turn} twice")]
    DuplicateTurn { path: PathBuf, line: u64, interaction: String, turn: u32 },
    #[error("{path}: no rows")]
    Empty { path: PathBuf },
    #[error(transparent)]
    Database(#[from] DatabaseError),
}

/// One parsed row, before the transcript is assembled.
struct Row {
    line: u64,
    interaction: String,
    turn: u32,
    database: String,
    fold: Option<u32>,
    customer_action: CustomerAction,
    customer_location: Location,
    customer_speech: String,
    formation: SpatialFormation,
    target: StateTarget,
    truth: Truth,
    outputs: Vec<SystemOutput>,
}

/// Reads `predictions-458.csv`, loading each referenced database from
/// `databases/handmade_database_0-NN.csv`.
pub fn read(path: &Path, databases: &Path) -> Result<EvalSet, Doering2021Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| Doering2021Error::Io { path: path.to_owned(), source })?;
    parse(&text, path, databases)
}

/// Parses the file's text; `path` names it in errors.
pub fn parse(text: &str, path: &Path, databases: &Path) -> Result<EvalSet, Doering2021Error> {
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let csv_error = |e: csv::Error| Doering2021Error::Csv {
        path: path.to_owned(),
        line: e.position().map_or(0, |p| p.line()),
        message: e.to_string(),
    };
    let header = reader.headers().map_err(csv_error)?.clone();
    let columns: HashMap<&str, usize> = header.iter().enumerate().map(|(i, c)| (c, i)).collect();
    let mut required = vec![
        "TRIAL".to_owned(),
        "TURN_COUNT".to_owned(),
        "DATABASE_ID".to_owned(),
        "CURRENT_CAMERA_OF_CONVERSATION".to_owned(),
        "CUSTOMER_ACTION".to_owned(),
        "CUSTOMER_LOCATION".to_owned(),
        "CUSTOMER_TOPIC".to_owned(),
        "CUSTOMER_SPEECH".to_owned(),
        "SPATIAL_STATE".to_owned(),
        "STATE_TARGET".to_owned(),
        "OUTPUT_SHOPKEEPER_ACTION".to_owned(),
        "OUTPUT_SHOPKEEPER_LOCATION".to_owned(),
        "SHOPKEEPER_TOPIC".to_owned(),
        "SHOPKEEPER_SPEECH".to_owned(),
        "DATABASE_CONTENTS".to_owned(),
        "OUTPUT_SPATIAL_STATE".to_owned(),
        "OUTPUT_STATE_TARGET".to_owned(),
        "PROPOSED_FOLD_ID".to_owned(),
    ];
    for (prefix, _) in SYSTEMS {
        for suffix in [
            "SHOPKEEPER_SPEECH",
            "OUTPUT_SHOPKEEPER_LOCATION",
            "OUTPUT_SPATIAL_STATE",
            "OUTPUT_STATE_TARGET",
        ] {
            required.push(format!("{prefix}_PRED_{suffix}"));
        }
    }
    if let Some(column) = required.iter().find(|c| !columns.contains_key(c.as_str())) {
        return Err(Doering2021Error::MissingColumn {
            path: path.to_owned(),
            column: column.clone(),
        });
    }

    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(csv_error)?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |column: &str| record.get(columns[column]).unwrap_or("").trim();
        let bad = |column: &str, expected: &'static str| Doering2021Error::BadValue {
            path: path.to_owned(),
            line,
            column: column.to_owned(),
            value: field(column).to_owned(),
            expected,
        };
        let number = |column: &str| field(column).parse::<u32>().map_err(|_| bad(column, "number"));
        let location = |column: &str| {
            Location::from_code(field(column)).ok_or_else(|| bad(column, "location"))
        };
        let formation = |column: &str| {
            SpatialFormation::from_code(field(column))
                .ok_or_else(|| bad(column, "spatial formation"))
        };
        let target = |column: &str| {
            StateTarget::from_code(field(column)).ok_or_else(|| bad(column, "state target"))
        };
        let camera = |column: &str| match field(column) {
            "" | "NONE" => Ok(None),
            code => match Location::from_code(code) {
                Some(Location::Camera1) => Ok(Some(0)),
                Some(Location::Camera2) => Ok(Some(1)),
                Some(Location::Camera3) => Ok(Some(2)),
                _ => Err(bad(column, "camera")),
            },
        };
        let topic = |column: &str| match field(column) {
            "" | "NONE" => Ok(None),
            name => Attribute::from_column(name).map(Some).ok_or_else(|| bad(column, "attribute")),
        };

        let trial = number("TRIAL")?;
        let database = field("DATABASE_ID").to_owned();
        if database.is_empty() || !database.chars().all(|c| c.is_ascii_digit()) {
            return Err(bad("DATABASE_ID", "database number"));
        }
        let action = ShopkeeperAction::from_code(field("OUTPUT_SHOPKEEPER_ACTION"))
            .ok_or_else(|| bad("OUTPUT_SHOPKEEPER_ACTION", "shopkeeper action"))?;
        let customer_action = CustomerAction::from_code(field("CUSTOMER_ACTION"))
            .ok_or_else(|| bad("CUSTOMER_ACTION", "customer action"))?;
        // A question names its topic on the customer side; NOT SURE rows leave
        // the shopkeeper's topic empty.
        let attribute = match topic("SHOPKEEPER_TOPIC")? {
            Some(a) => Some(a),
            None => topic("CUSTOMER_TOPIC").unwrap_or(None),
        };
        let provides = Subset::of(action) == Subset::ProvidesInformation;
        let fold = match field("PROPOSED_FOLD_ID").rsplit_once("fold") {
            Some((_, k)) => Some(k.parse().map_err(|_| bad("PROPOSED_FOLD_ID", "fold id"))?),
            None => None,
        };
        let mut outputs = Vec::with_capacity(SYSTEMS.len());
        for (prefix, system) in SYSTEMS {
            let column = |suffix: &str| format!("{prefix}_PRED_{suffix}");
            outputs.push(SystemOutput {
                system: system.to_owned(),
                output: ActionOutput {
                    utterance: field(&column("SHOPKEEPER_SPEECH")).to_owned(),
                    location: location(&column("OUTPUT_SHOPKEEPER_LOCATION"))?,
                    spatial_formation: formation(&column("OUTPUT_SPATIAL_STATE"))?,
                    state_target: target(&column("OUTPUT_STATE_TARGET"))?,
                },
                judgement: None,
            });
        }
        rows.push(Row {
            line,
            interaction: format!("db{database}-trial{trial}"),
            turn: number("TURN_COUNT")?,
            database: format!("handmade_database_0-{database}"),
            fold,
            customer_action,
            customer_location: location("CUSTOMER_LOCATION")?,
            customer_speech: field("CUSTOMER_SPEECH").to_owned(),
            formation: formation("SPATIAL_STATE")?,
            target: target("STATE_TARGET")?,
            truth: Truth {
                action,
                output: ActionOutput {
                    utterance: field("SHOPKEEPER_SPEECH").to_owned(),
                    location: location("OUTPUT_SHOPKEEPER_LOCATION")?,
                    spatial_formation: formation("OUTPUT_SPATIAL_STATE")?,
                    state_target: target("OUTPUT_STATE_TARGET")?,
                },
                camera: camera("CURRENT_CAMERA_OF_CONVERSATION")?,
                attributes: attribute.into_iter().collect(),
                database_has_info: provides.then(|| !field("DATABASE_CONTENTS").is_empty()),
            },
            outputs,
        });
    }
    if rows.is_empty() {
        return Err(Doering2021Error::Empty { path: path.to_owned() });
    }
    assemble(rows, path, databases)
}

/// Groups rows into interactions and builds each item's transcript.
fn assemble(rows: Vec<Row>, path: &Path, databases: &Path) -> Result<EvalSet, Doering2021Error> {
    let mut by_interaction: BTreeMap<(String, String), Vec<Row>> = BTreeMap::new();
    for row in rows {
        by_interaction
            .entry((row.database.clone(), row.interaction.clone()))
            .or_default()
            .push(row);
    }
    let mut items = Vec::new();
    let mut database_ids = Vec::new();
    for ((database, _), mut turns) in by_interaction {
        turns.sort_by_key(|r| r.turn);
        if let Some(pair) = turns.windows(2).find(|w| w[0].turn == w[1].turn) {
            return Err(Doering2021Error::DuplicateTurn {
                path: path.to_owned(),
                line: pair[1].line,
                interaction: pair[1].interaction.clone(),
                turn: pair[1].turn,
            });
        }
        if !database_ids.contains(&database) {
            database_ids.push(database);
        }
        let mut transcript: Vec<ContextTurn> = Vec::new();
        for row in turns {
            transcript.push(customer_turn(
                row.customer_action,
                row.customer_speech,
                row.customer_location,
                row.formation,
                row.target,
            ));
            let context = transcript.clone();
            transcript.push(ContextTurn {
                actor: Actor::Shopkeeper,
                action: row.truth.action.code().to_owned(),
                utterance: row.truth.output.utterance.clone(),
                location: row.truth.output.location,
                spatial_formation: row.truth.output.spatial_formation,
                state_target: row.truth.output.state_target,
                asr_noise: None,
            });
            items.push(EvalItem {
                interaction_id: row.interaction,
                turn: row.turn,
                database_id: row.database,
                fold: row.fold,
                subset: Subset::of(row.truth.action),
                context,
                truth: row.truth,
                outputs: row.outputs,
            });
        }
    }
    let databases = database_ids
        .iter()
        .map(|id| Database::load(&databases.join(format!("{id}.csv"))))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(EvalSet { items, databases })
}

#[cfg(test)]
mod tests {
    use super::*;

    const DB: &str = "camera_ID,camera_name,camera_type,color,weight,preset_modes,effects,price,resolution,optical_zoom,settings,autofocus_points,sensor_size,ISO,long_exposure\n\
        CAMERA_1,Alpha One,compact camera,black,200 grams,,,$300,20 megapixels,,,,,,\n\
        CAMERA_2,Beta Two,compact camera,red,210 grams,,,$310,21 megapixels,,,,,,\n\
        CAMERA_3,Gamma Three,compact camera,blue,220 grams,,,$320,22 megapixels,,,,,,\n";

    fn header() -> String {
        let mut columns: Vec<String> = "TRIAL,TURN_COUNT,DATABASE_ID,CURRENT_CAMERA_OF_CONVERSATION,CUSTOMER_ACTION,CUSTOMER_LOCATION,CUSTOMER_TOPIC,CUSTOMER_SPEECH,SPATIAL_STATE,STATE_TARGET,OUTPUT_SHOPKEEPER_ACTION,OUTPUT_SHOPKEEPER_LOCATION,SHOPKEEPER_TOPIC,SHOPKEEPER_SPEECH,DATABASE_CONTENTS,OUTPUT_SPATIAL_STATE,OUTPUT_STATE_TARGET,PROPOSED_FOLD_ID"
            .split(',')
            .map(str::to_owned)
            .collect();
        for (prefix, _) in SYSTEMS {
            for suffix in [
                "SHOPKEEPER_SPEECH",
                "OUTPUT_SHOPKEEPER_LOCATION",
                "OUTPUT_SPATIAL_STATE",
                "OUTPUT_STATE_TARGET",
            ] {
                columns.push(format!("{prefix}_PRED_{suffix}"));
            }
        }
        columns.join(",")
    }

    fn row(turn: u32, customer: &str, shopkeeper: &str, topic: &str, contents: &str) -> String {
        let outputs = "hello there,CAMERA_1,FACE_TO_FACE,NONE,".repeat(3);
        format!(
            "0,{turn},07,CAMERA_1,{customer},CAMERA_1,NONE,excuse me,FACE_TO_FACE,NONE,{shopkeeper},CAMERA_1,{topic},it costs $300,{contents},PRESENT_X,CAMERA_1,rs0_fold4,{}",
            outputs.trim_end_matches(',')
        )
    }

    fn fixture(rows: &[String]) -> (tempfile::TempDir, String) {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("handmade_database_0-07.csv"), DB).unwrap();
        (dir, format!("{}\n{}\n", header(), rows.join("\n")))
    }

    #[test]
    fn builds_transcripts_subsets_and_outputs() {
        let rows = [
            row(2, "C_QUESTION_ABOUT_FEATURE", "S_ANSWERS_QUESTION_ABOUT_FEATURE", "price", "$300"),
            row(1, "C_GREETS", "S_GREETS", "NONE", ""),
        ];
        let (dir, text) = fixture(&rows);
        let set = parse(&text, Path::new("p.csv"), dir.path()).unwrap();
        assert_eq!(set.items.len(), 2);
        let [first, second] = [&set.items[0], &set.items[1]];
        assert_eq!((first.turn, second.turn), (1, 2));
        assert_eq!(first.interaction_id, "db07-trial0");
        assert_eq!(first.context.len(), 1);
        // The second item sees the first turn's customer and shopkeeper actions.
        assert_eq!(second.context.len(), 3);
        assert_eq!(second.context[1].actor, Actor::Shopkeeper);
        assert_eq!(second.context[1].action, "S_GREETS");
        assert_eq!(first.subset, Subset::Other);
        assert_eq!(second.subset, Subset::ProvidesInformation);
        assert_eq!(second.truth.attributes, vec![Attribute::Price]);
        assert_eq!(second.truth.database_has_info, Some(true));
        assert_eq!(second.truth.output.spatial_formation, SpatialFormation::PresentObject);
        assert_eq!(second.fold, Some(4));
        assert_eq!(set.systems(), ["proposed", "baseline", "coreqa"]);
        assert_eq!(set.databases[0].id, "handmade_database_0-07");
        assert!(set.database(&first.database_id).is_some());
    }

    #[test]
    fn bad_values_name_line_and_column() {
        let rows = [row(1, "C_GREETS", "S_DANCES", "NONE", "")];
        let (dir, text) = fixture(&rows);
        let err = parse(&text, Path::new("p.csv"), dir.path()).unwrap_err().to_string();
        assert!(err.contains("p.csv:2") && err.contains("OUTPUT_SHOPKEEPER_ACTION"), "{err}");

        let text = text.replace("PROPOSED_FOLD_ID", "FOLD");
        let err = parse(&text, Path::new("p.csv"), dir.path()).unwrap_err().to_string();
        assert!(err.contains("missing column PROPOSED_FOLD_ID"), "{err}");
    }

    #[test]
    fn duplicate_turns_and_missing_databases_are_errors() {
        let rows = [
            row(1, "C_GREETS", "S_GREETS", "NONE", ""),
            row(1, "C_GREETS", "S_GREETS", "NONE", ""),
        ];
        let (dir, text) = fixture(&rows);
        let err = parse(&text, Path::new("p.csv"), dir.path()).unwrap_err().to_string();
        assert!(err.contains("p.csv:3") && err.contains("turn 1 twice"), "{err}");

        let rows = [row(1, "C_GREETS", "S_GREETS", "NONE", "")];
        let (_dir, text) = fixture(&rows);
        let err = parse(&text, Path::new("p.csv"), Path::new("/nonexistent")).unwrap_err();
        assert!(err.to_string().contains("handmade_database_0-07.csv"), "{err}");
    }
}
