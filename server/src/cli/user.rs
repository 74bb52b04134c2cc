//! `shopkeeper user`: accounts and assignments from the command line, for scripted set-ups
//! (the browser's People and study pages do the same).

use std::io::{BufRead, IsTerminal};

use anyhow::{Context, bail};
use app::auth::Role;
use clap::{Args, Subcommand, ValueEnum};

use crate::db;

#[derive(Debug, Args)]
pub struct UserArgs {
    #[command(subcommand)]
    pub command: UserCommand,
    /// Database URL (SQLite), created and migrated if needed.
    #[arg(long, global = true, env = "DATABASE_URL", default_value = db::DEFAULT_DATABASE_URL)]
    pub database: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RoleArg {
    Researcher,
    Evaluator,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Assignment {
    /// Labels every item of the study.
    Primary,
    /// Labels the study's overlap subset.
    Second,
}

#[derive(Debug, Subcommand)]
pub enum UserCommand {
    /// Create an account; the password is read from standard input (prompted on a terminal).
    Add {
        #[arg(long)]
        name: String,
        #[arg(long, value_enum)]
        role: RoleArg,
    },
    /// List the accounts.
    List,
    /// Assign an evaluator to a study (by study id or name).
    Assign {
        #[arg(long)]
        study: String,
        #[arg(long)]
        name: String,
        #[arg(long, value_enum, default_value = "primary")]
        role: Assignment,
    },
}

pub fn run(args: UserArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(async {
        let pool = db::connect(&args.database).await?;
        match args.command {
            UserCommand::Add { name, role } => {
                let password = read_password()?;
                let role = match role {
                    RoleArg::Researcher => Role::Researcher,
                    RoleArg::Evaluator => Role::Evaluator,
                };
                let mut conn = pool.acquire().await?;
                let id = app::auth::ssr::insert_user(&mut conn, &name, role, &password)
                    .await
                    .map_err(|e| anyhow::anyhow!("cannot add {name:?}: {e}"))?;
                println!("added {} {:?} (id {id})", role.code(), name.trim());
            }
            UserCommand::List => {
                let users = sqlx::query!("SELECT name, role, created_at FROM users ORDER BY name")
                    .fetch_all(&pool)
                    .await?;
                for user in users {
                    println!("{}\t{}\t{}", user.name, user.role, user.created_at);
                }
            }
            UserCommand::Assign { study, name, role } => {
                let id = sqlx::query_scalar!(
                    r#"SELECT id AS "id!: i64" FROM studies WHERE CAST(id AS TEXT) = ?1 OR name = ?1"#,
                    study
                )
                .fetch_optional(&pool)
                .await?
                .with_context(|| format!("--study {study:?}: no study with that id or name"))?;
                let role = match role {
                    Assignment::Primary => "primary",
                    Assignment::Second => "second",
                };
                app::pages::study::assign_evaluator(&pool, id, name.trim(), role)
                    .await
                    .map_err(|e| anyhow::anyhow!("cannot assign {name:?}: {e}"))?;
                println!("{name} labels study {id} as {role} evaluator");
            }
        }
        pool.close().await;
        anyhow::Ok(())
    })
}

/// The password: prompted without echo on a terminal, else the first line of standard input.
fn read_password() -> anyhow::Result<String> {
    let password = if std::io::stdin().is_terminal() {
        rpassword::prompt_password("password: ").context("cannot read the password")?
    } else {
        let mut line = String::new();
        std::io::stdin()
            .lock()
            .read_line(&mut line)
            .context("cannot read the password from stdin")?;
        line.trim_end_matches(['\n', '\r']).to_owned()
    };
    if password.is_empty() {
        bail!("no password given on standard input");
    }
    Ok(password)
}
