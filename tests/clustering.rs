//! Speech clustering end to end: `shopkeeper cluster` on the project's own utterance sample,
//! bad input through the command and the library, and our clusters against the authors' on
//! `../shared/original` (skipped when absent). The port of R's tree cut is tested against R's
//! outputs next to it, in `learn::clustering::treecut`.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use learn::clustering::files::{ClusterRow, read_clusters};
use learn::clustering::{ClusteringConfig, adjusted_rand_index, cluster_utterances};
use server::cli::cluster::{ClusterArgs, write};
use tempfile::TempDir;

use crate::root;

/// A fresh scratch folder for one test, removed when dropped.
fn scratch(name: &str) -> TempDir {
    tempfile::Builder::new().prefix(&format!("shopkeeper-clustering-{name}-")).tempdir().unwrap()
}

fn args(utterances: &Path, out: &Path) -> ClusterArgs {
    ClusterArgs {
        utterances: utterances.to_path_buf(),
        no_symbols: false,
        out: out.to_path_buf(),
        min_cluster_size: 20,
        junk_threshold: ClusteringConfig::default().junk_threshold,
        compare: None,
        json: true,
        linkage: "every".into(),
    }
}

/// Runs the subcommand and returns its JSON summary and output rows.
fn run(args: &ClusterArgs) -> (serde_json::Value, Vec<ClusterRow>) {
    let mut printed = Vec::new();
    write(args, &mut printed).expect("shopkeeper cluster");
    let summary = serde_json::from_slice(&printed).expect("JSON summary");
    (summary, read_clusters(&args.out).expect("clusters CSV"))
}

/// The paraphrase group the fixture generator drew an utterance from (see make_utterances.py).
fn group(utterance: &str) -> &'static str {
    let has = |w: &str| utterance.contains(w);
    if has("weigh") || has("wiegh") || has("weight") {
        "weight"
    } else if has("price") || has("prise") || has("cost") || has("camra is") || has("camera is") {
        "price"
    } else if has("know") || has("kno") || has("information") {
        "unknown"
    } else if has("help") || has("hlep") || has("for you") {
        "greeting"
    } else {
        "other"
    }
}

#[test]
fn cluster_command_finds_the_paraphrase_groups() {
    let scratch = scratch("fixture");
    let dir = scratch.path();
    let input = root().join("fixtures/clustering/utterances.txt");
    let a = args(&input, &dir.join("clusters.csv"));
    let (summary, rows) = run(&a);
    let lines: Vec<String> =
        std::fs::read_to_string(&input).unwrap().lines().map(str::to_string).collect();
    let kept: Vec<&String> = lines.iter().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(rows.len(), kept.len());
    assert_eq!(summary["skipped_blank"], lines.len() - kept.len());
    for (row, line) in rows.iter().zip(&kept) {
        assert_eq!(&row.utterance, *line);
    }
    // One medoid per cluster id, and identical utterances share a cluster.
    let mut medoids: HashMap<&str, usize> = HashMap::new();
    let mut cluster_of: HashMap<&str, &str> = HashMap::new();
    for row in &rows {
        *medoids.entry(&row.cluster_id).or_default() += usize::from(row.is_medoid);
        let previous = cluster_of.insert(&row.utterance, &row.cluster_id);
        assert!(previous.is_none_or(|c| c == row.cluster_id), "{:?} split", row.utterance);
    }
    assert!(medoids.values().all(|&m| m == 1), "{medoids:?}");
    assert_eq!(summary["cluster_ids"], medoids.len());
    // The four groups of 26 paraphrases come out as clusters.
    let truth: Vec<&str> = rows.iter().map(|r| group(&r.utterance)).collect();
    let ours: Vec<&str> = rows.iter().map(|r| r.cluster_id.as_str()).collect();
    let ari = adjusted_rand_index(&truth, &ours).unwrap();
    assert!(ari > 0.8, "adjusted Rand index {ari} with the generating groups");
    // A medoid is a well-formed member, not one of the misspelt variants.
    for row in rows.iter().filter(|r| r.is_medoid && r.cluster_id != "0") {
        assert!(
            !["wieghs", "prise", "hlep", "kno ", "camra"].iter().any(|t| row.utterance.contains(t))
        );
    }
}

#[test]
fn cluster_command_compares_with_another_clustering() {
    let scratch = scratch("compare");
    let dir = scratch.path();
    let input = root().join("fixtures/clustering/utterances.txt");
    let first = args(&input, &dir.join("first.csv"));
    run(&first);
    // The command's own output (blank lines are not in it) as the reference: index 1.
    let rows = read_clusters(&first.out).unwrap();
    let text: String = rows.iter().map(|r| format!("{}\n", r.utterance)).collect();
    std::fs::write(dir.join("kept.txt"), text).unwrap();
    let second = ClusterArgs {
        compare: Some(first.out.clone()),
        ..args(&dir.join("kept.txt"), &dir.join("second.csv"))
    };
    let (summary, _) = run(&second);
    assert_eq!(summary["comparison"]["adjusted_rand_index"], 1.0);
    // A reference whose rows are other utterances is refused.
    let wrong =
        ClusterArgs { compare: Some(first.out.clone()), ..args(&input, &dir.join("third.csv")) };
    let err = write(&wrong, &mut Vec::new()).unwrap_err().to_string();
    assert!(err.contains("rows for") || err.contains("differs"), "{err}");
}

