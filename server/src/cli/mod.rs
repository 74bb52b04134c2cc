//! The command line of `shopkeeper`: one file per subcommand, each with its
//! own arguments struct and `run`.

use clap::{Parser, Subcommand};

pub mod serve;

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
    /// Run the evaluation workbench (web app) on a local address.
    Serve(serve::ServeArgs),
}

impl Cli {
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            Command::Serve(args) => serve::run(args),
        }
    }
}
