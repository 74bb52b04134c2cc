//! The reproduction end to end on a tiny dataset: the report's shape, the human subset, the
//! same predictions with runs trained at once or one by one, resuming from finished folds,
//! and refusing a folder made with other settings.

use super::*;
use crate::sim::fixtures;
use crate::train::read_predictions;

/// Four of the project's databases, 4 interactions each, written to `dir`.
fn tiny(dir: &Path) {
    let databases: Vec<_> = fixtures::databases().unwrap().into_iter().take(4).collect();
    let bank = fixtures::utterances().unwrap();
    let config = SimConfig { interactions_per_database: 4, ..SimConfig::default() };
    let interactions = simulate(&databases, &bank, &config, |_, _| {}).unwrap();
    Dataset::new(databases, interactions, config, "test", "test").write(dir).unwrap();
}

fn settings() -> Settings {
    Settings {
        folds: vec![1],
        systems: System::ALL.to_vec(),
        train: TrainConfig { epochs: 1, learning_rate: 1e-3, ..TrainConfig::default() },
        epochs_of: Default::default(),
        workers_of: Default::default(),
        learning_rate_of: Default::default(),
        hidden: 8,
        interactions_per_database: 4,
        simulation_seed: 0,
    }
}

/// A report request of `folds`, every system, into the output folder.
fn folds(folds: &[usize]) -> ReportRequest<'_> {
    ReportRequest { folds: Some(folds), ..ReportRequest::default() }
}

