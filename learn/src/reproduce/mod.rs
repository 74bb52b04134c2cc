//! One-command reproduction of the paper's Table 4 (§5): simulate if the data folder is empty,
//! train every system on every requested fold, predict each fold's test interactions, judge
//! every prediction automatically and write the report (`report.md`, `report.json`) and the
//! human-evaluation subset's predictions (the workbench's first study).
//!
//! A key design decision is that the output folder is a cache that is safe to interrupt:
//! every run directory and every fold's predictions file is written under a temporary name
//! and renamed into place when complete, so a rerun skips what is finished and redoes only
//! what was cut off — a run cut off part way resumes from its last checkpoint, written at
//! least every [`CHECKPOINT_EVERY`] (`train::checkpoint`). `settings.json` records the
//! settings; a rerun with others is refused.
//!
//! Layout of `--out`: `settings.json`, `folds/fold-K/<system>/` (run directories),
//! `folds/fold-K/predictions.csv`, `human-subset-predictions.csv`, `study.json` (the human
//! subset as a judged evaluation set, for the workbench), `report.json`, `report.md`.

pub mod causes;
pub mod lock;
pub mod protocol;
pub mod report;
mod schedule;
pub mod timing;

use std::path::{Path, PathBuf};

use candle_core::Device;
use serde::{Deserialize, Serialize};

use crate::clustering::Progress;
use crate::evalset::ours;
use crate::judge::{JudgeReport, judge_report, judge_set};
use crate::nets::System;
use crate::sim::{Dataset, SimConfig, fixtures, simulate};
use crate::train::checkpoint;
use crate::train::error::RUN_FILES;
use crate::train::{
    FoldRequest, Prediction, RunConfig, TrainConfig, TrainError, train_fold, write_predictions,
};
pub use protocol::Protocol;
pub use report::Reproduction;

fn all_systems() -> Vec<System> {
    System::PAPER.to_vec()
}

/// The interactions per test database that the paper's human evaluator judged (§5.2).
pub const HUMAN_SUBSET_INTERACTIONS: usize = 3;

/// How the reproduction trains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub folds: Vec<usize>,
    /// The systems trained (all three unless asked otherwise); like the folds, they may
    /// differ between runs into one output folder, so systems can be added later.
    #[serde(default = "all_systems")]
    pub systems: Vec<System>,
    pub train: TrainConfig,
    /// Epochs of particular systems (by name) instead of `train.epochs`.
    #[serde(default)]
    pub epochs_of: std::collections::BTreeMap<String, usize>,
    /// Worker threads per batch of particular systems (by name) instead of `train.workers`.
    #[serde(default)]
    pub workers_of: std::collections::BTreeMap<String, usize>,
    /// Learning rates of particular systems (by name) instead of `train.learning_rate` (the
    /// authors train COREQA at 1e-4, `learning4.py`).
    #[serde(default)]
    pub learning_rate_of: std::collections::BTreeMap<String, f64>,
    pub hidden: usize,
    /// Interactions per database when the data folder has to be simulated.
    pub interactions_per_database: usize,
    pub simulation_seed: u64,
}

impl Settings {
    /// The paper's: all 11 folds, 300 epochs at the authors' settings, 200 interactions per
    /// database. Every system trains with one worker thread per run, since two runs train at
    /// once (`reproduce`'s `jobs`, `schedule.rs`).
    pub fn paper() -> Settings {
        Settings {
            folds: (0..11).collect(),
            systems: all_systems(),
            train: TrainConfig::default(),
            epochs_of: std::collections::BTreeMap::new(),
            // The paper's three (the retrieve extension takes COREQA's; settings.json files
            // from before it stay resumable).
            workers_of: System::PAPER.iter().map(|s| (s.name().to_owned(), 1)).collect(),
            learning_rate_of: std::collections::BTreeMap::new(),
            hidden: 100,
            interactions_per_database: crate::sim::INTERACTIONS_PER_DATABASE,
            simulation_seed: 0,
        }
    }

    /// A reproduction in about ten minutes on two cores: two folds (two test databases, six
    /// human-subset interactions), 6 epochs for every system — at 1e-3, the authors' COREQA
    /// at its own 1e-4 as in every protocol; its two runs (a minute and a half an epoch each)
    /// are most of the ten minutes, and after one epoch it had been silent on every turn
    /// (10 / 0 / 21 %) —, 100 interactions per database when simulating.
    pub fn quick() -> Settings {
        Settings {
            folds: vec![0, 1],
            train: TrainConfig { epochs: 6, ..TrainConfig::quick() },
            interactions_per_database: 100,
            ..Settings::paper()
        }
    }

