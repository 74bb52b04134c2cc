//! `shopkeeper cluster`: shopkeeper speech clustering (paper §4.2.4) of a file of utterances,
//! one CSV row per utterance, optionally compared with another clustering by adjusted Rand index.
//! The clustering is `learn::clustering`'s; this file reads, reports progress and writes.

use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use learn::clustering::files::{read_clusters, read_utterances, write_clusters};
use learn::clustering::{
    Clustering, ClusteringConfig, JUNK_THRESHOLD, Progress, Stage, adjusted_rand_index,
    cluster_utterances,
};
use serde::Serialize;

/// The `--help` text (the command's one-line `about` is its doc comment in `cli/mod.rs`).
pub const LONG_ABOUT: &str = "Cluster shopkeeper utterances as the paper does (§4.2.4): \
    n-gram, keyword, number and attribute-symbol vectors (weights 1, 3, 3, 9), Euclidean \
    distances, average linkage, Dynamic Tree Cut (cutreeHybrid, deepSplit 4, PAM stage not \
    respecting the dendrogram), junk clusters and one medoid per cluster. Blank lines are \
    skipped (silence is not clustered). The output CSV has one row per utterance: cluster_id \
    (0 = left unassigned by the tree cut), is_medoid, is_junk, utterance. With --compare, the \
    adjusted Rand index against another clustering of the same lines is printed too. About \
    20,000 utterances take under a minute on two cores.";

#[derive(Debug, Args)]
pub struct ClusterArgs {
    /// Utterances: a text file with one per line, or a CSV file (.csv) with an `Utterance`
    /// column such as the authors' speech_clusters_*.csv.
    #[arg(long, value_name = "FILE.txt")]
    pub utterances: PathBuf,
    /// Leave out the attribute-symbol vector (the baseline's clustering).
    #[arg(long)]
    pub no_symbols: bool,
    /// Output CSV (cluster_id, is_medoid, is_junk, utterance).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// The tree cut's minimum cluster size (R's minClusterSize).
    #[arg(long, default_value_t = 20)]
    pub min_cluster_size: usize,
    /// A cluster is junk when its intra-cluster average distance (clv's) exceeds this.
    #[arg(long, default_value_t = JUNK_THRESHOLD)]
    pub junk_threshold: f64,
    /// A clustering of the same utterances to compare with, rows in the input's order: one of
    /// our clusters CSVs or the authors' speech_clusters_*.csv.
    #[arg(long, value_name = "FILE.csv")]
    pub compare: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Over what the average linkage runs: `every` utterance (kodama on the full matrix, what
    /// every result so far used) or the `distinct` vectors with their multiplicities (memory
    /// grows with the square of the distinct vectors only; the same tree but where merge
    /// heights tie — on the authors' utterances ARI 0.995 with `every`).
    #[arg(long, default_value = "every", value_parser = ["every", "distinct"])]
    pub linkage: String,
}

/// What the subcommand reports.
#[derive(Debug, Serialize)]
struct Summary {
    utterances: usize,
    skipped_blank: usize,
    distinct_vectors: usize,
    features: Features,
    cluster_ids: usize,
    unassigned: usize,
    junk_clusters: usize,
    /// Cluster ids that are not junk, plus one for silence (how the paper counts 143 and 553).
    speech_clusters: usize,
    seconds: Seconds,
    comparison: Option<Comparison>,
    out: String,
}

#[derive(Debug, Serialize)]
struct Features {
    ngrams: usize,
    keywords: usize,
    numbers: usize,
    symbols: usize,
}

#[derive(Debug, Serialize)]
struct Seconds {
    vectors: f64,
    distances: f64,
    linkage: f64,
    tree_cut: f64,
    summaries: f64,
}

#[derive(Debug, Serialize)]
struct Comparison {
    file: String,
    cluster_ids: usize,
    adjusted_rand_index: f64,
}

pub fn run(args: ClusterArgs) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    write(&args, &mut stdout.lock())
}

/// Runs the subcommand, printing the summary to `out` (tests pass a buffer).
pub fn write(args: &ClusterArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let lines = read_utterances(&args.utterances)?;
    let kept: Vec<usize> = (0..lines.len()).filter(|&i| !lines[i].trim().is_empty()).collect();
    let utterances: Vec<&str> = kept.iter().map(|&i| lines[i].as_str()).collect();
    let mut config = if args.no_symbols {
        ClusteringConfig::without_symbols()
    } else {
        ClusteringConfig::default()
    };
    config.tree_cut.min_cluster_size = args.min_cluster_size;
    config.junk_threshold = args.junk_threshold;
    config.linkage = learn::clustering::Linkage::from_name(&args.linkage)
        .ok_or_else(|| anyhow::anyhow!("--linkage: expected every or distinct"))?;
    // Check the reference before the (long) clustering.
    let reference = match &args.compare {
        None => None,
        Some(path) => Some((path, reference_labels(path, &lines, &kept)?)),
    };

    let bar = Bar::new();
    let clustering = cluster_utterances(&utterances, &config, &bar)
        .with_context(|| format!("cannot cluster {}", args.utterances.display()))?;
    bar.0.finish_and_clear();
    write_clusters(&args.out, &utterances, &clustering)?;

    let comparison = match reference {
        None => None,
        Some((path, theirs)) => Some(Comparison {
            file: path.display().to_string(),
            cluster_ids: theirs.iter().collect::<HashSet<_>>().len(),
            adjusted_rand_index: adjusted_rand_index(&theirs, &clustering.labels)?,
        }),
    };
    let summary = summarize(args, &lines, &clustering, comparison);
    if args.json {
        serde_json::to_writer_pretty(&mut *out, &summary)?;
        writeln!(out)?;
    } else {
        render(&summary, out)?;
    }
    Ok(())
}

