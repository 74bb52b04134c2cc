//! The camera shop's product databases (paper §3.1.1, Table 2): 3 cameras ×
//! 15 attributes, one CSV per snapshot, an empty cell meaning the shop has no
//! information. Every other module addresses products through these types.
//!
//! The CSV format is the authors' (`camera_ID, camera_name, …, long_exposure`
//! header, one row per camera in shop order), so their databases load too.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Cameras per database; a row's position is the camera's place in the shop.
pub const CAMERAS: usize = 3;
/// Attribute columns per database, `camera_ID` included.
pub const ATTRIBUTES: usize = 15;

/// One column of a product database, in the paper's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Attribute {
    #[serde(rename = "camera_ID")]
    CameraId,
    #[serde(rename = "camera_name")]
    CameraName,
    #[serde(rename = "camera_type")]
    CameraType,
    #[serde(rename = "color")]
    Color,
    #[serde(rename = "weight")]
    Weight,
    #[serde(rename = "preset_modes")]
    PresetModes,
    #[serde(rename = "effects")]
    Effects,
    #[serde(rename = "price")]
    Price,
    #[serde(rename = "resolution")]
    Resolution,
    #[serde(rename = "optical_zoom")]
    OpticalZoom,
    #[serde(rename = "settings")]
    Settings,
    #[serde(rename = "autofocus_points")]
    AutofocusPoints,
    #[serde(rename = "sensor_size")]
    SensorSize,
    #[serde(rename = "ISO")]
    Iso,
    #[serde(rename = "long_exposure")]
    LongExposure,
}

impl Attribute {
    /// All attributes in column order; `ALL[a.index()] == a`.
    pub const ALL: [Attribute; ATTRIBUTES] = [
        Attribute::CameraId,
        Attribute::CameraName,
        Attribute::CameraType,
        Attribute::Color,
        Attribute::Weight,
        Attribute::PresetModes,
        Attribute::Effects,
        Attribute::Price,
        Attribute::Resolution,
        Attribute::OpticalZoom,
        Attribute::Settings,
        Attribute::AutofocusPoints,
        Attribute::SensorSize,
        Attribute::Iso,
        Attribute::LongExposure,
    ];

    /// Column position (0 = `camera_ID`).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The CSV column name, exactly as in the authors' files.
    pub fn column(self) -> &'static str {
        match self {
            Attribute::CameraId => "camera_ID",
            Attribute::CameraName => "camera_name",
            Attribute::CameraType => "camera_type",
            Attribute::Color => "color",
            Attribute::Weight => "weight",
            Attribute::PresetModes => "preset_modes",
            Attribute::Effects => "effects",
            Attribute::Price => "price",
            Attribute::Resolution => "resolution",
            Attribute::OpticalZoom => "optical_zoom",
            Attribute::Settings => "settings",
            Attribute::AutofocusPoints => "autofocus_points",
            Attribute::SensorSize => "sensor_size",
            Attribute::Iso => "ISO",
            Attribute::LongExposure => "long_exposure",
        }
    }

    /// The attribute of a column name, if it is one of the 15.
    pub fn from_column(name: &str) -> Option<Attribute> {
        Attribute::ALL.into_iter().find(|a| a.column() == name)
    }

    /// The attribute symbol that marks a mention of this attribute in a
    /// shopkeeper utterance (§4.2.3), e.g. `<price>`.
    pub fn symbol(self) -> String {
        format!("<{}>", self.column())
    }

    /// Human-readable name for interfaces ("optical zoom").
    pub fn label(self) -> &'static str {
        match self {
            Attribute::CameraId => "camera ID",
            Attribute::CameraName => "name",
            Attribute::CameraType => "type",
            Attribute::Color => "color",
            Attribute::Weight => "weight",
            Attribute::PresetModes => "preset modes",
            Attribute::Effects => "effects",
            Attribute::Price => "price",
            Attribute::Resolution => "resolution",
            Attribute::OpticalZoom => "optical zoom",
            Attribute::Settings => "settings",
            Attribute::AutofocusPoints => "autofocus points",
            Attribute::SensorSize => "sensor size",
            Attribute::Iso => "ISO",
            Attribute::LongExposure => "long exposure",
        }
    }
}

impl fmt::Display for Attribute {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.column())
    }
}

/// A database cell address: (camera row, attribute column).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    pub camera: usize,
    pub attribute: Attribute,
}

/// One snapshot of the shop's product information.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Database {
    /// Identifier of the snapshot (the file stem, e.g. `handmade_database_0-00`).
    pub id: String,
    /// `rows[camera][attribute.index()]`; `None` = no information.
    pub rows: Vec<[Option<String>; ATTRIBUTES]>,
}

