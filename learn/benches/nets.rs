//! The networks' benchmark (issue 6): seconds per training epoch of the proposed network on
//! fold 0 of the default simulated data, and one-turn inference p50 / p95, printed as JSON.
//!
//!     cargo bench -p learn --bench nets            (`-- EPOCHS TURNS WORKERS`, default 3 500 2)

use learn::nets::default_device;
use learn::train::TrainConfig;
use learn::train::bench::{benchmark, default_dataset, speech_cluster_cache};

fn main() {
    // SAFETY: nothing else runs yet. candle gives matrix products to rayon unless this is 1,
    // which on products this small costs more than it gains; the training splits its batches
    // over threads itself.
    unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let epochs = args.first().copied().unwrap_or(3);
    let turns = args.get(1).copied().unwrap_or(500);
    let workers = args.get(2).copied().unwrap_or(TrainConfig::default().workers);
    let dataset = default_dataset().expect("the default simulation runs");
    let cache = speech_cluster_cache();
    let report = benchmark(&dataset, 0, epochs, turns, workers, Some(&cache), &default_device())
        .expect("the benchmark runs");
    println!("{}", serde_json::to_string_pretty(&report).expect("serialisable"));
}
