//! `shopkeeper bench --scale` (issue 24): the preprocessing at 1× to 10× the paper's data on
//! this machine. For each size it simulates the shop (the project's 11 databases), matches
//! every shopkeeper utterance against its database (symbols for values, as training does) and
//! clusters the symbolised utterances over distinct vectors (`--linkage distinct`); it reports
//! utterances, distinct vectors, matching µs per utterance, clustering wall time and the
//! process's peak memory during clustering (Linux `VmHWM`, reset before each size), and one
//! training epoch of the proposed network on fold 0 of that data (after a warm-up epoch; the
//! fold prepared with the same linkage), as JSON and as a log-log SVG of time and memory
//! against utterances.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use learn::clustering::{ClusteringConfig, Linkage, cluster_utterances};
use learn::matching::Matcher;
use learn::nets::default_device;
use learn::sim::{Dataset, SimConfig, fixtures, simulate};
use learn::train::bench::epoch_at_scale;
use serde::Serialize;

/// Interactions per database of each size: 200 is the paper's 2,200 interactions.
pub const SIZES: [usize; 4] = [200, 500, 1000, 2000];

#[derive(Debug, Serialize)]
pub struct ScaleRow {
    pub interactions: usize,
    pub utterances: usize,
    pub distinct_vectors: usize,
    pub matching_us_per_utterance: f64,
    pub clustering_seconds: f64,
    pub clustering_peak_gib: Option<f64>,
    pub speech_clusters: usize,
    /// Preparing fold 0 for training (matching, clustering, vectorising its 9 training and
    /// 2 other databases' interactions).
    pub prepare_seconds: f64,
    /// One training epoch of the proposed network on fold 0 (training batches + validation).
    pub train_epoch_seconds: f64,
}

/// Resets the process's peak resident memory (Linux: `clear_refs` 5), so the next read of
/// `VmHWM` is the peak since now.
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn peak_gib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / (1024.0 * 1024.0))
}

/// Measures every size of [`SIZES`] up to `largest` interactions per database.
pub fn measure(largest: usize) -> anyhow::Result<Vec<ScaleRow>> {
    let databases = fixtures::databases().context("the project's databases")?;
    let bank = fixtures::utterances().context("the project's utterances")?;
    let matchers: Vec<Matcher> = databases.iter().map(Matcher::new).collect();
    let mut rows = Vec::new();
    for per in SIZES.into_iter().filter(|&p| p <= largest) {
        let config = SimConfig { interactions_per_database: per, ..SimConfig::default() };
        eprintln!("[scale] simulating {} interactions", per * databases.len());
        let interactions = simulate(&databases, &bank, &config, |_, _| {})?;
        let said: Vec<(usize, &str)> = interactions
            .iter()
            .flat_map(|i| {
                let db = databases.iter().position(|d| d.id == i.database).unwrap_or(0);
                i.turns.iter().map(move |t| (db, t.shopkeeper.utterance.as_str()))
            })
            .filter(|(_, u)| !u.is_empty())
            .collect();
        eprintln!("[scale] matching {} utterances", said.len());
        let start = Instant::now();
        let symbolised: Vec<String> = said
            .iter()
            .map(|&(db, u)| matchers[db].match_utterance(u).with_symbols.join(" "))
            .collect();
        let matching = start.elapsed().as_secs_f64() * 1e6 / said.len().max(1) as f64;
        let refs: Vec<&str> = symbolised.iter().map(String::as_str).collect();
        eprintln!("[scale] clustering them over distinct vectors");
        let clustering = ClusteringConfig { linkage: Linkage::Distinct, ..Default::default() };
        reset_peak();
        let start = Instant::now();
        let clusters = cluster_utterances(&refs, &clustering, &())?;
        let seconds = start.elapsed().as_secs_f64();
        let peak = peak_gib();
        let (utterances, distinct) = (said.len(), clusters.distinct_vectors);
        let speech_clusters = clusters.clusters.iter().filter(|c| !c.junk).count();
        // Free this size's utterances before the interactions move into the training data.
        drop(clusters);
        drop(refs);
        drop(symbolised);
        drop(said);
        eprintln!("[scale] one training epoch of the proposed network on fold 0");
        let dataset = Dataset::new(
            databases.clone(),
            interactions,
            config,
            fixtures::DATABASES_DIR,
            fixtures::UTTERANCES_DIR,
        );
        let workers = learn::train::TrainConfig::default().workers;
        let (prepare_seconds, train_epoch_seconds) =
            epoch_at_scale(&dataset, Linkage::Distinct, workers, &default_device())?;
        rows.push(ScaleRow {
            interactions: per * databases.len(),
            utterances,
            distinct_vectors: distinct,
            matching_us_per_utterance: matching,
            clustering_seconds: seconds,
            clustering_peak_gib: peak,
            speech_clusters,
            prepare_seconds,
            train_epoch_seconds,
        });
    }
    Ok(rows)
}

