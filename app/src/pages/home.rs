//! The home page: what this workbench holds, read live from the database.
//!
//! Its status panel is also the end-to-end proof of the stack: the first
//! render comes from the server, the Refresh button works only once the page
//! has hydrated, and each refresh is a `#[server]` round trip to SQLite.

use leptos::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::AppError;

/// Rows in one table of the workbench database.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableCount {
    pub table: String,
    pub rows: i64,
}

/// The status panel's contents.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Version of the newest applied migration.
    pub schema_version: i64,
    /// Number of applied migrations.
    pub migrations: i64,
    pub tables: Vec<TableCount>,
    /// Server time of the query, RFC 3339 with milliseconds.
    pub checked_at: String,
}

#[server(endpoint = "status")]
pub async fn get_status() -> Result<Status, AppError> {
    let state = expect_context::<crate::state::AppState>();
    ssr::status(&state.pool).await
}

#[cfg(feature = "ssr")]
mod ssr {
    use super::{Status, TableCount};
    use crate::error::AppError;
    use sqlx::SqlitePool;

    pub async fn status(pool: &SqlitePool) -> Result<Status, AppError> {
        let migrations = sqlx::query!(
            r#"SELECT COALESCE(MAX(version), 0) AS "version!: i64", COUNT(*) AS "count!: i64"
               FROM _sqlx_migrations WHERE success = 1"#
        )
        .fetch_one(pool)
        .await?;
        let counts = sqlx::query!(
            r#"SELECT
                 (SELECT COUNT(*) FROM studies) AS "studies!: i64",
                 (SELECT COUNT(*) FROM items) AS "items!: i64",
                 (SELECT COUNT(*) FROM outputs) AS "outputs!: i64",
                 (SELECT COUNT(*) FROM users) AS "users!: i64",
                 (SELECT COUNT(*) FROM labels) AS "labels!: i64",
                 strftime('%Y-%m-%dT%H:%M:%fZ', 'now') AS "now!: String""#
        )
        .fetch_one(pool)
        .await?;
        let tables = [
            ("studies", counts.studies),
            ("items", counts.items),
            ("outputs", counts.outputs),
            ("users", counts.users),
            ("labels", counts.labels),
        ]
        .into_iter()
        .map(|(table, rows)| TableCount { table: table.to_owned(), rows })
        .collect();
        Ok(Status {
            schema_version: migrations.version,
            migrations: migrations.count,
            tables,
            checked_at: counts.now,
        })
    }
}

#[component]
pub fn HomePage() -> impl IntoView {
    let refreshes = RwSignal::new(0_u32);
    let status = Resource::new(move || refreshes.get(), |_| get_status());
    // Effects run only in the browser, so this marks the page as hydrated.
    let hydrated = RwSignal::new(false);
    Effect::new(move |_| hydrated.set(true));

    view! {
        <section class="panel status" data-hydrated=move || hydrated.get().to_string()>
            <h1>"Workbench status"</h1>
            <p class="lede">
                "Human evaluation of the shopkeeper action predictors of Doering, Brščić & Kanda (THRI 2021)."
            </p>
            <Suspense fallback=|| view! { <p class="muted">"Reading the database…"</p> }>
                <ErrorBoundary fallback=|errors| {
                    view! {
                        <p class="error" role="alert">
                            {move || {
                                errors.get().into_iter().map(|(_, e)| e.to_string()).collect::<Vec<_>>().join("; ")
                            }}
                        </p>
                    }
                }>
                    {move || status.get().map(|result| result.map(|s| view! { <StatusTable status=s/> }))}
                </ErrorBoundary>
            </Suspense>
            <p class="actions">
                <button
                    id="refresh-status"
                    disabled=move || !hydrated.get()
                    on:click=move |_| refreshes.update(|n| *n += 1)
                >
                    "Refresh"
                </button>
                <span class="muted" id="refresh-count">
                    {move || format!("refreshed {} times", refreshes.get())}
                </span>
            </p>
        </section>
    }
}

#[component]
fn StatusTable(status: Status) -> impl IntoView {
    view! {
        <dl class="facts">
            <dt>"Schema version"</dt>
            <dd id="schema-version">{status.schema_version}</dd>
            <dt>"Migrations applied"</dt>
            <dd>{status.migrations}</dd>
            <dt>"Checked at"</dt>
            <dd id="checked-at">{status.checked_at}</dd>
        </dl>
        <table class="counts">
            <thead>
                <tr>
                    <th scope="col">"Table"</th>
                    <th scope="col" class="num">"Rows"</th>
                </tr>
            </thead>
            <tbody>
                {status
                    .tables
                    .into_iter()
                    .map(|t| {
                        let name = t.table.clone();
                        view! {
                            <tr data-table=name>
                                <td>{t.table}</td>
                                <td class="num">{t.rows}</td>
                            </tr>
                        }
                    })
                    .collect_view()}
            </tbody>
        </table>
    }
}
