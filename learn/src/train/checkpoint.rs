//! Checkpoints of a training run at epoch boundaries, so that a run longer than a sitting
//! resumes where it was stopped instead of from epoch 1 (the authors' COREQA trains ≈ 25 h a
//! fold on two cores; issue 18 asks for runs resumable across machines and days). A checkpoint
//! holds everything the next epoch depends on — the weights, Adam's moments and step count,
//! the interaction order (shuffled in place every epoch), the best epoch so far with its
//! weights when the lowest validation loss is kept, and the curve — so a resumed run computes
//! exactly what the uninterrupted one would (a test compares the two bit for bit). The epoch's
//! batch order needs no state: its generator is keyed by the seed and the epoch.
//!
//! Files, in the run directory: `checkpoint.json` (what the checkpoint is of, and the name of
//! its tensors file) and `checkpoint-E.safetensors` (`weight/…`, `adam.m/…`, `adam.v/…` and
//! `best/…` per variable). The tensors are written under a temporary name and renamed, then
//! the JSON is, so a process killed while writing leaves the previous checkpoint whole. The
//! JSON's numbers read back exactly (serde_json's `float_roundtrip`: the losses and the best
//! score decide which epoch is kept). A checkpoint of another run (other settings, data or
//! network shape) is refused by name, never silently continued; the run's own files replace
//! the checkpoint when it completes.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::error::TrainError;
use super::fit::{EpochReport, TrainConfig};
use super::optim::ClippedAdam;
use super::run::read_json;
use crate::nets::{NetConfig, SeededInit, System};

/// The manifest's name in the run directory.
pub const MANIFEST: &str = "checkpoint.json";
const FORMAT: &str = "shopkeeper-checkpoint-1";

/// Where a run keeps its checkpoints, and how often it writes one.
#[derive(Clone, Copy, Debug)]
pub struct Checkpoints<'a> {
    pub dir: &'a Path,
    /// The least time between two checkpoints (`Duration::ZERO`: after every epoch).
    pub every: Duration,
}

/// What a checkpoint must match to be resumed: the system, the settings (the number of epochs
/// aside: a run may be given more), the network's shape and the size of its data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Identity {
    pub system: System,
    pub train: serde_json::Value,
    pub net: serde_json::Value,
    /// Training examples, their counted turns, validation batches.
    pub examples: [usize; 3],
}

