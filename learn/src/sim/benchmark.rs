//! The simulator's benchmark: the full default dataset (11 databases × 200
//! interactions from the embedded fixtures), timed from simulation to the
//! interactions file in memory. `cargo bench -p learn --bench simulate` and
//! `shopkeeper bench` report it.

use std::time::Instant;

use serde::Serialize;

use crate::sim::record::write_interactions;
use crate::sim::{SimConfig, SimError, Summary, fixtures, simulate};

/// Times of one benchmark run, in milliseconds.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub interactions: usize,
    pub turns: usize,
    /// Loading the embedded databases and utterance resources.
    pub load_ms: f64,
    pub simulate_ms: f64,
    /// Writing `interactions.csv` to memory.
    pub write_ms: f64,
    pub csv_bytes: usize,
}

/// Runs the default simulation once with `seed`.
pub fn run(seed: u64) -> Result<Report, SimError> {
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let start = Instant::now();
    let databases = fixtures::databases()?;
    let bank = fixtures::utterances()?;
    let load_ms = ms(start);
    let start = Instant::now();
    let config = SimConfig { seed, ..SimConfig::default() };
    let interactions = simulate(&databases, &bank, &config, |_, _| {})?;
    let simulate_ms = ms(start);
    let start = Instant::now();
    let csv = write_interactions(&interactions);
    let write_ms = ms(start);
    let summary = Summary::of(&databases, &interactions);
    Ok(Report {
        interactions: summary.interactions,
        turns: summary.turns,
        load_ms,
        simulate_ms,
        write_ms,
        csv_bytes: csv.len(),
    })
}
