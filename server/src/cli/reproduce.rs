//! `shopkeeper reproduce`: the paper's Table 4 in one command — simulate if needed, train every
//! system on every requested fold, predict, judge automatically, write the report. The work is
//! `learn::reproduce`'s; this file parses arguments and shows progress.

use std::collections::HashMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use learn::clustering::{Progress, Stage};
use learn::nets::default_device;
use learn::reproduce::{Event, Settings, reproduce};
use learn::train::Event as TrainEvent;

use super::plain::PlainLog;
use super::train::single_threaded_matrix_products;

/// `shopkeeper reproduce --help`: what the subcommand does.
pub const LONG_ABOUT: &str = "Reproduce the paper's Table 4 end to end: simulate the shop into --data \
    if it holds no interactions.csv (the project's 11 databases and utterances), train every \
    system (proposed, baseline, COREQA) on every requested fold with the authors' settings, \
    predict each fold's test interactions, judge every prediction with the automatic judge \
    (`shopkeeper judge`) and write OUT/report.md and OUT/report.json: Table 4 on all test turns \
    and on the paper's human-evaluation subset (the first 3 interactions of each test database), \
    chi-square (as the paper), McNemar and Wilson statistics, what each error category costs, \
    accuracy on customer turns with ASR noise, the spread over folds and the behaviour on empty \
    database cells. OUT/human-subset-predictions.csv holds that subset's predictions for \
    `shopkeeper import --format ours`. Interrupted runs resume: finished runs and folds are kept \
    (each written under a temporary name and renamed when complete). --quick: folds 0,1, \
    6 epochs for every system (at learning rate 1e-3, the authors' COREQA at its own 1e-4), \
    100 interactions per database when simulating — about ten minutes on two cores, most of \
    it the authors' COREQA. --jobs N (default 2): N runs train at once from one queue over \
    every fold (a fold's COREQA run first, beside the previous fold's), one worker thread \
    each, so no result depends on N.";

