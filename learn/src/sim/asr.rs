//! Speech-recognition noise on customer utterances (paper §3.1.4): of utterances
//! recorded like the human-human data, 53 % were recognised correctly, 30 % had
//! minor errors ("can it should video") and 17 % were complete nonsense. Every
//! customer utterance becomes an ASR transcript (lower case, no punctuation) and
//! draws its kind from those rates with the interaction's seeded generator.

use rand::Rng;
use rand::seq::IndexedRandom;
use serde::{Deserialize, Serialize};

use crate::sim::action::coded_enum;

coded_enum! {
    /// What the recogniser did to an utterance.
    pub enum AsrKind ("ASR kind") {
        Correct => "correct", "correctly recognised";
        Minor => "minor", "minor errors";
        Nonsense => "nonsense", "complete nonsense";
    }
}

/// The recogniser's error rates; they must sum to 1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AsrModel {
    pub correct: f64,
    pub minor: f64,
    pub nonsense: f64,
}

impl AsrModel {
    /// The paper's figures (§3.1.4, from Liu et al. [29]).
    pub const PAPER: AsrModel = AsrModel { correct: 0.53, minor: 0.30, nonsense: 0.17 };

    /// A recogniser that never errs (for tests and for resources that are
    /// already ASR output).
    pub const PERFECT: AsrModel = AsrModel { correct: 1.0, minor: 0.0, nonsense: 0.0 };

    /// Whether the rates are non-negative and sum to 1.
    pub fn is_valid(&self) -> bool {
        let rates = [self.correct, self.minor, self.nonsense];
        rates.iter().all(|r| (0.0..=1.0).contains(r))
            && (rates.iter().sum::<f64>() - 1.0).abs() < 1e-9
    }

    /// What the recogniser hears when a customer says `text`.
    pub fn transcribe<R: Rng>(&self, text: &str, rng: &mut R) -> (String, AsrKind) {
        let clean = transcript(text);
        let draw: f64 = rng.random();
        if draw < self.correct || clean.is_empty() {
            (clean, AsrKind::Correct)
        } else if draw < self.correct + self.minor {
            (minor_errors(&clean, rng), AsrKind::Minor)
        } else {
            (nonsense(&clean, rng), AsrKind::Nonsense)
        }
    }
}

/// The transcript a recogniser prints: words only, lower case but for "I".
pub fn transcript(text: &str) -> String {
    let spaced: String =
        text.chars().map(|c| if c.is_alphanumeric() || c == '\'' { c } else { ' ' }).collect();
    let words: Vec<String> = spaced
        .split_whitespace()
        .map(|w| w.trim_matches('\''))
        .filter(|w| !w.is_empty())
        .map(|w| {
            let lower = w.to_lowercase();
            if lower == "i" || lower.starts_with("i'") {
                format!("I{}", &lower[1..])
            } else {
                lower
            }
        })
        .collect();
    words.join(" ")
}

