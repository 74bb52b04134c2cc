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
    /// List the accounts (name, role, created, active or deactivated).
    List,
    /// Deactivate an account: its sessions end, it cannot sign in; its labels stay.
    Deactivate {
        #[arg(long)]
        name: String,
    },
    /// Reactivate a deactivated account.
    Reactivate {
        #[arg(long)]
        name: String,
    },
    /// Set a new password (read from standard input, prompted on a terminal); the account's
    /// sessions end.
    Password {
        #[arg(long)]
        name: String,
    },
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
                let mut tx = pool.begin().await?;
                let id = app::auth::ssr::insert_user(&mut tx, &name, role, &password)
                    .await
                    .map_err(|e| anyhow::anyhow!("cannot add {name:?}: {e}"))?;
                tx.commit().await?;
                println!("added {} {:?} (id {id})", role.code(), name.trim());
            }
            UserCommand::List => {
                let users = app::sql!(
                    &pool,
                    all,
                    r#"SELECT name, role, created_at,
                              deactivated_at IS NULL AS "active!: bool" FROM users ORDER BY name"#
                    => |u| (u.name, u.role, u.created_at, u.active)
                )?;
                for (name, role, created_at, active) in users {
                    let status = if active { "active" } else { "deactivated" };
                    println!("{name}\t{role}\t{created_at}\t{status}");
                }
            }
            UserCommand::Deactivate { name } => {
                let id = account(&pool, &name).await?;
                app::auth::ssr::set_active(&pool, id, false)
                    .await
                    .map_err(|e| anyhow::anyhow!("cannot deactivate {name:?}: {e}"))?;
                println!("deactivated {name:?}: signed out everywhere, labels kept");
            }
            UserCommand::Reactivate { name } => {
                let id = account(&pool, &name).await?;
                app::auth::ssr::set_active(&pool, id, true)
                    .await
                    .map_err(|e| anyhow::anyhow!("cannot reactivate {name:?}: {e}"))?;
                println!("reactivated {name:?}");
            }
            UserCommand::Password { name } => {
                let id = account(&pool, &name).await?;
                let password = read_password()?;
                app::auth::ssr::set_password(&pool, id, &password, None)
                    .await
                    .map_err(|e| anyhow::anyhow!("cannot set the password of {name:?}: {e}"))?;
                println!("new password set for {name:?}; its sessions have ended");
            }
            UserCommand::Assign { study, name, role } => {
                let id = app::sql!(&pool, optional, r#"SELECT id AS "id!: i64" FROM studies WHERE CAST(id AS TEXT) = $1 OR name = $1"#,
                    study)?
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

/// The id of the account called `name`.
async fn account(pool: &app::store::Db, name: &str) -> anyhow::Result<i64> {
    let name = name.trim();
    app::sql!(pool, optional, r#"SELECT id AS "id!: i64" FROM users WHERE name = $1"#, name)?
        .with_context(|| format!("--name {name:?}: no account with that name"))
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
