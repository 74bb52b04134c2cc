//! `shopkeeper import`: loads an evaluation study into the workbench database.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};

use crate::db;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Our `shopkeeper predict` CSV (with the data folder of its interactions, --data).
    Ours,
    /// The paper authors' `predictions-458.csv`.
    Doering2021,
    /// A self-contained evaluation set (`study.json` of `shopkeeper reproduce`; the upload form
    /// reads the same).
    Json,
}

impl Format {
    /// The study's `source_format`.
    fn code(self) -> &'static str {
        match self {
            Format::Ours | Format::Json => "ours",
            Format::Doering2021 => "doering2021",
        }
    }
}

#[derive(Debug, Args)]
pub struct ImportArgs {
    /// Name of the new study (must be unused).
    #[arg(long)]
    pub study: String,
    /// Predictions file to import (ours: repeat for several files of the same turns).
    #[arg(long, required = true)]
    pub predictions: Vec<PathBuf>,
    /// Format of the predictions file; detected from its header when omitted.
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// Folder with the product databases the predictions refer to
    /// (doering2021: `handmade_database_0-NN.csv`); default `databases/` beside the file.
    #[arg(long)]
    pub databases: Option<PathBuf>,
    /// ours: the data folder of the predicted interactions (`shopkeeper simulate --out DIR`);
    /// default: the predictions file's folder when it holds interactions.csv.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Judge every output automatically (`shopkeeper judge`) and store the verdicts with it.
    #[arg(long)]
    pub judge: bool,
    /// Seed of the study's overlap sample (which items second evaluators also label). It does
    /// not decide the on-screen order of the outputs: that comes from a secret key drawn from
    /// the OS at import and kept on the server, so a public file and a public seed reveal
    /// nothing about which output is which system.
    #[arg(long, default_value_t = 2021)]
    pub seed: i64,
    /// Share of items (0–1) in the overlap subset that second evaluators label.
    #[arg(long, default_value_t = learn::evalset::overlap::PAPER_OVERLAP_FRACTION)]
    pub overlap: f64,
    /// Database URL (SQLite), created and migrated if needed.
    #[arg(long, env = "DATABASE_URL", default_value = db::DEFAULT_DATABASE_URL)]
    pub database: String,
}

pub fn run(args: ImportArgs) -> anyhow::Result<()> {
    let first = &args.predictions[0];
    let format = match args.format {
        Some(format) => format,
        None => detect(first)?,
    };
    let beside = first.parent().unwrap_or(Path::new("."));
    let mut set = match format {
        Format::Doering2021 => {
            anyhow::ensure!(
                args.predictions.len() == 1,
                "format doering2021 takes one --predictions file"
            );
            let databases = args.databases.clone().unwrap_or_else(|| beside.join("databases"));
            learn::evalset::doering2021::read(first, &databases)?
        }
        Format::Ours => {
            let data = match &args.data {
                Some(dir) => dir.clone(),
                None if beside.join("interactions.csv").is_file() => beside.to_owned(),
                None => anyhow::bail!(
                    "{}: format ours needs --data DIR, the data folder of the predicted \
                     interactions",
                    first.display()
                ),
            };
            learn::evalset::ours::read(&data, &args.predictions)
                .map_err(|e| anyhow::anyhow!("{e}"))?
        }
        Format::Json => {
            anyhow::ensure!(
                args.predictions.len() == 1,
                "format json takes one --predictions file"
            );
            let text = std::fs::read_to_string(first)
                .with_context(|| format!("{}: cannot read", first.display()))?;
            // A byte-order mark is accepted, as the CSV readers accept it.
            let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
            serde_json::from_str(text).map_err(|e| {
                anyhow::anyhow!("{}:{}: not an evaluation set: {e}", first.display(), e.line())
            })?
        }
    };
    if args.judge {
        learn::judge::judge_set(&mut set).map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    let imported = runtime.block_on(async {
        let pool = db::connect(&args.database).await?;
        let imported = crate::study::import_with(
            &pool,
            &args.study,
            format.code(),
            args.seed,
            args.overlap,
            &set,
        )
        .await
        .with_context(|| format!("cannot import {}", first.display()))?;
        pool.close().await;
        anyhow::Ok(imported)
    })?;
    println!(
        "imported study {:?} (id {}): {} items ({} in the overlap subset), {} outputs from {} systems",
        args.study.trim(),
        imported.study_id,
        imported.items,
        imported.overlap,
        imported.outputs,
        imported.systems.len()
    );
    Ok(())
}

/// Recognises a predictions file by its header line.
fn detect(path: &Path) -> anyhow::Result<Format> {
    if path.extension().is_some_and(|e| e == "json") {
        return Ok(Format::Json);
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let header = text.lines().next().unwrap_or("");
    if header.split(',').any(|c| c == "PROPOSED_PRED_SHOPKEEPER_SPEECH") {
        Ok(Format::Doering2021)
    } else if header.split(',').collect::<Vec<_>>() == learn::train::predict::COLUMNS {
        Ok(Format::Ours)
    } else {
        anyhow::bail!("{}:1: unrecognised predictions header (use --format)", path.display())
    }
}
