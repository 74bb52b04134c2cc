//! Speech-clustering benchmark: distances, linkage and tree cut on one fold's worth of shopkeeper
//! utterances (~20,000), synthetic and seeded; then, when `../shared/original` is present, the
//! authors' 24,709 utterances with and without symbols, compared with their clusters.
//!
//!     cargo bench -p learn --bench clustering            (add `-- 30000` for another size)
//!     cargo bench -p learn --bench clustering -- --linkage-only   (the fastcluster comparison alone)
//!
//! Each set also times the linkage over its distinct vectors alone (issue 24) against Python's
//! fastcluster 1.x (`fastcluster.linkage(d, method="average")`, Müllner's nearest-neighbour
//! chain in C++) on the same condensed matrix, when `python3` has `fastcluster` and `numpy`
//! (`pip install fastcluster`); otherwise it says it skipped that.

use std::path::Path;
use std::time::Instant;

use learn::clustering::files::{ClusterRow, read_clusters};
use learn::clustering::selection::summarize;
use learn::clustering::weighted::weighted_average_steps;
use learn::clustering::{
    Clustering, ClusteringConfig, UtteranceDistances, adjusted_rand_index, cluster_utterances,
    vectorize,
};
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Shopkeeper-like utterances: templates × values, with crowd-worker paraphrase and ASR-like
/// noise (dropped, repeated and misspelled words) on a share of them.
fn synthetic(n: usize, seed: u64) -> Vec<String> {
    const TEMPLATES: &[&str] = &[
        "good afternoon how can i help you",
        "hello can i help you find something",
        "may i help you",
        "is there anything i can help you with today",
        "it is priced at <price>",
        "this one costs <price>",
        "the price is <price> dollars",
        "it weighs <weight>",
        "this camera weighs about <weight> grams",
        "it comes in <color>",
        "the available colors are <color>",
        "it has <preset_modes> preset modes",
        "there are <effects> picture effects",
        "the resolution is <resolution> megapixels",
        "it has a <optical_zoom> optical zoom",
        "it has <autofocus_points> autofocus points",
        "the sensor is <sensor_size>",
        "the iso goes up to <ISO>",
        "it can do long exposures up to <long_exposure>",
        "this is the <camera_name>",
        "it is a <camera_type> camera",
        "it has both <settings> settings",
        "sorry i don't know about that",
        "i'm sorry i don't have that information",
        "let me know if you have any questions",
        "thank you for coming",
        "feel free to look around",
        "this one is very popular",
        "would you like to try it",
        "it is great for travel photos",
    ];
    const VALUES: &[&str] = &[
        "350",
        "1,200",
        "black and silver",
        "red",
        "24.2",
        "30x",
        "9",
        "51",
        "1 inch",
        "25600",
        "30 seconds",
        "sony alpha 7",
        "nikon z 6",
        "mirrorless",
        "point and shoot",
        "manual and automatic",
        "499",
        "680",
        "12",
        "white",
    ];
    const FILLERS: &[&str] = &["well", "so", "yes", "um", "okay", "actually", "really", "also"];
    const NOISE: &[&str] = &["the", "a", "uh", "camra", "prise", "hlep", "wait", "know", "and"];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let template = TEMPLATES.choose(&mut rng).unwrap();
            let mut words: Vec<String> = template
                .split(' ')
                .map(|w| {
                    if w.starts_with('<') && rng.random_bool(0.4) {
                        VALUES.choose(&mut rng).unwrap().to_string()
                    } else {
                        w.to_string()
                    }
                })
                .collect();
            if rng.random_bool(0.3) {
                words.insert(0, FILLERS.choose(&mut rng).unwrap().to_string());
            }
            if rng.random_bool(0.35) {
                let at = rng.random_range(0..words.len());
                match rng.random_range(0..3) {
                    0 if words.len() > 2 => {
                        words.remove(at);
                    }
                    1 => words.insert(at, NOISE.choose(&mut rng).unwrap().to_string()),
                    _ => words[at] = NOISE.choose(&mut rng).unwrap().to_string(),
                }
            }
            words.join(" ")
        })
        .collect()
}

fn report(name: &str, utterances: &[&str], config: &ClusteringConfig) -> Clustering {
    let start = Instant::now();
    let c = cluster_utterances(utterances, config, &()).expect("clustering");
    let total = start.elapsed().as_secs_f64();
    let t = c.timings;
    let core = (t.distances + t.linkage + t.tree_cut).as_secs_f64();
    println!(
        "{name}: {} utterances, {} distinct vectors; {} cluster ids, {} junk\n  seconds: vectors \
         {:.2}, distances {:.2}, linkage {:.2}, tree cut {:.2}, medoids {:.2}; distances + linkage \
         + tree cut {core:.2}; total {total:.2}; condensed matrix {:.0} MB",
        utterances.len(),
        c.distinct_vectors,
        c.clusters.len(),
        c.junk_clusters(),
        t.vectors.as_secs_f64(),
        t.distances.as_secs_f64(),
        t.linkage.as_secs_f64(),
        t.tree_cut.as_secs_f64(),
        t.summaries.as_secs_f64(),
        (utterances.len() as f64).powi(2) / 2.0 * 4.0 / 1e6,
    );
    c
}

