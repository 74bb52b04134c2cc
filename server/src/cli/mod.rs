//! The command line of `shopkeeper`: one file per subcommand, each with its
//! own arguments struct and `run`.

use clap::{Parser, Subcommand};

pub mod bench;
pub mod cluster;
pub mod import;
pub mod judge;
pub mod matching;
pub mod migrate_store;
pub mod plain;
pub mod predict;
pub mod reproduce;
pub mod scale;
pub mod serve;
pub mod simulate;
pub mod stats;
pub mod train;
pub mod user;

#[derive(Debug, Parser)]
#[command(
    name = "shopkeeper",
    version,
    about = "Reproduce Doering, Brščić & Kanda (THRI 2021) and evaluate its shopkeeper action predictors",
    long_about = "Simulate the camera shop, preprocess, train and judge the paper's three action \
                  predictors, and run the browser workbench where human evaluators label their outputs."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Measure the speed figures of the README's benchmark section on this machine.
    Bench(bench::BenchArgs),
    /// Cluster shopkeeper utterances into speech clusters with medoids (paper §4.2.4).
    #[command(long_about = cluster::LONG_ABOUT)]
    Cluster(cluster::ClusterArgs),
    /// Load an evaluation study (items and each system's outputs) into the workbench database.
    Import(import::ImportArgs),
    /// Judge every system's predicted action automatically (paper §5.3 criterion, §5.5 errors).
    #[command(long_about = judge::LONG_ABOUT)]
    Judge(judge::JudgeArgs),
    /// Mark database contents in shopkeeper utterances with attribute symbols (paper §4.2.3).
    #[command(long_about = matching::LONG_ABOUT)]
    Match(matching::MatchArgs),
    /// Copy a whole workbench to another store (SQLite to PostgreSQL) in one verified transaction.
    #[command(name = "migrate-store", long_about = migrate_store::LONG_ABOUT)]
    MigrateStore(migrate_store::MigrateStoreArgs),
    /// Predict the shopkeeper's actions on a fold's test interactions with trained systems.
    #[command(long_about = predict::LONG_ABOUT)]
    Predict(predict::PredictArgs),
    /// Reproduce Table 4 in one command: simulate, train all systems, predict, judge, report.
    #[command(long_about = reproduce::LONG_ABOUT)]
    Reproduce(reproduce::ReproduceArgs),
    /// Run the evaluation workbench (web app) on a local address.
    Serve(serve::ServeArgs),
    /// Simulate the camera shop: product databases and interactions with ground truth (paper §3).
    Simulate(simulate::SimulateArgs),
    /// Table 4's tests, paired tests, agreement and error shares from a labels CSV.
    #[command(long_about = stats::LONG_ABOUT)]
    Stats(stats::StatsArgs),
    /// Train the proposed or baseline action predictor on one cross-validation fold (paper §5.2).
    #[command(long_about = train::LONG_ABOUT)]
    Train(train::TrainArgs),
    /// Workbench accounts and study assignments: add, list, assign.
    User(user::UserArgs),
}

impl Command {
    /// Whether the subcommand trains networks (its allocations are candle's training steps).
    pub fn trains(&self) -> bool {
        matches!(self, Command::Train(_) | Command::Reproduce(_) | Command::Bench(_))
    }
}

impl Cli {
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            Command::Bench(args) => bench::run(args),
            Command::Cluster(args) => cluster::run(args),
            Command::Import(args) => import::run(args),
            Command::Judge(args) => judge::run(args),
            Command::Match(args) => matching::run(args),
            Command::MigrateStore(args) => migrate_store::run(args),
            Command::Predict(args) => predict::run(args),
            Command::Reproduce(args) => reproduce::run(args),
            Command::Serve(args) => serve::run(args),
            Command::Simulate(args) => simulate::run(args),
            Command::Stats(args) => stats::run(args),
            Command::Train(args) => train::run(args),
            Command::User(args) => user::run(args),
        }
    }
}
