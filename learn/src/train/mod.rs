//! Training and running the action predictors (paper §5.2): examples from simulated
//! interactions, batches with masks, class-weighted losses, clipped Adam, validation-loss model
//! selection, the 11-fold rotation, run directories (safetensors weights with the vocabularies,
//! speech clusters and configuration beside them), predictions and the training benchmark.

pub mod batch;
pub mod bench;
pub mod checkpoint;
pub mod clusters;
pub mod coreqa;
pub mod error;
pub mod examples;
pub mod fit;
pub mod folds;
pub mod loss;
pub mod optim;
pub mod pipeline;
pub mod predict;
pub mod predictions;
pub mod prepare;
pub mod run;
pub mod vocabularies;
pub mod weights;

pub use batch::{Batch, TargetBatch};
pub use checkpoint::Checkpoints;
pub use clusters::{SpeechClass, SpeechClasses};
pub use error::TrainError;
pub use examples::{ActionTarget, CameraTarget, SequenceExample, TurnExample};
pub use fit::{EpochReport, Keep, Order, TrainConfig, Trained, TrainingData, evaluate, fit};
pub use folds::{Fold, FoldError};
pub use loss::{Hits, Loss, LossTerms};
pub use optim::ClippedAdam;
pub use pipeline::{Event, FoldRequest, Shape, find_runs, predict_fold, predict_runs, train_fold};
pub use predict::{
    Indices, Prediction, predict, predict_last, read_predictions, write_predictions,
};
pub use prepare::{Prepared, Preprocessing, prepare};
pub use run::{Run, RunConfig};
pub use vocabularies::{Vocabularies, VocabularySource};
pub use weights::ClassWeights;
