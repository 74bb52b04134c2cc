//! Which run trains when: every pending run of every requested fold goes into one queue, in
//! fold order and, within a fold, COREQA's first (it takes ten times the others'); `jobs`
//! threads each take the next run when they finish one, so two COREQA runs of consecutive
//! folds train side by side while the short proposed and baseline runs fill the gaps. A fold
//! is predicted by whichever thread finishes its last run. Each run has its own worker
//! threads per batch (`Settings::workers_of`: one, in the paper's settings), so which runs
//! share the machine never changes a result; two one-worker runs get more done on two cores
//! than one run with two workers (measured: 1.4× for proposed and baseline, 1.3× for COREQA,
//! whose two workers' batch shards each repeat the batch's per-database work).

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use super::{
    Event, Job, ReproduceError, covers, run_complete, train_run, write_err,
    write_predictions_atomic,
};
use crate::nets::System;
use crate::train::{Prediction, predict_runs, read_predictions};

/// One pending run: `system` (run `index` of the fold's) on the fold at `slot` of the request.
struct Run {
    slot: usize,
    index: usize,
    system: System,
}

/// What the threads share.
struct Shared<'o, O> {
    queue: Mutex<VecDeque<Run>>,
    /// Runs still to finish, per fold slot.
    remaining: Mutex<Vec<usize>>,
    predictions: Mutex<Vec<Option<Vec<Prediction>>>>,
    /// Set by the first failure: the other threads take no further run.
    failed: AtomicBool,
    observe: Mutex<&'o mut O>,
}

/// Trains every pending run of `folds` and predicts each fold's test interactions (what is
/// complete is skipped, see the module); returns each fold's prediction file and predictions,
/// in the order of `folds`.
pub(super) fn train_and_predict<O: FnMut(Event<'_>) + Send>(
    job: &Job<'_>,
    folds: &[usize],
    observe: &mut O,
) -> Result<Vec<(PathBuf, Vec<Prediction>)>, ReproduceError> {
    let dir = |fold: usize| job.out.join("folds").join(format!("fold-{fold}"));
    let mut queue = VecDeque::new();
    let mut remaining = vec![0; folds.len()];
    let mut predictions = vec![None; folds.len()];
    for (slot, &fold) in folds.iter().enumerate() {
        let dir = dir(fold);
        let file = dir.join("predictions.csv");
        let done = |s: System| run_complete(&dir.join(s.name()), s, fold);
        let systems = &job.settings.systems;
        // Committed fold results hold predictions but no model weights: a fold whose
        // predictions cover every requested system is complete all the same.
        if file.is_file() {
            let found = read_predictions(&file)?;
            if covers(&found, systems) {
                let what = if systems.iter().all(|&s| done(s)) {
                    "runs and predictions"
                } else {
                    "predictions (fold results)"
                };
                observe(Event::Skipped { fold, what: what.to_owned() });
                predictions[slot] = Some(found);
                continue;
            }
        }
        std::fs::create_dir_all(&dir).map_err(write_err(&dir))?;
        let mut pending: Vec<Run> = Vec::new();
        for (index, &system) in systems.iter().enumerate() {
            if done(system) {
                observe(Event::Skipped { fold, what: format!("{system} run") });
            } else {
                pending.push(Run { slot, index, system });
            }
        }
        pending.sort_by_key(|run| !run.system.generates());
        remaining[slot] = pending.len();
        queue.extend(pending);
    }
    // Folds whose runs are all complete are predicted now.
    for (slot, &fold) in folds.iter().enumerate() {
        if predictions[slot].is_none() && remaining[slot] == 0 {
            predictions[slot] = Some(predict(job, &dir(fold), fold, observe)?);
        }
    }
    let threads = job.jobs.clamp(1, queue.len().max(1));
    let shared = Shared {
        queue: Mutex::new(queue),
        remaining: Mutex::new(remaining),
        predictions: Mutex::new(predictions),
        failed: AtomicBool::new(false),
        observe: Mutex::new(observe),
    };
    let results: Vec<Result<(), ReproduceError>> = std::thread::scope(|scope| {
        let handles: Vec<_> =
            (0..threads).map(|_| scope.spawn(|| take_runs(job, folds, &shared, &dir))).collect();
        handles.into_iter().map(|h| h.join().unwrap_or(Err(ReproduceError::Panicked))).collect()
    });
    results.into_iter().collect::<Result<(), _>>()?;
    let predictions = shared.predictions.into_inner().unwrap_or_else(|e| e.into_inner());
    Ok(folds
        .iter()
        .zip(predictions)
        .map(|(&fold, p)| (dir(fold).join("predictions.csv"), p.unwrap_or_default()))
        .collect())
}

