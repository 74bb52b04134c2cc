//! WordNet noun lemmas, as the authors' code reduced words for its bag-of-words vectors and its
//! speech clustering (`utterancevectorizer.py`: `WordNetLemmatizer().lemmatize(t).lower()` over
//! `nltk.word_tokenize`): NLTK 3.4.5's `lemmatize(word, pos='n')`, which is `min(_morphy(word,
//! 'n'), key=len)` or the word itself. `_morphy` looks the word up in the noun exceptions
//! (`noun.exc`) and, if it is there, keeps the word and its listed lemmas that are nouns;
//! otherwise it strips the noun suffixes once (`s`, `ses`, `ves`, `xes`, `zes`, `ches`, `shes`,
//! `men`, `ies`) and keeps the word and the results that are nouns (`index.noun`), and failing
//! that keeps stripping until some form is a noun or none is left. So "cameras" gives "camera",
//! but "has" gives "ha" and "does" "doe" — the authors' quirks, kept.
//!
//! The data is WordNet 3.0 (NLTK's corpus; Debian's `wordnet-base` installs the same files in
//! `/usr/share/wordnet`, `scripts/setup.sh` installs it); `SHOPKEEPER_WORDNET` names another
//! folder. Checked against NLTK 3.4.5 on that folder (`tests` below).

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The default WordNet folder (Debian's `wordnet-base`).
pub const WORDNET_DIR: &str = "/usr/share/wordnet";

/// The environment variable naming another WordNet folder.
pub const WORDNET_ENV: &str = "SHOPKEEPER_WORDNET";

/// NLTK's noun substitutions, in its order (`MORPHOLOGICAL_SUBSTITUTIONS[NOUN]`).
const NOUN_SUFFIXES: [(&str, &str); 9] = [
    ("s", ""),
    ("ses", "s"),
    ("ves", "f"),
    ("xes", "x"),
    ("zes", "z"),
    ("ches", "ch"),
    ("shes", "sh"),
    ("men", "man"),
    ("ies", "y"),
];

/// Why the WordNet data could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WordNetError {
    #[error(
        "{path}: {message} (WordNet lemmas need WordNet 3.0: `apt-get install wordnet-base`, \
         which scripts/setup.sh does, or {WORDNET_ENV}=DIR)"
    )]
    Unreadable { path: PathBuf, message: String },
    #[error("{path}:{line}: {message}")]
    Format { path: PathBuf, line: usize, message: String },
}

/// The noun lemmas and noun exceptions of WordNet.
#[derive(Clone, Debug, Default)]
pub struct Lemmatizer {
    nouns: HashSet<String>,
    exceptions: HashMap<String, Vec<String>>,
}

impl Lemmatizer {
    /// From the texts of `index.noun` and `noun.exc`.
    pub fn from_texts(index: &str, exceptions: &str) -> Result<Lemmatizer, (usize, String)> {
        let mut nouns = HashSet::new();
        // Lines opening with a space are the licence (NLTK skips them too).
        for (i, line) in index.lines().enumerate().filter(|(_, l)| !l.starts_with(' ')) {
            let mut fields = line.split_whitespace();
            match (fields.next(), fields.next()) {
                (Some(lemma), Some("n")) => nouns.insert(lemma.to_owned()),
                (None, _) => continue,
                _ => return Err((i + 1, format!("{line:?} is not a noun index line"))),
            };
        }
        let mut map = HashMap::new();
        for line in exceptions.lines() {
            let mut terms = line.split_whitespace().map(str::to_owned);
            if let Some(word) = terms.next() {
                map.insert(word, terms.collect());
            }
        }
        Ok(Lemmatizer { nouns, exceptions: map })
    }

    /// From a WordNet folder's `index.noun` and `noun.exc`.
    pub fn load(dir: &Path) -> Result<Lemmatizer, WordNetError> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|e| WordNetError::Unreadable {
                path: path.clone(),
                message: e.to_string(),
            })
        };
        let (index, exceptions) = (read("index.noun")?, read("noun.exc")?);
        Lemmatizer::from_texts(&index, &exceptions).map_err(|(line, message)| {
            WordNetError::Format { path: dir.join("index.noun"), line, message }
        })
    }

    /// The number of noun lemmas.
    pub fn nouns(&self) -> usize {
        self.nouns.len()
    }

    /// NLTK's `WordNetLemmatizer().lemmatize(word)`: the shortest noun form `_morphy` finds
    /// (the first of equal length), or `word` itself.
    pub fn lemma(&self, word: &str) -> String {
        let forms = self.morphy(word);
        match forms.iter().min_by_key(|f| f.chars().count()) {
            Some(shortest) => shortest.clone(),
            None => word.to_owned(),
        }
    }

    /// NLTK 3.4.5's `_morphy(word, 'n')`.
    fn morphy(&self, word: &str) -> Vec<String> {
        let nouns = |forms: Vec<String>| {
            let mut seen = HashSet::new();
            forms
                .into_iter()
                .filter(|f| self.nouns.contains(f) && seen.insert(f.clone()))
                .collect::<Vec<_>>()
        };
        if let Some(listed) = self.exceptions.get(word) {
            return nouns(std::iter::once(word.to_owned()).chain(listed.iter().cloned()).collect());
        }
        let mut forms = strip(std::slice::from_ref(&word.to_owned()));
        let found = nouns(std::iter::once(word.to_owned()).chain(forms.iter().cloned()).collect());
        if !found.is_empty() {
            return found;
        }
        while !forms.is_empty() {
            forms = strip(&forms);
            let found = nouns(forms.clone());
            if !found.is_empty() {
                return found;
            }
        }
        Vec::new()
    }
}

