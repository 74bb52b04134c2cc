//! Approximate string matching of database contents in shopkeeper utterances
//! (paper §4.2.3): find the mentions of product information, replace each by
//! its attribute symbol (`<price>`) and remember the (camera, attribute) cell
//! it came from, so the network can later copy up-to-date contents there.
//!
//! The procedure is the authors' (`stringmatch2.py`), step for step:
//! - tokens: [`crate::text::match_tokens`] for utterances, and for values the
//!   same after the clean-ups of [`value_tokens`];
//! - search: every value of every camera (not `camera_ID`, not empty, not
//!   longer than the utterance) with fuzzysearch's `find_near_matches` at
//!   [`max_distance`] edits, ported in [`fuzzy`];
//! - filter: a match is dropped when a token containing a digit occurs on one
//!   side only (set membership, not position: `$ 350` against `350` keeps);
//! - selection: smallest distance first, then the longest matched text in
//!   characters, then the search order (camera, attribute, position); a match
//!   overlapping one already chosen is rejected;
//! - replacement right to left, one symbol per mention.
//!
//! Mentions are reported in reading order; the authors listed them right to
//! left.

pub mod benchmark;
pub mod fuzzy;
mod ngram;
mod select;

use std::collections::HashMap;

use serde::Serialize;

pub use fuzzy::{FuzzyMatch, Scratch, find_near_matches, find_near_matches_into};
pub use select::replace_with_symbols;

use crate::shop::{Attribute, CAMERAS, Cell, Database};
use crate::text::{match_tokens, normalize_for_matching, words};

/// The paper's limit: floor(19/30 × tokens of the value) edits, so 0, 1, 1, 2
/// edits for values of 1–4 tokens.
pub fn max_distance(value_tokens: usize) -> usize {
    value_tokens * 19 / 30
}

/// The tokens of a database value as the search sees them: normalised like
/// utterances, with the words every value of the column repeats removed
/// ("camera" from camera types, "optical zoom", "autofocus points", "iso").
pub fn value_tokens(attribute: Attribute, value: &str) -> Vec<String> {
    let normalized = normalize_for_matching(value);
    let cleaned = match attribute {
        Attribute::CameraType => normalized.replace("camera", ""),
        Attribute::OpticalZoom => normalized.replace("optical zoom", ""),
        Attribute::AutofocusPoints => normalized.replace("autofocus points", ""),
        Attribute::Iso => normalized.replace("iso", ""),
        _ => normalized,
    };
    words(&cleaned)
}

/// A mention of a database value in an utterance: `tokens[start..end]`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Mention {
    pub cell: Cell,
    pub start: usize,
    pub end: usize,
    pub distance: usize,
    /// The matched tokens joined by single spaces.
    pub text: String,
}

/// A match the search found, before filtering and selection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Candidate {
    pub cell: Cell,
    pub found: FuzzyMatch,
}

/// The result of matching one utterance.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MatchedUtterance {
    pub tokens: Vec<String>,
    pub with_symbols: Vec<String>,
    pub mentions: Vec<Mention>,
}

/// One database value ready for the search.
struct Value {
    cell: Cell,
    tokens: Vec<String>,
    /// Token ids in the matcher's vocabulary.
    ids: Vec<u32>,
    max_distance: usize,
}

/// Token id of every utterance token no value contains.
const UNKNOWN: u32 = u32::MAX;

/// The values of one database, prepared once and matched against many
/// utterances. Tokens are compared as ids of the values' own vocabulary.
pub struct Matcher {
    values: Vec<Value>,
    vocabulary: HashMap<String, u32>,
}

impl Matcher {
    /// Prepares every searchable value, in the authors' order: camera by
    /// camera, attributes in column order.
    pub fn new(database: &Database) -> Matcher {
        let mut vocabulary: HashMap<String, u32> = HashMap::new();
        let mut values = Vec::new();
        for camera in 0..database.rows.len().min(CAMERAS) {
            for attribute in Attribute::ALL.into_iter().skip(1) {
                let cell = Cell { camera, attribute };
                let Some(text) = database.value(cell) else { continue };
                let tokens = value_tokens(attribute, text);
                if tokens.is_empty() {
                    continue;
                }
                let ids = tokens
                    .iter()
                    .map(|t| {
                        let next = vocabulary.len() as u32;
                        *vocabulary.entry(t.clone()).or_insert(next)
                    })
                    .collect();
                values.push(Value { cell, max_distance: max_distance(tokens.len()), tokens, ids });
            }
        }
        Matcher { values, vocabulary }
    }

