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

/// One study as the home page lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudySummary {
    pub id: i64,
    pub name: String,
    pub source_format: String,
    pub items: i64,
    pub systems: i64,
    pub created_at: String,
}

#[server(endpoint = "studies")]
pub async fn list_studies() -> Result<Vec<StudySummary>, AppError> {
    let state = expect_context::<crate::state::AppState>();
    ssr::studies(&state.pool).await
}

#[server(endpoint = "status")]
pub async fn get_status() -> Result<Status, AppError> {
    let state = expect_context::<crate::state::AppState>();
    ssr::status(&state.pool).await
}

#[cfg(feature = "ssr")]
mod ssr {
    use super::{Status, StudySummary, TableCount};
    use crate::error::AppError;
    use sqlx::SqlitePool;

    pub async fn studies(pool: &SqlitePool) -> Result<Vec<StudySummary>, AppError> {
        let studies = sqlx::query_as!(
            StudySummary,
            r#"SELECT s.id AS "id!: i64", s.name, s.source_format, s.created_at,
                      (SELECT COUNT(*) FROM items i WHERE i.study_id = s.id) AS "items!: i64",
                      (SELECT COUNT(DISTINCT o.system) FROM outputs o
                         JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id) AS "systems!: i64"
               FROM studies s ORDER BY s.id"#
        )
        .fetch_all(pool)
        .await?;
        Ok(studies)
    }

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
            <StudyList/>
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

/// The studies in the database, or how to create the first one.
#[component]
fn StudyList() -> impl IntoView {
    let studies = Resource::new(|| (), |_| list_studies());
    view! {
        <h2>"Studies"</h2>
        <Suspense fallback=|| ()>
            {move || {
                studies
                    .get()
                    .map(|result| match result {
                        Ok(list) if list.is_empty() => {
                            view! {
                                <p class="muted" id="no-studies">
                                    "No study yet: "
                                    <code>"shopkeeper import --study NAME --predictions FILE"</code>
                                    " creates one."
                                </p>
                            }
                                .into_any()
                        }
                        Ok(list) => {
                            view! {
                                <table class="studies" id="studies">
                                    <thead>
                                        <tr>
                                            <th scope="col">"Study"</th>
                                            <th scope="col">"Source"</th>
                                            <th scope="col" class="num">"Items"</th>
                                            <th scope="col" class="num">"Systems"</th>
                                            <th scope="col">"Created"</th>
                                        </tr>
                                    </thead>
                                    <tbody>
                                        {list
                                            .into_iter()
                                            .map(|s| {
                                                view! {
                                                    <tr>
                                                        <td>
                                                            <a href=format!(
                                                                "/studies/{}/items/0",
                                                                s.id,
                                                            )>{s.name}</a>
                                                        </td>
                                                        <td>{s.source_format}</td>
                                                        <td class="num">{s.items}</td>
                                                        <td class="num">{s.systems}</td>
                                                        <td>{s.created_at}</td>
                                                    </tr>
                                                }
                                            })
                                            .collect_view()}
                                    </tbody>
                                </table>
                            }
                                .into_any()
                        }
                        Err(e) => view! { <p class="error" role="alert">{e.to_string()}</p> }.into_any(),
                    })
            }}
        </Suspense>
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
