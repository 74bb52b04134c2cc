//! From a simulated dataset to the networks' examples (paper §4.2): the bag-of-words
//! vocabularies of the fold's training databases, the string search that marks database
//! contents with attribute symbols (proposed only), the speech clustering, and for every turn
//! its sparse input vector and target action.
//!
//! Decisions where the paper is silent:
//! - The speech clustering covers the shopkeeper utterances of *all* the dataset's databases, as
//!   the authors' did (their clusters file holds all 24,709 simulated utterances), so every
//!   validation and test turn has a target class; the vocabularies come from the training
//!   databases only. The clustering does not depend on the fold, so it is kept beside the data
//!   (`speech_clusters_symbols.csv` / `speech_clusters_no_symbols.csv`, the format of
//!   `shopkeeper cluster --out`) and reused while its utterances match the data's row by row.
//! - Turn t's input: the previous shopkeeper utterance and location (nothing at t = 0, the
//!   paper's all-zero s₋₁), the formation and target as the customer's action leaves them, the
//!   customer's utterance and location.
//! - The proposed system's medoids are the matcher's tokens with symbols, detokenised.
//! - COREQA is not clustered (it says words, not medoids): its speech classes are silence
//!   alone, its targets' `speech` is unused, and each turn keeps its utterance's tokens and
//!   the interaction its database position, whose facts `Prepared::facts` holds. Its output
//!   vocabulary (`Vocabularies::words`) is every token of the training databases' shopkeeper
//!   utterances.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::clusters::{SpeechClass, SpeechClasses, detokenize};
use super::error::TrainError;
use super::examples::{ActionTarget, CameraTarget, SequenceExample, TurnExample};
use super::folds::Fold;
use crate::clustering::files::{read_clusters, write_clusters};
use crate::clustering::{ClusteringConfig, Linkage, Progress, cluster_utterances};
use crate::matching::Matcher;
use crate::nets::System;
use crate::nets::coreqa::words::tokens;
use crate::nets::coreqa::{DatabaseFacts, Words};
use crate::shop::{ATTRIBUTES, Attribute, CAMERAS, Database};
use crate::sim::{Dataset, Interaction};
use crate::text::{SparseVector, TurnInput, TurnLayout, Vocabulary, VocabularyPreset};

/// The two bag-of-words models (§4.2.2).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Vocabularies {
    pub customer: Vocabulary,
    pub shopkeeper: Vocabulary,
    /// COREQA's output vocabulary; absent for the other systems.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub words: Option<Words>,
}

impl Vocabularies {
    /// Vocabularies of the given (training) interactions, with the authors' thresholds.
    pub fn build(training: &[&Interaction]) -> Vocabularies {
        let turns = || training.iter().flat_map(|i| &i.turns);
        Vocabularies {
            customer: Vocabulary::build_preset(
                turns().map(|t| t.customer.utterance.as_str()),
                VocabularyPreset::Customer,
            ),
            shopkeeper: Vocabulary::build_preset(
                turns().map(|t| t.shopkeeper.utterance.as_str()),
                VocabularyPreset::Shopkeeper,
            ),
            words: None,
        }
    }

    /// [`Vocabularies::build`] plus COREQA's output vocabulary of the same interactions.
    pub fn build_with_words(training: &[&Interaction]) -> Vocabularies {
        let words = Words::build(
            training.iter().flat_map(|i| &i.turns).map(|t| t.shopkeeper.utterance.as_str()),
        );
        Vocabularies { words: Some(words), ..Vocabularies::build(training) }
    }

    /// [`Vocabularies::build`] plus the authors' COREQA's one vocabulary
    /// (`datapreprocessing2_dbl.py`): the training shopkeeper utterances' tokens, then every
    /// value token of `facts` (all of the dataset's databases: a word must be in the vocabulary
    /// to be copied), the attribute and camera tokens, and `<go>`.
    pub fn build_with_authors_words(
        training: &[&Interaction],
        facts: &[DatabaseFacts],
    ) -> Vocabularies {
        use crate::nets::coreqa_based::facts::{attribute_token, camera_token};
        let mut built = Vocabularies::build_with_words(training);
        let words = built.words.take().expect("build_with_words builds words");
        let values = facts.iter().flat_map(|f| f.values.iter().flatten().cloned());
        let names = Attribute::ALL
            .iter()
            .map(|&a| attribute_token(a))
            .chain((0..CAMERAS).map(camera_token));
        let go = std::iter::once(crate::nets::coreqa_based::GO.to_owned());
        built.words = Some(words.with_tokens(values.chain(names).chain(go)));
        built
    }

