//! A run directory: one trained system on one fold, everything `predict` and the server need
//! to use it — `config.json` (system, fold, databases, shapes, settings, selected epoch, loss
//! weights), `model.safetensors` (the selected epoch's weights), `vocabularies.json`,
//! `speech_clusters.csv` — and `curve.csv`, the training curve, one row per epoch.

use std::io::Write;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use serde::{Deserialize, Serialize};

use super::clusters::SpeechClasses;
use super::error::{RUN_FILES, TrainError};
use super::fit::{EpochReport, TrainConfig};
use super::folds::Fold;
use super::vocabularies::Vocabularies;
use super::weights::ClassWeights;
use crate::nets::{CoreqaConfig, NetConfig, Network, System};
use crate::shop::Attribute;

/// The format tag of `config.json`.
pub const FORMAT: &str = "shopkeeper-run/1";

/// `config.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub format: String,
    pub system: System,
    pub fold: Fold,
    /// Database ids: training, validation, test.
    pub train_databases: Vec<String>,
    pub validation_database: String,
    pub test_database: String,
    /// The attribute columns the model was trained with.
    pub attributes: Vec<String>,
    pub net: NetConfig,
    /// COREQA's decoder shape (its output vocabulary is `vocabularies.json`'s `words`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coreqa: Option<CoreqaConfig>,
    pub train: TrainConfig,
    /// The epoch whose weights were kept (lowest validation loss), 1-based.
    pub best_epoch: usize,
    pub epochs_run: usize,
    pub weights: ClassWeights,
    /// Where the training data came from.
    pub data: String,
}

impl RunConfig {
    /// The current build's attribute columns.
    pub fn attribute_columns() -> Vec<String> {
        Attribute::ALL.iter().map(|a| a.column().to_owned()).collect()
    }
}

/// A loaded run.
pub struct Run {
    pub dir: PathBuf,
    pub config: RunConfig,
    pub network: Network,
    pub vocabularies: Vocabularies,
    pub speech: SpeechClasses,
}

fn write_file(path: &Path, text: &str) -> Result<(), TrainError> {
    std::fs::write(path, text).map_err(|source| TrainError::Write { path: path.to_owned(), source })
}

/// Writes a run directory (created if needed; files of an earlier run are replaced).
pub fn save_run(
    dir: &Path,
    config: &RunConfig,
    varmap: &candle_nn::VarMap,
    vocabularies: &Vocabularies,
    speech: &SpeechClasses,
) -> Result<(), TrainError> {
    std::fs::create_dir_all(dir)
        .map_err(|source| TrainError::Write { path: dir.to_owned(), source })?;
    write_file(&dir.join(RUN_FILES[0]), &to_json(config))?;
    varmap.save(dir.join(RUN_FILES[1]))?;
    write_file(&dir.join(RUN_FILES[2]), &to_json(vocabularies))?;
    speech.write(&dir.join(RUN_FILES[3]))
}

/// Pretty JSON with a final newline.
fn to_json<T: Serialize>(value: &T) -> String {
    serde_json::to_string_pretty(value).expect("run files serialise") + "\n"
}

/// A JSON file read into `T`; errors name the file (and the line).
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, TrainError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| TrainError::Read { path: path.to_owned(), source })?;
    serde_json::from_str(&text).map_err(|e| TrainError::Format {
        path: path.to_owned(),
        line: e.line() as u64,
        message: e.to_string(),
    })
}

