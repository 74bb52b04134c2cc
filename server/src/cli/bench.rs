//! `shopkeeper bench`: the speed figures the README reports, measured in one
//! run on this machine — the full default simulation, and one fold's training
//! epoch and single-turn inference of the proposed network, and the same for COREQA (its
//! epoch, the slowest of the three systems, also gives the estimate of the 11-fold run).

use anyhow::Context;
use clap::Args;
use learn::nets::{System, default_device};
use learn::reproduce::Settings;
use learn::train::TrainConfig;
use learn::train::bench::{
    benchmark, cell_benchmark, coreqa_benchmark, default_dataset, paired_benchmark,
    speech_cluster_cache,
};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Training epochs to time (after one warm-up epoch).
    #[arg(long, default_value_t = 3)]
    pub epochs: usize,
    /// Single-turn predictions to time for the percentiles.
    #[arg(long, default_value_t = 500)]
    pub turns: usize,
    /// COREQA training epochs to time (no warm-up: one epoch takes minutes).
    #[arg(long, default_value_t = 1)]
    pub coreqa_epochs: usize,
    /// COREQA single-turn greedy decodings to time.
    #[arg(long, default_value_t = 100)]
    pub coreqa_turns: usize,
    /// Which COREQA to time: the retrieve extension (`coreqa-retrieve`, 10–20 s an epoch) or
    /// the authors' network (`coreqa`, the paper's COREQA row; minutes an epoch).
    #[arg(long, default_value = "coreqa-retrieve", value_parser = coreqa_system)]
    pub coreqa_system: System,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Instead: the preprocessing at 1×, 2.5×, 5× and 10× the paper's data (200 … 2,000
    /// interactions per database; `--scale-up-to N` stops at N): matching and clustering over
    /// distinct vectors, time and peak memory, a log-log chart written to `--chart`.
    #[arg(long)]
    pub scale: bool,
    /// With `--scale`: the largest size, in interactions per database.
    #[arg(long, default_value_t = 2000)]
    pub scale_up_to: usize,
    /// With `--scale`: where the SVG chart goes.
    #[arg(long, default_value = "docs/scale.svg")]
    pub chart: std::path::PathBuf,
    /// Instead: seconds per training epoch of the proposed network on fold 0 with PyTorch's
    /// and TensorFlow's GRU cell (`reproduce --gru`), `--epochs` each after a warm-up, twice
    /// each, alternating.
    #[arg(long)]
    pub cells: bool,
}