    /// The training settings of `system`.
    pub fn train_config(&self, system: System) -> TrainConfig {
        // The retrieve extension takes COREQA's per-system entries unless it has its own, so
        // settings.json files from before it keep their meaning.
        let of = |map: &std::collections::BTreeMap<String, usize>| {
            map.get(system.name()).copied().or(if system == System::CoreqaRetrieve {
                map.get(System::Coreqa.name()).copied()
            } else {
                None
            })
        };
        let epochs = of(&self.epochs_of).unwrap_or(self.train.epochs);
        let workers = of(&self.workers_of).unwrap_or(self.train.workers);
        // `learning_rate_of["coreqa"]` is the protocol's COREQA rate (`--coreqa-lr`): the
        // authors' COREQA trains at it, or at its own 1e-4; the retrieve extension at it when
        // set and not overridden by name, otherwise at everyone's rate.
        let coreqa = self.learning_rate_of.get(System::Coreqa.name()).copied();
        let learning_rate = match system {
            System::Coreqa => coreqa.unwrap_or(protocol::AUTHORS_COREQA_LEARNING_RATE),
            _ => self
                .learning_rate_of
                .get(system.name())
                .copied()
                .or(if system == System::CoreqaRetrieve { coreqa } else { None })
                .unwrap_or(self.train.learning_rate),
        };
        TrainConfig { epochs, workers, learning_rate, ..self.train }
    }

    /// Switches on every departure of [`Protocol::Authors`] (see `protocol.rs`).
    pub fn with_protocol(mut self, protocol: Protocol) -> Settings {
        protocol.apply(&mut self);
        self
    }

    /// Which protocol these settings follow: a preset's name, or the departures from ours
    /// that are switched on (for reports and `settings.json` readers).
    pub fn protocol(&self) -> String {
        protocol::describe(self)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    EvalSet(#[from] crate::evalset::ours::OursError),
    #[error(transparent)]
    Judge(#[from] crate::judge::JudgeError),
    #[error(transparent)]
    Report(#[from] crate::judge::report::ReportError),
    #[error("{path}: cannot write: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error(
        "{path}: this folder was made with other settings ({found}); use another --out or remove it"
    )]
    OtherSettings { path: PathBuf, found: String },
    #[error("{path}: not a training curve: {reason}")]
    Curve { path: PathBuf, reason: String },
    #[error("no folds requested")]
    NoFolds,
    /// `--report-only` found no fold asked for whose `predictions.csv` covers every system
    /// reported (none written yet, or written for other systems).
    #[error(
        "{out}: no fold of {asked:?} has a predictions.csv with rows of every system reported \
         ({systems}); train them first, or report fewer systems (--systems) or other folds (--folds)"
    )]
    NoCompleteFolds { out: PathBuf, asked: Vec<usize>, systems: String },
    #[error(
        "{path}: another `shopkeeper reproduce` is training or predicting this fold; wait for it \
         to finish (or stop it), or use another --out"
    )]
    InUse { path: PathBuf },
    #[error("{path}: cannot lock: {source}")]
    Lock { path: PathBuf, source: std::io::Error },
    #[error("a training thread panicked")]
    Panicked,
}

/// What the reproduction reports as it goes.
pub enum Event<'a> {
    Simulating {
        done: usize,
        total: usize,
    },
    /// Training `system` on `fold` (`index` of `of` runs); `train` is the trainer's event.
    Training {
        system: System,
        fold: usize,
        index: usize,
        of: usize,
        train: crate::train::Event<'a>,
    },
    /// A run or a fold's predictions were already complete.
    Skipped {
        fold: usize,
        what: String,
    },
    Predicting {
        fold: usize,
    },
    Judging,
}

fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReproduceError + '_ {
    move |source| ReproduceError::Write { path: path.to_owned(), source }
}

/// Writes `text` to `path` atomically (temporary sibling, then rename).
pub fn write_atomic(path: &Path, text: &str) -> Result<(), ReproduceError> {
    let partial = partial_name(path);
    std::fs::write(&partial, text).map_err(write_err(&partial))?;
    std::fs::rename(&partial, path).map_err(write_err(path))
}

