//! `shopkeeper predict`: the trained systems' actions for the test interactions of one fold,
//! filled from the databases in the data folder given now, written as a predictions CSV
//! (format: fixtures/README.md, "Predictions"). The work is `learn::train`'s.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use indicatif::ProgressBar;
use learn::nets::default_device;
use learn::sim::Dataset;
use learn::train::{predict_fold, write_predictions};

use super::train::single_threaded_matrix_products;

/// `shopkeeper predict --help`: what the subcommand does.
pub const LONG_ABOUT: &str = "Predict the next shopkeeper action at every turn of the test interactions of \
    fold K with every run of that fold found in --models (the directory itself \
    when it is a run directory written by `shopkeeper train`, otherwise its \
    subdirectories). The proposed system's utterances are filled from the \
    databases of --data as they are now, so editing a database changes what it \
    says; COREQA generates its utterances word by word, retrieving words from the \
    facts of those same databases. Writes one CSV row per (interaction, turn, system): speech class and \
    cluster, utterance, template, location, spatial formation, state target, \
    camera, attributes, has-information scalar, copied empty cells.";

#[derive(Debug, Args)]
pub struct PredictArgs {
    /// A simulated dataset folder: its test interactions and its (current) databases.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// A run directory, or a folder of run directories.
    #[arg(long, value_name = "DIR")]
    pub models: PathBuf,
    /// The cross-validation fold, 0 … n−1 for n databases.
    #[arg(long, value_name = "K")]
    pub fold: usize,
    /// The predictions CSV to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Print one JSON object (rows per system, output file) instead of a summary line.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: PredictArgs) -> anyhow::Result<()> {
    single_threaded_matrix_products();
    let stdout = std::io::stdout();
    write(&args, &mut stdout.lock())
}

/// Runs the subcommand, printing the summary to `out`.
pub fn write(args: &PredictArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let dataset = Dataset::load(&args.data)
        .with_context(|| format!("cannot read the dataset in {}", args.data.display()))?;
    let spinner = ProgressBar::new_spinner();
    spinner.set_message(format!("predicting fold {}", args.fold));
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let predictions = predict_fold(&dataset, &args.models, args.fold, &default_device());
    spinner.finish_and_clear();
    let predictions = predictions.with_context(|| format!("cannot predict fold {}", args.fold))?;
    write_predictions(&args.out, &predictions)?;
    let mut rows: BTreeMap<String, usize> = BTreeMap::new();
    for p in &predictions {
        *rows.entry(p.system.to_string()).or_default() += 1;
    }
    if args.json {
        let summary = serde_json::json!({
            "fold": args.fold,
            "rows": rows,
            "out": args.out.display().to_string(),
        });
        serde_json::to_writer_pretty(&mut *out, &summary)?;
        writeln!(out)?;
    } else {
        let counts: Vec<String> = rows.iter().map(|(s, n)| format!("{n} {s}")).collect();
        writeln!(
            out,
            "fold {}: {} predictions ({}) written to {}",
            args.fold,
            predictions.len(),
            counts.join(", "),
            args.out.display()
        )?;
    }
    Ok(())
}
