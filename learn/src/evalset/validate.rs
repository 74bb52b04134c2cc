//! What every evaluation set must be before it becomes a study, whatever file it came from
//! (the authors' CSV, our predictions CSV or an evaluation-set JSON): the checks live here so
//! that the three readers and both import paths (CLI, upload form) refuse exactly the same
//! things, with one line naming the item at fault. Sizes are bounded because each item stores
//! its interaction so far: one huge early utterance would be copied into every later item.

use std::collections::HashSet;

use super::EvalSet;
use crate::shop::CAMERAS;

/// The longest utterance (customer speech in a transcript, or a system's output) accepted.
pub const MAX_SPEECH_BYTES: usize = 16 * 1024;
/// The longest identifier (interaction, database, system) accepted.
pub const MAX_ID_CHARS: usize = 200;
/// The longest database cell accepted.
pub const MAX_CELL_BYTES: usize = 4 * 1024;
/// The most turns of interaction history an item may carry.
pub const MAX_CONTEXT_TURNS: usize = 1000;

/// Why an evaluation set cannot be a study.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InvalidSet {
    #[error("the evaluation set has no items")]
    NoItems,
    #[error("database {database:?} has {rows} camera rows; a database has {CAMERAS}")]
    CameraRows { database: String, rows: usize },
    #[error("database {0:?} appears twice")]
    DuplicateDatabase(String),
    #[error("database {database:?}: a cell is over {MAX_CELL_BYTES} bytes")]
    LongCell { database: String },
    #[error("database {database:?}: a cell holds a NUL character")]
    NulCell { database: String },
    #[error("database id {0:?}: {1}")]
    DatabaseId(String, String),
    #[error("{at}: {problem}")]
    Item { at: String, problem: String },
}

fn id_problem(what: &str, id: &str) -> Option<String> {
    if id.trim().is_empty() {
        Some(format!("the {what} is empty"))
    } else if id.chars().count() > MAX_ID_CHARS {
        Some(format!("the {what} is over {MAX_ID_CHARS} characters"))
    } else if id.chars().any(char::is_control) {
        Some(format!("the {what} {id:?} holds a control character"))
    } else {
        None
    }
}

fn speech_problem(what: &str, text: &str) -> Option<String> {
    if text.contains('\0') {
        // Nothing says NUL; PostgreSQL cannot store it, so a study could import on one backend
        // and not on the other.
        return Some(format!("{what} holds a NUL character"));
    }
    (text.len() > MAX_SPEECH_BYTES)
        .then(|| format!("{what} is {} bytes, over the limit of {MAX_SPEECH_BYTES}", text.len()))
}

impl EvalSet {
    /// Checks what a study needs: items; each database with its 3 camera rows of 15 cells,
    /// once; each item with known database, a unique (interaction, turn), at least one output,
    /// no system twice, the same systems as every other item (Table 4 pairs them), and
    /// identifiers and speech within the stated limits.
    pub fn validate(&self) -> Result<(), InvalidSet> {
        if self.items.is_empty() {
            return Err(InvalidSet::NoItems);
        }
        let mut databases = HashSet::new();
        for database in &self.databases {
            if let Some(problem) = id_problem("database id", &database.id) {
                return Err(InvalidSet::DatabaseId(
                    database.id.chars().take(MAX_ID_CHARS).collect(),
                    problem,
                ));
            }
            if !databases.insert(database.id.as_str()) {
                return Err(InvalidSet::DuplicateDatabase(database.id.clone()));
            }
            if database.rows.len() != CAMERAS {
                return Err(InvalidSet::CameraRows {
                    database: database.id.clone(),
                    rows: database.rows.len(),
                });
            }
            let cells = database.rows.iter().flat_map(|row| row.iter());
            if cells.clone().flatten().any(|cell| cell.len() > MAX_CELL_BYTES) {
                return Err(InvalidSet::LongCell { database: database.id.clone() });
            }
            if cells.flatten().any(|cell| cell.contains('\0')) {
                return Err(InvalidSet::NulCell { database: database.id.clone() });
            }
        }
        let systems = self.systems();
        let mut seen = HashSet::new();
        for (index, item) in self.items.iter().enumerate() {
            let at = format!(
                "item {} ({} turn {})",
                index + 1,
                item.interaction_id.chars().take(MAX_ID_CHARS).collect::<String>(),
                item.turn
            );
            let fail = |problem: String| InvalidSet::Item { at: at.clone(), problem };
            if let Some(problem) = id_problem("interaction id", &item.interaction_id) {
                return Err(fail(problem));
            }
            if !databases.contains(item.database_id.as_str()) {
                return Err(fail(format!(
                    "database {:?} is not in the evaluation set",
                    item.database_id
                )));
            }
            if !seen.insert((item.interaction_id.as_str(), item.turn)) {
                return Err(fail("the same interaction and turn appear twice".into()));
            }
            if item.context.len() > MAX_CONTEXT_TURNS {
                return Err(fail(format!("over {MAX_CONTEXT_TURNS} turns of history")));
            }
            for (turn, context) in item.context.iter().enumerate() {
                let what = format!("the utterance of history turn {}", turn + 1);
                if let Some(problem) = speech_problem(&what, &context.utterance) {
                    return Err(fail(problem));
                }
            }
            if item.outputs.is_empty() {
                return Err(fail("no system outputs".into()));
            }
            let mut item_systems = HashSet::new();
            for output in &item.outputs {
                if let Some(problem) = id_problem("system name", &output.system) {
                    return Err(fail(problem));
                }
                if !item_systems.insert(output.system.as_str()) {
                    return Err(fail(format!("system {:?} appears twice", output.system)));
                }
                let what = format!("the output of {:?}", output.system);
                if let Some(problem) = speech_problem(&what, &output.output.utterance) {
                    return Err(fail(problem));
                }
            }
            if item_systems.len() != systems.len() {
                let missing: Vec<&str> = systems
                    .iter()
                    .map(String::as_str)
                    .filter(|s| !item_systems.contains(s))
                    .collect();
                return Err(fail(format!("no output of {}", missing.join(", "))));
            }
        }
        Ok(())
    }
}