/// `.NAME.partial` beside `path`.
/// Writes `predictions` to `path` atomically (temporary sibling, then rename).
fn write_predictions_atomic(path: &Path, predictions: &[Prediction]) -> Result<(), ReproduceError> {
    let partial = partial_name(path);
    write_predictions(&partial, predictions)?;
    std::fs::rename(&partial, path).map_err(write_err(path))
}

fn partial_name(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.partial"))
}

/// Whether `rows` hold predictions of every one of `systems` (a fold's results are complete
/// for them).
fn covers(rows: &[Prediction], systems: &[System]) -> bool {
    systems.iter().all(|s| rows.iter().any(|p| p.system == *s))
}

/// Whether `dir` is a complete run directory of `system` on `fold`.
fn run_complete(dir: &Path, system: System, fold: usize) -> bool {
    if !RUN_FILES.iter().all(|f| dir.join(f).is_file()) {
        return false;
    }
    let Ok(text) = std::fs::read_to_string(dir.join(RUN_FILES[0])) else { return false };
    serde_json::from_str::<RunConfig>(&text)
        .is_ok_and(|c| c.system == system && c.fold.index == fold)
}

/// The data folder's dataset, simulated with the project's databases and utterances first when
/// it has no interactions.
pub fn dataset(
    data: &Path,
    settings: &Settings,
    observe: &mut impl FnMut(Event<'_>),
) -> Result<Dataset, ReproduceError> {
    if !data.join(crate::sim::dataset::INTERACTIONS_FILE).is_file() {
        let databases = fixtures::databases()?;
        let bank = fixtures::utterances()?;
        let config = SimConfig {
            seed: settings.simulation_seed,
            interactions_per_database: settings.interactions_per_database,
            ..SimConfig::default()
        };
        let interactions = simulate(&databases, &bank, &config, |done, total| {
            observe(Event::Simulating { done, total })
        })?;
        let dataset = Dataset::new(
            databases,
            interactions,
            config,
            &format!("{} (built in)", fixtures::DATABASES_DIR),
            &format!("{} (built in)", fixtures::UTTERANCES_DIR),
        );
        dataset.write(data)?;
    }
    Ok(Dataset::load(data)?)
}

/// Checks `settings` against the folder's `settings.json`, locks the requested folds'
/// folders for this process (`lock.rs`) and writes the settings, under the folder's lock:
/// a refused run leaves the folder as it was but for empty lock files.
fn claim(out: &Path, settings: &Settings) -> Result<lock::FoldLocks, ReproduceError> {
    std::fs::create_dir_all(out).map_err(write_err(out))?;
    lock::folder(out, || {
        let folder = folder_settings(out, settings)?;
        let locks = lock::folds(out, &settings.folds)?;
        let json = serde_json::to_string_pretty(&folder).expect("settings serialise");
        write_atomic(&out.join("settings.json"), &(json + "\n"))?;
        Ok(locks)
    })
}

/// The folder's settings with this run's folds and systems added, or the refusal of settings
/// that differ from the folder's in anything but those.
fn folder_settings(out: &Path, settings: &Settings) -> Result<Settings, ReproduceError> {
    let path = out.join("settings.json");
    // The folds requested may differ between runs; everything else must not.
    let key = |s: &Settings| Settings { folds: Vec::new(), systems: Vec::new(), ..s.clone() };
    let mut folder = settings.clone();
    if path.is_file() {
        let text = std::fs::read_to_string(&path)
            .map_err(|source| ReproduceError::Read { path: path.clone(), source })?;
        let found: Option<Settings> = serde_json::from_str(&text).ok();
        if found.as_ref().map(key) != Some(key(settings)) {
            return Err(ReproduceError::OtherSettings {
                path,
                found: text.trim().replace('\n', " "),
            });
        }
        // The folder's settings name every fold and system it holds, this run's and earlier.
        if let Some(found) = found {
            folder.folds.extend(found.folds);
            folder.folds.sort_unstable();
            folder.folds.dedup();
            folder.systems = System::ALL
                .into_iter()
                .filter(|s| folder.systems.contains(s) || found.systems.contains(s))
                .collect();
        }
    }
    Ok(folder)
}

/// What every fold of one reproduction shares.
struct Job<'a> {
    data: &'a Path,
    dataset: &'a Dataset,
    out: &'a Path,
    settings: &'a Settings,
    device: &'a Device,
    clustering: &'a dyn Progress,
    jobs: usize,
}

