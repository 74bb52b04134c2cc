//! One fold of the cross-validation end to end, as `shopkeeper train` and `shopkeeper predict`
//! run it: prepare the data for a system, train with model selection, write the run directory;
//! later find the fold's runs in a models directory and predict its test interactions.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use candle_core::Device;
use serde::Serialize;

use super::checkpoint::{self, Checkpoints};
use super::coreqa::CoreqaData;
use super::error::{RUN_FILES, TrainError};
use super::fit::{EpochReport, TrainConfig, TrainingData, fit};
use super::folds::Fold;
use super::predict::{Prediction, predict};
use super::prepare::Preprocessing;
use super::prepare::{Prepared, cluster_cache, prepare};
use super::run::{CurveWriter, FORMAT, Run, RunConfig, read_json, save_run};
use super::weights::ClassWeights;
use crate::clustering::Progress;
use crate::nets::{CoreqaConfig, NetConfig, System};
use crate::sim::{Dataset, Interaction};

/// The shape of one fold's training problem (what the benchmark reports beside its times).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Shape {
    pub training_interactions: usize,
    pub training_turns: usize,
    pub mean_turns: f64,
    pub customer_words: usize,
    pub shopkeeper_words: usize,
    pub input_dim: usize,
    pub speech_classes: usize,
    pub junk_classes: usize,
    /// A COREQA's output vocabulary (it says words, not speech classes); `None` for the others.
    pub output_words: Option<usize>,
    pub batch_size: usize,
    pub hidden: usize,
}

impl Shape {
    pub fn of(prepared: &Prepared, net: &NetConfig, config: &TrainConfig) -> Shape {
        let training = prepared.training();
        let turns: usize = training.iter().map(|s| s.turns.len()).sum();
        Shape {
            training_interactions: training.len(),
            training_turns: turns,
            mean_turns: turns as f64 / training.len().max(1) as f64,
            customer_words: prepared.vocabularies.customer.len(),
            shopkeeper_words: prepared.vocabularies.shopkeeper.len(),
            input_dim: net.input_dim,
            speech_classes: net.speech_classes,
            junk_classes: prepared.speech.junk().iter().filter(|&&j| j).count(),
            output_words: prepared.vocabularies.words.as_ref().map(|w| w.len()),
            batch_size: config.batch_size,
            hidden: net.hidden,
        }
    }

    /// What the network outputs, for progress messages: "674 output words" for a COREQA
    /// (the authors' has a single speech class, silence), "381 speech classes" otherwise.
    pub fn outputs(&self) -> String {
        match self.output_words {
            Some(words) => format!("{words} output words"),
            None => format!("{} speech classes", self.speech_classes),
        }
    }
}

/// What [`train_fold`] reports as it goes.
pub enum Event<'a> {
    Prepared(&'a Shape),
    Epoch(&'a EpochReport),
}

/// Everything one training run needs.
pub struct FoldRequest<'a> {
    pub dataset: &'a Dataset,
    /// The data folder: where the clustering is cached and what the run records as its source.
    pub data_dir: Option<&'a Path>,
    pub system: System,
    pub fold: usize,
    pub config: TrainConfig,
    /// Hidden units (100 in the paper).
    pub hidden: usize,
    pub out: &'a Path,
    /// Checkpoints in `out` at least this often (`checkpoint.rs`), and a checkpoint found
    /// there resumed; `None`: neither.
    pub checkpoint_every: Option<Duration>,
}

/// The network shape of a prepared fold.
pub fn net_config(prepared: &Prepared, hidden: usize) -> NetConfig {
    NetConfig {
        hidden,
        ..NetConfig::paper(prepared.vocabularies.layout().dim(), prepared.speech.len())
    }
}