/// Every form with every noun suffix it ends in replaced, in NLTK's order.
fn strip(forms: &[String]) -> Vec<String> {
    forms
        .iter()
        .flat_map(|form| {
            NOUN_SUFFIXES.iter().filter_map(move |(old, new)| {
                form.strip_suffix(old).map(|stem| format!("{stem}{new}"))
            })
        })
        .collect()
}

/// The WordNet folder this process reads: `SHOPKEEPER_WORDNET` or [`WORDNET_DIR`].
pub fn wordnet_dir() -> PathBuf {
    std::env::var_os(WORDNET_ENV).map_or_else(|| PathBuf::from(WORDNET_DIR), PathBuf::from)
}

/// The process's lemmatizer, read once from [`wordnet_dir`].
pub fn wordnet() -> Result<&'static Lemmatizer, WordNetError> {
    static LOADED: OnceLock<Result<Lemmatizer, WordNetError>> = OnceLock::new();
    LOADED.get_or_init(|| Lemmatizer::load(&wordnet_dir())).as_ref().map_err(Clone::clone)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(lemmatizer: &Lemmatizer, cases: &[(&str, &str)]) {
        let got: Vec<(&str, String)> =
            cases.iter().map(|(w, _)| (*w, lemmatizer.lemma(w))).collect();
        let want: Vec<(&str, String)> = cases.iter().map(|(w, l)| (*w, l.to_string())).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn morphy_follows_nltk_on_a_small_wordnet() {
        let index = "  1 licence line\ncamera n 1 0 1 0 01\nlens n 1 0 1 0 01\nha n 1 0 1 0 01\n\
                     box n 1 0 1 0 01\nmen n 1 0 1 0 01\nman n 1 0 1 0 01\nchild n 1 0 1 0 01\n\
                     wolf n 1 0 1 0 01\nglass n 1 0 1 0 01\n";
        let exceptions = "men man\nchildren child\nwolves wolf\n";
        let small = Lemmatizer::from_texts(index, exceptions).unwrap();
        check(
            &small,
            &[
                ("cameras", "camera"),
                ("lenses", "lens"),
                ("has", "ha"),
                ("boxes", "box"),
                // An exception that is a noun itself: both kept, the first of the shortest wins.
                ("men", "men"),
                ("children", "child"),
                ("wolves", "wolf"),
                ("glasses", "glass"),
                ("cameras's", "cameras's"),
                // No rule reaches a noun: the word itself.
                ("zooms", "zooms"),
                // Rules applied again until a noun appears: "camerass" → "cameras" → "camera".
                ("camerass", "camera"),
                ("", ""),
            ],
        );
        assert_eq!(small.nouns(), 9);
        assert!(Lemmatizer::from_texts("camera v 1 0 1 0 01\n", "").is_err());
        let missing = Lemmatizer::load(Path::new("/nonexistent/wordnet")).unwrap_err().to_string();
        assert!(missing.starts_with("/nonexistent/wordnet/index.noun: "), "{missing}");
        assert!(missing.contains("apt-get install wordnet-base"), "{missing}");
    }

    /// NLTK 3.4.5's `WordNetLemmatizer().lemmatize(w).lower()` on Debian's WordNet 3.0
    /// (`nltk.corpus.reader.wordnet.WordNetCorpusReader` over `/usr/share/wordnet`) for every
    /// word of the default simulation's speech (`fixtures/text/nltk-noun-lemmas.tsv`, 1,334
    /// words, 235 of them changed), and a few more.
    #[test]
    fn lemmas_match_nltk_on_wordnet_3() {
        let wordnet = wordnet().unwrap_or_else(|e| panic!("{e}"));
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/text/nltk-noun-lemmas.tsv");
        let text = std::fs::read_to_string(path).unwrap();
        let cases: Vec<(&str, &str)> = text
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| l.split_once('\t').unwrap_or_else(|| panic!("{path}: {l:?}")))
            .collect();
        assert_eq!(cases.len(), 1334);
        check(wordnet, &cases);
        check(
            wordnet,
            &[
                ("men", "men"),
                ("batteries", "battery"),
                ("megapixels", "megapixels"),
                ("children", "child"),
                ("wolves", "wolf"),
                ("less", "le"),
            ],
        );
    }
}