/// Words a recogniser confuses with similar-sounding ones.
const CONFUSIONS: &[(&str, &[&str])] = &[
    ("shoot", &["should", "shoe"]),
    ("zoom", &["zoo", "room", "soon"]),
    ("weigh", &["way", "wait"]),
    ("weight", &["wait", "eight"]),
    ("heavy", &["have a", "happy"]),
    ("price", &["prize", "prices", "rice"]),
    ("cost", &["coast", "cast"]),
    ("costs", &["coasts", "cost"]),
    ("camera", &["cameras", "cameron", "comer"]),
    ("cameras", &["camera", "cameras's"]),
    ("lens", &["lands", "lenses", "lance"]),
    ("sensor", &["census", "center", "sense"]),
    ("size", &["sighs", "ice", "sides"]),
    ("iso", &["ice so", "i so", "isis"]),
    ("megapixels", &["mega pixels", "make a pixel"]),
    ("megapixel", &["mega pixel", "make a pixel"]),
    ("pixels", &["pickles", "pixel"]),
    ("resolution", &["revolution", "resolutions"]),
    ("exposure", &["exposer", "composure"]),
    ("exposures", &["exposers", "exposure"]),
    ("autofocus", &["auto focus", "photo focus"]),
    ("focus", &["folks", "focused"]),
    ("points", &["point", "pints"]),
    ("preset", &["pre set", "present"]),
    ("modes", &["mods", "moods", "nodes"]),
    ("mode", &["mood", "road"]),
    ("effects", &["affects", "effect"]),
    ("filters", &["filter", "fillers"]),
    ("color", &["collar", "colour"]),
    ("colors", &["collars", "callers"]),
    ("optical", &["optic all", "topical"]),
    ("manual", &["mineral", "menu all"]),
    ("settings", &["setting", "set things"]),
    ("shutter", &["shudder", "shorter"]),
    ("long", &["lung", "along"]),
    ("light", &["like", "lite", "flight"]),
    ("night", &["knight", "nice"]),
    ("travel", &["trouble", "gravel"]),
    ("video", &["radio", "videos"]),
    ("pictures", &["picture", "pitchers"]),
    ("photos", &["photo", "photo's"]),
    ("kids", &["kits", "kid"]),
    ("compact", &["contact", "come pact"]),
    ("model", &["marvel", "muddle"]),
    ("type", &["tight", "tie"]),
    ("kind", &["kinda", "find"]),
    ("much", &["match", "such"]),
    ("many", &["mini", "money"]),
    ("does", &["this", "das"]),
    ("have", &["half", "has"]),
    ("has", &["is", "haze"]),
    ("can", &["can't", "could"]),
    ("it", &["at", "its"]),
    ("it's", &["its", "is"]),
    ("is", &["his", "as"]),
    ("this", &["the", "these"]),
    ("the", &["a", "that"]),
    ("a", &["the", "uh"]),
    ("and", &["in", "an"]),
    ("for", &["four", "far"]),
    ("to", &["two", "too"]),
    ("you", &["u", "your"]),
    ("what", &["one", "what's"]),
    ("what's", &["what", "watts"]),
    ("how", &["now", "wow"]),
    ("there", &["their", "they're"]),
    ("thanks", &["tanks", "thank"]),
    ("thank", &["think", "tank"]),
    ("great", &["grade", "grape"]),
    ("good", &["could", "goods"]),
    ("okay", &["ok", "hey"]),
    ("nice", &["ice", "mice"]),
    ("cool", &["call", "school"]),
    ("wow", &["well", "how"]),
    ("really", &["rarely", "rally"]),
    ("looking", &["cooking", "locking"]),
    ("need", &["knead", "neat"]),
    ("want", &["what", "won't"]),
    ("something", &["some thing", "somethin"]),
    ("buy", &["by", "bye"]),
    ("expensive", &["expansive", "extensive"]),
    ("cheap", &["cheep", "sheep"]),
    ("hi", &["high", "hey"]),
    ("hello", &["hallo", "yellow"]),
    ("excuse", &["skews", "cues"]),
    ("help", &["health", "held"]),
];

/// Words of no particular meaning that nonsense transcripts are made of.
const NOISE: &[&str] = &[
    "colorado", "census", "ice", "bowl", "phone", "tuesday", "rice", "nation", "pillow", "mister",
    "garden", "lemon", "station", "tiger", "button", "salad", "morning", "corner", "river",
    "candle", "pocket", "bus", "sister", "window", "monday", "paper", "sugar", "ticket", "island",
    "pizza", "hotel", "dinner", "yellow", "rocket", "chicken", "ocean", "market", "doctor",
    "silver", "music", "the", "a", "and", "is", "it", "of", "in", "on", "for", "with", "so",
    "that", "what", "oh", "yeah", "um", "like", "just", "was", "you", "they", "we", "her", "his",
    "there", "then", "now", "up", "out", "down", "go", "going", "got", "see", "say", "said",
    "know", "think", "make",
];

fn confusion(word: &str) -> Option<&'static [&'static str]> {
    let lower = word.to_lowercase();
    CONFUSIONS.iter().find(|(w, _)| *w == lower).map(|(_, alts)| *alts)
}