    pub fn layout(&self) -> TurnLayout {
        TurnLayout::new(&self.customer, &self.shopkeeper)
    }

    /// The set indices of every turn's input vector.
    pub fn inputs(&self, interaction: &Interaction) -> Result<Vec<Vec<u32>>, TrainError> {
        let layout = self.layout();
        let empty = SparseVector::default();
        let mut previous: Option<(SparseVector, usize)> = None;
        let mut out = Vec::with_capacity(interaction.turns.len());
        for turn in &interaction.turns {
            let customer = self.customer.vectorize(&turn.customer.utterance);
            let (speech, location) = match &previous {
                Some((speech, location)) => (speech, *location),
                None => (&empty, 0),
            };
            let input = TurnInput {
                previous_shopkeeper_speech: speech,
                previous_shopkeeper_location: location,
                spatial_formation: turn.customer.formation.index(),
                state_target: turn.customer.target.index(),
                customer_speech: &customer,
                customer_location: turn.customer.location.index(),
            };
            let encoded = layout.encode(&input).map_err(|e| {
                TrainError::Data(format!(
                    "interaction {}, turn {}: {e}",
                    interaction.id, turn.index
                ))
            })?;
            let mut indices = encoded.indices().to_vec();
            if previous.is_none() {
                // s₋₁ is all zeros: drop the placeholder location bit (the block after the
                // shopkeeper words).
                let placeholder = self.shopkeeper.len() as u32;
                indices.retain(|&i| i != placeholder);
            }
            out.push(indices);
            previous = Some((
                self.shopkeeper.vectorize(&turn.shopkeeper.utterance),
                turn.shopkeeper.location.index(),
            ));
        }
        Ok(out)
    }
}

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

/// The cache file of a system's clustering in a data folder.
/// COREQA is not clustered; its name is the baseline's file, which it never reads.
pub fn cluster_cache(data: &Path, system: System, linkage: Linkage) -> PathBuf {
    let symbols = match system {
        System::Proposed => "symbols",
        System::Baseline | System::Coreqa | System::CoreqaRetrieve => "no_symbols",
    };
    data.join(match linkage {
        Linkage::Every => format!("speech_clusters_{symbols}.csv"),
        Linkage::Distinct => format!("speech_clusters_{symbols}_distinct.csv"),
    })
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

/// How the training targets are formed: the speech clustering's linkage and the camera target.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Targets {
    pub linkage: Linkage,
    pub camera_target: CameraTarget,
}

impl Targets {
    /// The targets `config` asks for.
    pub fn of(config: &super::TrainConfig) -> Targets {
        Targets { linkage: config.linkage, camera_target: config.camera_target }
    }
}

/// Prepares `dataset` for `system` on `fold`. `cache`: a clusters file to reuse or write.
pub fn prepare(
    dataset: &Dataset,
    system: System,
    fold: Fold,
    cache: Option<&Path>,
    targets: Targets,
    progress: &dyn Progress,
) -> Result<Prepared, TrainError> {
    let Targets { linkage, camera_target } = targets;
    let database_of = database_positions(dataset)?;
    let training: Vec<&Interaction> = dataset
        .interactions
        .iter()
        .zip(&database_of)
        .filter(|(_, d)| fold.train.contains(d))
        .map(|(i, _)| i)
        .collect();
    if training.is_empty() {
        return Err(TrainError::Data(format!("fold {} has no training interactions", fold.index)));
    }
    let facts: Vec<DatabaseFacts> = if system.generates() {
        dataset.databases.iter().map(DatabaseFacts::new).collect()
    } else {
        Vec::new()
    };
    let vocabularies = match system {
        System::Coreqa => Vocabularies::build_with_authors_words(&training, &facts),
        System::CoreqaRetrieve => Vocabularies::build_with_words(&training),
        System::Proposed | System::Baseline => Vocabularies::build(&training),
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
        cluster_labels(&texts, &medoid_texts, silent, system, cache, linkage, progress)?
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

fn cluster_labels(
    texts: &[String],
    medoid_texts: &[String],
    silent: usize,
    system: System,
    cache: Option<&Path>,
    linkage: Linkage,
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
    let config = match system {
        System::Proposed => ClusteringConfig::default(),
        System::Baseline | System::Coreqa | System::CoreqaRetrieve => {
            ClusteringConfig::without_symbols()
        }
    };
    let config = ClusteringConfig { linkage, ..config };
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
