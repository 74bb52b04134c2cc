//! `shopkeeper simulate`: the camera shop simulation of paper §3, written as a
//! dataset folder (databases, interactions with ground truth, manifest) and
//! summarised beside the paper's figures. The simulator is `learn::sim`'s.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use learn::shop::Database;
use learn::sim::{self, AsrModel, Dataset, SimConfig, UtteranceBank, fixtures};

/// The speech-recognition noise put on customer utterances.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Asr {
    /// The paper's rates: 53 % correct, 30 % minor errors, 17 % nonsense.
    Paper,
    /// No noise (transcripts only): for resources that are already ASR output,
    /// such as the authors' customer utterances.
    Off,
}

#[derive(Debug, Args)]
#[command(
    long_about = "Simulate customer-shopkeeper interactions in a camera shop whose products \
                  change (paper §3): each product database in turn is the shop's stock for \
                  --interactions-per-db interactions. Writes DIR/databases/*.csv (the databases \
                  used), DIR/interactions.csv (one row per action with the ground truth: camera \
                  and attributes of conversation, whether the database held the value, the cells \
                  copied into the utterance, the ASR outcome) and DIR/simulation.json, then \
                  prints the dataset's figures beside the paper's. The same seed and inputs give \
                  byte-identical files. Formats: fixtures/README.md."
)]
pub struct SimulateArgs {
    /// Output folder (replaced if it holds an earlier simulation).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Random seed; every interaction draws from its own stream of it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Interactions simulated in each database (the paper: 200).
    #[arg(long = "interactions-per-db", value_name = "N", default_value_t = sim::INTERACTIONS_PER_DATABASE)]
    pub interactions_per_db: usize,
    /// Folder of product database CSVs (default: the project's 11 built-in databases).
    #[arg(long, value_name = "DIR")]
    pub databases: Option<PathBuf>,
    /// Folder of utterance resources: ours (customer_utterances.csv, shopkeeper_utterances.csv)
    /// or the authors' (customer_utterance_data.csv, shopkeeper_utterance_templates.csv).
    /// Default: the project's built-in resources.
    #[arg(long, value_name = "DIR")]
    pub utterances: Option<PathBuf>,
    /// Speech-recognition noise on customer utterances.
    #[arg(long, value_enum, default_value_t = Asr::Paper)]
    pub asr: Asr,
    /// Print one JSON object (the summary, seed and output folder) instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `learn`'s errors already name their cause in one line; passing them on as
/// plain messages keeps `main`'s `{err:#}` from printing the cause twice.
fn one_line(err: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{err}")
}

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    write(&args, &mut stdout.lock())
}

/// Runs the subcommand, printing to `out` (tests pass a buffer).
pub fn write(args: &SimulateArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let (databases, database_source) = match &args.databases {
        Some(dir) => (Database::load_dir(dir).map_err(one_line)?, dir.display().to_string()),
        None => (
            fixtures::databases().map_err(one_line)?,
            format!("{} (built in)", fixtures::DATABASES_DIR),
        ),
    };
    let (bank, utterance_source) = match &args.utterances {
        Some(dir) => (UtteranceBank::load_dir(dir).map_err(one_line)?.0, dir.display().to_string()),
        None => (
            fixtures::utterances().map_err(one_line)?,
            format!("{} (built in)", fixtures::UTTERANCES_DIR),
        ),
    };
    let config = SimConfig {
        seed: args.seed,
        interactions_per_database: args.interactions_per_db,
        asr: match args.asr {
            Asr::Paper => AsrModel::PAPER,
            Asr::Off => AsrModel::PERFECT,
        },
        ..SimConfig::default()
    };
    let bar = ProgressBar::new((databases.len() * args.interactions_per_db) as u64);
    bar.set_style(
        ProgressStyle::with_template("simulating {bar:40} {pos}/{len} interactions")
            .expect("valid progress template"),
    );
    let interactions =
        sim::simulate(&databases, &bank, &config, |done, _| bar.set_position(done as u64))
            .map_err(one_line)?;
    bar.finish_and_clear();
    let dataset =
        Dataset::new(databases, interactions, config, &database_source, &utterance_source);
    dataset.write(&args.out).map_err(one_line)?;
    let summary = &dataset.manifest.summary;
    if args.json {
        let mut json = serde_json::to_value(summary).context("cannot encode the summary")?;
        json["seed"] = args.seed.into();
        json["out"] = args.out.display().to_string().into();
        writeln!(out, "{json}")?;
    } else {
        writeln!(out, "wrote {} interactions to {}\n", summary.interactions, args.out.display())?;
        out.write_all(summary.table().as_bytes())?;
    }
    Ok(())
}