#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// The data folder: simulated into when it has no interactions.csv.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// The output folder (runs, predictions, report); reused to resume.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Comma-separated folds (default: all 11, or 0,1 with --quick; with --report-only, the
    /// folds of the folder's settings.json).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub folds: Option<Vec<usize>>,
    /// Comma-separated systems to train (default: the paper's proposed,baseline,coreqa; the
    /// retrieve extension is `coreqa-retrieve`). Like --folds, a later run into the same --out
    /// may add the others.
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = parse_system)]
    pub systems: Option<Vec<learn::nets::System>>,
    /// Epochs of every system's runs (default 300; --quick: 6).
    #[arg(long, value_name = "N")]
    pub epochs: Option<usize>,
    /// The ten-minute settings (see --help).
    #[arg(long)]
    pub quick: bool,
    /// How many runs train at once, from one queue over every fold (a fold's COREQA run
    /// first, so two folds' COREQA runs train side by side). Results do not depend on it; 2
    /// does more work per hour on two cores.
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=16))]
    pub jobs: usize,
    /// The protocol: `ours` (the paper's text, the lowest-validation-loss epoch kept) or
    /// `authors` (what the authors' code does: the last epoch kept, GRU layers summed,
    /// batches in a fixed order, COREQA at 1e-4, the has-information scalar as the paper run
    /// computed it, 10-turn input windows in batches of 64 turns, one target camera per
    /// turn: the most frequently mentioned, vocabularies counted over all 11 databases,
    /// WordNet lemmas for stems). The switches below override single departures, e.g. for an
    /// ablation.
    #[arg(long, value_name = "ours|authors", default_value = "ours", value_parser = parse_protocol)]
    pub protocol: learn::reproduce::Protocol,
    /// Over what the speech clustering's average linkage runs: `every` utterance (the default,
    /// every result so far) or the `distinct` vectors with their multiplicities (memory grows
    /// with the square of the distinct vectors only: data far past the paper's size; its
    /// clustering is cached beside the other as `speech_clusters_*_distinct.csv`).
    #[arg(long, default_value = "every", value_parser = ["every", "distinct"])]
    pub linkage: String,
    /// Which epoch a run keeps: `lowest_validation` or `last`.
    #[arg(long, value_name = "lowest_validation|last", value_parser = parse_keep)]
    pub keep: Option<learn::train::Keep>,
    /// How the GRU layers form the input encoding: `concatenate` or `sum`.
    #[arg(long, value_name = "concatenate|sum", value_parser = parse_encoding)]
    pub encoding: Option<learn::nets::Encoding>,
    /// The order of training batches: `shuffled` or `fixed`.
    #[arg(long, value_name = "shuffled|fixed", value_parser = parse_order)]
    pub order: Option<learn::train::Order>,
    /// The proposed network's has-information scalar: `equation1` (Σ cᵢ aⱼ Hᵢⱼ, the paper's
    /// Eq. 1) or `unweighted` (Σ aⱼ Hᵢⱼ, what the run behind the paper computed).
    #[arg(long, value_name = "equation1|unweighted", value_parser = parse_has_information)]
    pub has_information: Option<learn::nets::HasInformation>,
    /// The COREQAs' learning rate (the authors' COREQA always trains at 1e-4 unless this is
    /// given; the retrieve extension at 3e-4 unless it is).
    #[arg(long, value_name = "RATE")]
    pub coreqa_lr: Option<f64>,
    /// The input window: `whole` (the interaction so far, one causal pass; ours) or a number
    /// of turns N (each turn its own example of its last N turns, front-padded; the authors'
    /// 10). With a window, --batch-size counts turns.
    #[arg(long, value_name = "whole|N", value_parser = parse_window)]
    pub window: Option<Window>,
    /// Which cameras a turn's camera-index target holds when its utterance mentions several:
    /// `every` one (ours) or the `most-frequent` (the authors' preprocessing).
    #[arg(long, value_name = "every|most-frequent", value_parser = parse_camera_target)]
    pub camera_target: Option<learn::train::CameraTarget>,
    /// The training seed (default 0, every committed result): the initial weights and the
    /// shuffled batch order of every run. Another seed retrains the same protocol, e.g. to
    /// measure how far apart two runs of it land.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Over which databases' interactions the bag-of-words vocabularies (and COREQA's output
    /// vocabulary) are counted: the fold's `training` databases (ours) or `all` 11, held-out
    /// ones included (the authors' preprocessing).
    #[arg(long, value_name = "training|all", value_parser = parse_vocabularies)]
    pub vocabularies: Option<learn::train::VocabularySource>,
    /// How words are reduced for the bag-of-words vocabularies and the speech clustering:
    /// Snowball `stem`s (the paper's text, ours) or WordNet noun `lemma`s (the authors' code;
    /// reads WordNet 3.0 from /usr/share/wordnet, Debian's wordnet-base, or
    /// $SHOPKEEPER_WORDNET).
    #[arg(long, value_name = "stem|lemma", value_parser = parse_words)]
    pub words: Option<learn::text::WordForm>,
    /// The GRU cell of every network: PyTorch's equations (`torch`, ours) or TensorFlow 1's
    /// `GRUCell` as the authors' code builds it (`tensorflow`: the reset gate before the
    /// candidate's product, gate biases starting at 1, Glorot over `[x; h]` kernels).
    #[arg(long, value_name = "torch|tensorflow", value_parser = parse_gru)]
    pub gru: Option<learn::nets::GruCell>,
    /// Examples per batch: interactions (ours: 8), or with --window turns (the authors': 64).
    #[arg(long, value_name = "N", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
    pub batch_size: Option<usize>,
    /// Rebuild report.md / report.json from the folds of --out that have predictions.csv
    /// (e.g. committed results, which hold no model weights): nothing is trained; the settings
    /// are the folder's settings.json; with --systems, the report covers those systems only
    /// (default: every system of the folder) on the folds that have predictions of all of
    /// them; missing folds are named.
    #[arg(long)]
    pub report_only: bool,
    /// With --report-only: write the report files (report.md, report.json, the human
    /// subset's predictions, study.json) into DIR instead of --out, e.g. a second report of
    /// the same fold results.
    #[arg(long, value_name = "DIR", requires = "report_only")]
    pub report_to: Option<PathBuf>,
    /// Print report.json instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// `--window`: the whole interaction or the last N turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window(pub Option<usize>);