impl Identity {
    pub fn of(
        system: System,
        net: &NetConfig,
        config: &TrainConfig,
        examples: [usize; 3],
    ) -> Identity {
        let train = TrainConfig { epochs: 0, ..*config };
        Identity {
            system,
            train: serde_json::to_value(train).expect("settings serialise"),
            net: serde_json::to_value(net).expect("the network shape serialises"),
            examples,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Manifest {
    format: String,
    identity: Identity,
    /// The last epoch trained (1-based).
    epoch: usize,
    adam_steps: i32,
    order: Vec<usize>,
    /// The lowest validation loss so far and its epoch.
    best: Option<(f64, usize)>,
    curve: Vec<EpochReport>,
    /// The tensors file, beside the manifest.
    tensors: String,
}

/// The lowest validation loss so far, its epoch and (when the run keeps that epoch) its
/// weights by variable name.
pub type Best = Option<(f64, usize, HashMap<String, Tensor>)>;

/// The state a run resumes from.
pub struct Resumed {
    pub epoch: usize,
    pub order: Vec<usize>,
    pub best: Best,
    pub curve: Vec<EpochReport>,
}

/// The state of a run after an epoch, as [`save`] writes it.
pub struct State<'a> {
    pub epoch: usize,
    pub init: &'a SeededInit,
    pub optimizer: &'a ClippedAdam,
    pub order: &'a [usize],
    pub best: &'a Best,
    pub curve: &'a [EpochReport],
}

fn write_err(path: &Path) -> impl Fn(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Write { path: path.to_owned(), source }
}

fn incompatible(path: &Path, message: impl Into<String>) -> TrainError {
    TrainError::Incompatible { path: path.to_owned(), message: message.into() }
}

/// Every variable of `init` by name (sorted, so files list them in one order).
fn named(init: &SeededInit) -> Vec<(String, candle_core::Var)> {
    let data = init.varmap().data().lock().expect("the var map lock is never poisoned");
    let mut vars: Vec<(String, candle_core::Var)> =
        data.iter().map(|(name, var)| (name.clone(), var.clone())).collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    vars
}

/// Writes `state` as the checkpoint of `dir`, replacing the previous one.
pub fn save(dir: &Path, identity: &Identity, state: &State<'_>) -> Result<(), TrainError> {
    std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    let moments = state.optimizer.moments()?;
    let mut tensors: HashMap<String, Tensor> = HashMap::new();
    for (name, var) in named(state.init) {
        let (m, v) = moments
            .get(&var.as_tensor().id())
            .ok_or_else(|| incompatible(dir, format!("variable {name} is not optimised")))?;
        let shape = var.shape().clone();
        tensors.insert(format!("adam.m/{name}"), Tensor::from_slice(m, &shape, var.device())?);
        tensors.insert(format!("adam.v/{name}"), Tensor::from_slice(v, &shape, var.device())?);
        tensors.insert(format!("weight/{name}"), var.as_tensor().clone());
    }
    if let Some((_, _, weights)) = state.best {
        for (name, t) in weights {
            tensors.insert(format!("best/{name}"), t.clone());
        }
    }
    let file = format!("checkpoint-{}.safetensors", state.epoch);
    let temporary = dir.join(format!(".{file}.partial"));
    candle_core::safetensors::save(&tensors, &temporary)?;
    std::fs::rename(&temporary, dir.join(&file)).map_err(write_err(&dir.join(&file)))?;
    let manifest = Manifest {
        format: FORMAT.to_owned(),
        identity: identity.clone(),
        epoch: state.epoch,
        adam_steps: state.optimizer.steps(),
        order: state.order.to_vec(),
        best: state.best.as_ref().map(|(score, epoch, _)| (*score, *epoch)),
        curve: state.curve.to_vec(),
        tensors: file.clone(),
    };
    let json = serde_json::to_string(&manifest).expect("a checkpoint serialises") + "\n";
    let path = dir.join(MANIFEST);
    let temporary = dir.join(format!(".{MANIFEST}.partial"));
    std::fs::write(&temporary, json).map_err(write_err(&temporary))?;
    std::fs::rename(&temporary, &path).map_err(write_err(&path))?;
    // Earlier tensors files are no longer named by the manifest.
    for old in tensor_files(dir)? {
        if old.file_name().is_some_and(|n| n != file.as_str()) {
            std::fs::remove_file(&old).map_err(write_err(&old))?;
        }
    }
    Ok(())
}

/// The checkpoint tensors files of `dir`.
fn tensor_files(dir: &Path) -> Result<Vec<PathBuf>, TrainError> {
    let entries =
        std::fs::read_dir(dir).map_err(|source| TrainError::Read { path: dir.into(), source })?;
    Ok(entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n.starts_with("checkpoint-") && n.ends_with(".safetensors")
                    || n.starts_with(".checkpoint") && n.ends_with(".partial")
            })
        })
        .collect())
}

/// Whether `dir` holds a checkpoint to resume.
pub fn exists(dir: &Path) -> bool {
    dir.join(MANIFEST).is_file()
}

/// Removes the checkpoint of `dir` (once its run is complete).
pub fn remove(dir: &Path) -> Result<(), TrainError> {
    if !dir.is_dir() {
        return Ok(());
    }
    let manifest = dir.join(MANIFEST);
    if manifest.is_file() {
        std::fs::remove_file(&manifest).map_err(write_err(&manifest))?;
    }
    for file in tensor_files(dir)? {
        std::fs::remove_file(&file).map_err(write_err(&file))?;
    }
    Ok(())
}

