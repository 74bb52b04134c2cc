//! From a simulated dataset to the networks' examples (paper §4.2): the bag-of-words
//! vocabularies (`vocabularies.rs`), the string search that marks database
//! contents with attribute symbols (proposed only), the speech clustering, and for every turn
//! its sparse input vector and target action.
//!
//! Decisions where the paper is silent:
//! - The speech clustering covers the shopkeeper utterances of *all* the dataset's databases, as
//!   the authors' did (their clusters file holds all 24,709 simulated utterances), so every
//!   validation and test turn has a target class; the vocabularies come from the training
//!   databases only unless `VocabularySource::All` asks for the authors' choice. The
//!   clustering does not depend on the fold, so it is kept beside the data
//!   (`speech_clusters_symbols.csv` / `speech_clusters_no_symbols.csv`, the format of
//!   `shopkeeper cluster --out`) and reused while its utterances match the data's row by row.
//! - Turn t's input: the previous shopkeeper utterance and location (nothing at t = 0, the
//!   paper's all-zero s₋₁), the formation and target as the customer's action leaves them, the
//!   customer's utterance and location.
//! - The proposed system's medoids are the matcher's tokens with symbols, detokenised.
//! - COREQA is not clustered (it says words, not medoids): its speech classes are silence
//!   alone, its targets' `speech` is unused, and each turn keeps its utterance's tokens and
//!   the interaction its database position, whose facts `Prepared::facts` holds. Its output
//!   vocabulary (`Vocabularies::words`) is every token of the same databases' shopkeeper
//!   utterances.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::clusters::{SpeechClass, SpeechClasses, detokenize};
use super::error::TrainError;
use super::examples::{ActionTarget, CameraTarget, SequenceExample, TurnExample};
use super::folds::Fold;
use super::vocabularies::{Vocabularies, VocabularySource};
use crate::clustering::files::{read_clusters, write_clusters};
use crate::clustering::{ClusteringConfig, Linkage, Progress, cluster_utterances};
use crate::matching::Matcher;
use crate::nets::System;
use crate::nets::coreqa::DatabaseFacts;
use crate::nets::coreqa::words::tokens;
use crate::shop::{ATTRIBUTES, CAMERAS, Database};
use crate::sim::{Dataset, Interaction};
use crate::text::{Reducer, WordForm};

/// Everything the networks learn from, for one system and fold.
pub struct Prepared {
    pub system: System,
    pub fold: Fold,
    pub vocabularies: Vocabularies,
    pub speech: SpeechClasses,
    /// One per interaction, in the dataset's order.
    pub sequences: Vec<SequenceExample>,
    /// The position of each sequence's database in the dataset.
    pub database_of: Vec<usize>,
    /// COREQA: the facts of every database of the dataset, in its order; empty otherwise.
    pub facts: Vec<DatabaseFacts>,
}

impl Prepared {
    /// The sequences of the databases at `positions`.
    pub fn of_databases(&self, positions: &[usize]) -> Vec<&SequenceExample> {
        self.sequences
            .iter()
            .zip(&self.database_of)
            .filter(|(_, d)| positions.contains(d))
            .map(|(s, _)| s)
            .collect()
    }

    pub fn training(&self) -> Vec<&SequenceExample> {
        self.of_databases(&self.fold.train)
    }

    pub fn validation(&self) -> Vec<&SequenceExample> {
        self.of_databases(&[self.fold.validation])
    }

    pub fn test(&self) -> Vec<&SequenceExample> {
        self.of_databases(&[self.fold.test])
    }
}

/// The cache file of a system's clustering in a data folder (`_distinct` for the linkage over
/// distinct vectors, `_lemmas` for words reduced to WordNet lemmas).
/// COREQA is not clustered; its name is the baseline's file, which it never reads.
pub fn cluster_cache(data: &Path, system: System, linkage: Linkage, words: WordForm) -> PathBuf {
    let symbols = match system {
        System::Proposed => "symbols",
        System::Baseline | System::Coreqa | System::CoreqaRetrieve => "no_symbols",
    };
    let linkage = match linkage {
        Linkage::Every => "",
        Linkage::Distinct => "_distinct",
    };
    let words = match words {
        WordForm::Stem => "",
        WordForm::Lemma => "_lemmas",
    };
    data.join(format!("speech_clusters_{symbols}{linkage}{words}.csv"))
}

/// The database position of every interaction.
pub fn database_positions(dataset: &Dataset) -> Result<Vec<usize>, TrainError> {
    let index: HashMap<&str, usize> =
        dataset.databases.iter().enumerate().map(|(i, db)| (db.id.as_str(), i)).collect();
    dataset
        .interactions
        .iter()
        .map(|i| {
            index.get(i.database.as_str()).copied().ok_or_else(|| TrainError::UnknownDatabase {
                interaction: i.id,
                database: i.database.clone(),
            })
        })
        .collect()
}

