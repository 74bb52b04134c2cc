//! The files around speech clustering: utterance lists (text, one per line, or the `Utterance`
//! column of a CSV), our clusters CSV (`cluster_id, is_medoid, is_junk, utterance`) and the
//! authors' `speech_clusters_*.csv` (`Cluster.ID, Is.Representative, Is.Junk, Utterance, …`).

use std::path::Path;

use super::{Clustering, ClusteringError};

/// One row of a clusters CSV, ours or the authors'.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClusterRow {
    pub cluster_id: String,
    pub is_medoid: bool,
    pub is_junk: bool,
    pub utterance: String,
}

const OURS: [&str; 4] = ["cluster_id", "is_medoid", "is_junk", "utterance"];
const AUTHORS: [&str; 4] = ["Cluster.ID", "Is.Representative", "Is.Junk", "Utterance"];

fn file_error(action: &'static str, path: &Path, e: impl ToString) -> ClusteringError {
    ClusteringError::File { action, path: path.to_path_buf(), message: e.to_string() }
}

/// The utterances of a text file (one per line, blank lines included) or, for a `.csv` file,
/// of its `Utterance` column.
pub fn read_utterances(path: &Path) -> Result<Vec<String>, ClusteringError> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        let rows = read_columns(path, &["Utterance"])?;
        return Ok(rows.into_iter().map(|mut r| r.swap_remove(0)).collect());
    }
    let text = std::fs::read_to_string(path).map_err(|e| file_error("read", path, e))?;
    Ok(text.lines().map(str::to_string).collect())
}

/// Writes one row per utterance of `clustering` (flags as 1/0, like the authors').
pub fn write_clusters(
    path: &Path,
    utterances: &[&str],
    clustering: &Clustering,
) -> Result<(), ClusteringError> {
    let error = |e: csv::Error| file_error("write", path, e);
    let mut writer = csv::Writer::from_path(path).map_err(error)?;
    writer.write_record(OURS).map_err(error)?;
    let flag = |b: bool| if b { "1" } else { "0" };
    for (i, utterance) in utterances.iter().enumerate() {
        let id = clustering.labels[i].to_string();
        let row =
            [id.as_str(), flag(clustering.is_medoid(i)), flag(clustering.is_junk(i)), utterance];
        writer.write_record(row).map_err(error)?;
    }
    writer.flush().map_err(|e| file_error("write", path, e))
}

/// The rows of one of our clusters CSVs, or of the authors' (recognised by their header).
pub fn read_clusters(path: &Path) -> Result<Vec<ClusterRow>, ClusteringError> {
    let header = read_header(path)?;
    let names = if header.iter().any(|h| h == AUTHORS[0]) { AUTHORS } else { OURS };
    let flag = |v: &str, line: usize| match v {
        "1" | "TRUE" | "true" => Ok(true),
        "0" | "FALSE" | "false" => Ok(false),
        _ => Err(ClusteringError::Format {
            path: path.to_path_buf(),
            line,
            reason: format!("{v:?} is not a 0/1 flag"),
        }),
    };
    read_columns(path, &names)?
        .into_iter()
        .enumerate()
        .map(|(row, mut r)| {
            let line = row + 2;
            Ok(ClusterRow {
                is_medoid: flag(&r[1], line)?,
                is_junk: flag(&r[2], line)?,
                utterance: std::mem::take(&mut r[3]),
                cluster_id: std::mem::take(&mut r[0]),
            })
        })
        .collect()
}

fn read_header(path: &Path) -> Result<Vec<String>, ClusteringError> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| file_error("read", path, e))?;
    let header = reader.headers().map_err(|e| file_error("read", path, e))?;
    Ok(header.iter().map(str::to_string).collect())
}

/// The named columns of every data row.
fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<String>>, ClusteringError> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| file_error("read", path, e))?;
    let header = reader.headers().map_err(|e| file_error("read", path, e))?.clone();
    let columns = names
        .iter()
        .map(|name| {
            header.iter().position(|h| h == *name).ok_or_else(|| ClusteringError::Format {
                path: path.to_path_buf(),
                line: 1,
                reason: format!("no column {name:?} in the header"),
            })
        })
        .collect::<Result<Vec<usize>, _>>()?;
    reader
        .records()
        .enumerate()
        .map(|(row, record)| {
            let record = record.map_err(|e| ClusteringError::Format {
                path: path.to_path_buf(),
                line: row + 2,
                reason: e.to_string(),
            })?;
            Ok(columns.iter().map(|&c| record.get(c).unwrap_or_default().to_string()).collect())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clustering::{ClusteringConfig, cluster_utterances};

    #[test]
    fn clusters_round_trip_and_bad_files_are_errors() {
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        let utterances = ["it is <price> .", "it's \"quoted\", with commas"];
        let clustering =
            cluster_utterances(&utterances, &ClusteringConfig::default(), &()).unwrap();
        let out = dir.join("clusters.csv");
        write_clusters(&out, &utterances, &clustering).unwrap();
        let rows = read_clusters(&out).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].utterance, utterances[1]);
        assert_eq!(rows[0].cluster_id, "0");
        assert_eq!(
            read_utterances(&out).unwrap_err().to_string(),
            format!("{}:1: no column \"Utterance\" in the header", out.display())
        );
        let bad = dir.join("bad.csv");
        std::fs::write(&bad, "cluster_id,is_medoid,is_junk,utterance\n1,yes,0,hello\n").unwrap();
        assert!(matches!(read_clusters(&bad), Err(ClusteringError::Format { line: 2, .. })));
        let missing = dir.join("missing.txt");
        assert!(matches!(read_utterances(&missing), Err(ClusteringError::File { .. })));
    }
}