/// One or two word-level slips, each a sound-alike substitution where the
/// lexicon knows one, otherwise a dropped, split or plural-flipped word.
fn minor_errors<R: Rng>(clean: &str, rng: &mut R) -> String {
    let mut words: Vec<String> = clean.split(' ').map(str::to_owned).collect();
    let errors = if rng.random_bool(0.65) { 1 } else { 2 };
    for _ in 0..errors {
        let i = rng.random_range(0..words.len());
        let word = words[i].clone();
        if let Some(alts) = confusion(&word) {
            words[i] = alts.choose(rng).copied().unwrap_or("").to_owned();
        } else if words.len() > 3 && word.len() <= 3 {
            words.remove(i);
        } else if word.len() >= 8 {
            let at = word.char_indices().nth(word.chars().count() / 2).map_or(0, |(b, _)| b);
            words[i] = format!("{} {}", &word[..at], &word[at..]);
        } else if let Some(stem) = word.strip_suffix('s') {
            words[i] = stem.to_owned();
        } else {
            words[i] = format!("{word}s");
        }
    }
    let heard = words.join(" ").split_whitespace().collect::<Vec<_>>().join(" ");
    if heard == clean || heard.is_empty() {
        // Every slip undid itself: mishear the plural of the last word instead.
        let last = clean.rsplit(' ').next().unwrap_or(clean);
        let head = &clean[..clean.len() - last.len()];
        let misheard = match last.strip_suffix('s') {
            Some(stem) if !stem.is_empty() => stem.to_owned(),
            _ => format!("{last}s"),
        };
        return format!("{head}{misheard}");
    }
    heard
}

/// Words that sound like speech but carry almost nothing of the utterance.
fn nonsense<R: Rng>(clean: &str, rng: &mut R) -> String {
    let original: Vec<&str> = clean.split(' ').collect();
    let length = (original.len() as i64 + rng.random_range(-2..=1)).clamp(1, 14) as usize;
    let mut words = Vec::with_capacity(length);
    let mut noisy = false;
    for j in 0..length {
        let keep = original.get(j).filter(|_| rng.random_bool(0.3));
        let word = match keep {
            Some(w) => confusion(w).and_then(|alts| alts.choose(rng).copied()).unwrap_or(w),
            None => {
                noisy = true;
                NOISE.choose(rng).copied().unwrap_or("um")
            }
        };
        words.push(word);
    }
    if !noisy {
        // Nothing but (misheard) words of the utterance is not nonsense yet.
        let at = rng.random_range(0..words.len());
        words[at] = NOISE.choose(rng).copied().unwrap_or("um");
    }
    let heard = words.join(" ");
    if heard == clean { format!("{heard} {}", NOISE[0]) } else { heard }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn transcripts_drop_punctuation_and_case() {
        assert_eq!(
            transcript("Hi! Can it shoot video? I'm curious."),
            "hi can it shoot video I'm curious"
        );
        assert_eq!(transcript("  ...  "), "");
    }

    #[test]
    fn rates_follow_the_model_and_errors_change_the_text() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let text = "How much does this camera weigh?";
        let mut counts = [0usize; 3];
        let n = 20_000;
        for _ in 0..n {
            let (heard, kind) = AsrModel::PAPER.transcribe(text, &mut rng);
            counts[kind.index()] += 1;
            match kind {
                AsrKind::Correct => assert_eq!(heard, "how much does this camera weigh"),
                _ => assert_ne!(heard, "how much does this camera weigh", "{kind}"),
            }
            assert!(!heard.is_empty());
        }
        let rate = |k: usize| counts[k] as f64 / n as f64;
        assert!((rate(0) - 0.53).abs() < 0.015, "{counts:?}");
        assert!((rate(1) - 0.30).abs() < 0.015, "{counts:?}");
        assert!((rate(2) - 0.17).abs() < 0.015, "{counts:?}");
    }

    #[test]
    fn one_word_utterances_are_misheard_too() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..200 {
            let heard = minor_errors("hmm", &mut rng);
            assert_ne!(heard, "hmm");
            assert!(!heard.is_empty());
        }
        assert!(AsrModel::PAPER.is_valid());
        assert!(!AsrModel { correct: 0.5, minor: 0.3, nonsense: 0.1 }.is_valid());
    }
}
