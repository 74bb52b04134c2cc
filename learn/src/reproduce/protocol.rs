//! The two protocols a reproduction can follow, and each departure between them as its own
//! switch (issue 18). *Ours* is the paper's text plus model selection on the validation
//! database; *authors* is what the authors' code (`MalcolmDoering/DatabaseLearning` at
//! c296750: `actionPrediction18.py`, `learning4.py`, `analysis8.py`) does where our data
//! allows. Every switch is a field of [`Settings`] (and so of `settings.json`), so an ablation
//! turns one on at a time.
//!
//! | departure | ours | authors' code |
//! |---|---|---|
//! | `keep` | lowest validation loss | epoch 300 (the evaluation file's epoch; validation only logged) |
//! | `encoding` | GRU layers concatenated (paper) | summed (`input_encoding[0] + input_encoding[1]`) |
//! | `order` | seeded shuffle, length-bucketed | fixed data order (`randomizeTrainingBatches = False`) |
//! | `coreqa-lr` | the retrieve extension at 3e-4 | 1e-4 (`CoreqaBased`'s Adam; the authors' COREQA always trains at it) |
//! | `has-information` | Eq. (1), Σ cᵢ aⱼ Hᵢⱼ | the paper run's Σ aⱼ Hᵢⱼ (a bug fixed in c296750) |
//! | `window` | the whole interaction so far, batches of 8 interactions | the last 10 turns, front-padded (`inputSeqLen = 10`), batches of 64 turns (the paper run's `batchSize`) |
//! | `camera-target` | every camera the utterance mentions | the one mentioned most often (`datapreprocessing2_dbl.py`) |
//! | `vocabularies` | counted over the fold's training databases | over all 11 databases (`datapreprocessing2_dbl.py` vectorises before any fold is drawn) |
//! | `words` | Snowball stems (the paper's "stemmed") | WordNet noun lemmas (`utterancevectorizer.py`: `WordNetLemmatizer().lemmatize(t)`), for the bag of words and the speech clustering |
//! | `gru` | PyTorch's GRU equations, Glorot per weight, zero biases | TensorFlow 1's `GRUCell`: reset before `W_hn`, gate biases starting at 1, Glorot over `[x; h]` kernels |
//!
//! The authors' COREQA network is its own system (`coreqa`, `nets::coreqa_based`), beside the
//! retrieve extension (`coreqa-retrieve`).

use super::Settings;
use crate::nets::{Encoding, GruCell, HasInformation, System};
use crate::text::WordForm;
use crate::train::{CameraTarget, Keep, Order, VocabularySource};

/// The authors' learning rate for COREQA.
pub const AUTHORS_COREQA_LEARNING_RATE: f64 = 1e-4;

/// The authors' input window in turns (`inputSeqLen`).
pub const AUTHORS_WINDOW: usize = 10;

/// The batch size of the run behind the paper, in turns (`batchSize`, log
/// `2020-01-22_20-34-26`).
pub const AUTHORS_BATCH_TURNS: usize = 64;

/// Our batch size, in interactions.
pub const OUR_BATCH_INTERACTIONS: usize = 8;

/// A preset: every departure off, or every switchable one on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Protocol {
    Ours,
    Authors,
}

impl Protocol {
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Ours => "ours",
            Protocol::Authors => "authors",
        }
    }

    pub fn from_name(name: &str) -> Option<Protocol> {
        match name {
            "ours" | "paper" => Some(Protocol::Ours),
            "authors" => Some(Protocol::Authors),
            _ => None,
        }
    }

    /// Sets every switch of the protocol on `settings` (other fields are left alone).
    pub fn apply(self, settings: &mut Settings) {
        let authors = self == Protocol::Authors;
        settings.train.keep = if authors { Keep::Last } else { Keep::LowestValidation };
        settings.train.encoding = if authors { Encoding::Sum } else { Encoding::Concatenate };
        settings.train.order = if authors { Order::Fixed } else { Order::Shuffled };
        settings.train.has_information =
            if authors { HasInformation::Unweighted } else { HasInformation::Equation1 };
        settings.train.window = authors.then_some(AUTHORS_WINDOW);
        settings.train.batch_size =
            if authors { AUTHORS_BATCH_TURNS } else { OUR_BATCH_INTERACTIONS };
        settings.train.camera_target =
            if authors { CameraTarget::MostFrequent } else { CameraTarget::Every };
        settings.train.vocabularies =
            if authors { VocabularySource::All } else { VocabularySource::Training };
        settings.train.words = if authors { WordForm::Lemma } else { WordForm::Stem };
        settings.train.gru = if authors { GruCell::TensorFlow } else { GruCell::Torch };
        let coreqa = System::Coreqa.name().to_owned();
        if authors {
            settings.learning_rate_of.insert(coreqa, AUTHORS_COREQA_LEARNING_RATE);
        } else {
            settings.learning_rate_of.remove(&coreqa);
        }
    }
}

