//! `shopkeeper migrate-store`: copies a whole workbench from one database to another (SQLite
//! to PostgreSQL when a study outgrows one server, or back), in one transaction, verified per
//! table (`server::migrate`).

use anyhow::Context;
use clap::Args;

pub const LONG_ABOUT: &str = "Copy a whole workbench — accounts, studies, items, outputs, labels, \
visits, tombstones, adjudications, flags — from one store to another in one transaction: \
SQLite to PostgreSQL (`--from sqlite://data/shopkeeper.db --to postgres://user@host/db`) or \
back. The target must be empty (a fresh database; it is migrated first). Sessions are dropped, \
so everyone signs in again. Every table is read back before the commit and compared with the \
source by row count and SHA-256; any difference writes nothing. Stop the workbench processes \
on the source first: labels given during the copy would not be in it.";

#[derive(Debug, Args)]
pub struct MigrateStoreArgs {
    /// The workbench to copy (sqlite://FILE or postgres://…).
    #[arg(long)]
    pub from: String,
    /// The empty database to copy it into (postgres://… or sqlite://FILE).
    #[arg(long)]
    pub to: String,
}

pub fn run(args: MigrateStoreArgs) -> anyhow::Result<()> {
    if !crate::db::is_postgres(&args.from) && !args.from.starts_with("sqlite:") {
        anyhow::bail!(
            "--from {:?}: not a sqlite:// or postgres:// URL",
            crate::db::redact(&args.from)
        );
    }
    if !crate::db::is_postgres(&args.to) && !args.to.starts_with("sqlite:") {
        anyhow::bail!("--to {:?}: not a sqlite:// or postgres:// URL", crate::db::redact(&args.to));
    }
    if let Some(path) =
        args.from.strip_prefix("sqlite://").map(|p| p.split('?').next().unwrap_or(p))
        && !std::path::Path::new(path).exists()
    {
        anyhow::bail!("--from {path}: no such SQLite file");
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    let copied = runtime
        .block_on(crate::migrate::migrate_store(&args.from, &args.to))
        .with_context(|| {
            format!(
                "cannot copy {} to {}",
                crate::db::redact(&args.from),
                crate::db::redact(&args.to)
            )
        })?;
    for c in &copied {
        println!("{:<17} {:>8} rows  sha256 {}", c.table, c.rows, c.sha256);
    }
    let rows: usize = copied.iter().map(|c| c.rows).sum();
    println!(
        "copied {rows} rows in {} tables to {} (sessions dropped: everyone signs in again)",
        copied.len(),
        crate::db::redact(&args.to)
    );
    Ok(())
}
