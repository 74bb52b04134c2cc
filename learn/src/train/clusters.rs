//! The speech head's classes (§4.2.4, §4.2.5): class 0 is silence (shopkeeper actions without
//! speech), then one class per speech cluster in cluster-id order, each with its junk flag and
//! its medoid — the utterance the system says when it picks the class. A run directory keeps
//! them as `speech_clusters.csv` (`class, cluster_id, is_junk, size, medoid`; silence has an
//! empty cluster id).

use std::collections::HashMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::TrainError;
use crate::clustering::Clustering;

/// One output class of the speech head.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SpeechClass {
    /// The tree-cut label; `None` for silence.
    pub cluster: Option<usize>,
    pub junk: bool,
    /// Utterances in the cluster (turns without speech for silence).
    pub size: usize,
    /// What the system says: the medoid, with attribute symbols for the proposed system.
    pub medoid: String,
}

/// The classes, indexed by class number.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct SpeechClasses {
    pub classes: Vec<SpeechClass>,
    by_cluster: HashMap<usize, u32>,
}

const HEADER: [&str; 5] = ["class", "cluster_id", "is_junk", "size", "medoid"];

impl SpeechClasses {
    /// Classes from a clustering of `utterances` (`medoids[i]` is what utterance i says when it
    /// is a medoid); `silent` is the number of turns without speech.
    pub fn new(clustering: &Clustering, medoids: &[String], silent: usize) -> SpeechClasses {
        let mut classes =
            vec![SpeechClass { cluster: None, junk: false, size: silent, medoid: String::new() }];
        for c in &clustering.clusters {
            classes.push(SpeechClass {
                cluster: Some(c.id),
                junk: c.junk,
                size: c.size,
                medoid: medoids.get(c.medoid).cloned().unwrap_or_default(),
            });
        }
        SpeechClasses::from_classes(classes)
    }

    /// Classes as listed (class 0 should be silence).
    pub fn from_classes(classes: Vec<SpeechClass>) -> SpeechClasses {
        let by_cluster = classes
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.cluster.map(|id| (id, i as u32)))
            .collect();
        SpeechClasses { classes, by_cluster }
    }

    pub fn len(&self) -> usize {
        self.classes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }

    /// The class of a tree-cut label.
    pub fn class_of(&self, cluster: usize) -> Option<u32> {
        self.by_cluster.get(&cluster).copied()
    }

    /// Junk flags by class.
    pub fn junk(&self) -> Vec<bool> {
        self.classes.iter().map(|c| c.junk).collect()
    }

    /// Writes `speech_clusters.csv`.
    pub fn write(&self, path: &Path) -> Result<(), TrainError> {
        let fail = |e: csv::Error| TrainError::Write {
            path: path.to_owned(),
            source: std::io::Error::other(e.to_string()),
        };
        let mut writer = csv::Writer::from_path(path).map_err(fail)?;
        writer.write_record(HEADER).map_err(fail)?;
        for (i, c) in self.classes.iter().enumerate() {
            let cluster = c.cluster.map(|id| id.to_string()).unwrap_or_default();
            let junk = if c.junk { "1" } else { "0" };
            writer
                .write_record([&i.to_string(), &cluster, junk, &c.size.to_string(), &c.medoid])
                .map_err(fail)?;
        }
        writer.flush().map_err(|source| TrainError::Write { path: path.to_owned(), source })
    }

    /// Reads `speech_clusters.csv`; classes must be numbered 0, 1, … in order.
    pub fn read(path: &Path) -> Result<SpeechClasses, TrainError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| TrainError::Read { path: path.to_owned(), source })?;
        let format = |line: u64, message: String| TrainError::Format {
            path: path.to_owned(),
            line,
            message,
        };
        let mut reader = csv::ReaderBuilder::new().from_reader(text.as_bytes());
        let header = reader.headers().map_err(|e| format(1, e.to_string()))?.clone();
        if header.iter().ne(HEADER) {
            return Err(format(1, format!("expected the header {}", HEADER.join(","))));
        }
        let mut classes = Vec::new();
        for (k, record) in reader.records().enumerate() {
            let line = k as u64 + 2;
            let record = record.map_err(|e| format(line, e.to_string()))?;
            let field = |i: usize| record.get(i).unwrap_or("");
            if field(0) != k.to_string() {
                return Err(format(line, format!("expected class {k}, found {:?}", field(0))));
            }
            let cluster = match field(1) {
                "" => None,
                id => Some(id.parse().map_err(|_| format(line, format!("bad cluster id {id:?}")))?),
            };
            let junk = match field(2) {
                "0" => false,
                "1" => true,
                other => {
                    return Err(format(line, format!("is_junk must be 0 or 1, found {other:?}")));
                }
            };
            let size =
                field(3).parse().map_err(|_| format(line, format!("bad size {:?}", field(3))))?;
            classes.push(SpeechClass { cluster, junk, size, medoid: field(4).to_owned() });
        }
        if classes.first().is_none_or(|c| c.cluster.is_some()) {
            return Err(format(2, "class 0 must be silence (an empty cluster id)".to_owned()));
        }
        Ok(SpeechClasses::from_classes(classes))
    }
}

/// Joins word tokens back into text: no space before closing punctuation and contractions,
/// none after `$` — `["it", "'s", "$", "350", "."]` gives `it's $350.`.
pub fn detokenize(tokens: &[String]) -> String {
    let mut out = String::new();
    let mut glue_next = false;
    for token in tokens {
        let closing = matches!(token.as_str(), "." | "," | "?" | "!" | ";" | ":" | "%" | ")")
            || token.starts_with('\'')
            || token == "n't";
        if !out.is_empty() && !closing && !glue_next {
            out.push(' ');
        }
        out.push_str(token);
        glue_next = token == "$" || token == "(";
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(tokens: &[&str], expect: &str) {
        let tokens: Vec<String> = tokens.iter().map(|t| t.to_string()).collect();
        assert_eq!(detokenize(&tokens), expect);
    }

    #[test]
    fn detokenizes_the_matchers_tokens() {
        check(&["it", "is", "priced", "at", "<price>", "."], "it is priced at <price>.");
        check(&["it", "'s", "$", "350", ",", "is", "n't", "it", "?"], "it's $350, isn't it?");
        check(&["i", "do", "n't", "know"], "i don't know");
        check(&[], "");
    }

    #[test]
    fn classes_round_trip_and_bad_files_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let classes = SpeechClasses::from_classes(vec![
            SpeechClass { cluster: None, junk: false, size: 4, medoid: String::new() },
            SpeechClass { cluster: Some(3), junk: true, size: 9, medoid: "uh, \"so\"".into() },
            SpeechClass {
                cluster: Some(0),
                junk: false,
                size: 2,
                medoid: "it costs <price>.".into(),
            },
        ]);
        let path = dir.path().join("speech_clusters.csv");
        classes.write(&path).unwrap();
        let back = SpeechClasses::read(&path).unwrap();
        assert_eq!(back, classes);
        assert_eq!(back.class_of(0), Some(2));
        assert_eq!(back.junk(), [false, true, false]);
        std::fs::write(&path, "class,cluster_id,is_junk,size,medoid\n0,,0,1,\n2,5,0,1,x\n")
            .unwrap();
        let err = SpeechClasses::read(&path).unwrap_err().to_string();
        assert!(err.ends_with("speech_clusters.csv:3: expected class 1, found \"2\""), "{err}");
    }
}
