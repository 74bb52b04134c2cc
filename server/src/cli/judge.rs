//! `shopkeeper judge`: the automatic judge (`learn::judge`) on an evaluation set — our data
//! folder with predictions CSVs, or the authors' `predictions-458.csv` — printed as Table 4 with
//! its tests and error categories, or as JSON.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use learn::evalset::{EvalSet, doering2021, ours};

/// `shopkeeper judge --help`: what the subcommand does.
pub const LONG_ABOUT: &str = "Judge every system's predicted action automatically, as the paper's \
    human evaluator did (§5.3): correct when socially appropriate for the interaction so far and, \
    when providing information, stating the database's value; incorrect ones get the error \
    categories of §5.5 (repeated utterance, inappropriate greeting, copied from an empty \
    database cell, wrong attribute, incorrect information, word repetition, other). Reads our \
    data folder (--data DIR, its interactions.csv and databases/) with one or more predictions \
    CSVs of `shopkeeper predict` (--predictions, all systems of the same turns), or the authors' \
    predictions-458.csv (--data FILE --format doering2021, databases/ beside it). Prints Table 4 \
    (correct / judged per system for overall, provides information and other) with the paper's \
    chi-square tests, McNemar and Wilson intervals, the error categories and the accuracy on \
    customer turns with speech-recognition errors; --json prints the same as one object.";

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Our simulated data folder plus predictions CSVs.
    Ours,
    /// The paper authors' `predictions-458.csv`.
    Doering2021,
}

#[derive(Debug, Args)]
pub struct JudgeArgs {
    /// Our data folder (`shopkeeper simulate --out DIR`), or the authors' predictions-458.csv.
    #[arg(long, value_name = "DIR|FILE")]
    pub data: PathBuf,
    /// Predictions CSV of `shopkeeper predict` (ours; repeat for several files).
    #[arg(long, value_name = "FILE")]
    pub predictions: Vec<PathBuf>,
    /// Format of --data; detected when omitted (a folder is ours, a file doering2021).
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// doering2021: folder of `handmade_database_0-NN.csv` (default `databases/` beside the file).
    #[arg(long, value_name = "DIR")]
    pub databases: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: JudgeArgs) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    write(&args, &mut stdout.lock())
}

/// Reads the evaluation set that `--data`, `--predictions`, `--format` and `--databases`
/// name (shared with `shopkeeper import`).
pub fn read_set(
    data: &Path,
    predictions: &[PathBuf],
    format: Format,
    databases: Option<&Path>,
) -> anyhow::Result<EvalSet> {
    match format {
        Format::Ours => {
            anyhow::ensure!(
                data.is_dir(),
                "{}: not a data folder (format ours needs the folder of interactions.csv)",
                data.display()
            );
            anyhow::ensure!(
                !predictions.is_empty(),
                "format ours needs --predictions FILE (a `shopkeeper predict` CSV)"
            );
            ours::read(data, predictions).map_err(|e| anyhow::anyhow!("{e}"))
        }
        Format::Doering2021 => {
            anyhow::ensure!(
                data.is_file(),
                "{}: not a file (format doering2021 reads predictions-458.csv)",
                data.display()
            );
            anyhow::ensure!(
                predictions.is_empty(),
                "--predictions is for format ours; the doering2021 file holds every system's outputs"
            );
            let dir = databases
                .map(Path::to_owned)
                .unwrap_or_else(|| data.parent().unwrap_or(Path::new(".")).join("databases"));
            doering2021::read(data, &dir).map_err(|e| anyhow::anyhow!("{e}"))
        }
    }
}

/// The format of `data` when none is given: a folder is ours, a file the authors'.
pub fn detect(data: &Path) -> anyhow::Result<Format> {
    if data.is_dir() {
        Ok(Format::Ours)
    } else if data.is_file() {
        Ok(Format::Doering2021)
    } else {
        anyhow::bail!("{}: no such file or folder", data.display())
    }
}

/// Runs the subcommand, printing to `out`.
pub fn write(args: &JudgeArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let format = match args.format {
        Some(format) => format,
        None => detect(&args.data)?,
    };
    let mut set = read_set(&args.data, &args.predictions, format, args.databases.as_deref())?;
    learn::judge::judge_set(&mut set).map_err(|e| anyhow::anyhow!("{e}"))?;
    let report = learn::judge::judge_report(&set).map_err(|e| anyhow::anyhow!("{e}"))?;
    if args.json {
        serde_json::to_writer_pretty(&mut *out, &report)?;
        writeln!(out)?;
    } else {
        writeln!(out, "{} items judged automatically\n", report.items)?;
        out.write_all(report.text().as_bytes())?;
    }
    Ok(())
}