/// The rows as a log-log chart of clustering seconds and peak GiB against utterances.
pub fn svg(rows: &[ScaleRow]) -> String {
    let (w, h, pad) = (560.0, 320.0, 56.0);
    let xs: Vec<f64> = rows.iter().map(|r| (r.utterances as f64).log10()).collect();
    let series = [
        (
            "clustering seconds",
            "#1f5fa8",
            rows.iter().map(|r| r.clustering_seconds).collect::<Vec<_>>(),
        ),
        (
            "peak GiB",
            "#b8572a",
            rows.iter().map(|r| r.clustering_peak_gib.unwrap_or(0.0)).collect(),
        ),
    ];
    let ys: Vec<f64> =
        series.iter().flat_map(|s| s.2.iter().map(|v| v.max(1e-3).log10())).collect();
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min).floor();
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max).ceil();
        (lo, if hi > lo { hi } else { lo + 1.0 })
    };
    let ((x0, x1), (y0, y1)) = (range(&xs), range(&ys));
    let px = |x: f64| pad + (x - x0) / (x1 - x0) * (w - 2.0 * pad);
    let py = |y: f64| h - pad - (y - y0) / (y1 - y0) * (h - 2.0 * pad);
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"DejaVu Sans, sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>\n"
    );
    for e in (x0 as i32)..=(x1 as i32) {
        let x = px(e as f64);
        out += &format!(
            "<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#ddd\"/><text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">10^{e}</text>\n",
            py(y0),
            py(y1),
            h - pad + 16.0
        );
    }
    for e in (y0 as i32)..=(y1 as i32) {
        let y = py(e as f64);
        out += &format!(
            "<line x1=\"{pad}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#ddd\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">10^{e}</text>\n",
            w - pad,
            pad - 6.0,
            y + 4.0
        );
    }
    out += &format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">shopkeeper utterances</text>\n",
        w / 2.0,
        h - 12.0
    );
    for (k, (name, colour, values)) in series.iter().enumerate() {
        let points: Vec<String> = xs
            .iter()
            .zip(values)
            .map(|(x, v)| format!("{:.1},{:.1}", px(*x), py(v.max(1e-3).log10())))
            .collect();
        out += &format!(
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" points=\"{}\"/>\n",
            points.join(" ")
        );
        for (p, v) in points.iter().zip(values) {
            let (x, y) = p.split_once(',').unwrap_or(("0", "0"));
            out += &format!(
                "<circle cx=\"{x}\" cy=\"{y}\" r=\"3\" fill=\"{colour}\"/><text x=\"{x}\" y=\"{y}\" dx=\"5\" dy=\"-5\" fill=\"{colour}\">{v:.2}</text>\n"
            );
        }
        out += &format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" fill=\"{colour}\">{name}</text>\n",
            pad + 8.0,
            pad - 24.0 + 14.0 * k as f64
        );
    }
    out + "</svg>\n"
}

/// Writes the chart to `path` (its folder created).
pub fn write_svg(path: &Path, rows: &[ScaleRow]) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(path, svg(rows)).with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chart_plots_every_size_of_both_series() {
        let row = |utterances, seconds, gib| ScaleRow {
            interactions: utterances / 10,
            utterances,
            distinct_vectors: utterances / 70,
            matching_us_per_utterance: 9.0,
            clustering_seconds: seconds,
            clustering_peak_gib: Some(gib),
            speech_clusters: 300,
            prepare_seconds: 1.0,
            train_epoch_seconds: 2.0,
        };
        let svg = svg(&[row(25_000, 0.5, 0.09), row(250_000, 3.2, 0.37)]);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<circle").count(), 4);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains(">3.20<") && svg.contains(">0.37<") && svg.contains("10^5"));
    }
}