#[test]
fn reproduces_resumes_and_refuses_other_settings() {
    let scratch = tempfile::tempdir().unwrap();
    let root = scratch.path();
    let (data, out) = (root.join("data"), root.join("out"));
    tiny(&data);
    let run_into = |out: &Path, settings: &Settings, jobs: usize| {
        let mut skipped = Vec::new();
        let result = reproduce(&data, out, settings, &Device::Cpu, &(), jobs, |e| {
            if let Event::Skipped { what, .. } = e {
                skipped.push(what);
            }
        });
        (result, skipped)
    };
    // Proposed and baseline train at once here.
    let run = |settings: &Settings| run_into(&out, settings, 2);
    let (first, skipped) = run(&settings());
    let first = first.unwrap();
    assert!(skipped.is_empty(), "{skipped:?}");
    // Fold 1 of 4 databases tests on the first database (positions 1, 2 train, 3 validates).
    let test_interactions = 4;
    let systems = System::ALL.len();
    let turns: usize = Dataset::load(&data).unwrap().interactions[..test_interactions]
        .iter()
        .map(|i| i.turns.len())
        .sum();
    assert_eq!(first.all_turns.items, turns);
    let human_turns: usize = Dataset::load(&data).unwrap().interactions
        [..HUMAN_SUBSET_INTERACTIONS]
        .iter()
        .map(|i| i.turns.len())
        .sum();
    assert_eq!(first.human_subset.items, human_turns);
    let rows = read_predictions(&out.join("human-subset-predictions.csv")).unwrap();
    assert_eq!(rows.len(), human_turns * systems);
    assert!(rows.iter().all(|p| p.interaction_id < HUMAN_SUBSET_INTERACTIONS));

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    for part in ["all_turns", "human_subset"] {
        let rates = json[part]["rates"].as_array().unwrap();
        assert_eq!(rates.len(), 3 * systems, "{part}");
        for key in ["system", "subset", "correct", "judged", "rate"] {
            assert!(rates[0].get(key).is_some(), "{part} rates lack {key}");
        }
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| proposed |") && md.contains("[90 %]"), "{md}");

    // One run at a time gives the same predictions: concurrency changes no result.
    let (alone, _) = run_into(&root.join("alone"), &settings(), 1);
    assert_eq!(alone.unwrap().all_turns, first.all_turns);
    assert_eq!(
        std::fs::read_to_string(root.join("alone/folds/fold-1/predictions.csv")).unwrap(),
        std::fs::read_to_string(out.join("folds/fold-1/predictions.csv")).unwrap()
    );

    // Two folds: their runs share one queue (a fold's COREQA run beside the other fold's), or
    // train one by one; the same predictions either way, each fold's in its own file.
    let two = Settings { folds: vec![1, 2], ..settings() };
    let (together, _) = run_into(&root.join("two"), &two, 2);
    let (one_by_one, _) = run_into(&root.join("two-alone"), &two, 1);
    assert_eq!(together.unwrap().all_turns, one_by_one.unwrap().all_turns);
    for k in [1, 2] {
        let file = |dir: &str| {
            std::fs::read_to_string(root.join(dir).join(format!("folds/fold-{k}/predictions.csv")))
                .unwrap()
        };
        assert_eq!(file("two"), file("two-alone"), "fold {k}");
    }

    // A rerun finds the fold complete and gives the same report.
    let (again, skipped) = run(&settings());
    assert_eq!(skipped, ["runs and predictions"]);
    assert_eq!(again.unwrap().all_turns, first.all_turns);
    // A cut-off fold: the predictions are gone, the runs are kept and reused.
    std::fs::remove_file(out.join("folds/fold-1/predictions.csv")).unwrap();
    let (_, skipped) = run(&settings());
    assert_eq!(skipped.len(), systems, "{skipped:?}");

    // The report rebuilt from the fold results alone (no model weights, as in committed
    // results), with a fold asked for that has none.
    for system in System::ALL {
        std::fs::remove_file(out.join(format!("folds/fold-1/{system}/model.safetensors"))).unwrap();
    }
    let (rebuilt, missing) = report_only(&data, &out, folds(&[1, 2]), |_| {}).unwrap();
    assert_eq!(missing, [2]);
    assert_eq!(rebuilt.all_turns, first.all_turns);
    assert_eq!(rebuilt.settings.folds, [1]);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("folds [2] have no predictions yet of every system reported"), "{md}");
    // Without --folds, the folds of settings.json (fold 1 here), not all 11, none missing.
    let (whole, missing) = report_only(&data, &out, ReportRequest::default(), |_| {}).unwrap();
    assert_eq!((whole.settings.folds.as_slice(), missing.len()), (&[1][..], 0));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(!md.contains("Incomplete"), "{md}");
    // Folds asked for that have no predictions yet are named, with the folder, in one line.
    let none = report_only(&data, &out, folds(&[3]), |_| {}).unwrap_err();
    assert!(matches!(&none, ReproduceError::NoCompleteFolds { asked, .. } if asked == &[3]));
    let line = none.to_string();
    assert!(line.contains(&out.display().to_string()) && line.contains("[3]"), "{line}");
    assert!(
        line.contains("proposed, baseline, coreqa, coreqa-retrieve") && !line.contains('\n'),
        "{line}"
    );
    // A rerun over such fold results resumes from them instead of training again.
    let (resumed, skipped) = run(&settings());
    assert_eq!(skipped, ["predictions (fold results)"]);
    assert_eq!(resumed.unwrap().all_turns, first.all_turns);

    let other = Settings { hidden: 9, ..settings() };
    let err = run(&other).0.unwrap_err().to_string();
    assert!(err.contains("settings.json") && err.contains("other settings"), "{err}");
    let none = Settings { folds: vec![], ..settings() };
    assert!(matches!(run(&none).0, Err(ReproduceError::NoFolds)));
    let far = Settings { folds: vec![7], ..settings() };
    assert!(run(&far).0.unwrap_err().to_string().contains("fold 7"));
}