impl Run {
    /// Loads a run directory, checking that its files exist and fit together.
    pub fn load(dir: &Path, device: &Device) -> Result<Run, TrainError> {
        if !dir.is_dir() {
            return Err(TrainError::Read {
                path: dir.to_owned(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory"),
            });
        }
        if let Some(file) = RUN_FILES.into_iter().find(|f| !dir.join(f).is_file()) {
            return Err(TrainError::MissingFile { dir: dir.to_owned(), file });
        }
        let config_path = dir.join(RUN_FILES[0]);
        let config: RunConfig = read_json(&config_path)?;
        let incompatible =
            |message: String| TrainError::Incompatible { path: config_path.clone(), message };
        if config.format != FORMAT {
            return Err(incompatible(format!("format {:?} is not {FORMAT:?}", config.format)));
        }
        if config.attributes != RunConfig::attribute_columns() {
            return Err(TrainError::AttributeSet {
                path: config_path,
                trained: config.attributes.join(","),
            });
        }
        let vocabularies: Vocabularies = read_json(&dir.join(RUN_FILES[2]))?;
        let speech = SpeechClasses::read(&dir.join(RUN_FILES[3]))?;
        let input_dim = vocabularies.layout().dim();
        if config.net.input_dim != input_dim {
            return Err(incompatible(format!(
                "the network reads {} inputs but the vocabularies give {input_dim}",
                config.net.input_dim
            )));
        }
        if config.net.speech_classes != speech.len() {
            return Err(incompatible(format!(
                "the network has {} speech classes but speech_clusters.csv lists {}",
                config.net.speech_classes,
                speech.len()
            )));
        }
        let weights_path = dir.join(RUN_FILES[1]);
        let tensors = candle_core::safetensors::load(&weights_path, device).map_err(|e| {
            TrainError::Incompatible { path: weights_path.clone(), message: e.to_string() }
        })?;
        if let Some(c) = &config.coreqa {
            let words = vocabularies.words.as_ref().map_or(0, |w| w.len());
            if words != c.words {
                return Err(incompatible(format!(
                    "the decoder says {} words but vocabularies.json lists {words}",
                    c.words
                )));
            }
        } else if config.system.generates() {
            return Err(incompatible("a coreqa run needs its \"coreqa\" settings".to_owned()));
        }
        let vb = VarBuilder::from_tensors(tensors, DType::F32, device);
        let network =
            Network::build(config.system, &config.net, config.coreqa.as_ref(), vb).map_err(
                |e| TrainError::Incompatible { path: weights_path.clone(), message: e.to_string() },
            )?;
        Ok(Run { dir: dir.to_owned(), config, network, vocabularies, speech })
    }
}

/// Writes the training curve as it grows: `curve.csv`, one row per epoch.
pub struct CurveWriter {
    path: PathBuf,
    file: std::fs::File,
}

/// The columns of `curve.csv`.
pub const CURVE_COLUMNS: [&str; 19] = [
    "epoch",
    "seconds",
    "train_loss",
    "train_speech",
    "train_location",
    "train_formation",
    "train_target",
    "train_camera",
    "train_attribute",
    "validation_loss",
    "validation_speech",
    "validation_location",
    "validation_formation",
    "validation_target",
    "validation_camera",
    "validation_attribute",
    "validation_speech_accuracy",
    "validation_action_accuracy",
    "best",
];

impl CurveWriter {
    /// Creates (or truncates) `dir/curve.csv` and writes its header.
    pub fn create(dir: &Path) -> Result<CurveWriter, TrainError> {
        std::fs::create_dir_all(dir)
            .map_err(|source| TrainError::Write { path: dir.to_owned(), source })?;
        let path = dir.join("curve.csv");
        let fail = |source| TrainError::Write { path: path.clone(), source };
        let mut file = std::fs::File::create(&path).map_err(fail)?;
        writeln!(file, "{}", CURVE_COLUMNS.join(",")).map_err(fail)?;
        Ok(CurveWriter { path, file })
    }

    pub fn push(&mut self, r: &EpochReport) -> Result<(), TrainError> {
        let (t, v) = (&r.train, &r.validation);
        let numbers = [
            r.seconds,
            t.total(),
            t.speech,
            t.location,
            t.formation,
            t.target,
            t.camera,
            t.attribute,
            v.total(),
            v.speech,
            v.location,
            v.formation,
            v.target,
            v.camera,
            v.attribute,
            r.validation_hits.speech_accuracy(),
            r.validation_hits.action_accuracy(),
        ];
        let numbers: Vec<String> = numbers.iter().map(|x| format!("{x:.6}")).collect();
        writeln!(self.file, "{},{},{}", r.epoch, numbers.join(","), u8::from(r.best))
            .map_err(|source| TrainError::Write { path: self.path.clone(), source })
    }
}
