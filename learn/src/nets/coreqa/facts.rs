//! The database "facts" of §5.1: one (camera, attribute, value) triple per cell, 3 × 15 = 45
//! per database, each part a token sequence (`CAMERA_2` → `camera 2`, `optical_zoom` →
//! `optical zoom`, the value by the authors' string-search tokens; an empty cell has an empty
//! value). The value tokens are what the retrieve mode can say: the *candidates*.

use crate::shop::{ATTRIBUTES, Attribute, CAMERAS, Cell, Database};

use super::words::tokens;

/// Facts per database.
pub const FACTS: usize = CAMERAS * ATTRIBUTES;

/// The fact number of a cell: camera-major, `camera · 15 + attribute`.
pub fn fact_of(cell: Cell) -> usize {
    cell.camera * ATTRIBUTES + cell.attribute.index()
}

/// The cell of a fact number.
pub fn cell_of(fact: usize) -> Cell {
    Cell { camera: fact / ATTRIBUTES, attribute: Attribute::ALL[fact % ATTRIBUTES] }
}

/// The camera part of a fact: `camera k`.
pub fn camera_tokens(camera: usize) -> Vec<String> {
    vec!["camera".to_owned(), (camera + 1).to_string()]
}

/// The attribute part of a fact: its column name's words.
pub fn attribute_tokens(attribute: Attribute) -> Vec<String> {
    attribute.column().to_lowercase().split('_').map(str::to_owned).collect()
}

/// One database's facts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DatabaseFacts {
    /// The value tokens of each fact, `FACTS` of them (empty for a cell without information).
    pub values: Vec<Vec<String>>,
    /// Every value token, in fact order: `(fact, position in the value)`.
    pub candidates: Vec<(usize, usize)>,
}

impl DatabaseFacts {
    pub fn new(database: &Database) -> DatabaseFacts {
        let values: Vec<Vec<String>> = (0..FACTS)
            .map(|k| database.value(cell_of(k)).map(tokens).unwrap_or_default())
            .collect();
        let candidates = values
            .iter()
            .enumerate()
            .flat_map(|(k, v)| (0..v.len()).map(move |j| (k, j)))
            .collect();
        DatabaseFacts { values, candidates }
    }

    /// The token a candidate says.
    pub fn candidate_token(&self, candidate: usize) -> &str {
        let (k, j) = self.candidates[candidate];
        &self.values[k][j]
    }

    /// The candidates that say `token`.
    pub fn candidates_of<'a>(&'a self, token: &'a str) -> impl Iterator<Item = usize> + 'a {
        (0..self.candidates.len()).filter(move |&c| self.candidate_token(c) == token)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn facts_and_candidates_of_a_database() {
        let header = Attribute::ALL.map(|a| a.column()).join(",");
        let text = format!(
            "{header}\nCAMERA_1,Alpha One,compact,black,,,,$350,,,,,,,\n\
             CAMERA_2,Beta,,,,,,,,,,,,,\nCAMERA_3,Gamma,,,,,,$99,,,,,,,\n"
        );
        let db = Database::from_csv_str(&text, Path::new("d.csv")).unwrap();
        let facts = DatabaseFacts::new(&db);
        assert_eq!(facts.values.len(), 45);
        let price = Cell { camera: 0, attribute: Attribute::Price };
        assert_eq!(facts.values[fact_of(price)], ["$", "350"]);
        assert_eq!(cell_of(fact_of(price)), price);
        assert!(facts.values[fact_of(Cell { camera: 1, attribute: Attribute::Price })].is_empty());
        let names: Vec<&str> =
            facts.candidates_of("350").map(|c| facts.candidate_token(c)).collect();
        assert_eq!(names, ["350"]);
        assert_eq!(facts.candidates_of("$").count(), 2);
        assert_eq!(camera_tokens(2), ["camera", "3"]);
        assert_eq!(attribute_tokens(Attribute::OpticalZoom), ["optical", "zoom"]);
    }
}
