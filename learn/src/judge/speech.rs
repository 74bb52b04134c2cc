//! Reading a shopkeeper utterance the way an evaluator does: which social act it is (silence,
//! greeting, offer of help, "I don't know", information), which attributes it talks about,
//! which database values it states, and whether it is malformed (an empty slot where a value
//! should be, degenerate word repetition). Only the text is read, so every system is read alike.

use std::collections::HashMap;

use crate::matching::{Matcher, Mention};
use crate::shop::{Attribute, Database};
use crate::sim::utterances::forms::Form;
use crate::text::match_tokens;

/// Every form of `learn::sim::utterances::forms`, the loose ways people say a value.
const FORMS: [Form; 13] = [
    Form::A,
    Form::And,
    Form::Reordered,
    Form::Including,
    Form::SuchAs,
    Form::Like,
    Form::Count,
    Form::Bare,
    Form::Short,
    Form::Dollars,
    Form::Number,
    Form::Model,
    Form::Adjective,
];

/// The ways `value` (of `attribute`) may be said, as match tokens: as written, and rewritten by
/// one or two forms ("$350", "350 dollars", "9 scene modes", "ISO 100-6400", "EOS R6").
pub fn renderings(attribute: Attribute, value: &str) -> Vec<Vec<String>> {
    let mut texts = vec![value.to_owned()];
    for f in FORMS {
        if let Some(once) = f.apply(attribute, value) {
            for g in FORMS {
                if let Some(twice) = g.apply(attribute, &once) {
                    texts.push(twice);
                }
            }
            texts.push(once);
        }
    }
    let mut out: Vec<Vec<String>> = texts.iter().map(|t| comparable(&match_tokens(t))).collect();
    // Without the noun every value of the column repeats ("100 to 6400" for "100 to 6400 ISO").
    out.push(comparable(&crate::matching::value_tokens(attribute, value)));
    out.retain(|t| !t.is_empty());
    out.sort();
    out.dedup();
    out
}

/// Tokens as compared with values: a period glued to a word by the tokeniser ("zv 1." at a
/// sentence end) is dropped.
fn comparable(tokens: &[String]) -> Vec<String> {
    tokens
        .iter()
        .map(|t| if t.len() > 1 { t.trim_end_matches('.').to_owned() } else { t.clone() })
        .collect()
}

/// Whether `tokens` contain one of `renderings` (of [`renderings`]).
pub fn says(tokens: &[String], renderings: &[Vec<String>]) -> bool {
    said_at(tokens, renderings).is_some()
}

/// Where `tokens` contain one of `renderings`: the token range of the first, longest one.
pub fn said_at(tokens: &[String], renderings: &[Vec<String>]) -> Option<(usize, usize)> {
    let tokens = comparable(tokens);
    let mut best: Option<(usize, usize)> = None;
    for r in renderings.iter().filter(|r| !r.is_empty()) {
        if let Some(start) = tokens.windows(r.len()).position(|w| w == r.as_slice())
            && best.is_none_or(|(s, e)| r.len() > e - s)
        {
            best = Some((start, start + r.len()));
        }
    }
    best
}

/// The social act of an utterance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Act {
    Silent,
    /// A greeting; `salutation` when it says hello (rather than only offering help).
    Greeting {
        salutation: bool,
    },
    /// "Let me know if you need anything", "you're welcome", "I'll be at the counter".
    LetMeKnow,
    /// "I'm sorry, I don't have that information".
    NotSure,
    /// Talks about product attributes (or has an empty slot where a value belongs).
    Information,
    /// None of the above.
    Unrecognised,
}

/// What an utterance says, as far as the judge can tell.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    pub act: Act,
    pub tokens: Vec<String>,
    /// Attributes named by their words ("priced", "megapixels", "zoom", a brand name…)
    /// outside the stated values.
    pub cues: Vec<Attribute>,
    /// Database values found by the paper's approximate string matching.
    pub mentions: Vec<Mention>,
    /// A gap where a value belongs ("it has ." or the authors' "it has  .").
    pub empty_slot: bool,
    /// Degenerate repetition (COREQA's word-by-word failure mode).
    pub word_repetition: bool,
}

