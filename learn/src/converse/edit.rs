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
    #[error("no camera named {0:?} in the catalogue")]
    Unknown(String),
}

/// One change to the database.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum DatabaseEdit {
    /// Sets camera row `camera` (0-based) × `attribute` to `value`; empty means the shop has
    /// no information.
    Cell { camera: usize, attribute: Attribute, value: String },
    /// Replaces camera row `camera` with the catalogue's camera named `name`; the row keeps its
    /// `camera_ID` (the place in the shop).
    Swap { camera: usize, name: String },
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
            DatabaseEdit::Swap { camera, name } => {
                let row = out.rows.get_mut(*camera).ok_or(EditError::Camera(camera + 1))?;
                let place = row[Attribute::CameraId.index()].clone();
                *row =
                    catalog.camera(name).ok_or_else(|| EditError::Unknown(name.clone()))?.clone();
                row[Attribute::CameraId.index()] = place;
            }
        }
        Ok(out)
    }
}

/// Every camera of a set of databases, by name (first occurrence kept; `camera_ID` is the
/// camera's place in the shop, not the model).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Catalog {
    pub cameras: Vec<[Option<String>; ATTRIBUTES]>,
}

impl Catalog {
    pub fn new(databases: &[Database]) -> Catalog {
        let mut cameras: Vec<[Option<String>; ATTRIBUTES]> = Vec::new();
        for row in databases.iter().flat_map(|db| &db.rows) {
            let name = &row[Attribute::CameraName.index()];
            if !cameras.iter().any(|c| &c[Attribute::CameraName.index()] == name) {
                cameras.push(row.clone());
            }
        }
        Catalog { cameras }
    }

    /// The project's own databases' 33 cameras.
    pub fn project() -> Catalog {
        Catalog::new(&crate::sim::fixtures::databases().unwrap_or_default())
    }

    /// The camera named `name`.
    pub fn camera(&self, name: &str) -> Option<&[Option<String>; ATTRIBUTES]> {
        self.cameras.iter().find(|c| c[Attribute::CameraName.index()].as_deref() == Some(name))
    }

    /// Every camera's name, in catalogue order.
    pub fn names(&self) -> Vec<String> {
        self.cameras.iter().filter_map(|c| c[Attribute::CameraName.index()].clone()).collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edits_are_checked_as_an_imported_database_is() {
        let catalog = Catalog::project();
        assert_eq!(catalog.cameras.len(), 33, "the project's databases hold 33 cameras");
        let db = crate::sim::fixtures::databases().unwrap().remove(0);
        let set = |camera, attribute, value: &str| {
            DatabaseEdit::Cell { camera, attribute, value: value.to_owned() }.apply(&db, &catalog)
        };
        let priced = set(1, Attribute::Price, "  $1,234 ").unwrap();
        assert_eq!(priced.rows[1][Attribute::Price.index()].as_deref(), Some("$1,234"));
        assert_eq!(set(0, Attribute::Price, "").unwrap().rows[0][Attribute::Price.index()], None);
        assert_eq!(set(3, Attribute::Price, "1"), Err(EditError::Camera(4)));
        assert_eq!(
            set(0, Attribute::Color, "red\nblue"),
            Err(EditError::Control { attribute: "color" })
        );
        assert_eq!(set(0, Attribute::CameraId, " "), Err(EditError::EmptyId));
        assert!(matches!(
            set(0, Attribute::Color, &"x".repeat(201)),
            Err(EditError::TooLong { .. })
        ));
        let name = catalog.names().pop().unwrap();
        let swapped =
            DatabaseEdit::Swap { camera: 2, name: name.clone() }.apply(&db, &catalog).unwrap();
        assert_eq!(swapped.rows[2][Attribute::CameraName.index()].as_deref(), Some(name.as_str()));
        assert_eq!(
            swapped.rows[2][Attribute::CameraId.index()],
            db.rows[2][Attribute::CameraId.index()]
        );
        let unknown = DatabaseEdit::Swap { camera: 0, name: "nothing".into() }.apply(&db, &catalog);
        assert_eq!(unknown, Err(EditError::Unknown("nothing".into())));
        assert!(check_database(&swapped).is_ok());
        let mut broken = db.clone();
        broken.rows.pop();
        assert!(check_database(&broken).is_err());
    }
}