/// Times our weighted linkage over the distinct vectors of `utterances` (with their
/// multiplicities, as clustering runs it, and with unit sizes, fastcluster's problem) and
/// fastcluster's average linkage on the same condensed matrix; best of three each.
fn against_fastcluster(utterances: &[&str], config: &ClusteringConfig) {
    const SCRIPT: &str = "import sys, time, numpy, fastcluster\n\
        d = numpy.fromfile(sys.argv[1], dtype=numpy.float64)\n\
        best = float('inf')\n\
        for _ in range(3):\n\
        \x20   t = time.perf_counter(); fastcluster.linkage(d, method='average', preserve_input=True)\n\
        \x20   best = min(best, time.perf_counter() - t)\n\
        print(best)\n";
    let vectors = vectorize(utterances, &config.vectors);
    let distances = UtteranceDistances::compute(&vectors, &|_| {}).expect("distances");
    let mut sizes = vec![0; distances.distinct()];
    for &d in distances.of_utterance() {
        sizes[d as usize] += 1;
    }
    let time = |sizes: &[usize]| {
        (0..3)
            .map(|_| {
                let start = Instant::now();
                weighted_average_steps(distances.distinct_values(), sizes).expect("linkage");
                start.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let (weighted, unit) = (time(&sizes), time(&vec![1; sizes.len()]));
    let file = std::env::temp_dir().join(format!("clustering-bench-{}.f64", std::process::id()));
    let bytes: Vec<u8> =
        distances.distinct_values().iter().flat_map(|&v| f64::from(v).to_le_bytes()).collect();
    std::fs::write(&file, bytes).expect("the condensed matrix for fastcluster");
    let python = std::process::Command::new("python3").arg("-c").arg(SCRIPT).arg(&file).output();
    let _ = std::fs::remove_file(&file);
    let fastcluster = match python {
        Ok(out) if out.status.success() => {
            String::from_utf8_lossy(&out.stdout).trim().parse::<f64>().ok()
        }
        _ => None,
    };
    print!(
        "  linkage over the {} distinct vectors alone: ours {weighted:.3} s (multiplicities), \
         {unit:.3} s (unit sizes)",
        sizes.len()
    );
    match fastcluster {
        Some(f) => {
            println!("; fastcluster {f:.3} s; ours (unit sizes) ÷ fastcluster {:.2}", unit / f)
        }
        None => println!("; fastcluster skipped: python3 with fastcluster and numpy not found"),
    }
}

fn main() {
    let n = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(20_000);
    let linkage_only = std::env::args().any(|a| a == "--linkage-only");
    println!("rayon threads: {}", rayon::current_num_threads());
    let lines = synthetic(n, 2021);
    let utterances: Vec<&str> = lines.iter().map(String::as_str).collect();
    if linkage_only {
        println!("synthetic: {n} utterances");
    } else {
        report("synthetic", &utterances, &ClusteringConfig::default());
    }
    against_fastcluster(&utterances, &ClusteringConfig::default());

    let original = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/original");
    if !original.is_dir() {
        println!("skipped the authors' data: ../shared/original not found");
        return;
    }
    for (file, config) in [
        ("speech_clusters_with_symbols.csv", ClusteringConfig::default()),
        ("speech_clusters_no_symbols.csv", ClusteringConfig::without_symbols()),
    ] {
        let rows = read_clusters(&original.join(file)).expect("the authors' clusters");
        let utterances: Vec<&str> = rows.iter().map(|r| r.utterance.as_str()).collect();
        if linkage_only {
            println!("{file}: {} utterances", utterances.len());
            against_fastcluster(&utterances, &config);
            continue;
        }
        let ours = report(file, &utterances, &config);
        against_fastcluster(&utterances, &config);
        let theirs: Vec<&str> = rows.iter().map(|r| r.cluster_id.as_str()).collect();
        let ari = adjusted_rand_index(&theirs, &ours.labels).expect("same length");
        let ids = |labels: &[&str]| labels.iter().collect::<std::collections::HashSet<_>>().len();
        let junk = rows.iter().filter(|r| r.is_junk).map(|r| &r.cluster_id);
        println!(
            "  theirs: {} cluster ids, {} junk; adjusted Rand index ours vs theirs: {ari:.4}",
            ids(&theirs),
            junk.collect::<std::collections::HashSet<_>>().len()
        );
        junk_calibration(&rows, &utterances, &config);
    }
}

/// The junk thresholds that, on our distances, mark the authors' own clusters junk exactly as
/// they did (the rule behind `ClusteringConfig::junk_threshold`).
fn junk_calibration(rows: &[ClusterRow], utterances: &[&str], config: &ClusteringConfig) {
    let vectors = vectorize(utterances, &config.vectors);
    let distances = UtteranceDistances::compute(&vectors, &|_| {}).expect("distances");
    let mut names: Vec<&str> = rows.iter().map(|r| r.cluster_id.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    let labels: Vec<usize> =
        rows.iter().map(|r| names.binary_search(&r.cluster_id.as_str()).unwrap()).collect();
    let summaries = summarize(&labels, &distances, f64::INFINITY);
    let junk_of = |c: usize| rows[summaries[c].medoid].is_junk;
    let agreement = |t: f64| {
        (0..summaries.len()).filter(|&c| (summaries[c].intra_average > t) == junk_of(c)).count()
    };
    let thresholds: Vec<f64> = (300..=700).map(|t| f64::from(t) / 100.0).collect();
    let best = thresholds.iter().map(|&t| agreement(t)).max().unwrap_or(0);
    let fitting: Vec<f64> = thresholds.into_iter().filter(|&t| agreement(t) == best).collect();
    println!(
        "  junk thresholds agreeing on {best} of their {} clusters: {:.2} to {:.2}; at {:.2}: {}",
        summaries.len(),
        fitting.first().copied().unwrap_or(f64::NAN),
        fitting.last().copied().unwrap_or(f64::NAN),
        config.junk_threshold,
        agreement(config.junk_threshold)
    );
}