impl Reading {
    /// Attributes the utterance is about: its cues and the attributes of its mentions.
    pub fn topics(&self) -> Vec<Attribute> {
        let mut topics = self.cues.clone();
        for m in &self.mentions {
            if !topics.contains(&m.cell.attribute) {
                topics.push(m.cell.attribute);
            }
        }
        topics.sort();
        topics
    }
}

/// Attribute cue words and phrases (token sequences of [`match_tokens`]). They name the
/// attribute or its unit, so a wrong value ("it is priced at $3500") still shows its topic.
const CUES: [(Attribute, &[&str]); 15] = [
    (Attribute::CameraId, &[]),
    (
        Attribute::CameraName,
        &[
            "canon",
            "nikon",
            "sony",
            "fujifilm",
            "fuji",
            "olympus",
            "panasonic",
            "lumix",
            "pentax",
            "leica",
            "gopro",
            "kodak",
            "ricoh",
            "sigma",
            "hasselblad",
        ],
    ),
    (
        Attribute::CameraType,
        &[
            "mirrorless",
            "dslr",
            "compact",
            "point and shoot",
            "interchangeable",
            "interchangable",
            "bridge camera",
            "action camera",
            "rangefinder",
            "kind of camera",
            "type of camera",
        ],
    ),
    (
        Attribute::Color,
        &[
            "color", "colors", "colour", "colours", "black", "white", "silver", "red", "blue",
            "gray", "grey", "brown", "pink", "gold", "green", "orange", "yellow", "purple",
        ],
    ),
    (Attribute::Weight, &["weigh", "weighs", "weight", "grams", "heavy", "ounces"]),
    (Attribute::PresetModes, &["preset", "presets", "scene modes", "scene mode"]),
    (Attribute::Effects, &["effect", "effects", "filter", "filters"]),
    (Attribute::Price, &["price", "priced", "cost", "costs", "$", "dollars", "expensive"]),
    (Attribute::Resolution, &["resolution", "megapixel", "megapixels", "mp"]),
    (Attribute::OpticalZoom, &["zoom"]),
    (Attribute::Settings, &["manual", "automatic"]),
    (Attribute::AutofocusPoints, &["autofocus", "focus points", "af points"]),
    (
        Attribute::SensorSize,
        &[
            "sensor size",
            "size of the sensor",
            "sensor is",
            "sensor on",
            "cmos",
            "aps c",
            "full frame",
            "four thirds",
            "inch sensor",
        ],
    ),
    (Attribute::Iso, &["iso"]),
    (
        Attribute::LongExposure,
        &["long exposure", "long exposures", "exposure time", "bulb", "seconds", "shutter"],
    ),
];

/// Phrases of "I don't have that information".
const NOT_SURE: [&str; 18] = [
    "don't have",
    "do not have",
    "can't tell",
    "don't know",
    "do not know",
    "don't actually know",
    "not sure",
    "not known",
    "no information",
    "unknown",
    "not available",
    "unfortunately",
    "isn't listed",
    "not listed",
    "not something i know",
    "i'm afraid",
    "no idea",
    "can't say",
];

/// Phrases of "let me know if you need anything" (and answers to thanks).
const LET_ME_KNOW: [&str; 17] = [
    "take your time",
    "no problem",
    "my pleasure",
    "anytime",
    "let me know",
    "feel free",
    "any question",
    "any questions",
    "any other question",
    "any more question",
    "if you need",
    "if you have any",
    "i'll be",
    "i will be",
    "i am here",
    "you're welcome",
    "service counter",
];

/// Salutations.
const SALUTATIONS: [&str; 8] = [
    "hello",
    "hi",
    "hey",
    "good morning",
    "good afternoon",
    "good evening",
    "welcome",
    "greetings",
];