/// The COREQAs' training data of a prepared fold (`None` for the other systems): the
/// vocabulary, the dataset's facts and the decoder shape (embeddings and fact BiGRU as wide as
/// `hidden`, 83 steps; the authors' COREQA's value window).
pub fn coreqa_data(prepared: &Prepared, hidden: usize) -> Option<CoreqaData<'_>> {
    let words = prepared.vocabularies.words.clone()?;
    // The authors' COREQA reads values in a fixed window: the longest value of the dataset's
    // databases, plus the end token (`dbValLen`).
    let value_len = match prepared.system {
        System::Coreqa => {
            prepared.facts.iter().flat_map(|f| f.values.iter().map(Vec::len)).max().unwrap_or(0) + 1
        }
        _ => 0,
    };
    let config = CoreqaConfig {
        embedding: hidden,
        fact_hidden: hidden,
        value_len,
        ..CoreqaConfig::paper(words.len())
    };
    Some(CoreqaData { config, words: Arc::new(words), facts: &prepared.facts })
}

/// Trains `request.system` on one fold and writes its run directory to `request.out`.
pub fn train_fold(
    request: &FoldRequest<'_>,
    device: &Device,
    clustering: &dyn Progress,
    mut observe: impl FnMut(Event<'_>),
) -> Result<RunConfig, TrainError> {
    let fold = Fold::new(request.fold, request.dataset.databases.len())?;
    let linkage = request.config.linkage;
    let words = request.config.words;
    let cache = request.data_dir.map(|d| cluster_cache(d, request.system, linkage, words));
    let prepared = prepare(
        request.dataset,
        request.system,
        fold,
        cache.as_deref(),
        Preprocessing::of(&request.config),
        clustering,
    )?;
    let net = NetConfig {
        encoding: request.config.encoding,
        has_information: request.config.has_information,
        window: request.config.window,
        gru: request.config.gru,
        ..net_config(&prepared, request.hidden)
    };
    let shape = Shape::of(&prepared, &net, &request.config);
    observe(Event::Prepared(&shape));
    let training = prepared.training();
    let weights = ClassWeights::from_training(&training, &prepared.speech.junk());
    let coreqa = coreqa_data(&prepared, request.hidden);
    let coreqa_config = coreqa.as_ref().map(|c| c.config);
    let data =
        TrainingData { training, validation: prepared.validation(), weights: &weights, coreqa };
    let mut curve = CurveWriter::create(request.out)?;
    let mut curve_error = None;
    let checkpoints = request.checkpoint_every.map(|every| Checkpoints { dir: request.out, every });
    let trained = fit(
        request.system,
        &net,
        &request.config,
        &data,
        device,
        checkpoints.as_ref(),
        |report| {
            if let Err(e) = curve.push(report) {
                curve_error.get_or_insert(e);
            }
            observe(Event::Epoch(report));
        },
    )?;
    if let Some(e) = curve_error {
        return Err(e);
    }
    let ids = |positions: &[usize]| -> Vec<String> {
        positions.iter().map(|&p| request.dataset.databases[p].id.clone()).collect()
    };
    let config = RunConfig {
        format: FORMAT.to_owned(),
        system: request.system,
        train_databases: ids(&prepared.fold.train),
        validation_database: ids(&[prepared.fold.validation]).remove(0),
        test_database: ids(&[prepared.fold.test]).remove(0),
        fold: prepared.fold.clone(),
        attributes: RunConfig::attribute_columns(),
        net,
        coreqa: coreqa_config,
        train: request.config,
        best_epoch: trained.best_epoch,
        epochs_run: trained.curve.len(),
        weights,
        data: request.data_dir.map(|d| d.display().to_string()).unwrap_or_default(),
    };
    save_run(
        request.out,
        &config,
        trained.init.varmap(),
        &prepared.vocabularies,
        &prepared.speech,
    )?;
    checkpoint::remove(request.out)?;
    Ok(config)
}

/// The run directories of fold `fold` under `models`: `models` itself when it is a run
/// directory, otherwise its subdirectories that are, sorted by name.
pub fn find_runs(models: &Path, fold: usize) -> Result<Vec<PathBuf>, TrainError> {
    let is_run = |dir: &Path| RUN_FILES.iter().any(|f| dir.join(f).is_file());
    let fold_of = |dir: &Path| -> Result<usize, TrainError> {
        let path = dir.join(RUN_FILES[0]);
        if !path.is_file() {
            return Err(TrainError::MissingFile { dir: dir.to_owned(), file: RUN_FILES[0] });
        }
        let config: RunConfig = read_json(&path)?;
        Ok(config.fold.index)
    };
    if is_run(models) {
        let found = fold_of(models)?;
        if found != fold {
            return Err(TrainError::Data(format!(
                "{}: the run is of fold {found}, not fold {fold}",
                models.display()
            )));
        }
        return Ok(vec![models.to_owned()]);
    }
    let entries = std::fs::read_dir(models)
        .map_err(|source| TrainError::Read { path: models.to_owned(), source })?;
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && is_run(p))
        .collect();
    dirs.sort();
    let mut runs = Vec::new();
    for dir in dirs {
        if fold_of(&dir)? == fold {
            runs.push(dir);
        }
    }
    if runs.is_empty() {
        return Err(TrainError::Data(format!(
            "{}: no model directory of fold {fold} (train one with `shopkeeper train --fold {fold}`)",
            models.display()
        )));
    }
    Ok(runs)
}