/// One thread's loop: the next run until the queue is empty or a run failed.
fn take_runs<O: FnMut(Event<'_>) + Send>(
    job: &Job<'_>,
    folds: &[usize],
    shared: &Shared<'_, O>,
    dir: &impl Fn(usize) -> PathBuf,
) -> Result<(), ReproduceError> {
    let lock = |observe: &Mutex<&mut O>, event: Event<'_>| {
        let mut observe = observe.lock().unwrap_or_else(|e| e.into_inner());
        (**observe)(event)
    };
    loop {
        if shared.failed.load(Ordering::Relaxed) {
            return Ok(());
        }
        let Some(run) = shared.queue.lock().unwrap_or_else(|e| e.into_inner()).pop_front() else {
            return Ok(());
        };
        let fold = folds[run.slot];
        let trained = train_run(job, &dir(fold), fold, run.index, run.system, &mut |event| {
            lock(&shared.observe, event)
        });
        if let Err(e) = trained {
            shared.failed.store(true, Ordering::Relaxed);
            return Err(e);
        }
        let last = {
            let mut remaining = shared.remaining.lock().unwrap_or_else(|e| e.into_inner());
            remaining[run.slot] -= 1;
            remaining[run.slot] == 0
        };
        if last {
            let predicted =
                predict(job, &dir(fold), fold, &mut |event| lock(&shared.observe, event));
            let predicted =
                predicted.inspect_err(|_| shared.failed.store(true, Ordering::Relaxed))?;
            shared.predictions.lock().unwrap_or_else(|e| e.into_inner())[run.slot] =
                Some(predicted);
        }
    }
}

/// Predicts `fold`'s test interactions into `dir/predictions.csv` with every run of the fold
/// that holds its weights. The rows of a system whose run holds none — committed fold results
/// keep `config.json` and `curve.csv` only — are kept from the predictions already there, so a
/// system can be added to a folder of committed results. Rows are grouped by run directory
/// name, as `predict_fold` orders them, so a merged file is the file a fresh fold would give.
fn predict(
    job: &Job<'_>,
    dir: &Path,
    fold: usize,
    observe: &mut impl FnMut(Event<'_>),
) -> Result<Vec<Prediction>, ReproduceError> {
    observe(Event::Predicting { fold });
    let file = dir.join("predictions.csv");
    let runs: Vec<(System, PathBuf)> = System::ALL
        .iter()
        .map(|&s| (s, dir.join(s.name())))
        .filter(|(s, run)| run_complete(run, *s, fold))
        .collect();
    let kept: Vec<Prediction> = if file.is_file() {
        let predicted = |p: &Prediction| runs.iter().any(|(s, _)| *s == p.system);
        read_predictions(&file)?.into_iter().filter(|p| !predicted(p)).collect()
    } else {
        Vec::new()
    };
    let paths: Vec<PathBuf> = runs.into_iter().map(|(_, run)| run).collect();
    let mut predicted = predict_runs(job.dataset, &paths, job.device)?;
    predicted.extend(kept);
    // By run name (stable: each system's rows stay in their order).
    predicted.sort_by(|a, b| a.system.name().cmp(b.system.name()));
    write_predictions_atomic(&file, &predicted)?;
    Ok(predicted)
}