/// How often a run of `reproduce` writes a checkpoint (a COREQA epoch of the authors' network
/// takes ≈ 5 min here; the proposed network's 2 s epochs write one every ~300 epochs).
pub const CHECKPOINT_EVERY: std::time::Duration = std::time::Duration::from_secs(10 * 60);

/// Trains `system` (run `index` of the fold's) into `dir/<system>`: under a hidden name,
/// never mistaken for a run, renamed when complete; resumed from the checkpoint a stopped
/// run left there.
fn train_run(
    job: &Job<'_>,
    dir: &Path,
    fold: usize,
    index: usize,
    system: System,
    observe: &mut impl FnMut(Event<'_>),
) -> Result<(), ReproduceError> {
    let run = dir.join(system.name());
    let partial = dir.join(format!(".{}.partial", system.name()));
    // A run stopped part way resumes from its last checkpoint; anything else there is stale.
    if !checkpoint::exists(&partial) {
        let _ = std::fs::remove_dir_all(&partial);
    }
    std::fs::create_dir_all(&partial).map_err(write_err(&partial))?;
    let request = FoldRequest {
        dataset: job.dataset,
        data_dir: Some(job.data),
        system,
        fold,
        config: job.settings.train_config(system),
        hidden: job.settings.hidden,
        out: &partial,
        checkpoint_every: Some(CHECKPOINT_EVERY),
    };
    train_fold(&request, job.device, job.clustering, |train| {
        observe(Event::Training { system, fold, index, of: job.settings.systems.len(), train })
    })?;
    let _ = std::fs::remove_dir_all(&run);
    std::fs::rename(&partial, &run).map_err(write_err(&run))?;
    Ok(())
}

/// Runs the whole reproduction; see the module documentation.
/// `jobs`: how many runs may train at once (results do not depend on it; see `schedule.rs`
/// and [`Settings::paper`] for the threads each run uses).
pub fn reproduce(
    data: &Path,
    out: &Path,
    settings: &Settings,
    device: &Device,
    clustering: &dyn Progress,
    jobs: usize,
    mut observe: impl FnMut(Event<'_>) + Send,
) -> Result<Reproduction, ReproduceError> {
    if settings.folds.is_empty() {
        return Err(ReproduceError::NoFolds);
    }
    // A fold named twice is one fold (scheduled twice, its runs would train side by side).
    let mut folds = settings.folds.clone();
    folds.sort_unstable();
    folds.dedup();
    let settings = &Settings { folds, ..settings.clone() };
    let dataset = dataset(data, settings, &mut observe)?;
    for &k in &settings.folds {
        crate::train::Fold::new(k, dataset.databases.len()).map_err(TrainError::from)?;
    }
    // Held until the reproduction returns.
    let _folds = claim(out, settings)?;
    let job = Job { data, dataset: &dataset, out, settings, device, clustering, jobs };
    let files = schedule::train_and_predict(&job, &settings.folds, &mut observe)?;
    observe(Event::Judging);
    lock::folder(out, || write_report(data, out, settings, &dataset, &files, &[]))
}

/// What `reproduce --report-only` reports on, and where it writes.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReportRequest<'a> {
    /// The folds asked for (default: the folds of the folder's `settings.json`).
    pub folds: Option<&'a [usize]>,
    /// The systems reported (default: every system of the folder).
    pub systems: Option<&'a [System]>,
    /// The folder the report files go to (default: the output folder itself), so one folder
    /// of fold results can hold several reports (e.g. a system trained on fewer folds).
    pub to: Option<&'a Path>,
}

/// `reproduce --report-only`: report.md / report.json (and the human subset's files) rebuilt
/// from whatever folds of `out` have their `predictions.csv` — nothing is trained or predicted.
/// The settings are the folder's own (`settings.json`); the report covers the request's
/// systems on the folds whose predictions cover all of them; the folds asked for but not
/// complete for them are returned and named in the report. Fold results need no model
/// weights, so a folder of committed results (`results/…`) is enough.
pub fn report_only(
    data: &Path,
    out: &Path,
    request: ReportRequest<'_>,
    mut observe: impl FnMut(Event<'_>),
) -> Result<(Reproduction, Vec<usize>), ReproduceError> {
    let ReportRequest { folds, systems, to } = request;
    let path = out.join("settings.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|source| ReproduceError::Read { path: path.clone(), source })?;
    let mut settings: Settings = serde_json::from_str(&text)
        .map_err(|e| ReproduceError::OtherSettings { path: path.clone(), found: e.to_string() })?;
    if let Some(systems) = systems {
        settings.systems = systems.to_vec();
    }
    // The folds the folder was run for, unless others are asked for.
    let asked: Vec<usize> = folds.map_or_else(|| settings.folds.clone(), <[usize]>::to_vec);
    if asked.is_empty() {
        return Err(ReproduceError::NoFolds);
    }
    let (mut files, mut complete, mut missing) = (Vec::new(), Vec::new(), Vec::new());
    for &k in &asked {
        let file = out.join("folds").join(format!("fold-{k}")).join("predictions.csv");
        if !file.is_file() {
            missing.push(k);
            continue;
        }
        let rows = crate::train::read_predictions(&file)?;
        if covers(&rows, &settings.systems) {
            complete.push(k);
            files.push((file, rows));
        } else {
            missing.push(k);
        }
    }
    if complete.is_empty() {
        let systems = settings.systems.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        return Err(ReproduceError::NoCompleteFolds {
            out: out.to_owned(),
            asked,
            systems: systems.join(", "),
        });
    }
    let dataset = dataset(data, &settings, &mut observe)?;
    settings.folds = complete;
    let to = to.unwrap_or(out);
    std::fs::create_dir_all(to).map_err(write_err(to))?;
    observe(Event::Judging);
    let reproduction =
        lock::folder(to, || write_report(data, to, &settings, &dataset, &files, &missing))?;
    Ok((reproduction, missing))
}

/// Judges the folds' predictions and writes the report and the human subset's files.
fn write_report(
    data: &Path,
    out: &Path,
    settings: &Settings,
    dataset: &Dataset,
    files: &[(PathBuf, Vec<Prediction>)],
    missing: &[usize],
) -> Result<Reproduction, ReproduceError> {
    // The systems reported are the settings' (a fold may hold predictions of others).
    let files: Vec<(PathBuf, Vec<Prediction>)> = files
        .iter()
        .map(|(path, rows)| {
            let rows = rows.iter().filter(|p| settings.systems.contains(&p.system));
            (path.clone(), rows.cloned().collect())
        })
        .collect();
    let files = files.as_slice();
    let mut set = ours::build(dataset, files)?;
    judge_set(&mut set)?;
    let human = ours::first_interactions(&set, HUMAN_SUBSET_INTERACTIONS);
    let kept: std::collections::HashSet<(String, u32)> =
        human.items.iter().map(|i| (i.interaction_id.clone(), i.turn)).collect();
    let subset_predictions: Vec<Prediction> = files
        .iter()
        .flat_map(|(_, p)| p)
        .filter(|p| kept.contains(&(p.interaction_id.to_string(), p.turn as u32 + 1)))
        .cloned()
        .collect();
    let human_csv = out.join("human-subset-predictions.csv");
    write_predictions_atomic(&human_csv, &subset_predictions)?;
    // The same items as a self-contained, judged evaluation set: what the workbench's upload
    // form and `shopkeeper import --format json` read.
    let study = serde_json::to_string(&human).expect("evaluation set serialises");
    write_atomic(&out.join("study.json"), &(study + "\n"))?;
    let per_fold = settings
        .folds
        .iter()
        .map(|&k| {
            let items = set.items.iter().filter(|i| i.fold == Some(k as u32)).cloned().collect();
            let slice = crate::evalset::EvalSet { items, databases: set.databases.clone() };
            judge_report(&slice).map(|r| (k, r))
        })
        .collect::<Result<Vec<(usize, JudgeReport)>, _>>()?;
    let mut reproduction = Reproduction::new(data, settings, &set, &human, &per_fold, files)?;
    reproduction.missing_folds = missing.to_vec();
    let dirs: Vec<(usize, PathBuf)> = settings
        .folds
        .iter()
        .zip(files)
        .filter_map(|(&k, (path, _))| Some((k, path.parent()?.to_owned())))
        .collect();
    reproduction.training = timing::read(&dirs, &settings.systems)?;
    let json = serde_json::to_string_pretty(&reproduction).expect("report serialises");
    write_atomic(&out.join("report.json"), &(json + "\n"))?;
    write_atomic(&out.join("report.md"), &reproduction.markdown())?;
    Ok(reproduction)
}

#[cfg(test)]
mod tests;