/// The cluster ids of the kept input lines in `path`, whose rows must hold the same utterances
/// as the input lines.
fn reference_labels(path: &Path, lines: &[String], kept: &[usize]) -> anyhow::Result<Vec<String>> {
    let mut theirs = read_clusters(path)?;
    if theirs.len() != lines.len() {
        bail!("{} has {} rows for {} input utterances", path.display(), theirs.len(), lines.len());
    }
    if let Some(i) = (0..lines.len()).find(|&i| theirs[i].utterance != lines[i]) {
        bail!("{}:{}: the utterance differs from input line {}", path.display(), i + 2, i + 1);
    }
    Ok(kept.iter().map(|&i| std::mem::take(&mut theirs[i].cluster_id)).collect())
}

fn summarize(
    args: &ClusterArgs,
    lines: &[String],
    c: &Clustering,
    comparison: Option<Comparison>,
) -> Summary {
    let seconds = |d: Duration| d.as_secs_f64();
    let t = c.timings;
    let unassigned = c.cluster(0).map_or(0, |s| s.size);
    Summary {
        utterances: c.labels.len(),
        skipped_blank: lines.len() - c.labels.len(),
        distinct_vectors: c.distinct_vectors,
        features: Features {
            ngrams: c.features[0],
            keywords: c.features[1],
            numbers: c.features[2],
            symbols: c.features[3],
        },
        cluster_ids: c.clusters.len(),
        unassigned,
        junk_clusters: c.junk_clusters(),
        speech_clusters: c.clusters.len() - c.junk_clusters() + 1,
        seconds: Seconds {
            vectors: seconds(t.vectors),
            distances: seconds(t.distances),
            linkage: seconds(t.linkage),
            tree_cut: seconds(t.tree_cut),
            summaries: seconds(t.summaries),
        },
        comparison,
        out: args.out.display().to_string(),
    }
}

fn render(s: &Summary, out: &mut impl Write) -> anyhow::Result<()> {
    let f = &s.features;
    writeln!(
        out,
        "clustered {} utterances ({} distinct vectors; features: {} n-grams, {} keywords, {} \
         numbers, {} symbols; {} blank lines skipped)",
        s.utterances,
        s.distinct_vectors,
        f.ngrams,
        f.keywords,
        f.numbers,
        f.symbols,
        s.skipped_blank
    )?;
    writeln!(
        out,
        "{} cluster ids ({} utterances unassigned, id 0), {} junk: {} speech clusters with silence",
        s.cluster_ids, s.unassigned, s.junk_clusters, s.speech_clusters
    )?;
    let t = &s.seconds;
    writeln!(
        out,
        "seconds: vectors {:.2}, distances {:.2}, linkage {:.2}, tree cut {:.2}, medoids {:.2}",
        t.vectors, t.distances, t.linkage, t.tree_cut, t.summaries
    )?;
    if let Some(c) = &s.comparison {
        writeln!(
            out,
            "adjusted Rand index against {} ({} cluster ids): {:.4}",
            c.file, c.cluster_ids, c.adjusted_rand_index
        )?;
    }
    writeln!(out, "wrote {}", s.out)?;
    Ok(())
}

/// The terminal progress bar (hidden when stderr is not a terminal).
struct Bar(ProgressBar);

impl Bar {
    fn new() -> Self {
        let bar = ProgressBar::new_spinner();
        bar.enable_steady_tick(Duration::from_millis(120));
        Bar(bar)
    }
}

impl Progress for Bar {
    fn stage(&self, stage: Stage, work: u64) {
        let template = if work > 0 {
            "{spinner} {msg} [{bar:30}] {human_pos}/{human_len} pairs ({eta})"
        } else {
            "{spinner} {msg} ({elapsed})"
        };
        if let Ok(style) = ProgressStyle::with_template(template) {
            self.0.set_style(style.progress_chars("=> "));
        }
        self.0.set_length(work);
        self.0.set_position(0);
        self.0.set_message(stage.name());
    }

    fn advance(&self, done: u64) {
        self.0.set_position(done);
    }
}