    /// The searchable values and their tokens, in search order.
    pub fn values(&self) -> impl Iterator<Item = (Cell, &[String])> {
        self.values.iter().map(|v| (v.cell, v.tokens.as_slice()))
    }

    /// Utterance tokens as vocabulary ids.
    fn encode(&self, tokens: &[String]) -> Vec<u32> {
        tokens.iter().map(|t| self.vocabulary.get(t).copied().unwrap_or(UNKNOWN)).collect()
    }

    /// Runs fuzzysearch for every value that can match, calling `found` with
    /// the value's index and its consolidated matches (never empty).
    fn search(
        &self,
        ids: &[u32],
        scratch: &mut Search,
        mut found: impl FnMut(usize, &[FuzzyMatch]),
    ) {
        // With the paper's limit (fewer edits than tokens, under three tokens per edit)
        // fuzzysearch runs its exact or linear search, both of which start
        // every candidate at one of the value's first k + 1 tokens: a value
        // none of whose first k + 1 tokens occurs cannot match and is skipped.
        scratch.present.clear();
        scratch.present.resize(self.vocabulary.len(), false);
        for &id in ids {
            if let Some(p) = scratch.present.get_mut(id as usize) {
                *p = true;
            }
        }
        for (i, value) in self.values.iter().enumerate() {
            if value.ids.len() > ids.len() {
                continue;
            }
            let heads = &value.ids[..(value.max_distance + 1).min(value.ids.len())];
            if !heads.iter().any(|&h| scratch.present[h as usize]) {
                continue;
            }
            find_near_matches_into(
                &value.ids,
                ids,
                value.max_distance,
                &mut scratch.fuzzy,
                &mut scratch.matches,
            );
            if !scratch.matches.is_empty() {
                found(i, &scratch.matches);
            }
        }
    }

    /// Every match fuzzysearch finds in `tokens`, in the authors' order.
    pub fn candidates(&self, tokens: &[String]) -> Vec<Candidate> {
        let mut out = Vec::new();
        self.search(&self.encode(tokens), &mut Search::default(), |i, matches| {
            let cell = self.values[i].cell;
            out.extend(matches.iter().map(|&found| Candidate { cell, found }));
        });
        out
    }

    /// The mentions in already tokenised text, in reading order.
    pub fn find(&self, tokens: &[String]) -> Vec<Mention> {
        let mut found = Vec::new();
        self.search(&self.encode(tokens), &mut Search::default(), |i, matches| {
            let value = &self.values[i];
            found.extend(matches.iter().map(|&m| (value.cell, value.tokens.as_slice(), m)));
        });
        select::select(&found, tokens)
    }

    /// Tokenises an utterance, finds its mentions and replaces them.
    pub fn match_utterance(&self, utterance: &str) -> MatchedUtterance {
        let tokens = match_tokens(utterance);
        let mentions = self.find(&tokens);
        let with_symbols = replace_with_symbols(&tokens, &mentions);
        MatchedUtterance { tokens, with_symbols, mentions }
    }
}

/// Buffers reused across the values of one search.
#[derive(Default)]
struct Search {
    fuzzy: Scratch,
    matches: Vec<FuzzyMatch>,
    present: Vec<bool>,
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use proptest::prelude::*;

    use super::*;

    const HEADER: &str = "camera_ID,camera_name,camera_type,color,weight,preset_modes,effects,price,resolution,optical_zoom,settings,autofocus_points,sensor_size,ISO,long_exposure";

    fn database(rows: [&str; 3]) -> Database {
        let text = format!("{HEADER}\n{}\n{}\n{}\n", rows[0], rows[1], rows[2]);
        Database::from_csv_str(&text, Path::new("test.csv")).unwrap()
    }

    fn shop() -> Database {
        database([
            "CAMERA_1,Sony Alpha 5100,E-mount camera,black or white,225 grams,,,$350,24.7 megapixels,,manual settings,179 autofocus points,,100 to 25600 ISO,",
            "CAMERA_2,Nikon A900,compact digital camera,black,300 grams,,,$400,20 megapixels,35x optical zoom,manual settings,,,,",
            "CAMERA_3,Fuji X,camera,,,,,,,,,,,,",
        ])
    }

    #[track_caller]
    fn check(utterance: &str, with_symbols: &str, cells: &[(usize, Attribute)]) {
        let result = Matcher::new(&shop()).match_utterance(utterance);
        assert_eq!(result.with_symbols.join(" "), with_symbols, "{utterance:?}");
        let got: Vec<(usize, Attribute)> =
            result.mentions.iter().map(|m| (m.cell.camera, m.cell.attribute)).collect();
        assert_eq!(got, cells, "{utterance:?}");
    }