/// The departures from ours that `settings` switch on, by name.
pub fn departures(settings: &Settings) -> Vec<String> {
    let mut on: Vec<String> = Vec::new();
    if settings.train.keep == Keep::Last {
        on.push("keep=last".to_owned());
    }
    if settings.train.encoding == Encoding::Sum {
        on.push("encoding=sum".to_owned());
    }
    if settings.train.order == Order::Fixed {
        on.push("order=fixed".to_owned());
    }
    if settings.train.has_information == HasInformation::Unweighted {
        on.push("has-information=unweighted".to_owned());
    }
    if settings.learning_rate_of.get(System::Coreqa.name()) == Some(&AUTHORS_COREQA_LEARNING_RATE) {
        on.push("coreqa-lr=1e-4".to_owned());
    }
    if settings.train.camera_target == CameraTarget::MostFrequent {
        on.push("camera-target=most-frequent".to_owned());
    }
    if settings.train.vocabularies == VocabularySource::All {
        on.push("vocabularies=all".to_owned());
    }
    if settings.train.words == WordForm::Lemma {
        on.push("words=lemma".to_owned());
    }
    if settings.train.gru == GruCell::TensorFlow {
        on.push("gru=tensorflow".to_owned());
    }
    if let Some(w) = settings.train.window {
        on.push(format!("window={w} (batches of {} turns)", settings.train.batch_size));
    } else if settings.train.batch_size != OUR_BATCH_INTERACTIONS {
        on.push(format!("batch={} interactions", settings.train.batch_size));
    }
    on
}

/// Whether every switch is at the authors' value.
fn all_authors(settings: &Settings) -> bool {
    let mut authors = settings.clone();
    Protocol::Authors.apply(&mut authors);
    authors.train == settings.train && authors.learning_rate_of == settings.learning_rate_of
}

/// "ours", "authors" (every switch on) or the departures switched on, e.g. "ours +
/// keep=last".
pub fn describe(settings: &Settings) -> String {
    let on = departures(settings);
    if on.is_empty() {
        Protocol::Ours.name().to_owned()
    } else if all_authors(settings) {
        Protocol::Authors.name().to_owned()
    } else {
        format!("ours + {}", on.join(" + "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// README command 1's reproduction: every system, the authors' COREQA included, trains
    /// 6 epochs (after one epoch that COREQA was silent on every turn); at 1e-3, the authors'
    /// COREQA at its own 1e-4, which `--protocol ours` keeps too.
    #[test]
    fn the_quick_reproduction_trains_every_system_six_epochs() {
        let quick = Settings::quick();
        assert_eq!(quick.folds, vec![0, 1]);
        for system in System::ALL {
            let config = quick.train_config(system);
            let rate = if system == System::Coreqa { 1e-4 } else { 1e-3 };
            assert_eq!((config.epochs, config.learning_rate), (6, rate), "{}", system.name());
        }
        let mut ours = Settings::quick();
        Protocol::Ours.apply(&mut ours);
        assert_eq!(ours, quick, "--quick is already our protocol");
    }

    #[test]
    fn presets_and_single_departures_are_named() {
        let ours = Settings::paper();
        assert_eq!(ours.protocol(), "ours");
        let authors = Settings::paper().with_protocol(Protocol::Authors);
        assert_eq!(authors.protocol(), "authors");
        assert_eq!(authors.train_config(System::CoreqaRetrieve).learning_rate, 1e-4);
        assert_eq!(authors.train_config(System::Coreqa).learning_rate, 1e-4);
        assert_eq!(Settings::paper().train_config(System::CoreqaRetrieve).learning_rate, 3e-4);
        assert_eq!(Settings::paper().train_config(System::Coreqa).learning_rate, 1e-4);
        assert_eq!(Settings::paper().train_config(System::CoreqaRetrieve).workers, 1);
        assert_eq!(authors.train_config(System::Proposed).learning_rate, 3e-4);
        assert_eq!(authors.train_config(System::Proposed).keep, Keep::Last);
        assert_eq!(authors.train.has_information, HasInformation::Unweighted);
        assert_eq!((authors.train.window, authors.train.batch_size), (Some(10), 64));
        assert_eq!(authors.train.camera_target, CameraTarget::MostFrequent);
        let mut camera = Settings::paper();
        camera.train.camera_target = CameraTarget::MostFrequent;
        assert_eq!(camera.protocol(), "ours + camera-target=most-frequent");
        assert_eq!(authors.train.vocabularies, VocabularySource::All);
        let mut vocabularies = Settings::paper();
        vocabularies.train.vocabularies = VocabularySource::All;
        assert_eq!(vocabularies.protocol(), "ours + vocabularies=all");
        assert_eq!(authors.train.words, WordForm::Lemma);
        let mut lemmas = Settings::paper();
        lemmas.train.words = WordForm::Lemma;
        assert_eq!(lemmas.protocol(), "ours + words=lemma");
        assert_eq!(authors.train.gru, GruCell::TensorFlow);
        let mut cell = Settings::paper();
        cell.train.gru = GruCell::TensorFlow;
        assert_eq!(cell.protocol(), "ours + gru=tensorflow");
        let mut window = Settings::paper();
        window.train.window = Some(10);
        window.train.batch_size = 64;
        assert_eq!(window.protocol(), "ours + window=10 (batches of 64 turns)");
        let mut one = Settings::paper();
        one.train.encoding = Encoding::Sum;
        assert_eq!(one.protocol(), "ours + encoding=sum");
        assert_eq!(authors.with_protocol(Protocol::Ours), Settings::paper());
    }
}
