//! The matching benchmark of issue 5: every value of a database against every
//! utterance of a corpus, timed, with a digest of all matches that the Python
//! timing script (`fixtures/matching/bench_fuzzysearch.py`) computes the same
//! way from fuzzysearch, so equal digests mean identical matches.
//!
//! Utterance `i` is matched against database `i mod databases.len()`.

use std::time::Instant;

use serde::Serialize;

use super::{Matcher, Search, find_near_matches_into};
use crate::text::match_tokens;

/// What one run measured.
#[derive(Clone, Debug, Serialize)]
pub struct CorpusReport {
    pub utterances: usize,
    /// (utterance, value) pairs searched: values no longer than the utterance.
    pub pairs: usize,
    /// Consolidated fuzzysearch matches over all pairs.
    pub matches: usize,
    /// The same counted without skipping values: must equal `matches`.
    pub matches_every_pair: usize,
    /// Mentions kept after filtering and selection.
    pub mentions: usize,
    /// FNV-1a (64-bit) of the lines `"{utterance} {database} {camera}
    /// {attribute index} {start} {end} {dist}\n"` of every match, in order.
    pub digest: String,
    /// Wall-clock and (Linux) thread CPU seconds of each phase: the CPU
    /// figures compare fairly on a machine shared with other work.
    pub tokenize: Seconds,
    /// The same tokens with every Treebank rule searched (none skipped: the tokeniser before
    /// issue 24's byte skip), for the ratio in one run.
    pub tokenize_every_rule: Seconds,
    /// All pairs through fuzzysearch's algorithm, one call per pair.
    pub search_every_pair: Seconds,
    /// The same, skipping values none of whose first k + 1 tokens occur.
    pub search: Seconds,
    /// Search, number filter, selection and symbol replacement.
    pub find_and_replace: Seconds,
}

/// Elapsed time of one phase.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Seconds {
    pub wall: f64,
    pub cpu: Option<f64>,
}

/// Starts timing a phase.
struct Timer {
    wall: Instant,
    cpu: Option<f64>,
}

impl Timer {
    fn start() -> Timer {
        Timer { wall: Instant::now(), cpu: thread_cpu_seconds() }
    }

    fn stop(self) -> Seconds {
        let cpu = match (self.cpu, thread_cpu_seconds()) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        };
        Seconds { wall: self.wall.elapsed().as_secs_f64(), cpu }
    }
}

/// CPU time of the calling thread, from Linux's `/proc/thread-self/schedstat`.
fn thread_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let nanos: f64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(nanos / 1e9)
}

/// Runs the benchmark once; with no databases nothing is matched.
pub fn run(databases: &[crate::shop::Database], utterances: &[String]) -> CorpusReport {
    let mut matchers: Vec<Matcher> = databases.iter().map(Matcher::new).collect();
    if matchers.is_empty() {
        matchers.push(Matcher { values: Vec::new(), vocabulary: Default::default() });
    }
    let timer = Timer::start();
    let tokens: Vec<Vec<String>> = utterances.iter().map(|u| match_tokens(u)).collect();
    let tokenize = timer.stop();
    let timer = Timer::start();
    let reference: Vec<Vec<String>> = utterances
        .iter()
        .map(|u| crate::text::words_every_rule(&crate::text::normalize_for_matching(u)))
        .collect();
    let tokenize_every_rule = timer.stop();
    assert_eq!(reference, tokens, "the byte skip changed a token");
    let encoded: Vec<Vec<u32>> =
        tokens.iter().enumerate().map(|(i, t)| matchers[i % matchers.len()].encode(t)).collect();

    let mut search = Search::default();
    let timer = Timer::start();
    let mut every_pair = 0;
    let mut pairs = 0;
    for (i, ids) in encoded.iter().enumerate() {
        for value in &matchers[i % matchers.len()].values {
            if value.ids.len() > ids.len() {
                continue;
            }
            pairs += 1;
            let (fuzzy, matches) = (&mut search.fuzzy, &mut search.matches);
            find_near_matches_into(&value.ids, ids, value.max_distance, fuzzy, matches);
            every_pair += matches.len();
        }
    }
    let search_every_pair = timer.stop();

    let timer = Timer::start();
    let mut matches = 0;
    let mut digest = Fnv::default();
    for (i, ids) in encoded.iter().enumerate() {
        let matcher = &matchers[i % matchers.len()];
        matcher.search(ids, &mut search, |v, found| {
            matches += found.len();
            let cell = matcher.values[v].cell;
            for m in found {
                let line = format!(
                    "{i} {} {} {} {} {} {}\n",
                    i % matchers.len(),
                    cell.camera,
                    cell.attribute.index(),
                    m.start,
                    m.end,
                    m.dist
                );
                digest.write(line.as_bytes());
            }
        });
    }
    let search = timer.stop();

    let timer = Timer::start();
    let mut mentions = 0;
    for (i, t) in tokens.iter().enumerate() {
        let found = matchers[i % matchers.len()].find(t);
        mentions += found.len();
        std::hint::black_box(super::replace_with_symbols(t, &found));
    }
    let find_and_replace = timer.stop();

    CorpusReport {
        utterances: utterances.len(),
        pairs,
        matches,
        matches_every_pair: every_pair,
        mentions,
        digest: format!("{:016x}", digest.0),
        tokenize,
        tokenize_every_rule,
        search_every_pair,
        search,
        find_and_replace,
    }
}

/// 64-bit FNV-1a, simple enough to compute identically in the Python script.
struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}
