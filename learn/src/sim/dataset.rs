//! A simulated dataset on disk: `simulation.json` (how it was made and its
//! summary), `interactions.csv` and `databases/<id>.csv` (the databases used).
//! Writing goes to a hidden sibling folder renamed into place at the end, so a
//! failed run never leaves a partial output folder.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::shop::Database;
use crate::sim::record::{Interaction, load_interactions, write_interactions};
use crate::sim::summary::Summary;
use crate::sim::{SimConfig, SimError};

/// The format tag in `simulation.json`; bump it when a file format changes.
pub const FORMAT: &str = "shopkeeper-simulation/1";
pub const MANIFEST_FILE: &str = "simulation.json";
pub const INTERACTIONS_FILE: &str = "interactions.csv";
pub const DATABASES_DIR: &str = "databases";

/// How a dataset was made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub config: SimConfig,
    /// Database ids in simulation order.
    pub databases: Vec<String>,
    /// Where the databases and utterances came from, as given.
    pub database_source: String,
    pub utterance_source: String,
    pub summary: Summary,
}

/// A simulated dataset: the databases, the interactions and how they were made.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    pub manifest: Manifest,
    pub databases: Vec<Database>,
    pub interactions: Vec<Interaction>,
}

fn write_file(path: &Path, text: &str) -> Result<(), SimError> {
    std::fs::write(path, text).map_err(|source| SimError::Write { path: path.to_owned(), source })
}

impl Dataset {
    /// Bundles a simulation's inputs and output with its manifest and summary.
    pub fn new(
        databases: Vec<Database>,
        interactions: Vec<Interaction>,
        config: SimConfig,
        database_source: &str,
        utterance_source: &str,
    ) -> Dataset {
        let manifest = Manifest {
            format: FORMAT.to_owned(),
            databases: databases.iter().map(|db| db.id.clone()).collect(),
            database_source: database_source.to_owned(),
            utterance_source: utterance_source.to_owned(),
            summary: Summary::of(&databases, &interactions),
            config,
        };
        Dataset { manifest, databases, interactions }
    }

    /// The database an interaction took place in.
    pub fn database(&self, id: &str) -> Option<&Database> {
        self.databases.iter().find(|db| db.id == id)
    }

    /// Writes the dataset to `out`, replacing an earlier simulation there.
    pub fn write(&self, out: &Path) -> Result<(), SimError> {
        let fail =
            |message: &str| SimError::Output { path: out.to_owned(), message: message.to_owned() };
        if out.exists() {
            let ours = out.join(MANIFEST_FILE).is_file();
            let empty = std::fs::read_dir(out).map(|mut d| d.next().is_none()).unwrap_or(false);
            if !out.is_dir() || !(ours || empty) {
                return Err(fail(
                    "exists and is not a simulation output folder; remove it or choose another --out",
                ));
            }
        }
        let name = out.file_name().ok_or_else(|| fail("is not a folder name"))?.to_string_lossy();
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent)
            .map_err(|source| SimError::Write { path: parent.clone(), source })?;
        let partial = parent.join(format!(".{name}.partial-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&partial);
        let written = self.write_into(&partial).and_then(|()| {
            let old = parent.join(format!(".{name}.old-{}", std::process::id()));
            if out.exists() {
                std::fs::rename(out, &old)
                    .map_err(|source| SimError::Write { path: out.to_owned(), source })?;
            }
            std::fs::rename(&partial, out)
                .map_err(|source| SimError::Write { path: out.to_owned(), source })?;
            let _ = std::fs::remove_dir_all(&old);
            Ok(())
        });
        if written.is_err() {
            let _ = std::fs::remove_dir_all(&partial);
        }
        written
    }

    fn write_into(&self, dir: &Path) -> Result<(), SimError> {
        let dbs = dir.join(DATABASES_DIR);
        std::fs::create_dir_all(&dbs)
            .map_err(|source| SimError::Write { path: dbs.clone(), source })?;
        for db in &self.databases {
            write_file(&dbs.join(format!("{}.csv", db.id)), &db.to_csv_string())?;
        }
        write_file(&dir.join(INTERACTIONS_FILE), &write_interactions(&self.interactions))?;
        let manifest = serde_json::to_string_pretty(&self.manifest).expect("manifest serialises");
        write_file(&dir.join(MANIFEST_FILE), &(manifest + "\n"))
    }

    /// Reads a dataset folder written by [`Dataset::write`].
    pub fn load(dir: &Path) -> Result<Dataset, SimError> {
        let path = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path)
            .map_err(|source| SimError::Read { path: path.clone(), source })?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| SimError::Output {
            path: path.clone(),
            message: format!("line {}: {e}", e.line()),
        })?;
        if manifest.format != FORMAT {
            return Err(SimError::Output {
                path,
                message: format!("format {:?} is not {FORMAT:?}", manifest.format),
            });
        }
        let mut databases = Database::load_dir(&dir.join(DATABASES_DIR))?;
        databases.sort_by_key(|db| manifest.databases.iter().position(|id| *id == db.id));
        let interactions = load_interactions(&dir.join(INTERACTIONS_FILE))?;
        if let Some(i) =
            interactions.iter().find(|i| !databases.iter().any(|db| db.id == i.database))
        {
            return Err(SimError::Output {
                path: dir.join(INTERACTIONS_FILE),
                message: format!(
                    "interaction {} uses database {:?}, not in {DATABASES_DIR}/",
                    i.id, i.database
                ),
            });
        }
        Ok(Dataset { manifest, databases, interactions })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{fixtures, simulate};

    fn dataset() -> Dataset {
        let databases = fixtures::databases().unwrap();
        let bank = fixtures::utterances().unwrap();
        let config = SimConfig { interactions_per_database: 1, ..SimConfig::default() };
        let interactions = simulate(&databases, &bank, &config, |_, _| {}).unwrap();
        Dataset::new(
            databases,
            interactions,
            config,
            fixtures::DATABASES_DIR,
            fixtures::UTTERANCES_DIR,
        )
    }

    #[test]
    fn writes_replaces_and_loads_a_dataset_folder() {
        let scratch = tempfile::tempdir().unwrap();
        let root = scratch.path();
        let out = root.join("sim");
        let data = dataset();
        data.write(&out).unwrap();
        data.write(&out).unwrap();
        assert_eq!(Dataset::load(&out).unwrap(), data);
        let leftovers: Vec<_> =
            std::fs::read_dir(root).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(leftovers, ["sim"], "no partial or old folders remain");
    }

    #[test]
    fn refuses_to_overwrite_other_folders() {
        let scratch = tempfile::tempdir().unwrap();
        let root = scratch.path();
        std::fs::write(root.join("notes.txt"), "mine").unwrap();
        let err = dataset().write(root).unwrap_err().to_string();
        assert!(err.contains("is not a simulation output folder"), "{err}");
        assert!(root.join("notes.txt").exists());
    }
}