/// Loads the checkpoint of `dir` into `init`'s variables and `optimizer`, if there is one; a
/// checkpoint of another run, of `epochs` or more epochs, or with missing or misshapen tensors
/// is refused.
pub fn load(
    dir: &Path,
    identity: &Identity,
    epochs: usize,
    init: &SeededInit,
    optimizer: &mut ClippedAdam,
    device: &Device,
) -> Result<Option<Resumed>, TrainError> {
    let path = dir.join(MANIFEST);
    if !path.is_file() {
        return Ok(None);
    }
    let manifest: Manifest = read_json(&path)?;
    let start_over = "remove the checkpoint (or the run directory) to train from the start";
    if manifest.format != FORMAT {
        return Err(incompatible(&path, format!("format {:?}, not {FORMAT}", manifest.format)));
    }
    if manifest.identity != *identity {
        return Err(incompatible(
            &path,
            format!(
                "the checkpoint is of another run ({}); {start_over}",
                differences(&manifest.identity, identity)
            ),
        ));
    }
    if manifest.order.len() != identity.examples[0] {
        return Err(incompatible(
            &path,
            format!(
                "the checkpoint orders {} interactions, the run has {}; {start_over}",
                manifest.order.len(),
                identity.examples[0]
            ),
        ));
    }
    if manifest.epoch >= epochs || manifest.curve.len() != manifest.epoch {
        return Err(incompatible(
            &path,
            format!(
                "the checkpoint is at epoch {} ({} in its curve), the run has {epochs} epochs; {start_over}",
                manifest.epoch,
                manifest.curve.len()
            ),
        ));
    }
    let tensors_path = dir.join(&manifest.tensors);
    if manifest.tensors.contains(['/', '\\']) || !tensors_path.is_file() {
        return Err(incompatible(
            &path,
            format!("its tensors file {:?} is missing", manifest.tensors),
        ));
    }
    let tensors = candle_core::safetensors::load(&tensors_path, device)
        .map_err(|e| incompatible(&tensors_path, format!("cannot read the tensors: {e}")))?;
    let vars = named(init);
    let get = |key: String, shape: &candle_core::Shape| -> Result<Tensor, TrainError> {
        match tensors.get(&key) {
            Some(t) if t.shape() == shape => Ok(t.clone()),
            Some(t) => Err(incompatible(
                &tensors_path,
                format!("{key} is {:?}, the network's {:?}", t.dims(), shape.dims()),
            )),
            None => Err(incompatible(&tensors_path, format!("{key} is missing"))),
        }
    };
    let mut moments = HashMap::new();
    for (name, var) in &vars {
        let shape = var.shape().clone();
        let flat = |t: Tensor| t.flatten_all().and_then(|t| t.to_vec1::<f32>());
        let m = flat(get(format!("adam.m/{name}"), &shape)?)?;
        let v = flat(get(format!("adam.v/{name}"), &shape)?)?;
        moments.insert(var.as_tensor().id(), (m, v));
        var.set(&get(format!("weight/{name}"), &shape)?)?;
    }
    optimizer.restore(manifest.adam_steps, moments)?;
    let best = match manifest.best {
        None => None,
        Some((score, epoch)) => {
            let mut weights = HashMap::new();
            for (name, var) in &vars {
                if tensors.contains_key(&format!("best/{name}")) {
                    weights.insert(name.clone(), get(format!("best/{name}"), var.shape())?);
                }
            }
            if !weights.is_empty() && weights.len() != vars.len() {
                return Err(incompatible(&tensors_path, "some best/… weights are missing"));
            }
            Some((score, epoch, weights))
        }
    };
    Ok(Some(Resumed { epoch: manifest.epoch, order: manifest.order, best, curve: manifest.curve }))
}

/// What differs between two identities, in a few words.
fn differences(found: &Identity, now: &Identity) -> String {
    let mut out = Vec::new();
    if found.system != now.system {
        out.push(format!("system {} against {}", found.system, now.system));
    }
    if found.train != now.train {
        out.push(format!("settings {} against {}", found.train, now.train));
    }
    if found.net != now.net {
        out.push("another network shape".to_owned());
    }
    if found.examples != now.examples {
        out.push(format!(
            "{:?} training examples, turns and validation batches against {:?}",
            found.examples, now.examples
        ));
    }
    out.join("; ")
}

#[cfg(test)]
pub(crate) mod tests {
    use std::time::Duration;

    use candle_core::Device;

    use super::*;
    use crate::train::fit::{Keep, Order};
    use crate::train::pipeline::tests::{scratch, tiny};
    use crate::train::{Event, FoldRequest, train_fold};

    /// Trains fold 0 of `dataset` into `out`, checkpointing after every epoch; `after(epoch)`
    /// runs once each epoch is checkpointed. The epochs reported.
    fn train(
        dataset: &crate::sim::Dataset,
        system: System,
        config: TrainConfig,
        out: &Path,
        mut after: impl FnMut(usize),
    ) -> Result<Vec<EpochReport>, TrainError> {
        let request = FoldRequest {
            dataset,
            data_dir: None,
            system,
            fold: 0,
            config,
            hidden: 16,
            out,
            checkpoint_every: Some(Duration::ZERO),
        };
        let mut curve = Vec::new();
        train_fold(&request, &Device::Cpu, &(), |e| {
            if let Event::Epoch(r) = e {
                curve.push(r.clone());
                after(r.epoch);
            }
        })?;
        Ok(curve)
    }

