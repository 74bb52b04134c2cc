//! The port against R: `fixtures/clustering/` holds point sets, R's `hclust(average)` trees and
//! R's cutreeHybrid labels for every parameter set in `cases.csv`, written by
//! `fixtures/clustering/treecut_reference.R` (dynamicTreeCut 1.63-1).

use std::path::{Path, PathBuf};

use super::{HybridParams, cutree_hybrid};
use crate::clustering::distances::Condensed;
use crate::clustering::linkage::{Hclust, average_linkage};

const DATA: [&str; 4] = ["blobs2d", "nested3d", "ties", "tiny"];

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/clustering").join(name)
}

fn records(name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut reader = csv::Reader::from_path(fixture(name)).unwrap();
    let header = reader.headers().unwrap().iter().map(str::to_string).collect();
    let rows = reader.records().map(|r| r.unwrap().iter().map(str::to_string).collect()).collect();
    (header, rows)
}

/// R's `dist(x)`: the same additions in the same order, so bit-identical doubles.
fn distances(data: &str) -> Condensed<f64> {
    let (_, rows) = records(&format!("{data}.points.csv"));
    let x: Vec<Vec<f64>> =
        rows.iter().map(|r| r.iter().map(|v| v.parse().unwrap()).collect()).collect();
    let mut values = Vec::new();
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let sum: f64 = x[i].iter().zip(&x[j]).map(|(a, b)| (a - b) * (a - b)).sum();
            values.push(sum.sqrt());
        }
    }
    Condensed::new(x.len(), values).unwrap()
}

fn r_tree(data: &str) -> Hclust {
    let (_, rows) = records(&format!("{data}.hclust.csv"));
    let merge = rows.iter().map(|r| [r[0].parse().unwrap(), r[1].parse().unwrap()]).collect();
    let height = rows.iter().map(|r| r[2].parse().unwrap()).collect();
    Hclust::new(merge, height).unwrap()
}

/// The parameter sets of `cases.csv` for a tree whose largest height is `max_height`.
fn cases(max_height: f64) -> Vec<(String, HybridParams)> {
    let (header, rows) = records("cases.csv");
    let col =
        |row: &[String], name: &str| row[header.iter().position(|h| h == name).unwrap()].clone();
    let optional = |v: String| (v != "NA").then(|| v.parse::<f64>().unwrap());
    rows.iter()
        .map(|r| {
            let flag = |name: &str| col(r, name) == "TRUE";
            let params = HybridParams {
                min_cluster_size: col(r, "minClusterSize").parse().unwrap(),
                deep_split: col(r, "deepSplit").parse().unwrap(),
                pam_stage: flag("pamStage"),
                pam_respects_dendro: flag("pamRespectsDendro"),
                use_medoids: flag("useMedoids"),
                respect_small_clusters: flag("respectSmallClusters"),
                cut_height: optional(col(r, "cutHeightFraction")).map(|f| f * max_height),
                max_pam_dist: optional(col(r, "maxPamDist")),
                ..HybridParams::default()
            };
            (col(r, "name"), params)
        })
        .collect()
}

fn r_labels(data: &str) -> (Vec<String>, Vec<Vec<usize>>) {
    let (header, rows) = records(&format!("{data}.labels.csv"));
    let columns = (0..header.len()).map(|c| rows.iter().map(|r| r[c].parse().unwrap()).collect());
    (header.clone(), columns.collect())
}

#[track_caller]
fn check(data: &str, tree: &Hclust, distances: &Condensed<f64>) {
    let max_height = tree.height().iter().copied().fold(0.0, f64::max);
    let (names, expected) = r_labels(data);
    let mut failures = Vec::new();
    for (name, params) in cases(max_height) {
        let column = names.iter().position(|n| *n == name).unwrap();
        let got = cutree_hybrid(tree, distances, &params).unwrap();
        if got != expected[column] {
            failures.push(name);
        }
    }
    assert!(failures.is_empty(), "{data}: labels differ from R for {failures:?}");
}

#[test]
fn labels_equal_r_on_r_trees() {
    for data in DATA {
        check(data, &r_tree(data), &distances(data));
    }
}

#[test]
fn kodama_trees_equal_r_trees_without_ties() {
    for data in ["blobs2d", "nested3d", "tiny"] {
        let d = distances(data);
        let mut values = d.values().to_vec();
        let ours = average_linkage(&mut values, d.observations()).unwrap();
        let r = r_tree(data);
        assert_eq!(ours.merge(), r.merge(), "{data}");
        for (a, b) in ours.height().iter().zip(r.height()) {
            assert!((a - b).abs() <= 1e-9 * b.max(1.0), "{data}: height {a} vs {b}");
        }
        check(data, &ours, &d);
    }
}

#[test]
fn f32_distances_give_the_same_labels() {
    // Production stores distances as f32; on these data that changes no decision.
    for data in ["blobs2d", "nested3d"] {
        let d = distances(data);
        let single =
            Condensed::new(d.observations(), d.values().iter().map(|&v| v as f32).collect())
                .unwrap();
        let mut values = single.values().to_vec();
        let tree = average_linkage(&mut values, single.observations()).unwrap();
        let max_height = tree.height().iter().copied().fold(0.0, f64::max);
        let (names, expected) = r_labels(data);
        for (name, params) in cases(max_height) {
            let column = names.iter().position(|n| *n == name).unwrap();
            assert_eq!(
                cutree_hybrid(&tree, &single, &params).unwrap(),
                expected[column],
                "{data} {name}"
            );
        }
    }
}