    #[test]
    fn values_are_cleaned_like_the_authors() {
        assert_eq!(
            value_tokens(Attribute::CameraType, "E-mount interchangeable lens camera"),
            ["e", "mount", "interchangeable", "lens"]
        );
        assert_eq!(value_tokens(Attribute::OpticalZoom, "35x optical zoom"), ["35x"]);
        assert_eq!(value_tokens(Attribute::AutofocusPoints, "9 autofocus points"), ["9"]);
        assert_eq!(value_tokens(Attribute::Iso, "100 to 3200 ISO"), ["100", "to", "3200"]);
        assert_eq!(value_tokens(Attribute::Price, "$350"), ["$", "350"]);
        assert!(value_tokens(Attribute::CameraType, "Camera").is_empty());
        assert_eq!((1..=6).map(max_distance).collect::<Vec<_>>(), [0, 1, 1, 2, 3, 3]);
    }

    #[test]
    fn finds_replaces_and_filters() {
        check(
            "This is the Sony Alpha 5100, it costs $350.",
            "this is the <camera_name> it costs <price> .",
            &[(0, Attribute::CameraName), (0, Attribute::Price)],
        );
        // A number on one side only drops the match; the dollar sign may go.
        check("It costs $351.", "it costs $ 351 .", &[]);
        check("It costs 400 dollars.", "it costs <price> dollars .", &[(1, Attribute::Price)]);
        // Equal values: the first camera in search order wins.
        check("It has manual settings.", "it has <settings> .", &[(0, Attribute::Settings)]);
        // "black or white" (exact, longer) beats "black" (exact) of camera 2.
        check("Black or white.", "<color> .", &[(0, Attribute::Color)]);
        // A value longer than the utterance is not searched.
        check("Sony", "sony", &[]);
        check("", "", &[]);
        check("?!;", "", &[]);
        check("camera", "camera", &[]);
    }

    #[test]
    fn candidates_come_in_search_order() {
        let matcher = Matcher::new(&shop());
        let tokens = match_tokens("black or white, black");
        let cells: Vec<(usize, Attribute, usize, usize)> = matcher
            .candidates(&tokens)
            .iter()
            .map(|c| (c.cell.camera, c.cell.attribute, c.found.start, c.found.end))
            .collect();
        assert_eq!(
            cells,
            [(0, Attribute::Color, 0, 3), (1, Attribute::Color, 0, 1), (1, Attribute::Color, 3, 4),]
        );
        // Camera 3's type is only "camera", which the clean-up empties.
        let emptied = Cell { camera: 2, attribute: Attribute::CameraType };
        assert!(matcher.values().all(|(cell, _)| cell != emptied));
        assert_eq!(matcher.values().filter(|(cell, _)| cell.camera == 2).count(), 1);
    }

    proptest! {
        #[test]
        fn never_panics_and_spans_fit(utterance in "\\PC{0,60}", value in "\\PC{0,30}") {
            let row = |id: &str| {
                let cells: Vec<String> = (0..14).map(|_| format!("\"{}\"", value.replace('"', "\"\""))).collect();
                format!("{id},{}", cells.join(","))
            };
            let text = format!("{HEADER}\n{}\n{}\n{}\n", row("A"), row("B"), row("C"));
            let Ok(db) = Database::from_csv_str(&text, Path::new("p.csv")) else { return Ok(()) };
            let result = Matcher::new(&db).match_utterance(&utterance);
            let mut covered = 0;
            for (i, m) in result.mentions.iter().enumerate() {
                prop_assert!(m.start < m.end && m.end <= result.tokens.len());
                prop_assert!(m.distance <= max_distance(value_tokens(m.cell.attribute, &value).len()));
                if let Some(next) = result.mentions.get(i + 1) {
                    prop_assert!(m.end <= next.start);
                }
                covered += m.end - m.start;
            }
            prop_assert_eq!(result.with_symbols.len(), result.tokens.len() - covered + result.mentions.len());
        }

        #[test]
        fn fuzzy_matches_are_consolidated(
            pattern in proptest::collection::vec(0u8..4, 0..8),
            text in proptest::collection::vec(0u8..4, 0..20),
            k in 0usize..6,
        ) {
            let found = find_near_matches(&pattern, &text, k);
            for pair in found.windows(2) {
                prop_assert!(pair[0] < pair[1]);
                if k > 0 {
                    prop_assert!(pair[0].end <= pair[1].start || pair[0].start == pair[0].end);
                }
            }
            for m in &found {
                prop_assert!(m.start <= m.end && m.end <= text.len() && m.dist <= k);
            }
        }
    }
}
