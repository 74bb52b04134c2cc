//! `shopkeeper match`: finds the database contents mentioned in shopkeeper
//! utterances (paper §4.2.3) and prints each utterance with its attribute
//! symbols, one record per input line.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use learn::matching::{MatchedUtterance, Matcher};
use learn::shop::Database;
use serde::Serialize;

/// The subcommand's `--help` text.
pub const LONG_ABOUT: &str = "Searches every line of --utterances for the contents of the \
    product database --database (3 cameras × 15 attribute columns) with the paper's approximate \
    string matching: Levenshtein distance over tokens, at most 19/30 edits per value token, the \
    authors' number filter and overlap rule. Each mention is replaced by its attribute symbol \
    (<price>) and reported with the camera and attribute it came from. One output record per \
    input line.";

#[derive(Debug, Args)]
pub struct MatchArgs {
    /// Product database CSV (`camera_ID, camera_name, …, long_exposure`; 3 camera rows).
    #[arg(long)]
    pub database: PathBuf,
    /// Text file with one shopkeeper utterance per line (UTF-8).
    #[arg(long)]
    pub utterances: PathBuf,
    /// Print JSON lines: {"utterance", "tokens", "with_symbols", "matches": [{"camera",
    /// "attribute", "start", "end", "distance", "text"}]}; `start..end` is a token span.
    #[arg(long)]
    pub json: bool,
}

/// One output record.
#[derive(Serialize)]
struct Record<'a> {
    utterance: &'a str,
    tokens: &'a [String],
    with_symbols: String,
    matches: Vec<MatchRecord<'a>>,
}

#[derive(Serialize)]
struct MatchRecord<'a> {
    camera: &'a str,
    attribute: &'static str,
    start: usize,
    end: usize,
    distance: usize,
    text: &'a str,
}

pub fn run(args: MatchArgs) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    match run_to(&args, std::io::BufWriter::new(stdout.lock())) {
        // The reader went away (`| head`): stop quietly, like other tools.
        Err(err) if is_broken_pipe(&err) => Ok(()),
        result => result,
    }
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Runs the subcommand, writing its output to `out`.
pub fn run_to(args: &MatchArgs, mut out: impl Write) -> anyhow::Result<()> {
    // The message names the file and line; its cause is already in it.
    let database = Database::load(&args.database).map_err(|e| anyhow::anyhow!("{e}"))?;
    let bytes = std::fs::read(&args.utterances)
        .with_context(|| format!("{}: cannot read", args.utterances.display()))?;
    let lines = lines(&bytes).into_iter().enumerate().map(|(i, line)| {
        std::str::from_utf8(line)
            .with_context(|| format!("{}:{}: not valid UTF-8", args.utterances.display(), i + 1))
    });
    let lines: Vec<&str> = lines.collect::<anyhow::Result<_>>()?;
    let matcher = Matcher::new(&database);
    let progress = progress_bar(lines.len());
    for line in lines {
        let matched = matcher.match_utterance(line);
        if args.json {
            let json = serde_json::to_string(&record(&database, line, &matched))?;
            writeln!(out, "{json}")?;
        } else {
            writeln!(out, "{}", readable(&database, &matched))?;
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    out.flush().context("cannot write the output")?;
    Ok(())
}

/// The lines of a text file: `\n` or `\r\n` ends a line, a final line break
/// does not start another one, and a byte-order mark is dropped.
fn lines(bytes: &[u8]) -> Vec<&[u8]> {
    let bytes = bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(bytes);
    if bytes.is_empty() {
        return Vec::new();
    }
    let body = bytes.strip_suffix(b"\n").unwrap_or(bytes);
    body.split(|&b| b == b'\n').map(|line| line.strip_suffix(b"\r").unwrap_or(line)).collect()
}

fn record<'a>(database: &'a Database, line: &'a str, matched: &'a MatchedUtterance) -> Record<'a> {
    Record {
        utterance: line,
        tokens: &matched.tokens,
        with_symbols: matched.with_symbols.join(" "),
        matches: matched
            .mentions
            .iter()
            .map(|m| MatchRecord {
                camera: database.camera_id(m.cell.camera),
                attribute: m.cell.attribute.column(),
                start: m.start,
                end: m.end,
                distance: m.distance,
                text: &m.text,
            })
            .collect(),
    }
}

/// `with symbols   [CAMERA_1 price 5..7 "$ 350" d=0; …]`
fn readable(database: &Database, matched: &MatchedUtterance) -> String {
    let mut line = matched.with_symbols.join(" ");
    if !matched.mentions.is_empty() {
        let mentions: Vec<String> = matched
            .mentions
            .iter()
            .map(|m| {
                format!(
                    "{} {} {}..{} {:?} d={}",
                    database.camera_id(m.cell.camera),
                    m.cell.attribute.column(),
                    m.start,
                    m.end,
                    m.text,
                    m.distance
                )
            })
            .collect();
        line.push_str(&format!("   [{}]", mentions.join("; ")));
    }
    line
}

/// A bar on stderr for inputs long enough to take a few seconds.
fn progress_bar(lines: usize) -> indicatif::ProgressBar {
    if lines < 20_000 {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(lines as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template("matching {bar:40} {pos}/{len}") {
        bar.set_style(style);
    }
    bar
}