fn parse_window(text: &str) -> Result<Window, String> {
    match text {
        "whole" => Ok(Window(None)),
        n => match n.parse::<usize>() {
            Ok(n) if (1..=1000).contains(&n) => Ok(Window(Some(n))),
            _ => Err(format!("unknown --window {text:?} (expected whole or 1 to 1000 turns)")),
        },
    }
}

fn parse_system(text: &str) -> Result<learn::nets::System, String> {
    text.parse()
}

fn parse_protocol(text: &str) -> Result<learn::reproduce::Protocol, String> {
    learn::reproduce::Protocol::from_name(text)
        .ok_or_else(|| format!("unknown protocol {text:?} (expected ours or authors)"))
}

fn parse_keep(text: &str) -> Result<learn::train::Keep, String> {
    learn::train::Keep::from_name(text)
        .ok_or_else(|| format!("unknown --keep {text:?} (expected lowest_validation or last)"))
}

fn parse_encoding(text: &str) -> Result<learn::nets::Encoding, String> {
    learn::nets::Encoding::from_name(text)
        .ok_or_else(|| format!("unknown --encoding {text:?} (expected concatenate or sum)"))
}

fn parse_has_information(text: &str) -> Result<learn::nets::HasInformation, String> {
    learn::nets::HasInformation::from_name(text).ok_or_else(|| {
        format!("unknown --has-information {text:?} (expected equation1 or unweighted)")
    })
}

fn parse_camera_target(text: &str) -> Result<learn::train::CameraTarget, String> {
    learn::train::CameraTarget::from_name(text).ok_or_else(|| {
        format!("unknown --camera-target {text:?} (expected every or most-frequent)")
    })
}

fn parse_vocabularies(text: &str) -> Result<learn::train::VocabularySource, String> {
    learn::train::VocabularySource::from_name(text)
        .ok_or_else(|| format!("unknown --vocabularies {text:?} (expected training or all)"))
}

fn parse_words(text: &str) -> Result<learn::text::WordForm, String> {
    learn::text::WordForm::from_name(text)
        .ok_or_else(|| format!("unknown --words {text:?} (expected stem or lemma)"))
}

fn parse_gru(text: &str) -> Result<learn::nets::GruCell, String> {
    learn::nets::GruCell::from_name(text)
        .ok_or_else(|| format!("unknown --gru {text:?} (expected torch or tensorflow)"))
}

fn parse_order(text: &str) -> Result<learn::train::Order, String> {
    learn::train::Order::from_name(text)
        .ok_or_else(|| format!("unknown --order {text:?} (expected shuffled or fixed)"))
}

/// Shows the clustering stages on the run's bar.
struct Stages(ProgressBar);

impl Progress for Stages {
    fn stage(&self, stage: Stage, _work: u64) {
        self.0.set_message(format!("preparing: {}", stage.name()));
    }
}

pub fn run(args: ReproduceArgs) -> anyhow::Result<()> {
    single_threaded_matrix_products();
    let stdout = std::io::stdout();
    write(&args, &mut stdout.lock())
}