/// Predicts the test interactions of every run of `fold` under `models`, with the databases
/// of `dataset` (the ones given now, not the ones trained with).
pub fn predict_fold(
    dataset: &Dataset,
    models: &Path,
    fold: usize,
    device: &Device,
) -> Result<Vec<Prediction>, TrainError> {
    Fold::new(fold, dataset.databases.len())?;
    predict_runs(dataset, &find_runs(models, fold)?, device)
}

/// Predicts the test interactions of each run directory of `runs`, in that order, with the
/// databases of `dataset`.
pub fn predict_runs(
    dataset: &Dataset,
    runs: &[PathBuf],
    device: &Device,
) -> Result<Vec<Prediction>, TrainError> {
    let mut out = Vec::new();
    for dir in runs {
        let run = Run::load(dir, device)?;
        let test: Vec<&Interaction> = dataset
            .interactions
            .iter()
            .filter(|i| i.database == run.config.test_database)
            .collect();
        if test.is_empty() {
            return Err(TrainError::Data(format!(
                "{}: the data has no interactions in the run's test database {:?}",
                dir.display(),
                run.config.test_database
            )));
        }
        out.extend(predict(&run, &test, &dataset.databases, device)?);
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sim::{SimConfig, fixtures, simulate};
    use crate::text::{Reducer, WordForm};
    use crate::train::fit::{batches, evaluate};

    /// Four of the project's databases, `per` interactions each.
    pub(crate) fn tiny(per: usize) -> Dataset {
        let databases: Vec<_> = fixtures::databases().unwrap().into_iter().take(4).collect();
        let bank = fixtures::utterances().unwrap();
        let config = SimConfig { interactions_per_database: per, ..SimConfig::default() };
        let interactions = simulate(&databases, &bank, &config, |_, _| {}).unwrap();
        Dataset::new(databases, interactions, config, "test", "test")
    }

    /// A path for a run directory that does not exist yet, inside a folder removed on drop.
    pub(crate) fn scratch(name: &str) -> (tempfile::TempDir, PathBuf) {
        let folder = tempfile::tempdir().unwrap();
        let dir = folder.path().join(name);
        (folder, dir)
    }

    /// The camera target the settings ask for reaches the training examples: where an
    /// utterance mentions several cameras, the most frequent alone (one of those mentioned),
    /// every other target unchanged.
    #[test]
    fn the_camera_target_reaches_the_examples() {
        use crate::train::CameraTarget;
        let dataset = tiny(40);
        let of = |camera_target| {
            let targets = Preprocessing { camera_target, ..Preprocessing::default() };
            let fold = Fold::new(0, 4).unwrap();
            let prepared = prepare(&dataset, System::Proposed, fold, None, targets, &()).unwrap();
            let turns = prepared.sequences.into_iter().flat_map(|s| s.turns);
            turns.map(|t| t.target.cameras).collect::<Vec<_>>()
        };
        let (every, most) = (of(CameraTarget::Every), of(CameraTarget::MostFrequent));
        let on = |c: &[bool; crate::shop::CAMERAS]| c.iter().filter(|&&b| b).count();
        let several = every.iter().filter(|c| on(c) > 1).count();
        assert!(several > 0, "no utterance of the data mentions several cameras");
        for (e, m) in every.iter().zip(&most) {
            if on(e) <= 1 {
                assert_eq!(e, m);
            } else {
                assert_eq!(on(m), 1, "{e:?} → {m:?}");
                assert!(m.iter().zip(e).all(|(m, e)| !m || *e), "{e:?} → {m:?}");
            }
        }
        eprintln!("{several} of {} turns mention several cameras", every.len());
    }

    /// `VocabularySource::All` counts the vocabularies over every database's interactions,
    /// held-out ones included, for every system; `Training` over the fold's training
    /// databases only. The held-out databases' shopkeepers say values of their own, so the two
    /// differ on this data.
    #[test]
    fn the_vocabularies_are_counted_over_the_training_or_every_database() {
        use crate::train::{Vocabularies, VocabularySource};
        let dataset = tiny(40);
        let fold = Fold::new(0, 4).unwrap();
        let of = |system, vocabularies| {
            let preprocessing = Preprocessing { vocabularies, ..Preprocessing::default() };
            prepare(&dataset, system, fold.clone(), None, preprocessing, &()).unwrap().vocabularies
        };
        use crate::train::prepare::{database_positions, interactions_of};
        let positions = database_positions(&dataset).unwrap();
        let training = interactions_of(&dataset, &positions, &fold.train);
        let every: Vec<_> = dataset.interactions.iter().collect();
        assert!(training.len() < every.len());
        let (ours, authors) = (
            of(System::Proposed, VocabularySource::Training),
            of(System::Proposed, VocabularySource::All),
        );
        assert_eq!(ours, Vocabularies::build(&training, Reducer::Stem));
        assert_eq!(authors, Vocabularies::build(&every, Reducer::Stem));
        assert_ne!(ours.shopkeeper, authors.shopkeeper);
        let words = |v: Vocabularies| v.words.expect("COREQA has words");
        assert_eq!(
            words(of(System::CoreqaRetrieve, VocabularySource::All)),
            words(Vocabularies::build_with_words(&every, Reducer::Stem))
        );
        assert_eq!(
            words(of(System::CoreqaRetrieve, VocabularySource::Training)),
            words(Vocabularies::build_with_words(&training, Reducer::Stem))
        );
    }

    /// `WordForm::Lemma` reduces the words of the vocabularies and of the speech clustering
    /// to the authors' WordNet lemmas, and keeps its clustering in a cache file of its own.
    #[test]
    fn the_word_form_reaches_the_vocabularies_and_the_clustering() {
        use crate::train::Vocabularies;
        use crate::train::prepare::{database_positions, interactions_of};
        let dataset = tiny(40);
        let fold = Fold::new(0, 4).unwrap();
        let folder = tempfile::tempdir().unwrap();
        let of = |words| {
            let cache = cluster_cache(folder.path(), System::Proposed, Default::default(), words);
            let preprocessing = Preprocessing { words, ..Preprocessing::default() };
            let prepared =
                prepare(&dataset, System::Proposed, fold.clone(), Some(&cache), preprocessing, &())
                    .unwrap();
            (prepared, cache)
        };
        let ((stems, stem_cache), (lemmas, lemma_cache)) =
            (of(WordForm::Stem), of(WordForm::Lemma));
        assert_eq!(stem_cache.file_name().unwrap(), "speech_clusters_symbols.csv");
        assert_eq!(lemma_cache.file_name().unwrap(), "speech_clusters_symbols_lemmas.csv");
        assert!(stem_cache.is_file() && lemma_cache.is_file());
        let positions = database_positions(&dataset).unwrap();
        let training = interactions_of(&dataset, &positions, &fold.train);
        let wordnet = WordForm::Lemma.reducer().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(lemmas.vocabularies, Vocabularies::build(&training, wordnet));
        assert_eq!(lemmas.vocabularies.customer.form(), WordForm::Lemma);
        assert_ne!(lemmas.vocabularies.customer, stems.vocabularies.customer);
        // The clustering read the lemmas too: its classes are not the stems' ones.
        let medoids =
            |p: &Prepared| p.speech.classes.iter().map(|c| c.medoid.clone()).collect::<Vec<_>>();
        assert_ne!(medoids(&lemmas), medoids(&stems));
    }

    fn config(epochs: usize, seed: u64) -> TrainConfig {
        TrainConfig { epochs, learning_rate: 3e-3, seed, workers: 2, ..TrainConfig::default() }
    }

    /// Trains `system` on fold 0 of `dataset` into `out`; returns the curve.
    fn train(
        dataset: &Dataset,
        system: System,
        config: TrainConfig,
        out: &Path,
    ) -> Vec<EpochReport> {
        let request = FoldRequest {
            dataset,
            data_dir: None,
            system,
            fold: 0,
            config,
            hidden: 32,
            out,
            checkpoint_every: None,
        };
        let mut curve = Vec::new();
        train_fold(&request, &Device::Cpu, &(), |e| {
            if let Event::Epoch(r) = e {
                curve.push(r.clone());
            }
        })
        .unwrap();
        curve
    }

    /// Both speech-cluster systems (COREQA's run is tested in `coreqa_tests`), 30 epochs on 30 training interactions (~560 turns): the loss falls below a
    /// fifth of the first epoch's, and the selected model gets at least 50 % of its training
    /// turns' speech clusters and 95 % of their locations right (chance: under 5 % and 17 %).
    #[test]
    fn a_short_run_learns_the_tiny_fixture() {
        let dataset = tiny(15);
        let (_folder, out) = scratch("tiny");
        for system in System::CLUSTERING {
            let curve = train(&dataset, system, config(30, 1), &out);
            let first = curve[0].train.total();
            let last = curve.last().unwrap().train.total();
            assert!(last < first / 5.0, "{system}: loss {first} → {last}");
            let run = Run::load(&out, &Device::Cpu).unwrap();
            assert_eq!(run.config.epochs_run, 30);
            assert!(curve[run.config.best_epoch - 1].best);
            let prepared = prepare(
                &dataset,
                system,
                Fold::new(0, 4).unwrap(),
                None,
                Preprocessing::default(),
                &(),
            )
            .unwrap();
            let training = prepared.training();
            let net = &run.config.net;
            let b =
                batches(&training, 8, &run.config.weights, net.input_dim, &Device::Cpu).unwrap();
            let (_, hits) = evaluate(&run.network, &b, 2.5).unwrap();
            assert!(hits.speech_accuracy() >= 0.5, "{system}: speech {hits:?}");
            assert!(
                hits.location as f64 >= 0.95 * hits.turns as f64,
                "{system}: location {hits:?}"
            );
        }
        std::fs::remove_dir_all(&out).unwrap();
    }

    /// The authors' input window (issue 18): with a window of 2 turns, a turn's prediction
    /// reads only that turn and the one before — changing what the customer did at the
    /// interaction's first turn leaves every prediction from the third turn on as it was —
    /// and the run trains on one example per turn, saves the window and predicts with it.
    #[test]
    fn an_input_window_limits_what_a_prediction_reads() {
        let dataset = tiny(6);
        let (_folder, out) = scratch("window");
        let windowed = TrainConfig { window: Some(2), batch_size: 16, ..config(3, 1) };
        let curve = train(&dataset, System::Proposed, windowed, &out);
        assert_eq!(curve.len(), 3);
        assert!(curve.iter().all(|r| r.train.total().is_finite()));
        let run = Run::load(&out, &Device::Cpu).unwrap();
        assert_eq!(run.config.net.window, Some(2));
        let test = &run.config.test_database;
        let interaction =
            dataset.interactions.iter().find(|i| &i.database == test && i.turns.len() > 4).unwrap();
        let mut changed = interaction.clone();
        changed.turns[0].customer.utterance = "how much does the cheapest one weigh".to_owned();
        changed.turns[0].customer.location = crate::sim::action::Location::Camera3;
        let before = predict(&run, &[interaction], &dataset.databases, &Device::Cpu).unwrap();
        let after = predict(&run, &[&changed], &dataset.databases, &Device::Cpu).unwrap();
        assert_eq!(before.len(), interaction.turns.len());
        assert_eq!(before[2..], after[2..], "turns outside the window are not read");
        // Without the window the same change reaches later turns' inputs (the GRU state).
        let whole = TrainConfig { window: None, batch_size: 2, ..config(3, 1) };
        train(&dataset, System::Proposed, whole, &out);
        let run = Run::load(&out, &Device::Cpu).unwrap();
        let probe = |i: &Interaction| -> Vec<f32> {
            let p = predict(&run, &[i], &dataset.databases, &Device::Cpu).unwrap();
            p[2..].iter().map(|p| p.has_information.unwrap()).collect()
        };
        assert_ne!(probe(interaction), probe(&changed));
    }

    /// The authors' switches: the last epoch is kept whatever its validation loss, the GRU
    /// layers are summed (a `hidden`-wide encoding, so the saved run's heads are narrower and
    /// it loads and predicts), the GRUs are TensorFlow's cells (their weights saved under
    /// TensorFlow's blocks), and a fixed batch order gives the same run twice.
    #[test]
    fn the_authors_switches_keep_the_last_epoch_and_sum_the_encoding() {
        use crate::nets::{Encoding, GruCell, HasInformation};
        use crate::train::{Keep, Order};
        let dataset = tiny(6);
        let (_folder, out) = scratch("authors");
        let authors = TrainConfig {
            keep: Keep::Last,
            encoding: Encoding::Sum,
            order: Order::Fixed,
            has_information: HasInformation::Unweighted,
            gru: GruCell::TensorFlow,
            ..config(4, 1)
        };
        let curve = train(&dataset, System::Proposed, authors, &out);
        let run = Run::load(&out, &Device::Cpu).unwrap();
        assert_eq!(run.config.net.gru, GruCell::TensorFlow);
        let saved = candle_core::safetensors::load(out.join("model.safetensors"), &Device::Cpu);
        let saved = saved.unwrap();
        assert!(saved.contains_key("encoder.gru.gates_hh_l1"), "{:?}", saved.keys());
        assert!(!saved.keys().any(|k| k.contains("bias_hh")), "no trained second bias");
        assert_eq!(run.config.best_epoch, 4, "the last epoch, not the best ({curve:?})");
        assert_eq!(run.config.net.encoding, Encoding::Sum);
        assert_eq!(run.config.net.has_information, HasInformation::Unweighted);
        assert_eq!(run.config.net.encoding_dim(), 32);
        let prepared = prepare(
            &dataset,
            System::Proposed,
            Fold::new(0, 4).unwrap(),
            None,
            Preprocessing::default(),
            &(),
        )
        .unwrap();
        let validation = prepared.validation();
        let b =
            batches(&validation, 8, &run.config.weights, run.config.net.input_dim, &Device::Cpu)
                .unwrap();
        let (loss, _) = evaluate(&run.network, &b, 2.5).unwrap();
        let last = curve.last().unwrap().validation.total();
        assert!((loss.total() - last).abs() < 1e-4 * last.max(1.0), "{} vs {last}", loss.total());
        let again = train(&dataset, System::Proposed, authors, &out);
        assert_eq!(again.last().unwrap().train, curve.last().unwrap().train, "fixed order");
    }

    /// COREQA on a small fixture, 30 epochs: the loss falls below half the first epoch's,
    /// and with every price of the databases replaced by one never seen in training, on the
    /// training turns whose utterance said their database's price the greedy decoder says the
    /// new price at least three times — which only the retrieve mode can do (measured: 9 of 45;
    /// on four databases, two to train on, 0: the generate mode recalls their prices instead).
    #[test]
    fn coreqa_learns_to_say_the_database_price() {
        use crate::nets::coreqa::words::tokens;
        use crate::shop::{Attribute, Cell};
        // Eight databases (six to train on), so prices vary more than a generator can recall.
        let databases: Vec<_> = fixtures::databases().unwrap().into_iter().take(8).collect();
        let bank = fixtures::utterances().unwrap();
        let sim = SimConfig { interactions_per_database: 8, ..SimConfig::default() };
        let interactions = simulate(&databases, &bank, &sim, |_, _| {}).unwrap();
        let dataset = Dataset::new(databases, interactions, sim, "test", "test");
        let (_folder, out) = scratch("coreqa");
        let settings = TrainConfig { learning_rate: 1e-2, ..config(30, 1) };
        let curve = train(&dataset, System::CoreqaRetrieve, settings, &out);
        let (first, last) = (curve[0].train.total(), curve.last().unwrap().train.total());
        assert!(last < first / 2.0, "coreqa: loss {first} → {last}");
        let run = Run::load(&out, &Device::Cpu).unwrap();
        assert_eq!(run.config.system, System::CoreqaRetrieve);
        let training: Vec<&crate::sim::Interaction> = dataset
            .interactions
            .iter()
            .filter(|i| run.config.train_databases.contains(&i.database))
            .collect();
        // Every price replaced by one never seen in training: only the retrieve mode can say it.
        let mut databases = dataset.databases.clone();
        for (d, db) in databases.iter_mut().enumerate() {
            for camera in 0..3 {
                let slot = &mut db.rows[camera][Attribute::Price.index()];
                if slot.is_some() {
                    *slot = Some(format!("${}", 7001 + 10 * d + camera));
                }
            }
        }
        let predictions = crate::train::predict(&run, &training, &databases, &Device::Cpu).unwrap();
        let turns = training.iter().flat_map(|i| i.turns.iter().map(move |t| (*i, t)));
        let (mut asked, mut said, mut retrieved) = (0, 0, 0);
        for (p, (interaction, turn)) in predictions.iter().zip(turns) {
            assert_eq!((p.interaction_id, p.turn), (interaction.id, turn.index));
            let d = dataset.databases.iter().position(|d| d.id == interaction.database).unwrap();
            let spoken = tokens(&turn.shopkeeper.utterance);
            for camera in 0..3 {
                let cell = Cell { camera, attribute: Attribute::Price };
                let Some(price) = dataset.databases[d].value(cell) else { continue };
                let number = tokens(databases[d].value(cell).unwrap()).pop().unwrap();
                if spoken.contains(&tokens(price).pop().unwrap()) {
                    asked += 1;
                    if tokens(&p.utterance).contains(&number) {
                        said += 1;
                        retrieved += usize::from(p.attributes.contains(&Attribute::Price));
                    }
                }
            }
        }
        assert!(asked >= 10, "the fixture speaks of prices: {asked}");
        assert!(said >= 3, "said {said} of {asked} prices");
        assert_eq!(retrieved, said, "a new price can only be retrieved");
        std::fs::remove_dir_all(&out).unwrap();
    }

    #[test]
    fn training_is_reproducible_from_the_seed() {
        let dataset = tiny(6);
        let (_folder, out) = scratch("seed");
        let weights = || std::fs::read(out.join("model.safetensors")).unwrap();
        let a = train(&dataset, System::Proposed, config(3, 5), &out);
        let wa = weights();
        let b = train(&dataset, System::Proposed, config(3, 5), &out);
        assert_eq!(wa, weights(), "same seed, same weights, byte for byte");
        let losses =
            |c: &[EpochReport]| c.iter().map(|r| (r.train, r.validation)).collect::<Vec<_>>();
        assert_eq!(losses(&a), losses(&b));
        let c = train(&dataset, System::Proposed, config(3, 6), &out);
        assert_ne!(losses(&a), losses(&c));
        std::fs::remove_dir_all(&out).unwrap();
    }
}
