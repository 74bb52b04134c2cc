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
//! | `coreqa-lr` | 3e-4 | 1e-4 (`CoreqaBased`'s Adam) |
//! | `has-information` | Eq. (1), Σ cᵢ aⱼ Hᵢⱼ | the paper run's Σ aⱼ Hᵢⱼ (a bug fixed in c296750) |
//!
//! Not switchable yet (documented in the README's reproduction section): the 10-turn input
//! window (`inputSeqLen = 10`), batches of turns instead of interactions, a single target
//! camera, lemmas instead of stems, vocabularies from all 11 databases, and the authors'
//! COREQA network (no teacher forcing, three one-hot BiGRUs).

use super::Settings;
use crate::nets::{Encoding, HasInformation, System};
use crate::train::{Keep, Order};

/// The authors' learning rate for COREQA.
pub const AUTHORS_COREQA_LEARNING_RATE: f64 = 1e-4;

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
        let coreqa = System::Coreqa.name().to_owned();
        if authors {
            settings.learning_rate_of.insert(coreqa, AUTHORS_COREQA_LEARNING_RATE);
        } else {
            settings.learning_rate_of.remove(&coreqa);
        }
    }
}

/// The departures from ours that `settings` switch on, by name.
pub fn departures(settings: &Settings) -> Vec<&'static str> {
    let mut on = Vec::new();
    if settings.train.keep == Keep::Last {
        on.push("keep=last");
    }
    if settings.train.encoding == Encoding::Sum {
        on.push("encoding=sum");
    }
    if settings.train.order == Order::Fixed {
        on.push("order=fixed");
    }
    if settings.train.has_information == HasInformation::Unweighted {
        on.push("has-information=unweighted");
    }
    if settings.learning_rate_of.get(System::Coreqa.name()) == Some(&AUTHORS_COREQA_LEARNING_RATE) {
        on.push("coreqa-lr=1e-4");
    }
    on
}

/// "ours", "authors" (every switch on) or the departures switched on, e.g. "ours +
/// keep=last".
pub fn describe(settings: &Settings) -> String {
    let on = departures(settings);
    match on.len() {
        0 => Protocol::Ours.name().to_owned(),
        5 => Protocol::Authors.name().to_owned(),
        _ => format!("ours + {}", on.join(" + ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_and_single_departures_are_named() {
        let ours = Settings::paper();
        assert_eq!(ours.protocol(), "ours");
        let authors = Settings::paper().with_protocol(Protocol::Authors);
        assert_eq!(authors.protocol(), "authors");
        assert_eq!(authors.train_config(System::Coreqa).learning_rate, 1e-4);
        assert_eq!(authors.train_config(System::Proposed).learning_rate, 3e-4);
        assert_eq!(authors.train_config(System::Proposed).keep, Keep::Last);
        assert_eq!(authors.train.has_information, HasInformation::Unweighted);
        let mut one = Settings::paper();
        one.train.encoding = Encoding::Sum;
        assert_eq!(one.protocol(), "ours + encoding=sum");
        assert_eq!(authors.with_protocol(Protocol::Ours), Settings::paper());
    }
}
