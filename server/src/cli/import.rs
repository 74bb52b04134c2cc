//! `shopkeeper import`: loads an evaluation study into the workbench database.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};

use crate::db;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// The paper authors' `predictions-458.csv`.
    Doering2021,
}

#[derive(Debug, Args)]
pub struct ImportArgs {
    /// Name of the new study (must be unused).
    #[arg(long)]
    pub study: String,
    /// Predictions file to import.
    #[arg(long)]
    pub predictions: PathBuf,
    /// Format of the predictions file; detected from its header when omitted.
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// Folder with the product databases the predictions refer to
    /// (doering2021: `handmade_database_0-NN.csv`); default `databases/` beside the file.
    #[arg(long)]
    pub databases: Option<PathBuf>,
    /// Seed of the study's overlap sample and output orders.
    #[arg(long, default_value_t = 2021)]
    pub seed: i64,
    /// Database URL (SQLite), created and migrated if needed.
    #[arg(long, env = "DATABASE_URL", default_value = db::DEFAULT_DATABASE_URL)]
    pub database: String,
}

pub fn run(args: ImportArgs) -> anyhow::Result<()> {
    let format = match args.format {
        Some(format) => format,
        None => detect(&args.predictions)?,
    };
    let databases = args
        .databases
        .clone()
        .unwrap_or_else(|| args.predictions.parent().unwrap_or(Path::new(".")).join("databases"));
    let set = match format {
        Format::Doering2021 => learn::evalset::doering2021::read(&args.predictions, &databases)?,
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    let imported = runtime.block_on(async {
        let pool = db::connect(&args.database).await?;
        let imported = crate::study::import(&pool, &args.study, "doering2021", args.seed, &set)
            .await
            .with_context(|| format!("cannot import {}", args.predictions.display()))?;
        pool.close().await;
        anyhow::Ok(imported)
    })?;
    println!(
        "imported study {:?} (id {}): {} items, {} outputs from {} systems",
        args.study.trim(),
        imported.study_id,
        imported.items,
        imported.outputs,
        imported.systems.len()
    );
    Ok(())
}

/// Recognises a predictions file by its header line.
fn detect(path: &Path) -> anyhow::Result<Format> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let header = text.lines().next().unwrap_or("");
    if header.split(',').any(|c| c == "PROPOSED_PRED_SHOPKEEPER_SPEECH") {
        Ok(Format::Doering2021)
    } else {
        anyhow::bail!("{}:1: unrecognised predictions header (use --format)", path.display())
    }
}