#[track_caller]
fn check_bad_input(name: &str, text: &str, expect_rows: usize, expect_ids: usize) {
    let scratch = scratch(name);
    let dir = scratch.path();
    let input = dir.join("in.txt");
    std::fs::write(&input, text).unwrap();
    let (summary, rows) = run(&args(&input, &dir.join("out.csv")));
    assert_eq!(rows.len(), expect_rows, "{name}");
    assert_eq!(summary["cluster_ids"], expect_ids, "{name}");
    let medoids = rows.iter().filter(|r| r.is_medoid).count();
    assert_eq!(medoids, expect_ids, "{name}");
}

#[test]
fn bad_input_is_handled() {
    check_bad_input("empty", "", 0, 0);
    check_bad_input("blank", "\n  \n\t\n", 0, 0);
    check_bad_input("single", "it is priced at <price> .\n", 1, 1);
    check_bad_input("identical", &"good afternoon\n".repeat(30), 30, 1);
    check_bad_input("punctuation", &"?!\n...\n".repeat(15), 30, 1);
    check_bad_input("unicode", "カメラ は いかが\nüber <PRICE>\n\u{0}\n", 3, 1);
    // Missing files and bad arguments are errors that name the problem.
    let scratch = scratch("missing");
    let dir = scratch.path();
    let err = write(&args(&dir.join("nope.txt"), &dir.join("o.csv")), &mut Vec::new()).unwrap_err();
    assert!(format!("{err:#}").contains("nope.txt"), "{err:#}");
    let zero = ClusterArgs {
        min_cluster_size: 0,
        ..args(&root().join("fixtures/clustering/utterances.txt"), &dir.join("o.csv"))
    };
    let err = write(&zero, &mut Vec::new()).unwrap_err();
    assert!(format!("{err:#}").contains("min_cluster_size"), "{err:#}");
    // Through the library too, with the baseline's configuration.
    for utterances in [vec![], vec![""], vec!["<price>"; 25], vec!["a", "b"]] {
        let c = cluster_utterances(&utterances, &ClusteringConfig::without_symbols(), &()).unwrap();
        assert_eq!(c.labels.len(), utterances.len());
        assert_eq!(c.clusters.iter().map(|s| s.size).sum::<usize>(), utterances.len());
    }
}

#[test]
fn clusters_resemble_the_authors() {
    let Some(original) = crate::original() else { return };
    // Every fifth utterance keeps the test quick in a debug build; the full comparison is the
    // `shopkeeper cluster --compare` command and `cargo bench -p learn --bench clustering`.
    // The floors sit about 0.1 below what the sample gave when this was written (0.57, 0.48).
    for (file, config, floor) in [
        ("speech_clusters_with_symbols.csv", ClusteringConfig::default(), 0.45),
        ("speech_clusters_no_symbols.csv", ClusteringConfig::without_symbols(), 0.35),
    ] {
        let rows = read_clusters(&original.join(file)).unwrap();
        let sample: Vec<&ClusterRow> = rows.iter().step_by(5).collect();
        let utterances: Vec<&str> = sample.iter().map(|r| r.utterance.as_str()).collect();
        let ours = cluster_utterances(&utterances, &config, &()).unwrap();
        let theirs: Vec<&str> = sample.iter().map(|r| r.cluster_id.as_str()).collect();
        let ari = adjusted_rand_index(&theirs, &ours.labels).unwrap();
        let their_ids: HashSet<&str> = theirs.iter().copied().collect();
        println!(
            "{file}, every 5th utterance ({}): ours {} cluster ids ({} junk), theirs {}; \
             ARI {ari:.3}",
            utterances.len(),
            ours.clusters.len(),
            ours.junk_clusters(),
            their_ids.len()
        );
        assert!(ari > floor, "{file}: adjusted Rand index {ari} with the authors' clusters");
    }
}

