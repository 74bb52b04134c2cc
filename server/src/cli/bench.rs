//! `shopkeeper bench`: the speed figures the README reports, measured in one
//! run on this machine — the full default simulation, and one fold's training
//! epoch and single-turn inference of the proposed network.

use anyhow::Context;
use clap::Args;
use learn::nets::default_device;
use learn::train::TrainConfig;
use learn::train::bench::{benchmark, default_dataset};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Training epochs to time (after one warm-up epoch).
    #[arg(long, default_value_t = 3)]
    pub epochs: usize,
    /// Single-turn predictions to time for the percentiles.
    #[arg(long, default_value_t = 500)]
    pub turns: usize,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    if args.epochs == 0 || args.turns == 0 {
        anyhow::bail!("--epochs and --turns must be at least 1");
    }
    super::train::single_threaded_matrix_products();
    eprintln!("[bench] simulating the default dataset");
    let simulate = learn::sim::benchmark::run(0).context("simulation benchmark")?;
    let dataset = default_dataset().context("default dataset")?;
    eprintln!(
        "[bench] training {} epochs (+1 warm-up) of the proposed network on fold 0",
        args.epochs
    );
    let cache = std::env::temp_dir().join("shopkeeper-bench-speech-clusters.csv");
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
    if args.json {
        let report = serde_json::json!({
            "simulate_seconds": simulate.simulate_ms / 1e3,
            "simulate": simulate,
            "train_epoch_seconds": nets.train_epoch_seconds,
            "predict_turn_ms": nets.predict_turn_ms,
            "nets": nets,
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
    }
    Ok(())
}