/// The settings the arguments ask for.
pub fn settings(args: &ReproduceArgs) -> anyhow::Result<Settings> {
    let mut settings = if args.quick { Settings::quick() } else { Settings::paper() };
    settings = settings.with_protocol(args.protocol);
    if let Some(keep) = args.keep {
        settings.train.keep = keep;
    }
    settings.train.linkage = learn::clustering::Linkage::from_name(&args.linkage)
        .ok_or_else(|| anyhow::anyhow!("--linkage: expected every or distinct"))?;
    if let Some(encoding) = args.encoding {
        settings.train.encoding = encoding;
    }
    if let Some(order) = args.order {
        settings.train.order = order;
    }
    if let Some(has_information) = args.has_information {
        settings.train.has_information = has_information;
    }
    if let Some(target) = args.camera_target {
        settings.train.camera_target = target;
    }
    if let Some(Window(window)) = args.window {
        settings.train.window = window;
    }
    if let Some(size) = args.batch_size {
        settings.train.batch_size = size;
    }
    if let Some(source) = args.vocabularies {
        settings.train.vocabularies = source;
    }
    if let Some(words) = args.words {
        settings.train.words = words;
    }
    if let Some(cell) = args.gru {
        settings.train.gru = cell;
    }
    if !args.report_only {
        // Lemmas need WordNet's files: say so before anything is simulated or trained.
        settings.train.words.reducer()?;
    }
    if let Some(seed) = args.seed {
        settings.train.seed = seed;
    }
    if let Some(rate) = args.coreqa_lr {
        anyhow::ensure!(rate > 0.0 && rate.is_finite(), "--coreqa-lr must be a positive number");
        settings.learning_rate_of.insert(learn::nets::System::Coreqa.name().to_owned(), rate);
    }
    if let Some(folds) = &args.folds {
        anyhow::ensure!(!folds.is_empty(), "--folds must name at least one fold");
        settings.folds = folds.clone();
        // `--folds 1,1` is fold 1 once (the library does the same).
        settings.folds.sort_unstable();
        settings.folds.dedup();
    }
    if let Some(systems) = &args.systems {
        anyhow::ensure!(!systems.is_empty(), "--systems must name at least one system");
        settings.systems = systems.clone();
    }
    if let Some(epochs) = args.epochs {
        anyhow::ensure!(epochs > 0, "--epochs must be at least 1");
        settings.train.epochs = epochs;
        settings.epochs_of.clear();
    }
    Ok(settings)
}

