//! How long each run of a reproduction trained: the `seconds` column of every run's
//! `curve.csv` (committed fold results keep it), summed per fold and system, so the wall time
//! per fold and per system that the README reports comes from the results themselves. An
//! epoch's seconds are its wall time in the process that trained it; epochs restored from a
//! checkpoint keep the time of the run that trained them, so a resumed run counts each epoch
//! once.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ReproduceError;
use crate::nets::System;

/// One run's training time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingTime {
    pub fold: usize,
    pub system: String,
    pub epochs: usize,
    pub seconds: f64,
}

/// The training time of every run of `systems` in each fold directory of `folds` (fold index,
/// directory) that has a `curve.csv`; a run without one (not trained here) is left out.
pub fn read(
    folds: &[(usize, PathBuf)],
    systems: &[System],
) -> Result<Vec<TrainingTime>, ReproduceError> {
    let mut out = Vec::new();
    for (fold, dir) in folds {
        for system in systems {
            let path = dir.join(system.name()).join("curve.csv");
            if path.is_file() {
                let (epochs, seconds) = curve_seconds(&path)?;
                out.push(TrainingTime {
                    fold: *fold,
                    system: system.name().to_owned(),
                    epochs,
                    seconds,
                });
            }
        }
    }
    Ok(out)
}

/// The number of epochs and the sum of their `seconds` in the curve at `path`.
fn curve_seconds(path: &Path) -> Result<(usize, f64), ReproduceError> {
    let bad = |reason: String| ReproduceError::Curve { path: path.to_owned(), reason };
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let headers = reader.headers().map_err(|e| bad(e.to_string()))?;
    let column = headers
        .iter()
        .position(|h| h == "seconds")
        .ok_or_else(|| bad("no seconds column".to_owned()))?;
    let (mut epochs, mut seconds) = (0, 0.0);
    for (row, record) in reader.records().enumerate() {
        let record = record.map_err(|e| bad(e.to_string()))?;
        let field = record.get(column).unwrap_or_default();
        let value: f64 =
            field.parse().ok().filter(|s: &f64| s.is_finite() && *s >= 0.0).ok_or_else(|| {
                bad(format!("row {}: seconds {field:?} is not a duration", row + 2))
            })?;
        epochs += 1;
        seconds += value;
    }
    Ok((epochs, seconds))
}

/// The report's section: minutes per fold and system, and each system's total.
pub fn markdown(md: &mut String, times: &[TrainingTime]) {
    if times.is_empty() {
        return;
    }
    let mut systems: Vec<&str> = Vec::new();
    let mut folds: Vec<usize> = Vec::new();
    for t in times {
        if !systems.contains(&t.system.as_str()) {
            systems.push(&t.system);
        }
        if !folds.contains(&t.fold) {
            folds.push(t.fold);
        }
    }
    let _ = writeln!(md, "\n## Training time (the epochs' seconds in each run's curve.csv)\n");
    let _ = writeln!(
        md,
        "Wall time of the epochs as the process that trained them measured it (evaluation on the \
         validation database included; preparation and prediction not), minutes.\n"
    );
    let _ = writeln!(md, "| fold | {} |", systems.join(" | "));
    let _ = writeln!(md, "|---:|{}", "---:|".repeat(systems.len()));
    let cell = |fold: usize, system: &str| {
        times
            .iter()
            .find(|t| t.fold == fold && t.system == system)
            .map_or("–".to_owned(), |t| format!("{:.1} ({} epochs)", t.seconds / 60.0, t.epochs))
    };
    for &fold in &folds {
        let cells: Vec<String> = systems.iter().map(|s| cell(fold, s)).collect();
        let _ = writeln!(md, "| {fold} | {} |", cells.join(" | "));
    }
    let totals: Vec<String> = systems
        .iter()
        .map(|s| {
            let runs: Vec<&TrainingTime> = times.iter().filter(|t| t.system == *s).collect();
            let hours = runs.iter().map(|t| t.seconds).sum::<f64>() / 3600.0;
            let folds = if runs.len() == 1 { "fold" } else { "folds" };
            format!("**{hours:.2} h** over {} {folds}", runs.len())
        })
        .collect();
    let _ = writeln!(md, "| all | {} |", totals.join(" | "));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(curve: &str, expected: Result<(usize, f64), &str>) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.csv");
        std::fs::write(&path, curve).unwrap();
        match (curve_seconds(&path), expected) {
            (Ok(found), Ok(want)) => assert_eq!(found, want, "{curve}"),
            (Err(e), Err(want)) => {
                let e = e.to_string();
                assert!(e.contains(want) && e.contains("curve.csv"), "{e}");
            }
            (found, want) => panic!("{curve}: {found:?}, expected {want:?}"),
        }
    }

    #[test]
    fn a_curve_gives_its_epochs_and_their_seconds() {
        check("epoch,seconds,train_loss\n1,1.5,3\n2,2.25,2\n", Ok((2, 3.75)));
        check("epoch,seconds\n", Ok((0, 0.0)));
        check("epoch,train_loss\n1,3\n", Err("no seconds column"));
        check("epoch,seconds\n1,1\n2,soon\n", Err("row 3: seconds \"soon\""));
        check("epoch,seconds\n1,-1\n", Err("row 2"));
    }

    #[test]
    fn the_section_has_a_row_per_fold_and_a_total_per_system() {
        let t = |fold, system: &str, seconds| TrainingTime {
            fold,
            system: system.to_owned(),
            epochs: 300,
            seconds,
        };
        let mut md = String::new();
        markdown(
            &mut md,
            &[t(0, "proposed", 600.0), t(0, "baseline", 540.0), t(1, "proposed", 660.0)],
        );
        assert!(md.contains("| fold | proposed | baseline |"), "{md}");
        assert!(md.contains("| 0 | 10.0 (300 epochs) | 9.0 (300 epochs) |"), "{md}");
        assert!(md.contains("| 1 | 11.0 (300 epochs) | – |"), "{md}");
        assert!(md.contains("| all | **0.35 h** over 2 folds | **0.15 h** over 1 fold |"), "{md}");
    }
}