/// Issue 24: a problem whose distance matrices would not fit in the memory there is is refused
/// in one sentence that says how much it needs, before anything large is allocated; with the
/// memory it needs, the same problem clusters.
#[test]
fn clustering_refuses_what_would_not_fit_in_memory_and_says_how_much_it_needs() {
    use learn::clustering::{ClusteringError, cluster_utterances_within, memory_needed};
    let texts: Vec<String> =
        (0..300).map(|i| format!("the camera costs {} dollars", i % 120)).collect();
    let utterances: Vec<&str> = texts.iter().map(String::as_str).collect();
    let config = ClusteringConfig::default();
    // 300 utterances, 120 distinct: the full matrix plus the distinct one kept through linkage.
    assert_eq!(memory_needed(300, 120), (300 * 299 / 2 + 120 * 119 / 2) * 4);
    assert_eq!(memory_needed(300, 200), 300 * 299 / 2 * 4, "the distinct matrix is not kept");
    // Over distinct vectors (issue 24): only their matrix and the linkage's square copy of it.
    assert_eq!(learn::clustering::memory_needed_distinct(120), (120 * 119 / 2 + 120 * 120) * 4);
    let refused = cluster_utterances_within(&utterances, &config, &(), Some(1 << 16)).unwrap_err();
    assert!(matches!(refused, ClusteringError::Memory { utterances: 300, .. }), "{refused:?}");
    let text = refused.to_string();
    assert!(text.starts_with("clustering 300 utterances (") && text.contains("GiB"), "{text}");
    let needed = match refused {
        ClusteringError::Memory { distinct, .. } => memory_needed(300, distinct),
        _ => unreachable!(),
    };
    cluster_utterances_within(&utterances, &config, &(), Some(needed)).unwrap();
    // The refusal names the linkage that fits, and with it the same memory suffices.
    assert!(text.contains("--linkage distinct") && text.contains("GiB"), "{text}");
    let distinct = ClusteringConfig { linkage: learn::clustering::Linkage::Distinct, ..config };
    cluster_utterances_within(&utterances, &distinct, &(), Some(1 << 16)).unwrap();
}

/// Both trees' tree-cut labels: average linkage over every utterance (kodama on the full
/// matrix, how the clustering ran before issue 24) and over the distinct vectors with their
/// multiplicities (`learn::clustering::weighted`, how it runs now).
fn labels_both_ways(utterances: &[&str], config: &ClusteringConfig) -> (Vec<usize>, Vec<usize>) {
    use learn::clustering::weighted::average_linkage_of_groups;
    use learn::clustering::{UtteranceDistances, average_linkage, cutree_hybrid, vectorize};
    let vectors = vectorize(utterances, &config.vectors);
    let distances = UtteranceDistances::compute(&vectors, &|_| {}).unwrap();
    let mut full = distances.expand(&|_| {}).unwrap();
    let every = average_linkage(&mut full, utterances.len()).unwrap();
    drop(full);
    let grouped =
        average_linkage_of_groups(distances.distinct_values(), distances.of_utterance()).unwrap();
    let before = cutree_hybrid(&every, &distances, &config.tree_cut).unwrap();
    let now = cutree_hybrid(&grouped, &distances, &config.tree_cut).unwrap();
    (before, now)
}

/// Issue 24: the linkage over distinct vectors against the linkage over every utterance, on
/// simulated data and on all of the authors' 24,709 utterances (with and without symbols) when
/// they are beside the repository. Both are average linkage over the same points; on data
/// without tied distances they give the same tree (`weighted::tests`), but these data have
/// many ties (templated utterances: 231 tied heights in the simulated case) and each
/// algorithm meets tied merges in its own order, which changes later heights and so the cut.
#[test]
fn linkage_over_distinct_vectors_agrees_with_linkage_over_every_utterance() {
    let dataset = crate::nets::tiny(25);
    let simulated: Vec<&str> = dataset
        .interactions
        .iter()
        .flat_map(|i| &i.turns)
        .map(|t| t.shopkeeper.utterance.as_str())
        .filter(|u| !u.is_empty())
        .collect();
    let mut cases: Vec<(String, Vec<String>, ClusteringConfig)> = vec![(
        "simulated".into(),
        simulated.iter().map(|s| s.to_string()).collect(),
        ClusteringConfig::default(),
    )];
    if let Some(original) = crate::original() {
        for (file, config) in [
            ("speech_clusters_with_symbols.csv", ClusteringConfig::default()),
            ("speech_clusters_no_symbols.csv", ClusteringConfig::without_symbols()),
        ] {
            let rows = read_clusters(&original.join(file)).unwrap();
            cases.push((file.into(), rows.into_iter().map(|r| r.utterance).collect(), config));
        }
    }
    let mut wrong = Vec::new();
    for (name, texts, config) in &cases {
        let utterances: Vec<&str> = texts.iter().map(String::as_str).collect();
        let (before, now) = labels_both_ways(&utterances, config);
        let ari = adjusted_rand_index(&before, &now).unwrap();
        let same = before == now;
        println!("{name}: {} utterances, identical labels {same}, ARI {ari}", utterances.len());
        // Measured when this was written: simulated 0.982, the authors' 0.995 / 0.995.
        if ari < 0.97 {
            wrong.push(format!("{name}: ARI {ari}"));
        }
    }
    assert!(wrong.is_empty(), "the two linkages disagree: {wrong:?}");
}