/// Runs the subcommand, printing the summary to `out`.
pub fn write(args: &ReproduceArgs, out: &mut impl Write) -> anyhow::Result<()> {
    if args.report_only {
        let (reproduction, missing) = learn::reproduce::report_only(
            &args.data,
            &args.out,
            learn::reproduce::ReportRequest {
                folds: args.folds.as_deref(),
                systems: args.systems.as_deref(),
                to: args.report_to.as_deref(),
            },
            |_| {},
        )
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("cannot report on {}", args.out.display()))?;
        if !missing.is_empty() {
            writeln!(
                out,
                "folds without predictions of every system reported, left out of the report: \
                 {missing:?}"
            )?;
        }
        return summary(args, &reproduction, out);
    }
    let settings = settings(args)?;
    let bars = MultiProgress::new();
    let style = |template: &str| {
        ProgressStyle::with_template(template).expect("a valid template").progress_chars("=> ")
    };
    let overall =
        bars.add(ProgressBar::new((settings.folds.len() * settings.systems.len()) as u64));
    overall.set_style(style("runs [{bar:30}] {pos}/{len} {msg} ({elapsed})"));
    // One bar per run in training (two runs train at once with --jobs 2).
    let mut runs: HashMap<(&'static str, usize), ProgressBar> = HashMap::new();
    let stages = Stages(overall.clone());
    // Where the bars draw nothing (a log file, a pipe), plain lines instead.
    let mut plain = (!std::io::stderr().is_terminal())
        .then(|| PlainLog::new(std::time::Duration::from_secs(60)));
    let result = reproduce(
        &args.data,
        &args.out,
        &settings,
        &default_device(),
        &stages,
        args.jobs,
        |event| {
            if let Some(log) = plain.as_mut()
                && let Some(line) =
                    log.line(&event, |s| settings.train_config(s).epochs, std::time::Instant::now())
            {
                eprintln!("{line}");
            }
            match event {
                Event::Simulating { done, total } => {
                    overall.set_message(format!("simulating {done}/{total} interactions"));
                }
                Event::Training { system, fold, train, .. } => match train {
                    TrainEvent::Prepared(shape) => {
                        overall.set_message(format!("training on fold {fold}"));
                        let epochs = settings.train_config(system).epochs;
                        let bar = bars.add(ProgressBar::new(epochs as u64));
                        bar.set_style(style("{prefix} [{bar:30}] epoch {pos}/{len} {msg}"));
                        bar.set_prefix(format!("{system} fold {fold}"));
                        bar.set_message(format!(
                            "{} interactions, {}",
                            shape.training_interactions,
                            shape.outputs()
                        ));
                        runs.insert((system.name(), fold), bar);
                    }
                    TrainEvent::Epoch(report) => {
                        let Some(bar) = runs.get(&(system.name(), fold)) else { return };
                        bar.set_position(report.epoch as u64);
                        bar.set_message(format!(
                            "validation loss {:.3} · speech accuracy {:.1} %",
                            report.validation.total(),
                            100.0 * report.validation_hits.speech_accuracy()
                        ));
                        if report.epoch as u64 >= bar.length().unwrap_or(0) {
                            bar.finish_and_clear();
                            runs.remove(&(system.name(), fold));
                            overall.inc(1);
                        }
                    }
                },
                Event::Skipped { fold, what } => {
                    overall.inc(if what.contains("predictions") { 0 } else { 1 });
                    overall.println(format!("fold {fold}: {what} already complete, kept"));
                }
                Event::Predicting { fold } => {
                    overall.set_position(
                        ((settings_position(&settings, fold) + 1) * settings.systems.len()) as u64,
                    );
                    overall.set_message(format!("predicting fold {fold}"));
                }
                Event::Judging => overall.set_message("judging"),
            }
        },
    );
    for bar in runs.values() {
        bar.finish_and_clear();
    }
    overall.finish_and_clear();
    // A refused run has nothing to resume.
    let refused = matches!(result, Err(learn::reproduce::ReproduceError::InUse { .. }));
    let reproduction = result.map_err(|e| anyhow::anyhow!("{e}")).with_context(|| {
        let resume = if refused { "" } else { " (rerun to resume)" };
        format!("cannot reproduce into {}{resume}", args.out.display())
    })?;
    summary(args, &reproduction, out)
}

/// Prints report.json (`--json`) or the one-screen summary.
fn summary(
    args: &ReproduceArgs,
    reproduction: &learn::reproduce::Reproduction,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    if args.json {
        serde_json::to_writer_pretty(&mut *out, reproduction)?;
        writeln!(out)?;
        return Ok(());
    }
    let dir = args.report_to.as_ref().unwrap_or(&args.out);
    writeln!(out, "report written to {}", dir.join("report.md").display())?;
    for (title, report) in
        [("all test turns", &reproduction.all_turns), ("human subset", &reproduction.human_subset)]
    {
        let cells: Vec<String> = report
            .stats
            .rates
            .iter()
            .map(|r| {
                let rate = r.rate.map_or("-".to_owned(), |x| format!("{:.0} %", 100.0 * x));
                format!("{} {} {rate}", r.system, r.subset.name())
            })
            .collect();
        writeln!(out, "{title} ({} items): {}", report.items, cells.join(", "))?;
    }
    writeln!(
        out,
        "human-subset predictions for the workbench: {}",
        dir.join("human-subset-predictions.csv").display()
    )?;
    Ok(())
}

/// The position of `fold` among the requested folds.
fn settings_position(settings: &Settings, fold: usize) -> usize {
    settings.folds.iter().position(|&f| f == fold).unwrap_or(0)
}
