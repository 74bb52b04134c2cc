//! The shop simulator (paper §3): product databases that change over time,
//! customer–shopkeeper interactions generated from action transitions and
//! if-then logic, utterances from resources, and ASR noise on the customer's
//! speech. It is the source of all training data and of the ground truth the
//! judge and the workbench rely on.
//!
//! A key design decision is that every interaction draws from its own seeded
//! stream (`ChaCha8` with stream = interaction id), so a dataset is a pure
//! function of the seed, the databases and the resources, byte for byte.

pub mod action;
pub mod asr;
pub mod benchmark;
pub mod dataset;
pub mod fixtures;
pub mod interaction;
pub mod memory;
pub mod policy;
pub mod record;
pub mod summary;
pub mod utterances;
pub mod voice;

use std::path::PathBuf;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use action::{
    Actor, CustomerAction, Location, ShopkeeperAction, SpatialFormation, StateTarget, UnknownCode,
};
pub use asr::{AsrKind, AsrModel};
pub use dataset::{Dataset, Manifest};
pub use policy::Policy;
pub use record::{
    Interaction, InteractionsError, Step, Turn, load_interactions, read_interactions,
};
pub use summary::Summary;
pub use utterances::{Dialect, Mention, UtteranceBank, UtteranceError};

use crate::shop::{Database, DatabaseError};
use interaction::Episode;
use voice::Voicing;

/// The paper's number of interactions per database (§3.2).
pub const INTERACTIONS_PER_DATABASE: usize = 200;

/// Everything that decides a simulated dataset besides its inputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    pub seed: u64,
    pub interactions_per_database: usize,
    pub policy: Policy,
    pub asr: AsrModel,
}

impl Default for SimConfig {
    fn default() -> SimConfig {
        SimConfig {
            seed: 0,
            interactions_per_database: INTERACTIONS_PER_DATABASE,
            policy: Policy::default(),
            asr: AsrModel::PAPER,
        }
    }
}

/// Why a simulation could not run or its output could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Database(#[from] DatabaseError),
    #[error(transparent)]
    Utterances(#[from] UtteranceError),
    #[error(transparent)]
    Interactions(#[from] InteractionsError),
    #[error("invalid simulation settings: {0}")]
    Config(String),
    #[error("no product databases to simulate")]
    NoDatabases,
    #[error("database id {0:?} appears twice; database file names must differ")]
    DuplicateDatabase(String),
    #[error("{path}: cannot write: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
}

/// Simulates `config.interactions_per_database` interactions in each database,
/// database by database; `progress(done, total)` is called after each one.
pub fn simulate(
    databases: &[Database],
    bank: &UtteranceBank,
    config: &SimConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<Interaction>, SimError> {
    if let Some(problem) = config.policy.problem() {
        return Err(SimError::Config(problem));
    }
    if !config.asr.is_valid() {
        return Err(SimError::Config("ASR rates must be in 0..=1 and sum to 1".to_owned()));
    }
    if config.interactions_per_database == 0 {
        return Err(SimError::Config("at least one interaction per database".to_owned()));
    }
    if databases.is_empty() {
        return Err(SimError::NoDatabases);
    }
    for (i, db) in databases.iter().enumerate() {
        if databases[..i].iter().any(|other| other.id == db.id) {
            return Err(SimError::DuplicateDatabase(db.id.clone()));
        }
    }
    let per = config.interactions_per_database;
    let total = per * databases.len();
    let mut interactions = Vec::with_capacity(total);
    for (d, db) in databases.iter().enumerate() {
        let voicing = Voicing::new(db, bank);
        for k in 0..per {
            let id = d * per + k;
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            rng.set_stream(id as u64);
            let episode = Episode::new(db, bank, &voicing, &config.policy, &config.asr, rng);
            interactions.push(episode.run(id));
            progress(id + 1, total);
        }
    }
    Ok(interactions)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shop::{Attribute, Cell};

    fn run(databases: &[Database], seed: u64, per: usize) -> Vec<Interaction> {
        let bank = fixtures::utterances().unwrap();
        let config = SimConfig { seed, interactions_per_database: per, ..SimConfig::default() };
        simulate(databases, &bank, &config, |_, _| {}).unwrap()
    }

    #[test]
    fn the_seed_decides_everything() {
        let dbs = fixtures::databases().unwrap();
        let a = run(&dbs[..3], 7, 20);
        assert_eq!(a, run(&dbs[..3], 7, 20));
        assert_ne!(a, run(&dbs[..3], 8, 20));
        assert_eq!(a.iter().map(|i| i.id).collect::<Vec<_>>(), (0..60).collect::<Vec<_>>());
        assert_eq!(a[20].database, dbs[1].id);
    }

    #[test]
    fn an_empty_cell_is_never_offered_and_gets_not_sure_when_asked() {
        let mut db = fixtures::databases().unwrap().remove(0);
        let gap = Cell { camera: 1, attribute: Attribute::Price };
        db.rows[gap.camera][gap.attribute.index()] = None;
        let interactions = run(std::slice::from_ref(&db), 3, 300);
        let mut asked = 0;
        for turn in interactions.iter().flat_map(|i| &i.turns) {
            let (c, s) = (&turn.customer, &turn.shopkeeper);
            let about_gap = s.camera == Some(1) && s.attributes.contains(&Attribute::Price);
            if c.action == CustomerAction::QuestionAboutFeature && about_gap {
                asked += 1;
                assert_eq!(c.has_information, Some(false));
                assert_eq!(s.action, ShopkeeperAction::NotSure);
                assert_eq!(s.has_information, Some(false));
            } else {
                assert!(!about_gap, "the empty price of camera 2 was offered: {s:?}");
            }
        }
        assert!(asked > 10, "customers asked about the gap {asked} times");
    }

    #[test]
    fn bad_settings_are_refused() {
        let dbs = fixtures::databases().unwrap();
        let bank = fixtures::utterances().unwrap();
        let mut config = SimConfig { interactions_per_database: 0, ..SimConfig::default() };
        let err = simulate(&dbs, &bank, &config, |_, _| {}).unwrap_err();
        assert!(err.to_string().contains("at least one interaction"), "{err}");
        config.interactions_per_database = 1;
        config.asr.correct = 0.9;
        assert!(simulate(&dbs, &bank, &config, |_, _| {}).is_err());
        let twice = [dbs[0].clone(), dbs[0].clone()];
        let err = simulate(&twice, &bank, &SimConfig::default(), |_, _| {}).unwrap_err();
        assert!(err.to_string().contains("appears twice"), "{err}");
        assert!(matches!(
            simulate(&[], &bank, &SimConfig::default(), |_, _| {}),
            Err(SimError::NoDatabases)
        ));
    }
}
