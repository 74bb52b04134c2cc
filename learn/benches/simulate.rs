//! `cargo bench -p learn --bench simulate`: the full default simulation
//! (2,200 interactions from the embedded fixtures), `BENCH_RUNS` times
//! (default 5), one JSON line per run and the median.

fn main() {
    let runs: usize = std::env::var("BENCH_RUNS").ok().and_then(|r| r.parse().ok()).unwrap_or(5);
    let mut times = Vec::with_capacity(runs);
    for run in 1..=runs.max(1) {
        match learn::sim::benchmark::run(0) {
            Ok(report) => {
                println!("run {run}: {}", serde_json::to_string(&report).unwrap_or_default());
                times.push(report.load_ms + report.simulate_ms + report.write_ms);
            }
            Err(err) => {
                eprintln!("error: {err}");
                std::process::exit(1);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    println!("median total: {:.0} ms over {} runs", times[times.len() / 2], times.len());
}