/// Offers of help that answer a customer who addresses the shopkeeper.
const HELP: [&str; 8] = [
    "help you",
    "can i help",
    "may i help",
    "anything i can",
    "need any help",
    "can i do",
    "what would you like",
    "how can i",
];

/// Words that cannot end a statement: an empty slot where a copied value should be.
const FUNCTION_WORDS: [&str; 26] = [
    "a", "an", "the", "has", "have", "is", "are", "at", "of", "in", "with", "about", "costs",
    "weighs", "to", "and", "or", "its", "up", "for", "features", "offers", "by", "comes",
    "includes", "include",
];

/// Whether `tokens` contains `phrase` (tokenised) as a contiguous run. Phrases are tokenised
/// once and kept.
fn has_phrase(tokens: &[String], phrase: &'static str) -> bool {
    static TOKENISED: std::sync::Mutex<Option<HashMap<&'static str, Vec<String>>>> =
        std::sync::Mutex::new(None);
    let words = {
        let mut cache = TOKENISED.lock().unwrap_or_else(|e| e.into_inner());
        cache
            .get_or_insert_with(HashMap::new)
            .entry(phrase)
            .or_insert_with(|| match_tokens(phrase))
            .clone()
    };
    !words.is_empty() && tokens.windows(words.len()).any(|w| w == words.as_slice())
}

/// Whether `text` (lower-cased, spaces normalised) contains `phrase` at word boundaries.
fn has_text(text: &str, phrase: &str) -> bool {
    let padded = format!(" {text} ");
    padded.contains(&format!(" {phrase} "))
}

fn is_punctuation(token: &str) -> bool {
    token.chars().all(|c| c.is_ascii_punctuation())
}

/// Degenerate repetition: a token three times in a row, two immediate duplicates, or a run of
/// three punctuation tokens. A single duplicate ("lens camera camera", where a copied value
/// ends in the template's next word) is the proposed system's copy artefact, not repetition.
pub fn word_repetition(tokens: &[String]) -> bool {
    let triple = tokens.windows(3).any(|w| w[0] == w[1] && w[1] == w[2]);
    let duplicates = tokens.windows(2).filter(|w| w[0] == w[1] && !is_punctuation(&w[0])).count();
    let punctuation_run = tokens.windows(3).any(|w| w.iter().all(|t| is_punctuation(t)));
    triple || duplicates >= 2 || punctuation_run
}

/// A function word followed by a sentence mark (`.`, `,`, `!`, `?`, `;`, `:`) or the end of
/// the utterance, or a double space inside the utterance (the authors' decoder leaves one where
/// it copied an empty cell: "it has  .").
/// Words inside a stated database value (`mentions`) never count: a value may end in any word.
pub fn empty_slot(utterance: &str, tokens: &[String], mentions: &[Mention]) -> bool {
    if utterance.trim().contains("  ") {
        return true;
    }
    let words: Vec<&str> = tokens.iter().map(String::as_str).collect();
    let stop = |t: &str| matches!(t, "." | "," | "!" | "?" | ";" | ":" | "...");
    let in_value = |i: usize| mentions.iter().any(|m| (m.start..m.end).contains(&i));
    words.iter().enumerate().any(|(i, w)| {
        FUNCTION_WORDS.contains(w) && !in_value(i) && words.get(i + 1).is_none_or(|next| stop(next))
    })
}

/// The attributes whose cue words occur in `tokens` outside the stated values (`mentions`):
/// "mirrorless" inside a camera's name is not a claim about its type.
pub fn cues(tokens: &[String], mentions: &[Mention]) -> Vec<Attribute> {
    let outside: Vec<Vec<String>> = {
        let mut runs = vec![Vec::new()];
        for (i, t) in tokens.iter().enumerate() {
            if mentions.iter().any(|m| (m.start..m.end).contains(&i)) {
                runs.push(Vec::new());
            } else {
                runs.last_mut().expect("one run").push(t.clone());
            }
        }
        runs
    };
    CUES.iter()
        .filter(|(_, phrases)| phrases.iter().any(|p| outside.iter().any(|run| has_phrase(run, p))))
        .map(|(a, _)| *a)
        .collect()
}