    /// Every weight of the run in `dir`, by name.
    fn weights(dir: &Path) -> Vec<(String, Vec<f32>)> {
        let path = dir.join("model.safetensors");
        let mut out: Vec<(String, Vec<f32>)> = candle_core::safetensors::load(path, &Device::Cpu)
            .unwrap()
            .into_iter()
            .map(|(name, t)| (name, t.flatten_all().unwrap().to_vec1::<f32>().unwrap()))
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// `curve.csv` without its seconds column.
    fn curve_file(dir: &Path) -> Vec<String> {
        let text = std::fs::read_to_string(dir.join("curve.csv")).unwrap();
        text.lines()
            .map(|l| {
                let mut cells: Vec<&str> = l.split(',').collect();
                cells.remove(1);
                cells.join(",")
            })
            .collect()
    }

    /// Copies the files of `from` into `to`, as a stopped run's folder is carried elsewhere.
    pub(crate) fn copy_dir(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for entry in std::fs::read_dir(from).unwrap() {
            let path = entry.unwrap().path();
            std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
        }
    }

    /// A run stopped after epoch 2 of 4 (its folder copied then, as a killed process leaves
    /// it) and run again gives the run never stopped: the same weights bit for bit, the same
    /// curve (seconds aside), the restored epochs shown first, and no checkpoint left behind.
    #[test]
    fn a_resumed_run_is_the_run_never_stopped() {
        let dataset = tiny(6);
        let check = |system: System, config: TrainConfig| {
            let (_a, whole) = scratch("whole");
            let (_b, stopped) = scratch("stopped");
            let curve = train(&dataset, system, config, &whole, |epoch| {
                if epoch == 2 {
                    copy_dir(&whole, &stopped);
                }
            })
            .unwrap();
            assert!(!exists(&whole), "{system}: a complete run leaves no checkpoint");
            assert!(tensor_files(&whole).unwrap().is_empty(), "{system}");
            assert!(exists(&stopped) && !stopped.join("model.safetensors").exists(), "{system}");
            let mut shown = Vec::new();
            let resumed = train(&dataset, system, config, &stopped, |e| shown.push(e)).unwrap();
            assert_eq!(shown, [1, 2, 3, 4], "{system}");
            // Epochs 1 and 2 were restored, not trained again: even their times are the first
            // run's.
            let seconds = |c: &[EpochReport]| c[..2].iter().map(|r| r.seconds).collect::<Vec<_>>();
            assert_eq!(seconds(&resumed), seconds(&curve), "{system}");
            let timeless =
                |c: Vec<EpochReport>| c.into_iter().map(|r| EpochReport { seconds: 0.0, ..r });
            assert!(timeless(resumed).eq(timeless(curve)), "{system}");
            assert_eq!(weights(&stopped), weights(&whole), "{system}");
            assert_eq!(curve_file(&stopped), curve_file(&whole), "{system}");
            assert!(!exists(&stopped), "{system}");
        };
        let base = TrainConfig { epochs: 4, learning_rate: 3e-3, ..TrainConfig::default() };
        // Shuffled batches over two workers, the lowest validation loss kept (its weights
        // are in the checkpoint too).
        check(System::Proposed, base);
        check(System::Baseline, TrainConfig { keep: Keep::Last, order: Order::Fixed, ..base });
        check(System::Coreqa, TrainConfig { batch_size: 4, ..base });
    }

    /// A checkpoint is resumed only by the run it is of: other settings, or a damaged tensors
    /// file, are refused with the file named and nothing trained.
    #[test]
    fn a_checkpoint_of_another_run_is_refused() {
        let dataset = tiny(6);
        let (_a, dir) = scratch("first");
        let (_b, stopped) = scratch("stopped");
        let config = TrainConfig { epochs: 3, learning_rate: 3e-3, ..TrainConfig::default() };
        train(&dataset, System::Proposed, config, &dir, |epoch| {
            if epoch == 1 {
                copy_dir(&dir, &stopped);
            }
        })
        .unwrap();
        let other = TrainConfig { learning_rate: 1e-2, ..config };
        let err = train(&dataset, System::Proposed, other, &stopped, |_| panic!("trained"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("checkpoint.json")
                && err.contains("another run")
                && err.contains("learning_rate"),
            "{err}"
        );
        let err = train(&dataset, System::Baseline, config, &stopped, |_| panic!("trained"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("system proposed against baseline"), "{err}");
        let fewer = TrainConfig { epochs: 1, ..config };
        let err = train(&dataset, System::Proposed, fewer, &stopped, |_| panic!("trained"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("at epoch 1") && err.contains("1 epochs"), "{err}");
        std::fs::write(stopped.join("checkpoint-1.safetensors"), b"not tensors").unwrap();
        let err = train(&dataset, System::Proposed, config, &stopped, |_| panic!("trained"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("checkpoint-1.safetensors"), "{err}");
    }
}