/// Why a product database could not be read.
#[derive(Debug, thiserror::Error)]
pub enum DatabaseError {
    #[error("{path}: cannot read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}:{line}: malformed CSV: {message}")]
    Csv { path: PathBuf, line: u64, message: String },
    #[error(
        "{path}:1: unknown attribute column {column:?} (expected the 15 columns camera_ID … long_exposure)"
    )]
    UnknownAttribute { path: PathBuf, column: String },
    #[error("{path}:1: column {column:?} appears twice")]
    DuplicateAttribute { path: PathBuf, column: String },
    #[error("{path}:1: missing attribute column {column:?}")]
    MissingAttribute { path: PathBuf, column: &'static str },
    #[error("{path}:{line}: expected {expected} fields, found {found}")]
    RowShape { path: PathBuf, line: u64, expected: usize, found: usize },
    #[error("{path}: expected {expected} camera rows, found {found}")]
    RowCount { path: PathBuf, expected: usize, found: usize },
    #[error("{path}:{line}: camera_ID must not be empty")]
    MissingCameraId { path: PathBuf, line: u64 },
    #[error("{path}: no database CSV files found")]
    EmptyFolder { path: PathBuf },
}

impl Database {
    /// The value of a cell, `None` when the shop has no information.
    pub fn value(&self, cell: Cell) -> Option<&str> {
        self.rows.get(cell.camera)?[cell.attribute.index()].as_deref()
    }

    /// Whether a cell holds information (the paper's `H[i][j]`).
    pub fn has(&self, cell: Cell) -> bool {
        self.value(cell).is_some()
    }

    /// The `camera_ID` of a row (`CAMERA_1` in the authors' files).
    pub fn camera_id(&self, camera: usize) -> &str {
        self.rows[camera][Attribute::CameraId.index()].as_deref().unwrap_or("")
    }

    /// The has-information matrix `H` (cameras × attributes, 1.0 or 0.0).
    pub fn has_matrix(&self) -> Vec<[f32; ATTRIBUTES]> {
        self.rows.iter().map(|row| std::array::from_fn(|j| f32::from(row[j].is_some()))).collect()
    }

    /// Parses a database CSV; `path` is used for the id and in errors.
    pub fn from_csv_str(text: &str, path: &Path) -> Result<Database, DatabaseError> {
        let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(text.as_bytes());
        let csv_error = |e: csv::Error| DatabaseError::Csv {
            path: path.to_owned(),
            line: e.position().map_or(0, |p| p.line()),
            message: e.to_string(),
        };
        let header = reader.headers().map_err(csv_error)?.clone();
        // order[k] = attribute of the k-th field.
        let mut order = Vec::with_capacity(header.len());
        for column in header.iter() {
            let column = column.trim();
            let attribute = Attribute::from_column(column).ok_or_else(|| {
                DatabaseError::UnknownAttribute { path: path.to_owned(), column: column.to_owned() }
            })?;
            if order.contains(&attribute) {
                return Err(DatabaseError::DuplicateAttribute {
                    path: path.to_owned(),
                    column: column.to_owned(),
                });
            }
            order.push(attribute);
        }
        if let Some(missing) = Attribute::ALL.into_iter().find(|a| !order.contains(a)) {
            return Err(DatabaseError::MissingAttribute {
                path: path.to_owned(),
                column: missing.column(),
            });
        }
        let mut rows = Vec::with_capacity(CAMERAS);
        for record in reader.records() {
            let record = record.map_err(csv_error)?;
            let line = record.position().map_or(0, |p| p.line());
            if record.iter().all(|f| f.trim().is_empty()) {
                continue;
            }
            if record.len() != ATTRIBUTES {
                return Err(DatabaseError::RowShape {
                    path: path.to_owned(),
                    line,
                    expected: ATTRIBUTES,
                    found: record.len(),
                });
            }
            let mut row: [Option<String>; ATTRIBUTES] = Default::default();
            for (field, attribute) in record.iter().zip(&order) {
                let value = field.trim();
                row[attribute.index()] = (!value.is_empty()).then(|| value.to_owned());
            }
            if row[Attribute::CameraId.index()].is_none() {
                return Err(DatabaseError::MissingCameraId { path: path.to_owned(), line });
            }
            rows.push(row);
        }
        if rows.len() != CAMERAS {
            return Err(DatabaseError::RowCount {
                path: path.to_owned(),
                expected: CAMERAS,
                found: rows.len(),
            });
        }
        let id = path.file_stem().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        Ok(Database { id, rows })
    }

