//! Editing the live shop's product database: change a cell (a price, a name), empty it, or
//! swap in another camera from the catalogue of every camera the project's databases hold
//! (`fixtures/databases/`, 33). An edited database obeys what an imported one does
//! (`Database::from_csv_str`): 3 cameras × 15 attributes, a camera id in every row, values
//! trimmed — and here also bounded and free of control characters.

use serde::{Deserialize, Serialize};

use crate::shop::{ATTRIBUTES, Attribute, CAMERAS, Database};

/// Characters a cell may hold (the longest value of the authors' databases has about 120).
pub const CELL_LIMIT: usize = 200;

/// Why an edit was refused.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum EditError {
    #[error("camera {0} does not exist (the shop has cameras 1 to {CAMERAS})")]
    Camera(usize),
    #[error("{attribute}: a value is limited to {CELL_LIMIT} characters")]
    TooLong { attribute: &'static str },
    #[error("{attribute}: a value may not contain control characters or line breaks")]
    Control { attribute: &'static str },
    #[error("camera_ID may not be empty: every camera needs its id")]
    EmptyId,
    #[error("no camera {0:?} in the catalogue")]
    Unknown(String),
}

/// One change to the database.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum DatabaseEdit {
    /// Sets camera row `camera` (0-based) × `attribute` to `value`; empty means the shop has
    /// no information.
    Cell { camera: usize, attribute: Attribute, value: String },
    /// Replaces camera row `camera` with the catalogue's camera of id `camera_id`.
    Swap { camera: usize, camera_id: String },
}

impl DatabaseEdit {
    /// `database` with the edit applied; nothing changes when it is refused.
    pub fn apply(&self, database: &Database, catalog: &Catalog) -> Result<Database, EditError> {
        let mut out = database.clone();
        match self {
            DatabaseEdit::Cell { camera, attribute, value } => {
                let row = out.rows.get_mut(*camera).ok_or(EditError::Camera(camera + 1))?;
                let column = attribute.column();
                if value.chars().any(char::is_control) {
                    return Err(EditError::Control { attribute: column });
                }
                let value = value.trim();
                if value.chars().count() > CELL_LIMIT {
                    return Err(EditError::TooLong { attribute: column });
                }
                if value.is_empty() && *attribute == Attribute::CameraId {
                    return Err(EditError::EmptyId);
                }
                row[attribute.index()] = (!value.is_empty()).then(|| value.to_owned());
            }
            DatabaseEdit::Swap { camera, camera_id } => {
                let row = out.rows.get_mut(*camera).ok_or(EditError::Camera(camera + 1))?;
                *row = catalog
                    .camera(camera_id)
                    .ok_or_else(|| EditError::Unknown(camera_id.clone()))?
                    .clone();
            }
        }
        Ok(out)
    }
}

/// Every camera of a set of databases, by id (first occurrence kept).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Catalog {
    pub cameras: Vec<[Option<String>; ATTRIBUTES]>,
}

impl Catalog {
    pub fn new(databases: &[Database]) -> Catalog {
        let mut cameras: Vec<[Option<String>; ATTRIBUTES]> = Vec::new();
        for row in databases.iter().flat_map(|db| &db.rows) {
            let id = &row[Attribute::CameraId.index()];
            if !cameras.iter().any(|c| &c[Attribute::CameraId.index()] == id) {
                cameras.push(row.clone());
            }
        }
        Catalog { cameras }
    }

    /// The project's own databases' 33 cameras.
    pub fn project() -> Catalog {
        Catalog::new(&crate::sim::fixtures::databases().unwrap_or_default())
    }

    /// The camera whose `camera_ID` is `id`.
    pub fn camera(&self, id: &str) -> Option<&[Option<String>; ATTRIBUTES]> {
        self.cameras.iter().find(|c| c[Attribute::CameraId.index()].as_deref() == Some(id))
    }

    /// (id, name) of every camera, in catalogue order.
    pub fn names(&self) -> Vec<(String, String)> {
        let get = |c: &[Option<String>; ATTRIBUTES], a: Attribute| {
            c[a.index()].clone().unwrap_or_default()
        };
        self.cameras
            .iter()
            .map(|c| (get(c, Attribute::CameraId), get(c, Attribute::CameraName)))
            .collect()
    }
}

/// Whether `database` is shaped and bounded as an imported one must be, and every cell as an
/// edit may make it.
pub fn check_database(database: &Database) -> Result<(), EditError> {
    if database.rows.len() != CAMERAS {
        return Err(EditError::Camera(database.rows.len()));
    }
    for row in &database.rows {
        for attribute in Attribute::ALL {
            let column = attribute.column();
            match &row[attribute.index()] {
                None if attribute == Attribute::CameraId => return Err(EditError::EmptyId),
                None => {}
                Some(v) => {
                    if v.chars().any(char::is_control) {
                        return Err(EditError::Control { attribute: column });
                    }
                    if v.chars().count() > CELL_LIMIT || v.trim() != v || v.is_empty() {
                        return Err(EditError::TooLong { attribute: column });
                    }
                }
            }
        }
    }
    if database.id.is_empty()
        || database.id.chars().count() > 100
        || database.id.chars().any(char::is_control)
    {
        return Err(EditError::Unknown(database.id.clone()));
    }
    Ok(())
}