fn coreqa_system(name: &str) -> Result<System, String> {
    match name.parse::<System>() {
        Ok(s) if s.generates() => Ok(s),
        Ok(_) => Err(format!("`{name}` is not a COREQA (coreqa or coreqa-retrieve)")),
        Err(e) => Err(e.to_string()),
    }
}

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    if args.scale {
        // The epoch timed at each size trains as `shopkeeper train` does.
        super::train::single_threaded_matrix_products();
        let rows = super::scale::measure(args.scale_up_to)?;
        super::scale::write_svg(&args.chart, &rows)?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            println!(
                "| interactions | utterances | distinct vectors | matching µs/utterance | clustering s | peak GiB | speech clusters | fold 0 prepared s | epoch s |"
            );
            println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
            for r in &rows {
                let peak = r.clustering_peak_gib.map_or("–".to_owned(), |g| format!("{g:.2}"));
                println!(
                    "| {} | {} | {} | {:.1} | {:.1} | {peak} | {} | {:.1} | {:.1} |",
                    r.interactions,
                    r.utterances,
                    r.distinct_vectors,
                    r.matching_us_per_utterance,
                    r.clustering_seconds,
                    r.speech_clusters,
                    r.prepare_seconds,
                    r.train_epoch_seconds
                );
            }
            println!("chart: {}", args.chart.display());
        }
        return Ok(());
    }
    if args.cells {
        if args.epochs == 0 {
            anyhow::bail!("--epochs must be at least 1");
        }
        super::train::single_threaded_matrix_products();
        let dataset = default_dataset().context("default dataset")?;
        let cache = speech_cluster_cache();
        let workers = TrainConfig::default().workers;
        let cells =
            cell_benchmark(&dataset, 0, args.epochs, workers, Some(&cache), &default_device())
                .context("GRU cell benchmark")?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&cells)?);
        } else {
            let [t1, t2] = cells.torch_epoch_seconds;
            let [f1, f2] = cells.tensorflow_epoch_seconds;
            println!(
                "proposed network, fold 0, s per training epoch: PyTorch's cell {t1:.2}, {t2:.2}; \
                 TensorFlow's {f1:.2}, {f2:.2} (ratio {:.2})",
                (f1 + f2) / (t1 + t2)
            );
        }
        return Ok(());
    }
    if args.epochs == 0 || args.turns == 0 || args.coreqa_epochs == 0 || args.coreqa_turns == 0 {
        anyhow::bail!("--epochs, --turns, --coreqa-epochs and --coreqa-turns must be at least 1");
    }
    super::train::single_threaded_matrix_products();
    eprintln!("[bench] simulating the default dataset");
    let simulate = learn::sim::benchmark::run(0).context("simulation benchmark")?;
    let dataset = default_dataset().context("default dataset")?;
    eprintln!(
        "[bench] training {} epochs (+1 warm-up) of the proposed network on fold 0",
        args.epochs
    );
    let cache = speech_cluster_cache();
    let nets = benchmark(
        &dataset,
        0,
        args.epochs,
        args.turns,
        TrainConfig::default().workers,
        Some(&cache),
        &default_device(),
    )
    .context("network benchmark")?;
    eprintln!(
        "[bench] training proposed and baseline at once, {} epochs (+1 warm-up) each, on fold 0",
        args.epochs
    );
    // With the threads per run that `shopkeeper reproduce` gives them.
    let paired_workers = Settings::paper().train_config(System::Proposed).workers;
    let paired = paired_benchmark(&dataset, 0, args.epochs, paired_workers, &default_device())
        .context("paired network benchmark")?;
    // As `shopkeeper reproduce --jobs 2` trains COREQA: two runs side by side (consecutive
    // folds in its queue), with the threads per run it gives them.
    let system = args.coreqa_system;
    let (coreqa_workers, at_once) = (Settings::paper().train_config(system).workers, 2);
    eprintln!(
        "[bench] training {} epoch(s) of {system} on folds 0 and 1 at once",
        args.coreqa_epochs
    );
    let coreqa = coreqa_benchmark(
        &dataset,
        system,
        0,
        args.coreqa_epochs,
        args.coreqa_turns,
        coreqa_workers,
        at_once,
        &default_device(),
    )
    .context("coreqa benchmark")?;
    // The paper's settings: 300 epochs on each of 11 folds, `at_once` runs advancing together.
    let epochs = TrainConfig::default().epochs as f64;
    let coreqa_cv_hours =
        coreqa.epoch_seconds * epochs * 11.0 / 3600.0 / coreqa.runs_at_once as f64;
    if args.json {
        let report = serde_json::json!({
            "simulate_seconds": simulate.simulate_ms / 1e3,
            "simulate": simulate,
            "train_epoch_seconds": nets.train_epoch_seconds,
            "predict_turn_ms": nets.predict_turn_ms,
            "nets": nets,
            "cross_validation_hours": paired.cross_validation_hours,
            "paired": paired,
            "coreqa_system": system,
            "coreqa_epoch_seconds": coreqa.epoch_seconds,
            "coreqa_predict_turn_ms": coreqa.predict_turn_ms,
            "coreqa_cross_validation_hours": coreqa_cv_hours,
            "coreqa": coreqa,
        });
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "simulation: {} interactions, {} turns in {:.2} s",
            simulate.interactions,
            simulate.turns,
            simulate.simulate_ms / 1e3
        );
        println!(
            "proposed network, fold 0: {:.2} s per training epoch; one-turn inference p50 {:.2} ms, p95 {:.2} ms",
            nets.train_epoch_seconds, nets.predict_turn_ms.p50, nets.predict_turn_ms.p95
        );
        println!(
            "proposed + baseline training at once (reproduce --jobs 2): {:.2} / {:.2} s per epoch each; \
             11 folds × {epochs} epochs of both ≈ {:.1} h",
            paired.proposed_epoch_seconds,
            paired.baseline_epoch_seconds,
            paired.cross_validation_hours
        );
        println!(
            "{system}, folds 0 and 1 at once: {:.1} s per training epoch each ({} words, {:.0} candidates per database); \
             one-turn greedy decoding p50 {:.1} ms, p95 {:.1} ms; 11 folds × {epochs} epochs, {} at a time ≈ {coreqa_cv_hours:.1} h",
            coreqa.epoch_seconds,
            coreqa.words,
            coreqa.mean_candidates,
            coreqa.predict_turn_ms.p50,
            coreqa.predict_turn_ms.p95,
            coreqa.runs_at_once
        );
    }
    Ok(())
}