    /// Reads one database CSV file.
    pub fn load(path: &Path) -> Result<Database, DatabaseError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| DatabaseError::Io { path: path.to_owned(), source })?;
        Database::from_csv_str(&text, path)
    }

    /// Reads every `*.csv` in a folder, sorted by file name (the snapshots'
    /// order in time).
    pub fn load_dir(dir: &Path) -> Result<Vec<Database>, DatabaseError> {
        let entries = std::fs::read_dir(dir)
            .map_err(|source| DatabaseError::Io { path: dir.to_owned(), source })?;
        let mut paths = Vec::new();
        for entry in entries {
            let entry =
                entry.map_err(|source| DatabaseError::Io { path: dir.to_owned(), source })?;
            let path = entry.path();
            if path.extension().is_some_and(|e| e == "csv") {
                paths.push(path);
            }
        }
        paths.sort();
        if paths.is_empty() {
            return Err(DatabaseError::EmptyFolder { path: dir.to_owned() });
        }
        paths.iter().map(|p| Database::load(p)).collect()
    }

    /// Writes the database in the CSV format it was read from.
    pub fn to_csv_string(&self) -> String {
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer
            .write_record(Attribute::ALL.iter().map(|a| a.column()))
            .expect("writing to memory cannot fail");
        for row in &self.rows {
            writer
                .write_record(row.iter().map(|v| v.as_deref().unwrap_or("")))
                .expect("writing to memory cannot fail");
        }
        String::from_utf8(writer.into_inner().expect("flush to memory")).expect("utf-8 csv")
    }
}

/// A database whose first camera has `cells` (attribute index, value) and whose other cells
/// are empty, for the networks' tests.
#[cfg(test)]
pub(crate) fn first_camera_database(cells: &[(usize, &str)]) -> Database {
    let header = Attribute::ALL.map(|a| a.column()).join(",");
    let mut rows = String::new();
    for camera in 0..CAMERAS {
        let mut row: Vec<String> = vec![String::new(); ATTRIBUTES];
        row[0] = format!("CAMERA_{}", camera + 1);
        if camera == 0 {
            for &(a, v) in cells {
                row[a] = v.to_owned();
            }
        }
        rows.push_str(&row.join(","));
        rows.push('\n');
    }
    Database::from_csv_str(&format!("{header}\n{rows}"), std::path::Path::new("d.csv"))
        .expect("a well-formed test database")
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "camera_ID,camera_name,camera_type,color,weight,preset_modes,effects,price,resolution,optical_zoom,settings,autofocus_points,sensor_size,ISO,long_exposure";

    fn csv_with(rows: &[&str]) -> String {
        let mut text = format!("{HEADER}\n");
        for row in rows {
            text.push_str(row);
            text.push('\n');
        }
        text
    }

    const ROW: &str = "CAMERA_1,Canon X,compact camera,black,200 grams,\"9 modes (e.g. a, b)\",,$350,20 megapixels,5x optical zoom,manual,9 autofocus points,1 inch,100 to 3200 ISO,up to 30 seconds";

    #[test]
    fn reads_cells_and_empty_cells() {
        let text = csv_with(&[ROW, ROW, ROW]);
        let db = Database::from_csv_str(&text, Path::new("dbs/snap-01.csv")).unwrap();
        assert_eq!(db.id, "snap-01");
        assert_eq!(db.value(Cell { camera: 0, attribute: Attribute::Price }), Some("$350"));
        assert_eq!(
            db.value(Cell { camera: 2, attribute: Attribute::PresetModes }),
            Some("9 modes (e.g. a, b)")
        );
        assert!(!db.has(Cell { camera: 1, attribute: Attribute::Effects }));
        assert_eq!(db.has_matrix()[1][Attribute::Effects.index()], 0.0);
        let again = Database::from_csv_str(&db.to_csv_string(), Path::new("snap-01.csv")).unwrap();
        assert_eq!(again, db);
    }

    #[test]
    fn names_file_and_line_of_bad_input() {
        let path = Path::new("bad.csv");
        let unknown = csv_with(&[ROW]).replace("long_exposure", "shutter");
        let err = Database::from_csv_str(&unknown, path).unwrap_err().to_string();
        assert!(err.contains("bad.csv:1") && err.contains("shutter"), "{err}");

        let short = csv_with(&[ROW, "CAMERA_2,too,few", ROW]);
        let err = Database::from_csv_str(&short, path).unwrap_err().to_string();
        assert!(err.contains("bad.csv:3") && err.contains("found 3"), "{err}");

        let two = csv_with(&[ROW, ROW]);
        let err = Database::from_csv_str(&two, path).unwrap_err().to_string();
        assert!(err.contains("expected 3 camera rows, found 2"), "{err}");
    }

    #[test]
    fn attribute_columns_round_trip() {
        for (i, a) in Attribute::ALL.into_iter().enumerate() {
            assert_eq!(a.index(), i);
            assert_eq!(Attribute::from_column(a.column()), Some(a));
        }
        assert_eq!(Attribute::Price.symbol(), "<price>");
        assert_eq!(Attribute::from_column("iso"), None);
    }
}