/// The interactions of `dataset` whose database is at one of `databases`; `positions` is
/// [`database_positions`]'s answer.
pub fn interactions_of<'a>(
    dataset: &'a Dataset,
    positions: &[usize],
    databases: &[usize],
) -> Vec<&'a Interaction> {
    dataset
        .interactions
        .iter()
        .zip(positions)
        .filter(|(_, d)| databases.contains(d))
        .map(|(i, _)| i)
        .collect()
}

/// The preprocessing choices a run makes: the speech clustering's linkage, the camera target,
/// over which databases the vocabularies are counted and how words are reduced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Preprocessing {
    pub linkage: Linkage,
    pub camera_target: CameraTarget,
    pub vocabularies: VocabularySource,
    pub words: WordForm,
}

impl Preprocessing {
    /// The preprocessing `config` asks for.
    pub fn of(config: &super::TrainConfig) -> Preprocessing {
        Preprocessing {
            linkage: config.linkage,
            camera_target: config.camera_target,
            vocabularies: config.vocabularies,
            words: config.words,
        }
    }
}

/// Prepares `dataset` for `system` on `fold`. `cache`: a clusters file to reuse or write.
pub fn prepare(
    dataset: &Dataset,
    system: System,
    fold: Fold,
    cache: Option<&Path>,
    preprocessing: Preprocessing,
    progress: &dyn Progress,
) -> Result<Prepared, TrainError> {
    let Preprocessing { linkage, camera_target, vocabularies, words } = preprocessing;
    let reducer = words.reducer()?;
    let database_of = database_positions(dataset)?;
    let training = interactions_of(dataset, &database_of, &fold.train);
    if training.is_empty() {
        return Err(TrainError::Data(format!("fold {} has no training interactions", fold.index)));
    }
    let facts: Vec<DatabaseFacts> = if system.generates() {
        dataset.databases.iter().map(DatabaseFacts::new).collect()
    } else {
        Vec::new()
    };
    let counted: Vec<&Interaction> = match vocabularies {
        VocabularySource::Training => training.clone(),
        VocabularySource::All => dataset.interactions.iter().collect(),
    };
    let vocabularies = match system {
        System::Coreqa => Vocabularies::build_with_authors_words(&counted, &facts, reducer),
        System::CoreqaRetrieve => Vocabularies::build_with_words(&counted, reducer),
        System::Proposed | System::Baseline => Vocabularies::build(&counted, reducer),
    };

    // The string search (proposed) and the texts to cluster, one per spoken shopkeeper turn.
    let matchers: Vec<Option<Matcher>> = dataset
        .databases
        .iter()
        .map(|db| system.uses_database().then(|| Matcher::new(db)))
        .collect();
    let mut texts: Vec<String> = Vec::new();
    let mut medoid_texts: Vec<String> = Vec::new();
    let mut mentions: Vec<Vec<Vec<crate::shop::Cell>>> = Vec::new();
    let mut silent = 0;
    for (interaction, &d) in dataset.interactions.iter().zip(&database_of) {
        let mut cells_of_turns = Vec::with_capacity(interaction.turns.len());
        for turn in &interaction.turns {
            let utterance = turn.shopkeeper.utterance.trim();
            let mut cells = Vec::new();
            if utterance.is_empty() {
                silent += 1;
            } else if let Some(matcher) = &matchers[d] {
                let matched = matcher.match_utterance(utterance);
                texts.push(matched.with_symbols.join(" "));
                medoid_texts.push(detokenize(&matched.with_symbols));
                cells = matched.mentions.iter().map(|m| m.cell).collect();
            } else {
                texts.push(utterance.to_owned());
                medoid_texts.push(utterance.to_owned());
            }
            cells_of_turns.push(cells);
        }
        mentions.push(cells_of_turns);
    }
    let labels = if system.generates() {
        Labels {
            per_utterance: vec![0; texts.len()],
            classes: SpeechClasses::from_classes(vec![SpeechClass {
                cluster: None,
                junk: false,
                size: silent,
                medoid: String::new(),
            }]),
        }
    } else {
        let config = clustering_config(system, linkage, reducer);
        cluster_labels(&texts, &medoid_texts, silent, config, cache, progress)?
    };

    let mut sequences = Vec::with_capacity(dataset.interactions.len());
    let mut spoken = 0;
    for ((interaction, &d), cells_of_turns) in
        dataset.interactions.iter().zip(&database_of).zip(&mentions)
    {
        let inputs = vocabularies.inputs(interaction)?;
        let mut turns = Vec::with_capacity(interaction.turns.len());
        for ((turn, input), cells) in interaction.turns.iter().zip(inputs).zip(cells_of_turns) {
            let speech = if turn.shopkeeper.utterance.trim().is_empty() {
                0
            } else {
                spoken += 1;
                labels.per_utterance[spoken - 1]
            };
            let s = &turn.shopkeeper;
            let mut target = ActionTarget {
                speech,
                location: s.location.index() as u32,
                formation: s.formation.index() as u32,
                target: s.target.index() as u32,
                cameras: [false; CAMERAS],
                attributes: [false; ATTRIBUTES],
            };
            let cameras: Vec<usize> = cells.iter().map(|cell| cell.camera).collect();
            target.cameras = camera_target.cameras(&cameras);
            for cell in cells {
                target.attributes[cell.attribute.index()] = true;
            }
            turns.push(TurnExample { input, target });
        }
        let words = if system.generates() {
            interaction.turns.iter().map(|t| tokens(&t.shopkeeper.utterance)).collect()
        } else {
            Vec::new()
        };
        sequences.push(SequenceExample {
            interaction: interaction.id,
            has: dataset.databases[d].has_matrix(),
            turns,
            database: d,
            words,
            counted_from: 0,
        });
    }
    Ok(Prepared {
        system,
        fold,
        vocabularies,
        speech: labels.classes,
        sequences,
        database_of,
        facts,
    })
}