/// A second `reproduce` on a fold another process is training is refused in one line and
/// leaves the folder as it was (but for lock files); once the fold is free the same command
/// runs, a fold named twice counting once.
#[test]
fn a_fold_in_use_by_another_process_is_refused() {
    let scratch = tempfile::tempdir().unwrap();
    let (data, out) = (scratch.path().join("data"), scratch.path().join("out"));
    tiny(&data);
    let settings = Settings { systems: vec![System::Proposed], folds: vec![1, 1], ..settings() };
    let run = || reproduce(&data, &out, &settings, &Device::Cpu, &(), 1, |_| {});
    // What another process holds while it trains fold 1 (a lock taken through another open
    // file conflicts within one process too).
    let held = lock::folds(&out, &[1]).unwrap();
    let err = run().unwrap_err();
    let at = |p: &Path| p.ends_with("folds/fold-1");
    assert!(matches!(&err, ReproduceError::InUse { path } if at(path)), "{err}");
    let line = err.to_string();
    assert!(line.contains("another `shopkeeper reproduce`") && !line.contains('\n'), "{line}");
    assert!(!out.join("settings.json").exists());
    assert!(!out.join("folds/fold-1/.proposed.partial").exists());
    drop(held);
    run().unwrap();
    assert!(out.join("folds/fold-1/predictions.csv").is_file());
    // A report can be rebuilt while a fold is held (it takes only the folder's own lock).
    let held = lock::folds(&out, &[1]).unwrap();
    report_only(&data, &out, ReportRequest::default(), |_| {}).unwrap();
    drop(held);
}

/// `settings.json` is merged and rewritten under the folder's lock: a run waits while another
/// process holds it, and goes on when it is released.
#[test]
fn a_run_waits_for_the_folder_lock() {
    let scratch = tempfile::tempdir().unwrap();
    let (data, out) = (scratch.path().join("data"), scratch.path().join("out"));
    tiny(&data);
    std::fs::create_dir_all(&out).unwrap();
    let file = std::fs::File::create(out.join(lock::LOCK_FILE)).unwrap();
    file.lock().unwrap();
    let settings = Settings { systems: vec![System::Proposed], ..settings() };
    std::thread::scope(|scope| {
        let run = scope.spawn(|| reproduce(&data, &out, &settings, &Device::Cpu, &(), 1, |_| {}));
        std::thread::sleep(std::time::Duration::from_millis(500));
        assert!(!out.join("settings.json").exists(), "settings written under a held folder lock");
        assert!(!run.is_finished());
        drop(file);
        run.join().unwrap().unwrap();
    });
    assert!(out.join("settings.json").is_file());
}

/// A run stopped part way (its hidden folder holding the checkpoint of epoch 1, as a killed
/// process leaves it) is resumed by the next `reproduce`, not started over, and ends with the
/// weights of a run never stopped.
#[test]
fn a_run_stopped_part_way_resumes_from_its_checkpoint() {
    let scratch = tempfile::tempdir().unwrap();
    let root = scratch.path();
    let (data, out, whole) = (root.join("data"), root.join("out"), root.join("whole"));
    tiny(&data);
    let settings = Settings {
        systems: vec![System::Proposed],
        train: TrainConfig { epochs: 3, ..settings().train },
        ..settings()
    };
    let dataset = Dataset::load(&data).unwrap();
    let partial = out.join("folds/fold-1/.proposed.partial");
    let request = FoldRequest {
        dataset: &dataset,
        data_dir: Some(&data),
        system: System::Proposed,
        fold: 1,
        config: settings.train_config(System::Proposed),
        hidden: settings.hidden,
        out: &whole,
        checkpoint_every: Some(std::time::Duration::ZERO),
    };
    let mut first_seconds = None;
    crate::train::train_fold(&request, &Device::Cpu, &(), |e| {
        if let crate::train::Event::Epoch(r) = e
            && r.epoch == 1
        {
            first_seconds = Some(r.seconds);
            crate::train::checkpoint::tests::copy_dir(&whole, &partial);
        }
    })
    .unwrap();
    let mut epochs = Vec::new();
    reproduce(&data, &out, &settings, &Device::Cpu, &(), 1, |e| {
        if let Event::Training { train: crate::train::Event::Epoch(r), .. } = e {
            epochs.push((r.epoch, r.seconds));
        }
    })
    .unwrap();
    assert_eq!(epochs.iter().map(|e| e.0).collect::<Vec<_>>(), [1, 2, 3]);
    assert_eq!(Some(epochs[0].1), first_seconds, "epoch 1 restored, not trained again");
    let run = out.join("folds/fold-1/proposed");
    let load = |dir: &Path| {
        candle_core::safetensors::load(dir.join("model.safetensors"), &Device::Cpu).unwrap()
    };
    let (a, b) = (load(&run), load(&whole));
    assert_eq!(a.len(), b.len());
    for (name, t) in &a {
        let flat = |t: &candle_core::Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(flat(t), flat(&b[name]), "{name}");
    }
    assert!(!partial.exists() && !checkpoint::exists(&run));
}

