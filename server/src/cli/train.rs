//! `shopkeeper train`: trains the proposed, baseline or COREQA action predictor on one fold of the
//! cross-validation (paper §5.2) and writes its run directory. The work is `learn::train`'s;
//! this file parses arguments and shows progress.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use learn::clustering::{Progress, Stage};
use learn::nets::{System, default_device};
use learn::reproduce::Settings;
use learn::sim::Dataset;
use learn::train::{Event, FoldRequest, TrainConfig, train_fold};

/// `shopkeeper train --help`: what the subcommand does.
pub const LONG_ABOUT: &str = "Train one of the paper's action predictors on one cross-validation fold \
    (§5.2): with the data's n databases (11 in the paper), fold K trains on \
    databases K … K+n−3, validates on K+n−2 and tests on K+n−1 (mod n). Prepares \
    the data (vocabularies of the training databases, attribute symbols for the \
    proposed system, speech clustering of all the data's shopkeeper utterances, \
    kept in DIR/speech_clusters_*.csv for the next run; the COREQAs instead get an \
    output vocabulary and the databases' 45 facts each, and generate words: `coreqa` \
    as the authors built it (free-running, one vocabulary with every database \
    token, Adam 1e-4), `coreqa-retrieve` as He et al. describe the retrieve model, \
    teacher forced), trains with the authors' \
    settings (batch 8 interactions, Adam 3e-4, gradients clipped to ±1, 300 \
    epochs) and keeps the epoch with the lowest validation loss. Writes OUT/ \
    config.json, model.safetensors, vocabularies.json, speech_clusters.csv and \
    curve.csv (one row per epoch). A run stopped part way resumes from the checkpoint \
    it left in OUT (written every 10 minutes) when the same command is run again.";

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// A simulated dataset folder (`shopkeeper simulate --out DIR`).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Which system to train.
    #[arg(long, value_parser = ["proposed", "baseline", "coreqa", "coreqa-retrieve"])]
    pub system: String,
    /// The cross-validation fold, 0 … n−1 for n databases (0 … 10 in the paper).
    #[arg(long, value_name = "K")]
    pub fold: usize,
    /// Epochs (default 300, or 10 with --quick).
    #[arg(long, value_name = "N")]
    pub epochs: Option<usize>,
    /// A usable model in a minute or two: 10 epochs at learning rate 1e-3 (the epoch with the
    /// lowest validation loss is kept either way).
    #[arg(long)]
    pub quick: bool,
    /// Seed of the initial weights and of the batch order.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The run directory to write.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Print one JSON object (the run's config.json) at the end instead of a summary line.
    #[arg(long)]
    pub json: bool,
    /// Over what the speech clustering's average linkage runs: `every` utterance (the default,
    /// every result so far) or the `distinct` vectors with their multiplicities (memory grows
    /// with the square of the distinct vectors only: data far past the paper's size; its
    /// clustering is cached beside the other as `speech_clusters_*_distinct.csv`).
    #[arg(long, default_value = "every", value_parser = ["every", "distinct"])]
    pub linkage: String,
    /// Write a checkpoint into OUT at least every M minutes (0: after every epoch), and resume
    /// from the one a stopped run left there: the same command continues where it stopped,
    /// with the results of a run never stopped. Removed when the run completes.
    #[arg(long, value_name = "M", default_value_t = 10.0)]
    pub checkpoint_minutes: f64,
}

/// Shows the clustering stages on a spinner.
struct Spinner(ProgressBar);

impl Progress for Spinner {
    fn stage(&self, stage: Stage, _work: u64) {
        self.0.set_message(format!("preparing: {}", stage.name()));
    }
}

pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    single_threaded_matrix_products();
    let stdout = std::io::stdout();
    write(&args, &mut stdout.lock())
}

/// Tells candle not to hand matrix products to rayon (the networks' are too small for it to
/// pay; training parallelises over batch shards instead), unless the user chose a setting.
pub(crate) fn single_threaded_matrix_products() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: called first thing in the subcommand, while the process has one thread.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    }
}

/// Runs the subcommand, printing the summary to `out`.
pub fn write(args: &TrainArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let system: System = args.system.parse().map_err(anyhow::Error::msg)?;
    let dataset = Dataset::load(&args.data)
        .with_context(|| format!("cannot read the dataset in {}", args.data.display()))?;
    let mut config = if args.quick { TrainConfig::quick() } else { TrainConfig::default() };
    // The system's own rate (the authors' COREQA trains at 1e-4), as `reproduce` gives it.
    let settings = if args.quick { Settings::quick() } else { Settings::paper() };
    config.learning_rate = settings.train_config(system).learning_rate;
    if let Some(epochs) = args.epochs {
        anyhow::ensure!(epochs > 0, "--epochs must be at least 1");
        config.epochs = epochs;
    }
    config.seed = args.seed;
    config.linkage = learn::clustering::Linkage::from_name(&args.linkage)
        .ok_or_else(|| anyhow::anyhow!("--linkage: expected every or distinct"))?;
    anyhow::ensure!(
        args.checkpoint_minutes.is_finite() && args.checkpoint_minutes >= 0.0,
        "--checkpoint-minutes must be a number of minutes, 0 or more (got {})",
        args.checkpoint_minutes
    );
    let request = FoldRequest {
        dataset: &dataset,
        data_dir: Some(&args.data),
        system,
        fold: args.fold,
        config,
        hidden: 100,
        out: &args.out,
        checkpoint_every: Some(std::time::Duration::from_secs_f64(60.0 * args.checkpoint_minutes)),
    };
    let spinner = ProgressBar::new_spinner();
    spinner.set_message("preparing: string search and vocabularies");
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let bar = ProgressBar::new(config.epochs as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] epoch {pos}/{len} {msg} ({eta})")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("{system} fold {}", args.fold));
    let spin = Spinner(spinner.clone());
    let result = train_fold(&request, &default_device(), &spin, |event| match event {
        Event::Prepared(shape) => {
            spinner.finish_and_clear();
            bar.println(format!(
                "{} training interactions ({} turns), {} inputs, {}",
                shape.training_interactions,
                shape.training_turns,
                shape.input_dim,
                shape.outputs()
            ));
            bar.reset_elapsed();
        }
        Event::Epoch(report) => {
            bar.set_position(report.epoch as u64);
            bar.set_message(format!(
                "loss {:.3} · validation {:.3} · speech accuracy {:.1} %",
                report.train.total(),
                report.validation.total(),
                100.0 * report.validation_hits.speech_accuracy()
            ));
        }
    });
    spinner.finish_and_clear();
    bar.finish_and_clear();
    let config = result.with_context(|| format!("cannot train {system} on fold {}", args.fold))?;
    if args.json {
        serde_json::to_writer_pretty(&mut *out, &config)?;
        writeln!(out)?;
    } else {
        writeln!(
            out,
            "trained {system} on fold {} ({} epochs, best epoch {}); run directory {}",
            args.fold,
            config.epochs_run,
            config.best_epoch,
            args.out.display()
        )?;
    }
    Ok(())
}
