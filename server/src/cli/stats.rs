//! `shopkeeper stats`: the paper's Table 4 tests, paired tests, agreement and error breakdowns
//! from a labels CSV, as a paste-ready report or as JSON. The statistics are `learn::stats`'.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use learn::stats::{LabelSet, analyse, render};

/// `shopkeeper stats --help`: what the subcommand computes.
pub const LONG_ABOUT: &str = "Compute the human evaluation's statistics from a labels CSV \
    (the workbench's export: item_id, subset, system, evaluator and label required; cannot_judge \
    rows excluded): correct rates with Wilson 95 % intervals per system and subset; Pearson \
    chi-square without continuity correction (the paper's test) and with Yates', φ, McNemar's \
    exact and corrected tests and Holm-adjusted p for every pair of systems; Cochran's Q; Cohen's \
    kappa per evaluator pair, and Fleiss' kappa and Krippendorff's alpha with more than two \
    evaluators; error-category shares. Undefined statistics are null with a reason. The primary \
    evaluator (default: the one with most labels) supplies the system comparisons.";

#[derive(Debug, Args)]
pub struct StatsArgs {
    /// Labels CSV to analyse.
    #[arg(long, value_name = "FILE.csv")]
    pub labels: PathBuf,
    /// Evaluator whose labels the system comparisons use (default: the one with most labels).
    #[arg(long, value_name = "NAME")]
    pub evaluator: Option<String>,
    /// Print one JSON object instead of the table and test lines.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: StatsArgs) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    write(&args, &mut stdout.lock())
}

/// Runs the subcommand, printing to `out` (tests pass a buffer).
pub fn write(args: &StatsArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let set = LabelSet::load(&args.labels)?;
    let report = analyse(&set, args.evaluator.as_deref())
        .with_context(|| format!("cannot analyse {}", args.labels.display()))?;
    if args.json {
        serde_json::to_writer_pretty(&mut *out, &report).context("cannot write the report")?;
        writeln!(out)?;
    } else {
        out.write_all(render(&report).as_bytes())?;
    }
    Ok(())
}