/// A system added to a folder of committed fold results (predictions, no model weights) is
/// trained and predicted alone, its rows merged into the fold's predictions as a fresh run of
/// both would have written them; the folder's settings name both; the report covers the
/// systems asked for on the folds that have all of them.
#[test]
fn a_system_is_added_to_committed_fold_results() {
    let scratch = tempfile::tempdir().unwrap();
    let root = scratch.path();
    let (data, out, fresh) = (root.join("data"), root.join("out"), root.join("fresh"));
    tiny(&data);
    let with = |systems: &[System], folds: &[usize]| Settings {
        systems: systems.to_vec(),
        folds: folds.to_vec(),
        ..settings()
    };
    let (proposed, both) = ([System::Proposed], [System::Proposed, System::Baseline]);
    let run = |out: &Path, settings: &Settings| {
        reproduce(&data, out, settings, &Device::Cpu, &(), 1, |_| {}).unwrap()
    };
    run(&out, &with(&proposed, &[1, 2]));
    // Committed: the runs keep config.json and curve.csv only.
    for k in [1, 2] {
        std::fs::remove_file(out.join(format!("folds/fold-{k}/proposed/model.safetensors")))
            .unwrap();
    }
    let added = run(&out, &with(&[System::Baseline], &[1]));
    assert_eq!(added.settings.systems, [System::Baseline]);
    run(&fresh, &with(&both, &[1]));
    let file = |dir: &Path| std::fs::read_to_string(dir.join("folds/fold-1/predictions.csv"));
    assert_eq!(file(&out).unwrap(), file(&fresh).unwrap());
    let folder: Settings =
        serde_json::from_str(&std::fs::read_to_string(out.join("settings.json")).unwrap()).unwrap();
    assert_eq!((folder.systems.as_slice(), folder.folds.as_slice()), (&both[..], &[1, 2][..]));

    // Every system of the folder: fold 2 lacks the baseline's predictions.
    let (report, missing) = report_only(&data, &out, folds(&[1, 2]), |_| {}).unwrap();
    assert_eq!((report.settings.folds.as_slice(), missing.as_slice()), (&[1][..], &[2][..]));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("every system reported (proposed, baseline)"), "{md}");
    let systems = |r: &Reproduction| {
        let mut s: Vec<String> = r.all_turns.stats.rates.iter().map(|r| r.system.clone()).collect();
        s.dedup();
        s
    };
    assert_eq!(systems(&report), ["proposed", "baseline"]);
    // The proposed system alone: both folds, the baseline's rows left out.
    let alone = root.join("proposed-report");
    let request =
        ReportRequest { folds: Some(&[1, 2]), systems: Some(&proposed), to: Some(&alone) };
    let (report, missing) = report_only(&data, &out, request, |_| {}).unwrap();
    assert_eq!((report.settings.folds.as_slice(), missing.as_slice()), (&[1, 2][..], &[][..]));
    assert_eq!(systems(&report), ["proposed"]);
    // Each run's training time, from the curves the fold results keep.
    let times: Vec<(usize, &str, usize)> =
        report.training.iter().map(|t| (t.fold, t.system.as_str(), t.epochs)).collect();
    assert_eq!(times, [(1, "proposed", 1), (2, "proposed", 1)]);
    let subset = read_predictions(&alone.join("human-subset-predictions.csv")).unwrap();
    assert!(!subset.is_empty() && subset.iter().all(|p| p.system == System::Proposed));
    // Written to its own folder, beside the folder's report of both systems.
    let md = std::fs::read_to_string(alone.join("report.md")).unwrap();
    assert!(md.contains("## Training time") && md.contains("over 2 folds"), "{md}");
    let both_md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(both_md.contains("| baseline |"), "{both_md}");
}
