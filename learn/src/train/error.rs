//! Why training, loading a run or predicting failed: one enum whose messages name the file,
//! line or argument at fault.

use std::path::PathBuf;

use crate::clustering::ClusteringError;
use crate::shop::DatabaseError;
use crate::sim::SimError;

use super::folds::FoldError;

/// The files of a run directory, in the order they are checked.
pub const RUN_FILES: [&str; 4] =
    ["config.json", "model.safetensors", "vocabularies.json", "speech_clusters.csv"];

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("network: {0}")]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Fold(#[from] FoldError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Clustering(#[from] ClusteringError),
    #[error(transparent)]
    Database(#[from] DatabaseError),
    #[error(transparent)]
    WordNet(#[from] crate::text::WordNetError),
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: cannot write: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{path}:{line}: {message}")]
    Format { path: PathBuf, line: u64, message: String },
    #[error(
        "{dir}: missing {file} (a model directory holds config.json, model.safetensors, \
         vocabularies.json and speech_clusters.csv)"
    )]
    MissingFile { dir: PathBuf, file: &'static str },
    #[error(
        "{path}: the model was trained with the attribute columns {trained}, not the 15 of this build"
    )]
    AttributeSet { path: PathBuf, trained: String },
    #[error("{path}: {message}")]
    Incompatible { path: PathBuf, message: String },
    #[error("interaction {interaction}: database {database:?} is not among the data's databases")]
    UnknownDatabase { interaction: usize, database: String },
    #[error("{0}")]
    Data(String),
}