/// The class of every clustered utterance and the classes themselves.
struct Labels {
    per_utterance: Vec<u32>,
    classes: SpeechClasses,
}

/// A system's speech clustering: with attribute symbols for proposed, without for the others
/// (§5.1), over `linkage`, its words reduced by `reducer`.
fn clustering_config(system: System, linkage: Linkage, reducer: Reducer) -> ClusteringConfig {
    let mut config = match system {
        System::Proposed => ClusteringConfig::default(),
        System::Baseline | System::Coreqa | System::CoreqaRetrieve => {
            ClusteringConfig::without_symbols()
        }
    };
    config.linkage = linkage;
    config.vectors.words = Some(reducer);
    config
}

fn cluster_labels(
    texts: &[String],
    medoid_texts: &[String],
    silent: usize,
    config: ClusteringConfig,
    cache: Option<&Path>,
    progress: &dyn Progress,
) -> Result<Labels, TrainError> {
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    // A cache that cannot be read, or was made from other utterances, is recomputed.
    if let Some((path, rows)) =
        cache.filter(|p| p.is_file()).and_then(|p| Some((p, read_clusters(p).ok()?)))
        && rows.len() == texts.len()
        && rows.iter().zip(texts).all(|(r, t)| r.utterance == *t)
    {
        return labels_from_rows(path, &rows, medoid_texts, silent);
    }
    // The clustering's own thread pool, as wide as the machine: training runs with
    // RAYON_NUM_THREADS=1 (see `fit`), which would otherwise make this single-threaded.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let clustering = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => pool.install(|| cluster_utterances(&refs, &config, progress))?,
        Err(_) => cluster_utterances(&refs, &config, progress)?,
    };
    if let Some(path) = cache {
        // The cache is an optimisation: a folder we cannot write to only costs time. Written
        // beside and renamed into place, so a concurrent run never reads half a file.
        let partial = path.with_extension(format!("partial-{}", std::process::id()));
        if write_clusters(&partial, &refs, &clustering).is_ok() {
            let _ = std::fs::rename(&partial, path);
        }
        let _ = std::fs::remove_file(&partial);
    }
    let classes = SpeechClasses::new(&clustering, medoid_texts, silent);
    let per_utterance = clustering
        .labels
        .iter()
        .map(|&l| classes.class_of(l).expect("every label has a summary"))
        .collect();
    Ok(Labels { per_utterance, classes })
}

fn labels_from_rows(
    path: &Path,
    rows: &[crate::clustering::files::ClusterRow],
    medoid_texts: &[String],
    silent: usize,
) -> Result<Labels, TrainError> {
    let mut ids: Vec<usize> = Vec::with_capacity(rows.len());
    for (i, row) in rows.iter().enumerate() {
        ids.push(row.cluster_id.parse().map_err(|_| TrainError::Format {
            path: path.to_owned(),
            line: i as u64 + 2,
            message: format!("cluster id {:?} is not a number", row.cluster_id),
        })?);
    }
    let mut distinct = ids.clone();
    distinct.sort_unstable();
    distinct.dedup();
    let mut classes =
        vec![SpeechClass { cluster: None, junk: false, size: silent, medoid: String::new() }];
    for &id in &distinct {
        let members = || ids.iter().enumerate().filter(move |&(_, &l)| l == id).map(|(i, _)| i);
        let medoid = members().find(|&i| rows[i].is_medoid).or_else(|| members().next());
        classes.push(SpeechClass {
            cluster: Some(id),
            junk: members().any(|i| rows[i].is_junk),
            size: members().count(),
            medoid: medoid.map(|i| medoid_texts[i].clone()).unwrap_or_default(),
        });
    }
    let classes = SpeechClasses::from_classes(classes);
    let per_utterance = ids.iter().map(|&l| classes.class_of(l).expect("listed above")).collect();
    Ok(Labels { per_utterance, classes })
}

/// The database an interaction names, among `databases`.
pub fn database_named<'a>(databases: &'a [Database], id: &str) -> Option<&'a Database> {
    databases.iter().find(|db| db.id == id)
}