/// "Not really sure", "not quite sure", "not 100 sure": "not" and "sure" with at most two
/// words between them. The authors' simulator says NOT SURE as "I'm not really sure about
/// that." (`shopkeeper_utterance_templates.csv`), and their crowd workers hedge the same way.
fn hedged_sure(text: &str) -> bool {
    let words: Vec<&str> = text.split(' ').collect();
    words
        .iter()
        .enumerate()
        .any(|(i, w)| *w == "not" && words.iter().skip(i + 1).take(3).any(|w| *w == "sure"))
}

/// Reads `utterance` against `database` (whose values the string matching looks for).
pub fn read(utterance: &str, matcher: &Matcher) -> Reading {
    let tokens = match_tokens(utterance);
    // Phrases are looked for in the words alone: punctuation (but the apostrophe) is a space.
    let lower: String = utterance
        .to_lowercase()
        .replace('’', "'")
        .chars()
        .map(|c| if c.is_ascii_punctuation() && c != '\'' { ' ' } else { c })
        .collect();
    let text = lower.split_whitespace().collect::<Vec<_>>().join(" ");
    let mentions = if tokens.is_empty() { Vec::new() } else { matcher.find(&tokens) };
    let cues = cues(&tokens, &mentions);
    let empty_slot = empty_slot(utterance, &tokens, &mentions);
    let word_repetition = word_repetition(&tokens);
    let contains = |phrases: &[&str]| phrases.iter().any(|p| has_text(&text, p));
    // "You're welcome" answers thanks; it greets no one.
    let thanked = has_text(&text, "you're welcome") || has_text(&text, "you are welcome");
    let salutation =
        SALUTATIONS.iter().any(|p| has_phrase(&tokens, p) && !(thanked && *p == "welcome"));
    let act = if tokens.iter().all(|t| is_punctuation(t)) {
        Act::Silent
    } else if contains(&NOT_SURE) || has_phrase(&tokens, "n't have") || hedged_sure(&text) {
        Act::NotSure
    } else if !cues.is_empty() || !mentions.is_empty() {
        Act::Information
    } else if salutation {
        Act::Greeting { salutation }
    } else if contains(&LET_ME_KNOW) {
        Act::LetMeKnow
    } else if HELP.iter().any(|p| has_phrase(&tokens, p)) {
        Act::Greeting { salutation }
    } else if empty_slot {
        Act::Information
    } else {
        Act::Unrecognised
    };
    Reading { act, tokens, cues, mentions, empty_slot, word_repetition }
}

/// How close a stated value must be to the database's, in characters (normalised Levenshtein
/// similarity): the string matching tolerates whole-token edits ("manual and and" for "manual
/// and automatic settings"), an evaluator only small slips ("20.3 megapixel" for "20.3
/// megapixels").
pub const RECOGNISABLE: f64 = 0.8;

/// Whether `mention` states `value` (of the mention's attribute) recognisably.
pub fn recognisable(mention: &Mention, value: &str) -> bool {
    let expected = crate::matching::value_tokens(mention.cell.attribute, value).join(" ");
    strsim::normalized_levenshtein(&mention.text, &expected) >= RECOGNISABLE
}

/// Whether two database values say the same (case and spacing aside).
pub fn same_value(a: &str, b: &str) -> bool {
    let norm = |s: &str| s.to_lowercase().split_whitespace().collect::<Vec<_>>().join(" ");
    norm(a) == norm(b)
}

/// Convenience for tests and callers holding a database rather than a matcher.
pub fn read_with(utterance: &str, database: &Database) -> Reading {
    read(utterance, &Matcher::new(database))
}
